"""The agreement rule of the DEM's validation checks, with numbers on both sides of its threshold."""

import numpy as np
import pytest

from bedarmor.measure import agreement as ag


def test_mean_and_stderr_is_scatter_over_root_n_per_place():
    samples = np.array([[1.0, 10.0, np.nan], [3.0, 10.0, 5.0], [2.0, 10.0, np.nan], [2.0, 10.0, np.nan]])
    mean, se = ag.mean_and_stderr(samples)
    assert mean[0] == pytest.approx(2.0)
    assert se[0] == pytest.approx(np.std([1, 3, 2, 2], ddof=1) / 2)
    assert se[1] == 0.0
    assert np.isnan(se[2])  # one sample: no error


def test_gap_in_combined_standard_errors():
    assert ag.gap_in_stderr(1.0, 0.3, 1.5, 0.4) == pytest.approx(1.0)  # 0.5 / 0.5
    assert np.isnan(ag.gap_in_stderr(1.0, 0.0, 1.0, 0.0))


@pytest.mark.parametrize("gaps, expected", [([0.5, 1.99], True), ([0.5, 2.01], False), ([2.0], False)])
def test_agree_needs_every_gap_below_two(gaps, expected):
    assert ag.agree(gaps) is expected


def test_agree_cannot_judge_without_errors_or_bins():
    assert ag.agree([]) is None
    assert ag.agree([0.5, np.nan]) is None


def test_moving_bins_above_one_percent_of_the_maximum():
    u = np.array([0.0, 0.0009, 0.0011, 0.05, 0.1, np.nan])
    assert ag.moving_bins(u).tolist() == [False, False, True, True, True, False]


def test_means_agree_on_seed_samples_both_sides():
    rng = np.random.default_rng(3)
    reference = 0.17 + 0.01 * rng.standard_normal(5)
    close = reference + 0.005  # 0.005 apart, combined error ~0.006
    far = reference + 0.03
    gap, ok = ag.means_agree(reference, close)
    assert gap < 2 and ok is True
    gap, ok = ag.means_agree(reference, far)
    assert gap > 2 and ok is False
    # the seed rule on last session's first two seeds of q [mm/s] at 2e-6 and 5e-6 s
    gap, ok = ag.means_agree([0.178, 0.174], [0.153, 0.197])
    assert gap == pytest.approx(
        0.001
        / np.hypot(np.std([0.178, 0.174], ddof=1) / np.sqrt(2), np.std([0.153, 0.197], ddof=1) / np.sqrt(2))
    )
    assert ok is True
