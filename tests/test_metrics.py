"""Calibration metrics: hand-computed cases, estimator bias, and refusal of bad input."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.calibration import (
    bootstrap_interval,
    brier_score,
    calibration_summary,
    debiased_calibration_error,
    expected_calibration_error,
    maximum_calibration_error,
    negative_log_likelihood,
    reliability_bins,
)

CONF = np.array([0.1, 0.4, 0.45, 0.9, 0.95])
CORRECT = np.array([0, 1, 0, 1, 1])


def test_ece_matches_a_hand_computed_two_bin_case():
    # bin (0, .5]: conf mean .31667, accuracy 1/3 -> gap 1/60; bin (.5, 1]: .925 vs 1 -> .075
    assert expected_calibration_error(CONF, CORRECT, n_bins=2) == pytest.approx(0.6 / 60 + 0.4 * 0.075)
    assert maximum_calibration_error(CONF, CORRECT, n_bins=2) == pytest.approx(0.075)


def test_ece_with_fifteen_bins_matches_hand_computation():
    # 15 bins of width 1/15: 0.1 -> bin 2, 0.4 -> bin 6, 0.45 -> bin 7, 0.9 -> bin 14 (0.9 = 13.5/15), 0.95 -> bin 15
    expected = (abs(0 - 0.1) + abs(1 - 0.4) + abs(0 - 0.45) + abs(1 - 0.9) + abs(1 - 0.95)) / 5
    assert expected_calibration_error(CONF, CORRECT) == pytest.approx(expected)


def test_bins_are_closed_on_the_right_and_zero_joins_the_first_bin():
    b = reliability_bins([0.0, 0.5, 0.5000001, 1.0], [0, 1, 1, 1], n_bins=2)
    assert b.count.tolist() == [2, 2]
    assert b.mean_confidence[0] == pytest.approx(0.25)


def test_equal_mass_bins_hold_equal_counts_and_match_hand_computation():
    conf = np.array([0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9])
    correct = np.array([0, 0, 1, 0, 1, 1, 0, 1])
    b = reliability_bins(conf, correct, n_bins=2, binning="mass")
    assert b.count.tolist() == [4, 4]
    # low half: conf .25, acc .25; high half: conf .75, acc .75 -> perfectly calibrated bins
    assert expected_calibration_error(conf, correct, n_bins=2, binning="mass") == pytest.approx(0.0)
    assert expected_calibration_error(conf, correct, n_bins=2, binning="width") == pytest.approx(0.0)


def test_nll_and_brier_match_their_definitions():
    assert brier_score(CONF, CORRECT) == pytest.approx(np.mean((CONF - CORRECT) ** 2))
    expected = -np.mean(CORRECT * np.log(CONF) + (1 - CORRECT) * np.log(1 - CONF))
    assert negative_log_likelihood(CONF, CORRECT) == pytest.approx(expected)


def calibrated_samples(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    conf = rng.uniform(0.0, 1.0, n)
    return conf, rng.uniform(size=n) < conf


def test_debiased_estimate_is_near_zero_on_perfectly_calibrated_data_where_plug_in_ece_is_not():
    rng = np.random.default_rng(0)
    plug, debiased = [], []
    for _ in range(30):
        c, y = calibrated_samples(300, rng)
        plug.append(expected_calibration_error(c, y))
        debiased.append(debiased_calibration_error(c, y))
    assert np.mean(plug) > 0.05  # plug-in ECE is biased upward at small n
    assert np.mean(debiased) < 0.02
    assert np.mean(debiased) < 0.4 * np.mean(plug)


def test_plug_in_ece_bias_shrinks_with_more_samples():
    rng = np.random.default_rng(1)
    small = np.mean([expected_calibration_error(*calibrated_samples(100, rng)) for _ in range(20)])
    large = np.mean([expected_calibration_error(*calibrated_samples(10000, rng)) for _ in range(20)])
    assert large < small / 3


def test_a_constant_forecast_at_the_base_rate_games_ece_but_not_brier_or_nll():
    rng = np.random.default_rng(2)
    c, y = calibrated_samples(5000, rng)
    constant = np.full_like(c, y.mean())
    assert expected_calibration_error(constant, y) < 1e-12
    assert brier_score(constant, y) > brier_score(c, y) + 0.05
    assert negative_log_likelihood(constant, y) > negative_log_likelihood(c, y) + 0.1


def test_bootstrap_interval_brackets_the_estimate_and_is_seeded():
    rng = np.random.default_rng(3)
    c, y = calibrated_samples(400, rng)
    c = np.clip(c * 1.3, 0, 1)  # over-confident
    lo, hi = bootstrap_interval(expected_calibration_error, c, y, n_resamples=200, seed=7)
    assert lo < expected_calibration_error(c, y) < hi
    assert (lo, hi) == bootstrap_interval(expected_calibration_error, c, y, n_resamples=200, seed=7)


def test_summary_reports_every_metric():
    s = calibration_summary(CONF, CORRECT)
    assert set(s) == {"n", "accuracy", "mean_confidence", "ece", "mce", "debiased_rms_ce", "nll", "brier"}
    assert s["accuracy"] == pytest.approx(0.6)


@pytest.mark.parametrize(
    ("conf", "correct", "kwargs", "message"),
    [
        ([0.5, 1.2], [0, 1], {}, r"\[0, 1\]"),
        ([-0.1, 0.5], [0, 1], {}, r"\[0, 1\]"),
        ([np.nan, 0.5], [0, 1], {}, "NaN"),
        ([0.5, 0.5], [0, 1, 1], {}, "same number"),
        ([], [], {}, "no \\(confidence"),
        ([0.5, 0.5], [0, 2], {}, "0/1"),
        ([0.5, 0.5], [0, 1], {"n_bins": 0}, "n_bins"),
        ([0.5, 0.5], [0, 1], {"binning": "log"}, "binning"),
    ],
)
def test_bad_pairs_raise_a_value_error_naming_the_problem(conf, correct, kwargs, message):
    with pytest.raises(ValueError, match=message):
        expected_calibration_error(np.asarray(conf, dtype=float), np.asarray(correct), **kwargs)


def test_bca_interval_of_the_upward_biased_ece_sits_lower_than_the_percentile_one():
    """A calibrated model with few samples: the plug-in ECE is biased upward, so its bootstrap
    replicates mostly exceed it; BCa moves the interval down by that bias and holds the estimate."""
    from uanb.calibration import expected_calibration_error, grouped_bootstrap_interval

    rng = np.random.default_rng(1)
    groups = np.repeat(np.arange(20), 5)
    c = rng.uniform(0, 1, len(groups))
    k = rng.uniform(0, 1, len(groups)) < c

    def ece(cc, kk):
        return expected_calibration_error(cc, kk, 15)

    point = ece(c, k)
    pct = grouped_bootstrap_interval(ece, groups, c, k, n_resamples=500)
    bca = grouped_bootstrap_interval(ece, groups, c, k, n_resamples=500, method="bca")
    assert bca[0] <= point <= bca[1]
    assert sum(bca) < sum(pct)
    with pytest.raises(ValueError, match="method must be"):
        grouped_bootstrap_interval(ece, groups, c, k, method="normal")
