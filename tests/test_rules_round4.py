"""Round 4's rules (issue 31): the onset-aware two-stage test and the skill score, each held to its
error rates on synthetic series whose truth is known (fixed seeds)."""

import numpy as np
import pandas as pd
import pytest

from bedarmor.errors import InputError
from bedarmor.measure import stages
from bedarmor.measure.score import ensemble_skill, score_prediction

T = np.linspace(0.0, 60.0, 1201)  # a column run's frames: 60 s at 20 Hz
ONSET = 9.0  # s, the DEM series' first armor (4-23 s)


def two_stages(t=T, rapid=0.1, slow=0.01, t_break=25.0):
    return stages.curve("two stages", (0.0, ONSET, rapid, t_break, slow), t)


LOOK_ALIKES = {  # one-stage series that end where two_stages() ends (1.95), each with an onset
    "relaxation": lambda t: stages.curve("relaxation", (0.0, ONSET, 1.95, 8.0), t),
    "power law": lambda t: stages.curve("power law", (0.0, ONSET, 1.95 / 51.0**0.4, 0.4), t),
    "line": lambda t: stages.curve("line", (0.0, ONSET, 1.95 / 51.0), t),
}


def noisy(truth, sd, rho, seed, t=T):
    """truth plus AR(1) noise after the onset, clipped at zero, as a DEM thickness series is."""
    rng = np.random.default_rng(seed)
    return stages.simulate(rng, 1, truth, ONSET, t, sd, rho, 0.0)[0]


def test_clear_two_stages_are_found_with_their_rates():
    result = stages.stage_test(T, noisy(two_stages(), 0.03, 0.9, 1), n_sim=100, decide=False)
    assert result.verdict == "yes" and result.p_value < 0.05 and result.power >= 0.8
    assert result.rapid == pytest.approx(0.1, rel=0.15) and result.slow == pytest.approx(0.01, rel=0.3)
    assert result.onset == pytest.approx(ONSET, abs=1.0) and result.t_break == pytest.approx(25, abs=2)


@pytest.mark.parametrize("form", sorted(LOOK_ALIKES))
def test_one_stage_forms_with_an_onset_are_not_two_stages(form):
    result = stages.stage_test(T, noisy(LOOK_ALIKES[form](T), 0.03, 0.9, 2), n_sim=100, decide=False)
    assert result.verdict == "NO" and result.power >= 0.8


@pytest.mark.parametrize("form", ["relaxation", "power law"])
def test_false_positive_rate_on_look_alikes_at_dem_noise_is_at_most_five_percent(form):
    """30 look-alikes at a DEM-like noise (per-frame SD 0.1 of a ~2 d_s rise, lag-1 correlation 0.9):
    at a 5 % rate, 6 or more yes would happen by chance 1.6 % of the time."""
    yes = sum(
        stages.stage_test(
            T, noisy(LOOK_ALIKES[form](T), 0.1, 0.9, s), seed=s, n_sim=100, decide=False
        ).verdict
        == "yes"
        for s in range(30)
    )
    assert yes <= 5


def test_power_on_the_papers_shape_at_a_noise_it_can_judge():
    truth = two_stages(rapid=0.15, slow=0.015, t_break=20.0)
    verdicts = [
        stages.stage_test(T, noisy(truth, 0.05, 0.9, 100 + s), seed=s, n_sim=100, decide=False).verdict
        for s in range(20)
    ]
    assert verdicts.count("yes") >= 14  # power >= 0.8 expected; 14 of 20 leaves room for chance


def test_a_series_hidden_in_its_noise_is_not_judged_and_says_what_would_decide_it():
    result = stages.stage_test(T, noisy(two_stages(rapid=0.02, slow=0.004), 0.6, 0.9, 3), n_sim=60)
    assert result.verdict == "not judged" and result.power < 0.8
    assert result.decide["seeds"] is None or result.decide["seeds"] >= 2
    assert "would decide it" in result.why


