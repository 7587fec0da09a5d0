"""Slow, literal versions of the selection sums, for benchmarks and for teaching.

- :func:`brute_force_sum`: S(a) = Σ_{a'} p̃(a') 1(d(a, a') < τ) by an explicit distance from
  every action to every action, O(|A|²), in chunks of rows of the distance matrix;
- :func:`shifted_add_sum`: one zero-padded (or wrapped) shifted copy of the grid per
  neighbour offset, O(|A| · K);
- :func:`sparse_select_dense`: Algorithm 2 with the authors' dense distance matrix between
  the candidate cube and the kept actions (their PerAct code, vectorised in numpy).

They share the neighbourhood test with the fast code (:func:`.kernel.within`) but none of its
algorithms, so they make honest baselines; the tests use their own independent versions.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..geometry import Grid, Metric, combine_offsets
from .kernel import within
from .sparse import _axis_candidates, _top_k
from .validation import check_probs, index_tuple


def brute_force_sum(probs: Any, tau: float, metric: Metric = "l2", spacing: float | Sequence[float] = 1.0,
                    periodic: bool | Sequence[bool] = False, closed: bool = False,
                    chunk: int = 64) -> np.ndarray:
    """S by the O(|A|²) definition (no channel axis): a (chunk × |A|) block of d(a, a') at a time."""
    p, layout, _ = check_probs(probs)
    grid = Grid.of(layout.shape, spacing=spacing, periodic=periodic)
    coords = [c.astype(np.int32) for c in np.unravel_index(np.arange(p.size), p.shape)]
    flat = p.reshape(-1).astype(np.float64)
    out = np.empty(p.size)
    for start in range(0, p.size, chunk):
        stop = min(start + chunk, p.size)
        per_axis = []
        for k, c in enumerate(coords):
            d = np.abs(c[start:stop, None] - c[None, :])
            if grid.periodic[k]:
                d = np.minimum(d, grid.shape[k] - d)
            per_axis.append(d * grid.spacing[k])
        if metric == "l2":
            dist = np.sqrt(sum(d * d for d in per_axis))
        elif metric == "l1":
            dist = sum(per_axis)
        else:
            dist = np.maximum.reduce(per_axis)
        out[start:stop] = within(dist, tau, closed) @ flat
    return out.reshape(p.shape)


def shifted_add_sum(probs: Any, tau: float, metric: Metric = "l2", spacing: float | Sequence[float] = 1.0,
                    periodic: bool | Sequence[bool] = False, closed: bool = False) -> np.ndarray:
    """S as a sum of shifted copies of the zero-padded (or wrapped) grid, one per offset."""
    p, layout, _ = check_probs(probs)
    grid = Grid.of(layout.shape, spacing=spacing, periodic=periodic)
    reach = [int(min(np.floor(tau * (1 + 1e-9) / s), n - 1)) for s, n in zip(grid.spacing, grid.shape)]
    pad = [(r, r) for r in reach]
    modes = [("wrap" if per else "constant") for per in grid.periodic]
    padded = p.astype(np.float64)
    for k, (w, m) in enumerate(zip(pad, modes)):
        widths = [(0, 0)] * p.ndim
        widths[k] = w
        padded = np.pad(padded, widths, mode=m)
    offsets = np.stack(np.meshgrid(*[np.arange(-r, r + 1) for r in reach], indexing="ij"), -1).reshape(-1, p.ndim)
    out = np.zeros(p.shape)
    seen = set()
    for o in offsets:
        lengths = []
        residue = []
        for k, (v, n, per) in enumerate(zip(o, grid.shape, grid.periodic)):
            v = int(v)
            if per:
                residue.append(v % n)
                v = min(v % n, n - v % n)
            else:
                residue.append(v)
            lengths.append(np.asarray(abs(v) * grid.spacing[k]))
        if tuple(residue) in seen or not within(float(combine_offsets(lengths, metric)), tau, closed):
            continue
        seen.add(tuple(residue))
        out += padded[tuple(slice(r + int(v), r + int(v) + n) for r, v, n in zip(reach, o, p.shape))]
    return out


def sparse_select_dense(probs: Any, tau: float, alpha: float | None = None, k: int = 4000,
                        search_size: int = 20, search_step: int = 2) -> tuple[int, ...]:
    """Algorithm 2 with a dense (candidates × kept) distance matrix, as in the authors' code."""
    p, layout, total = check_probs(probs, max_summed=None)
    flat = p.reshape(-1)
    alpha = total / flat.size if alpha is None else alpha
    kept = _top_k(flat, np.flatnonzero(flat > alpha), k)
    if len(kept) == 0:
        return index_tuple(int(np.argmax(flat)), p.shape)
    coords = np.stack(np.unravel_index(kept, p.shape), axis=1)
    centre = np.trunc(coords.mean(axis=0)).astype(np.int64)
    axes = [_axis_candidates(int(c), n, search_size, search_step) for c, n in zip(centre, p.shape)]
    cand = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    dist = np.sqrt(((cand[:, None, :] - coords[None, :, :]).astype(np.float32) ** 2).sum(axis=-1))
    scores = (dist < tau) @ flat[kept].astype(np.float64)
    if np.count_nonzero(scores == scores.max()) > 1:
        return index_tuple(int(np.argmax(flat)), p.shape)
    return tuple(int(v) for v in cand[int(np.argmax(scores))])
