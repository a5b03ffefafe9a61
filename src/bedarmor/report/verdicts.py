"""The verdict rules of the reproduction, one pure function per claim (docs/parameters.md).

Each takes the measured numbers and returns a Verdict: yes (True), no (False) or not judged
(None, with the reason). The rules are the paper's words turned into numbers; they are tested
with numbers on both sides of every threshold (tests/test_verdicts.py).
"""

from dataclasses import dataclass

import numpy as np

from bedarmor.measure.intervals import LEVEL, MIN_SEEDS, interval_text, mean_interval  # noqa: F401

RAPID_WINDOW = (1e2, 1e3)  # s, the paper's rapid stage
SLOW_WINDOW = (2e4, 8.64e4)  # s, late in the 24-h runs
SLOW_SPREAD = 1.5  # slow-stage rates "insensitive to Shields": max/min below this
RAPID_OVER_SLOW = 10.0  # each rapid rate this many times its slow rate
COLLAPSE_RANGE = (0.1, 10.0)  # "O(1)" for t/t_adv at J/J(0) = 1/e
COLLAPSE_SPREAD = 3.0  # "reasonable collapse": max/min of the five crossings
RISE_SE = 3.0  # q above this many standard errors
DEPLETED = 0.2  # "almost entirely depleted": phi_l below the armor falls to at most this share (round 3)
DEPLETION_START = 0.05  # below this start value there is nothing to deplete: not judged
STRONG_SHIELDS = 3.0  # 1a: rapid(4.7) / rapid(2.7) at least this ("strong"; Table S1: U_sf 12.9x, <v_x> 5.6x)
SHIELDS_ENDS = (2.7, 4.7)  # tau*_s / tau*_cs of the two ends 1a compares
THICKNESS_FACTOR = 2.0  # "reasonably good" DEM vs model thickness, at the judging scales
JUDGING_SCALES = ("column", "paper")  # beds deep and long enough to judge armor magnitudes
ADVECTIVE_EXPONENT = 1.3  # near-surface local MSD exponent at the shortest lag: "approaches ballistic"
CAGED_EXPONENT = 0.8  # deepest bin, shortest lag: caged; and at the longest lag: towards diffusive
EXPONENT_RISE = 0.3  # the deep exponent rises at least this from the short to the long lags (round 3)
BIC_MARGIN = 6.0  # 3d: two joined lines beat every one-stage form by this much BIC ("strong")
RATE_FACTOR = 2.0  # 4b: model and source stage rates agree within this factor (or 2 combined SE)
END_GAP = 1.0  # 4b: end thickness within this many d_s
RATIO_FACTOR = 3.0  # S_rn/D_rn within this factor of the model's
FIELD_HOURS = (1.0, 2.0)  # the paper's field-scale t_adv
FIELD_FACTOR = 1.5  # each end-point within this factor


@dataclass(frozen=True)
class Verdict:
    """holds: True (yes), False (no) or None (not judged); why: the reason, for no and not judged."""

    holds: bool | None
    why: str = ""

    @property
    def text(self):
        return {True: "yes", False: "NO", None: "not judged"}[self.holds]


def claim_row(id, claim, measured, paper, verdict, scale, source):
    """One row of the claims table: the claim, what was measured, the paper's words, the verdict
    (holds: True / False / None for not judged; verdict: yes / NO / not judged; why), and the
    scale and the source it was computed from."""
    return dict(
        id=id,
        claim=claim,
        measured=measured,
        paper=paper,
        holds=verdict.holds,
        verdict=verdict.text,
        why=verdict.why,
        scale=scale,
        source=source,
    )


def judged(condition, why_not):
    """Verdict(True) when condition holds, else Verdict(False, why_not)."""
    return Verdict(True) if bool(condition) else Verdict(False, why_not)


