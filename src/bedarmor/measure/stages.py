"""Does an armor series grow in two stages? An onset-aware test with its own error rates (round 4).

The series h(t) (any units) is averaged into N_BINS equal time bins, then described by four forms,
each with a free onset t0 (h = h0 before it) and fitted by least squares over a grid of its
nonlinear parameters (the linear ones solved exactly at every grid point):

- two stages: h0 + rapid * (t - t0) until a break t_b, then slow * (t - t_b) on top (5 parameters);
- one saturating relaxation: h0 + A (1 - exp(-(t - t0) / tau)) (4);
- one power law: h0 + A (t - t0)^p (4);
- one line: h0 + r (t - t0) (3).

The statistic is D = ln(RSS of the best one-stage form / RSS of the two stages). Its distribution
when the truth has one stage is simulated at the series' own noise (a parametric bootstrap): the
best one-stage fit plus AR(1) noise with the SD and lag-1 autocorrelation of the residuals after the
onset of the best of all four forms (least RSS per degree of freedom: a form that misses the shape
would count its misfit as noise), clipped at zero where the series never goes below it. The p-value
is the share of those simulations with D at least the series'. The power is the share of simulations
of the paper's shape (two stages from the same onset to the same end, rapid = PAPER_RATIO x slow,
the break where the series' own fit puts it, within the middle 60 % of the growth) that the rule
calls two-stage.

The rule (`stage_test`): **yes** when the power is >= POWER and p < ALPHA, rapid > 0, slow > 0 and
rapid / slow >= MIN_RATIO; **NO** when the power is >= POWER and any of these fails; **not judged**
when the power is below POWER (the noise hides the paper's shape), with the seeds (noise / sqrt n)
and the run length that would reach it (`what_would_decide`).
"""

from dataclasses import dataclass, field

import numpy as np

from bedarmor.errors import InputError

N_BINS = 60  # time bins the series is averaged into (1 s bins for a 60-s DEM run)
ALPHA = 0.02  # nominal: the bootstrap ran hot at the DEM's noise (6.7 % of 60 look-alikes at 0.05)
POWER = 0.8  # below this power on the paper's shape the series cannot decide: not judged
MIN_RATIO = 3.0  # "well above 1": rapid / slow at least this (round 3's threshold, kept)
PAPER_RATIO = 10.0  # the paper's shape: rapid / slow of its model runs (claim 1b: > 10)
N_SIMULATIONS = 200  # simulations for the p-value and for the power, each
MIDDLE = (0.2, 0.8)  # the paper's break is placed within this part of the growth
TAUS = 24  # grid sizes of the relaxation time and the power-law exponent
SEEDS_TRIED = (2, 3, 4, 6, 8, 12, 16, 24)
SPANS_TRIED = (1.5, 2.0, 3.0)  # x the series' span (bins as wide: up to 3 N_BINS bins)
FORMS = ("two stages", "relaxation", "power law", "line")


@dataclass
class StageFit:
    """The best fit of every form to one binned series: rss and params per form (h0, t0, ...)."""

    t: np.ndarray
    h: np.ndarray
    rss: dict
    params: dict

    @property
    def statistic(self):
        """D = ln(least one-stage RSS / two-stage RSS)."""
        one = min(self.rss[f] for f in FORMS[1:])
        return float(np.log(max(one, 1e-300) / max(self.rss["two stages"], 1e-300)))

    @property
    def best_one_stage(self):
        return min(FORMS[1:], key=lambda f: self.rss[f])

    @property
    def best_form(self):
        """The form of least RSS per degree of freedom: the one whose residuals are the noise."""
        return min(FORMS, key=lambda f: self.rss[f] / max(self.t.size - PARAMETERS[f], 1))

    def rates(self):
        """(rapid, slow, t0, t_break) of the two-stage fit."""
        h0, t0, rapid, t_break, slow = self.params["two stages"]
        return rapid, slow, t0, t_break


@dataclass
class StageResult:
    """What `stage_test` found; verdict is "yes", "NO" or "not judged", why says why."""

    verdict: str
    why: str
    onset: float
    rapid: float
    slow: float
    t_break: float
    ratio: float
    statistic: float
    p_value: float
    power: float
    noise_sd: float
    noise_rho: float
    bins: int
    one_stage: dict = field(default_factory=dict)
    decide: dict = field(default_factory=dict)

    def to_dict(self):
        return {k: (float(v) if isinstance(v, (np.floating, float)) else v) for k, v in vars(self).items()}


