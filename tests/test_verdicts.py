"""Every verdict rule of the reproduction, fed numbers just inside and just outside it
(docs/parameters.md)."""

import math

import numpy as np
import pytest

from bedarmor.measure.armor import stage_bic
from bedarmor.report import verdicts as v

FIT = {
    "beta_hat": 13.0,
    "rms_log_residual": 0.3,
    "beta": 600.0,
    "gamma": 100.0,
    "z_c": 0.01,
    "u_creep": 2.1e-5,
    "u_creep_se": 1e-5,
}


SHIELDS = [2.7, 3.8, 4.1, 4.4, 4.7]


@pytest.mark.parametrize(
    "rates, holds",
    [
        ([1, 2, 3, 4, 5], True),
        ([1, 2, 3, 3, 5], False),  # not strictly rising
        ([1, 1.5, 2, 2.5, 3.0], True),  # 3x from 2.7 to 4.7: strong, just
        ([1, 1.5, 2, 2.5, 2.99], False),  # the look-alike: any rise passed before round 3
    ],
)
def test_rapid_stage_must_rise_strongly_with_shields(rates, holds):
    assert v.rapid_stage(rates, SHIELDS).holds is holds


def test_rapid_stage_needs_both_ends_and_two_runs():
    assert v.rapid_stage([], []).holds is None
    assert v.rapid_stage([5.0], [4.7]).holds is None  # a list of one run passed before round 3
    assert v.rapid_stage([1.0, 5.0], [2.7, 4.4]).holds is None  # no 4.7 run
    assert v.rapid_stage([1.0, 5.0], [2.7, 4.7]).holds is True


@pytest.mark.parametrize("spread, holds", [(1.49, True), (1.51, False)])
def test_slow_stage_spread(spread, holds):
    assert v.slow_stage([100] * 2, [1.0, spread]).holds is holds


@pytest.mark.parametrize("rapid, holds", [(10.1, True), (9.9, False)])
def test_rapid_stage_must_be_ten_times_the_slow(rapid, holds):
    assert v.slow_stage([rapid, 100], [1.0, 1.0]).holds is holds


def test_a_non_positive_slow_rate_fails():
    assert v.slow_stage([100, 100], [0.0, 1.0]).holds is False


@pytest.mark.parametrize(
    "crossings, holds",
    [
        ([0.11, 0.3], True),
        ([0.09, 0.2], False),
        ([1, 9.9], False),
        ([1.0, 2.99], True),
        ([1.0, 3.01], False),
        ([1.0, math.nan], False),
    ],
)
def test_collapse_range_and_spread(crossings, holds):
    assert v.collapse(crossings).holds is holds


@pytest.mark.parametrize("q, holds", [(3.01, True), (2.99, False), (-5.0, False)])
def test_rise_needs_three_newey_west_errors(q, holds):
    assert v.rise([q, 10.0], [1.0, 1.0], [1e-4, 1e-4]).holds is holds


def test_rise_needs_a_positive_separation():
    assert v.rise([10.0], [1.0], [-1e-5]).holds is False


@pytest.mark.parametrize(
    "change, holds",
    [
        ({}, True),
        ({"beta_hat": 0.99}, False),
        ({"rms_log_residual": 0.51}, False),
        ({"gamma": 600.0}, False),
        ({"gamma": 601.0}, False),
        ({"z_c": 0.0}, False),
        ({"z_c": 0.0121}, False),
        ({"z_c": 0.0119}, True),
    ],
)
def test_exponential_decay_then_slower_creep_inside_the_bed(change, holds):
    assert v.exponential_then_creep([{**FIT, **change}], [0.012]).holds is holds


def test_creep_within_noise_of_zero_is_not_judged_not_yes():
    verdict = v.exponential_then_creep([{**FIT, "u_creep": 1.9e-5, "gamma": 900.0}], [0.012])
    assert verdict.holds is None and "not resolved" in verdict.why
    assert v.exponential_then_creep([{**FIT, "u_creep": 1.9e-5, "beta_hat": 0.5}], [0.012]).holds is False


def test_no_fit_is_not_judged():
    assert v.exponential_then_creep([None], [0.012]).holds is None


@pytest.mark.parametrize("end, holds", [(0.066, True), (0.0661, False), (0.165, False), (0.3, False)])
def test_depletion_almost_entire_to_a_fifth(end, holds):
    assert v.depletion(0.33, end).holds is holds  # 0.165, half, passed before round 3


def test_depletion_without_interface_or_large_grains_is_not_judged():
    assert v.depletion(math.nan, math.nan).holds is None
    assert v.depletion(0.0, 0.0).holds is None  # 0 -> 0 passed before round 3
    assert v.depletion(0.049, 0.0).holds is None
    assert v.depletion(0.05, 0.0).holds is True


