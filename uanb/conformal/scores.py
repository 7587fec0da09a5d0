"""Nonconformity scores s(p, a) of an action a under a probability map p (higher: less conforming).

For a map p over a head's grid (any shape, Σ_a p(a) = 1) and a candidate action a:

- ``lac`` (least ambiguous set-valued classifier, Sadinle et al. 2019): s = 1 − p(a);
- ``aps`` (adaptive prediction sets, Romano et al. 2020), non-randomised:
  s = M(a) + p(a) with M(a) = Σ_{a' : p(a') > p(a)} p(a'), the mass strictly more probable;
- ``aps_randomised``: s = M(a) + U · p(a), U ~ Uniform(0, 1), one U per map;
- ``neighbourhood``: s = 1 − S_τ(a), S_τ(a) = Σ_{a' : d(a, a') < τ} p(a') the calibrated mass of
  the τ-ball around a (d ≤ τ with ``closed``), computed by :func:`uanb.selection.neighbourhood_sum`
  on the head's :class:`~uanb.geometry.Grid` (metric, spacing, periodic axes; τ in its units).

Scores are unitless, in [0, 1] up to float64 round-off.

**Ties (APS).** Cells of equal probability share one score: M counts only cells *strictly*
more probable, so every cell tied with a gets the same M(a) + p(a) (or M(a) + U · p(a) with the
map's one U). A tied group therefore enters a prediction set together or not at all; the set
depends on p alone, never on the order of the cells in memory.

``*_cell_scores`` give the score of every cell as if it were the expert's action (the array a
prediction set thresholds); ``*_score`` gather the expert's cell from the same array, so that
"a* is in the set" and "s(a*) ≤ q̂" agree bit for bit. All functions take a batch (N, *grid) and
return float64; the expert's actions are flat indices (N,) or index tuples as rows (N, ndim).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from ..geometry import Grid, Metric
from ..selection import neighbourhood_sum
from ._inputs import check_rng, flat_actions, probs_batch, row_chunks

Score = Literal["lac", "aps", "aps_randomised", "neighbourhood"]
SCORES: tuple[str, ...] = ("lac", "aps", "aps_randomised", "neighbourhood")


def check_score(score: Any) -> str:
    """``score`` if it is one of :data:`SCORES`, else ValueError naming the accepted ones."""
    if not isinstance(score, str) or score not in SCORES:
        raise ValueError(f"score must be one of {SCORES}, got {score!r}")
    return score


# --------------------------------------------------------------------------- every cell
def lac_cell_scores(probs: Any) -> np.ndarray:
    """1 − p(a) for every cell a of every map (N, *grid)."""
    return 1.0 - probs_batch(probs)


def aps_cell_scores(probs: Any, u: np.ndarray | None = None) -> np.ndarray:
    """M(a) + p(a) (``u`` None) or M(a) + u_i · p(a) for every cell a of map i (N, *grid).

    M(a), the mass of the cells strictly more probable than a, is the exclusive cumulative sum
    of the map sorted in decreasing order, taken at the first cell of a's tie group: one sort of
    each map, O(K log K) for K cells. ``u``: one value in [0, 1] per map.
    """
    p = probs_batch(probs)
    n = p.shape[0]
    if u is not None:
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (n,) or not np.all((u >= 0) & (u <= 1)):
            raise ValueError(f"u must hold one value in [0, 1] per map, shape ({n},); got shape {u.shape}")
    flat = p.reshape(n, -1)
    out = np.empty_like(flat)
    cells = flat.shape[1]
    j = np.arange(cells)
    for rows in row_chunks(n, cells):
        x = flat[rows]
        order = np.argsort(-x, axis=1, kind="stable")
        s = np.take_along_axis(x, order, axis=1)
        excl = np.zeros_like(s)
        np.cumsum(s[:, :-1], axis=1, out=excl[:, 1:])
        starts = np.ones(s.shape, dtype=bool)
        starts[:, 1:] = s[:, 1:] != s[:, :-1]
        first = np.maximum.accumulate(np.where(starts, j, 0), axis=1)
        above = np.take_along_axis(excl, first, axis=1)
        own = s if u is None else u[rows, None] * s
        np.put_along_axis(out[rows], order, above + own, axis=1)
    return out.reshape(p.shape)


def neighbourhood_cell_scores(
    probs: Any,
    tau: float,
    *,
    grid: Grid | None = None,
    metric: Metric = "l2",
    closed: bool = False,
) -> np.ndarray:
    """1 − S_τ(a) for every cell a of every map (N, *grid); grids of 1 to 3 axes.

    S_τ is :func:`uanb.selection.neighbourhood_sum` with the batch as its channel axis (each
    map summed separately); ``grid`` (None: cells, spacing 1, no periodic axis) gives spacing,
    units and periodic axes, and τ is in its units. A τ spanning the whole grid warns
    (:class:`~uanb.geometry.NeighbourhoodCoversGridWarning`).
    """
    p = probs_batch(probs, None if grid is None else grid.shape)
    out = np.empty_like(p)
    cells = int(np.prod(p.shape[1:]))
    for rows in row_chunks(p.shape[0], cells):
        out[rows] = 1.0 - neighbourhood_sum(p[rows], tau, metric, closed=closed, channel_axis=True, grid=grid)
    return out


def cell_scores(
    probs: Any,
    score: Score,
    *,
    u: np.ndarray | None = None,
    tau: float | None = None,
    grid: Grid | None = None,
    metric: Metric = "l2",
    closed: bool = False,
) -> np.ndarray:
    """The ``score`` of every cell of every map; ``u`` (one per map) for ``aps_randomised`` only,
    ``tau`` / ``grid`` / ``metric`` / ``closed`` for ``neighbourhood`` only."""
    score = check_score(score)
    if score == "aps_randomised" and u is None:
        raise ValueError("score='aps_randomised' needs u, one Uniform(0, 1) draw per map")
    if score == "neighbourhood":
        if tau is None:
            raise ValueError("score='neighbourhood' needs tau, the radius of the ball in the grid's units")
        return neighbourhood_cell_scores(probs, tau, grid=grid, metric=metric, closed=closed)
    if grid is not None:
        probs_batch(probs, grid.shape)
    if score == "lac":
        return lac_cell_scores(probs)
    return aps_cell_scores(probs, u if score == "aps_randomised" else None)


# --------------------------------------------------------------------------- the expert's action
def gather(cells: np.ndarray, expert: Any, name: str = "expert") -> np.ndarray:
    """cells[i, a*_i] for every map i: the expert's score, (N,) float64."""
    n, shape = cells.shape[0], tuple(cells.shape[1:])
    idx = flat_actions(expert, n, shape, name)
    return cells.reshape(n, -1)[np.arange(n), idx]


