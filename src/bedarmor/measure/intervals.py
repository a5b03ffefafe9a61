"""Means over realisations (seeds) with their Student's t intervals: the error of a stochastic
finding is the scatter between its realisations."""

import numpy as np

LEVEL = 0.90  # two-sided interval of a mean over seeds: each side is a one-sided 5 % test
MIN_SEEDS = 3  # a claim over seeds needs at least this many finite values per speed (issue 22 part 3)


def mean_interval(values, level=LEVEL):
    """(mean, lower, upper, n) of the finite values: Student's t interval of the mean at `level`
    (NaN bounds with fewer than two)."""
    from scipy import stats

    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    n = int(values.size)
    if n == 0:
        return np.nan, np.nan, np.nan, 0
    mean = float(values.mean())
    if n < 2:
        return mean, np.nan, np.nan, n
    half = stats.t.ppf(0.5 + level / 2, n - 1) * values.std(ddof=1) / np.sqrt(n)
    return mean, float(mean - half), float(mean + half), n


def interval_text(interval, factor=1.0, unit=""):
    """'mean [lower, upper] unit (n seeds)' of a mean_interval."""
    mean, low, high, n = interval
    unit = f" {unit}" if unit else ""
    return f"{mean * factor:.3g} [{low * factor:.3g}, {high * factor:.3g}]{unit} ({n} seeds)"
