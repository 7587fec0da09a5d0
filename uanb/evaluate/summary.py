"""Summaries of episode records: means with standard errors, paired differences, tables.

For n episodes with rewards r_i: mean r̄ and SE = s / √n (s the sample standard deviation,
ddof = 1). For successes (a binomial proportion p̂): SE = √(p̂(1 − p̂)/n). A paired difference
against the baseline uses only the seeds both methods finished: d_i = r_i^method − r_i^base,
mean d̄, SE = s_d / √n, and a two-sided paired t-test (scipy.stats.ttest_rel); identical
methods give d̄ = 0, SE = 0 and p = 1. Bootstrap intervals are percentile intervals over
episodes (scipy.stats.bootstrap, seeded).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ..paper import TABLE_I, TABLE_II, paper_task_for


def _se(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")


def binomial_se(successes: np.ndarray) -> float:
    """√(p̂(1 − p̂)/n) of a 0/1 vector."""
    p = float(np.mean(successes))
    return math.sqrt(p * (1 - p) / len(successes))


def paired_difference(a: Mapping[int, float], b: Mapping[int, float]) -> dict[str, float]:
    """Mean of a − b over the seeds in both, its SE and the paired t-test's p-value."""
    from scipy.stats import ttest_rel

    common = sorted(set(a) & set(b))
    if not common:
        raise ValueError("the two methods share no finished seed")
    x = np.array([a[s] for s in common], dtype=float)
    y = np.array([b[s] for s in common], dtype=float)
    d = x - y
    if np.all(d == d[0]):
        p = 1.0 if d[0] == 0 else 0.0
    else:
        p = float(ttest_rel(x, y).pvalue)
    return {"n": len(common), "diff": float(d.mean()), "diff_se": _se(d) if len(d) > 1 else float("nan"),
            "p_value": p}


