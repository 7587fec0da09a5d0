"""Input checks shared by every selector: probabilities, τ, σ and per-axis geometry.

A selector's input is a grid of probabilities p̃(a) ≥ 0 over 1, 2 or 3 *summed* axes, with an
optional leading *channel* axis (``channel_axis=True``) that is never summed over: 36 place
rotations × H × W, or 5 virtual views × 220 × 220. Spacing and periodicity describe the summed
axes only; a head's :class:`~uanb.geometry.Grid` may be given instead (:func:`resolve_grid`).
Every check raises ``ValueError`` naming the problem (``TypeError`` for a flag that is not a
bool, or for a grid given together with spacing or periodic).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._arrays import as_float_array
from .._validate import check_bool
from ..geometry import Grid, check_positive  # noqa: F401  (re-exported for the selectors)

MAX_SUMMED_AXES = 3


@dataclass(frozen=True)
class Layout:
    """Where the summed axes are: ``shape`` of the whole array, ``summed`` the summed sizes."""

    shape: tuple[int, ...]
    channel_axis: bool

    @property
    def summed(self) -> tuple[int, ...]:
        return self.shape[1:] if self.channel_axis else self.shape

    @property
    def offset(self) -> int:
        """Index of the first summed axis in the full array."""
        return 1 if self.channel_axis else 0


def check_probs(
    probs: Any,
    *,
    channel_axis: bool = False,
    max_summed: int | None = MAX_SUMMED_AXES,
    name: str = "probs",
) -> tuple[np.ndarray, Layout, float]:
    """(array, layout, total mass Σ p̃) after checking values and rank.

    Rejects: a ``channel_axis`` that is not a bool (TypeError), non-real dtypes, 0-D input,
    more than ``max_summed`` summed axes, NaN, ±inf, negative values and an all-zero grid.
    Costs two passes (a float64 sum and a minimum).
    """
    channel_axis = check_bool(channel_axis, "channel_axis")
    p = as_float_array(probs, name)
    if p.dtype.kind in "iub":
        p = p.astype(np.float64)
    need = 2 if channel_axis else 1
    summed = p.ndim - (1 if channel_axis else 0)
    if p.ndim < need:
        what = "a channel axis and at least one summed axis" if channel_axis else "at least one axis"
        raise ValueError(f"{name} must have {what}, got shape {p.shape}")
    if max_summed is not None and summed > max_summed:
        raise ValueError(
            f"{name} has {summed} summed axes (shape {p.shape}, channel_axis={channel_axis}); "
            f"supported: 1 to {max_summed}"
        )
    if p.size == 0:
        raise ValueError(f"{name} is empty (shape {p.shape})")
    total = float(np.sum(p, dtype=np.float64))
    if not np.isfinite(total):
        if np.isnan(p).any():
            raise ValueError(f"{name} contains NaN")
        if np.isinf(p).any():
            raise ValueError(f"{name} contains infinite values")
        raise ValueError(f"{name} sums to a non-finite total (values too large)")
    low = float(p.min())
    if low < 0:
        raise ValueError(f"{name} contains negative values (min {low:g}); probabilities must be ≥ 0")
    if total <= 0:
        raise ValueError(f"{name} has zero total mass (all entries are 0)")
    return p, Layout(tuple(int(n) for n in p.shape), bool(channel_axis)), total


def resolve_grid(
    summed_shape: tuple[int, ...],
    grid: Grid | None,
    spacing: float | Sequence[float] | None,
    periodic: bool | Sequence[bool] | None,
) -> Grid:
    """The :class:`~uanb.geometry.Grid` of the summed axes that τ and σ are measured on.

    Either ``grid`` (a head's Grid, whose shape must be the summed shape) or ``spacing`` /
    ``periodic`` (defaults 1 and False: τ and σ in cells), not both: TypeError then.
    """
    if grid is None:
        return Grid.of(summed_shape, spacing=1.0 if spacing is None else spacing,
                       periodic=False if periodic is None else periodic)
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be a uanb.geometry.Grid, got {type(grid).__name__}")
    given = [n for n, v in (("spacing", spacing), ("periodic", periodic)) if v is not None]
    if given:
        raise TypeError(f"give grid= or {' and '.join(given)}=, not both: the grid already holds its "
                        f"spacing {grid.spacing} and periodic axes {grid.periodic}")
    if grid.shape != tuple(summed_shape):
        raise ValueError(f"grid shape {grid.shape} does not match the summed axes of probs, {tuple(summed_shape)}")
    return grid


def index_tuple(flat: int, shape: tuple[int, ...]) -> tuple[int, ...]:
    """A flat C-order index as a tuple of Python ints."""
    return tuple(int(i) for i in np.unravel_index(int(flat), shape))
