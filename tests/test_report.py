"""`bedarmor reproduce` end to end on the tiny scale, its resumable stages, and report.html in a real
browser."""

import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from bedarmor.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out), "--scale", "tiny", "--quiet"]) == 0
    return out


def test_every_claim_has_a_computed_verdict_and_the_continuum_claims_hold(report):
    claims = pd.read_csv(report / "claims.csv", dtype={"id": str})
    assert list(claims["id"]) == ["1a", "1b", "2", "3a", "3b", "3c", "3d", "4", "4b", "5", "6", "7", "8"]
    assert (
        claims["verdict"].isin(["yes", "NO", "not judged"]).all() and claims["measured"].str.len().min() > 3
    )
    assert (claims.set_index("id").loc[["1b", "2", "8"], "verdict"] == "yes").all()  # independent of size
    # 1a by round 3's rule: the Table S1 runs' rapid rate rises 2.5x from 2.7 to 4.7 tau*_cs, under the 3x
    assert (
        claims.set_index("id").loc["1a", "verdict"] == "NO"
        and "2.50x" in claims.set_index("id").loc["1a", "why"]
    )
    assert "Arithmetic on the paper's numbers" in claims.set_index("id").loc["8", "claim"]
    assert (claims["scale"] == "tiny").all() and claims["source"].str.len().min() > 10
    assert claims.set_index("id").loc["4", "verdict"] in ("not judged", "NO")  # magnitudes not judged at tiny
    assert claims.set_index("id").loc["3d", "verdict"] == "not judged"  # 0.6 s cannot show a slow stage
    assert (report / "continuum" / "creep_sensitivity.csv").exists()
    for name in (
        "fig2A_dem_velocity_profiles.png",
        "fig2B_dem_msd_by_depth.png",
        "fig2C_dem_concentration_map.png",
        "fig2D_S4-S8C_concentration_maps.png",
        "fig3_armor_thickness_flux_collapse.png",
        "fig4BC_dem_snapshots.png",
        "fig4D_armor_thickness_dem_vs_model.png",
        "figS2D_apparent_diameters.png",
    ):
        assert (report / name).stat().st_size > 10_000, name
    for name in (
        "dem/u_top_0.05/armor.csv",
        "dem/u_top_0.08/kinematics/msd.nc",
        "dem/u_top_0.08/kinematics/com.csv",
        "images/detections.parquet",
        "settings.toml",
        "report.md",
    ):
        assert (report / name).exists(), name


def test_a_rerun_keeps_finished_stages(report, capsys):
    assert main(["reproduce", "--out", str(report), "--scale", "tiny", "--quiet"]) == 0
    assert capsys.readouterr().out.count("done before, kept") == 4


def test_a_rerun_at_another_scale_is_refused_in_one_sentence(report, capsys):
    assert main(["reproduce", "--out", str(report), "--scale", "small", "--quiet"]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1 and "scale: 'tiny' -> 'small'" in message and "--fresh" in message


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_report_html_renders_its_figures_and_claims_in_chromium(report, tmp_path):
    url = (report / "report.html").as_uri()
    dom = subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=5000",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    figures = int(re.search(r'data-figures="(\d+)"', dom).group(1))
    rendered = int(re.search(r'data-figures-rendered="(\d+)"', dom).group(1))
    assert figures >= 8 and rendered == figures
    assert len(re.findall(r"<tr class=\"(holds|fails|unjudged)\"", dom)) == 13
    assert "sensitivity to the estimated creep diffusivity" in dom
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={tmp_path / 'profile2'}",
            f"--screenshot={shot}",
            "--window-size=1200,2400",
            url,
        ],
        capture_output=True,
        timeout=120,
    )
    import imageio.v3 as iio

    image = iio.imread(shot)
    assert image.shape[0] >= 2000 and image.std() > 20  # a page with a table and plots, not a blank one


