"""The two-zone velocity-profile fit: bed load (decay beta) above z_c, creep below (Fig. S3)."""

from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize

from bedarmor.errors import InputError


@dataclass
class VelocityFit:
    """Piecewise-exponential fit of u_x(z) (docs/parameters.md, "The velocity fit").

    u = U_c exp(gamma (z - z_c)) below z_c (creep, zone II), U_c exp(beta (z - z_c)) above it (bed
    load, zone I) up to z_bedload_top; above it, by `form`, nothing more ("two-part"), a segment of
    log-slope top_slope [1/m] ("log-linear top") or u linear in z with the bed load's shear rate at
    the joint ("linear top"): the near-linear flow under a driving boundary. beta, gamma [1/m] and z_c
    [m] with standard errors; beta_hat = beta H and z_c_hat = z_c / H, H the bed's top [m]; U_s = u
    at the top [m/s]; rms of log residuals; bic of the chosen form. accepted: the fit found the
    paper's two zones (gamma < beta, beta > 0, z_c inside the bed, >= 3 bed-load bins); else why
    says what failed, and z_c and beta must not be used.
    """

    beta: float
    beta_stderr: float
    gamma: float
    z_c: float
    U_c: float
    U_s: float
    H: float
    beta_hat: float
    z_c_hat: float
    rms_log_residual: float
    gamma_stderr: float = float("nan")
    z_c_stderr: float = float("nan")
    form: str = "two-part"
    z_bedload_top: float = float("nan")
    top_slope: float = float("nan")
    bic: float = float("nan")
    accepted: bool = True
    why: str = ""

    def params(self):
        """The profile's parameters in `log_profile`'s order for its form."""
        head = [np.log(self.U_c), self.beta, self.gamma, self.z_c]
        return head + {"two-part": [], "linear top": [self.z_bedload_top]}.get(
            self.form, [self.z_bedload_top, self.top_slope]
        )

    def velocity(self, z):
        """The fitted u_x [m/s] at z [m]."""
        return np.exp(log_profile(self.params(), np.asarray(z, float), self.form))

    def as_dict(self):
        return asdict(self)


MIN_BEDLOAD_BINS = 3


FORMS = ("two-part", "log-linear top", "linear top")
FORM_PARAMETERS = {"two-part": 4, "log-linear top": 6, "linear top": 5}


def log_profile(params, z, form="two-part"):
    """log u of the profile: (log U_c, beta, gamma, z_c) of the two exponentials joined at z_c, then
    for "log-linear top" (z_l, top_slope) and for "linear top" (z_l,): above z_l, log u of slope
    top_slope, or u = U_l (1 + beta (z - z_l)), u and its gradient continuous at z_l."""
    log_u_c, beta, gamma, z_c = params[:4]
    out = log_u_c + np.where(z >= z_c, beta, gamma) * (z - z_c)
    if form == "two-part":
        return out
    z_l = params[4]
    log_u_l = log_u_c + beta * (z_l - z_c)
    if form == "log-linear top":
        top = log_u_l + params[5] * (z - z_l)
    else:
        top = log_u_l + np.log(np.maximum(1.0 + beta * (z - z_l), 1e-12))
    return np.where(z >= z_l, top, out)


def _slope(z, y):
    return np.polyfit(z, y, 1)[0]


MAX_BREAKS = 64  # breakpoints the starting grid tries at most (evenly spread over the samples)


def break_indices(n, start=2):
    """Sample indices a breakpoint may take, from `start` to n - 3: every one up to MAX_BREAKS of
    them, else MAX_BREAKS evenly spread (the grid costs MAX_BREAKS^2 line fits, not n^2)."""
    every = np.arange(start, n - 2)
    if every.size <= MAX_BREAKS:
        return every
    return np.unique(np.linspace(start, n - 3, MAX_BREAKS).round().astype(int))


