"""(confidence, correct) pairs from heatmaps: exact-action and neighbourhood events.

Exact action: confidence = max_a p̃(a), correct = [argmax = expert action].

Neighbourhood event of radius r around a chosen action â (default: the argmax):

    confidence = Σ_{a : d(a, â) < r} p̃(a),    correct = [d(expert, â) < r]

(with ``closed=True``, d ≤ r; the comparison is :func:`uanb.geometry.within`, the same one
uncertainty-aware selection uses). The confidence is exactly the neighbourhood mass that
uncertainty-aware selection maximises, so calibrating this event is what makes UA's sums mean
what they say.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._arrays import is_torch_tensor, to_numpy
from .._validate import check_bool
from ..geometry import Grid, Metric, check_reach, warn_if_covering, within

SUM_ATOL = 1e-3
"""Largest |Σ_a p̃(a) − 1| accepted per sample (float32 softmax of 10⁶ cells errs ≲ 1e-5)."""
HALF_SUM_ATOL = 2e-2
"""The same for float16 / bfloat16 tensors (8-bit mantissa: 2⁻⁸ relative per value)."""


def _probs_batch(probs: Any) -> np.ndarray:
    """(N, *grid) floats, finite, ≥ 0, each sample summing to 1 over its action axes.

    A map that is not a distribution (rows summing to 3, a softmax over the batch axis instead
    of the action axes) would give scaled or clipped confidences and a wrong ECE, so it is
    refused; the check is one float64 sum per sample and one minimum.
    """
    half = is_torch_tensor(probs) and str(probs.dtype) in ("torch.float16", "torch.bfloat16")
    p = to_numpy(probs, "probs")
    if p.ndim < 2:
        raise ValueError(f"probs must have shape (N, *grid), got {p.shape}")
    if p.dtype.kind != "f":
        raise ValueError(f"probs must be floats, got {p.dtype}")
    n = p.shape[0]
    if p.size == 0:
        raise ValueError(f"probs is empty (shape {p.shape})")
    sums = p.reshape(n, -1).sum(axis=1, dtype=np.float64)
    if not np.all(np.isfinite(sums)):
        raise ValueError("probs must be finite (NaN or inf found)")
    low = float(p.min())
    if low < 0:
        raise ValueError(f"probs must be non-negative, got a minimum of {low:g}")
    atol = HALF_SUM_ATOL if half or p.dtype == np.float16 else SUM_ATOL
    err = np.abs(sums - 1.0)
    if float(err.max()) > atol:
        i = int(np.argmax(err))
        raise ValueError(
            f"probs must be probability distributions over the action axes {tuple(range(1, p.ndim))} "
            f"(shape {p.shape[1:]}): sample {i} sums to {sums[i]:.6g} over them, not 1 (tolerance "
            f"{atol:g}; sums range {sums.min():.6g}..{sums.max():.6g}). Pass softmax(logits / T) "
            f"taken over the action axes of each sample, not over the batch axis")
    return p


def _as_multi_index(actions: Any, n: int, shape: tuple[int, ...], name: str) -> np.ndarray:
    """(N, ndim) integer grid indices from flat indices (N,) or multi-indices (N, ndim)."""
    a = np.asarray(to_numpy(actions, name))
    if a.dtype.kind not in "iu":
        raise ValueError(f"{name} must be integer action indices, got dtype {a.dtype}")
    size = int(np.prod(shape))
    if a.shape == (n,):
        if a.size and (a.min() < 0 or a.max() >= size):
            raise ValueError(f"{name} holds a flat index outside 0..{size - 1}")
        return np.stack(np.unravel_index(a, shape), axis=1)
    if a.shape == (n, len(shape)):
        if a.size and (a.min() < 0 or np.any(a >= np.asarray(shape))):
            raise ValueError(f"{name} holds an index outside the grid {shape}")
        return a.astype(np.int64)
    raise ValueError(f"{name} must have shape ({n},) or ({n}, {len(shape)}), got {a.shape}")


def top_label_pairs(probs: Any, expert: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: (max probability, whether the argmax is the expert's action).

    ``probs`` (N, *grid): one distribution per sample over its action axes (ValueError if a
    sample does not sum to 1 within ``SUM_ATOL``).
    """
    p = _probs_batch(probs)
    n, shape = p.shape[0], p.shape[1:]
    flat = p.reshape(n, -1)
    expert_idx = _as_multi_index(expert, n, shape, "expert")
    expert_flat = np.ravel_multi_index(tuple(expert_idx.T), shape)
    choice = flat.argmax(axis=1)
    return flat[np.arange(n), choice].astype(np.float64), choice == expert_flat


def neighbourhood_pairs(
    probs: Any,
    expert: Any,
    radius: float,
    chosen: Any = None,
    *,
    spacing: float | Sequence[float] = 1.0,
    metric: Metric = "l2",
    periodic: bool | Sequence[bool] = False,
    closed: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: (mass within ``radius`` of the chosen action, expert within ``radius``).

    ``radius`` is in the units of ``spacing`` (e.g. pixels with spacing 1, metres with the
    pixel size). ``chosen`` defaults to each sample's argmax. Each sample of ``probs`` must sum
    to 1 over its action axes (ValueError otherwise). A radius spanning the whole grid warns
    (:class:`~uanb.geometry.NeighbourhoodCoversGridWarning`): every confidence is then 1.
    """
    p = _probs_batch(probs)
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be a positive finite number, got {radius}")
    closed = check_bool(closed, "closed")
    n, shape = p.shape[0], tuple(p.shape[1:])
    grid = Grid.of(shape, spacing=spacing, periodic=periodic)
    check_reach(radius, grid.spacing, "radius")
    warn_if_covering(grid, radius, metric, closed, "radius")
    expert_idx = _as_multi_index(expert, n, shape, "expert")
    if chosen is None:
        chosen_idx = np.stack(np.unravel_index(p.reshape(n, -1).argmax(axis=1), shape), axis=1)
    else:
        chosen_idx = _as_multi_index(chosen, n, shape, "chosen")
    conf = np.empty(n)
    correct = np.empty(n, dtype=bool)
    for i in range(n):
        conf[i] = mass_within(p[i], grid, chosen_idx[i], radius, metric, closed)
        correct[i] = bool(within(grid.distance(chosen_idx[i], expert_idx[i], metric), radius, closed))
    return np.clip(conf, 0.0, 1.0), correct


def mass_within(p: np.ndarray, grid: Grid, index: Sequence[int], radius: float, metric: Metric = "l2",
                closed: bool = False) -> float:
    """Σ p(a) over the actions a within ``radius`` of ``index`` (float64 sum over a local window)."""
    keep, mask = grid.window(index, radius, metric, closed)
    return float(p[np.ix_(*keep)][mask].sum(dtype=np.float64))