def test_stages_remember_their_inputs_and_fresh_clears_only_what_reproduce_wrote(tmp_path):
    from bedarmor.errors import InputError
    from bedarmor.report.reproduce import Stages, clear, first_difference

    stages = Stages(tmp_path)
    table = pd.DataFrame([{"id": "8", "holds": True, "verdict": "yes", "why": ""}])
    inputs = {"scale": "tiny", "runs": {"u_top_0.05": {"dt": 1e-5}}}
    assert not stages.done("field", inputs)
    stages.save("field", table, inputs)
    assert stages.done("field", inputs)
    changed = {"scale": "tiny", "runs": {"u_top_0.05": {"dt": 5e-6}}}
    with pytest.raises(InputError, match=r"runs.u_top_0.05.dt: 1e-05 -> 5e-06"):
        stages.done("field", changed)
    assert first_difference(inputs, inputs) == ""
    (tmp_path / "fig1.png").write_bytes(b"x")
    (tmp_path / "my_notes.txt").write_text("keep me")
    clear(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my_notes.txt"]


def test_a_dem_folder_from_other_settings_is_refused(tmp_path, tiny_dem):
    from bedarmor.dem.batch import run_many
    from bedarmor.dem.settings import dem_config
    from bedarmor.errors import InputError

    config, out, _ = tiny_dem
    other = dem_config({"u_top": 0.05}, preset_name="tiny")
    with pytest.raises(InputError, match=r"u_top: 0.08 -> 0.05"):
        run_many([(other, out)], progress=False, parallel=False)
    run_many([(config, out)], progress=False, parallel=False)  # the same settings: kept, nothing rerun


def test_the_model_is_sampled_at_the_dem_times_even_where_they_nearly_meet_its_grid():
    """DEM times are steps x dt (0.25000000000000006 s); the model's grid has 0.25 s: one time, not two."""
    from bedarmor.report.dem import FAST, model_at_dem_times

    dem_times = np.arange(0, 500_001, 1000) * 1e-5
    metrics = model_at_dem_times(FAST, dem_times)
    assert np.all(np.diff(metrics.index.to_numpy()) > 0)
    assert np.interp(dem_times, metrics.index, metrics.index) == pytest.approx(dem_times, abs=1e-9)


def test_a_dem_folder_made_with_another_deck_is_refused(tmp_path, tiny_dem):
    import json

    from bedarmor.dem.run import check_same_config
    from bedarmor.errors import InputError

    config, out, _ = tiny_dem
    check_same_config(out, config)  # made by this version: fine
    copy = tmp_path / "old"
    copy.mkdir()
    (copy / "config.toml").write_text((out / "config.toml").read_text())
    (copy / "provenance.json").write_text(json.dumps({"bedarmor": "0.1.0"}))
    with pytest.raises(InputError, match="made by bedarmor 0.1.0 with other LAMMPS commands"):
        check_same_config(copy, config)
    made = json.loads((out / "provenance.json").read_text())
    (copy / "provenance.json").write_text(json.dumps({**made, "bedarmor": "0.1.0"}))
    check_same_config(copy, config)  # another version, the same deck: it may continue the run
    other = json.loads((out / "provenance.json").read_text())
    other["deck"] = "0" * 16
    (copy / "provenance.json").write_text(json.dumps(other))
    with pytest.raises(InputError, match="other LAMMPS commands"):
        check_same_config(copy, config)


def test_a_dem_folder_whose_config_file_differs_only_in_layout_is_kept(tmp_path, tiny_dem):
    """A config.toml written without a key that has a default (an older layout) is the same run."""
    from bedarmor.dem.run import check_same_config

    config, out, _ = tiny_dem
    copy = tmp_path / "run"
    copy.mkdir()
    text = "\n".join(
        line for line in (out / "config.toml").read_text().splitlines() if "dense_window" not in line
    )
    (copy / "config.toml").write_text(text + "\n")
    (copy / "provenance.json").write_text((out / "provenance.json").read_text())
    check_same_config(copy, config)


def _msd_with_exponents(shallow, deep, tracks=(9, 0, 9)):
    """A tiny MSD-by-depth dataset whose shallowest and deepest bins have the given local exponents at
    every lag (a middle bin without enough tracks)."""
    import xarray as xr

    lags = np.arange(1, 6) * 0.01
    alpha = np.array([[shallow] * 5, [1.0] * 5, [deep] * 5])
    msd = 1e-8 * (lags[None, :] / lags[-1]) ** alpha  # power laws of those exponents, grains that move
    return xr.Dataset(
        {
            "local_exponent": (("depth", "lag"), alpha),
            "msd": (("depth", "lag"), msd),
            "n_tracks": ("depth", np.array(tracks)),
        },
        coords={"depth": [0.001, 0.004, 0.007], "lag": lags},
    )


def test_claim_5_is_judged_on_the_dense_record_where_the_run_has_one():
    """The shortest lag from the dense record (made for short lags), the longest from the frames (the
    longer record); the frames' short-lag exponents stay beside; without a dense record the frames
    decide; a record without populated bins is not judged."""
    from bedarmor.dem.measurement import msd_record_numbers
    from bedarmor.dem.settings import dem_config
    from bedarmor.report import verdicts

    config = dem_config(preset_name="column")
    frames, dense = _msd_with_exponents(1.1, 0.9), _msd_with_exponents(1.45, 0.5)
    chosen = msd_record_numbers(frames, dense, config)
    assert chosen["msd_hz"] == pytest.approx(100.0)
    assert chosen["alpha_shallow_short"] == pytest.approx(1.45)
    assert chosen["depth_deep"] == pytest.approx(0.007)
    assert chosen["frames_alpha_shallow_short"] == pytest.approx(1.1)
    assert chosen["alpha_deep_long"] == pytest.approx(0.9)  # the longest lags: the frames (longer)
    assert (
        verdicts.msd_regimes(
            chosen["alpha_shallow_short"], chosen["alpha_deep_short"], chosen["alpha_deep_long"]
        ).holds
        is True
    )
    assert verdicts.msd_regimes(1.1, 0.9, 0.9).holds is False  # the frames' own short lag: not advective
    alone = msd_record_numbers(frames, None, config)
    assert alone["msd_hz"] == pytest.approx(20.0) and alone["alpha_shallow_short"] == pytest.approx(1.1)
    empty = msd_record_numbers(frames, _msd_with_exponents(1.5, 0.5, tracks=(1, 1, 1)), config)
    assert np.isnan(empty["alpha_shallow_short"])
    assert verdicts.msd_regimes(empty["alpha_shallow_short"], 0.5, 0.9).holds is None
