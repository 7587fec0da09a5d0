"""The neighbourhood of Algorithm 1 as a set of integer grid offsets.

For a grid with spacings s_k, the neighbourhood of an action a is {a + o : d(o) < τ} (or
d(o) ≤ τ with ``closed=True``), where d(o) combines the per-axis physical offsets |o_k|·s_k
with the metric (:func:`uanb.geometry.combine_offsets`). On a periodic axis of n cells an
offset is a residue mod n, taken once, with the wrapped length min(|o|, n − |o|)·s; on a
non-periodic axis offsets beyond n − 1 reach nothing and are dropped.

Boundary cells d(o) = τ: distances computed in floating point from physical units (3 · 0.1 m
is 0.30000000000000004) are compared with a relative tolerance: d counts as equal to τ when
|d − τ| ≤ 1e-9 · τ. So ``d < τ`` means d < τ(1 − 1e-9) and ``d ≤ τ`` means d ≤ τ(1 + 1e-9);
on integer-spaced grids this is the exact comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..geometry import BOUNDARY_RTOL, Metric, check_metric, combine_offsets, within  # noqa: F401


@dataclass(frozen=True, eq=False)
class Kernel:
    """Offsets o (K, ndim) of one neighbourhood, with its bounding box and row structure.

    ``mask`` is the indicator over the bounding box ``lo..hi`` (inclusive, per axis);
    ``is_box`` says the mask is full (a separable box, e.g. every L∞ neighbourhood);
    ``rows`` lists, for each offset of the leading axes, the run ``(lead, lo_last, hi_last)``
    along the last axis, or is ``None`` when some run is not contiguous.
    """

    offsets: np.ndarray
    mask: np.ndarray
    lo: tuple[int, ...]
    hi: tuple[int, ...]
    is_box: bool
    rows: tuple[tuple[tuple[int, ...], int, int], ...] | None

    @property
    def size(self) -> int:
        return int(len(self.offsets))


def _axis_offsets(n: int, s: float, periodic: bool, reach: float) -> np.ndarray:
    """Signed offsets on one axis whose own length |o|·s is within ``reach``."""
    r = int(np.floor(min(reach / s, float(n))))  # no axis has more than n cells to reach
    if periodic:
        lo, hi = -((n - 1) // 2), n // 2  # one representative per residue, |o| ≤ n/2
        return np.arange(max(lo, -r), min(hi, r) + 1)
    r = min(r, n - 1)
    return np.arange(-r, r + 1)


@lru_cache(maxsize=64)
def neighbourhood_kernel(
    shape: tuple[int, ...],
    tau: float,
    metric: Metric,
    spacing: tuple[float, ...],
    periodic: tuple[bool, ...],
    closed: bool,
) -> Kernel:
    """The offsets of the neighbourhood on a grid of summed ``shape`` (cached, read-only)."""
    check_metric(metric)
    reach = tau * (1.0 + BOUNDARY_RTOL)
    axes = [_axis_offsets(n, s, p, reach) for n, s, p in zip(shape, spacing, periodic)]
    lengths = [np.abs(a) * s for a, s in zip(axes, spacing)]
    mask = np.asarray(within(combine_offsets(lengths, metric), tau, closed))
    mask = mask.reshape([len(a) for a in axes])
    start = [int(a[0]) for a in axes]
    used = np.argwhere(mask)  # never empty: offset 0 has d = 0 < τ
    first, last = used.min(axis=0), used.max(axis=0)
    mask = np.ascontiguousarray(mask[tuple(slice(f, e + 1) for f, e in zip(first, last))])
    lo = tuple(int(s0 + f) for s0, f in zip(start, first))
    hi = tuple(int(s0 + e) for s0, e in zip(start, last))
    offsets = np.argwhere(mask) + np.asarray(lo)
    mask.setflags(write=False)
    offsets.setflags(write=False)
    return Kernel(offsets, mask, lo, hi, bool(mask.all()), _rows(mask, lo))


def _rows(mask: np.ndarray, lo: tuple[int, ...]):
    """Runs along the last axis, one per leading offset, or None if one is not contiguous."""
    flat = mask.reshape(-1, mask.shape[-1])
    lead_shape = mask.shape[:-1]
    out = []
    for r, row in enumerate(flat):
        idx = np.flatnonzero(row)
        if len(idx) == 0:
            continue
        if idx[-1] - idx[0] + 1 != len(idx):
            return None
        lead = tuple(int(i + j) for i, j in zip(np.unravel_index(r, lead_shape), lo[:-1])) if lead_shape else ()
        out.append((lead, int(idx[0] + lo[-1]), int(idx[-1] + lo[-1])))
    return tuple(out)


def neighbourhood_offsets(
    shape: tuple[int, ...],
    tau: float,
    metric: Metric = "l2",
    spacing: float | tuple[float, ...] = 1.0,
    periodic: bool | tuple[bool, ...] = False,
    closed: bool = False,
) -> np.ndarray:
    """The integer offsets o (K, ndim) with d(o) < τ (≤ τ if ``closed``) on a grid of ``shape``.

    τ, in the units of ``spacing``, must be a finite real number > 0 (ValueError otherwise).
    """
    from .._validate import check_bool, check_length, length_unit
    from ..geometry import Grid, check_reach

    grid = Grid.of(tuple(int(n) for n in shape), spacing=spacing, periodic=periodic)
    unit_spacing = isinstance(spacing, (int, float)) and spacing == 1.0
    tau = check_length(tau, "tau", length_unit(spacing=None if unit_spacing else spacing))
    check_reach(tau, grid.spacing)
    return neighbourhood_kernel(grid.shape, tau, metric, grid.spacing, grid.periodic,
                                check_bool(closed, "closed")).offsets