def binned(t, h, n_bins=N_BINS):
    """(bin times, bin means) of h(t) over n_bins equal spans of t (NaN samples skipped)."""
    t, h = np.asarray(t, float), np.asarray(h, float)
    keep = np.isfinite(t) & np.isfinite(h)
    t, h = t[keep], h[keep]
    if t.size < 8 or not t[-1] > t[0]:
        raise InputError(f"a stage test needs at least 8 finite samples over a time span (got {t.size}).")
    n_bins = min(n_bins, t.size)
    index = np.minimum(((t - t[0]) / (t[-1] - t[0]) * n_bins).astype(int), n_bins - 1)
    counts = np.bincount(index, minlength=n_bins)
    used = counts > 0
    times = np.bincount(index, t, n_bins)[used] / counts[used]
    return times, np.bincount(index, h, n_bins)[used] / counts[used]


def _least_squares(bases, series):
    """RSS and coefficients of series (S, M) on every basis (C, M, k): (S, C), (S, C, k)."""
    gram = np.einsum("cmk,cml->ckl", bases, bases)
    inverse = np.linalg.pinv(gram, hermitian=True)
    projected = np.einsum("cmk,sm->sck", bases, series)
    coef = np.einsum("ckl,scl->sck", inverse, projected)
    rss = np.einsum("sm,sm->s", series, series)[:, None] - np.einsum("sck,sck->sc", coef, projected)
    return np.maximum(rss, 0.0), coef


def _candidates(t):
    """Per form: (bases (C, M, k), nonlinear parameters (C, ...)) over the grid of onsets etc."""
    m = t.size
    onsets = np.arange(m - 2)
    span = t[-1] - t[0]
    ramp = np.maximum(t[None, :] - t[onsets, None], 0.0)  # (onsets, M)
    ones = np.ones((onsets.size, m))
    out = {"line": (np.stack([ones, ramp], axis=-1), np.stack([t[onsets]], axis=-1))}
    taus = np.geomspace(span / m / 2, 3 * span, TAUS)
    relax = -np.expm1(-ramp[:, None, :] / taus[None, :, None])  # (onsets, taus, M)
    powers = np.geomspace(0.1, 3.0, TAUS)
    power = ramp[:, None, :] ** powers[None, :, None]
    for name, shape, grid in (("relaxation", relax, taus), ("power law", power, powers)):
        flat = shape.reshape(-1, m)
        params = np.stack(np.meshgrid(t[onsets], grid, indexing="ij"), axis=-1).reshape(-1, 2)
        out[name] = (np.stack([np.ones_like(flat), flat], axis=-1), params)
    i0, ib = np.triu_indices(m - 1, k=1)  # onset before break, break before the last bin
    first = np.clip(t[None, :], t[i0, None], t[ib, None]) - t[i0, None]
    second = np.maximum(t[None, :] - t[ib, None], 0.0)
    out["two stages"] = (
        np.stack([np.ones_like(first), first, second], axis=-1),
        np.stack([t[i0], t[ib]], axis=-1),
    )
    return out


def _params(form, grid, coef):
    """The fitted parameters (h0, t0, ...) of a form from its grid point and linear coefficients."""
    if form == "line":
        return (coef[0], grid[0], coef[1])
    if form == "two stages":
        return (coef[0], grid[0], coef[1], grid[1], coef[2])
    return (coef[0], grid[0], coef[1], grid[1])


def curve(form, params, t):
    """A form's h(t) at its parameters (as `StageFit.params` gives them)."""
    t = np.asarray(t, float)
    if form == "two stages":
        h0, t0, rapid, t_break, slow = params
        return h0 + rapid * (np.clip(t, t0, t_break) - t0) + slow * np.maximum(t - t_break, 0.0)
    ramp = np.maximum(t - params[1], 0.0)
    if form == "line":
        return params[0] + params[2] * ramp
    if form == "relaxation":
        return params[0] + params[2] * -np.expm1(-ramp / params[3])
    return params[0] + params[2] * ramp ** params[3]


