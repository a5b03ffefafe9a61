"""Shared fixtures: one tiny DEM run serves the DEM and the image-pipeline tests."""

import pytest

from bedarmor.dem.run import read_frames, run_dem
from bedarmor.dem.settings import dem_config


@pytest.fixture(scope="session")
def tiny_dem(tmp_path_factory):
    """(config, output folder, ParticleTable) of the `tiny` preset, run once per test session."""
    out = tmp_path_factory.mktemp("dem") / "tiny"
    config = dem_config(preset_name="tiny")
    run_dem(config, out, progress=False)
    return config, out, read_frames(out)
