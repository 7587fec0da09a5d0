"""Sums of grid values over a fixed offset set, evaluated only at chosen cells.

G(c) = Σ_{o ∈ O} x[c + o] for a batch of cells c, with zeros outside non-periodic axes and
wrap-around on periodic ones. This is Algorithm 1's inner sum at a few actions (cost
|cells| · |O|), used to re-evaluate candidates exactly and to bound blocks of cells.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

CHUNK_ELEMENTS = 1 << 20  # cells × offsets gathered at once


def _flat_offsets(offsets: np.ndarray, strides: np.ndarray) -> np.ndarray:
    return offsets.astype(np.int64) @ strides


def gather_values(flat: np.ndarray, shape: tuple[int, ...], cells: np.ndarray, offsets: np.ndarray,
                  periodic: Sequence[bool]) -> np.ndarray:
    """(C, K) float64 values x[c + o] (0 outside the grid on non-periodic axes)."""
    shape_a = np.asarray(shape, np.int64)
    strides = np.ones(len(shape), np.int64)
    for k in range(len(shape) - 2, -1, -1):
        strides[k] = strides[k + 1] * shape[k + 1]
    cells = np.asarray(cells, np.int64).reshape(-1, len(shape))
    lo = offsets.min(axis=0)
    hi = offsets.max(axis=0)
    interior = np.all((cells + lo >= 0) & (cells + hi < shape_a), axis=1)
    out = np.empty((len(cells), len(offsets)), np.float64)
    if interior.any():
        base = cells[interior] @ strides
        out[interior] = flat[base[:, None] + _flat_offsets(offsets, strides)[None, :]]
    rest = np.flatnonzero(~interior)
    if len(rest):
        coords = cells[rest][:, None, :] + offsets[None, :, :]
        valid = np.ones(coords.shape[:2], bool)
        for k, (n, p) in enumerate(zip(shape, periodic)):
            if p:
                coords[..., k] %= n
            else:
                valid &= (coords[..., k] >= 0) & (coords[..., k] < n)
        idx = np.where(valid, coords @ strides, 0)
        vals = flat[idx].astype(np.float64)
        vals[~valid] = 0.0
        out[rest] = vals
    return out


def gather_sums(flat: np.ndarray, shape: tuple[int, ...], cells: np.ndarray, offsets: np.ndarray,
                periodic: Sequence[bool]) -> np.ndarray:
    """G(c) for every cell of ``cells`` (C, ndim), float64, in chunks of bounded memory."""
    cells = np.asarray(cells, np.int64).reshape(-1, len(shape))
    out = np.empty(len(cells), np.float64)
    step = max(1, CHUNK_ELEMENTS // max(len(offsets), 1))
    for start in range(0, len(cells), step):
        part = cells[start:start + step]
        out[start:start + step] = gather_values(flat, shape, part, offsets, periodic).sum(axis=1)
    return out


def exact_sums(flat: np.ndarray, shape: tuple[int, ...], cells: np.ndarray, offsets: np.ndarray,
               periodic: Sequence[bool], fsum_limit: int = 512) -> np.ndarray:
    """G(c) summed without order dependence, so that equal sums compare equal.

    Up to ``fsum_limit`` cells: ``math.fsum`` (the correctly rounded sum of the float64
    values). More cells: the float64 sum of each neighbourhood's values in ascending order,
    equal for equal multisets of values.
    """
    cells = np.asarray(cells, np.int64).reshape(-1, len(shape))
    if len(cells) <= fsum_limit:
        vals = gather_values(flat, shape, cells, offsets, periodic)
        return np.array([math.fsum(row) for row in vals.tolist()], np.float64)
    out = np.empty(len(cells), np.float64)
    step = max(1, CHUNK_ELEMENTS // max(len(offsets), 1))
    for start in range(0, len(cells), step):
        vals = gather_values(flat, shape, cells[start:start + step], offsets, periodic)
        vals.sort(axis=1)
        out[start:start + step] = vals.sum(axis=1)
    return out
