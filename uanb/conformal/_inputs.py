"""Argument checks of :mod:`uanb.conformal`: batches of probability maps, expert actions, rngs.

A *map* is one distribution p over a head's action grid (any shape); a *batch* is an array of
shape (N, *grid). Every check raises ``ValueError`` naming the argument, the value or shape it
got and what is accepted (``TypeError`` for an rng that is not a ``numpy.random.Generator``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterator
from typing import Any

import numpy as np

from .._arrays import to_numpy
from ..calibration.neighbourhood import SUM_ATOL

CHUNK_ELEMENTS = 1 << 22
"""Cells scored at once (32 MiB of float64): bounds the working memory of a batch."""


def probs_batch(probs: Any, grid_shape: tuple[int, ...] | None = None, name: str = "probs") -> np.ndarray:
    """(N, *grid) float64 maps, each finite, ≥ 0 and summing to 1 within ``SUM_ATOL``.

    ``grid_shape``, where known (a head's grid, a fitted predictor), must be ``probs.shape[1:]``.
    A map that is not a distribution (a softmax over the batch axis, raw logits) would give
    scores that mean nothing, so it is refused.
    """
    p = to_numpy(probs, name)
    if p.dtype.kind not in "fiu":
        raise ValueError(f"{name} must hold real numbers, got dtype {p.dtype}")
    if p.ndim < 2:
        raise ValueError(f"{name} must have shape (N, *grid): a batch of maps, got shape {p.shape}; "
                         f"for one map add a leading axis: {name}[None]")
    if grid_shape is not None and tuple(p.shape[1:]) != tuple(grid_shape):
        raise ValueError(f"{name} has maps of shape {tuple(p.shape[1:])} (batch shape {p.shape}); "
                         f"the grid is {tuple(grid_shape)}")
    if p.size == 0:
        raise ValueError(f"{name} is empty (shape {p.shape}); give at least one map with at least one cell")
    p = np.asarray(p, dtype=np.float64)
    flat = p.reshape(p.shape[0], -1)
    sums = flat.sum(axis=1)
    if not np.all(np.isfinite(sums)):
        raise ValueError(f"{name} must be finite (NaN or inf found in map {int(np.argmax(~np.isfinite(sums)))})")
    low = float(flat.min())
    if low < 0:
        raise ValueError(f"{name} must be probabilities ≥ 0, got a minimum of {low:g}")
    err = np.abs(sums - 1.0)
    if float(err.max()) > SUM_ATOL:
        i = int(np.argmax(err))
        raise ValueError(f"{name} must be normalised maps: map {i} sums to {sums[i]:.6g} over its grid "
                         f"{tuple(p.shape[1:])}, not 1 (tolerance {SUM_ATOL:g}). Pass softmax(logits / T) over "
                         f"each map's action axes (uanb.calibration.apply_temperature)")
    return p


def flat_actions(actions: Any, n: int, shape: tuple[int, ...], name: str = "expert") -> np.ndarray:
    """(N,) int64 flat C-order indices from flat indices (N,) or index tuples as rows (N, ndim)."""
    a = np.asarray(to_numpy(actions, name))
    if a.dtype.kind not in "iu":
        raise ValueError(f"{name} must be integer action indices (flat, or one index tuple per row), "
                         f"got dtype {a.dtype}")
    size = int(np.prod(shape))
    if a.shape == (n,):
        if a.size and (int(a.min()) < 0 or int(a.max()) >= size):
            raise ValueError(f"{name} holds a flat index outside 0..{size - 1} (grid {shape})")
        return a.astype(np.int64)
    if a.shape == (n, len(shape)):
        if a.size and (int(a.min()) < 0 or bool(np.any(a >= np.asarray(shape)))):
            raise ValueError(f"{name} holds an index tuple outside the grid {shape}")
        return np.ravel_multi_index(tuple(a.T.astype(np.int64)), shape).astype(np.int64)
    raise ValueError(f"{name} must have shape ({n},) (flat indices) or ({n}, {len(shape)}) (index tuples) "
                     f"for {n} maps on the grid {shape}, got shape {a.shape}")


def check_rng(rng: Any, why: str) -> np.random.Generator:
    """``rng`` itself, if it is a ``numpy.random.Generator``; TypeError otherwise (no global RNG)."""
    if isinstance(rng, np.random.Generator):
        return rng
    raise TypeError(f"rng must be a numpy.random.Generator ({why}), got {rng!r} ({type(rng).__name__}); "
                    f"e.g. rng=np.random.default_rng(0)")


def check_count(value: Any, name: str, low: int = 1) -> int:
    """A Python int ≥ ``low`` (numpy ints accepted; bools, floats and strings refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer ≥ {low}, got {value!r}")
    return int(value)


def check_real(value: Any, name: str) -> float:
    """A finite real number (bool, str, NaN and ±inf refused), as a float."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a finite real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return v


def row_chunks(n: int, cells: int) -> Iterator[slice]:
    """Slices of ≤ ``CHUNK_ELEMENTS`` / ``cells`` rows (at least one) covering 0..n."""
    step = max(1, CHUNK_ELEMENTS // max(cells, 1))
    for start in range(0, n, step):
        yield slice(start, min(start + step, n))
