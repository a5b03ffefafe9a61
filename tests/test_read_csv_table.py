"""A user's CSV tables read whatever delimiter their spreadsheet wrote, or fail in one sentence."""

import subprocess
import sys

import numpy as np
import pandas as pd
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


def test_a_field_as_a_long_csv_table_is_the_same_field_in_any_row_order(tmp_path):
    """`analyze armor` on a CSV of (t, z, phi_l) rows, shuffled, gives the metrics of the same field
    as NetCDF; a repeated (t, z) or a missing phi_l column is one sentence."""
    from bedarmor.measure.armor import armor_metrics
    from bedarmor.measure.field import make_field, read_field

    t, z = np.linspace(0, 30, 16), np.linspace(0, 0.03, 41)
    top = 0.025 - 0.004 * (1 - np.exp(-t[:, None] / 8))
    phi = np.where(z[None, :] < 0.025, 0.5 + 0.5 * np.tanh((z[None, :] - top) / 5e-4), 0.0)
    field = make_field(phi, t, z)
    rows = field.to_dataframe().reset_index().sample(frac=1, random_state=2)
    rows.to_csv(tmp_path / "field.csv", index=False)
    field.to_netcdf(tmp_path / "field.nc")
    from_csv, from_nc = read_field(tmp_path / "field.csv"), read_field(tmp_path / "field.nc")
    np.testing.assert_array_equal(from_csv["phi_l"].values, from_nc["phi_l"].values)
    np.testing.assert_allclose(armor_metrics(from_csv)["thickness"], armor_metrics(from_nc)["thickness"])
    assert armor_metrics(from_csv)["thickness"].iloc[-1] > 0.003
    pd.concat([rows, rows.iloc[:1]]).to_csv(tmp_path / "twice.csv", index=False)
    with pytest.raises(InputError, match="more than once"):
        read_field(tmp_path / "twice.csv")
    rows.drop(columns="phi_l").to_csv(tmp_path / "bare.csv", index=False)
    with pytest.raises(InputError, match="columns t, z, phi_l"):
        read_field(tmp_path / "bare.csv")
    blank = rows.copy()
    blank.loc[(blank["z"] > 0.025) & (blank["t"] == t[3]), "phi_l"] = np.nan  # blanks above the bed
    blank.to_csv(tmp_path / "blank.csv", index=False)
    np.testing.assert_array_equal(  # a blank is a missing value, as NaN is in NetCDF, not text
        np.isnan(read_field(tmp_path / "blank.csv")["phi_l"].sel(t=t[3]).values), z > 0.025
    )


def test_a_particle_table_in_millimetres_at_the_default_bin_height_is_one_sentence(tmp_path):
    """A table in mm binned at the default dz in m (1/6000 of a grain) is refused; in one unit it runs."""
    from bedarmor.measure.concentration import concentration_field
    from bedarmor.measure.particles import read_particles

    rng = np.random.default_rng(0)
    n = 400
    large = rng.random(n) < 0.4
    table = pd.DataFrame(
        {
            "frame": np.repeat([0, 1], n // 2),
            "t": np.repeat([0.0, 0.1], n // 2),
            "x": rng.uniform(0, 50, n),
            "z": rng.uniform(0, 20, n),
            "d": np.where(large, 3.0, 1.5),
            "species": np.where(large, "large", "small"),
        }
    )
    table.to_csv(tmp_path / "mm.csv", index=False)
    particles = read_particles(tmp_path / "mm.csv")
    with pytest.raises(InputError, match="median diameter 1.5"):
        concentration_field(particles, 2.5e-4)
    field = concentration_field(particles, 0.25)
    assert field.sizes["z"] > 50 and float(field["phi_l"].mean()) > 0


def test_tables_are_told_by_their_content_not_their_name(tmp_path):
    """A tab-separated ParticleTable named .txt, a Parquet one named .pq and a NetCDF field named .bin
    read as what they are (the readers went by suffix: a .txt table was read as Parquet)."""
    from bedarmor.measure.field import make_field, read_field
    from bedarmor.measure.particles import read_particles

    rng = np.random.default_rng(1)
    table = pd.DataFrame(
        {"frame": [0] * 6, "t": 0.0, "x": rng.uniform(0, 0.01, 6), "z": rng.uniform(0, 0.01, 6), "d": 1e-3}
    )
    table["species"] = "small"
    table.to_csv(tmp_path / "grains.txt", sep="\t", index=False)
    table.to_parquet(tmp_path / "grains.pq")
    for name in ("grains.txt", "grains.pq"):
        np.testing.assert_allclose(read_particles(tmp_path / name)["z"], table["z"])
    field = make_field(np.full((2, 5), 0.5), np.array([0.0, 1.0]), np.linspace(0, 0.01, 5))
    field.to_netcdf(tmp_path / "field.bin")
    np.testing.assert_array_equal(read_field(tmp_path / "field.bin")["phi_l"].values, 0.5)


def test_species_names_are_read_whatever_their_case_and_padding():
    from bedarmor.measure.particles import particle_table

    table = pd.DataFrame({"frame": 0, "t": 0.0, "x": [0.0, 1e-3, 2e-3], "z": 0.0, "d": 1e-3})
    table["species"] = [" Small", "LARGE ", "small"]
    assert particle_table(table)["species"].tolist() == ["small", "large", "small"]
    table["species"] = ["small", "medium", "large"]
    with pytest.raises(InputError, match="unknown species 'medium'"):
        particle_table(table)
