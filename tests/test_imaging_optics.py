"""Sizes and centres that do not depend on the optics: the detector on a grid of looks (blur, halo,
partial index matching, noise), and the edge model against exact blurred disks."""

import numpy as np
import pandas as pd
import pytest
from scipy import ndimage

from bedarmor.imaging import classify as cl
from bedarmor.imaging import edges, score
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.detect import detect_frame
from bedarmor.imaging.pipeline import detections_table, settings_for
from bedarmor.imaging.render import Look, look_grid, render

CAL = Calibration(px_per_mm=20.0, bottom_row=330.0)
SHAPE = (340, 1200)
CENTRE_GOAL = {"clean": 0.1, "realistic": 0.2, "hard": 0.35}  # small-grain centre RMS [px], issue 12


def centre_goal(name, look):
    """The issue's goal for the look (0.35 px up to sigma 1.6 px); beyond it, where the issue sets none,
    0.35 px scaled as the Cramer-Rao bound of an edge's position scales with the blur, sqrt(sigma)."""
    return CENTRE_GOAL.get(name, 0.35 * np.sqrt(max(look.blur / 1.6, 1.0)))


@pytest.fixture(scope="module")
def bed(tiny_dem):
    config, _, frames = tiny_dem
    return config, frames[~frames["driven"] & frames["frame"].isin([20, 24, 28])]


def detect_rendered(bed, look):
    """(truth, detections as a ParticleTable) of three frames rendered with `look`."""
    config, particles = bed
    images, truth = render(particles, config.width_y / 2, CAL, SHAPE, look=look, x_period=config.length_x)
    settings = settings_for(CAL)
    threshold = cl.default_threshold(0.4 / CAL.px_per_m)
    tables = []
    for number, image in zip(sorted(truth["frame"].unique()), images):
        found = detect_frame(image, settings)
        tables.append(detections_table(found, int(number), float(number), CAL, threshold))
    table = pd.concat(tables, ignore_index=True)
    table.attrs["species_threshold"] = threshold
    return truth, table


@pytest.mark.parametrize("name, look", list(look_grid().items()))
def test_sizes_centres_and_phi_l_hold_on_every_look(bed, name, look):
    truth, found = detect_rendered(bed, look)
    scores, _, _ = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, 4.0)
    assert scores["n_truth"] > 600
    assert scores["recall"] >= 0.98 and scores["precision"] >= 0.98
    assert abs(scores["diameter_bias_px"]) <= 0.2
    assert scores["diameter_rms_px"] <= 0.5
    assert scores["small_centre_rms_px"] <= centre_goal(name, look)
    phi_rms, _ = score.concentration_rms(
        found, truth, CAL, SHAPE, 7.5e-4, cut_threshold=found.attrs["species_threshold"]
    )
    assert phi_rms <= 0.05


def test_the_old_half_level_edge_fails_on_these_looks(bed):
    """The grid can fail: with the edge correction switched off, the hard look's sizes are biased."""
    truth, found = detect_rendered(bed, Look.hard())
    scores, _, _ = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, 4.0)
    config, particles = bed
    images, _ = render(particles, config.width_y / 2, CAL, SHAPE, look=Look.hard(), x_period=config.length_x)
    raw = detect_frame(images[0], settings_for(CAL), edge=edges.EdgeModel())  # no correction
    frame0 = truth[truth["frame"] == truth["frame"].min()]
    uncorrected, _, _ = score.detection_scores(
        frame0, raw.assign(frame=frame0["frame"].iloc[0]), SHAPE, CAL.px_per_m, 4.0
    )
    assert uncorrected["diameter_bias_px"] < -0.3 < scores["diameter_bias_px"]


