"""The pre-registered statistics: Holm, the detectable effect, paired multi-task means,
difference in differences, rank correlation, reporting prefixes."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.evaluate import statistics as stats


def test_holm_by_hand():
    out = stats.holm({"a": 0.01, "b": 0.04, "c": 0.03})
    # sorted: a 3·0.01 = 0.03; c max(0.03, 2·0.03) = 0.06; b max(0.06, 1·0.04) = 0.06
    assert out["a"]["p_holm"] == pytest.approx(0.03) and out["a"]["reject"]
    assert out["c"]["p_holm"] == pytest.approx(0.06) and not out["c"]["reject"]
    assert out["b"]["p_holm"] == pytest.approx(0.06) and not out["b"]["reject"]
    assert list(out) == ["a", "b", "c"]
    assert stats.holm({"x": 0.9, "y": 0.8})["x"]["p_holm"] == 1.0
    with pytest.raises(ValueError, match="p-values"):
        stats.holm({"x": 1.5})


def test_minimum_detectable_effect():
    # (1.959964 + 0.841621) · 0.3 / √1000 = 0.026578
    assert stats.minimum_detectable_effect(0.3, 1000) == pytest.approx(0.026578, abs=1e-6)
    assert stats.minimum_detectable_effect(0.3, 250) == pytest.approx(2 * 0.026578, abs=2e-6)
    assert stats.minimum_detectable_effect(0.3, 1000, tests=6) > stats.minimum_detectable_effect(0.3, 1000)
    with pytest.raises(ValueError):
        stats.minimum_detectable_effect(0.3, 1)


def _records(table):
    return [{"task": t, "method": m, "seed": s, "reward": r} for (t, m), rs in table.items()
            for s, r in enumerate(rs)]


def test_multi_task_paired_is_paired_by_seed():
    recs = _records({("a", "greedy"): [0, 1, 0, 1], ("a", "ua"): [1, 1, 0, 1],
                     ("b", "greedy"): [1, 0, 1, 0], ("b", "ua"): [1, 0, 1, 1]})
    out = stats.multi_task_paired(recs, ["a", "b"], "ua")
    # per seed: ((1−0) + 0)/2, 0, 0, (0 + 1)/2 → mean 0.25
    assert out["n"] == 4 and out["diff"] == pytest.approx(0.25)
    assert out["diff_se"] == pytest.approx(np.std([0.5, 0, 0, 0.5], ddof=1) / 2)
    assert out["base_mean"] == pytest.approx(0.5) and out["method_mean"] == pytest.approx(0.75)
    with pytest.raises(ValueError, match="fewer than two"):
        stats.multi_task_paired(recs[:1], ["a"], "ua")


def test_difference_in_differences():
    recs = _records({("k", "greedy"): [1, 1, 1, 1], ("k-d", "greedy"): [0, 1, 0, 0],
                     ("k", "ua"): [1, 1, 1, 0], ("k-d", "ua"): [1, 1, 0, 0]})
    out = stats.difference_in_differences(recs, "k", "k-d", "ua")
    # greedy drops 1, 0, 1, 1; UA drops 0, 0, 1, 0; Δ = 1, 0, 0, 1
    assert out["n"] == 4 and out["diff"] == pytest.approx(0.5)
    assert out["base_drop"] == pytest.approx(0.75) and out["method_drop"] == pytest.approx(0.25)
    assert out["diff_se"] == pytest.approx(np.std([1, 0, 0, 1], ddof=1) / 2)


def test_spearman_with_interval():
    x = np.arange(20.0)
    out = stats.spearman_with_interval(x, x ** 3)
    assert out["rho"] == pytest.approx(1.0) and out["ci_low"] == pytest.approx(1.0)
    noisy = stats.spearman_with_interval(x, np.random.default_rng(0).normal(size=20))
    assert noisy["ci_low"] < noisy["rho"] < noisy["ci_high"]
    with pytest.raises(ValueError):
        stats.spearman_with_interval([1, 2], [1, 2])


def test_largest_prefix():
    assert stats.largest_prefix(999, (250, 500, 1000)) == 500
    assert stats.largest_prefix(1000, (250, 500, 1000)) == 1000
    assert stats.largest_prefix(100, (250, 500, 1000)) == 0


def test_the_cliport_preregistration_analysis_fixes_the_comparisons_and_the_detectable_effect():
    from uanb.studies import cliport as st
    from uanb.studies.cliport import preregistration as prereg

    rng = np.random.default_rng(0)
    taus = st.CLIPORT.final_taus({v.name: 2 for v in st.SWEPT_VARIANTS})
    recs = []
    for t in st.MAIN_TASKS:
        for s in range(11500, 11550):
            g = float(rng.integers(0, 2))
            recs += [{"task": t, "seed": s, "method": "greedy", "reward": g},
                     {"task": t, "seed": s, "method": "ua_pick_cal@2", "reward": float(rng.integers(0, 2))}]
    out = prereg.analysis(recs, taus, {"note": "test"})
    assert out["primary"]["method"] == "ua_pick_cal" and out["primary"]["baseline"] == "greedy"
    assert out["secondary"][0]["method"] == "authors_window"
    assert out["reporting_prefixes"] == [250, 500, 1000]
    mde = out["minimum_detectable_effect"]
    sd = mde["sweep_paired_sd"]
    assert sd["n_seeds"] == 50 and set(sd["per_task_sd"]) == set(st.MAIN_TASKS)
    four = mde["four_task_primary"]
    assert four["250"] == pytest.approx(2 * four["1000"])
    assert four["1000"] == pytest.approx(stats.minimum_detectable_effect(sd["four_task_sd"], 1000))
    assert set(mde["per_task"]) == set(st.MAIN_TASKS) | set(st.DISTRACTOR_TASKS)
    with pytest.raises(ValueError, match="fewer than two seeds"):
        prereg.analysis(recs[:2], taus, {})


def test_heldout_table_by_hand():
    from uanb.geometry import Grid
    from uanb.studies.pipeline import HeadData, heldout_metrics, heldout_table

    logits = np.array([[[0.0, 1.0], [2.0, 0.0]], [[1.0, 1.0], [1.0, 1.0]]], dtype=np.float32)
    d = HeadData(logits, np.array([2, 0]), np.array([0, 1]))
    table = heldout_table(d, Grid(shape=(2, 2)), 1.0, 0.5)
    p0 = np.exp([0.0, 1.0, 2.0, 0.0]) / np.exp([0.0, 1.0, 2.0, 0.0]).sum()
    assert table["nll"][0] == pytest.approx(-np.log(p0[2]))
    assert table["brier"][0] == pytest.approx(np.sum((p0 - np.eye(4)[2]) ** 2))
    assert table["nll"][1] == pytest.approx(np.log(4)) and table["brier"][1] == pytest.approx(0.75)
    assert table["exact_confidence"][0] == pytest.approx(p0.max()) and table["exact_correct"][0]
    out = heldout_metrics(table, n_resamples=200)
    assert out["demos"] == 2 and out["nll"] == pytest.approx(table["nll"].mean())
    assert heldout_metrics({k: v[:1] for k, v in table.items()})["nll_ci"] is None  # one demonstration


def test_the_grouped_bootstrap_draws_whole_groups():
    from uanb.calibration import grouped_bootstrap_interval

    # two groups: one of ten rows at 0, one of ten rows at 1; whole groups → the mean is 0, 0.5 or 1
    values = np.array([0.0] * 10 + [1.0] * 10)
    groups = np.array([0] * 10 + [1] * 10)
    lo, hi = grouped_bootstrap_interval(np.mean, groups, values, n_resamples=400)
    assert lo == 0.0 and hi == 1.0
    with pytest.raises(ValueError, match="two groups"):
        grouped_bootstrap_interval(np.mean, np.zeros(5), np.ones(5))


def test_difference_in_differences_is_the_paired_difference_of_the_drops():
    from uanb.evaluate.summary import paired_difference

    rng = np.random.default_rng(1)
    table = {("k", "greedy"): rng.uniform(size=30), ("k-d", "greedy"): rng.uniform(size=30),
             ("k", "ua"): rng.uniform(size=30), ("k-d", "ua"): rng.uniform(size=30)}
    out = stats.difference_in_differences(_records(table), "k", "k-d", "ua")
    g = {s: table[("k", "greedy")][s] - table[("k-d", "greedy")][s] for s in range(30)}
    u = {s: table[("k", "ua")][s] - table[("k-d", "ua")][s] for s in range(30)}
    ref = paired_difference(g, u)
    assert out["p_value"] == pytest.approx(ref["p_value"]) and out["diff_se"] == pytest.approx(ref["diff_se"])
    same = stats.difference_in_differences(_records({("k", "greedy"): [1, 0, 1], ("k-d", "greedy"): [0, 0, 1],
                                                      ("k", "ua"): [1, 0, 1], ("k-d", "ua"): [0, 0, 1]}),
                                           "k", "k-d", "ua")
    assert same["diff"] == 0.0 and same["p_value"] == 1.0


def test_holm_verdicts_correct_each_methods_p_values_over_the_tasks():
    rows = [{"task": t, "method": "ua", "n": 50, "vs_greedy_diff": d, "vs_greedy_diff_se": 0.01,
             "vs_greedy_p_value": p} for t, d, p in (("a", 0.1, 0.01), ("b", -0.2, 0.02), ("c", 0.05, 0.4))]
    rows.append({"task": "a", "method": "greedy", "n": 50})
    out = {v["task"]: v for v in stats.holm_verdicts(rows, ["ua"], ["a", "b", "c"])}
    assert out["a"]["p_holm"] == pytest.approx(0.03) and out["a"]["verdict"] == "better"
    assert out["b"]["p_holm"] == pytest.approx(0.04) and out["b"]["verdict"] == "worse"
    assert out["c"]["verdict"] == "no difference"
    with pytest.raises(ValueError, match="no paired row"):
        stats.holm_verdicts(rows, ["ua"], ["a", "d"])
