"""Stereology of laser-sheet cuts: how plane sections of spheres look, and the phi_l correction.

A sheet cuts a sphere of radius R at a distance y uniform in [0, R] from its centre, showing a
disk of apparent diameter 2 sqrt(R^2 - y^2). A small grain never looks larger than d_s, but a
large grain cut near its pole looks small. With a species threshold at or above d_s, small cuts
stay small and the only error is the known share of large-grain cut area that falls below the
threshold, which `corrected_concentration` puts back (docs/imaging.md).
"""

import json
import math

import numpy as np

from bedarmor.errors import InputError
from bedarmor.physics import D_LARGE, D_SMALL


def cut_number_fraction_below(d, threshold):
    """Fraction of random plane cuts of a sphere of diameter d [m] that look smaller than threshold [m]."""
    if threshold >= d:
        return 1.0
    return 1.0 - math.sqrt(1.0 - (threshold / d) ** 2)


def cut_area_fraction_below(d, threshold):
    """Fraction of the total cut area of a sphere of diameter d [m] carried by cuts smaller than threshold
    [m]."""
    if threshold >= d:
        return 1.0
    R = d / 2
    y = math.sqrt(R * R - threshold * threshold / 4)  # cuts farther than y from the centre look smaller
    return (R * R * (R - y) - (R**3 - y**3) / 3) / (2 * R**3 / 3)


def large_area_correction(threshold, d_large=D_LARGE):
    """Share of the large grains' cut area that is classified large: 1 - (large cut area below threshold)."""
    return 1.0 - cut_area_fraction_below(d_large, threshold)


def check_threshold(threshold, d_small=D_SMALL):
    """The correction holds only for a threshold [m] at or above d_s [m] (no small cut looks large)."""
    if not threshold >= d_small:
        raise InputError(
            f"the cut correction needs a species threshold at or above d_s = {d_small:g} m "
            f"(got {threshold:g} m): below it small-grain cuts are counted as large."
        )


def corrected_concentration(phi_measured, threshold, d_small=D_SMALL, d_large=D_LARGE):
    """phi_l corrected for large cuts classified small: phi_measured / large_area_correction(threshold)."""
    check_threshold(threshold, d_small)
    return np.clip(np.asarray(phi_measured, float) / large_area_correction(threshold, d_large), 0.0, 1.0)


def grain_diameters(attrs):
    """(d_small, d_large) [m]: the true grain diameters image detections record in their attrs
    (`grain_diameters`), else the paper's 1.5 and 3 mm."""
    if "grain_diameters" in attrs:
        d_small, d_large = json.loads(attrs["grain_diameters"])
        return float(d_small), float(d_large)
    return D_SMALL, D_LARGE


def applicable_cut_threshold(attrs, threshold=None):
    """(threshold or None, why): the cut threshold for phi_l of a particle table with these attrs.

    Image detections record the threshold they were classified with (`species_threshold`); a new
    `threshold` [m] reclassifies them and replaces it. Tables without it (DEM grains, true
    species) get none. A threshold below d_s (`grain_diameters`) gets none either, with the reason.
    """
    if "species_threshold" not in attrs:
        return None, "not image detections"
    d_small = grain_diameters(attrs)[0]
    used = attrs["species_threshold"] if threshold is None else threshold
    if not used >= d_small:
        return (
            None,
            f"no cut correction: the threshold {used:g} m is below d_s = {d_small:g} m, where it does not "
            "hold",
        )
    return used, f"cut-corrected for threshold {used:g} m"
