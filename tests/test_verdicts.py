"""Every verdict rule of the reproduction, fed numbers just inside and just outside it
(docs/parameters.md)."""

import math

import pytest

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


def test_rapid_stage_must_rise_with_shields():
    assert v.rapid_stage([1, 2, 3, 4, 5]).holds is True
    assert v.rapid_stage([1, 2, 3, 3, 5]).holds is False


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


@pytest.mark.parametrize("end, holds", [(0.165, True), (0.1651, False), (0.3, False)])
def test_depletion_by_at_least_half(end, holds):
    assert v.depletion(0.33, end).holds is holds


def test_depletion_without_interface_is_not_judged():
    assert v.depletion(math.nan, math.nan).holds is None


def test_thickness_is_never_yes_at_a_scale_that_cannot_judge_it():
    verdict = v.thickness_vs_model("small", 1e-3, 2e-3, 1e-3, 2e-3)
    assert verdict.holds is None and "small" in verdict.why
    assert v.thickness_vs_model("small", 0.0, 2e-3, 1e-3, 2e-3).holds is False  # no armor: a plain no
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
        ((1.31, 0.79, 0.81), True),
        ((1.29, 0.79, 0.81), False),
        ((1.31, 0.81, 0.9), False),
        ((1.31, 0.5, 0.79), False),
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
    assert v.two_stage("small", 0.4, 0.02, 20.0, 2.0).holds is None


@pytest.mark.parametrize(
    "ratio, se, holds", [(3.0, 0.99, True), (2.99, 0.1, False), (3.5, 1.26, False), (20.0, 2.0, True)]
)
def test_two_stage_ratio_well_above_one(ratio, se, holds):
    assert v.two_stage("column", 0.4, 0.4 / ratio, ratio, se).holds is holds


def test_two_stage_without_growth_is_no():
    assert v.two_stage("column", -0.1, 0.02, -5.0, 1.0).holds is False


@pytest.mark.parametrize(
    "rms, ratio, se, holds",
    [
        (1.0, 3.0, 0.99, True),  # at both limits
        (1.01, 20.0, 1.0, False),  # misses the armor by more than one small grain
        (0.5, 2.99, 0.1, False),  # one stage only
        (0.5, 3.5, 1.26, False),  # two stages within 2 SE of 1
    ],
)
def test_calibrated_model_predicts_the_dem_armor(rms, ratio, se, holds):
    assert v.calibrated_model("column", rms, ratio, se).holds is holds


def test_calibrated_model_is_not_judged_on_short_beds_or_without_a_model():
    assert v.calibrated_model("small", 0.1, 20.0, 1.0).holds is None
    assert v.calibrated_model("paper", float("nan"), float("nan"), float("nan")).holds is None