def supersampled_disk_profile(radius, sigma, halo, halo_width, rho, factor=8):
    """Radial profile of a disk (+ halo) drawn on a fine grid and blurred by ndimage (independent of
    edges.blurred_disk)."""
    half = int(radius + 8 * sigma + 8 * halo_width + 4)
    step = 1.0 / factor
    coords = (np.arange(-half * factor, half * factor) + 0.5) * step
    x, y = np.meshgrid(coords, coords)
    r = np.hypot(x, y)
    u = np.where(r < radius, 1.0, -halo * np.exp(-(r - radius) / halo_width))
    blurred = ndimage.gaussian_filter(u, sigma * factor)
    row = blurred[half * factor]  # the profile along +x from the centre
    return np.interp(rho, coords, row)


@pytest.mark.parametrize("radius, sigma, halo", [(6.0, 1.0, 0.0), (15.0, 2.0, 0.0), (10.0, 1.5, 0.5)])
def test_blurred_disk_matches_a_supersampled_blurred_disk(radius, sigma, halo):
    rho = np.linspace(0.5 * radius, radius + 6, 25)
    exact = edges.blurred_disk(rho, radius, sigma, halo, 2.0)
    brute = supersampled_disk_profile(radius, sigma, halo, 2.0, rho)
    assert np.max(np.abs(exact - brute)) < 5e-3  # the fine grid draws the disk to 1/8 px


def test_radius_offsets_follow_the_curvature_law_and_vanish_on_a_sharp_edge():
    measured, offset, straight = edges.offset_table(2.0, 0.0, 1.0)
    assert straight == pytest.approx(0.0, abs=1e-9)  # a straight, halo-free edge is found where it is
    large = measured > 30
    assert offset[large] == pytest.approx(2.0**2 / (2 * measured[large]), abs=0.02)  # sigma^2 / 2R
    sharp_measured, sharp_offset, _ = edges.offset_table(0.3, 0.0, 1.0)
    assert np.max(np.abs(sharp_offset[sharp_measured > 4])) < 0.02
    _, _, with_halo = edges.offset_table(1.0, 0.5, 1.5)
    assert with_halo > 0.1  # a bright rim pulls the crossing inward, and the table puts it back


def test_the_edge_fit_recovers_blur_and_halo_from_a_model_profile():
    truth = dict(g_in=0.95, g_out=0.02, x0=0.3, sigma=1.4, halo=0.4, halo_width=1.8)
    esf = edges.blurred_edge(edges.OFFSETS, *truth.values())
    fitted = edges.fit_edge(esf, np.full(50, 15.0))
    assert fitted.x0 == pytest.approx(0.3, abs=1e-3)
    assert fitted.sigma == pytest.approx(1.4, abs=1e-3)
    assert fitted.halo == pytest.approx(0.4, abs=1e-2)
    assert fitted.grains == 50
    assert edges.fit_edge(None, np.array([])).corrected_radius(10.0) == 10.0  # nothing measured: no change


def test_isolated_disk_centres_sit_between_the_cramer_rao_bound_and_three_times_it():
    """On shot noise alone the bound is the floor: the detector cannot beat it, and is held within 3x."""
    look = Look(blur=1.0, photons=400.0, contrast=0.8)
    rng = np.random.default_rng(4)
    columns = np.arange(40, 1160, 40) + rng.uniform(-0.5, 0.5, 28)
    rows = np.full(28, 60.0) + rng.uniform(-0.5, 0.5, 28)
    calibration = Calibration(px_per_mm=20.0, bottom_row=120.0)
    x, z = calibration.to_metres(columns, rows)
    radius = 12.0
    errors = []
    for seed in range(4):
        section = pd.DataFrame({"x": x, "z": z, "d": 2 * radius / calibration.px_per_m})
        from bedarmor.imaging.render import render_frame

        image = render_frame(section, calibration, (120, 1200), look, seed=seed)
        found = detect_frame(image, settings_for(calibration))
        truth = pd.DataFrame({"column": columns, "row": rows, "d": section["d"], "frame": 0})
        _, matches, _ = score.detection_scores(truth, found.assign(frame=0), (120, 1200), 2e4, 4.0)
        errors.append(np.hypot(matches["dx"], matches["dy"]))
    rms = float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))
    bound = score.centre_crb(look, radius)
    assert bound < rms < 3 * bound