def lac_score(probs: Any, expert: Any) -> np.ndarray:
    """1 − p(a*) per map: (N,) float64."""
    return gather(lac_cell_scores(probs), expert)


def aps_score(probs: Any, expert: Any) -> np.ndarray:
    """M(a*) + p(a*) per map (non-randomised APS; ties as in the module docstring)."""
    return gather(aps_cell_scores(probs), expert)


def randomised_aps_score(probs: Any, expert: Any, rng: np.random.Generator) -> np.ndarray:
    """M(a*) + U · p(a*) per map, U ~ Uniform(0, 1) drawn from ``rng``, one per map."""
    p = probs_batch(probs)
    u = check_rng(rng, "randomised APS draws U ~ Uniform(0, 1) per map").random(p.shape[0])
    return gather(aps_cell_scores(p, u), expert)


def neighbourhood_score(
    probs: Any,
    expert: Any,
    tau: float,
    *,
    grid: Grid | None = None,
    metric: Metric = "l2",
    closed: bool = False,
) -> np.ndarray:
    """1 − S_τ(a*) per map: one minus the calibrated mass within τ of the expert's action."""
    return gather(neighbourhood_cell_scores(probs, tau, grid=grid, metric=metric, closed=closed), expert)


def scores_for(
    probs: Any,
    expert: Any,
    score: Score,
    *,
    rng: np.random.Generator | None = None,
    tau: float | None = None,
    grid: Grid | None = None,
    metric: Metric = "l2",
    closed: bool = False,
) -> np.ndarray:
    """The expert's ``score`` per map (dispatch on the name; ``rng`` for ``aps_randomised``)."""
    return gather(drawn_cell_scores(probs, score, rng=rng, tau=tau, grid=grid, metric=metric, closed=closed),
                  expert)


def drawn_cell_scores(probs: Any, score: Score, *, rng: np.random.Generator | None = None,
                      tau: float | None = None, grid: Grid | None = None, metric: Metric = "l2",
                      closed: bool = False) -> np.ndarray:
    """:func:`cell_scores` of checked maps, U drawn from ``rng`` (one per map) for ``aps_randomised``."""
    score = check_score(score)
    p = probs_batch(probs, None if grid is None else grid.shape)
    u = draw_u(score, rng, p.shape[0])
    return cell_scores(p, score, u=u, tau=tau, grid=grid, metric=metric, closed=closed)


def draw_u(score: str, rng: Any, n: int) -> np.ndarray | None:
    """U ~ Uniform(0, 1), one per map, for ``aps_randomised`` (rng required); None otherwise."""
    if score != "aps_randomised":
        return None
    return check_rng(rng, "score='aps_randomised' draws U ~ Uniform(0, 1) per map").random(n)

