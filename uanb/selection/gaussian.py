"""RVT's variant of UA selection: blur each heatmap with a Gaussian, then take the argmax.

The blur is separable over the summed axes (each 2-D view, or a 1-D rotation axis):

    B(a) = Σ_{o ∈ [−r, r]^d} Π_k w_k(o_k) · p̃(a + o),   w_k(j) = exp(−j² / 2σ_k²) / Σ_{|i|≤r_k} exp(−i² / 2σ_k²)

with a kernel truncated at half-width r_k (default ⌈3σ_k⌉) and normalised to sum 1. Outside
a non-periodic axis the grid counts as 0 (zero padding, as RVT did); a periodic axis wraps
(the right choice for angles, which RVT's zero padding was not). σ must be a finite real
number > 0 ("3", True, NaN: ValueError), in the units of ``spacing`` (default 1: cells) or of
a head's :class:`~uanb.geometry.Grid` (``grid=``); it is converted once to cells per axis,
σ_k = σ / s_k (:meth:`~uanb.geometry.Grid.cells`: σ = 1 cm on 3.125 mm pixels is 3.2 cells),
while ``radius`` r_k is always a count of cells. With the default radius the kernel may
reach no more cells each side than the grid holds, ⌈3σ_k⌉ ≤ N (N the cells of the summed
axes): a larger σ (1e300, or metres read as cells) is refused with a ValueError giving the
largest σ accepted, instead of a kernel numpy cannot allocate; with ``radius`` given the
kernel's size is the radius and any finite σ > 0 is accepted (a huge σ is a box). As σ → 0
the kernel tends to the unit impulse, and a σ so small that every w(j ≠ 0) underflows *is*
the impulse: the blur leaves p̃ unchanged, and :func:`gaussian_select` refuses it (a one-cell
kernel would return the greedy action). RVT's setting, a 3×3 kernel with σ = 3 (nearly a
box), is ``sigma=3, radius=1``. A Gaussian blur is a weighted version of Algorithm 1's
neighbourhood sum; with a box kernel it is S / |box|.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.ndimage import correlate1d

from .._validate import check_length, check_lengths, length_unit
from ..geometry import Grid
from .validation import check_probs, index_tuple, resolve_grid


def gaussian_weights(sigma: float, radius: int) -> np.ndarray:
    """The normalised 1-D kernel w(j) ∝ exp(−(j/σ)²/2), j = −radius … radius (σ, radius in cells).

    Written with j/σ (not j²/σ²) so that a tiny σ gives the unit impulse instead of 0/0.
    σ must be a finite real number > 0 (ValueError otherwise).
    """
    sigma = check_length(sigma, "sigma", "cells")
    if isinstance(radius, (bool, np.bool_)) or int(radius) != radius or radius < 0:
        raise ValueError(f"radius must be a non-negative integer number of cells, got {radius!r}")
    j = np.arange(-int(radius), int(radius) + 1, dtype=np.float64)
    with np.errstate(over="ignore"):
        w = np.exp(-0.5 * (j / sigma) ** 2)
    return w / w.sum()


def _per_axis(value: Any, nd: int, name: str) -> tuple:
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != nd:
            raise ValueError(f"{name} has {len(value)} entries for {nd} summed axes")
        return tuple(value)
    return (value,) * nd


def _check_default_reach(sigma: float | tuple[float, ...], sigmas: tuple[float, ...], grid: Grid,
                         unit: str) -> None:
    """Refuse a σ whose default kernel, ⌈3σ_k⌉ cells each side, reaches past the grid's N cells.

    That is the kernel the grid allows: one reaching more cells than the grid holds (σ = 1e300,
    or a σ in metres read as cells) is pointless and, far enough, more than numpy can allocate.
    """
    cells = grid.size
    for k, s in enumerate(sigmas):
        if 3.0 * s > cells:
            given = sigma[k] if isinstance(sigma, tuple) else sigma
            raise ValueError(
                f"sigma = {given!r} in {unit} is {s:.4g} cells on axis {k}: the default kernel would reach "
                f"3σ = {3.0 * s:.4g} cells each side, more than the {cells} cells of the grid "
                f"(shape {grid.shape}). Accepted: a finite sigma > 0 of at most {cells / 3.0:.6g} cells, "
                f"{cells / 3.0 * grid.spacing[k]:.6g} in {unit}, on axis {k}; or pass radius= (cells) to "
                f"set the kernel's half-width yourself")


def gaussian_blur(
    probs: Any,
    sigma: float | Sequence[float],
    radius: int | Sequence[int] | None = None,
    periodic: bool | Sequence[bool] | None = None,
    *,
    channel_axis: bool = False,
    spacing: float | Sequence[float] | None = None,
    grid: Grid | None = None,
    allow_one_cell: bool = True,
) -> np.ndarray:
    """The blurred heatmap B (float64, same shape), per channel when ``channel_axis=True``.

    ``sigma`` (scalar or one per summed axis) is in the units of ``spacing`` (default 1:
    cells) or of ``grid``, the head's Grid over the summed axes, which also gives the periodic
    axes (not together with ``spacing`` / ``periodic``: TypeError). ``radius`` is in cells,
    scalar or per summed axis (default ⌈3σ_k⌉ in cells, at most the grid's number of cells:
    a larger σ raises ValueError); ``radius=0`` leaves an axis unblurred.
    ``allow_one_cell=False`` (:func:`gaussian_select`) refuses a kernel that is the unit impulse on
    every axis (radius 0, or every w(j ≠ 0) underflowing): the blur would leave p̃ unchanged.
    """
    p, layout, _ = check_probs(probs, channel_axis=channel_axis)
    nd = len(layout.summed)
    unit = length_unit(grid, spacing)
    sigma = check_lengths(sigma, "sigma", unit)
    geometry = resolve_grid(layout.summed, grid, spacing, periodic)
    sigmas = geometry.cells(sigma, "sigma")
    if radius is None:
        _check_default_reach(sigma, sigmas, geometry, unit)
        radii = tuple(int(np.ceil(3.0 * s)) for s in sigmas)
    else:
        radii = _per_axis(radius, nd, "radius")
        if any(int(r) != r or r < 0 for r in radii):
            raise ValueError(f"radius must be a non-negative integer (per axis), got {radius!r}")
        radii = tuple(int(r) for r in radii)
    reaching = [r > 0 and n > 1 and gaussian_weights(s, r)[r + 1] > 0
                for s, r, n in zip(sigmas, radii, geometry.shape)]  # an axis of one cell reaches nothing
    if not allow_one_cell and geometry.size > 1 and not any(reaching):
        raise ValueError(
            f"sigma = {sigma!r} with radius {radii} (cells) makes a one-cell kernel: every weight off the centre "
            f"is 0 on every axis (grid step {min(geometry.spacing):g} {geometry.units[0]}), so the blur leaves the "
            f"probabilities unchanged and the selection would be the argmax (greedy). Accepted: a radius >= 1 and "
            f"a sigma of at least about a tenth of a cell")
    out = p.astype(np.float64, copy=True)
    for k, (s, r, wrap) in enumerate(zip(sigmas, radii, geometry.periodic)):
        if r == 0:
            continue
        out = correlate1d(out, gaussian_weights(s, r), axis=layout.offset + k,
                          mode="grid-wrap" if wrap else "constant", cval=0.0)
    return out


def gaussian_select(
    probs: Any,
    sigma: float | Sequence[float],
    radius: int | Sequence[int] | None = None,
    periodic: bool | Sequence[bool] | None = None,
    *,
    channel_axis: bool = False,
    spacing: float | Sequence[float] | None = None,
    grid: Grid | None = None,
    allow_one_cell: bool = False,
) -> tuple[int, ...]:
    """argmax of :func:`gaussian_blur` as an index tuple (ties: lowest flat index).

    σ in the units of ``spacing`` (default 1: cells) or of the head's ``grid``; ``radius`` in
    cells. With ``channel_axis=True`` the argmax runs over all channels (channel index first).
    For heads selected independently (RVT's three Euler angles) call once per head. A one-cell
    kernel (:func:`gaussian_blur`) raises ValueError unless ``allow_one_cell=True``.
    """
    blurred = gaussian_blur(probs, sigma, radius, periodic, channel_axis=channel_axis,
                            spacing=spacing, grid=grid, allow_one_cell=allow_one_cell)
    return index_tuple(int(np.argmax(blurred)), blurred.shape)