def _grid_guess(z, log_u, log_sigma, form):
    """Best starting parameters of a form through log u: its breakpoints at every sample (pair), or
    at MAX_BREAKS spread over them (`break_indices`), slopes of separate line fits, the cheapest
    continuous profile kept."""
    n = z.size
    candidates = []
    for k in break_indices(n):
        head = [log_u[k], _slope(z[k:], log_u[k:]), _slope(z[: k + 1], log_u[: k + 1]), z[k]]
        if form == "two-part":
            candidates.append(head)
            continue
        for m in break_indices(n, k + 2):
            head[1] = _slope(z[k : m + 1], log_u[k : m + 1])
            tail = [z[m], _slope(z[m:], log_u[m:])] if form == "log-linear top" else [z[m]]
            candidates.append(head + tail)
    if not candidates:
        return None  # too few samples for this form's breakpoints
    costs = [np.sum(((log_profile(c, z, form) - log_u) / log_sigma) ** 2) for c in candidates]
    return np.array(candidates[int(np.argmin(costs))], float)


def _fit_form(z, u, sigma, z_s, form):
    """One form fitted: (params, covariance, residuals), or None with too few samples.

    With errors on >= 5 samples the fit is to u itself (zero and negative samples included,
    weighted by 1/sigma); otherwise to log u of the positive samples. The log-space grid starts it.
    """
    below = (z <= z_s) & np.isfinite(u)
    positive = below & (u > 0)
    order = np.argsort(z[positive])
    zp, log_u = z[positive][order], np.log(u[positive][order])
    if zp.size < FORM_PARAMETERS[form] + 2:
        return None
    has_error = np.isfinite(sigma) & (sigma > 0)
    log_sigma = np.where(has_error[positive], sigma[positive] / u[positive], 1.0)[order]
    start = _grid_guess(zp, log_u, log_sigma, form)
    if start is None:
        return None
    weighted = below & has_error
    if weighted.sum() >= 5:
        zw, uw, sw = z[weighted], u[weighted], sigma[weighted]

        def residual(p):
            return (np.exp(log_profile(p, zw, form)) - uw) / sw

        span = (zw.min(), zw.max())
    else:

        def residual(p):
            return (log_profile(p, zp, form) - log_u) / log_sigma

        span = (zp.min(), zp.max())
    low = np.full(start.size, -np.inf)
    high = np.full(start.size, np.inf)
    for i in (3, 4)[: 1 if form == "two-part" else 2]:
        low[i], high[i] = span
        start[i] = np.clip(start[i], *span)
    solution = optimize.least_squares(residual, start, bounds=(low, high))
    dof = max(solution.fun.size - start.size, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        covariance = np.linalg.pinv(solution.jac.T @ solution.jac) * np.sum(solution.fun**2) / dof
    return solution.x, covariance, solution.fun


def bic(residuals, n_params):
    """Bayesian information criterion n ln(RSS / n) + k ln n of a least-squares fit."""
    n = residuals.size
    return float(n * np.log(max(np.sum(residuals**2), 1e-300) / n) + n_params * np.log(n))


def zones_found(beta, gamma, z_c, z_low, z_s, n_bedload):
    """'' where a fit found the paper's two zones, else the reason it did not (one phrase)."""
    if not beta > 0:
        return "its bed-load branch does not decay with depth (beta <= 0)"
    if not gamma < beta:
        return (
            f"its creep branch decays as fast as its bed-load branch or faster (gamma {gamma:.0f} >= "
            f"beta {beta:.0f} /m): the two zones were not found"
        )
    if not z_low < z_c < z_s:
        return "its bed-load/creep break z_c is not inside the bed"
    if n_bedload < MIN_BEDLOAD_BINS:
        return f"its bed-load segment holds {n_bedload} bins (< {MIN_BEDLOAD_BINS})"
    return ""


def _velocity_fit(form, params, covariance, residuals, z, u, sigma, z_s, H):
    """A VelocityFit of one fitted form, judged by `zones_found`."""
    log_u_c, beta, gamma, z_c = params[:4]
    z_l = z_s if form == "two-part" else params[4]
    below = (z <= z_s) & np.isfinite(u)
    why = "its top segment starts below z_c" if form != "two-part" and not z_l > z_c else ""
    if form == "log-linear top" and not params[5] < beta:
        why = why or "its top segment decays faster than its bed load (it is no flattening under a boundary)"
    why = why or zones_found(beta, gamma, z_c, float(z[below].min()), z_s, bedload_bins(z, u, z_s, z_c, z_l))
    has_error = np.isfinite(sigma) & (sigma > 0)
    significant = below & (u > 0) & ((u > 2 * sigma) | ~has_error)
    log_residual = log_profile(params, z[significant], form) - np.log(u[significant])
    error = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    return VelocityFit(
        beta=float(beta),
        beta_stderr=float(error[1]),
        gamma=float(gamma),
        z_c=float(z_c),
        U_c=float(np.exp(log_u_c)),
        U_s=float(np.exp(log_profile(params, np.array([z_s]), form)[0])),
        H=float(H),
        beta_hat=float(beta * H),
        z_c_hat=float(z_c / H),
        rms_log_residual=float(np.sqrt(np.mean(log_residual**2))) if log_residual.size else float("nan"),
        gamma_stderr=float(error[2]),
        z_c_stderr=float(error[3]),
        form=form,
        z_bedload_top=float(z_l),
        top_slope=float(params[5]) if form == "log-linear top" else float("nan"),
        bic=bic(residuals, params.size),
        accepted=not why,
        why=why,
    )


UNRESOLVED = "creep unresolved"  # the fallback's form suffix: z_c at the lowest moving bin


def _fit_resolved(z, u, sigma, z_s, form):
    """The bed load alone (form "two-part" or "linear top" above it) over the bins that move (u > 2
    sigma), z_c fixed at the lowest of them (`lowest_moving_bin`) and no creep branch: (params,
    covariance with z_c's half bin as its error, residuals), or None without >= 2 bins below z_c.
    For a creep zone whose velocities are within noise of zero."""
    below = (z <= z_s) & np.isfinite(u) & np.isfinite(sigma) & (sigma > 0)
    z_c = lowest_moving_bin(z[below], u[below], sigma[below])
    if z_c is None or np.sum(below & (z >= z_c)) < FORM_PARAMETERS[form] or np.sum(below & (z < z_c)) < 2:
        return None
    used = below & (z >= z_c)
    zu, uu, su = z[used], u[used], sigma[used]
    order = np.argsort(zu)
    start_full = _grid_guess(
        zu[order], np.log(np.maximum(uu[order], 1e-300)), su[order] / np.abs(uu[order]), form
    )
    if start_full is None:
        return None

    def full(p):
        return np.concatenate([[p[0], p[1], 0.0, z_c], p[2:]])

    def residual(p):
        return (np.exp(log_profile(full(p), zu, form)) - uu) / su

    start = np.concatenate(
        [[start_full[0] - start_full[1] * (start_full[3] - z_c), start_full[1]], start_full[4:]]
    )
    low, high = np.full(start.size, -np.inf), np.full(start.size, np.inf)
    if form != "two-part":
        low[2], high[2] = zu.min(), zu.max()
        start[2] = np.clip(start[2], zu.min(), zu.max())
    solution = optimize.least_squares(residual, start, bounds=(low, high))
    dof = max(solution.fun.size - start.size, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        small = np.linalg.pinv(solution.jac.T @ solution.jac) * np.sum(solution.fun**2) / dof
    index = [0, 1] + list(range(4, 4 + start.size - 2))
    covariance = np.full((start.size + 2, start.size + 2), np.nan)
    covariance[np.ix_(index, index)] = small
    spacing = np.diff(np.unique(z[below]))
    covariance[3, 3] = (0.5 * np.median(spacing)) ** 2 if spacing.size else np.nan
    return full(solution.x), covariance, solution.fun


def lowest_moving_bin(z, u, sigma):
    """The lowest z [m] of the unbroken run of moving bins (u > 2 sigma) that reaches the top bin
    (None where the top bin does not move): isolated noisy bins deeper down do not count."""
    order = np.argsort(z)[::-1]
    moving = (u > 2 * sigma)[order]
    if moving.size == 0 or not moving[0]:
        return None
    run = np.argmin(moving) if not moving.all() else moving.size
    return float(z[order][run - 1])


def _resolved_fit(form, fitted, z, u, sigma, z_s, H):
    """The VelocityFit of `_fit_resolved`: gamma unknown (NaN); accepted only where the mean u_x
    below z_c is within 2 standard errors of zero (creep not resolved) and the bed load decays."""
    params, covariance, residuals = fitted
    below = (z <= z_s) & np.isfinite(u) & np.isfinite(sigma) & (sigma > 0)
    deep = below & (z < params[3])
    weight = 1.0 / sigma[deep] ** 2
    mean = float(np.sum(weight * u[deep]) / weight.sum()) if deep.any() else 0.0
    error = float(1.0 / np.sqrt(weight.sum())) if deep.any() else np.inf
    fit = _velocity_fit(form, params, covariance, residuals, z, u, sigma, z_s, H)
    fit.gamma = fit.gamma_stderr = float("nan")
    fit.form = f"{form}, {UNRESOLVED}"
    why = zones_found(
        fit.beta, -np.inf, fit.z_c, -np.inf, z_s, bedload_bins(z, u, z_s, fit.z_c, fit.z_bedload_top)
    )
    if not why and mean > 2 * error:
        why = f"the creep zone moves ({mean:.3g} +- {error:.2g} m/s below z_c) but no two-zone fit was found"
    fit.accepted, fit.why = not why, why
    return fit


def bedload_bins(z, u, z_s, z_c, z_l):
    """Measured bins [m] of the bed-load segment, from z_c up to z_l (a top segment's start; z_l =
    z_s: up to the top, included)."""
    below = (z <= z_s) & np.isfinite(u)
    return int(np.sum(below & (z >= z_c) & ((z < z_l) if z_l < z_s else True)))


def fit_velocity_profile(z, u, z_s, sigma=None, H=None, forms=FORMS):
    """Fit u_x(z) [m/s] for z <= z_s [m]: creep below z_c, bed load above (two exponentials), and,
    under a driving boundary, a top segment of its own (`log_profile`'s forms).

    sigma: standard errors of u (weights); H [m]: the model's bed height (default z_s); forms: the
    forms tried. Of the fits that found the paper's two zones (`zones_found`), the one with the
    lowest BIC is returned. Where none did and the velocities below the moving bins are within
    noise of zero (creep unresolved), the bed load alone is fitted over the moving bins, z_c at the
    lowest of them, gamma NaN (form "..., creep unresolved"). Otherwise the lowest-BIC fit is
    returned with accepted = False and the reason. Raises InputError with fewer than 5 positive
    samples below z_s.
    """
    z, u = np.asarray(z, float), np.asarray(u, float)
    sigma = np.full_like(u, np.nan) if sigma is None else np.asarray(sigma, float)
    positive = (z <= z_s) & np.isfinite(u) & (u > 0)
    if positive.sum() < 5:
        raise InputError(
            f"the velocity fit needs at least 5 positive samples below z_s (got {positive.sum()})."
        )
    H = z_s if H is None else H
    fits = []
    for form in forms:
        fitted = _fit_form(z, u, sigma, z_s, form)
        if fitted is not None:
            fits.append(_velocity_fit(form, *fitted, z, u, sigma, z_s, H))
    accepted = [fit for fit in fits if fit.accepted]
    if not accepted:
        for form in ("two-part", "linear top"):
            fitted = _fit_resolved(z, u, sigma, z_s, form)
            if fitted is not None:
                fallback = _resolved_fit(form, fitted, z, u, sigma, z_s, H)
                accepted += [fallback] if fallback.accepted else []
    return min(accepted or fits, key=lambda fit: fit.bic)
