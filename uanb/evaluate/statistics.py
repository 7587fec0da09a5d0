"""The pre-registered statistics of a paired, seed-major study.

Every comparison is paired by seed (the same scene for each method):

* per task, d_s = r_s^method − r_s^base, mean d̄ ± SE = s_d/√n and a two-sided paired t-test
  (:func:`uanb.evaluate.summary.paired_difference`);
* per-task verdicts across m tasks are Holm-corrected (:func:`holm`), family-wise α;
* a mean over tasks (Table I's row) is paired by seed as well: for each seed the mean over the
  tasks of d_{t,s}, then mean ± SE over seeds (:func:`multi_task_paired`);
* the distractor claim is a seed-level difference in differences (:func:`difference_in_differences`):
  for seed s, Δ_s = (greedy_base − greedy_distractor) − (ua_base − ua_distractor), greedy's drop
  minus UA's; a positive mean says UA loses less to the distractors;
* the smallest paired effect a design detects (:func:`minimum_detectable_effect`):
  (z_{1−α/2} + z_{power}) · s_d / √n, with α Holm's strictest per-test level α/m;
* a rank correlation (Spearman's ρ) with a percentile bootstrap interval over its units
  (:func:`spearman_with_interval`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .summary import paired_difference


def holm(p_values: Mapping[str, float], alpha: float = 0.05) -> dict[str, dict[str, float | bool]]:
    """Holm's step-down correction: {name: {p, p_holm, reject}} at family-wise level ``alpha``.

    With the m p-values sorted, p_(1) ≤ … ≤ p_(m), the adjusted p_holm,(k) = max_{j≤k} min(1,
    (m − j + 1) p_(j)); a hypothesis is rejected when p_holm ≤ α.
    """
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    bad = {k: v for k, v in p_values.items() if not (0.0 <= float(v) <= 1.0)}
    if bad:
        raise ValueError(f"p-values must lie in [0, 1]: {bad}")
    names = sorted(p_values, key=lambda k: (float(p_values[k]), k))
    m = len(names)
    out: dict[str, dict[str, float | bool]] = {}
    running = 0.0
    for j, name in enumerate(names):
        running = max(running, min(1.0, (m - j) * float(p_values[name])))
        out[name] = {"p": float(p_values[name]), "p_holm": running, "reject": running <= alpha}
    return {k: out[k] for k in p_values}


def minimum_detectable_effect(sd: float, n: int, alpha: float = 0.05, power: float = 0.8,
                              tests: int = 1) -> float:
    """Smallest true mean paired difference a two-sided test of level α/``tests`` detects with
    probability ``power`` on ``n`` pairs whose differences have standard deviation ``sd``."""
    from scipy.stats import norm

    if n < 2 or sd < 0:
        raise ValueError(f"need n >= 2 pairs and sd >= 0, got n={n}, sd={sd}")
    return float((norm.ppf(1 - alpha / (2 * tests)) + norm.ppf(power)) * sd / math.sqrt(n))


def _by_seed(records: Sequence[Mapping], task: str, method: str) -> dict[int, float]:
    return {int(r["seed"]): float(r["reward"]) for r in records if r["task"] == task and r["method"] == method}


def multi_task_paired(records: Sequence[Mapping], tasks: Sequence[str], method: str,
                      base: str = "greedy") -> dict[str, float]:
    """Paired Δ of the mean over ``tasks``: per seed the task-mean of (method − base), over the
    seeds every task finished with both methods; mean, SE, the two means and the t-test's p."""
    per_task = [(_by_seed(records, t, method), _by_seed(records, t, base)) for t in tasks]
    common = sorted(set.intersection(*(set(a) & set(b) for a, b in per_task))) if per_task else []
    if len(common) < 2:
        raise ValueError(f"{method} vs {base}: fewer than two seeds finished on every task of {list(tasks)}")
    a = {s: float(np.mean([m[s] for m, _ in per_task])) for s in common}
    b = {s: float(np.mean([g[s] for _, g in per_task])) for s in common}
    d = paired_difference(a, b)
    return {**d, "method_mean": float(np.mean(list(a.values()))), "base_mean": float(np.mean(list(b.values())))}


