"""A predicted armor series scored against trivial references (round 4, issue 31 part 2).

Both series are put on the measured series' time bins (`stages.binned`: the prediction interpolated
onto the measured times, then both averaged in the same N_BINS bins). skill = 1 - MSE(prediction) /
MSE(reference): 1 is perfect, 0 no better than the reference, below 0 worse. Its error is that of
the mean loss differential d = (reference - measured)^2 - (prediction - measured)^2, autocorrelated
in time: the Newey-West (Bartlett) variance of its sum (the Diebold-Mariano test of forecasts).

References, each a trivial prediction a model must beat to be worth having: no armor (zeros),
always; straight growth (a line from the measured first bin to the mean of its last tenth: handed
the measured end, it knows nothing of the shape), always; and any series given (the paper's model
at the same drive, the interpolation between other drives).

The rule (`score_prediction`): **not judged** when the measured armor does not stand above its noise
(rise / noise SD < MIN_SNR, the noise as `stages` measures it), when a perfect prediction would pass
less than POWER of the time at that noise (simulated: the measured series' best smooth form,
`stages.fit_forms`, plus AR(1) noise of its SD and lag-1 correlation, predicted by that form
itself), or when a reference equals the measured series; **yes** when, against every reference, the
skill is >= MIN_SKILL and its one-sided 95 % lower bound above 0; **NO** when the upper bound is at
or below 0 (no better than that reference) or below MIN_SKILL against any; otherwise not judged."""

import numpy as np

from bedarmor.errors import InputError
from bedarmor.measure.intervals import MIN_SEEDS, interval_text, mean_interval
from bedarmor.measure.kinematics import long_run_sum_variance
from bedarmor.measure.stages import POWER, binned, curve, fit_forms, residual_noise, round_off, simulate

MIN_SNR = 3.0  # the armor's rise at least this many noise SDs before a prediction of it is judged
Z_ONE_SIDED = 1.645  # 95 % one-sided
MIN_SKILL = 0.25  # a prediction worth having removes at least a quarter of a reference's squared error
N_SIMULATIONS = 200  # simulated measured series for the power of a perfect prediction


def aligned(predicted, measured):
    """The prediction interpolated onto the measured times inside its span: (t, predicted, measured)
    as arrays (Series indexed by t [s]; NaN samples of either dropped)."""
    measured = measured.dropna()
    predicted = predicted.dropna().sort_index()
    if predicted.index.size < 2 or measured.empty:
        raise InputError("a score needs a prediction with >= 2 samples and a measured series.")
    t = measured.index.to_numpy(float)
    inside = (t >= predicted.index[0]) & (t <= predicted.index[-1])
    if inside.sum() < 8:
        raise InputError(
            f"the prediction covers {int(inside.sum())} of the measured times (needs >= 8); give one over "
            "the measured span."
        )
    values = np.interp(t[inside], predicted.index.to_numpy(float), predicted.to_numpy(float))
    return t[inside], values, measured.to_numpy(float)[inside]


def on_times(series, t, name):
    """A reference Series interpolated onto the times t, which it must span (to a part in 1e6)."""
    series = series.dropna().sort_index()
    index = series.index.to_numpy(float)
    slack = 1e-6 * max(t[-1] - t[0], 1e-300)
    if series.size < 2 or index[0] > t[0] + slack or index[-1] < t[-1] - slack:
        raise InputError(f"the reference '{name}' does not span the measured times {t[0]:g}-{t[-1]:g}.")
    return np.interp(t, index, series.to_numpy(float))


def skill(predicted, measured, reference):
    """{skill, lower, upper (one-sided 95 %; at most 1, a perfect prediction's skill), mse,
    mse_reference} of a prediction against a reference on the same samples (arrays); skill NaN where
    the reference is exact (MSE 0 to round-off)."""
    predicted, measured, reference = (np.asarray(v, float) for v in (predicted, measured, reference))
    loss_p, loss_r = (predicted - measured) ** 2, (reference - measured) ** 2
    mse_p, mse_r = float(loss_p.mean()), float(loss_r.mean())
    if not mse_r > round_off(measured) ** 2:
        return {"skill": np.nan, "lower": np.nan, "upper": np.nan, "mse": mse_p, "mse_reference": mse_r}
    d = loss_r - loss_p
    se = np.sqrt(long_run_sum_variance(d - d.mean())) / d.size
    value = 1 - mse_p / mse_r
    return {
        "skill": value,
        "lower": value - Z_ONE_SIDED * se / mse_r,
        "upper": min(value + Z_ONE_SIDED * se / mse_r, 1.0),
        "mse": mse_p,
        "mse_reference": mse_r,
    }