def test_thickness_is_never_yes_at_a_scale_that_cannot_judge_it():
    verdict = v.thickness_vs_model("small", 1e-3, 2e-3, 1e-3, 2e-3)
    assert verdict.holds is None and "small" in verdict.why
    assert v.thickness_vs_model("small", 0.0, 2e-3, 1e-3, 2e-3).holds is None  # too short to armor (round 4)
    assert v.thickness_vs_model("column", 0.0, 2e-3, 1e-3, 2e-3).holds is False  # no armor in 60 s: NO
    assert v.thickness_vs_model("small", 2e-3, 1e-3, 1e-3, 2e-3).holds is False  # wrong order


def test_a_model_without_armor_fails_the_magnitude_test():
    assert v.thickness_vs_model("column", 1e-3, 2e-3, 0.0, 2e-3).holds is False


@pytest.mark.parametrize("dem_fast, holds", [(3.99e-3, True), (4.01e-3, False), (1.01e-3, True)])
def test_thickness_within_a_factor_two_at_the_column_scale(dem_fast, holds):
    assert v.thickness_vs_model("column", 1e-3, dem_fast, 1e-3, 2e-3).holds is holds
    assert v.thickness_vs_model("column", 0.49e-3, 1e-3, 1e-3, 1e-3).holds is False


@pytest.mark.parametrize(
    "alphas, holds",
    [
        ((1.31, 0.79, 0.81), False),  # caged, then a rise of only 0.02
        ((1.29, 0.79, 0.81), False),
        ((1.31, 0.81, 0.9), False),
        ((1.31, 0.5, 0.79), False),  # rises 0.29 and not to 0.8
        ((1.31, 0.51, 0.81), True),  # a rise of 0.30
        ((1.31, 0.52, 0.81), False),  # 0.29
        ((1.3, 0.8, 0.8), False),  # the look-alike: a flat exponent passed before round 3
    ],
)
def test_msd_regimes(alphas, holds):
    assert v.msd_regimes(*alphas).holds is holds


@pytest.mark.parametrize("ratio, holds", [(107, True), (105, False), (953, True), (955, False)])
def test_ratio_within_a_factor_three_of_the_model(ratio, holds):
    assert v.ratio_vs_model(1e-4, ratio, 318.0).holds is holds


def test_sinking_large_grains_fail_the_ratio_claim_whatever_the_ratio():
    assert v.ratio_vs_model(-1e-4, 318.0, 318.0).holds is False


@pytest.mark.parametrize("phi, u, holds", [(0.049, 0.09, True), (0.051, 0.09, False), (0.049, 0.11, False)])
def test_images(phi, u, holds):
    assert v.images_recover(phi, u).holds is holds


@pytest.mark.parametrize(
    "low, high, holds", [(0.83, 1.39, True), (0.66, 2.0, False), (1.0, 3.01, False), (1.49, 2.99, True)]
)
def test_field_scale_end_points_within_a_factor_one_and_a_half(low, high, holds):
    assert v.field_scale(low, high).holds is holds


def test_two_stage_is_not_judged_where_a_slow_stage_cannot_show():
    assert v.two_stage("small", 0.4, 0.02, 20.0, 2.0, 30.0).holds is None
    assert v.two_stage("column", math.nan, math.nan, math.nan, math.nan, math.nan).holds is None


@pytest.mark.parametrize(
    "ratio, se, margin, holds",
    [(3.0, 0.99, 6.0, True), (2.99, 0.1, 30.0, False), (3.5, 1.26, 30.0, False), (20.0, 2.0, 5.99, False)],
)
def test_two_stage_ratio_well_above_one_and_beating_one_stage(ratio, se, margin, holds):
    assert v.two_stage("column", 0.4, 0.4 / ratio, ratio, se, margin).holds is holds


def test_two_stage_without_growth_is_no():
    assert v.two_stage("column", -0.1, 0.02, -5.0, 1.0, 30.0).holds is False


def stage_verdict(t, h):
    fit, bic = stage_bic(t, h)
    margin = min(value for form, value in bic.items() if form != "two stages") - bic["two stages"]
    return v.two_stage("column", fit.rapid, fit.slow, fit.ratio, fit.ratio_se, margin), margin


def test_a_single_relaxation_is_not_two_stages():
    """The look-alike of issue 23: h_inf (1 - exp(-t / 20 s)) passed 3d before round 3 (ratio 4.2)."""
    t = np.arange(0, 60, 0.05)
    h = 3e-3 * -np.expm1(-t / 20.0) + np.random.default_rng(0).normal(0, 2e-5, t.size)
    verdict, margin = stage_verdict(t, h)
    assert verdict.holds is False and margin < v.BIC_MARGIN


