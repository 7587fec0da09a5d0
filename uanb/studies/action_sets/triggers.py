"""Thresholds of the other triggers, matched on validation seeds to the conformal trigger's help rate.

KnowNo's comparison holds the help rate fixed: each baseline trigger gets the threshold at which
it would ask as often as the conformal trigger does. Here the rate r is the conformal trigger's
asks per step on validation seeds at α = 0.1; each other trigger's statistic is recorded on the
same validation seeds by a run that never asks (its threshold set so it cannot fire), and the
threshold is the statistic's r-quantile (a trigger that asks below it: maximum probability, the
τ-mass) or (1 − r)-quantile (asks above it: entropy), so that it would have asked on a fraction
r of those steps. The random trigger's threshold is r itself. Thresholds are frozen in the
pre-registration before any test episode and never matched on test seeds.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

#: which side of its threshold a trigger asks on
ASKS_BELOW: tuple[str, ...] = ("max_prob", "ua_mass")
ASKS_ABOVE: tuple[str, ...] = ("entropy",)
#: a threshold at which each trigger never asks, for the run that only records its statistic
NEVER: dict[str, float] = {"max_prob": 0.0, "ua_mass": 0.0, "entropy": float(np.finfo(np.float64).max),
                           "random": 0.0}


def step_statistics(records: Iterable[Mapping[str, Any]]) -> np.ndarray:
    """Every step's trigger statistic from engine records (``step_records[i]["ask"]``)."""
    values = [s["ask"]["statistic"] for r in records for s in r["step_records"] if s.get("ask")]
    if not values:
        raise ValueError("the records hold no step with an ask decision: run the method with its ask rule")
    return np.asarray(values, dtype=np.float64)


def help_rate(records: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    """Both definitions of the help rate: asks per step, and the fraction of episodes with any ask."""
    records = list(records)
    asks = [bool(s.get("ask", {}).get("asked")) for r in records for s in r["step_records"]]
    episodes = [any(s.get("ask", {}).get("asked") for s in r["step_records"]) for r in records]
    if not asks:
        raise ValueError("no steps in the records")
    return {"per_step": float(np.mean(asks)), "per_episode": float(np.mean(episodes)),
            "steps": len(asks), "episodes": len(records)}


def matched_threshold(trigger: str, statistics: Sequence[float], rate: float) -> float:
    """The threshold at which ``trigger`` asks on a fraction ``rate`` of the steps whose
    ``statistics`` (recorded without asking) are given; ``rate`` in [0, 1]."""
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"rate must be a fraction in [0, 1], got {rate}")
    if trigger == "random":
        return float(rate)
    s = np.asarray(statistics, dtype=np.float64)
    if s.size == 0 or not np.all(np.isfinite(s)):
        raise ValueError(f"{trigger}: the statistics must be a non-empty array of finite numbers")
    if trigger in ASKS_BELOW:
        return float(np.quantile(s, rate, method="inverted_cdf")) if rate > 0 else float(s.min())
    if trigger in ASKS_ABOVE:
        return float(np.quantile(s, 1.0 - rate, method="inverted_cdf")) if rate > 0 else float(s.max())
    raise ValueError(f"no matched threshold for trigger {trigger!r}; triggers: {ASKS_BELOW + ASKS_ABOVE + ('random',)}")


def would_ask(trigger: str, statistics: Sequence[float], threshold: float) -> np.ndarray:
    """Whether ``trigger`` at ``threshold`` asks on each step (the rule of :mod:`uanb.evaluate.asking`)."""
    s = np.asarray(statistics, dtype=np.float64)
    return s > threshold if trigger in ASKS_ABOVE else s < threshold