def render_index_matched(bed, sheet, seed):
    """(images, truth) of the bed's frames in the index-matched look, a sheet `sheet` [m] thick, its
    lighting and noise drawn from `seed`."""
    config, particles = bed
    return render(
        particles,
        config.width_y / 2,
        CAL,
        SHAPE,
        look=Look.index_matched(),
        thickness=sheet,
        x_period=config.length_x,
        seed=seed,
    )


def index_matched_scores(bed, thickness, seed=0):
    """Scores of the index-matched look's three frames (`render.SHEET_INDEX_MATCHED` or a thin sheet),
    its lighting (gradient, stripes' phase) and noise drawn from `seed`."""
    from bedarmor.imaging.render import SHEET_INDEX_MATCHED

    images, truth = render_index_matched(bed, SHEET_INDEX_MATCHED if thickness else 0.0, seed)
    settings, threshold = settings_for(CAL), cl.default_threshold(0.4 / CAL.px_per_m)
    tables = [
        detections_table(detect_frame(image, settings), int(n), float(n), CAL, threshold)
        for n, image in zip(sorted(truth["frame"].unique()), images)
    ]
    scores, _, _ = score.detection_scores(
        truth, pd.concat(tables, ignore_index=True), SHAPE, CAL.px_per_m, 4.0
    )
    return scores


def test_the_index_matched_look_without_partial_cuts_meets_the_issues_targets(bed):
    """Issue 34 part 7's targets (F1 >= 0.98, small-grain centre RMS <= 0.35 px, diameter RMS <= 0.5 px)
    on the index-matched look with a thin sheet (measured 1.000, 0.279, 0.286 px)."""
    s = index_matched_scores(bed, thickness=False)
    assert s["f1"] >= 0.98 and s["small_centre_rms_px"] <= 0.35 and s["diameter_rms_px"] <= 0.5


TEN_FRAMES = [
    10,
    13,
    16,
    19,
    20,
    22,
    24,
    26,
    28,
    30,
]  # about 2,400 grains: an RMS that one bad fit does not move


@pytest.fixture(scope="module")
def ten_frames(tiny_dem):
    config, _, frames = tiny_dem
    return config, frames[~frames["driven"] & frames["frame"].isin(TEN_FRAMES)]


@pytest.mark.parametrize("seed, centre, diameter", [(0, 0.335, 0.46), (1, 0.295, 0.46), (3, 0.34, 0.45)])
def test_the_index_matched_look_with_the_papers_sheet_holds_its_measured_figures(
    ten_frames, seed, centre, diameter
):
    """With the paper's d/10 sheet (faint polar cuts), on ten frames under three lightings: the issue's
    targets (F1 >= 0.98, centres <= 0.35 px, diameters <= 0.5 px) and the figures measured (lighting 0:
    0.995, 0.326 px, 0.442 px; lighting 1: 0.996, 0.285, 0.449; lighting 3, the deepest stripes at the
    bottom: 0.996, 0.331, 0.438), held to them so that a loss shows. Lighting 3's centres were 0.366 px
    until the stripes' residue bridged the 1-px bins that hold little fluid (`background.bridged`).
    Three frames, as this test had before, are too few: one or two bad fits moved their diameter RMS
    by 0.06-0.12 px between versions that ten frames rank the other way. Lighting 1 (a bed lit brighter
    below) gave F1 0.89 and centres 1.05 px until the stripes' direction was read over the fluid only
    (`background.stripe_weight`); its diameters were 0.520 px until the fluid level of a grain's edge
    was read only on rays that end in fluid (`detect.fluid_floor`, tests/test_crowded_edges.py)."""
    s = index_matched_scores(ten_frames, thickness=True, seed=seed)
    assert s["f1"] >= 0.98
    assert s["small_centre_rms_px"] <= centre and s["diameter_rms_px"] <= diameter


