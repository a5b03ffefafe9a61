"""The index-matched look (issue 34 part 7): each of its effects is in the rendered frame, measured
against the renderer's own model (independent of the detector)."""

import numpy as np
import pandas as pd
import pytest

from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.render import SHEET_INDEX_MATCHED, Look, illumination, render

CAL = Calibration(px_per_mm=20.0, bottom_row=199.5)
SHAPE = (200, 400)


def sphere(x, z, y, d=3e-3, frame=0):
    return pd.DataFrame(
        {
            "frame": [frame],
            "t": [0.0],
            "x": [x],
            "y": [y],
            "z": [z],
            "d": [d],
            "species": ["large"],
            "particle": [1],
        }
    )


def test_the_stripes_grow_with_depth_to_the_deep_amplitude():
    look = Look.index_matched()
    light = illumination(SHAPE, Look(stripes=look.stripes, stripes_deep=look.stripes_deep, stripe_angle=3.0))
    top, bottom = light[0], light[-1]
    assert (top.max() - top.min()) / 2 == pytest.approx(look.stripes, rel=0.05)
    assert (bottom.max() - bottom.min()) / 2 == pytest.approx(look.stripes_deep, rel=0.05)
    along_x, along_z = np.std(light[100, :]), np.std(light[100:110, 200])  # near-vertical: they vary along x
    assert along_z < 0.1 * along_x


@pytest.mark.parametrize("offset, darkness", [(0.0, 1.0), (1.5e-3, 0.5), (1.5e-3 + 7.4e-5, 0.0)])
def test_a_grain_darkens_by_the_share_of_the_sheet_it_fills(offset, darkness):
    """A 3-mm sphere centred on a sheet 0.15 mm thick fills it (full contrast at its centre); one whose
    pole lies on the sheet's mid-plane fills half of it there; one that only touches the sheet, none."""
    look = Look(contrast=0.5, blur=0.0, partial_cuts=True)
    images, _ = render(
        sphere(0.01, 0.005, 0.0 + offset), 0.0, CAL, SHAPE, look=look, thickness=SHEET_INDEX_MATCHED
    )
    column, row = CAL.to_pixels(np.array([0.01]), np.array([0.005]))
    centre = images[0][int(round(row[0])), int(round(column[0]))]
    assert 1 - centre == pytest.approx(0.5 * darkness, abs=0.02)


def test_without_partial_cuts_every_cut_disk_is_as_dark_as_the_contrast():
    look = Look(contrast=0.5, blur=0.0)
    images, _ = render(sphere(0.01, 0.005, 1.5e-3), 0.0, CAL, SHAPE, look=look, thickness=SHEET_INDEX_MATCHED)
    column, row = CAL.to_pixels(np.array([0.01]), np.array([0.005]))
    assert images[0][int(round(row[0])), int(round(column[0]))] == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize("offset", [0.0, 0.8e-3, 1.3e-3])
def test_the_truth_disk_is_where_the_grain_is_half_as_dark_as_a_whole_one(offset):
    """The truth's d of a partly cut grain (`half_dark_diameter`) is read off the rendered frame: along a
    row through the centre, darkness falls to half the whole grain's at d / 2 from it."""
    look = Look(contrast=0.5, blur=0.0, partial_cuts=True)
    images, truth = render(
        sphere(0.01, 0.005, offset), 0.0, CAL, SHAPE, look=look, thickness=SHEET_INDEX_MATCHED
    )
    column, row = CAL.to_pixels(np.array([0.01]), np.array([0.005]))
    line = 1 - images[0][int(round(row[0])), :] / 1.0  # darkness along the row (lighting is flat)
    half = np.flatnonzero(line >= 0.25)  # at least half of the contrast 0.5
    measured = (half.max() - half.min() + 1) / CAL.px_per_m  # pixels at half darkness or more [m]
    assert truth["d"].iloc[0] == pytest.approx(measured, abs=1.5 / CAL.px_per_m)
    assert truth["d_cut"].iloc[0] >= truth["d"].iloc[0]


def test_a_cut_that_never_fills_half_the_sheet_has_no_truth_disk():
    d, thickness = 3e-3, SHEET_INDEX_MATCHED
    from bedarmor.imaging.render import half_dark_diameter

    assert half_dark_diameter(np.array([d]), np.array([d / 2 + 1e-6]), thickness)[0] == 0.0
    centred = half_dark_diameter(np.array([d]), np.array([0.0]), thickness)[0]
    assert centred == pytest.approx(2 * np.sqrt((d / 2) ** 2 - (thickness / 4) ** 2))


def test_images_render_draws_the_index_matched_look_with_the_papers_sheet(tmp_path):
    """`images render --look index-matched` without --thickness cuts with the paper's d/10 sheet (its
    truth has d_cut beside the half-dark d); --thickness 0 gives plane cuts (no d_cut)."""
    from bedarmor.cli import main

    grains = pd.concat([sphere(0.01, 0.005, 0.0), sphere(0.02, 0.005, 1.2e-3).assign(particle=2)])
    grains.to_parquet(tmp_path / "grains.parquet", index=False)
    base = ["images", "render", str(tmp_path / "grains.parquet"), "--y0", "0", "--shape", "200", "400"]
    calibration = ["--px-per-mm", "20", "--bottom-row", "199.5", "--look", "index-matched"]
    assert main([*base, *calibration, "-o", str(tmp_path / "sheet")]) == 0
    truth = pd.read_parquet(tmp_path / "sheet" / "truth.parquet").set_index("particle")
    assert truth.loc[2, "d"] < truth.loc[2, "d_cut"] < 3e-3  # the off-centre grain: a partial cut
    assert main([*base, *calibration, "--thickness", "0", "-o", str(tmp_path / "plane")]) == 0
    assert "d_cut" not in pd.read_parquet(tmp_path / "plane" / "truth.parquet")
