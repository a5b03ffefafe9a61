"""Centre-of-mass separation and its drift rate q, with Newey-West errors (Fig. 2A)."""

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from bedarmor.errors import InputError


def center_of_mass(table):
    """Z_CM of each species per time, and separation = (Z_CM,l - Z_CM,s)(t) - (Z_CM,l - Z_CM,s)(t0) [m].

    Grains of one species have one mass, so Z_CM is the mean z of that species' grains.
    """
    means = table.groupby(["t", "species"], observed=False)["z"].mean().unstack("species")
    if means[["large", "small"]].isna().all().any():
        raise InputError("the centre-of-mass separation needs both small and large grains.")
    com = pd.DataFrame({"z_cm_large": means["large"], "z_cm_small": means["small"]})
    gap = com["z_cm_large"] - com["z_cm_small"]
    com["separation"] = gap - gap.iloc[0]
    return com


@dataclass
class Rate:
    """A rate [m/s] over the window [t_start, t_end] s with its autocorrelation-robust standard
    error, and the plain OLS slope error of the same data (too small for a correlated series; kept
    for comparison)."""

    value: float
    stderr: float
    t_start: float
    t_end: float
    ols_stderr: float = float("nan")


def newey_west_lags(u):
    """Bartlett-kernel truncation lag for the series u: Andrews' (1991) AR(1) plug-in,
    1.1447 (alpha n)^(1/3) with alpha = 4 rho^2 / ((1 - rho)^2 (1 + rho)^2), rho the lag-1
    autocorrelation of u (clipped to +-0.97); at most n - 1."""
    n = u.size
    rho = float(np.clip((u[1:] @ u[:-1]) / max(u[:-1] @ u[:-1], 1e-300), -0.97, 0.97))
    alpha = 4 * rho**2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    return int(min(np.ceil(1.1447 * (alpha * n) ** (1 / 3)), n - 1))


def long_run_sum_variance(u, lags=None):
    """Newey-West (Bartlett) estimate of Var(sum u) for a stationary, autocorrelated series u."""
    lags = newey_west_lags(u) if lags is None else lags
    total = u @ u + 2 * sum(
        (1 - k / (lags + 1)) * (u[k:] @ u[:-k]) for k in range(1, min(lags, u.size - 1) + 1)
    )
    return max(float(total), 0.0)


def drift_rate(t, y, lags=None):
    """(rate, standard error, OLS slope error) of a series that accumulates, like Z_CM(t).

    A centre-of-mass separation is a random walk with drift (the sum of many grains' steps), so its
    residuals about a line are not stationary and no error of the least-squares slope is right.
    Its increments are: the rate is sum(dy) / sum(dt) over the window, and its error is the
    Newey-West error of that sum of increments (Newey & West 1987; Andrews' bandwidth). For a line
    plus stationary noise the same error is conservative (too large, never too small).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    dt, dy = np.diff(t), np.diff(y)
    rate = dy.sum() / dt.sum()
    u = dy - rate * dt
    se = np.sqrt(long_run_sum_variance(u, lags)) / dt.sum()
    return float(rate), float(se), float(stats.linregress(t, y).stderr)


def segregation_velocity(com, window=None):
    """q [m/s]: the rate of the Z_CM separation over `window` (t0, t1) s (default: the first quarter
    of the record, and at least its first three times), with its Newey-West standard error
    (`drift_rate`)."""
    t = com.index.to_numpy(float)
    if window is None:  # the first quarter, and at least the first three times
        window = (t[0], max(t[0] + 0.25 * (t[-1] - t[0]), t[min(2, t.size - 1)]))
    t0, t1 = window
    inside = (t >= t0) & (t <= t1)
    if inside.sum() < 3:
        raise InputError(f"the q window [{t0}, {t1}] s holds {inside.sum()} times; it needs at least 3.")
    rate, se, ols = drift_rate(t[inside], com["separation"].to_numpy(float)[inside])
    return Rate(rate, se, float(t0), float(t1), ols)
