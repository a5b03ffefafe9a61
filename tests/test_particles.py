"""ParticleTable: validation, species by diameter, Parquet round trip, CLI errors in one sentence."""

import numpy as np
import pandas as pd
import pytest

from bedarmor.cli import main
from bedarmor.errors import InputError
from bedarmor.measure.particles import (
    PAPER_THRESHOLD,
    assign_species,
    particle_table,
    read_particles,
    write_particles,
)


def table(**changes):
    data = {
        "frame": [0, 0, 1],
        "t": [0.0, 0.0, 0.5],
        "x": [0.0, 0.01, 0.0],
        "z": [0.01, 0.02, 0.01],
        "d": [1.5e-3, 3e-3, 1.5e-3],
        "species": ["small", "large", "small"],
    }
    data.update(changes)
    return pd.DataFrame(data)


def test_valid_table_keeps_schema_order_and_types():
    out = particle_table(table(particle=[1, 2, 1]))
    assert list(out.columns) == ["frame", "t", "x", "z", "d", "species", "particle"]
    assert out["species"].dtype.categories.tolist() == ["small", "large"]
    assert out["frame"].dtype == np.int64


@pytest.mark.parametrize(
    "change, words",
    [
        ({"z": [0.01, np.nan, 0.0]}, "'z' has 1 NaN"),
        ({"x": [0.0, np.inf, 0.0]}, "'x' has 1 NaN, infinite"),
        ({"d": [1.5e-3, 0.0, 1e-3]}, "diameters must be positive"),
        ({"species": ["small", "medium", "small"]}, "unknown species 'medium'"),
        ({"t": [1.0, 1.0, 0.5]}, "out of time order"),
        ({"t": [0.0, 0.1, 0.5]}, "frame 0 has more than one time"),
        ({"frame": [0.0, 0.0, 1.5]}, "whole numbers"),
    ],
)
def test_each_bad_input_is_one_sentence(change, words):
    with pytest.raises(InputError, match=words):
        particle_table(table(**change))


def test_missing_column_is_named():
    with pytest.raises(InputError, match="missing column\\(s\\) d"):
        particle_table(table().drop(columns="d"))


def test_missing_species_points_to_the_threshold():
    with pytest.raises(InputError, match="missing column\\(s\\) species.*--threshold"):
        particle_table(table().drop(columns="species"))


def test_frames_numbered_from_times_when_absent():
    data = pd.DataFrame({"t": [0.2, 0.0, 0.2, 0.1], "x": 0.0, "z": 0.01, "d": 1e-3, "species": "small"})
    assert list(particle_table(data)["frame"]) == [2, 0, 2, 1]


def test_species_from_the_paper_threshold():
    species = assign_species([1.2e-3, 1.38e-3, 1.39e-3, 3e-3])
    assert list(species) == ["small", "small", "large", "large"]
    out = particle_table(table(d=[1.2e-3, 3e-3, 1.0e-3]).drop(columns="species"), threshold=PAPER_THRESHOLD)
    assert list(out["species"]) == ["small", "large", "small"]


@pytest.mark.parametrize("threshold", [1.38, 3e-3, 0.999e-3])
def test_a_threshold_that_puts_every_grain_in_one_species_is_one_sentence(threshold):
    """--threshold 1.38 (mm typed for m) made every grain small and phi_l zero with exit 0; at or above
    the largest diameter, or below the smallest, the table is refused in one sentence."""
    data = table(d=[1.2e-3, 3e-3, 1.0e-3]).drop(columns="species")
    with pytest.raises(InputError, match="puts every grain in one species.*diameter in metres"):
        particle_table(data, threshold=threshold)


def test_parquet_round_trip(tmp_path):
    original = particle_table(table(y=[0.0, 0.001, 0.002], vx=[0.1, 0.2, 0.3]))
    write_particles(original, tmp_path / "p.parquet")
    pd.testing.assert_frame_equal(read_particles(tmp_path / "p.parquet"), original)


def test_cli_reports_a_bad_table_without_traceback(tmp_path, capsys):
    table(z=[0.01, np.nan, 0.0]).to_parquet(tmp_path / "bad.parquet")
    assert (
        main(["analyze", "concentration", str(tmp_path / "bad.parquet"), "-o", str(tmp_path / "f.nc")]) == 2
    )
    err = capsys.readouterr().err
    assert err.startswith("bedarmor: error:") and "Traceback" not in err and err.count("\n") == 1