def difference_in_differences(records: Sequence[Mapping], base_task: str, distractor_task: str,
                              method: str, base: str = "greedy") -> dict[str, float]:
    """Seed-level (base's drop) − (method's drop) from ``base_task`` to ``distractor_task``.

    The two tasks share their seeds' scenes except for the distractors, so the drop of a method
    on seed s is r(base_task, s) − r(distractor_task, s); Δ_s = drop_base − drop_method. This is
    the paired difference of the two drops (:func:`~uanb.evaluate.summary.paired_difference`):
    n, diff (mean Δ), diff_se, p_value, and each mean drop.
    """
    series = {k: _by_seed(records, t, m) for k, (t, m) in
              {"gb": (base_task, base), "gd": (distractor_task, base),
               "mb": (base_task, method), "md": (distractor_task, method)}.items()}
    common = sorted(set.intersection(*(set(v) for v in series.values())))
    if len(common) < 2:
        raise ValueError(f"fewer than two seeds with all four episodes ({base_task}, {distractor_task})")
    drop_base = {s: series["gb"][s] - series["gd"][s] for s in common}
    drop_method = {s: series["mb"][s] - series["md"][s] for s in common}
    d = paired_difference(drop_base, drop_method)
    return {**d, "base_drop": float(np.mean(list(drop_base.values()))),
            "method_drop": float(np.mean(list(drop_method.values())))}


def spearman_with_interval(x: Sequence[float], y: Sequence[float], n_resamples: int = 2000,
                           level: float = 0.95, seed: int = 0) -> dict[str, float]:
    """Spearman's ρ of (x, y) and a percentile bootstrap interval over the pairs (seeded)."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or len(x) < 3:
        raise ValueError(f"need at least three (x, y) pairs of equal length, got {x.shape} and {y.shape}")
    rho = float(spearmanr(x, y).statistic)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n_resamples):
        i = rng.integers(0, len(x), len(x))
        if np.ptp(x[i]) > 0 and np.ptp(y[i]) > 0:
            draws.append(spearmanr(x[i], y[i]).statistic)
    lo, hi = np.quantile(draws, [(1 - level) / 2, (1 + level) / 2]) if draws else (rho, rho)
    return {"n": len(x), "rho": rho, "ci_low": float(lo), "ci_high": float(hi)}


def largest_prefix(n_complete: int, prefixes: Sequence[int]) -> int:
    """The largest pre-registered prefix ≤ ``n_complete`` seeds (0 when none is reached): the
    only n at which results may be reported."""
    reached = [int(p) for p in prefixes if int(p) <= n_complete]
    return max(reached) if reached else 0


def holm_verdicts(rows: Sequence[Mapping], methods: Sequence[str], tasks: Sequence[str], base: str = "greedy",
                  alpha: float = 0.05) -> list[dict[str, object]]:
    """Per method (against ``base``) and task of ``tasks``, the paired Δ of a
    :func:`uanb.evaluate.summary.summarize` row with its p-value Holm-corrected over the tasks:
    "better" or "worse" where the corrected p ≤ ``alpha``, otherwise "no difference"."""
    out: list[dict[str, object]] = []
    for m in methods:
        per_task = {r["task"]: r for r in rows if r["method"] == m and r["task"] in tasks}
        missing = [t for t in tasks if t not in per_task or f"vs_{base}_p_value" not in per_task[t]]
        if missing:
            raise ValueError(f"{m} vs {base}: no paired row for {missing}")
        corrected = holm({t: per_task[t][f"vs_{base}_p_value"] for t in tasks}, alpha)
        for t in tasks:
            r, h = per_task[t], corrected[t]
            verdict = ("better" if r[f"vs_{base}_diff"] > 0 else "worse") if h["reject"] else "no difference"
            out.append({"method": m, "task": t, "episodes": r["n"], "diff": r[f"vs_{base}_diff"],
                        "diff_se": r[f"vs_{base}_diff_se"], "p": h["p"], "p_holm": h["p_holm"], "verdict": verdict})
    return out
