"""A user's CSV tables read whatever delimiter their spreadsheet wrote, or fail in one sentence."""

import subprocess
import sys

import numpy as np
import pytest

from bedarmor.errors import InputError
from bedarmor.fileio import read_csv_table

ROWS = [(0.0, 0.0), (1.5, 0.002)]


@pytest.mark.parametrize("delimiter", [",", ";", "\t", ", "])
def test_every_delimiter_gives_the_same_table(tmp_path, delimiter):
    path = tmp_path / "series.csv"
    lines = [delimiter.join(["t", "thickness"])] + [delimiter.join(map(str, row)) for row in ROWS]
    path.write_text("\n".join(lines) + "\n")
    table = read_csv_table(path, "series file")
    assert list(table.columns) == ["t", "thickness"]
    np.testing.assert_array_equal(table.to_numpy(), np.array(ROWS))


def test_a_comma_inside_a_semicolon_table_is_not_taken_for_a_delimiter(tmp_path):
    """Decimal commas (German spreadsheets) stay text in a semicolon table; the series reader then
    says the value is not a number instead of reading a wrong one."""
    path = tmp_path / "series.csv"
    path.write_text("t;thickness\n0;0\n1;0,002\n")
    table = read_csv_table(path, "series file")
    assert list(table.columns) == ["t", "thickness"] and table["thickness"].iloc[1] == "0,002"


def test_an_empty_or_binary_file_is_one_sentence(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(InputError, match="series file could not be read"):
        read_csv_table(empty, "series file")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 50)
    with pytest.raises(InputError, match="could not be read"):
        read_csv_table(binary, "series file")


def test_the_stage_test_reads_a_semicolon_series(tmp_path):
    t = np.arange(0, 20.0, 0.5)
    path = tmp_path / "armor.csv"
    path.write_text("t;thickness\n" + "".join(f"{a};{0.001 * a}\n" for a in t))
    done = subprocess.run(
        [sys.executable, "-m", "bedarmor", "analyze", "stages", str(path), "--simulations", "20"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("two stages:")
