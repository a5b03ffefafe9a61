"""Size classification of laser-sheet cuts (docs/imaging.md).

The paper's fixed threshold (1.38 mm) classifies 39 % of small-grain cuts, 56 % of their area, as
large (`measure.stereology`). The default here puts the threshold just above d_s (by `margin`
times the diameter error), so that phi_l can be corrected for the known area fraction of large
cuts that fall below it.
"""

from bedarmor.errors import InputError
from bedarmor.measure.particles import PAPER_THRESHOLD, assign_species
from bedarmor.physics import D_SMALL


def default_threshold(diameter_error, d_small=D_SMALL, margin=3.0):
    """d_s plus `margin` standard errors of the measured diameter [m]: no small cut should exceed it."""
    return d_small + margin * diameter_error


def check_threshold(threshold, d_small, d_large):
    """Raise InputError unless the species threshold [m] lies between d_small / 3 and d_large: above
    d_large every cut reads small, far below d_small nearly every cut large (a threshold typed in mm)."""
    if not d_small / 3 <= threshold <= d_large:
        raise InputError(
            f"--threshold {threshold:g} m lies outside {d_small / 3:g}-{d_large:g} m (d_s / 3 to d_l), where "
            "it would put nearly every grain in one species; it is an apparent diameter in metres (the "
            "paper's 1.38 mm is 1.38e-3)."
        )


def classify(d, threshold=None, diameter_error=0.0, d_small=D_SMALL):
    """Species of apparent diameters d [m]: by `threshold` [m], default d_s + 3 x diameter_error."""
    return assign_species(d, default_threshold(diameter_error, d_small) if threshold is None else threshold)


__all__ = ["PAPER_THRESHOLD", "check_threshold", "classify", "default_threshold"]