def rapid_stage(rapid_rates, shields):
    """1a: at least two runs including the SHIELDS_ENDS, rapid rates strictly increasing in Shields
    order, and rapid(4.7) / rapid(2.7) >= STRONG_SHIELDS (round 3)."""
    rates, shields = np.asarray(rapid_rates, float), np.asarray(shields, float)
    if rates.size < 2 or not np.all(np.isfinite(rates)):
        return Verdict(None, "fewer than two runs with a finite rapid-stage rate")
    ends = [np.flatnonzero(np.isclose(shields, s)) for s in SHIELDS_ENDS]
    if any(e.size == 0 for e in ends):
        return Verdict(None, "the 2.7 and 4.7 tau*_cs runs are not both there")
    order = np.argsort(shields)
    if not np.all(np.diff(rates[order]) > 0):
        return Verdict(False, "the rapid-stage rate does not rise with Shields number")
    low, high = rates[ends[0][0]], rates[ends[1][0]]
    return judged(
        low > 0 and high / low >= STRONG_SHIELDS,
        f"the rapid rate rises only {high / low:.2f}x from 2.7 to 4.7 tau*_cs (< {STRONG_SHIELDS:g})",
    )


def slow_stage(rapid_rates, slow_rates):
    """1b: slow rates all > 0, max/min < SLOW_SPREAD, each rapid rate > RAPID_OVER_SLOW x its slow rate."""
    rapid, slow = np.asarray(rapid_rates, float), np.asarray(slow_rates, float)
    if slow.size == 0 or rapid.size != slow.size or not np.all(np.isfinite(np.concatenate([rapid, slow]))):
        return Verdict(None, "no runs with finite stage rates")
    if not np.all(slow > 0):
        return Verdict(False, "a slow-stage rate is not positive")
    if not slow.max() / slow.min() < SLOW_SPREAD:
        return Verdict(False, f"slow-stage rates spread by {slow.max() / slow.min():.2f} (>= {SLOW_SPREAD})")
    return judged(
        np.all(rapid > RAPID_OVER_SLOW * slow), "a rapid stage is not 10 x faster than its slow stage"
    )


def collapse(crossings):
    """2: every 1/e crossing of J/J(0) in COLLAPSE_RANGE (t/t_adv) and max/min <= COLLAPSE_SPREAD."""
    c = np.asarray(crossings, float)
    if c.size == 0:
        return Verdict(None, "no runs")
    if not np.all(np.isfinite(c)):
        return Verdict(False, "J/J(0) never falls to 1/e in some run")
    if not np.all((c > COLLAPSE_RANGE[0]) & (c < COLLAPSE_RANGE[1])):
        return Verdict(False, "a 1/e crossing lies outside 0.1-10 t_adv")
    return judged(
        c.max() / c.min() <= COLLAPSE_SPREAD, f"the crossings spread by {c.max() / c.min():.2f} (> 3)"
    )


def rise(q, q_stderr, separation_end):
    """3a: q > RISE_SE standard errors and a positive Z_CM separation at the end (per speed, all must
    hold)."""
    q, se, sep = (np.atleast_1d(np.asarray(v, float)) for v in (q, q_stderr, separation_end))
    if q.size == 0 or not np.all(np.isfinite(np.concatenate([q, se, sep]))):
        return Verdict(None, "no run with a measured q")
    if not np.all(q > RISE_SE * se):
        return Verdict(False, "q is within 3 standard errors of 0 (or negative)")
    return judged(np.all(sep > 0), "the Z_CM separation is not positive at the end")