@pytest.mark.parametrize(
    "h",
    [np.zeros_like(T), np.maximum(T - 20.0, 0.0) * 0.05, np.where(T > 30, 1.0, 0.0)],
    ids=["zeros", "line", "step"],
)
def test_noise_free_series_never_raise(h):
    result = stages.stage_test(T, h, n_sim=40)
    assert result.verdict in ("yes", "NO", "not judged")


def test_too_few_samples_is_one_sentence():
    with pytest.raises(InputError, match="at least 8 finite samples"):
        stages.stage_test([0, 1, 2], [0, 1, 2])


def series(values, t=T):
    return pd.Series(values, index=t)


CURVED = two_stages()  # the measured truth: fast then slow, 1.95 at the end


@pytest.mark.parametrize("seed", range(3))
def test_a_right_prediction_scores_yes_against_every_trivial_reference(seed):
    measured = series(noisy(CURVED, 0.03, 0.9, 10 + seed))
    score = score_prediction(series(CURVED), measured, seed=seed)
    assert score["verdict"] == "yes" and score["power"] >= 0.8
    assert score["skill"]["no armor"]["skill"] > 0.9 and score["skill"]["straight growth"]["lower"] > 0


@pytest.mark.parametrize(
    "prediction",
    [
        np.zeros_like(T),  # no armor
        np.full_like(T, CURVED.mean()),  # a constant at the measured mean
        np.linspace(0.0, CURVED[-1], T.size),  # a straight ramp to the measured end
        2.0 * CURVED,  # the right shape, twice as thick
        0.5 * CURVED,  # the right shape, half as thick (another drive's calibration)
    ],
    ids=["no armor", "constant", "ramp", "twice", "half"],
)
def test_look_alike_predictions_never_score_yes(prediction):
    for seed in range(3):
        measured = series(noisy(CURVED, 0.03, 0.9, 20 + seed))
        assert score_prediction(series(prediction), measured, seed=seed)["verdict"] == "NO"


def test_a_source_without_armor_above_its_noise_is_not_judged():
    measured = series(noisy(0.05 * CURVED, 0.1, 0.9, 5))
    score = score_prediction(series(0.05 * CURVED), measured)
    assert score["verdict"] == "not judged" and "noise" in score["why"]


def test_a_perfect_reference_leaves_nothing_to_judge():
    measured = series(noisy(CURVED, 0.03, 0.9, 7))
    score = score_prediction(series(CURVED), measured, references={"itself": series(CURVED)})
    assert score["verdict"] == "not judged" and score["power"] < 0.8  # hardly anything can beat it


def test_a_prediction_off_the_measured_span_is_one_sentence():
    with pytest.raises(InputError, match="covers"):
        score_prediction(series(CURVED[:5], T[:5]), series(CURVED))


PEER = 0.8 * CURVED  # a trivial peer 20 % thinner than the truth (an interpolation between drives)


def held_out_skill(truth, seed):
    """The predict rule (ensemble_skill over 3 held-out seeds) of the prediction CURVED against no
    armor, straight growth and PEER, on seeds whose truth is `truth`."""
    scores = [
        score_prediction(
            series(CURVED), series(noisy(truth, 0.03, 0.9, 40 + 3 * seed + j)), {"peer": series(PEER)}, seed=j
        )
        for j in range(3)
    ]
    return ensemble_skill(scores)["verdict"]


def test_the_predict_rule_passes_a_right_prediction_that_beats_its_peer():
    assert [held_out_skill(CURVED, s) for s in range(4)].count("yes") >= 3


