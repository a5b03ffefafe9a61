"""`bedarmor experiment`: frames rendered from a tiny DEM run, through every stage to the calibrated
model and the report; checked against the rendering's ground truth; resumable; refuses mixed inputs."""

import json
import re

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from bedarmor.cli import main
from bedarmor.imaging import score
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.frames_io import write_rendering
from bedarmor.measure.concentration import concentration_field

CAL = Calibration(px_per_mm=20.0, bottom_row=330.0)
SHAPE = (340, 1200)
FPS = 50.0  # the tiny preset writes a frame every 0.02 s


@pytest.fixture(scope="module")
def experiment(tiny_dem, tmp_path_factory):
    config, _, frames = tiny_dem
    folder = tmp_path_factory.mktemp("experiment")
    write_rendering(
        frames[~frames["driven"]],
        folder / "render",
        config.width_y / 2,
        CAL,
        SHAPE,
        "realistic",
        x_period=config.length_x,
    )
    paths = sorted((folder / "render" / "frames").glob("*.tif"))
    argv = [*map(str, paths), "--px-per-mm", "20", "--bottom-row", "330", "--fps", str(FPS)]
    assert main(["experiment", *argv, "-o", str(folder / "out"), "--quiet"]) == 0
    return folder, argv


def test_every_stage_writes_its_output_and_the_report_embeds_the_figures(experiment):
    folder, _ = experiment
    out = folder / "out"
    for name in (
        "detections.parquet",
        "velocity.csv",
        "tracks.parquet",
        "phi_l.nc",
        "armor.csv",
        "kinematics/summary.json",
        "model.toml",
        "model.nc",
        "model_armor.csv",
        "summary.json",
    ):
        assert (out / name).exists(), name
    page = (out / "report.html").read_text()
    assert len(re.findall(r"src='data:image/png;base64,", page)) == 5
    summary = json.loads((out / "summary.json").read_text())
    assert np.isfinite([summary["q"], summary["beta_hat"], summary["z_c"], summary["thickness_rms"]]).all()
    assert 0 < summary["z_c"] < summary["z_s"]


def test_phi_l_and_u_x_of_the_experiment_match_the_rendering_truth(experiment):
    folder, _ = experiment
    truth = pd.read_parquet(folder / "render" / "truth.parquet")
    field = xr.open_dataset(folder / "out" / "phi_l.nc")
    true_field = concentration_field(
        truth[["frame", "t", "x", "z", "d", "species"]], 7.5e-4, z_range=(0.0, 330 / 2e4), width=1200 / 2e4
    )
    dense = true_field["packing"].mean("t").values > 0.3
    measured = field["phi_l"].mean("t").values[dense]
    expected = true_field["phi_l"].mean("t").values[dense]
    assert np.sqrt(np.nanmean((measured - expected) ** 2)) < 0.05
    profile = pd.read_csv(folder / "out" / "velocity.csv", index_col="z")
    median, _ = score.velocity_errors(profile, score.true_row_velocity(truth, 1 / FPS, SHAPE, CAL.px_per_m))
    assert median < 0.15


def test_the_model_is_calibrated_from_the_experiment_and_starts_from_its_first_profile(experiment):
    folder, _ = experiment
    out = folder / "out"
    kinematics = json.loads((out / "kinematics" / "summary.json").read_text())
    model_toml = (out / "model.toml").read_text()
    assert f"beta_hat = {kinematics['beta_hat']!r}" in model_toml
    assert f"H = {kinematics['z_s']!r}" in model_toml
    measured = xr.open_dataset(out / "phi_l.nc")
    model = xr.open_dataset(out / "model.nc")
    assert float(model["t"][0]) == pytest.approx(float(measured["t"][0]))
    first = model["phi_l"].isel(t=0).interp(z=measured["z"].values)
    inside = measured["z"].values < kinematics["z_s"] - 1e-3
    assert np.nanmax(np.abs(first.values[inside] - measured["phi_l"].isel(t=0).values[inside])) < 0.1


