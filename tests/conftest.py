"""Shared fixtures: one tiny DEM run serves the DEM and the image-pipeline tests."""

import pytest

from bedarmor.dem.run import read_frames, run_dem
from bedarmor.dem.settings import dem_config


@pytest.fixture(scope="session")
def tiny_dem(tmp_path_factory):
    """(config, output folder, ParticleTable) of the `tiny` preset, run once per test session.

    On LAMMPS's own pair granular: the realisation the end-to-end tests were written on. The lean
    style (the default engine) is the same law to round-off (tests/test_lean_style.py), so it gives
    another realisation of the same physics, and 0.6 s of 600 grains is one noisy realisation: on the
    lean style's, the velocity profile's top segment decays faster than its bed load, so the fit
    does not find the two zones and the calibration chain refuses it (in one sentence, as it should).
    """
    out = tmp_path_factory.mktemp("dem") / "tiny"
    config = dem_config({"contact_engine": "granular"}, preset_name="tiny")
    run_dem(config, out, progress=False)
    return config, out, read_frames(out)