def fit_forms(t, series):
    """The best fit of every form to each row of series (S, M) on times t (M): a StageFit each."""
    series = np.atleast_2d(series)
    fits = [{"rss": {}, "params": {}} for _ in range(series.shape[0])]
    for form, (bases, grid) in _candidates(t).items():
        best_rss, best_coef, best_grid = None, None, None
        for chunk in np.array_split(np.arange(grid.shape[0]), max(1, grid.shape[0] // 600)):
            rss, coef = _least_squares(bases[chunk], series)
            k = np.argmin(rss, axis=1)
            rows = np.arange(series.shape[0])
            if best_rss is None:
                best_rss, best_coef, best_grid = rss[rows, k], coef[rows, k], grid[chunk][k]
                continue
            better = rss[rows, k] < best_rss
            best_rss = np.where(better, rss[rows, k], best_rss)
            best_coef = np.where(better[:, None], coef[rows, k], best_coef)
            best_grid = np.where(better[:, None], grid[chunk][k], best_grid)
        for s, fit in enumerate(fits):
            fit["rss"][form] = float(best_rss[s])
            fit["params"][form] = tuple(float(v) for v in _params(form, best_grid[s], best_coef[s]))
    return [StageFit(t, row, fit["rss"], fit["params"]) for row, fit in zip(series, fits)]


def ar1_noise(rng, n_series, t, sd, rho):
    """(n_series, M) AR(1) noise of standard deviation sd and lag-1 correlation rho per bin."""
    shocks = rng.standard_normal((n_series, t.size))
    noise = np.empty_like(shocks)
    noise[:, 0] = shocks[:, 0]
    scale = np.sqrt(1 - rho**2)
    for k in range(1, t.size):
        noise[:, k] = rho * noise[:, k - 1] + scale * shocks[:, k]
    return sd * noise


PARAMETERS = {"two stages": 5, "relaxation": 4, "power law": 4, "line": 3}


def residual_noise(fit, form):
    """(SD, lag-1 autocorrelation in [0, 0.95]) of the noise behind a fit's residuals after its onset.

    Residuals understate both (the fit absorbs some noise): the SD is taken on n - k degrees of
    freedom (k the form's parameters) and the correlation is corrected by Kendall's bias of the
    lag-1 estimate, (1 + 3 rho) / n. Where the onset leaves too few samples to measure it (a series
    that never rises, its onset fitted to a last-bin spike), the noise is that of the whole series."""
    params = fit.params[form]
    residual, after_onset = fit.h - curve(form, params, fit.t), fit.t >= params[1]
    if np.count_nonzero(after_onset) > PARAMETERS[form] + 1:
        residual = residual[after_onset]
    n = residual.size
    if n <= PARAMETERS[form] + 1:
        return 0.0, 0.0
    rho = float(residual[1:] @ residual[:-1] / max(residual @ residual, 1e-300))
    rho = rho + (1 + 3 * rho) / n
    sd = float(np.sqrt(residual @ residual / (n - PARAMETERS[form])))
    return sd, float(np.clip(rho, 0.0, 0.95))


def simulate(rng, n_series, truth, onset, t, sd, rho, floor):
    """Series of a true curve plus AR(1) noise after the onset, clipped below at floor (or None)."""
    series = truth[None, :] + ar1_noise(rng, n_series, t, sd, rho) * (t >= onset)[None, :]
    return series if floor is None else np.maximum(series, floor)


def fast_then_slow(fit):
    """rapid > 0, slow > 0 and rapid / slow >= MIN_RATIO in a fit's two stages."""
    rapid, slow, _, _ = fit.rates()
    return rapid > 0 and slow > 0 and rapid >= MIN_RATIO * slow


def says_two_stages(fits, null_d):
    """The rule's yes for each fit: p < ALPHA against the simulated null statistics, fast then slow."""
    return np.array([p_value(f.statistic, null_d) < ALPHA and fast_then_slow(f) for f in fits])


def p_value(statistic, null_d):
    """The share of the null statistics at least as large (counting the observed one)."""
    return float((1 + np.sum(null_d >= statistic)) / (null_d.size + 1))


def paper_shape(fit, t):
    """The paper's two stages for a series: its fit's onset and end, rapid = PAPER_RATIO x slow, the
    break of its two-stage fit within the MIDDLE of the growth (t may extend past the series)."""
    h0, t0, _, t_break, _ = fit.params["two stages"]
    end = fit.t[-1]
    rise = float(np.mean(fit.h[-max(2, fit.t.size // 10) :])) - h0
    lo, hi = (t0 + f * (end - t0) for f in MIDDLE)
    t_break = float(np.clip(t_break, lo, hi))
    slow = rise / (PAPER_RATIO * (t_break - t0) + (end - t_break))
    return curve("two stages", (h0, t0, PAPER_RATIO * slow, t_break, slow), t)


def refined(form, params, t, h):
    """A form's grid-fitted parameters refined by continuous least squares (scipy), so that the
    curves the null is simulated from lie off the grid, as a real series' truth does: simulated
    from on-grid curves, the one-stage forms would fit the null better than they fit the data."""
    from scipy import optimize

    params = np.asarray(params, float)
    width = (t[-1] - t[0]) / max(t.size - 1, 1)
    low, high = np.full(params.size, -np.inf), np.full(params.size, np.inf)
    low[1], high[1] = params[1] - width, params[1] + width  # the onset within a bin of the grid's
    if form in ("relaxation", "power law"):
        low[3], high[3] = params[3] / 2, params[3] * 2
    start = np.clip(params, low + 1e-12, high - 1e-12)
    scale = max(float(np.max(np.abs(h))), np.finfo(float).tiny)  # residuals in units of the series' size
    try:  # (scipy's tolerances are absolute: unscaled, a series in um stopped where one in mm went on)
        solution = optimize.least_squares(
            lambda p: (curve(form, p, t) - h) / scale, start, bounds=(low, high)
        )
    except ValueError:
        return tuple(params)
    kept = solution.cost * 2 <= np.sum(((curve(form, params, t) - h) / scale) ** 2)
    return tuple(solution.x) if kept else tuple(params)


def operating_point(fit, t, sd, rho, floor, rng, n_sim=N_SIMULATIONS):
    """(null statistics, p-value of the fit, power on the paper's shape) at noise (sd, rho) on times t.

    The null is the fit's best one-stage form, refined off the grid (`refined`) and continued over
    t; the p-value is only meaningful where t is the fit's own times."""
    null_form = fit.best_one_stage
    null_params = refined(null_form, fit.params[null_form], fit.t, fit.h)
    null = simulate(rng, n_sim, curve(null_form, null_params, t), null_params[1], t, sd, rho, floor)
    null_d = np.array([f.statistic for f in fit_forms(t, null)])
    onset = fit.params["two stages"][1]
    paper = simulate(rng, n_sim, paper_shape(fit, t), onset, t, sd, rho, floor)
    power = float(np.mean(says_two_stages(fit_forms(t, paper), null_d)))
    return null_d, p_value(fit.statistic, null_d), power


def what_would_decide(fit, sd, rho, floor, rng, n_sim=N_SIMULATIONS // 2):
    """{seeds: the fewest seeds whose mean series (noise sd / sqrt n) reaches POWER, spans: the
    shortest run (x the span, the bins as wide) that does; None where none tried does}."""
    decide = {"seeds": None, "span_factor": None}
    low, high = 0, len(SEEDS_TRIED)  # the power rises with the seeds: bisect SEEDS_TRIED
    while low < high:
        middle = (low + high) // 2
        n = SEEDS_TRIED[middle]
        if operating_point(fit, fit.t, sd / np.sqrt(n), rho, floor, rng, n_sim)[2] >= POWER:
            high = middle
        else:
            low = middle + 1
    decide["seeds"] = SEEDS_TRIED[low] if low < len(SEEDS_TRIED) else None
    width = (fit.t[-1] - fit.t[0]) / max(fit.t.size - 1, 1)
    for factor in SPANS_TRIED:
        longer = fit.t[0] + width * np.arange(int(round(fit.t.size * factor)))
        if operating_point(fit, longer, sd, rho, floor, rng, n_sim)[2] >= POWER:
            decide["span_factor"] = factor
            break
    return decide


ROUND_OFF = 1e-9  # residual SD under this share of the series' largest value is round-off, not noise


def round_off(values):
    """The size [units of values] under which a spread of the values is round-off, not noise."""
    return ROUND_OFF * max(float(np.nanmax(np.abs(values), initial=0.0)), np.finfo(float).tiny)


def stage_test(t, h, *, seed=0, n_sim=N_SIMULATIONS, n_bins=N_BINS, decide=True, seeds=1) -> StageResult:
    """The two-stage rule on one armor series h(t), with its p-value and power at its own noise.

    Parameters
    ----------
    t, h : array
        Times and thicknesses (any units; NaN samples skipped; >= 8 finite samples).
    seed : int
        Seed of the simulations (the result is reproducible).
    n_sim : int
        Simulations for the p-value and for the power, each.
    n_bins : int
        Time bins the series is averaged into.
    decide : bool
        Where not judged, also find the seeds and run length that would decide it.
    seeds : int
        Realisations the series is the mean of (the seeds that would decide it count them).

    Returns
    -------
    StageResult
    """
    times, values = binned(t, h, n_bins)
    fit = fit_forms(times, values[None, :])[0]
    sd, rho = residual_noise(fit, fit.best_form)
    floor = 0.0 if np.nanmin(values) >= 0 else None
    rng = np.random.default_rng(seed)
    rapid, slow, onset, t_break = fit.rates()
    ratio = rapid / slow if slow > 0 else np.inf
    one_stage = {form: {"rss": fit.rss[form], "params": fit.params[form]} for form in FORMS}
    common = dict(
        onset=onset, rapid=rapid, slow=slow, t_break=t_break, ratio=ratio, statistic=fit.statistic,
        noise_sd=sd, noise_rho=rho, bins=int(times.size), one_stage=one_stage,
    )  # fmt: skip
    if not sd > round_off(values):
        return StageResult(
            "not judged",
            "the series has no noise to test against (none beyond round-off)",
            p_value=np.nan,
            power=np.nan,
            **common,
        )
    null_d, p, power = operating_point(fit, times, sd, rho, floor, rng, n_sim)
    if not power >= POWER:
        wanted = what_would_decide(fit, sd, rho, floor, rng) if decide else {}
        if wanted.get("seeds"):
            wanted["seeds"] *= seeds
        return StageResult(
            "not judged",
            f"at this noise (SD {sd:.3g}, lag-1 correlation {rho:.2f}) the test finds the paper's two "
            f"stages with power {power:.2f} < {POWER:g}; {decision_text(wanted)}",
            p_value=p, power=power, decide=wanted, **common,
        )  # fmt: skip
    passed = says_two_stages([fit], null_d)[0]
    why = (
        ""
        if passed
        else f"one stage describes it as well (p = {p:.2f} >= {ALPHA:g})"
        if not p < ALPHA
        else f"the stages are not fast then slow (rapid {rapid:.3g}, slow {slow:.3g}, ratio < {MIN_RATIO:g})"
    )
    return StageResult("yes" if passed else "NO", why, p_value=p, power=power, **common)


def decision_text(decide):
    """What would decide a series that cannot: the seeds and the run length."""
    if not decide:
        return "more seeds or a longer run would decide it"
    seeds = (
        f"the mean of {decide['seeds']} seeds"
        if decide.get("seeds")
        else "no mean of up to 24 times as many seeds"
    )
    span = (
        f"a run {decide['span_factor']:g}x as long"
        if decide.get("span_factor")
        else f"no run up to {SPANS_TRIED[-1]:g}x as long"
    )
    return f"{seeds} would decide it, or {span}"


def read_armor_series(path, column="thickness"):
    """An armor series from a CSV with a column t (as `bedarmor analyze armor` writes it) as a pandas
    Series indexed by t; InputError in one sentence for a file that is unreadable, lacks the
    columns, holds text, an infinite value or non-finite times, or whose times do not increase
    (a blank value is a missing sample)."""
    import pandas as pd

    from bedarmor.fileio import read_csv_table

    where = f"series file {str(path)!r}"
    table = read_csv_table(path, where)
    if "t" not in table or column not in table:
        raise InputError(f"{where} needs columns 't' and {column!r} (it has {', '.join(map(str, table))}).")
    values = {}
    for name in ("t", column):
        numbers = pd.to_numeric(table[name], errors="coerce")
        if numbers[table[name].notna()].isna().any():
            raise InputError(f"{where} holds a value in column {name!r} that is not a number.")
        if np.isinf(numbers).any():
            raise InputError(f"{where} holds an infinite value in column {name!r}.")
        values[name] = numbers.to_numpy(float)
    t = values["t"]
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise InputError(f"{where} needs finite times in column 't' (it has {t.size} rows).")
    if not np.all(np.diff(t) > 0):
        raise InputError(f"{where}: the times in column 't' must increase (no repeats).")
    return pd.Series(values[column], index=pd.Index(t, name="t"), name=column)
