"""The conformal study of the kit's heads (uanb.studies.action_sets): its pool, scores and checks."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.geometry import Grid
from uanb.studies.action_sets import pool as pl
from uanb.studies.action_sets import scores as sc
from uanb.studies.action_sets import validity as va


def test_the_pool_starts_after_every_seed_a_temperature_fit_may_try():
    from uanb.sim import splits
    from uanb.sim.demos import seed_budget

    largest = max(s.n_fit for s in pl.setups().values())
    assert max(seed_budget("calibration", largest)) < splits.seeds("calibration", 1, pl.POOL_START)[0] == 10_500


def test_a_pool_sharing_a_seed_with_the_fit_is_refused():
    pl.check_disjoint([10_500, 10_501], [10_000, 10_001], "t")
    with pytest.raises(ValueError, match="shares 1 seeds"):
        pl.check_disjoint([10_001, 10_500], [10_000, 10_001], "t")
    with pytest.raises(ValueError, match="calibration split"):
        pl.check_disjoint([11_500], [10_000], "t")


def test_the_frozen_neighbourhoods_are_those_of_the_committed_studies():
    s = pl.setups()
    assert s["cliport"].head == "pick" and s["cliport"].metric == "linf" and s["cliport"].closed
    assert s["cliport"].tau == pytest.approx(2 * 0.003125) and s["cliport"].tau_label == "2 px"
    assert s["peract"].head == "translation" and s["peract"].tau == pytest.approx(0.03) and not s["peract"].closed
    assert len(s["peract"].tasks) == 11 and len(s["cliport"].tasks) == 6


def test_rows_are_cut_into_demonstrations():
    logits = np.arange(10.0).reshape(5, 2)
    parts = pl.per_demo(logits, np.array([0, 1, 0, 1, 1]), np.array([0, 0, 1, 2, 2]))
    assert [len(t) for _, t in parts] == [2, 1, 2] and parts[2][0].tolist() == [[6.0, 7.0], [8.0, 9.0]]
    with pytest.raises(ValueError, match="demonstration order"):
        pl.per_demo(logits, np.zeros(5, int), np.array([0, 1, 0, 2, 2]))


def test_a_set_is_what_the_expert_score_is_compared_with():
    grid = Grid.of((8, 6))
    rng = np.random.default_rng(0)
    p = rng.dirichlet(np.ones(48), size=4).reshape(4, 8, 6)
    for score in sc.SCORE_NAMES:
        cells = sc.step_cells(p, score, rng.random(4), grid, 1.0, "linf", True)
        experts = rng.integers(0, 48, size=4)
        s = sc.expert_scores(cells, experts)
        q = float(np.median(s))
        shape = sc.set_shape(cells, q, grid, 1)
        inside = (cells <= q).reshape(4, -1)[np.arange(4), experts]
        assert np.array_equal(inside, s <= q), score
        assert np.array_equal(shape["size"], (cells <= q).reshape(4, -1).sum(axis=1))


def test_the_dilation_is_about_a_centimetre():
    from uanb.sim.camera import PICK_GRID
    from uanb.sim.rlbench.geometry import TRANSLATION_GRID

    assert sc.dilation_cells(PICK_GRID) == 3 and sc.dilation_cells(TRANSLATION_GRID) == 1


def test_split_coverage_follows_the_beta_binomial_law_on_exchangeable_scores():
    scores = np.random.default_rng(1).random(100)
    for alpha in (0.1, 0.2):
        summary = va.coverage_summary(scores, alpha, n_splits=400, seed=2)
        assert summary["mean"] >= 1 - alpha - 0.01
        assert abs(summary["mean"] - summary["law_mean"]) < 0.01
        assert summary["p05"] == pytest.approx(summary["law_p05"], abs=0.03)


def test_split_coverage_falls_when_the_test_half_is_shifted():
    """The check can fail: scores of the test half drawn larger than the calibration half's."""
    cal = np.random.default_rng(3).random(50)
    shifted = np.r_[cal, cal + 0.3]
    cov = va.split_coverages(shifted, 0.1, n_splits=50, seed=0, n_cal=50)
    assert cov.mean() >= 0.85  # a random split mixes both halves ...
    q = np.sort(cal)[int(np.ceil(51 * 0.9)) - 1]
    assert np.mean(cal + 0.3 <= q) < 0.7  # ... while calibrating on one and testing on the other fails


def test_tables_read_a_pool_file():
    steps = [[0.1, 0.4], [0.2], [0.9, 0.3], [0.5]]
    sets = {"0.1": [{"split": 0, "quantile": 0.5, "demo_coverage": 1.0, "step_coverage": 1.0, "mean_size": 3.0,
                     "median_size": 3.0, "mean_components": 1.0, "mean_diameter": None, "unambiguous": 1.0,
                     "empty": 0.0}]}
    body = {"tasks": {"t": {"scores": {"cal": {"lac": steps}}, "sets": {"cal": {"lac": sets}}}}}
    assert va.task_demo_scores(body["tasks"]["t"], "cal", "lac").tolist() == [0.4, 0.2, 0.9, 0.5]
    rows = va.validity_table(body, [0.4], scores=("lac",), n_splits=20)
    assert rows[0]["n_cal"] == 2 and rows[0]["n_test"] == 2
    eff = va.efficiency_table(body, 0.1)
    assert eff[0]["mean_size"] == 3.0 and np.isnan(eff[0]["mean_diameter"])


def test_rounding_keeps_nine_digits_and_turns_nan_into_null():
    assert sc.rounded([1 / 3, float("nan"), 2]) == [0.333333333, None, 2]


def test_a_matched_threshold_asks_on_the_conformal_triggers_share_of_steps():
    from uanb.studies.action_sets import triggers as tr

    stats = np.random.default_rng(5).random(1000)
    for trigger in ("max_prob", "ua_mass", "entropy"):
        for rate in (0.05, 0.2, 0.5):
            t = tr.matched_threshold(trigger, stats, rate)
            assert abs(tr.would_ask(trigger, stats, t).mean() - rate) <= 0.002, (trigger, rate)
    assert tr.matched_threshold("random", stats, 0.3) == 0.3
    assert not tr.would_ask("max_prob", stats, tr.NEVER["max_prob"]).any()
    assert not tr.would_ask("entropy", stats, tr.NEVER["entropy"]).any()
    with pytest.raises(ValueError, match="fraction"):
        tr.matched_threshold("entropy", stats, 1.5)
    with pytest.raises(ValueError, match="no matched threshold"):
        tr.matched_threshold("conformal", stats, 0.1)


def test_help_rate_has_both_definitions():
    from uanb.studies.action_sets import triggers as tr

    records = [{"step_records": [{"ask": {"asked": True, "statistic": 1}}, {"ask": {"asked": False, "statistic": 2}}]},
               {"step_records": [{"ask": {"asked": False, "statistic": 3}}]}]
    assert tr.help_rate(records) == {"per_step": 1 / 3, "per_episode": 0.5, "steps": 3, "episodes": 2}
    assert tr.step_statistics(records).tolist() == [1.0, 2.0, 3.0]


def test_shift_coverage_falls_when_the_target_scores_are_larger():
    body = {"tasks": {"base": {"scores": {"T1": {"lac": [[float(x)] for x in np.linspace(0, 0.5, 99)]}}},
                      "target": {"scores": {"T1": {"lac": [[float(x)] for x in np.linspace(0.25, 0.75, 99)]}}}}}
    out = va.shift_coverage(body, "base", "target", 0.1)
    assert out["shifted"] < 0.6 < out["own"] and out["guaranteed"] == 0.9