def exponential_then_creep(fits, z_s):
    """3b: per speed, the fit found the two zones (fit_accepted, where given), beta H > 1, rms log
    residual < 0.5, 0 < z_c < z_s, and, where creep is resolved (mean creep u_x > 2 standard
    errors), beta > gamma; unresolved creep is not judged.

    fits: sequence of dicts with beta_hat, rms_log_residual, beta, gamma, z_c [m], u_creep and
    u_creep_se [m/s] (and fit_accepted, fit_why); z_s: their surfaces [m].
    """
    unresolved = False
    if len(fits) == 0:
        return Verdict(None, "no run")
    for fit, surface in zip(fits, np.atleast_1d(z_s)):
        if fit is None or not np.isfinite(fit["beta_hat"]):
            return Verdict(None, "no velocity fit (too few moving samples)")
        if not fit.get("fit_accepted", True):
            return Verdict(False, f"the velocity fit did not find the two zones: {fit.get('fit_why', '')}")
        if not fit["beta_hat"] > 1 or not fit["rms_log_residual"] < 0.5:
            return Verdict(False, "the bed-load profile is not exponential (beta H <= 1 or residual >= 0.5)")
        if not 0 < fit["z_c"] < surface:
            return Verdict(False, "the bed-load/creep breakpoint is not inside the bed")
        if not fit["u_creep"] > 2 * fit["u_creep_se"]:
            unresolved = True
            continue
        if not fit["beta"] > fit["gamma"]:
            return Verdict(False, "the creep zone decays as fast as the bed load or faster")
    if unresolved:
        return Verdict(None, "creep not resolved: u_x below z_c is not above 2 standard errors of zero")
    return Verdict(True)


def depletion(phi_start, phi_end):
    """3c: phi_l below the armor falls to at most DEPLETED of its initial value (round 3); a start
    below DEPLETION_START has nothing to deplete: not judged."""
    if not (np.isfinite(phi_start) and np.isfinite(phi_end)):
        return Verdict(None, "no armor interface formed")
    if not phi_start >= DEPLETION_START:
        return Verdict(
            None, f"phi_l below the armor starts at {phi_start:.2f}: no large grains there to deplete"
        )
    return judged(
        phi_end <= DEPLETED * phi_start,
        f"phi_l below the armor fell only {phi_start:.2f} -> {phi_end:.2f} (not to {DEPLETED:g} of it)",
    )


TWO_STAGE_RATIO = 3.0  # "well above 1": rapid/slow at least this, and 2 errors above 1


def two_stage(scale, rapid, slow, ratio, ratio_se, bic_margin):
    """3d (round 3): the two joined lines beat every one-stage form by >= BIC_MARGIN (bic_margin =
    the least BIC of a one-stage form minus the two lines'), rapid > 0 and rapid/slow >=
    TWO_STAGE_RATIO with ratio - 2 SE > 1 (JUDGING_SCALES only)."""
    if scale not in JUDGING_SCALES:
        return Verdict(None, f"a slow stage cannot show in the {scale} scale's few seconds")
    if not np.all(np.isfinite([rapid, slow, bic_margin])):
        return Verdict(None, "no armor thickness series to fit")
    if not rapid > 0:
        return Verdict(False, "the armor does not grow in the first stage")
    if not bic_margin >= BIC_MARGIN:
        return Verdict(
            False,
            f"one stage describes the series about as well (BIC margin {bic_margin:.1f} < {BIC_MARGIN:g})",
        )
    return judged(
        ratio >= TWO_STAGE_RATIO and ratio - 2 * ratio_se > 1,
        f"rapid/slow = {ratio:.2f} +- {ratio_se:.2f} is not well above 1",
    )


def thickness_vs_model(scale, dem_slow, dem_fast, model_slow, model_fast):
    """4: DEM thicknesses > 0 and ordered; at JUDGING_SCALES also DEM/model within THICKNESS_FACTOR."""
    if not np.all(np.isfinite([dem_slow, dem_fast])):
        return Verdict(None, "no DEM thickness")
    if not (dem_slow > 0 and dem_fast > 0):
        if scale not in JUDGING_SCALES:  # round 4: a scale too short to armor cannot say the DEM does not
            return Verdict(None, f"no armor forms in the {scale} scale's few seconds (nothing to compare)")
        return Verdict(False, "no armor in a DEM run")
    if not dem_fast > dem_slow:
        return Verdict(False, "the armor is not thicker at the higher drive")
    if scale not in JUDGING_SCALES:
        return Verdict(None, f"magnitudes not judged at the {scale} scale (shallow, short beds)")
    if not (model_slow > 0 and model_fast > 0):
        return Verdict(False, "the model has no armor at the DEM's last time")
    ratios = np.array([dem_slow / model_slow, dem_fast / model_fast])
    ok = np.all((ratios >= 1 / THICKNESS_FACTOR) & (ratios <= THICKNESS_FACTOR))
    return judged(ok, "DEM and model thickness differ by more than a factor 2")


