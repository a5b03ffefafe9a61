"""A grain cut near its pole by a thick laser sheet is measured where it is half as dark as a whole grain
(its truth, `render.half_dark_diameter`), not half as dark as itself (issue 34 part 7)."""

import numpy as np
import pytest

from bedarmor.imaging.detect import refine_all

CONTRAST = 0.5  # the index-matched look's: a whole grain passes half the fluid's light


def cut_grain_map(shape, cx, cy, sphere_r, offset, sheet, b_error=0.0):
    """Grain map of a sphere (radius sphere_r [px], centre `offset` px from the sheet's mid-plane) in a
    sheet `sheet` px thick: the share of the sheet its chord fills at each pixel, read through a
    background B too bright by b_error (g + (1 - c g) e / c)."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    chord = np.sqrt(np.clip(sphere_r**2 - (cols - cx) ** 2 - (rows - cy) ** 2, 0, None))
    share = np.clip((0.5 * sheet - offset + chord) / sheet, 0, 1) * (chord > 0)
    return share + (1 - CONTRAST * share) * b_error / CONTRAST


def measured_radius(grain, cx, cy, start, contrast):
    found = refine_all(grain, np.array([[cx + 0.4, cy - 0.3, start]]), 48, 10, 2.0, 40.0, contrast)
    assert found[0, 3] > 0
    return found[0, 2]


@pytest.mark.parametrize("b_error", [0.0, 0.04, -0.03])
def test_a_faint_cut_is_measured_at_half_a_whole_grain(b_error):
    """Sphere radius 12 px, 11.25 px off a 3-px sheet (the paper's d/10 at 20 px/mm): it is at most 0.75
    as dark as a whole grain, half as dark at r = sqrt(12^2 - 11.25^2) = 4.18 px. Its own half-darkness
    lies at 5.2 px: the interior's level (contrast unknown) finds that, the frame's contrast finds
    4.18 px through B's error."""
    cx, cy, truth = 40.2, 39.7, np.sqrt(12**2 - 11.25**2)
    grain = cut_grain_map((80, 80), cx, cy, 12.0, 11.25, 3.0, b_error)
    assert measured_radius(grain, cx, cy, 4.0, CONTRAST) == pytest.approx(truth, abs=0.1)
    assert measured_radius(grain, cx, cy, 4.0, 0.0) > truth + 0.8


@pytest.mark.parametrize("b_error", [0.04, -0.03])
def test_a_whole_section_is_measured_alike_either_way(b_error):
    """A grain cut through its middle (whole darkness inside, a sharp edge at 12 px): both levels cancel
    B's error, so the frame's contrast changes nothing."""
    cx, cy = 40.2, 39.7
    grain = cut_grain_map((80, 80), cx, cy, 12.0, 0.0, 0.5, b_error)
    with_contrast = measured_radius(grain, cx, cy, 11.0, CONTRAST)
    assert with_contrast == pytest.approx(measured_radius(grain, cx, cy, 11.0, 0.0), abs=1e-9)
    assert with_contrast == pytest.approx(12.0, abs=0.25)


def test_a_faint_cuts_centre_is_read_at_its_own_half_darkness_where_its_edge_is_steepest():
    """The same cut (blurred by 1.6 px): without noise both the sized circle (columns 0-1) and the
    centre at its own half darkness (5-6) sit within 0.02 px of the truth; under pixel noise of 0.15
    the latter scatters less (measured over 60 draws: 0.52 px against 0.69 px), so it is the centre."""
    from scipy import ndimage

    cx, cy = 40.2, 39.7
    blurred = ndimage.gaussian_filter(cut_grain_map((80, 80), cx, cy, 12.0, 11.25, 3.0, 0.0), 1.6)
    start = np.array([[cx + 0.4, cy - 0.3, 4.0]])
    exact = refine_all(blurred, start, 48, 10, 2.0, 40.0, CONTRAST)[0]
    assert np.hypot(exact[0] - cx, exact[1] - cy) < 0.02 and np.hypot(exact[5] - cx, exact[6] - cy) < 0.02
    rng = np.random.default_rng(0)
    sized, own = [], []
    for _ in range(60):
        noisy = blurred + rng.normal(0, 0.15, blurred.shape)
        found = refine_all(noisy, start, 48, 10, 2.0, 40.0, CONTRAST)[0]
        if found[3] > 0:
            sized.append(np.hypot(found[0] - cx, found[1] - cy))
            own.append(np.hypot(found[5] - cx, found[6] - cy))
    assert len(own) >= 50
    assert np.sqrt(np.mean(np.square(own))) < 0.85 * np.sqrt(np.mean(np.square(sized)))