def straight_growth(measured):
    """The straight-growth reference: a line from the first bin to the mean of the last tenth."""
    end = float(np.mean(measured[-max(2, measured.size // 10) :]))
    return np.linspace(measured[0], end, measured.size)


def noise_of(t, measured):
    """(rise, SD, lag-1 correlation, smooth curve) of a binned measured series: the noise about its
    best form of the four (as the stage test measures it), the curve that form."""
    fit = fit_forms(t, measured[None, :])[0]
    best = fit.best_form
    sd, rho = residual_noise(fit, best)
    rise = float(np.mean(measured[-max(2, measured.size // 10) :]) - fit.params[best][0])
    return rise, sd, rho, curve(best, fit.params[best], t)


def skills(predicted, measured, fixed):
    """{reference: skill dict} of a binned prediction: no armor, straight growth and the fixed ones."""
    out = {
        "no armor": skill(predicted, measured, np.zeros_like(measured)),
        "straight growth": skill(predicted, measured, straight_growth(measured)),
    }
    out.update({name: skill(predicted, measured, ref) for name, ref in fixed.items()})
    return out


def perfect_skills(t, truth, fixed, sd, rho, seed=0, n_sim=N_SIMULATIONS):
    """The skills of a perfect prediction (truth itself) on simulated sources (truth plus the
    measured noise): a list of n_sim `skills` dicts."""
    rng = np.random.default_rng(seed)
    floor = 0.0 if np.min(truth) >= 0 else None
    series = simulate(rng, n_sim, truth, t[0], t, sd, rho, floor)
    return [skills(truth, m, fixed) for m in series]


def perfect_power(simulated):
    """The share of the simulated sources whose perfect prediction the rule passes: whether this
    source's noise lets a right prediction be recognised."""
    return float(np.mean([skill_verdict(s, np.inf)[0] == "yes" for s in simulated]))


def score_prediction(predicted, measured, references=None, *, scale=1.0, seed=0) -> dict:
    """RMS, end gap and skill against every reference, and the verdict (module docstring).

    Parameters
    ----------
    predicted, measured : pandas.Series
        Thickness indexed by t [s] (any length unit; the prediction is interpolated onto the
        measured times).
    references : dict, optional
        {name: Series} besides no armor and straight growth, each interpolated like the prediction.
    scale : float
        Unit of the RMS, end gap, rise and noise in the output (e.g. d_s in m).
    seed : int
        Seed of the power's simulations.

    Returns
    -------
    dict
        span (the scored times [s], where the prediction covers the measured series), measured_span,
        samples, bins, rms, end_gap, rise, noise_sd, noise_rho, snr, power, skill {name: {skill,
        lower, upper, mse, mse_reference}}, verdict ("yes", "NO", "not judged"), why.
    """
    t, pred, meas = aligned(predicted, measured)
    fixed = {name: on_times(series, t, name) for name, series in (references or {}).items()}
    bins, meas_b = binned(t, meas)
    pred_b = binned(t, pred)[1]
    fixed_b = {name: binned(t, values)[1] for name, values in fixed.items()}
    rise, sd, rho, smooth = noise_of(bins, meas_b)
    tiny = round_off(meas_b)
    sd = sd if sd > tiny else 0.0
    snr = rise / sd if sd > 0 else (np.inf if rise > tiny else 0.0)
    end = max(2, t.size // 20)
    span = measured.dropna().index
    out = {
        "span": [float(t[0]), float(t[-1])],
        "measured_span": [float(span[0]), float(span[-1])],
        "samples": int(t.size),
        "bins": int(bins.size),
        "rms": float(np.sqrt(np.mean((pred - meas) ** 2)) / scale),
        "end_gap": float((pred[-end:].mean() - meas[-end:].mean()) / scale),
        "rise": rise / scale,
        "noise_sd": sd / scale,
        "noise_rho": rho,
        "snr": float(snr),
        "skill": skills(pred_b, meas_b, fixed_b),
    }
    simulated = perfect_skills(bins, smooth, fixed_b, sd, rho, seed) if sd > 0 else []
    out["power"] = perfect_power(simulated) if simulated else 1.0  # noise-free: a perfect one is seen
    out["simulated"] = {name: [s[name]["skill"] for s in simulated] for name in out["skill"]}
    out["verdict"], out["why"] = skill_verdict(out["skill"], snr, out["power"])
    return out


def skill_verdict(skills, snr, power=1.0):
    """(verdict, why) from {reference: {skill, lower, upper}}, the measured series' SNR and the
    power of a perfect prediction at its noise."""
    if not snr >= MIN_SNR:
        return (
            "not judged",
            f"the measured armor does not stand above its noise (rise {snr:.1f} SD < {MIN_SNR:g})",
        )
    if not power >= POWER:
        return (
            "not judged",
            f"at this noise a perfect prediction would pass with power {power:.2f} < {POWER:g}",
        )
    exact = [name for name, s in skills.items() if not np.isfinite(s["skill"])]
    if exact:
        return "not judged", f"the measured series equals the reference '{exact[0]}'"
    worse = [name for name, s in skills.items() if s["upper"] <= 0]
    if worse:
        s = skills[worse[0]]
        return "NO", f"no better than {worse[0]} (skill {s['skill']:.2f}, upper bound {s['upper']:.2f})"
    small = [name for name, s in skills.items() if not s["skill"] >= MIN_SKILL]
    if small and skills[small[0]]["upper"] < MIN_SKILL:
        s = skills[small[0]]
        return "NO", f"hardly better than {small[0]} (skill {s['skill']:.2f}, upper bound {s['upper']:.2f})"
    unsure = [name for name, s in skills.items() if not (s["lower"] > 0 and s["skill"] >= MIN_SKILL)]
    if unsure:
        s = skills[unsure[0]]
        return (
            "not judged",
            f"the skill against {unsure[0]} is not clearly above {MIN_SKILL:g} ({s['skill']:.2f}, "
            f"{s['lower']:.2f} to {s['upper']:.2f})",
        )
    return "yes", ""


def interval_rule(per_reference):
    """(verdict, why) of {reference: per-seed skills}: yes where, against every reference, the mean
    skill is >= MIN_SKILL and the lower bound of its interval (report.verdicts.LEVEL) above 0; NO where
    any interval's upper bound is at or below 0 or below MIN_SKILL; else not judged."""
    intervals = {name: mean_interval(values) for name, values in per_reference.items()}
    if min(i[3] for i in intervals.values()) < MIN_SEEDS:
        return "not judged", f"fewer than {MIN_SEEDS} seeds with armor above their noise"
    for name, (_, _, high, _) in intervals.items():
        if high <= 0 or high < MIN_SKILL:
            return "NO", f"no better than {name} over seeds (skill {interval_text(intervals[name])})"
    for name, (mean, low, _, _) in intervals.items():
        if not (mean >= MIN_SKILL and low > 0):
            return (
                "not judged",
                f"the skill against {name} over seeds, {interval_text(intervals[name])}, is unsure",
            )
    return "yes", "; ".join(f"skill against {k} {interval_text(v)}" for k, v in intervals.items())


def ensemble_skill(scores):
    """The skill rule over seeds (docs/parameters.md, round 4): each seed's `score_prediction` (seeds
    whose armor is not MIN_SNR above its noise left out); the per-seed skills' interval against every
    reference, and the rule's power for perfect predictions (each seed's simulated skills, trial by
    trial), not judged below POWER. Returns {verdict, why, power, seeds, skill {ref: interval}}."""
    kept = [s for s in scores if s["snr"] >= MIN_SNR and s.get("simulated")]
    names = list(scores[0]["skill"]) if scores else []
    per_reference = {name: [s["skill"][name]["skill"] for s in kept] for name in names}
    out = {"seeds": len(kept), "skill": {k: mean_interval(v) for k, v in per_reference.items()}}
    trials = min((len(s["simulated"][names[0]]) for s in kept), default=0)
    passed = [
        interval_rule({name: [s["simulated"][name][k] for s in kept] for name in names})[0] == "yes"
        for k in range(trials)
    ]
    out["power"] = float(np.mean(passed)) if passed else np.nan
    verdict, why = interval_rule(per_reference) if names else ("not judged", "no seed has a prediction")
    if verdict != "not judged" and not out["power"] >= POWER:
        verdict, why = (
            "not judged",
            f"over these seeds a perfect prediction would pass with power {out['power']:.2f}",
        )
    out["verdict"], out["why"] = verdict, why
    return out
