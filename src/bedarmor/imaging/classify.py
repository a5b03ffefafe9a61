"""Size classification of laser-sheet cuts, and the stereology behind it (docs/imaging.md).

A sheet cuts a sphere of radius R at a distance y uniform in [0, R] from its centre, showing a
disk of apparent diameter 2 sqrt(R^2 - y^2). So a small grain never looks larger than d_s, but a
large grain cut near its pole looks small. The paper's fixed threshold (1.38 mm) classifies 39 %
of small-grain cuts, 56 % of their area, as large. The default here puts the threshold just above
d_s (by `margin` times the diameter error) and corrects phi_l for the known area fraction of large
cuts that fall below it.
"""

import math

import numpy as np

from bedarmor.measure.particles import PAPER_THRESHOLD, assign_species
from bedarmor.physics import D_LARGE, D_SMALL


def cut_number_fraction_below(d, threshold):
    """Fraction of random plane cuts of a sphere of diameter d that look smaller than threshold."""
    if threshold >= d:
        return 1.0
    return 1.0 - math.sqrt(1.0 - (threshold / d) ** 2)


def cut_area_fraction_below(d, threshold):
    """Fraction of the total cut area of a sphere of diameter d carried by cuts smaller than threshold."""
    if threshold >= d:
        return 1.0
    R = d / 2
    y = math.sqrt(R * R - threshold * threshold / 4)  # cuts farther than y from the centre look smaller
    return (R * R * (R - y) - (R ** 3 - y ** 3) / 3) / (2 * R ** 3 / 3)


def default_threshold(diameter_error, d_small=D_SMALL, margin=3.0):
    """d_s plus `margin` standard errors of the measured diameter [m]: no small cut should exceed it."""
    return d_small + margin * diameter_error


def classify(d, threshold=None, diameter_error=0.0, d_small=D_SMALL):
    """Species of apparent diameters d [m]: by `threshold` [m], default d_s + 3 x diameter_error."""
    return assign_species(d, default_threshold(diameter_error, d_small) if threshold is None else threshold)


def large_area_correction(threshold, d_large=D_LARGE):
    """Factor by which to divide the measured large-grain area: 1 - (large cut area below threshold)."""
    return 1.0 - cut_area_fraction_below(d_large, threshold)


def corrected_concentration(phi_measured, threshold, d_large=D_LARGE):
    """phi_l corrected for large cuts classified small (a threshold at or above d_s keeps small cuts small)."""
    return np.clip(np.asarray(phi_measured, float) / large_area_correction(threshold, d_large), 0.0, 1.0)


__all__ = ["PAPER_THRESHOLD", "classify", "corrected_concentration", "cut_area_fraction_below", "cut_number_fraction_below",
           "default_threshold", "large_area_correction"]
