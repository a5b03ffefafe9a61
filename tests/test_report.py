"""`bedarmor reproduce` end to end on the tiny scale, its resumable stages, and report.html in a real
browser."""

import re
import shutil
import subprocess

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
    assert list(claims["id"]) == ["1a", "1b", "2", "3a", "3b", "3c", "4", "5", "6", "7", "8"]
    assert claims["holds"].isin([True, False]).all() and claims["measured"].str.len().min() > 3
    assert (
        claims.set_index("id").loc[["1a", "1b", "2", "8"], "holds"].all()
    )  # the model and field scale do not depend on size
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
        "dem/u_top_0.08/msd.nc",
        "images/detections.parquet",
        "settings.toml",
        "report.md",
    ):
        assert (report / name).exists(), name


def test_a_rerun_keeps_finished_stages(report, capsys):
    assert main(["reproduce", "--out", str(report), "--scale", "tiny", "--quiet"]) == 0
    assert capsys.readouterr().out.count("done before, kept") == 4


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
    assert len(re.findall(r"<tr class=\"(holds|fails)\"", dom)) == 11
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