def test_a_rapid_then_slow_growth_is_two_stages():
    t = np.arange(0, 60, 0.05)
    rng = np.random.default_rng(1)
    h = np.where(t < 10, 2e-4 * t, 2e-3 + 1e-5 * (t - 10)) + rng.normal(0, 2e-5, t.size)
    verdict, margin = stage_verdict(t, h)
    assert verdict.holds is True and margin >= v.BIC_MARGIN


STAGES = {"rapid": 1e-4, "rapid_se": 1e-5, "slow": 1e-5, "slow_se": 1e-6, "verdict": v.Verdict(True)}


@pytest.mark.parametrize(
    "rms, gap, holds",
    [(1.0, 1.0, True), (1.01, 0.0, False), (0.5, -1.01, False), (0.5, 1.01, False)],
)
def test_calibrated_prediction_thickness(rms, gap, holds):
    assert v.calibrated_prediction("column", rms, gap, STAGES, STAGES).holds is holds


def test_calibrated_prediction_needs_the_same_stages():
    one_stage = {**STAGES, "verdict": v.Verdict(False, "one stage")}
    assert v.calibrated_prediction("column", 0.2, 0.1, STAGES, one_stage).holds is False
    assert v.calibrated_prediction("column", 0.2, 0.1, one_stage, one_stage).holds is True
    fast = {**STAGES, "rapid": 2.01e-4, "rapid_se": 1e-6}  # 2.01x, 20 combined SE apart
    assert v.calibrated_prediction("column", 0.2, 0.1, STAGES, fast).holds is False
    near = {**STAGES, "rapid": 1.99e-4, "rapid_se": 1e-6}
    assert v.calibrated_prediction("column", 0.2, 0.1, STAGES, near).holds is True


def test_calibrated_prediction_by_scale():
    assert v.calibrated_prediction("tiny", 0.1, 0.0).holds is None
    small = v.calibrated_prediction("small", 0.1, 0.0)
    assert small.holds is True and "stages are not judged" in small.why
    assert v.calibrated_prediction("column", math.nan, math.nan).holds is None
    unjudged = {**STAGES, "verdict": v.Verdict(None, "short")}
    assert v.calibrated_prediction("column", 0.1, 0.0, unjudged, STAGES).holds is None


def test_every_speed_must_hold():
    yes, no, open_ = v.Verdict(True), v.Verdict(False, "x"), v.Verdict(None, "y")
    assert v.each_speed({"0.05": yes, "0.08": yes}).holds is True
    assert v.each_speed({"0.05": no, "0.08": yes}).holds is False
    assert v.each_speed({"0.05": open_, "0.08": yes}).holds is None
    assert v.each_speed({"0.05": open_, "0.08": no}).holds is False
    assert v.each_speed({}).holds is None


def test_empty_inputs_are_not_judged():
    assert v.rise([], [], []).holds is None
    assert v.exponential_then_creep([], []).holds is None
    assert v.slow_stage([], []).holds is None
    assert v.collapse([]).holds is None


def test_claims_over_seeds_need_three_seeds():
    assert v.enough_seeds(2).holds is None and "fewer than 3 seeds" in v.enough_seeds(2).why
    assert v.enough_seeds(3) is None


@pytest.mark.parametrize("end, se, holds", [(0.05, 0.0099, True), (0.05, 0.0101, False), (0.07, 0.0, False)])
def test_depletion_over_seeds_takes_the_scatter_in(end, se, holds):
    assert v.depletion_over_seeds(0.35, end, se).holds is holds  # 0.2 x 0.35 = 0.07


TWO_SE = 2 * np.hypot(1e-4, 1e-4)


@pytest.mark.parametrize("fast, holds", [(2.0e-3 + TWO_SE * 1.001, True), (2.0e-3 + TWO_SE * 0.999, False)])
def test_thicker_at_the_higher_drive_by_two_combined_errors(fast, holds):
    assert v.thicker_at_higher_drive(2.0e-3, 1e-4, fast, 1e-4).holds is holds


@pytest.mark.parametrize("rise_se, holds", [(0.19, True), (0.21, False)])
def test_the_deep_rise_over_seeds_must_clear_two_errors(rise_se, holds):
    assert v.msd_rise_over_seeds(1.4, 0.4, 0.8, rise_se).holds is holds  # rise 0.4


def test_creep_against_the_drive_is_not_creep_and_is_not_called_zero():
    """Deep grains moving backwards at 4 standard errors are not the paper's creep (no yes), and the
    reason does not call them zero."""
    backwards = {**FIT, "u_creep": -4 * FIT["u_creep_se"]}
    verdict = v.exponential_then_creep([backwards], [0.012])
    assert verdict.holds is None and "not above 2 standard errors" in verdict.why