CALIBRATED_RMS = 1.0  # d_s: the calibrated model's armor thickness within one small grain of the source's


def rates_agree(model, model_se, source, source_se, factor=RATE_FACTOR):
    """Two rates agree: within `factor` of each other (same sign) or within 2 combined SE."""
    within_se = abs(model - source) <= 2 * np.hypot(model_se, source_se)
    within_factor = model * source > 0 and 1 / factor <= model / source <= factor
    return bool(within_se or within_factor)


def calibrated_prediction(scale, rms, end_gap, source_stages=None, model_stages=None):
    """4b (round 3): the model calibrated from a source's kinematics predicts its solid-equivalent
    armor: RMS <= CALIBRATED_RMS d_s and |end gap| <= END_GAP d_s (rms, end_gap in d_s); at
    JUDGING_SCALES also the same stages (`same_stages`). tiny: not judged; small: thickness only.

    source_stages, model_stages: dicts with rapid, rapid_se, slow, slow_se and verdict (the 3d
    Verdict of that series)."""
    if scale not in ("small", *JUDGING_SCALES):
        return Verdict(None, f"the {scale} scale's few seconds hold no armor to predict")
    if not np.all(np.isfinite([rms, end_gap])):
        return Verdict(None, "no calibrated model (no accepted velocity fit, or no armor series)")
    if not rms <= CALIBRATED_RMS:
        return Verdict(False, f"the model misses the source's armor by {rms:.2f} d_s (RMS)")
    if not abs(end_gap) <= END_GAP:
        return Verdict(False, f"the end thickness differs by {end_gap:+.2f} d_s")
    if scale not in JUDGING_SCALES:
        return Verdict(True, "thickness only: the stages are not judged at this scale")
    return same_stages(source_stages, model_stages)


def same_stages(source, model):
    """4b (iii): the 3d verdict is the same for the model and the source, and where both have two
    stages their rapid and slow rates agree (`rates_agree`)."""
    if source is None or model is None or source["verdict"].holds is None or model["verdict"].holds is None:
        return Verdict(None, "the stages of the source or the model cannot be judged")
    if source["verdict"].holds != model["verdict"].holds:
        have = lambda s: "two stages" if s["verdict"].holds else "not two stages"
        return Verdict(False, f"the source shows {have(source)}, the model {have(model)}")
    if not source["verdict"].holds:
        return Verdict(True, "neither the source nor the model shows two stages")
    for stage in ("rapid", "slow"):
        if not rates_agree(model[stage], model[f"{stage}_se"], source[stage], source[f"{stage}_se"]):
            return Verdict(
                False,
                f"the {stage} rates differ: model {model[stage]:.3g}, source {source[stage]:.3g}",
            )
    return Verdict(True)


def msd_regimes(alpha_shallow_short, alpha_deep_short, alpha_deep_long):
    """5 (round 3): advective near the surface (>= 1.3), caged deep at short lags (<= 0.8), and at
    the long lags the deep exponent rises by >= EXPONENT_RISE to >= 0.8 (towards diffusive)."""
    values = np.array([alpha_shallow_short, alpha_deep_short, alpha_deep_long], float)
    if not np.all(np.isfinite(values)):
        return Verdict(None, "no MSD depth bin holds enough tracks")
    if not alpha_shallow_short >= ADVECTIVE_EXPONENT:
        return Verdict(False, "near-surface grains are not advective at short lags")
    if not alpha_deep_short <= CAGED_EXPONENT:
        return Verdict(False, "deep grains are not caged at short lags")
    if not alpha_deep_long - alpha_deep_short >= EXPONENT_RISE:
        return Verdict(
            False,
            f"the deep exponent does not rise from the short to the long lags ({alpha_deep_short:.2f} -> "
            f"{alpha_deep_long:.2f}, < +{EXPONENT_RISE:g})",
        )
    return judged(alpha_deep_long >= CAGED_EXPONENT, "deep grains do not become diffusive by the longest lag")


