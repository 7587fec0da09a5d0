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

from .._arrays import to_numpy
from ..geometry import Grid, Metric, within


def _probs_batch(probs: Any) -> np.ndarray:
    p = to_numpy(probs, "probs")
    if p.ndim < 2:
        raise ValueError(f"probs must have shape (N, *grid), got {p.shape}")
    if p.dtype.kind != "f":
        raise ValueError(f"probs must be floats, got {p.dtype}")
    if not np.all(np.isfinite(p)) or p.min() < 0:
        raise ValueError("probs must be finite and non-negative")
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
    """Per sample: (max probability, whether the argmax is the expert's action)."""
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
    pixel size). ``chosen`` defaults to each sample's argmax.
    """
    p = _probs_batch(probs)
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be a positive finite number, got {radius}")
    n, shape = p.shape[0], tuple(p.shape[1:])
    grid = Grid.of(shape, spacing=spacing, periodic=periodic)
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
