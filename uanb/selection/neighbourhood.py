"""Neighbourhood sums S(a) = Σ_{a'} p̃(a') · 1(d(a, a') < τ) over a whole grid (Algorithm 1).

The sum runs over actions that exist: on a non-periodic axis the grid is padded with zeros,
on a periodic axis it wraps. Four ways to compute the same S, all in float64:

- ``box``: the neighbourhood is a box (every L∞ neighbourhood, and L1/L2 ones in 1-D or for
  small τ); separable window sums, one axis at a time, each built by doubling
  (W_{2m}[i] = W_m[i] + W_m[i + m]), so a window of width w costs ⌈log₂ w⌉ + popcount(w)
  shifted adds, whatever its size;
- ``rows``: the neighbourhood is a union of runs along the last axis (an L2 disc is 2τ+1 runs,
  an L2 ball ≈ πτ² runs): one window sum per distinct run length, then one shifted add per run;
- ``fft``: correlation with the kernel by ``scipy.fft.rfftn`` (zero padding of the kernel
  reach on non-periodic axes, exact wrap on periodic ones), kernel spectrum cached;
- ``direct``: one shifted add of the grid per neighbour offset (the shifted-add definition).

``auto`` picks box when it applies, otherwise the cheapest of rows, fft and direct by a cost
model in units of one pass over the grid. Measured single-thread on a 2-core CPU (medians,
shared machine): on 100³ float32 input, box (L∞, τ = 5) ≈ 12 ms, fft (L2, τ = 5) ≈ 30–36 ms,
rows ≈ 60–100 ms (69 runs), direct ≈ 1 ms per offset; on a 320 × 160 map, box ≈ 0.3–0.5 ms,
rows (L2 disc, τ = 5) ≈ 0.7–0.9 ms, fft ≈ 0.9 ms. Reading and writing a 100³ float32 grid once
takes ≈ 0.3 ms, so these full sums are 40–100 passes; :func:`uanb.selection.ua_select` avoids
them on large grids (branch and bound, :mod:`.exact`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from functools import lru_cache
from typing import Any, Literal

import numpy as np
import scipy.fft as sfft

from .._validate import check_bool, check_length, length_unit
from ..geometry import Grid, Metric, check_metric, check_not_one_cell, check_reach, warn_if_covering
from .kernel import Kernel, neighbourhood_kernel
from .validation import Layout, check_probs, resolve_grid

SumMethod = Literal["auto", "box", "rows", "fft", "direct"]
"""How :func:`neighbourhood_sum` computes S (not :class:`uanb.evaluate.Method`, a deployment method)."""
METHODS: tuple[str, ...] = ("auto", "box", "rows", "fft", "direct")


# --------------------------------------------------------------------------- shifted adds
def _pieces(o: int, n: int, periodic: bool) -> list[tuple[slice, slice]]:
    """(dst, src) slice pairs on one axis so that out[dst] += x[src] is out[i] += x[i + o]."""
    if periodic:
        m = o % n
        if m == 0:
            return [(slice(None), slice(None))]
        return [(slice(0, n - m), slice(m, n)), (slice(n - m, n), slice(0, m))]
    if abs(o) >= n:
        return []
    if o >= 0:
        return [(slice(0, n - o), slice(o, n))]
    return [(slice(-o, n), slice(0, n + o))]


def add_shifted(out: np.ndarray, x: np.ndarray, shift: Sequence[int], periodic: Sequence[bool],
                first_axis: int = 0) -> None:
    """out[i] += x[i + shift] over the axes from ``first_axis`` on (zeros outside / wrap)."""
    lead = (slice(None),) * first_axis
    per_axis = [_pieces(o, n, p) for o, n, p in zip(shift, out.shape[first_axis:], periodic)]
    for combo in itertools.product(*per_axis):
        dst = lead + tuple(c[0] for c in combo)
        src = lead + tuple(c[1] for c in combo)
        np.add(out[dst], x[src], out=out[dst])


def _doubling(level: np.ndarray, spare: np.ndarray, out: np.ndarray, w: int, n: int, axis: int) -> np.ndarray:
    """out[i] = Σ_{j<w} level[i + j] for i < n along ``axis``, by doubling in two buffers.

    ``level`` (length ≥ n + w − 1 along ``axis``) and ``spare`` (one shorter) are overwritten.
    """
    def part(a: np.ndarray, start: int, stop: int) -> np.ndarray:
        idx = [slice(None)] * a.ndim
        idx[axis] = slice(start, stop)
        return a[tuple(idx)]

    length, pos, m, started = level.shape[axis], 0, 1, False
    while True:
        if w & m:
            piece = part(level, pos, pos + n)
            if started:
                np.add(out, piece, out=out)
            else:
                np.copyto(out, piece)
                started = True
            pos += m
        if 2 * m > w:
            return out
        np.add(part(level, 0, length - m), part(level, m, length), out=part(spare, 0, length - m))
        level, spare = spare, level
        length -= m
        m *= 2


def window_sum(x: np.ndarray, axis: int, lo: int, hi: int, periodic: bool) -> np.ndarray:
    """out[i] = Σ_{o=lo}^{hi} x[i + o] along ``axis`` (zeros outside, or wrapped), float64.

    Buffers are allocated once per call (varying sizes make fresh pages expensive); along the
    last axis the rows are laid end to end with a zero gap of w − 1, so each doubling step is
    one contiguous add instead of one small add per row.
    """
    n = x.shape[axis]
    w = hi - lo + 1
    if w <= 0:
        raise ValueError(f"empty window {lo}..{hi}")
    if periodic and w >= n:
        total = np.sum(x, axis=axis, keepdims=True, dtype=np.float64)
        return np.repeat(total, n, axis=axis) if n > 1 else total
    if w == 1 and lo == 0:
        return x.astype(np.float64, copy=True)
    length = n + w - 1
    if axis == x.ndim - 1 and x.ndim > 1 and not periodic and lo <= 0 <= hi:
        rows = x.size // n
        level = np.zeros((rows + 1) * length, np.float64)
        level.reshape(rows + 1, length)[:rows, -lo:n - lo] = x.reshape(rows, n)
        spare = np.empty(level.size - 1, np.float64)
        out = np.empty(rows * length, np.float64)
        _doubling(level, spare, out, w, rows * length, 0)
        return out.reshape(rows, length)[:, :n].reshape(x.shape[:-1] + (n,))
    if periodic:
        level = np.take(x, (np.arange(length) + lo) % n, axis=axis).astype(np.float64)
    else:
        shape = list(x.shape)
        shape[axis] = length
        level = np.zeros(shape, np.float64)
        t0, t1 = max(0, -lo), min(length - 1, n - 1 - lo)
        if t0 <= t1:
            dst = [slice(None)] * x.ndim
            src = [slice(None)] * x.ndim
            dst[axis] = slice(t0, t1 + 1)
            src[axis] = slice(t0 + lo, t1 + lo + 1)
            level[tuple(dst)] = x[tuple(src)]
    spare_shape = list(level.shape)
    spare_shape[axis] -= 1
    spare = np.empty(spare_shape, np.float64)
    out = np.empty(x.shape, np.float64)
    return _doubling(level, spare, out, w, n, axis)


# --------------------------------------------------------------------------- the four methods
def box_sum(x: np.ndarray, kernel: Kernel, periodic: Sequence[bool], first_axis: int = 0) -> np.ndarray:
    """S for a box kernel: one window sum per summed axis."""
    out = x
    for k in reversed(range(len(kernel.lo))):  # last axis first: its result is a strided view
        out = window_sum(out, first_axis + k, kernel.lo[k], kernel.hi[k], periodic[k])
    return np.ascontiguousarray(out) if out is not x else x.astype(np.float64, copy=True)


def rows_sum(x: np.ndarray, kernel: Kernel, periodic: Sequence[bool], first_axis: int = 0) -> np.ndarray:
    """S for a kernel made of contiguous runs along the last axis."""
    if kernel.rows is None:
        raise ValueError("the neighbourhood is not a union of runs along the last axis")
    last = x.ndim - 1
    runs = {}
    for _, lo, hi in kernel.rows:
        if (lo, hi) not in runs:
            runs[(lo, hi)] = window_sum(x, last, lo, hi, periodic[-1])
    if len(kernel.rows) == 1:
        return runs[(kernel.rows[0][1], kernel.rows[0][2])]
    out = np.zeros(x.shape, np.float64)
    for lead, lo, hi in kernel.rows:
        add_shifted(out, runs[(lo, hi)], lead + (0,), periodic, first_axis)
    return out


def direct_sum(x: np.ndarray, kernel: Kernel, periodic: Sequence[bool], first_axis: int = 0) -> np.ndarray:
    """S by one shifted add of the grid per neighbour offset."""
    out = np.zeros(x.shape, np.float64)
    for o in kernel.offsets:
        add_shifted(out, x, tuple(int(v) for v in o), periodic, first_axis)
    return out


def _fft_shape(summed: tuple[int, ...], kernel: Kernel, periodic: Sequence[bool]) -> tuple[int, ...]:
    """Transform lengths: n on periodic axes, ≥ n + reach (a fast length) on the others."""
    out = []
    for n, lo, hi, p in zip(summed, kernel.lo, kernel.hi, periodic):
        out.append(n if p else sfft.next_fast_len(n + max(-lo, hi, 0), real=True))
    return tuple(out)


@lru_cache(maxsize=8)
def _spectrum(shape, tau, metric, spacing, periodic, closed, single: bool = False) -> np.ndarray:
    """rfftn of the flipped kernel on the padded transform grid (cached, read-only)."""
    kernel = neighbourhood_kernel(shape, tau, metric, spacing, periodic, closed)
    fshape = _fft_shape(shape, kernel, periodic)
    k = np.zeros(fshape, np.float64)
    idx = tuple((-kernel.offsets[:, j]) % fshape[j] for j in range(len(fshape)))
    k[idx] = 1.0
    spec = sfft.rfftn(k, workers=1)
    if single:
        spec = spec.astype(np.complex64)
    spec.setflags(write=False)
    return spec


def fft_sum(x: np.ndarray, shape, tau, metric, spacing, periodic, closed, first_axis: int = 0,
            single: bool = False) -> np.ndarray:
    """S by FFT correlation with the cached kernel spectrum (float32 throughout if ``single``)."""
    kernel = neighbourhood_kernel(shape, tau, metric, spacing, periodic, closed)
    fshape = _fft_shape(shape, kernel, periodic)
    axes = tuple(range(first_axis, x.ndim))
    spec = _spectrum(shape, tau, metric, spacing, periodic, closed, single)
    dtype = np.float32 if single else np.float64
    f = sfft.rfftn(x.astype(dtype, copy=False), s=fshape, axes=axes, workers=1)
    f *= spec
    out = sfft.irfftn(f, s=fshape, axes=axes, workers=1)
    out = out[(slice(None),) * first_axis + tuple(slice(0, n) for n in shape)]
    return out if single else np.ascontiguousarray(out)


def fft_error_bound(x: np.ndarray, total: float, kernel: Kernel, fshape: tuple[int, ...],
                    single: bool) -> float:
    """A bound on max_a |S_fft(a) − S(a)|, for choosing which sums to re-evaluate exactly.

    FFT convolution errs by ‖e‖₂ ≲ c·ε·log₂(N)·‖x‖₂·‖k‖₂ with c of order 1 (c = 8 here; the
    max-norm is at most the 2-norm, ‖k‖₂ = √K for a 0/1 kernel); in single precision the
    rounding of x to float32 adds at most ε·Σx.
    """
    eps = float(np.finfo(np.float32 if single else np.float64).eps)
    v = x.reshape(-1)
    norm = float(np.sqrt(max(float(np.dot(v, v)), 0.0)))
    n = float(np.prod(fshape))
    return 8.0 * eps * np.log2(max(n, 2.0)) * norm * np.sqrt(kernel.size) + eps * total


# --------------------------------------------------------------------------- choosing
def _window_passes(w: int) -> int:
    return 1 + max(w.bit_length() - 1, 0) + bin(w).count("1")


def _fft_passes(fshape: tuple[int, ...], summed: tuple[int, ...]) -> float:
    """An rfftn + irfftn pair, in passes over the unpadded grid (fitted, see module docstring)."""
    padded = float(np.prod(fshape))
    return 1.6 * padded / float(np.prod(summed)) * np.log2(max(padded, 2.0)) + 4.0


def choose_method(kernel: Kernel, summed: tuple[int, ...], periodic: Sequence[bool]) -> str:
    """The method ``auto`` uses for this kernel and grid."""
    if kernel.is_box:
        return "box"
    fft = _fft_passes(_fft_shape(summed, kernel, periodic), summed)
    options = {"fft": fft, "direct": float(kernel.size)}
    if kernel.rows is not None:
        runs = {(lo, hi) for _, lo, hi in kernel.rows}
        options["rows"] = len(kernel.rows) + sum(_window_passes(hi - lo + 1) for lo, hi in runs)
    return min(options, key=options.get)


def prepare(
    probs: Any,
    tau: float,
    metric: Metric,
    spacing: float | Sequence[float] | None,
    periodic: bool | Sequence[bool] | None,
    closed: bool,
    channel_axis: bool,
    build_kernel: bool = False,
    grid: Grid | None = None,
    one_cell: bool = True,
):
    """Checked (array, layout, total, kernel, settings, covered) shared by the sums and selectors.

    The geometry is ``grid`` or ``spacing`` / ``periodic`` (:func:`.validation.resolve_grid`);
    τ stays in its units: the kernel compares offsets |o_k|·s_k with τ. τ must be a finite
    real number > 0 (:func:`uanb._validate.check_length`: "5", True and NaN raise ValueError).

    ``covered`` is :meth:`uanb.geometry.Grid.covered_axes` (the summed axes τ spans entirely,
    with a :class:`~uanb.geometry.NeighbourhoodCoversGridWarning`), or None; when it is not
    None the kernel is not built (it would hold every offset of the grid) unless
    ``build_kernel``, and ``kernel`` is None. ``one_cell=False`` (the selectors) refuses a τ whose
    neighbourhood is the cell alone (:func:`uanb.geometry.check_not_one_cell`).
    """
    p, layout, total = check_probs(probs, channel_axis=channel_axis)
    tau = check_length(tau, "tau", length_unit(grid, spacing))
    check_metric(metric)
    closed = check_bool(closed, "closed")
    grid = resolve_grid(layout.summed, grid, spacing, periodic)
    check_reach(tau, grid.spacing)
    if not one_cell:
        check_not_one_cell(grid, tau, closed)
    covered = warn_if_covering(grid, tau, metric, closed, stacklevel=4)
    settings = (layout.summed, tau, metric, grid.spacing, grid.periodic, closed)
    kernel = neighbourhood_kernel(*settings) if covered is None or build_kernel else None
    return p, layout, total, kernel, settings, covered


def covered_marginal(p: np.ndarray, layout: Layout, axes: tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    """(Σ p̃ over the grid ``axes`` with dimensions kept, float64; those axes in the array).

    When τ spans the whole grid along ``axes``, every neighbourhood is {a' : a'_k = a_k off
    ``axes``}, so S(a) is this marginal at a's other coordinates (one pass instead of one per
    neighbour offset).
    """
    full = tuple(layout.offset + k for k in axes)
    return np.sum(p, axis=full, keepdims=True, dtype=np.float64), full


def covered_sum(p: np.ndarray, layout: Layout, axes: tuple[int, ...]) -> np.ndarray:
    """S when τ spans the whole grid along the summed ``axes``: :func:`covered_marginal`, broadcast."""
    marginal, _ = covered_marginal(p, layout, axes)
    return np.ascontiguousarray(np.broadcast_to(marginal, p.shape))


def sums_with(p: np.ndarray, layout: Layout, kernel: Kernel, settings, method: str) -> np.ndarray:
    """S over the whole array by ``method`` (already checked input)."""
    periodic = settings[4]
    if method == "auto":
        method = choose_method(kernel, layout.summed, periodic)
    first = layout.offset
    if method == "box":
        if not kernel.is_box:
            raise ValueError("method 'box' needs a box neighbourhood (metric 'linf', or a 1-D grid)")
        return box_sum(p, kernel, periodic, first)
    if method == "rows":
        return rows_sum(p, kernel, periodic, first)
    if method == "direct":
        return direct_sum(p, kernel, periodic, first)
    if method == "fft":
        return fft_sum(p, *settings, first_axis=first)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def neighbourhood_sum(
    probs: Any,
    tau: float,
    metric: Metric = "l2",
    spacing: float | Sequence[float] | None = None,
    periodic: bool | Sequence[bool] | None = None,
    closed: bool = False,
    *,
    channel_axis: bool = False,
    method: SumMethod = "auto",
    grid: Grid | None = None,
) -> np.ndarray:
    """S(a) = Σ_{a'} p̃(a') · 1(d(a, a') < τ) for every action a, as float64 of the input's shape.

    ``probs``: numpy array or torch tensor over 1, 2 or 3 summed axes; with
    ``channel_axis=True`` the first axis is a channel (rotations, views) summed separately.
    ``tau`` and ``spacing`` (scalar or one per summed axis; default 1) share a unit (cells,
    metres, pixels, degrees); ``periodic`` (bool or per summed axis; default False) wraps an
    axis; ``grid``, a head's :class:`~uanb.geometry.Grid` over the summed axes, gives both
    instead (not together with them: TypeError), τ then in its units; ``closed=True``
    uses d ≤ τ (the paper's wording) instead of Algorithm 1's d < τ. Borders sum only over
    actions that exist (zero padding). ``method`` forces one of the exact algorithms of this
    module; all give the same S up to float64 round-off. A τ that spans the whole grid along
    the axes it reaches warns (:class:`~uanb.geometry.NeighbourhoodCoversGridWarning`; often a
    τ in metres on a pixel grid or the reverse), and ``auto`` then sums the marginal directly;
    a τ / spacing that overflows float64 raises ValueError.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    p, layout, _, kernel, settings, covered = prepare(probs, tau, metric, spacing, periodic, closed,
                                                      channel_axis, build_kernel=method != "auto", grid=grid)
    if covered is not None and method == "auto":
        return covered_sum(p, layout, covered)
    return sums_with(p, layout, kernel, settings, method)