def each_speed(verdicts):
    """One verdict for a claim judged at every speed ({label: Verdict}): NO where any is NO, yes
    only where all are yes, else not judged; the reason names the speeds."""
    if not verdicts:
        return Verdict(None, "no speed was judged")
    failed = {k: v for k, v in verdicts.items() if v.holds is False}
    if failed:
        return Verdict(False, "; ".join(f"{k}: {v.why}" for k, v in failed.items()))
    open_ = {k: v for k, v in verdicts.items() if v.holds is None}
    if open_:
        return Verdict(None, "; ".join(f"{k}: {v.why}" for k, v in open_.items()))
    notes = "; ".join(f"{k}: {v.why}" for k, v in verdicts.items() if v.why)
    return Verdict(True, notes)


def ratio_vs_model(u_z, ratio, model_ratio):
    """6: large grains rise in the bed-load zone (u_z > 0) and the ratio is within RATIO_FACTOR of the
    model's."""
    if not np.isfinite(ratio) or not np.isfinite(u_z):
        return Verdict(None, "no bed-load kinematics (no velocity fit)")
    if not u_z > 0:
        return Verdict(False, "large grains sink in the bed-load zone (u_z,l <= 0)")
    return judged(
        model_ratio / RATIO_FACTOR <= ratio <= model_ratio * RATIO_FACTOR,
        f"S_rn/D_rn = {ratio:.0f} is not within a factor 3 of {model_ratio:.0f}",
    )


def images_recover(phi_rms, u_median_error, phi_tolerance=0.05, u_tolerance=0.10):
    """7: phi_l RMS <= 0.05 and u_x median relative error <= 10 %."""
    return judged(phi_rms <= phi_tolerance and u_median_error <= u_tolerance, "the images miss phi_l or u_x")


def field_scale(low_hours, high_hours):
    """8: each t_adv end-point [h] within FIELD_FACTOR of the paper's 1 h and 2 h."""
    ok = all(
        1 / FIELD_FACTOR <= value / paper <= FIELD_FACTOR
        for value, paper in zip((low_hours, high_hours), FIELD_HOURS)
    )
    return judged(ok, "an end-point is more than a factor 1.5 from the paper's 1-2 h")


def enough_seeds(n):
    """None where n seeds suffice, else the not-judged Verdict."""
    return None if n >= MIN_SEEDS else Verdict(None, f"fewer than {MIN_SEEDS} seeds ({n})")


def depletion_over_seeds(start, end, end_se):
    """3c over seeds: the mean end + 2 SE <= DEPLETED x the mean start (start >= DEPLETION_START)."""
    if not np.all(np.isfinite([start, end, end_se])):
        return Verdict(None, "no armor interface in some seed")
    if not start >= DEPLETION_START:
        return Verdict(None, f"phi_l below the armor starts at {start:.2f}: no large grains there to deplete")
    return judged(
        end + 2 * end_se <= DEPLETED * start,
        f"phi_l below the armor falls {start:.2f} -> {end:.2f} +- {end_se:.2f}, not to {DEPLETED:g} of "
        "it at 2 SE",
    )


def thicker_at_higher_drive(slow, slow_se, fast, fast_se):
    """4 over seeds: the mean end thickness at the higher drive exceeds the lower's by > 2 combined SE."""
    if not np.all(np.isfinite([slow, slow_se, fast, fast_se])):
        return Verdict(None, "no thickness at a speed")
    return judged(
        fast - slow > 2 * np.hypot(slow_se, fast_se),
        f"the armor at the higher drive is not thicker by 2 combined SE ({fast:.3g} vs {slow:.3g})",
    )