@pytest.mark.parametrize(
    "truth",
    [PEER, 0.5 * (CURVED + PEER), np.linspace(0.0, CURVED[-1], T.size)],
    ids=["peer", "half way", "ramp"],
)
def test_the_predict_rule_never_passes_a_prediction_no_better_than_a_trivial_one(truth):
    assert all(held_out_skill(truth, s) != "yes" for s in range(4))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_a_noise_free_line_has_no_noise_to_test_against_at_any_scale(scale):
    """Its residual SD is round-off (1e-16 of the series): the test says so, not a power of 0."""
    result = stages.stage_test(T, scale * np.maximum(T - 20.0, 0.0) * 0.05, n_sim=40)
    assert result.verdict == "not judged" and "no noise" in result.why


@pytest.mark.parametrize("form", ["two stages", "relaxation"])
def test_the_stage_test_does_not_depend_on_the_thickness_unit(form):
    """The same series in m, mm and um gives the same p-value, power and verdict, and rates in its own
    units. scipy's least-squares tolerances are absolute: before the residuals were scaled, the null's
    refinement stopped early on small numbers (a model series of 1e-4 m: p 0.46 in m, 1.00 in mm)."""
    truth = two_stages() if form == "two stages" else LOOK_ALIKES["relaxation"](T)
    series = 1e-4 * noisy(truth, 0.01, 0.5, 7)
    results = [stages.stage_test(T, k * series, seed=3, n_sim=100, decide=False) for k in (1.0, 1e3, 1e-3)]
    base = results[0]
    for k, other in zip((1e3, 1e-3), results[1:]):
        assert other.verdict == base.verdict
        assert other.p_value == pytest.approx(base.p_value, abs=1e-12)
        assert other.power == pytest.approx(base.power, abs=1e-12)
        assert other.rapid == pytest.approx(k * base.rapid, rel=1e-6)


def test_a_skill_bound_never_passes_a_perfect_prediction():
    """Skill is 1 - MSE/MSE_ref <= 1; the interval's upper bound is held there, its lower one is not."""
    from bedarmor.measure.score import skill

    rng = np.random.default_rng(3)
    measured = np.cumsum(rng.normal(0, 1, 200))
    reference = measured + rng.normal(0, 1, 200)
    perfect = skill(measured, measured, reference)
    assert perfect["skill"] == 1.0 and perfect["upper"] == 1.0 and perfect["lower"] < 1.0
    noisy = skill(measured + rng.normal(0, 3, 200), measured, reference)
    assert noisy["lower"] < noisy["skill"] < noisy["upper"] <= 1.0 and noisy["skill"] < 0


def test_a_noise_free_flat_source_is_not_judged_and_equals_straight_growth():
    """A constant measured series (no rise, no noise) was judged NO through a straight-growth skill of
    -1e32 (a reference equal to it to round-off); it does not rise, so it is not judged."""
    measured = series(np.full_like(T, 1e-3))
    score = score_prediction(series(1e-3 * CURVED), measured)
    assert score["verdict"] == "not judged" and "noise" in score["why"]
    assert np.isnan(score["skill"]["straight growth"]["skill"])


def test_the_noise_of_a_source_that_never_rises_is_measured_over_the_whole_series():
    """Pure noise fits an onset at its last bins: the noise after that onset was 0 (no samples), its
    SNR infinite and the power NaN; now the whole series' SD is its noise, and it is not judged."""
    measured = series(np.random.default_rng(4).normal(0.0, 0.05, T.size))
    score = score_prediction(series(CURVED), measured)
    assert 0.005 < score["noise_sd"] < 0.05  # binned 20 samples a bin: 0.05 / sqrt(20) = 0.011
    assert score["verdict"] == "not judged" and "above its noise" in score["why"]


def test_a_prediction_over_part_of_the_measured_span_says_which_part():
    long = np.linspace(0.0, 120.0, 2401)
    truth = stages.curve("two stages", (0.0, ONSET, 0.1, 25.0, 0.01), long)
    measured = series(noisy(truth, 0.03, 0.9, 8, long), long)
    score = score_prediction(series(CURVED), measured)
    assert score["span"] == [0.0, 60.0] and score["measured_span"] == [0.0, 120.0]