def bootstrap_mean_interval(x: np.ndarray, n_resamples: int = 2000, level: float = 0.95,
                            seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (degenerate data: the value itself)."""
    from scipy.stats import bootstrap

    x = np.asarray(x, dtype=float)
    if len(x) < 2 or np.all(x == x[0]):
        return float(x[0]), float(x[0])
    res = bootstrap((x,), np.mean, n_resamples=n_resamples, confidence_level=level,
                    method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def summarize(records: Iterable[Mapping[str, Any]], baseline: str = "greedy",
              bootstrap: bool = True) -> list[dict[str, Any]]:
    """One row per (task, method): n, reward mean ± SE, success ± SE, paired Δ vs baseline."""
    by: dict[tuple[str, str], dict[int, Mapping[str, Any]]] = defaultdict(dict)
    for r in records:
        by[(r["task"], r["method"])][int(r["seed"])] = r
    rows = []
    for (task, method), eps in sorted(by.items()):
        rewards = np.array([e["reward"] for e in eps.values()], dtype=float)
        success = np.array([bool(e["success"]) for e in eps.values()], dtype=float)
        row: dict[str, Any] = {
            "task": task, "method": method, "n": len(eps),
            "reward": float(rewards.mean()), "reward_se": _se(rewards),
            "success": float(success.mean()), "success_se": binomial_se(success),
            "synthetic": any(bool(e.get("synthetic")) for e in eps.values()),
        }
        if bootstrap:
            row["reward_ci_low"], row["reward_ci_high"] = bootstrap_mean_interval(rewards)
        base = by.get((task, baseline))
        if base is not None and method != baseline:
            d = paired_difference({s: e["reward"] for s, e in eps.items()},
                                  {s: e["reward"] for s, e in base.items()})
            row.update({f"vs_{baseline}_{k}": v for k, v in d.items()})
        rows.append(row)
    return rows


def fmt(mean: float, se: float, digits: int = 3) -> str:
    """'0.947 ± 0.005' (SE shown with the same number of decimals)."""
    if math.isnan(se):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {se:.{digits}f}"


def fmt_interval(value: float, interval: Sequence[float] | None, digits: int = 3) -> str:
    """'0.123 [0.100, 0.150]' (a value and its interval; the value alone when there is none)."""
    if interval is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{interval[0]:.{digits}f}, {interval[1]:.{digits}f}]"


def table_ii(rows: Sequence[Mapping[str, Any]], greedy: str = "greedy", ua: str = "ua_calibrated",
             digits: int = 3) -> list[dict[str, str]]:
    """Table II layout: per task, ours (greedy, UA, paired Δ) beside the paper's numbers."""
    by = {(r["task"], r["method"]): r for r in rows}
    tasks = sorted({r["task"] for r in rows})
    out = []
    for task in tasks:
        g, u = by.get((task, greedy)), by.get((task, ua))
        paper = TABLE_II.get(paper_task_for(task))
        line = {
            "task": task,
            "episodes": str(g["n"] if g else (u["n"] if u else 0)),
            "ours greedy": fmt(g["reward"], g["reward_se"], digits) if g else "—",
            "ours UA": fmt(u["reward"], u["reward_se"], digits) if u else "—",
            "ours Δ (paired)": fmt(u[f"vs_{greedy}_diff"], u[f"vs_{greedy}_diff_se"], digits)
            if u and f"vs_{greedy}_diff" in u else "—",
            "paper greedy": str(paper["greedy"]) if paper else "—",
            "paper UA": str(paper["ua"]) if paper else "—",
        }
        if any(r.get("synthetic") for r in (g, u) if r):
            line["task"] += " (synthetic policy)"
        out.append(line)
    return out


def heldout_display(rows: Sequence[Mapping[str, Any]], neighbourhood: str = "neighbourhood"
                    ) -> list[dict[str, Any]]:
    """The held-out calibration table as shown: per row of
    :meth:`~uanb.studies.pipeline.Study.heldout_rows`, NLL (nats), Brier and the ECE of both
    events in per cent, each with its percentile bootstrap interval (the pre-registered one) and
    the bias-corrected (BCa) interval beside it; ``neighbourhood`` names the second event's
    columns ("ECE <neighbourhood> % …")."""

    def pct(r: Mapping[str, Any], key: str) -> str:
        ci = r[f"{key}_ci"]
        return fmt_interval(100 * r[key], None if ci is None else [100 * v for v in ci], 2)

    def bca(r: Mapping[str, Any], key: str) -> str:
        ci = r.get(f"{key}_ci_bca")
        return "—" if ci is None else f"[{100 * ci[0]:.2f}, {100 * ci[1]:.2f}]"

    return [{"task": r["task"], "head": r["head"], "T": r["temperature"], "demos": r["demos"], "steps": r["rows"],
             "NLL (nats)": fmt_interval(r["nll"], r["nll_ci"]), "Brier": fmt_interval(r["brier"], r["brier_ci"], 4),
             "ECE exact % [percentile]": pct(r, "ece_exact"), "ECE exact % BCa": bca(r, "ece_exact"),
             f"ECE {neighbourhood} % [percentile]": pct(r, "ece_neighbourhood"),
             f"ECE {neighbourhood} % BCa": bca(r, "ece_neighbourhood")}
            for r in rows]


TABLE_I_METHODS = ("greedy", "ua_uncalibrated", "ua_calibrated")


def table_i(rows: Sequence[Mapping[str, Any]], model: str,
            methods: Mapping[str, str] | None = None, digits: int = 3) -> list[dict[str, str]]:
    """Table I layout for one model: the mean over tasks of each method's mean reward.

    The SE of a mean over m tasks with independent episodes is √(Σ_t SE_t²) / m. ``methods``
    maps Table I's columns (greedy, ua_uncalibrated, ua_calibrated) to the kit's method names.
    """
    methods = dict(methods or {m: m for m in TABLE_I_METHODS})
    by: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["method"]].append(r)
    line: dict[str, str] = {"model": model}
    for column, name in methods.items():
        per_task = by.get(name, [])
        if per_task:
            mean = float(np.mean([r["reward"] for r in per_task]))
            se = math.sqrt(sum(r["reward_se"] ** 2 for r in per_task)) / len(per_task)
            line[f"ours {column}"] = fmt(mean, se, digits) + f" ({len(per_task)} tasks)"
        else:
            line[f"ours {column}"] = "—"
    paper = TABLE_I.get(model, {})
    for column in methods:
        line[f"paper {column}"] = str(paper[column]) if column in paper else "—"
    if any(r.get("synthetic") for r in rows):
        line["model"] += " (synthetic policy)"
    return [line]