def msd_rise_over_seeds(alpha_shallow_short, alpha_deep_short, alpha_deep_long, rise_se):
    """5 over seeds: the round-3 rule on the mean exponents, and the mean rise - 2 SE > 0."""
    verdict = msd_regimes(alpha_shallow_short, alpha_deep_short, alpha_deep_long)
    if verdict.holds is not True:
        return verdict
    rise = alpha_deep_long - alpha_deep_short
    return judged(rise - 2 * rise_se > 0, f"the deep rise {rise:.2f} +- {rise_se:.2f} is within 2 SE of 0")


# Round 4 (issue 31; docs/parameters.md, "Round 4"): ensemble verdicts by confidence interval.
RETAINED = 0.2  # 3c: at most this share of the zone's large grains left ("almost entirely depleted")
RATIO_BAND = (1 / RATIO_FACTOR, RATIO_FACTOR)  # 6: S_rn/D_rn within a factor 3 of the model's


def interval_verdict(values, above=None, below=None, what="the mean", factor=1.0, unit=""):
    """Three-way verdict of a mean over seeds by its interval (LEVEL): yes where the interval lies
    above `above` (and below `below`), NO where it lies wholly on the wrong side of either, not
    judged where it straddles one or fewer than MIN_SEEDS values are finite."""
    interval = mean_interval(values)
    text = f"{what} {interval_text(interval, factor, unit)}"
    if interval[3] < MIN_SEEDS:
        return Verdict(None, f"fewer than {MIN_SEEDS} seeds with a finite value ({interval[3]})")
    _, low, high, _ = interval
    if (above is not None and high <= above) or (below is not None and low >= below):
        return Verdict(False, text)
    if (above is None or low > above) and (below is None or high < below):
        return Verdict(True, text)
    return Verdict(None, f"{text} straddles its threshold; {seeds_to_decide(values, above, below)}")


def seeds_to_decide(values, above=None, below=None):
    """How many seeds would put the interval wholly on one side of the nearer threshold, at the
    present mean and scatter (a text)."""
    from scipy import stats

    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    mean, sd = values.mean(), values.std(ddof=1)
    gaps = [abs(mean - x) for x in (above, below) if x is not None]
    if not gaps or min(gaps) == 0:
        return "no number of seeds would decide it at this mean"
    z = stats.norm.ppf(0.5 + LEVEL / 2)
    n = max(MIN_SEEDS, int(np.ceil((z * sd / min(gaps)) ** 2)))  # t > z: at least the normal's count
    if n >= 1000:
        return "over 1000 seeds would decide it at this scatter"
    while stats.t.ppf(0.5 + LEVEL / 2, n - 1) * sd / np.sqrt(n) >= min(gaps):
        n += 1
    return f"about {n} seeds would decide it at this scatter"


def all_of(verdicts):
    """NO where any is NO, yes where all are yes, else not judged; the reasons joined."""
    verdicts = list(verdicts)
    for holds in (False, None):
        found = [v for v in verdicts if v.holds is holds]
        if found:
            return Verdict(holds, "; ".join(v.why for v in found if v.why))
    return Verdict(True, "; ".join(v.why for v in verdicts if v.why))


def rise_round4(q, separation_end):
    """3a over seeds: q and the Z_CM separation at the end, each with its interval above 0."""
    return all_of(
        [
            interval_verdict(q, above=0.0, what="q", factor=1e3, unit="mm/s"),
            interval_verdict(separation_end, above=0.0, what="separation at the end", factor=1e3, unit="mm"),
        ]
    )


def depletion_round4(zone_retained, deep_minus_zone):
    """3c over seeds: the zone below the armor keeps at most RETAINED of its large grains (interval
    below it) and keeps fewer than the bed beneath it (the deep bed's retained share minus the
    zone's, interval above 0): a depleted zone, not a bed that lost its large grains everywhere."""
    return all_of(
        [
            interval_verdict(zone_retained, below=RETAINED, what="the zone's retained share"),
            interval_verdict(deep_minus_zone, above=0.0, what="deep minus zone retained share"),
        ]
    )


