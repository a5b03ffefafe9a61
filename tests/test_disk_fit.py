"""Centres fitted to a grain's whole edge (`disk_fit`), against disks drawn with known centres."""

import numpy as np
import pandas as pd
import pytest
from scipy import ndimage

from bedarmor.imaging import score
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.detect import detect_frame
from bedarmor.imaging.disk_fit import edge_fit_centres, fitted_centres
from bedarmor.imaging.pipeline import settings_for
from bedarmor.imaging.render import Look, render_frame


def grain_map(shape, circles, blur, supersample=8):
    """An exact grain map (1 inside the disks, 0 outside; pixel-averaged, then blurred)."""
    rows, cols = shape
    yy, xx = (np.mgrid[0 : rows * supersample, 0 : cols * supersample] + 0.5) / supersample - 0.5
    inside = np.zeros(yy.shape, bool)
    for cx, cy, r in circles:
        inside |= (xx - cx) ** 2 + (yy - cy) ** 2 < r * r
    g = inside.reshape(rows, supersample, cols, supersample).mean(axis=(1, 3))
    return ndimage.gaussian_filter(g, blur)


def test_a_blurred_disk_and_its_touching_neighbour_give_their_centres():
    """Noise-free: the fit finds both centres of two touching disks, from starts 0.6 px off."""
    circles = np.array([[40.3, 30.7, 12.0], [64.3, 30.7, 12.0]])
    g = grain_map((60, 100), circles, 1.6)
    start = circles + np.array([[0.6, -0.4, 0.0], [-0.5, 0.5, 0.0]])
    found = edge_fit_centres(g, start, 1.6)
    assert np.abs(found - circles[:, :2]).max() < 0.03


def test_a_background_residue_across_the_grain_is_not_a_shift():
    """A ramp the background estimate left (10 % of the contrast across the grain, in and out) leaves the
    centre where it is: the levels carry planes."""
    circle = np.array([[50.2, 40.6, 14.0]])
    rows, cols = np.mgrid[0:80, 0:100]
    g = grain_map((80, 100), circle, 1.6) + 0.1 * (cols - 50) / 14 - 0.05 * (rows - 40) / 14
    found = edge_fit_centres(g, circle + np.array([[0.5, 0.5, 0.0]]), 1.6)
    assert np.abs(found - circle[:, :2]).max() < 0.05


def test_the_fit_averages_noise_better_than_rays_on_a_starved_low_contrast_frame():
    """Isolated disks at contrast 0.5, 1.6 px blur and 100 photons: the centres with centre_fit have a
    smaller RMS error than the ray fit alone (measured 0.159 against 0.187 px; held to 10 % less),
    and stay above the Cramer-Rao bound."""
    look = Look(blur=1.6, photons=100.0, contrast=0.5, read_noise=3 / 140)
    rng = np.random.default_rng(5)
    calibration = Calibration(px_per_mm=20.0, bottom_row=120.0)
    columns = np.arange(40, 1160, 40) + rng.uniform(-0.5, 0.5, 28)
    rows = np.full(28, 60.0) + rng.uniform(-0.5, 0.5, 28)
    x, z = calibration.to_metres(columns, rows)
    section = pd.DataFrame({"x": x, "z": z, "d": 2 * 12.0 / calibration.px_per_m})
    truth = pd.DataFrame({"column": columns, "row": rows, "d": section["d"], "frame": 0})
    rms = {}
    for fit in (False, True):
        errors = []
        for seed in range(4):
            image = render_frame(section, calibration, (120, 1200), look, seed=seed)
            found = detect_frame(image, settings_for(calibration, centre_fit=fit))
            _, matches, _ = score.detection_scores(truth, found.assign(frame=0), (120, 1200), 2e4, 4.0)
            errors.append(np.hypot(matches["dx"], matches["dy"]))
        rms[fit] = float(np.sqrt(np.mean(np.concatenate(errors) ** 2)))
    assert score.centre_crb(look, 12.0) < rms[True] < 0.9 * rms[False]


def test_no_circles_no_centres():
    assert fitted_centres(np.zeros((20, 20)), np.empty((0, 3)), 1.0).shape == (0, 2)


def test_a_fit_that_fails_keeps_the_ray_centre():
    """On a flat map (no edge at all) the fit's levels collapse (inside no darker than outside): the
    ray fit's centre is kept, not a wandering one."""
    start = np.array([[33.0, 30.0, 10.0]])
    found = edge_fit_centres(np.zeros((60, 60)), start, 1.0)
    assert found[0] == pytest.approx(start[0, :2])
