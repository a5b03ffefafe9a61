"""Fit D_r (equivalently S_rn/D_rn) to a measured armor time series by least squares.

The paper tuned S_r / D_r by hand against the armor interface; here the same comparison is a
least-squares problem in log D_r, and the standard error comes from the Gauss–Newton covariance
s^2 (J^T J)^-1 of the residuals.
"""

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from bedarmor.continuum.model import run
from bedarmor.continuum.profiles import bedload_ratio
from bedarmor.errors import InputError
from bedarmor.measure.armor import armor_metrics

QUANTITIES = ("z_i", "thickness")


@dataclass(frozen=True)
class FitResult:
    """Estimated D_r with its standard error; ratio = S_r beta_hat / D_r with its own error."""

    D_r: float
    D_r_stderr: float
    ratio: float
    ratio_stderr: float
    rms_residual: float
    n_points: int

    def as_dict(self):
        return dict(self.__dict__)


def model_series(config, D_r, t_obs, quantity):
    """The model's armor quantity at the observed times (units of the config's scales).

    Before an armor forms the model has thickness 0 and no interface: its z_i is then taken at the
    surface z_s (the interface of a zero-thickness armor), not at 0.
    """
    config = replace(config, model=replace(config.model, D_r=float(D_r)))
    T = config.scales.T if config.scales else 1.0
    t_obs = np.asarray(t_obs, dtype=float)
    t_hat = t_obs / T if t_obs[0] == 0 else np.concatenate([[0.0], t_obs / T])
    field = run(config, t_hat=t_hat)
    metrics = armor_metrics(field)
    values = metrics[quantity].to_numpy()[t_hat.size - t_obs.size :]
    no_armor = field.attrs["z_s"] if quantity == "z_i" else 0.0
    return np.where(np.isfinite(values), values, no_armor)


def fit_diffusivity(
    config, t_obs, observed, *, quantity: str = "z_i", D_r_guess: float | None = None
) -> FitResult:
    """Least-squares D_r (and so S_rn/D_rn) from an observed armor series.

    Parameters
    ----------
    config : RunConfig
        The model run; its D_r is the starting guess.
    t_obs, observed : array_like
        Times and values of the armor interface z_i (or thickness): s and m when the config has
        [scales], else dimensionless.
    quantity : {"z_i", "thickness"}
        What `observed` is.
    D_r_guess : float, optional
        Starting D_r instead of the config's.

    Returns
    -------
    FitResult
        D_r and S_rn/D_rn with standard errors from the Gauss-Newton covariance.
    """
    if quantity not in QUANTITIES:
        raise InputError(f"quantity {quantity!r} must be one of {', '.join(QUANTITIES)}.")
    t_obs = np.asarray(t_obs, dtype=float)
    observed = np.asarray(observed, dtype=float)
    if t_obs.shape != observed.shape:
        raise InputError("the observed times and values differ in length.")
    measured = np.isfinite(observed) & np.isfinite(t_obs)  # rows before the armor forms have no z_i
    t_obs, observed = t_obs[measured], observed[measured]
    if t_obs.size < 3 or np.any(np.diff(t_obs) <= 0) or t_obs[0] < 0:
        raise InputError(
            "the observed series needs at least three measured points at strictly increasing times t >= 0."
        )
    check_within_bed(observed, config, quantity)
    guess = D_r_guess or config.model.D_r
    residuals = lambda log_D: model_series(config, np.exp(log_D[0]), t_obs, quantity) - observed
    solution = least_squares(residuals, [np.log(guess)], diff_step=0.03, x_scale=[1.0])
    D_r = float(np.exp(solution.x[0]))
    dof = max(t_obs.size - 1, 1)
    s2 = float(np.sum(solution.fun**2) / dof)
    jtj = float(solution.jac[:, 0] @ solution.jac[:, 0])
    log_stderr = np.sqrt(s2 / jtj) if jtj > 0 else np.inf
    ratio = bedload_ratio(config.model.S_r, config.model.beta_hat, D_r)
    return FitResult(
        D_r=D_r,
        D_r_stderr=D_r * log_stderr,
        ratio=ratio,
        ratio_stderr=ratio * log_stderr,
        rms_residual=float(np.sqrt(np.mean(solution.fun**2))),
        n_points=int(t_obs.size),
    )


BED_SLACK = 0.05  # share of the bed's depth an observed armor may lie outside it (another top's round-off)


def check_within_bed(observed, config, quantity):
    """One sentence where an observed z_i or thickness lies outside the bed's depth 0-H (H of the
    config's [scales], else 1): a series in other units (mm for m), or of another bed."""
    depth = config.scales.H if config.scales else 1.0
    low, high = float(np.min(observed)), float(np.max(observed))
    if low < -BED_SLACK * depth or high > (1 + BED_SLACK) * depth:
        unit = "m" if config.scales else "units of H"
        raise InputError(
            f"the observed {quantity} spans {low:.4g} to {high:.4g} {unit}, outside the bed's depth "
            f"0-{depth:.4g} {unit}; give the series in the config's units (m with [scales]), of this bed."
        )


def read_series(path, quantity):
    """(t, value) from a CSV file with columns t and the quantity (e.g. the output of `analyze armor`),
    checked as `measure.stages.read_armor_series` checks it (one sentence for an empty file, text
    where a number belongs, or times that do not increase)."""
    from bedarmor.measure.stages import read_armor_series

    series = read_armor_series(path, quantity)
    return series.index.to_numpy(float), series.to_numpy(float)
