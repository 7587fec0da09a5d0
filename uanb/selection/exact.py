"""Greedy and exact uncertainty-aware selection (equation (1) and Algorithm 1 of the paper).

greedy:     â = argmax_a p̃(a)
ua_select:  â = argmax_a S(a),  S(a) = Σ_{a'} p̃(a') · 1(d(a, a') < τ)

Ties in S go to the cell with the highest p̃, then to the lowest flat index, so that as the
temperature T → 0 (all mass on the greedy cell) UA selects the greedy action. Sums that agree
to round-off are re-evaluated without order dependence (:func:`.gather.exact_sums`) before they
are compared, so the choice is the exact argmax of Algorithm 1, not an artefact of FFT or
cumulative-sum rounding.

Large grids are searched by branch and bound instead of computing S everywhere. A mass
pyramid M_ℓ sums p̃ over blocks of 2^ℓ cells per (non-periodic) axis. Every cell of a block B
has S(a) ≤ U(B) = Σ_{B' reachable from B} M_ℓ(B'), where B' is reachable when some cell of B'
is a neighbour of some cell of B (p̃ ≥ 0). A greedy dive down the pyramid gives a lower bound
L* = S(a₀) ≤ max S; blocks with U < L* cannot hold the argmax and are dropped, the rest are
split, down to cells, where S is evaluated exactly. If too many blocks survive (flat, nearly
uniform probabilities) the search falls back to the full sum (:mod:`.neighbourhood`).

Measured single-thread on a 2-core CPU (``python -m uanb.bench selection``: 100³ float32,
three Gaussian blobs over noise, L2, τ = 5, median of 9): this search 3.2 ms (the two
validation passes ≈ 0.35 ms, the mass pyramid ≈ 1.1 ms, the 25³ top-level bound ≈ 0.8 ms,
the rest gathers over a few hundred surviving cells); the full FFT sum + argmax 31 ms; the
paper's Algorithm 2 with a dense distance matrix 133 ms; one read + write of the grid 0.3 ms.
After temperature scaling with T = 7 the grid is flat, too many blocks survive, and the
fallback (float32 FFT, then exact re-evaluation of every cell within its error bound) takes
≈ 20 ms. Grids under 2¹⁷ cells skip the search (a full box/rows/FFT sum is as fast there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from ..geometry import Grid, Metric
from .gather import exact_sums, gather_sums
from .kernel import Kernel
from .neighbourhood import _fft_shape, add_shifted, covered_marginal, fft_error_bound, fft_sum, prepare, sums_with
from .validation import check_probs, index_tuple

SEARCH_MIN_SIZE = 1 << 17  # below this many cells, S is computed everywhere (measured crossover)
TOP_LEVEL_BLOCKS = 20000  # coarsest pyramid level holds at most this many blocks
PRUNE_RTOL = 1e-9  # safety margin on bounds, relative to the total mass
TIE_RTOL = 1e-11  # sums this close (relative to the total) are re-evaluated exactly
SEARCH_BUDGET = 1  # give up the search after gathering this many × |A| values
PLATEAU_LIMIT = 50_000_000  # at most this many values re-evaluated exactly in a plateau


def greedy(probs: Any) -> tuple[int, ...]:
    """argmax_a p̃(a) as an index tuple (ties: lowest flat index), any number of axes."""
    p, layout, _ = check_probs(probs, max_summed=None)
    return index_tuple(int(np.argmax(p)), layout.shape)


def _finish(flat: np.ndarray, shape, cells: np.ndarray, approx: np.ndarray, err: float,
            offsets: np.ndarray, periodic, total: float) -> int:
    """Flat index of the winner among ``cells`` whose sums are known to within ``err``.

    ``err = 0`` means ``approx`` are float64 sums over the neighbourhood (round-off only).
    Cells that can still be the best (approx ≥ max − 2·err) are re-summed in float64 when
    ``err > 0``; those within round-off (``TIE_RTOL``) of the best are re-summed without order
    dependence; ties are then broken by the highest p̃ and the lowest flat index. A plateau too
    large to re-sum (a uniform grid) is decided by the approximate sums.
    """
    slack = TIE_RTOL * total
    cand = cells[approx >= float(approx.max()) - 2.0 * err - slack]
    if len(cand) * len(offsets) <= PLATEAU_LIMIT:
        if err > 0:
            s = gather_sums(flat, shape, cand, offsets, periodic)
            cand = cand[s >= float(s.max()) - slack]
        s = exact_sums(flat, shape, cand, offsets, periodic)
        cand = cand[s == s.max()]
    strides = np.ones(len(shape), np.int64)
    for k in range(len(shape) - 2, -1, -1):
        strides[k] = strides[k + 1] * shape[k + 1]
    flat_idx = cand @ strides
    values = flat[flat_idx]
    return int(flat_idx[values == values.max()].min())


@lru_cache(maxsize=64)
def _block_offsets(offsets_key: bytes, ndim: int, factors: tuple[int, ...]) -> np.ndarray:
    """Block offsets Δ = ⌊(u + o) / b⌋ reachable from a block (u ∈ [0, b)^d, o ∈ O).

    For one offset o the in-block positions u_k vary independently per axis, and
    ⌊(u_k + o_k) / b_k⌋ takes the values ⌊o_k / b_k⌋ … ⌊(o_k + b_k − 1) / b_k⌋ (at most two),
    so the set is the union over o of a product of at most 2 values per axis.
    """
    offsets = np.frombuffer(offsets_key, np.int64).reshape(-1, ndim)
    b = np.asarray(factors, np.int64)
    low = np.floor_divide(offsets, b)
    high = np.floor_divide(offsets + b - 1, b)
    corners = []
    for pick in np.ndindex(*(2,) * ndim):
        choice = np.asarray(pick, bool)
        corners.append(np.where(choice, high, low))
    out = np.unique(np.concatenate(corners), axis=0)
    out.setflags(write=False)
    return out


def _halve(a: np.ndarray, axis: int) -> np.ndarray:
    """Pairwise sums along ``axis`` (an odd last cell is kept alone), float64."""
    n = a.shape[axis]
    m = n // 2
    shape = list(a.shape)
    shape[axis] = (n + 1) // 2
    out = np.empty(shape, np.float64)

    def sl(start, stop, step=1):
        idx = [slice(None)] * a.ndim
        idx[axis] = slice(start, stop, step)
        return tuple(idx)

    np.add(a[sl(0, 2 * m, 2)], a[sl(1, 2 * m, 2)], out=out[sl(0, m)])
    if n % 2:
        out[sl(m, m + 1)] = a[sl(n - 1, n)]
    return out


def _children(blocks: np.ndarray, shape_below: tuple[int, ...], split: Sequence[bool]) -> np.ndarray:
    """Blocks of the next finer level covered by ``blocks`` (C, d)."""
    out = blocks
    for k, s in enumerate(split):
        if not s:
            continue
        a = out.copy()
        a[:, k] *= 2
        b = a.copy()
        b[:, k] += 1
        b = b[b[:, k] < shape_below[k]]
        out = np.concatenate([a, b])
    return out


class _Search:
    """Branch and bound over the mass pyramid of one grid (see the module docstring)."""

    def __init__(self, p: np.ndarray, offsets: np.ndarray, periodic: tuple[bool, ...],
                 coarsen: tuple[bool, ...], total: float):
        self.shape = p.shape
        self.flat = p.reshape(-1)
        self.offsets = offsets
        self.periodic = periodic
        self.total = total
        self.tol = PRUNE_RTOL * total
        self.levels = [p]
        self.factors = [tuple(1 for _ in p.shape)]
        size = p.size
        while size > TOP_LEVEL_BLOCKS and any(c and n > 1 for c, n in zip(coarsen, self.levels[-1].shape)):
            a = self.levels[-1]
            for k in range(a.ndim):  # axis 0 first: its slices are the largest contiguous runs
                if coarsen[k] and a.shape[k] > 1:
                    a = _halve(a, k)
            self.levels.append(a)
            prev = self.factors[-1]
            self.factors.append(tuple(f * 2 if c else f for f, c in zip(prev, coarsen)))
            size = a.size
        key = np.ascontiguousarray(offsets, np.int64).tobytes()
        self.block_offsets = [offsets] + [_block_offsets(key, p.ndim, f) for f in self.factors[1:]]
        self.split = [tuple(fine > coarse for fine, coarse in zip(self.levels[k - 1].shape, self.levels[k].shape))
                      if k else () for k in range(len(self.levels))]
        self.gathered = 0

    def bounds(self, level: int, blocks: np.ndarray) -> np.ndarray:
        arr = self.levels[level]
        self.gathered += len(blocks) * len(self.block_offsets[level])
        return gather_sums(arr.reshape(-1), arr.shape, blocks, self.block_offsets[level], self.periodic)

    def top_bounds(self) -> np.ndarray:
        arr = self.levels[-1]
        out = np.zeros(arr.shape, np.float64)
        for o in self.block_offsets[-1]:
            add_shifted(out, arr, tuple(int(v) for v in o), self.periodic)
        return out

    def run(self) -> int | None:
        """Flat index of the winner, or None when the search exceeds its budget."""
        top = len(self.levels) - 1
        if top == 0:
            return None
        u_top = self.top_bounds()
        # lower bound: a greedy dive from the best top block, and the greedy cell
        seeds = [np.array(np.unravel_index(int(np.argmax(self.flat)), self.shape))[None, :]]
        dive = np.array(np.unravel_index(int(np.argmax(u_top)), u_top.shape))[None, :]
        for level in range(top, 0, -1):
            kids = _children(dive, self.levels[level - 1].shape, self.split[level])
            if level - 1 == 0:
                seeds.append(kids)
                break
            dive = kids[[int(np.argmax(self.bounds(level - 1, kids)))]]
        seed_cells = np.concatenate(seeds)
        seed_sums = gather_sums(self.flat, self.shape, seed_cells, self.offsets, self.periodic)
        lower = float(seed_sums.max())
        kept_cells, kept_sums = [seed_cells], [seed_sums]
        budget = SEARCH_BUDGET * self.flat.size
        blocks = np.argwhere(u_top >= lower - self.tol)
        for level in range(top, 0, -1):
            kids = _children(blocks, self.levels[level - 1].shape, self.split[level])
            if self.gathered + len(kids) * len(self.block_offsets[level - 1]) > budget:
                return None
            if level - 1 == 0:
                blocks = kids
                break
            blocks = kids[self.bounds(level - 1, kids) >= lower - self.tol]
        cells = blocks
        if len(cells):
            sums = gather_sums(self.flat, self.shape, cells, self.offsets, self.periodic)
            kept_cells.append(cells)
            kept_sums.append(sums)
        cells = np.concatenate(kept_cells)
        sums = np.concatenate(kept_sums)
        return _finish(self.flat, self.shape, cells, sums, 0.0, self.offsets, self.periodic, self.total)


def ua_select(
    probs: Any,
    tau: float,
    metric: Metric = "l2",
    spacing: float | Sequence[float] | None = None,
    periodic: bool | Sequence[bool] | None = None,
    closed: bool = False,
    *,
    channel_axis: bool = False,
    grid: Grid | None = None,
    allow_one_cell: bool = False,
) -> tuple[int, ...]:
    """Algorithm 1, exact over the whole grid: argmax_a Σ_{a'} p̃(a') 1(d(a, a') < τ).

    Arguments as for :func:`uanb.selection.neighbourhood_sum`: τ in the units of ``spacing``
    (default 1: cells) or of ``grid``, a head's :class:`~uanb.geometry.Grid` over the summed
    axes (``ua_select(p, 0.01, grid=PICK_GRID)``: τ = 1 cm, 3.2 pixels of 3.125 mm), never
    both; distances d(a, a') combine the offsets |a_k − a'_k|·s_k in those units. Returns the
    index tuple of the chosen action (channel index first with ``channel_axis=True``). Ties:
    highest p̃, then lowest flat index. When τ spans the whole grid along the axes it reaches (a warning says
    so), S is constant along them and the choice is made from their marginal sums in one pass.
    A τ whose neighbourhood is one cell (no other cell within τ: S = p̃, the argmax) raises
    ValueError naming τ, the grid step and ``closed``; ``allow_one_cell=True`` accepts it (only to
    replay a committed arm that ran it: the result is :func:`greedy`'s).
    """
    p, layout, total, kernel, settings, covered = prepare(probs, tau, metric, spacing, periodic, closed,
                                                          channel_axis, grid=grid, one_cell=allow_one_cell)
    if covered is not None:
        return index_tuple(_covered_winner(p, layout, covered, total), layout.shape)
    periodic_t = settings[4]
    offsets, per_full, coarsen = _full_axes(kernel, layout.channel_axis, periodic_t)
    flat = p.reshape(-1)
    if p.size >= SEARCH_MIN_SIZE:
        winner = _Search(p, offsets, per_full, coarsen, total).run()
        if winner is not None:
            return index_tuple(winner, layout.shape)
    if p.size >= SEARCH_MIN_SIZE and not kernel.is_box:
        single = True  # float32 FFT, then exact re-evaluation of every cell it cannot rule out
        sums = fft_sum(p, *settings, first_axis=layout.offset, single=True)
        err = fft_error_bound(p, total, kernel, _fft_shape(layout.summed, kernel, periodic_t), single)
    else:
        sums = sums_with(p, layout, kernel, settings, "auto")
        err = PRUNE_RTOL * total
    approx = sums.reshape(-1)
    near = np.flatnonzero(approx >= float(approx.max()) - 2.0 * err)
    cells = np.stack(np.unravel_index(near, layout.shape), axis=1)
    winner = _finish(flat, layout.shape, cells, approx[near], err, offsets, per_full, total)
    return index_tuple(winner, layout.shape)


def _covered_winner(p: np.ndarray, layout, axes: tuple[int, ...], total: float) -> int:
    """Flat index of the winner when S(a) is the marginal of p̃ over the summed ``axes``.

    Marginals within round-off (``TIE_RTOL``) of the best are re-summed with ``math.fsum``,
    then the tie rule of :func:`_finish` applies: highest p̃ among the best groups' cells,
    then lowest flat index.
    """
    groups, full = covered_marginal(p, layout, axes)
    best = groups >= float(groups.max()) - TIE_RTOL * total
    if int(best.sum()) > 1:
        exact = np.full(groups.shape, -np.inf)
        for g in np.argwhere(best):
            cell = tuple(slice(None) if k in full else int(i) for k, i in enumerate(g))
            exact[tuple(g)] = math.fsum(p[cell].astype(np.float64).ravel().tolist())
        best = exact == exact.max()
    values = np.where(np.broadcast_to(best, p.shape), p, -np.inf)
    return int(np.argmax(values))


def _full_axes(kernel: Kernel, channel_axis: bool, periodic: tuple[bool, ...]):
    """Offsets, periodicity and coarsening flags over every axis of the array (channel first)."""
    offsets = np.asarray(kernel.offsets, np.int64)
    coarsen = tuple(not p for p in periodic)
    if channel_axis:
        offsets = np.concatenate([np.zeros((len(offsets), 1), np.int64), offsets], axis=1)
        periodic = (False,) + periodic
        coarsen = (False,) + coarsen
    return offsets, periodic, coarsen
