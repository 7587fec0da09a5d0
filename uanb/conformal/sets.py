"""Prediction sets C(p) = {a : s(p, a) ≤ q̂}: every action whose score, as if it were the expert's, passes.

On a head's grid the set is a boolean mask of the map's shape. Per score:

- ``lac``: {a : 1 − p(a) ≤ q̂}, i.e. p(a) ≥ 1 − q̂;
- ``aps``: {a : M(a) + p(a) ≤ q̂}, M(a) the mass strictly more probable than a. M(a) + p(a) never
  decreases along the greedy order (decreasing p), so the set is a prefix of it made of whole
  tie groups: a group of g cells tied at p enters when M + p ≤ q̂ (not M + g·p: the score counts
  the cell itself, not its whole group; tied cells enter together, :mod:`.scores`);
- ``aps_randomised``: the greedy prefix of the cells with M(a) + U · p(a) ≤ q̂, one U per map (it
  may be empty when U · max p > q̂);
- ``neighbourhood``: {a : S_τ(a) ≥ 1 − q̂}, the actions whose τ-ball holds at least 1 − q̂.

The sets are computed from :func:`.scores.cell_scores`, the same array the expert's score is
read from, so a* ∈ C(p) exactly when s(p, a*) ≤ q̂. A larger q̂ (smaller α) gives a superset.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..geometry import Grid, Metric
from ._inputs import check_real
from .scores import Score, drawn_cell_scores


def prediction_sets(
    probs: Any,
    quantile: float,
    score: Score = "lac",
    *,
    rng: np.random.Generator | None = None,
    tau: float | None = None,
    grid: Grid | None = None,
    metric: Metric = "l2",
    closed: bool = False,
) -> np.ndarray:
    """Boolean masks (N, *grid): cell a of map i is in the set iff s(p_i, a) ≤ ``quantile``.

    ``rng`` (a ``numpy.random.Generator``) draws the one U per map of ``aps_randomised``; ``tau``
    (in the grid's units), ``grid``, ``metric`` and ``closed`` define the ball of ``neighbourhood``.
    """
    q = check_real(quantile, "quantile")
    return drawn_cell_scores(probs, score, rng=rng, tau=tau, grid=grid, metric=metric, closed=closed) <= q


def lac_set(probs: Any, quantile: float) -> np.ndarray:
    """{a : p(a) ≥ 1 − q̂} per map, as 1 − p(a) ≤ q̂ (the score's own arithmetic)."""
    return prediction_sets(probs, quantile, "lac")


def aps_set(probs: Any, quantile: float, rng: np.random.Generator | None = None) -> np.ndarray:
    """The APS set per map; randomised (one U ~ Uniform(0, 1) per map) when ``rng`` is given."""
    return prediction_sets(probs, quantile, "aps" if rng is None else "aps_randomised", rng=rng)


def neighbourhood_set(probs: Any, quantile: float, tau: float, *, grid: Grid | None = None,
                      metric: Metric = "l2", closed: bool = False) -> np.ndarray:
    """{a : S_τ(a) ≥ 1 − q̂} per map, as 1 − S_τ(a) ≤ q̂."""
    return prediction_sets(probs, quantile, "neighbourhood", tau=tau, grid=grid, metric=metric, closed=closed)