def test_a_rerun_resumes_and_other_inputs_are_refused_in_one_sentence(experiment, capsys):
    folder, argv = experiment
    out = folder / "out"
    before = {p: p.stat().st_mtime for p in (out / "detections.parquet", out / "model.nc")}
    assert main(["experiment", *argv, "-o", str(out), "--quiet"]) == 0
    assert all(p.stat().st_mtime == t for p, t in before.items())  # nothing recomputed
    capsys.readouterr()
    changed = [a if a != str(FPS) else "25" for a in argv]
    assert main(["experiment", *changed, "-o", str(out), "--quiet"]) == 2
    message = capsys.readouterr().err.strip()
    assert "detect stage was computed from other inputs (settings.fps: 50.0 -> 25.0)" in message
    assert message.count("\n") == 0 and "Traceback" not in message


def test_an_experiment_on_other_grains_measures_with_their_sizes(tiny_dem, tmp_path):
    """The tiny bed scaled x2 (3 and 6 mm grains) at 8 px/mm, run with --d-small/--d-large: the
    bins are d_s/2 of these grains, phi_l matches the rendering's truth, the kinematics are measured.
    The frames are 900 px wide, so that a third of the width (the velocimetry's largest shift) stays
    below the tiled cell's period (384 px): a periodic image correlates equally at shifts a period
    apart."""
    config, _, frames = tiny_dem
    scale, cal = 2.0, Calibration(px_per_mm=8.0, bottom_row=330.0)
    bed = frames[~frames["driven"]].copy()
    bed[["x", "y", "z", "d"]] *= scale
    write_rendering(
        bed, tmp_path / "render", scale * config.width_y / 2, cal, (340, 900), "realistic",
        x_period=scale * config.length_x,
    )  # fmt: skip
    paths = sorted(str(p) for p in (tmp_path / "render" / "frames").glob("*.tif"))
    argv = [*paths, "--px-per-mm", "8", "--bottom-row", "330", "--fps", str(FPS), "--quiet"]
    out = tmp_path / "out"
    assert main(["experiment", *argv, "-o", str(out), "--d-small", "3e-3", "--d-large", "6e-3"]) == 0
    field = xr.load_dataset(out / "phi_l.nc")
    assert float(field.attrs["dz"]) == pytest.approx(1.5e-3)
    truth = pd.read_parquet(tmp_path / "render" / "truth.parquet")
    true_field = concentration_field(
        truth[["frame", "t", "x", "z", "d", "species"]], 1.5e-3, z_range=(0.0, 330 / 8e3), width=900 / 8e3
    )
    dense = true_field["packing"].mean("t").values > 0.3
    gap = field["phi_l"].mean("t").values[dense] - true_field["phi_l"].mean("t").values[dense]
    assert np.sqrt(np.nanmean(gap**2)) < 0.05
    summary = json.loads((out / "summary.json").read_text())
    assert np.isfinite([summary["q"], summary["beta_hat"], summary["z_c"]]).all()


def test_frames_without_grains_are_one_sentence_and_leave_no_finished_stage(tmp_path, capsys):
    """Blank frames (the laser off, a saturated camera) hold no grains: the experiment says so in one
    sentence (it said the detections file "has no rows") and keeps no empty detections as a done stage."""
    import imageio.v3 as iio

    frames = []
    for k, level in enumerate((0, 0, 255, 0)):
        frames.append(tmp_path / f"f{k}.png")
        iio.imwrite(frames[-1], np.full((120, 200), level, np.uint8))
    out = tmp_path / "ex"
    argv = ["experiment", *map(str, frames), "-o", str(out), "--px-per-mm", "20", "--quiet"]
    assert main(argv) == 2
    assert "no grains were found in any of the 4 frames" in capsys.readouterr().err
    assert not (out / "detections.parquet").exists()
