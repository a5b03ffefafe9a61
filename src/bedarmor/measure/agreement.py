"""When do two measurements of the same thing agree? The rule of the DEM's validation checks.

The time-step, length and engine checks of issue 11 (docs/parameters.md, "Validation rules of the
DEM's reductions") share one rule: two estimates agree when they differ by less than AGREE_SE
combined standard errors, in every place they are compared (the bins where the bed moves, u_x above
MOVING_FRACTION of its maximum). These functions are that rule, tested with numbers on both sides
(tests/test_agreement.py); the benchmark scripts call them.
"""

import warnings

import numpy as np

AGREE_SE = 2.0  # two estimates agree when |a - b| < this many combined standard errors
MOVING_FRACTION = 0.01  # a bin moves where u_x exceeds this share of the profile's maximum


def mean_and_stderr(samples, axis=0):
    """Mean over independent samples along `axis` and its standard error (scatter / sqrt(n), n the
    finite samples of each place; NaN where fewer than 2)."""
    values = np.asarray(samples, float)
    count = np.isfinite(values).sum(axis=axis)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # places with fewer than 2 samples
        mean = np.nanmean(values, axis=axis)
        stderr = np.nanstd(values, axis=axis, ddof=1) / np.sqrt(count)
    return mean, np.where(count > 1, stderr, np.nan)


def gap_in_stderr(a, a_se, b, b_se):
    """|a - b| in combined standard errors, sqrt(a_se^2 + b_se^2); NaN where that error is 0 or unknown."""
    a, a_se, b, b_se = (np.asarray(v, float) for v in (a, a_se, b, b_se))
    combined = np.hypot(a_se, b_se)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(combined > 0, np.abs(a - b) / combined, np.nan)


def moving_bins(u_x, fraction=MOVING_FRACTION):
    """Boolean mask of the bins where the reference profile u_x exceeds `fraction` of its maximum."""
    u = np.asarray(u_x, float)
    return np.isfinite(u) & (u > fraction * np.nanmax(u))


def agree(gaps, limit=AGREE_SE):
    """True when every gap (in combined standard errors) is below `limit`; None (cannot be judged)
    when there is no gap to judge or one of them has no error."""
    g = np.atleast_1d(np.asarray(gaps, float))
    if g.size == 0 or not np.all(np.isfinite(g)):
        return None
    return bool(np.all(g < limit))


def means_agree(reference, other, limit=AGREE_SE):
    """The seed rule: (gap of the means in combined standard errors, agree) for two sets of
    independent samples, e.g. q over seeds at two time steps."""
    (a, a_se), (b, b_se) = mean_and_stderr(reference), mean_and_stderr(other)
    gap = float(gap_in_stderr(a, a_se, b, b_se))
    return gap, agree(gap, limit)
