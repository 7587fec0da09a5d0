"""From per-step scores to calibration points: exchangeability is per demonstration, not per step.

The steps of one demonstration share a task instance, a scene and the expert's plan, so they
are dependent; the demonstrations themselves (fresh seeds, the same expert) are exchangeable.
Split conformal needs exchangeable calibration points, so the default point is a whole
demonstration, scored by the largest of its step scores,

    s_d = max_t s(p_{d,t}, a*_{d,t}).

Then s_d ≤ q̂ iff *every* step's expert action lies in its step's set, and q̂ from the
demonstration scores gives the sequence-level guarantee of Ren et al. (2023, "Robots that ask
for help", KnowNo): P(all steps of a fresh demonstration covered) ≥ 1 − α. The price is larger
per-step sets than a per-step quantile would give.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from .._arrays import to_numpy

Aggregate = Literal["demonstration", "step"]
AGGREGATES: tuple[str, ...] = ("demonstration", "step")


def check_aggregate(aggregate: Any) -> str:
    """``aggregate`` if it is one of :data:`AGGREGATES`, else ValueError."""
    if not isinstance(aggregate, str) or aggregate not in AGGREGATES:
        raise ValueError(f"aggregate must be one of {AGGREGATES} ('demonstration': one max score per "
                         f"demonstration, the default and the valid one), got {aggregate!r}")
    return aggregate


def _per_demo(step_scores: Sequence[Any]) -> list[np.ndarray]:
    if isinstance(step_scores, (str, bytes)) or not hasattr(step_scores, "__len__"):
        raise ValueError(f"step_scores must be a sequence of per-demonstration score arrays, got "
                         f"{type(step_scores).__name__}")
    if len(step_scores) == 0:
        raise ValueError("step_scores is empty: give at least one demonstration")
    out = []
    for d, s in enumerate(step_scores):
        a = np.asarray(to_numpy(s, f"step_scores[{d}]"), dtype=np.float64).reshape(-1)
        if a.size == 0:
            raise ValueError(f"step_scores[{d}] is empty: a demonstration needs at least one step")
        out.append(a)
    return out


def demonstration_scores(step_scores: Sequence[Any]) -> np.ndarray:
    """One score per demonstration, the maximum over its steps: (D,) float64.

    ``step_scores``: D arrays, demonstration d holding its T_d ≥ 1 step scores (lengths may
    differ). NaN propagates (and is then refused by :func:`.quantile.conformal_quantile`).
    """
    return np.array([s.max() for s in _per_demo(step_scores)], dtype=np.float64)


def pooled_step_scores(step_scores: Sequence[Any]) -> np.ndarray:
    """Every step score of every demonstration as its own calibration point: (Σ T_d,) float64.

    Caveat: steps of one demonstration are not exchangeable with each other or with a fresh
    step, so the (n + 1) finite-sample guarantee does not hold for this pool; at best the
    per-step coverage is approximately 1 − α on average over steps, and the probability that a
    whole demonstration is covered can be far lower (about (1 − α)^T for T nearly independent
    steps). Use it to compare with :func:`demonstration_scores`, not to certify a deployment.
    """
    return np.concatenate(_per_demo(step_scores))


def aggregate_scores(step_scores: Sequence[Any], aggregate: Aggregate = "demonstration") -> np.ndarray:
    """:func:`demonstration_scores` (default) or, with ``aggregate="step"``, :func:`pooled_step_scores`."""
    if check_aggregate(aggregate) == "demonstration":
        return demonstration_scores(step_scores)
    return pooled_step_scores(step_scores)
