"""A grain's edge in a dense bed: the fluid level its rays are read against is taken only where a ray
ends in fluid, not on a neighbour's blur (issue 34 part 7)."""

import numpy as np
import pytest
from scipy import ndimage

from bedarmor.imaging.detect import DetectorSettings, detect_frame
from bedarmor.imaging.edges import EdgeModel

RADIUS, BLUR = 15.0, 1.6  # px: a small grain at 20 px/mm, the index-matched look's point-spread


def grain_map(gap=None):
    """A blurred grain map (1 in a grain, 0 in fluid) of one grain, ringed by six of its size `gap` px
    apart (None: alone); and the centre grain's (column, row)."""
    rows, columns = np.mgrid[0:200, 0:200].astype(float)
    centres = [(100.3, 99.6)]
    if gap is not None:
        angles = np.arange(6) * np.pi / 3 + 0.2
        reach = 2 * RADIUS + gap
        centres += [(100.3 + reach * np.cos(a), 99.6 + reach * np.sin(a)) for a in angles]
    sharp = np.zeros(rows.shape)
    for cx, cy in centres:
        sharp = np.maximum(sharp, np.clip(RADIUS + 0.5 - np.hypot(columns - cx, rows - cy), 0, 1))
    return ndimage.gaussian_filter(sharp, BLUR).astype(np.float32), centres[0]


def centre_grains_radius(gap):
    grain, (cx, cy) = grain_map(gap)
    found = detect_frame(None, DetectorSettings(10, 20), grain=grain, edge=EdgeModel())  # no correction
    k = np.argmin(np.hypot(found["column"] - cx, found["row"] - cy))
    assert np.hypot(found["column"][k] - cx, found["row"][k] - cy) < 0.05
    return found["radius"][k]


@pytest.mark.parametrize("gap", [3.0, 4.0, 5.0])
def test_neighbours_a_few_pixels_away_do_not_pull_an_edge_inward(gap):
    """Ringed by six neighbours 3-5 px away, a grain's radius is its radius alone to within 0.1 px
    (0.03-0.07 measured). While the fluid was read 4 px outside on every ray, whatever a neighbour's blur
    left there, the ring moved it inward by 0.16-0.39 px; in the index-matched small bed that was an
    inward diameter bias of 0.35 px for touching grains and 0.16 px over all."""
    assert abs(centre_grains_radius(gap) - centre_grains_radius(None)) < 0.1