def stage_verdict(result):
    """A `measure.stages.StageResult` as a Verdict."""
    holds = {"yes": True, "NO": False, "not judged": None}[result.verdict]
    detail = (
        f"onset {result.onset:.3g} s, rapid/slow {result.ratio:.3g}, p = {result.p_value:.3f}, "
        f"power {result.power:.2f}"
    )
    return Verdict(holds, f"{result.why} ({detail})" if result.why else detail)


def skill_verdict(score):
    """A `measure.score` result (or `ensemble_skill`) as a Verdict."""
    holds = {"yes": True, "NO": False, "not judged": None}[score["verdict"]]
    return Verdict(holds, score["why"])


def msd_round4(shallow_short, deep_short, deep_long, depth_deep, top, d_large):
    """5 over seeds: not judged where the deepest bin is the floor layer (its depth within d_l of the
    top's height above the floor); else the mean exponents (shallow short >= 1.3, deep short <= 0.8)
    and the deep rise (long - short) with its interval above EXPONENT_RISE."""
    depth = np.nanmean(np.asarray(depth_deep, float))
    if np.isfinite(depth) and depth > np.nanmean(np.asarray(top, float)) - d_large:
        return Verdict(None, f"the deepest MSD bin ({depth * 1e3:.1f} mm deep) is the layer on the floor")
    shallow, deep = np.nanmean(shallow_short), np.nanmean(deep_short)
    if not np.isfinite([shallow, deep]).all():
        return Verdict(None, "no MSD depth bin holds enough tracks")
    shape = all_of(
        [
            judged(
                shallow >= ADVECTIVE_EXPONENT, f"near-surface exponent {shallow:.2f} < {ADVECTIVE_EXPONENT}"
            ),
            judged(deep <= CAGED_EXPONENT, f"deep short-lag exponent {deep:.2f} > {CAGED_EXPONENT}"),
        ]
    )
    rise = np.asarray(deep_long, float) - np.asarray(deep_short, float)
    return all_of([shape, interval_verdict(rise, above=EXPONENT_RISE, what="the deep rise")])


def ratio_round4(u_z, ratio, model_ratio):
    """6 over seeds: the bed-load u_z,l interval above 0 and the S_rn/D_rn interval inside a factor
    3 of the model's."""
    low, high = (model_ratio * f for f in RATIO_BAND)
    return all_of(
        [
            interval_verdict(u_z, above=0.0, what="bed-load u_z,l", factor=1e3, unit="mm/s"),
            interval_verdict(ratio, above=low, below=high, what="S_rn/D_rn"),
        ]
    )


def thicker_round4(slow, fast):
    """4 (ordering) over seeds: the end thickness at the higher drive minus the lower's, by Welch's
    interval (LEVEL) above 0 [m]."""
    from scipy import stats

    slow, fast = (np.asarray(v, float)[np.isfinite(v)] for v in (slow, fast))
    if min(slow.size, fast.size) < MIN_SEEDS:
        return Verdict(None, f"fewer than {MIN_SEEDS} seeds with a thickness at a speed")
    va, vb = slow.var(ddof=1) / slow.size, fast.var(ddof=1) / fast.size
    dof = (va + vb) ** 2 / (va**2 / (slow.size - 1) + vb**2 / (fast.size - 1)) if va + vb > 0 else np.inf
    gap = float(fast.mean() - slow.mean())
    half = stats.t.ppf(0.5 + LEVEL / 2, dof) * np.sqrt(va + vb)
    low, high = (gap - half) * 1e3, (gap + half) * 1e3
    text = f"thicker at the higher drive by {gap * 1e3:.3g} [{low:.3g}, {high:.3g}] mm"
    if gap + half <= 0:
        return Verdict(False, text)
    return Verdict(True, text) if gap - half > 0 else Verdict(None, f"{text} straddles 0")
