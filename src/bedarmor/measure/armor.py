"""Armor metrics of a ConcentrationField phi_l(t, z) (paper SI section 5, Eq. 0, Fig. 3).

- z_sa: top of the armor, the first elevation below the surface z_s where phi_l reaches 0.9
  (z_s itself when phi_l >= 0.9 already at the top sample); NaN while no armor exists.
- z_i: the armor's interface with the bed, the steepest decline of phi_l with depth below z_sa
  (largest d phi_l / dz, refined to sub-sample by a parabola through three gradient values); the
  field's lowest sample where the armor reaches it (no pair of samples below z_sa: the thickness is
  then a lower bound, as z_sa is clamped to z_s at the top).
- thickness = z_sa - z_i (0 while no armor exists); thickness_solid = the integral of phi_l C / C_sat
  from z_i to z_sa, the armor's large grains at the bed's saturated packing C_sat (a dilated armor
  cannot hide in it; for the model, one packing, C / C_sat = 1). With smoothing, z_sa and z_i are
  found in each
  frame and then each is smoothed by a running mean (SI 5), frames without armor skipped: a frame
  with no armor has no interface, even where its neighbours' armor smooths into its z_sa.
- J/A = d/dt of the large-grain content between z_i and z_s (units of z per unit of t).
- t/t_adv and J/J(0), with J(0) the first finite flux of the record.
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr
from scipy import optimize

from bedarmor.errors import InputError
from bedarmor.measure.surface import early_packing, saturated_packing

ARMOR_LEVEL = 0.9


def armor_top(phi, z, z_s, level=ARMOR_LEVEL):
    """z_sa per profile: phi (n_t, n_z) on increasing z; returns (n_t,) with NaN where no armor."""
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    z = np.asarray(z, dtype=float)
    keep = z <= z_s
    phi, z = phi[:, keep], z[keep]
    above = phi >= level
    has_armor = above.any(axis=1)
    highest = z.size - 1 - np.argmax(above[:, ::-1], axis=1)  # highest sample at or above level
    upper = np.minimum(highest + 1, z.size - 1)
    rows = np.arange(phi.shape[0])
    lo, hi = phi[rows, highest], phi[rows, upper]
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where(hi != lo, (level - lo) / (hi - lo), 0.0)
    crossing = z[highest] + fraction * (z[upper] - z[highest])
    top = np.where(highest == z.size - 1, z_s, crossing)
    return np.where(has_armor, top, np.nan)


def armor_interface(phi, z, z_top):
    """z_i per profile: the steepest decline of phi with depth below z_top (NaN where z_top is NaN; the
    lowest sample z[0] where no pair of samples lies below z_top: the armor reaches the field's floor)."""
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    z = np.asarray(z, dtype=float)
    gradient = np.diff(phi, axis=1) / np.diff(z)
    z_mid = 0.5 * (z[1:] + z[:-1])
    z_top = np.broadcast_to(np.asarray(z_top, dtype=float), (phi.shape[0],))
    below = z_mid[None, :] < z_top[:, None]
    masked = np.where(below, gradient, -np.inf)
    k = np.argmax(masked, axis=1)
    rows = np.arange(phi.shape[0])
    left = np.clip(k - 1, 0, z_mid.size - 1)
    right = np.clip(k + 1, 0, z_mid.size - 1)
    g0, g1, g2 = masked[rows, left], masked[rows, k], masked[rows, right]
    with np.errstate(invalid="ignore", divide="ignore"):
        curvature = g0 - 2 * g1 + g2
        interior = (left < k) & (right > k) & np.isfinite(g0) & np.isfinite(g2) & (curvature < 0)
        shift = np.where(interior, 0.5 * (g0 - g2) / curvature, 0.0)
    spacing = np.gradient(z_mid)[k]
    z_i = np.where(below.any(axis=1), z_mid[k] + shift * spacing, z[0])
    return np.where(np.isfinite(z_top), z_i, np.nan)


def running_mean(values, t, window):
    """Centred running mean over a time window (same units as t); NaNs are skipped."""
    if not window:
        return np.asarray(values, dtype=float)
    series = pd.Series(
        np.asarray(values, dtype=float), index=pd.to_timedelta(np.asarray(t, dtype=float), unit="s")
    )
    return (
        series.rolling(pd.to_timedelta(window, unit="s"), center=True, closed="both", min_periods=1)
        .mean()
        .to_numpy()
    )


def profile_integral(values, z, low, high, z_s):
    """Integral of values dz from low to high per profile (n_t, n_z), on the piecewise-linear
    interpolant through the samples below z_s, the top sample's value held up to z_s; NaN where
    low or high is NaN, 0 where high <= low."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    z = np.asarray(z, dtype=float)
    nodes = np.append(z[z < z_s], z_s)
    high = np.broadcast_to(np.asarray(high, dtype=float), (values.shape[0],))
    out = np.full(values.shape[0], np.nan)
    for row, (profile, a, b) in enumerate(zip(values[:, z < z_s], low, high)):
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if b <= a:
            out[row] = 0.0
            continue
        samples = np.append(profile, profile[-1])
        inside = (nodes > a) & (nodes < b)
        xs = np.concatenate([[a], nodes[inside], [b]])
        out[row] = np.trapezoid(np.interp(xs, nodes, samples), xs)
    return out


def content_above(phi, z, z_low, z_s):
    """Integral of phi dz from z_low to z_s per profile (`profile_integral`)."""
    return profile_integral(phi, z, z_low, z_s, z_s)


def packing_weight(field):
    """C(t, z) / C_sat of a field with a packing (the solid-equivalent weight), else 1.

    C_sat is attrs["packing_saturated"], else the saturated value of its early packing (SI 2)."""
    if "packing" not in field:
        return 1.0
    packing = field["packing"].transpose("t", "z").values
    saturated = field.attrs.get("packing_saturated")
    if saturated is None or not np.isfinite(saturated):
        saturated = saturated_packing(early_packing(field), field["z"].values)
    if not (np.isfinite(saturated) and saturated > 0):
        return 1.0
    return packing / saturated


PHI_SLACK = 1e-3  # phi_l may leave [0, 1] by a solver's overshoot (the model: ~1e-5) or round-off


def check_armor_field(phi, z, z_s):
    """One sentence where the armor cannot be measured: a surface outside the field (below its lowest
    or above its highest elevation by more than a bin), phi_l outside [0, 1], or no finite phi_l
    below the surface in any frame (issue 34: such fields gave 0, or metres, of armor)."""
    spacing = float(np.max(np.diff(z))) if z.size > 1 else 0.0
    if not np.isfinite(z_s) or not z.min() < z_s <= z.max() + spacing:
        raise InputError(
            f"the surface z_s = {z_s:g} lies outside the field's elevations {z.min():g}-{z.max():g}; "
            "give the surface in the units of z."
        )
    below = phi[:, z <= z_s]
    finite = below[np.isfinite(below)]
    if finite.size == 0:
        raise InputError("phi_l is NaN everywhere below the surface: there is no field to measure armor in.")
    if finite.min() < -PHI_SLACK or finite.max() > 1 + PHI_SLACK:
        raise InputError(
            f"phi_l must lie in [0, 1] (a share of the grains' volume); this field holds {finite.min():.6g} "
            f"to {finite.max():.6g}."
        )
    gaps = ~np.isfinite(below)
    if gaps.any():
        rows = int(gaps.any(axis=1).sum())
        raise InputError(
            f"phi_l is NaN below the surface in {rows} of {below.shape[0]} frames; fill or cut those frames, "
            "or give a surface z_s under the gaps."
        )


def armor_metrics(
    field: xr.Dataset,
    z_s: float | None = None,
    *,
    smooth: float | None = None,
    t_adv: float | None = None,
    level: float = ARMOR_LEVEL,
) -> pd.DataFrame:
    """ArmorMetrics of a ConcentrationField (SI section 5, Eq. 0, Fig. 3).

    Parameters
    ----------
    field : xarray.Dataset
        A ConcentrationField with phi_l(t, z).
    z_s : float, optional
        The bed's top (units of z); default field.attrs['z_s'] (`measure.top`), else the top of z.
    smooth : float, optional
        Running-mean window on z_sa and z_i, in the units of t (the paper: 8.33 s for video,
        833 s for the slow captures).
    t_adv : float, optional
        Advection time h_bl / (a U_sf), in the units of t, for t/t_adv.
    level : float
        phi_l that marks the armor top z_sa (0.9).

    Returns
    -------
    DataFrame
        Indexed by t: z_sa, z_i, thickness (z_sa - z_i), thickness_solid (the integral of
        phi_l C / C_sat from z_i to z_sa: the height the armor's large grains fill at the bed's
        saturated packing; C / C_sat = 1 for a field without packing, such as the model's), content,
        J_per_A, J_over_J0 (J(0) is the first finite flux of the record) and, with t_adv,
        t_over_t_adv.
    """
    phi = field["phi_l"].transpose("t", "z").values
    z = field["z"].values
    t = field["t"].values
    if z_s is None:
        z_s = float(field.attrs.get("z_s", z.max()))
    check_armor_field(phi, z, z_s)
    top = armor_top(phi, z, z_s, level)  # per frame; each frame's interface lies below its own top
    z_sa = running_mean(top, t, smooth)
    z_i = running_mean(armor_interface(phi, z, top), t, smooth)
    thickness = np.where(np.isfinite(z_sa), z_sa - z_i, 0.0)
    solid = profile_integral(phi * packing_weight(field), z, z_i, z_sa, z_s)
    thickness_solid = np.where(np.isfinite(z_sa), np.nan_to_num(solid), 0.0)
    content = content_above(phi, z, z_i, z_s)
    J = np.full_like(content, np.nan)
    finite = np.isfinite(content)
    if finite.sum() >= 2:
        J[finite] = np.gradient(content[finite], t[finite])
    metrics = pd.DataFrame(
        {
            "z_sa": z_sa,
            "z_i": z_i,
            "thickness": thickness,
            "thickness_solid": thickness_solid,
            "content": content,
            "J_per_A": J,
        },
        index=pd.Index(t, name="t"),
    )
    first = np.flatnonzero(np.isfinite(J))
    with np.errstate(invalid="ignore", divide="ignore"):
        metrics["J_over_J0"] = J / J[first[0]] if first.size else np.nan
    if t_adv is not None:
        metrics["t_over_t_adv"] = t / t_adv
    metrics.attrs.update(
        z_s=z_s, level=level, smooth=smooth or 0.0, t_adv=t_adv if t_adv is not None else np.nan
    )
    return metrics


def depletion_below(field, metrics, layer):
    """phi_l in the `layer` [units of z] just below the last armor interface z_i, at the start
    (mean of the first three times) and at the end (last three): {phi_below_start, phi_below_end}."""
    z_i = metrics["z_i"].dropna()
    if z_i.empty:
        return {"phi_below_start": np.nan, "phi_below_end": np.nan}
    z = field["z"].values
    below = (z < z_i.iloc[-1]) & (z > z_i.iloc[-1] - layer)
    phi = field["phi_l"].values
    return {
        "phi_below_start": float(np.nanmean(phi[:3, below])),
        "phi_below_end": float(np.nanmean(phi[-3:, below])),
    }


def depletion_zones(field, metrics, layer, floor):
    """Large grains kept below the armor and deeper (round 4, 3c): phi_l at the end over its value at
    the start (means of the first and last three times) in the `layer` just below the last z_i
    (the zone) and in the bed beneath it down to `floor` [units of z] (the deep bed, above the layer
    on the floor): {zone_retained, deep_retained} (NaN without an interface or a deep bed)."""
    z_i = metrics["z_i"].dropna()
    if z_i.empty:
        return {"zone_retained": np.nan, "deep_retained": np.nan}
    z, phi = field["z"].values, field["phi_l"].values
    top = z_i.iloc[-1]
    shares = {}
    for name, inside in (
        ("zone_retained", (z < top) & (z > top - layer)),
        ("deep_retained", (z <= top - layer) & (z > floor)),
    ):
        start = np.nanmean(phi[:3, inside]) if inside.any() else np.nan
        end = np.nanmean(phi[-3:, inside]) if inside.any() else np.nan
        shares[name] = float(end / start) if start > 0 else np.nan
    return shares


@dataclass
class TwoStageFit:
    """Armor thickness h(t) as two joined lines: rapid rate [units of h per unit of t] before
    t_break, slow after; standard errors inflated for the autocorrelation of the residuals."""

    t_break: float
    rapid: float
    rapid_se: float
    slow: float
    slow_se: float
    rss: float = float("nan")
    rho: float = float("nan")
    n: int = 0

    @property
    def n_eff(self):
        """Effective sample count n (1 - rho) / (1 + rho) of the autocorrelated residuals (>= 2)."""
        return max(self.n * (1 - self.rho) / (1 + self.rho), 2.0)

    @property
    def ratio(self):
        return self.rapid / self.slow if self.slow != 0 else np.inf

    @property
    def ratio_se(self):
        """First-order error of rapid / slow."""
        if self.slow == 0:
            return np.inf
        return abs(self.ratio) * np.hypot(self.rapid_se / self.rapid, self.slow_se / self.slow)


def _joined_lines(params, t):
    h0, rapid, slow, t_break = params
    return h0 + np.where(t < t_break, rapid * t, rapid * t_break + slow * (t - t_break))


def two_stage_fit(t, thickness):
    """Least-squares TwoStageFit of a thickness series (NaN samples skipped; needs >= 8).

    The breakpoint is searched over the sample times, then refined jointly. Errors: the Gauss-Newton
    covariance times (1 + rho) / (1 - rho), rho the lag-1 autocorrelation of the residuals (an
    AR(1) correction: a running-mean-smoothed thickness is strongly correlated in time).
    """
    t, h = np.asarray(t, float), np.asarray(thickness, float)
    keep = np.isfinite(t) & np.isfinite(h)
    t, h = t[keep], h[keep]
    if t.size < 8:
        raise InputError(f"a two-stage fit needs at least 8 measured thickness samples (got {t.size}).")
    best = None
    for k in range(3, t.size - 3):
        rapid = np.polyfit(t[: k + 1], h[: k + 1], 1)
        slow = np.polyfit(t[k:], h[k:], 1)
        guess = [rapid[1], rapid[0], slow[0], t[k]]
        cost = np.sum((_joined_lines(guess, t) - h) ** 2)
        if best is None or cost < best[0]:
            best = (cost, guess)
    bounds = ([-np.inf, -np.inf, -np.inf, t[1]], [np.inf, np.inf, np.inf, t[-2]])
    solution = optimize.least_squares(lambda p: _joined_lines(p, t) - h, best[1], bounds=bounds)
    residual = solution.fun
    rho = float(np.clip(residual[1:] @ residual[:-1] / max(residual @ residual, 1e-300), 0.0, 0.99))
    dof = max(t.size - 4, 1)
    covariance = (
        np.linalg.pinv(solution.jac.T @ solution.jac) * (residual @ residual) / dof * (1 + rho) / (1 - rho)
    )
    _, rapid, slow, t_break = solution.x
    return TwoStageFit(
        float(t_break),
        float(rapid),
        float(np.sqrt(covariance[1, 1])),
        float(slow),
        float(np.sqrt(covariance[2, 2])),
        float(residual @ residual),
        rho,
        int(t.size),
    )


def _relaxation(params, t):
    """h0 + A (1 - exp(-(t - t[0]) / tau)): one saturating relaxation."""
    h0, amplitude, tau = params
    return h0 + amplitude * -np.expm1(-(t - t[0]) / tau)


def _power_law(params, t):
    """h0 + A (t - t[0])^p: one power law."""
    h0, amplitude, power = params
    return h0 + amplitude * np.maximum(t - t[0], 0.0) ** power


def _best_rss(model, starts, bounds, t, h):
    """The least residual sum of squares of a model over several starts."""
    best = np.inf
    for start in starts:
        solution = optimize.least_squares(lambda p: model(p, t) - h, start, bounds=bounds)
        best = min(best, float(solution.fun @ solution.fun))
    return best


def one_stage_rss(t, h):
    """{form: residual sum of squares} of the one-stage descriptions of h(t): one saturating
    relaxation, one power law, one line."""
    span, rise = t[-1] - t[0], h[-1] - h[0]
    relaxation = _best_rss(
        _relaxation,
        [[h[0], rise, span * f] for f in (0.02, 0.1, 0.3, 1.0, 3.0)],
        ([-np.inf, -np.inf, 1e-9 * span], [np.inf, np.inf, np.inf]),
        t,
        h,
    )
    power = _best_rss(
        _power_law,
        [[h[0], rise / span**p, p] for p in (0.2, 0.5, 1.0, 2.0)],
        ([-np.inf, -np.inf, 0.01], [np.inf, np.inf, 5.0]),
        t,
        h,
    )
    line = np.polyfit(t, h, 1, full=True)[1]
    return {"relaxation": relaxation, "power law": power, "line": float(line[0]) if line.size else 0.0}


ONE_STAGE_PARAMETERS = {"relaxation": 3, "power law": 3, "line": 2}


def stage_bic(t, thickness):
    """(TwoStageFit, {form: BIC}) of a thickness series: the two joined lines (4 parameters) against
    the one-stage forms (`one_stage_rss`), all on the two-line fit's effective sample count
    n_eff: BIC = n_eff ln(RSS / n) + k ln n_eff (docs/parameters.md, rule 3d)."""
    fit = two_stage_fit(t, thickness)
    t, h = np.asarray(t, float), np.asarray(thickness, float)
    keep = np.isfinite(t) & np.isfinite(h)
    t, h = t[keep], h[keep]
    n, n_eff = t.size, fit.n_eff
    criterion = lambda rss, k: float(n_eff * np.log(max(rss, 1e-300) / n) + k * np.log(n_eff))
    values = {"two stages": criterion(fit.rss, 4)}
    for form, rss in one_stage_rss(t, h).items():
        values[form] = criterion(rss, ONE_STAGE_PARAMETERS[form])
    return fit, values