@pytest.mark.parametrize("seed", [1, 5])
def test_the_background_follows_deep_stripes_over_a_bed_lit_brighter_below(bed, seed):
    """B against the renderer's own lighting (blurred by the PSF, up to its overall level) on lightings
    whose bed is brighter below: 2.8 and 2.9 % RMS on this frame (21 % under lighting 1 when the stripes'
    direction was read over the whole block B, whose fill across the bed has no coherent detail there,
    so no stripe was found)."""
    from bedarmor.imaging import background as bg
    from bedarmor.imaging.detect import detect_in_record
    from bedarmor.imaging.render import SHEET_INDEX_MATCHED, illumination

    config, particles = bed
    look = Look.index_matched()
    images, _ = render_index_matched((config, particles[particles["frame"] == 20]), SHEET_INDEX_MATCHED, seed)
    _, _, blocks = detect_in_record(images[0], settings_for(CAL))
    ratio = bg.upsampled(blocks, SHAPE) / ndimage.gaussian_filter(illumination(SHAPE, look, seed), look.blur)
    assert np.sqrt(np.mean((ratio / np.median(ratio) - 1) ** 2)) < 0.04


@pytest.mark.parametrize("radius", [4.5, 6.0, 8.0, 15.0, 22.0])
def test_radial_symmetry_candidates_sit_on_the_disk_not_two_pixels_off(radius):
    """A blurred disk's candidate lies within 0.65 px of its centre at every probe radius: the response's
    box passes of an even width shifted it by one reduced pixel (2 px, down and right) until their two
    passes were offset against each other; the peak is then placed by a parabola."""
    from bedarmor.imaging.detect import DetectorSettings, candidates, radial_symmetry

    rows, cols = np.mgrid[0:84, 0:84]
    for cx, cy in [(40.3, 41.7), (39.8, 40.2), (41.1, 39.4)]:
        disk = ((cols - cx) ** 2 + (rows - cy) ** 2 < radius**2).astype(float)
        response, radii = radial_symmetry(ndimage.gaussian_filter(disk, 1.0), DetectorSettings(4, 30))
        found = candidates(response, radii)
        assert np.min(np.hypot(found[:, 0] - cx, found[:, 1] - cy)) < 0.65


@pytest.mark.parametrize("inner, outer", [(1.0, 1.5), (3.5, 0.0), (-1.5, 0.0)])
def test_an_edge_profile_outside_the_models_range_gives_no_correction_not_a_crash(inner, outer):
    """`images detect` on an 8-bit index-matched record whose bright stripes clip at 255 once ended in
    scipy's "Initial guess is outside of provided bounds": the frame's edge profile had levels the
    edge model's fit does not allow. Such a profile now gives no radius correction."""
    esf = np.where(edges.OFFSETS < 0, inner, outer).astype(float)
    fitted = edges.fit_edge(esf, np.full(50, 15.0))
    assert fitted.grains == 0 and fitted.corrected_radius(10.0) == 10.0


def test_an_arc_sample_is_the_mean_of_three_points_one_pixel_apart_along_its_circle():
    """On a plane g = a + b x + c y the three points at angles theta and theta +- 1/r about (cx, cy)
    average to a + b cx + c cy + r (1 + 2 cos(1/r)) / 3 (b cos theta + c sin theta); off the image: -1."""
    from bedarmor.imaging.detect import arc_sample

    rows, cols = np.mgrid[0:80, 0:90].astype(np.float64)
    a, b, c, cx, cy = 0.2, 0.013, -0.007, 41.3, 38.6
    plane = a + b * cols + c * rows
    for r, theta in [(5.0, 0.3), (12.5, 2.0), (20.0, -1.1)]:
        shrink = (1 + 2 * np.cos(1 / r)) / 3
        expected = a + b * cx + c * cy + r * shrink * (b * np.cos(theta) + c * np.sin(theta))
        got = arc_sample(plane, cx, cy, r, np.cos(theta), np.sin(theta))
        assert got == pytest.approx(expected, abs=1e-9)
    assert arc_sample(plane, 2.0, 2.0, 5.0, -1.0, 0.0) == -1.0
