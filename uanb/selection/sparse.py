"""Algorithm 2 of the paper (sparse UA search), as the authors ran it for PerAct.

1. 𝒜' = {a : p̃(a) > α}, α = 1/|A| by default (for unnormalised input: Σp̃/|A|);
2. if |𝒜'| > k, keep the k most probable (ties at the k-th value: lowest flat indices);
3. c = the mean index of 𝒜', truncated to integers;
4. ℋ = a cube of side D = ``search_size`` around c, c − ⌊D/2⌋ … c + ⌊D/2⌋ per axis, shifted
   (not clipped) to lie inside the grid, sampled every ``search_step`` cells (the authors'
   ``linspace(lo, hi, ⌊(hi − lo)/step⌋ + 1)`` truncated to integers: 11³ = 1331 candidates for
   D = 20, step 2);
5. score(h) = Σ_{a' ∈ 𝒜'} p̃(a') · 1(‖(h − a') · s‖₂ < τ), with τ and the spacing s in the
   same unit: cells by default (s = 1, the authors' index units), or a head's
   :class:`~uanb.geometry.Grid` (``grid=``) or ``spacing=`` with τ in metres, pixels, degrees.
   τ is converted once to per-axis radii in cells, r_k = τ / s_k
   (:meth:`~uanb.geometry.Grid.cells`), and the test is ‖(h − a') / r‖₂ < 1 in cells, with the
   boundary tolerance of :func:`uanb.geometry.within` (0.14 m on 2 cm voxels is 7 cells);
6. â = argmax_h score(h); if more than one candidate attains the maximum (for example all
   scores are 0), â = argmax_a p̃(a) instead.

D, the sampling step and k are counts of cells, whatever the grid's unit: they choose which
cells are candidates (the paper's D = 20 voxels, step 2). Algorithm 2 does not wrap (its mean
index c and its cube are those of an open box), so a ``grid`` with periodic axes is refused
with a ValueError naming them: :func:`uanb.selection.ua_select` (Algorithm 1) wraps periodic
axes exactly, and ``dataclasses.replace(grid, periodic=False)`` runs Algorithm 2 unwrapped on
purpose. τ must be a finite real number > 0 ("5", True, NaN: ValueError).

Departures from the authors' code, all outside the case they ran (100³, D = 20): an empty 𝒜'
selects argmax p̃ (their code fails); a cube wider than the grid is clipped to it (their shift
would leave the grid); the mean is taken in float64 (theirs in float32). Scores come from a
k-d tree (``scipy.spatial.cKDTree``) over 𝒜' (exact integer squared distances when every
axis has the same spacing, scaled offsets otherwise); maxima within
round-off are re-summed with ``math.fsum`` so that ties are detected exactly. Measured
single-thread on 100³ (``python -m uanb.bench selection``): 4.1 ms, against 133 ms for the
dense 1331 × 4000 distance matrix (:func:`uanb.selection.reference.sparse_select_dense`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .._validate import check_length, length_unit
from ..geometry import Grid, check_not_one_cell, within
from .validation import check_probs, index_tuple, resolve_grid


@dataclass(frozen=True)
class SparseSearch:
    """Everything Algorithm 2 computed: kept actions, centre, candidate cube, scores, choice."""

    kept: np.ndarray  # flat indices of 𝒜' (after top-k), ascending
    centre: tuple[int, ...]
    candidates: np.ndarray  # (C, ndim) grid indices of ℋ, C order
    scores: np.ndarray  # (C,) float64
    choice: tuple[int, ...]
    fell_back: bool  # True when the argmax of p̃ was returned (tie or empty 𝒜')


def _top_k(flat: np.ndarray, idx: np.ndarray, k: int) -> np.ndarray:
    """The k most probable of ``idx`` (ties at the k-th value: lowest indices), ascending."""
    if len(idx) <= k:
        return idx
    vals = flat[idx]
    kth = np.partition(vals, len(vals) - k)[len(vals) - k]
    above = idx[vals > kth]
    equal = idx[vals == kth][: k - len(above)]
    return np.sort(np.concatenate([above, equal]))


def _axis_candidates(c: int, n: int, size: int, step: int) -> np.ndarray:
    """Candidate indices on one axis: the cube c ± ⌊D/2⌋ shifted into 0 … n − 1, every step."""
    half = size // 2
    lo, hi = c - half, c + half
    if lo < 0:
        lo, hi = 0, hi - lo
    elif hi > n - 1:
        lo, hi = lo - (hi - (n - 1)), n - 1
    lo, hi = max(lo, 0), min(hi, n - 1)  # only when D ≥ n: the cube is wider than the grid
    steps = int((hi - lo) / step)
    return np.unique(np.linspace(lo, hi, steps + 1).astype(np.int64))


def sparse_search(
    probs: Any,
    tau: float,
    alpha: float | None = None,
    k: int = 4000,
    search_size: int = 20,
    search_step: int = 2,
    *,
    spacing: float | Sequence[float] | None = None,
    grid: Grid | None = None,
    allow_one_cell: bool = False,
) -> SparseSearch:
    """Run Algorithm 2 and return all its intermediate results (see the module docstring).

    τ is in the units of ``spacing`` (default 1: cells) or of ``grid`` (the head's Grid, of
    the shape of ``probs``, with no periodic axis: Algorithm 2 does not wrap), not both;
    ``search_size`` D and ``search_step`` are in cells. A τ whose open ball holds no cell but the
    centre (a candidate's score is one cell's p̃) raises ValueError naming τ and the grid step;
    ``allow_one_cell=True`` accepts it (only to replay a committed arm that ran it).
    """
    p, layout, total = check_probs(probs, max_summed=None)
    tau = check_length(tau, "tau", length_unit(grid, spacing))
    geometry = resolve_grid(layout.shape, grid, spacing, None)
    _refuse_periodic(geometry)
    if not allow_one_cell:
        check_not_one_cell(geometry, tau, closed=False, closable=False)
    radius, scale = _radius_and_scale(geometry.cells(tau))
    if int(k) != k or k < 1:
        raise ValueError(f"k must be a positive integer, got {k!r}")
    if int(search_size) != search_size or search_size < 0:
        raise ValueError(f"search_size must be a non-negative integer, got {search_size!r}")
    if int(search_step) != search_step or search_step < 1:
        raise ValueError(f"search_step must be a positive integer, got {search_step!r}")
    shape = layout.shape
    flat = p.reshape(-1)
    if alpha is None:
        alpha = total / flat.size
    elif not np.isfinite(alpha) or alpha < 0:
        raise ValueError(f"alpha must be a finite probability threshold ≥ 0, got {alpha!r}")
    kept = _top_k(flat, np.flatnonzero(flat > alpha), int(k))
    greedy_choice = index_tuple(int(np.argmax(flat)), shape)
    if len(kept) == 0:
        empty = np.zeros((0, len(shape)), np.int64)
        return SparseSearch(kept, greedy_choice, empty, np.zeros(0), greedy_choice, True)
    coords = np.stack(np.unravel_index(kept, shape), axis=1)
    centre = tuple(int(v) for v in np.trunc(coords.mean(axis=0)))
    axes = [_axis_candidates(c, n, int(search_size), int(search_step)) for c, n in zip(centre, shape)]
    grids = np.meshgrid(*axes, indexing="ij")
    candidates = np.stack([g.ravel() for g in grids], axis=1)
    weights = flat[kept].astype(np.float64)
    scores, pairs = _scores(candidates, coords, weights, radius, scale)
    best = float(scores.max())
    near = np.flatnonzero(scores >= best - 1e-12 * float(weights.sum()))
    if len(near) > 1:  # re-sum the contenders exactly before deciding whether they tie
        exact = np.array([math.fsum(weights[pairs.get(int(i), np.zeros(0, np.int64))].tolist()) for i in near])
        near = near[exact == exact.max()]
    if len(near) > 1:
        return SparseSearch(kept, centre, candidates, scores, greedy_choice, True)
    choice = tuple(int(v) for v in candidates[int(near[0])])
    return SparseSearch(kept, centre, candidates, scores, choice, False)


def _refuse_periodic(grid: Grid) -> None:
    """ValueError naming the periodic axes of ``grid``: Algorithm 2 would treat them as open."""
    axes = tuple(k for k, wraps in enumerate(grid.periodic) if wraps)
    if axes:
        raise ValueError(
            f"the sparse search (Algorithm 2) does not wrap, and grid axes {axes} are periodic (shape "
            f"{grid.shape}, periodic {grid.periodic}): its mean index and candidate cube would treat them "
            f"as open. Use ua_select (Algorithm 1, exact), which wraps periodic axes, or pass "
            f"dataclasses.replace(grid, periodic=False) to run Algorithm 2 unwrapped on purpose")


def _radius_and_scale(radii: tuple[float, ...]) -> tuple[float, np.ndarray | None]:
    """(r, w): r = max_k r_k and w_k = r / r_k, so that ‖Δ / r_vec‖₂ < 1 ⟺ ‖Δ ∘ w‖₂ < r.

    τ radii r_k in cells, per axis; w is None (no scaling: integer distances) when every r_k
    is the same, as on any uniformly spaced grid.
    """
    r = max(radii)
    if all(rk == r for rk in radii):
        return r, None
    return r, np.array([r / rk for rk in radii])


def _scores(candidates: np.ndarray, coords: np.ndarray, weights: np.ndarray, radius: float,
            scale: np.ndarray | None):
    """score(h) for every candidate, and for contenders the kept indices within τ.

    ``radius`` is τ in cells and ``scale`` the per-axis weights of :func:`_radius_and_scale`
    (None: distances in plain index units, squared distances exact integers).
    """
    cand_pts, kept_pts = (candidates, coords) if scale is None else (candidates * scale, coords * scale)
    tree = cKDTree(kept_pts)
    cand_tree = cKDTree(cand_pts)
    # radius slightly above τ; the strict test is redone on the offsets themselves
    pairs = cand_tree.sparse_distance_matrix(tree, radius * (1 + 1e-9) + 1e-9, output_type="ndarray")
    i = pairs["i"].astype(np.int64)
    j = pairs["j"].astype(np.int64)
    diff = candidates[i] - coords[j]
    d2 = np.sum(diff**2 if scale is None else (diff * scale) ** 2, axis=1)
    inside = np.asarray(within(np.sqrt(d2), radius, closed=False), dtype=bool)
    i, j = i[inside], j[inside]
    scores = np.bincount(i, weights=weights[j], minlength=len(candidates)).astype(np.float64)
    order = np.argsort(i, kind="stable")
    i, j = i[order], j[order]
    starts = np.searchsorted(i, np.arange(len(candidates) + 1))
    groups = {c: j[starts[c]:starts[c + 1]] for c in np.flatnonzero(np.diff(starts))}
    return scores, groups


def ua_sparse_select(
    probs: Any,
    tau: float,
    alpha: float | None = None,
    k: int = 4000,
    search_size: int = 20,
    search_step: int = 2,
    *,
    spacing: float | Sequence[float] | None = None,
    grid: Grid | None = None,
    allow_one_cell: bool = False,
) -> tuple[int, ...]:
    """The action Algorithm 2 selects (paper settings: α = 1/|A|, k = 4000, D = 20, step 2).

    τ in the units of ``spacing`` (default 1: cells) or of the head's ``grid`` (no periodic
    axis); D and the step in cells (:func:`sparse_search`).
    """
    return sparse_search(probs, tau, alpha, k, search_size, search_step, spacing=spacing, grid=grid,
                         allow_one_cell=allow_one_cell).choice


def sparse_miss_example(rng: np.random.Generator, shape: tuple[int, ...] = (100, 100, 100)) -> np.ndarray:
    """Probabilities on which Algorithm 2 misses the exact optimum of Algorithm 1 (τ ≤ 5).

    One Gaussian blob (σ ≈ 2 cells, 60–70 % of the mass) near a corner, log-normal background
    noise (35 %), and one single-cell spike twice as probable as the blob's peak (well under
    1 % of the mass in 3-D) in the middle third of the grid. The top-k set holds the blob and a few
    thousand background cells spread over the whole grid, so the mean index c is pulled toward
    the middle and the
    search cube lies far from the blob, where the exact UA action is. Algorithm 2 then picks a
    cube cell, or, when cube scores tie, the spike (the greedy action). Deterministic given
    ``rng``; needs 2 or 3 axes of at least 80 cells.
    """
    shape = tuple(int(n) for n in shape)
    if len(shape) not in (2, 3) or min(shape) < 80:
        raise ValueError(f"shape must have 2 or 3 axes of at least 80 cells, got {shape}")
    background = np.exp(rng.standard_normal(shape))
    background *= 0.35 / background.sum()
    centre = [rng.uniform(0.08, 0.14) * n for n in shape]
    sigma = rng.uniform(1.8, 2.4)
    blob = np.ones(shape)
    for axis, (n, c) in enumerate(zip(shape, centre)):
        g = np.exp(-((np.arange(n) - c) ** 2) / (2 * sigma**2))
        blob = blob * g.reshape([-1 if k == axis else 1 for k in range(len(shape))])
    blob *= rng.uniform(0.6, 0.7) / blob.sum()
    p = background + blob
    spike = tuple(int(rng.integers(n // 3, 2 * n // 3)) for n in shape)
    p[spike] += 2.0 * float(blob.max())
    p /= p.sum()
    return p.astype(np.float32)


__all__ = ["SparseSearch", "sparse_search", "ua_sparse_select", "sparse_miss_example"]
