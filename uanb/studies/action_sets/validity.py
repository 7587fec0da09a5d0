"""Does the guarantee hold on the pool? Coverage over random splits against its exact law.

For a task's pool of D demonstration scores s_d (the maximum over steps) and a split into n
calibration and m = D − n test demonstrations, the covered fraction is C = #{test d : s_d ≤ q̂}/m,
with q̂ the ⌈(n + 1)(1 − α)⌉-th smallest calibration score. Over random splits of a fixed pool
with distinct scores, m·C is BetaBinom(m, k, n + 1 − k) exactly; for fresh data the coverage
given q̂ is Beta(k, n + 1 − k) (:mod:`uanb.conformal.law`). Ties (APS on flat maps, LAC at
p = 1) only push coverage up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...conformal import conformal_quantile, coverage_law, covered_count_law
from .scores import demo_max

N_SPLITS = 500
LAW_RANGE = (0.05, 0.95)


def split_coverages(demo_scores: np.ndarray, alpha: float, n_splits: int = N_SPLITS, seed: int = 0,
                    n_cal: int | None = None) -> np.ndarray:
    """The test-half coverage of ``n_splits`` random splits (n_cal = ⌊D/2⌋ by default), (n_splits,)."""
    s = np.asarray(demo_scores, dtype=np.float64)
    d = len(s)
    n = int(n_cal or d // 2)
    if not 1 <= n < d:
        raise ValueError(f"n_cal must be in 1..{d - 1} for a pool of {d} demonstrations, got {n}")
    rng = np.random.default_rng(seed)
    out = np.empty(n_splits)
    for i in range(n_splits):
        perm = rng.permutation(d)
        q = conformal_quantile(s[perm[:n]], alpha)
        out[i] = np.mean(s[perm[n:]] <= q)
    return out


def coverage_summary(demo_scores: np.ndarray, alpha: float, n_splits: int = N_SPLITS, seed: int = 0) -> dict[str, Any]:
    """Empirical coverage over splits (mean, 5-95 % range) beside the beta-binomial law of the
    same splits and the Beta law of fresh data, for n = ⌊D/2⌋ calibration demonstrations."""
    d = len(demo_scores)
    n, m = d // 2, d - d // 2
    cov = split_coverages(demo_scores, alpha, n_splits, seed)
    counts = covered_count_law(n, alpha, m)
    beta = coverage_law(n, alpha)
    lo, hi = LAW_RANGE
    return {"alpha": alpha, "n_cal": n, "n_test": m, "splits": n_splits, "mean": float(cov.mean()),
            "p05": float(np.quantile(cov, lo)), "p95": float(np.quantile(cov, hi)),
            "law_mean": float(beta.mean()), "law_p05": float(counts.ppf(lo) / m), "law_p95": float(counts.ppf(hi) / m),
            "beta_p05": float(beta.ppf(lo)), "beta_p95": float(beta.ppf(hi)),
            "below_1_minus_alpha": float(np.mean(cov < 1 - alpha)), "coverages": cov}


def task_demo_scores(task_body: Mapping[str, Any], temperature: str, score: str) -> np.ndarray:
    """One score per demonstration (max over its steps) from a task of the pool file."""
    return demo_max([np.asarray(s, dtype=np.float64) for s in task_body["scores"][temperature][score]])


def validity_table(body: Mapping[str, Any], alphas: Sequence[float], temperature: str = "cal",
                   scores: Sequence[str] = ("lac", "aps", "aps_randomised", "neighbourhood"),
                   n_splits: int = N_SPLITS) -> list[dict[str, Any]]:
    """A row per (task, score, α): the coverage summary without the per-split array."""
    rows = []
    for task, t in body["tasks"].items():
        for score in scores:
            s = task_demo_scores(t, temperature, score)
            for alpha in alphas:
                summary = coverage_summary(s, alpha, n_splits)
                summary.pop("coverages")
                rows.append({"task": task, "score": score, "temperature": temperature, **summary})
    return rows


def efficiency_table(body: Mapping[str, Any], alpha: float) -> list[dict[str, Any]]:
    """A row per (task, T, score) at ``alpha``: the sets' mean shape over the stored halves."""
    rows = []
    for task, t in body["tasks"].items():
        for temperature, by_score in t["sets"].items():
            for score, by_alpha in by_score.items():
                splits = by_alpha[str(alpha)]
                mean = {k: float(np.nanmean([np.nan if s[k] is None else s[k] for s in splits]))
                        for k in ("mean_size", "mean_components", "mean_diameter", "unambiguous", "empty",
                                  "demo_coverage", "step_coverage")}
                rows.append({"task": task, "temperature": temperature, "score": score, "alpha": alpha, **mean})
    return rows


def shift_coverage(body: Mapping[str, Any], base: str, target: str, alpha: float, temperature: str = "T1",
                   score: str = "lac") -> dict[str, Any]:
    """Coverage on ``target``'s pool when q̂ comes from all of ``base``'s (the guarantee's
    exchangeability broken by the shift), beside ``target`` calibrated on its own pool (random
    halves). At ``temperature="T1"`` both pools are scored on the same maps' scale; at ``"cal"``
    each pool carries its own task's fitted T."""
    base_scores = task_demo_scores(body["tasks"][base], temperature, score)
    target_scores = task_demo_scores(body["tasks"][target], temperature, score)
    q = conformal_quantile(base_scores, alpha)
    own = coverage_summary(target_scores, alpha, n_splits=200)
    return {"base": base, "target": target, "alpha": alpha, "temperature": temperature, "score": score,
            "n_base": len(base_scores), "n_target": len(target_scores), "shifted": float(np.mean(target_scores <= q)),
            "own": own["mean"], "guaranteed": 1.0 - alpha}
