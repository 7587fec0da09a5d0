"""Grid geometry of a discrete action head: shape, spacing, units, periodic axes, distances.

A head's logits live on a regular grid 𝒜 of shape (n_1, …, n_d). The distance between two
actions a, a' is computed from per-axis offsets δ_k = s_k · |a_k − a'_k| (s_k the spacing in
the axis' unit: metres, pixels, degrees), wrapped on periodic axes to
s_k · min(|a_k − a'_k|, n_k − |a_k − a'_k|), and combined by the chosen metric:

    l2: sqrt(Σ δ_k²),   linf: max_k δ_k,   l1: Σ δ_k.

Selection, neighbourhood calibration and plotting all read geometry from here.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ._validate import check_bool, check_bools

Metric = Literal["l2", "linf", "l1"]

BOUNDARY_RTOL = 1e-9
"""Distances within this relative tolerance of τ count as equal to τ (3 · 0.1 m is 0.3 m)."""
METRICS: tuple[str, ...] = ("l2", "linf", "l1")


class NeighbourhoodCoversGridWarning(UserWarning):
    """τ spans the whole grid along the axes it reaches: often τ in the wrong unit (m vs px)."""


def _per_axis(value: float | bool | Sequence, ndim: int, name: str) -> tuple:
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != ndim:
            raise ValueError(f"{name} has {len(value)} entries for a grid with {ndim} axes")
        return tuple(value)
    return (value,) * ndim


def check_positive(value: object, name: str) -> float:
    """A positive finite float, or ValueError naming ``name``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class Grid:
    """A regular action grid: ``Grid(shape=(36, 320, 160), spacing=(10.0, 1, 1), periodic=(True, False, False))``.

    ``periodic`` holds real bools (numpy bools too); a string such as "no" raises TypeError.
    """

    shape: tuple[int, ...]
    spacing: tuple[float, ...] = ()
    units: tuple[str, ...] = ()
    periodic: tuple[bool, ...] = ()

    def __post_init__(self) -> None:
        shape = tuple(int(n) for n in self.shape)
        if not shape or min(shape) < 1:
            raise ValueError(f"grid shape must be non-empty with positive sizes, got {self.shape}")
        nd = len(shape)
        spacing = tuple(float(s) for s in _per_axis(self.spacing or 1.0, nd, "spacing"))
        if not all(np.isfinite(s) and s > 0 for s in spacing):
            raise ValueError(f"spacing must be positive and finite, got {spacing}")
        units = tuple(str(u) for u in _per_axis(self.units or "cell", nd, "units"))
        given = self.periodic
        periodic = check_bools(False if isinstance(given, tuple) and not given else given, nd, "periodic")
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "spacing", spacing)
        object.__setattr__(self, "units", units)
        object.__setattr__(self, "periodic", periodic)

    @classmethod
    def of(
        cls,
        shape: Sequence[int],
        spacing: float | Sequence[float] = 1.0,
        periodic: bool | Sequence[bool] = False,
        units: str | Sequence[str] = "cell",
    ) -> "Grid":
        """A grid from scalar-or-per-axis settings."""
        nd = len(shape)
        return cls(
            tuple(shape),
            _per_axis(spacing, nd, "spacing"),
            _per_axis(units, nd, "units"),
            _per_axis(periodic, nd, "periodic"),
        )

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def unravel(self, flat_index: int | np.ndarray) -> tuple:
        """Grid index tuple(s) of flat index(es), C order."""
        return np.unravel_index(flat_index, self.shape)

    def axis_offsets(self, index: Sequence[int]) -> list[np.ndarray]:
        """Per-axis physical offsets |a_k − index_k| · s_k (wrapped on periodic axes)."""
        if len(index) != self.ndim:
            raise ValueError(f"index {tuple(index)} has {len(index)} entries, grid has {self.ndim} axes")
        out = []
        for k, (n, s, p, c) in enumerate(zip(self.shape, self.spacing, self.periodic, index)):
            if not 0 <= int(c) < n:
                raise ValueError(f"index {tuple(index)} is outside the grid {self.shape} on axis {k}")
            d = np.abs(np.arange(n) - int(c))
            if p:
                d = np.minimum(d, n - d)
            out.append(d * s)
        return out

    def distance_from(self, index: Sequence[int], metric: Metric = "l2") -> np.ndarray:
        """d(a, index) for every action a of the grid, as an array of the grid's shape."""
        return combine_offsets(self.axis_offsets(index), metric)

    def window(self, index: Sequence[int], tau: float, metric: Metric = "l2", closed: bool = False
               ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """The actions within τ of ``index`` without building the whole grid of distances.

        Returns (per-axis index arrays of the bounding box, boolean mask over that box): the
        box keeps, on each axis, the cells whose own offset passes ``within`` (a necessary
        condition under every metric), and the mask applies the full test there — the same
        set as ``within(distance_from(index, metric), tau, closed)``.
        """
        offsets = self.axis_offsets(index)
        keep = [np.flatnonzero(within(o, tau, closed)) for o in offsets]
        mask = within(combine_offsets([o[k] for o, k in zip(offsets, keep)], metric), tau, closed)
        return tuple(keep), np.asarray(mask, dtype=bool)

    def distance(self, a: Sequence[int], b: Sequence[int], metric: Metric = "l2") -> float:
        """d(a, b) between two grid indices."""
        offs = [o[int(bk)] for o, bk in zip(self.axis_offsets(a), b)]
        return float(combine_offsets([np.asarray(o) for o in offs], metric))

    def cells(self, length: float | Sequence[float], name: str = "tau") -> tuple[float, ...]:
        """A length in the grid's units (τ, σ: metres, pixels, degrees) in cells, per axis: ℓ_k / s_k.

        ``length`` is a scalar or one value per axis. ValueError, naming ``name``, unless every
        ℓ_k is positive and finite and ℓ_k / s_k neither overflows (:func:`check_reach`) nor
        underflows to 0 cells. With unit spacing the result is ``length`` itself, bit for bit.
        """
        lengths = tuple(check_positive(v, name) for v in _per_axis(length, self.ndim, name))
        out = tuple(_axis_cells(v, s, k, name) for k, (v, s) in enumerate(zip(lengths, self.spacing)))
        for k, (v, s, c) in enumerate(zip(lengths, self.spacing, out)):
            if c == 0.0:
                raise ValueError(
                    f"{name} = {v!r} with spacing {s!r} on axis {k} is 0 cells: {name} / spacing "
                    f"underflows; give {name} and spacing in the same unit (metres, pixels, degrees)")
        return out

    def axis_extents(self) -> tuple[float, ...]:
        """Per axis, the longest offset between two cells: (n − 1)·s, or ⌊n/2⌋·s if periodic."""
        return tuple((n // 2 if p else n - 1) * s for n, s, p in zip(self.shape, self.spacing, self.periodic))

    def covered_axes(self, tau: float, metric: Metric = "l2", closed: bool = False) -> tuple[int, ...] | None:
        """The axes along which every τ-neighbourhood spans the whole grid, if that is all it reaches.

        An axis k is reached when a one-cell step s_k along it is within τ. If the farthest
        pair of cells over the reached axes R (other axes at offset 0) is within τ too, the
        neighbourhood of a is {a' : a'_k = a_k for k ∉ R}: the neighbourhood sum is the
        marginal Σ over R, whatever the position along R. Returns R then, else None.
        """
        reached = tuple(k for k, (n, s) in enumerate(zip(self.shape, self.spacing))
                        if n > 1 and within(s, tau, closed))
        if not reached:
            return None
        ext = self.axis_extents()
        far = combine_offsets([np.asarray(ext[k]) for k in reached], metric)
        return reached if bool(within(far, tau, closed)) else None


def check_reach(tau: float, spacing: Sequence[float], name: str = "tau") -> None:
    """Refuse a radius whose length in cells, τ / s_k, overflows float64 on some axis."""
    for k, s in enumerate(spacing):
        _axis_cells(tau, s, k, name)


def _axis_cells(length: float, s: float, axis: int, name: str) -> float:
    """length / s, the length in cells along one axis; ValueError if that overflows float64."""
    cells = length / s
    if not math.isfinite(cells):
        raise ValueError(
            f"{name} = {length!r} with spacing {s!r} on axis {axis} is {cells} cells: {name} / spacing "
            f"overflows; give {name} and spacing in the same unit (metres, pixels, degrees)")
    return cells


def warn_if_covering(grid: Grid, tau: float, metric: Metric, closed: bool, name: str = "tau",
                     stacklevel: int = 3) -> tuple[int, ...] | None:
    """:meth:`Grid.covered_axes`, with a :class:`NeighbourhoodCoversGridWarning` when not None."""
    axes = grid.covered_axes(tau, metric, closed)
    if axes is not None:
        ext = grid.axis_extents()
        far = float(combine_offsets([np.asarray(ext[k]) for k in axes], metric))
        warnings.warn(
            f"{name} = {tau:g} spans the whole grid along axes {axes} (shape {grid.shape}, spacing "
            f"{grid.spacing}; the farthest cells there are {far:g} apart under {metric}): every "
            f"neighbourhood holds all of them, so its sum no longer depends on the position along "
            f"those axes. Is {name} in the units of spacing (e.g. metres on a metre grid, not "
            f"pixels)?", NeighbourhoodCoversGridWarning, stacklevel=stacklevel)
    return axes


def within(d: np.ndarray | float, tau: float, closed: bool) -> np.ndarray | bool:
    """The neighbourhood test 1(d < τ), or 1(d ≤ τ) with ``closed``, with a relative tolerance.

    Distances computed in floating point from physical units are compared with τ up to
    ``BOUNDARY_RTOL``: ``d < τ`` means d < τ(1 − 1e-9) and ``d ≤ τ`` means d ≤ τ(1 + 1e-9);
    on integer-spaced grids this is the exact comparison. ``closed`` must be a bool.
    """
    if check_bool(closed, "closed"):
        return d <= tau * (1.0 + BOUNDARY_RTOL)
    return d < tau * (1.0 - BOUNDARY_RTOL)


class OneCellNeighbourhoodError(ValueError):
    """A radius whose neighbourhood holds only the cell itself: UA selection would be greedy."""


def check_not_one_cell(grid: Grid, tau: float, closed: bool, name: str = "tau", closable: bool = True) -> None:
    """Refuse a radius τ whose neighbourhood {o : d(o) < τ} (d ≤ τ with ``closed``) is the cell
    alone: the nearest other cell is one grid step s = min_k s_k away along an axis of more than
    one cell (d = s under every metric), so the neighbourhood has another cell iff s is within τ
    (:func:`within`). A one-cell neighbourhood makes the sum the cell's own probability and the
    selection the argmax: greedy by construction, not UA (τ = 2 cm on PerAct's 2 cm voxels with
    d < τ). ValueError (:class:`OneCellNeighbourhoodError`) naming τ, the grid step and
    ``closed``; a grid of one cell is accepted (nothing else to reach). ``closable=False`` (Algorithm
    2, always the open ball) leaves ``closed=True`` out of the accepted values."""
    steps = [(s, k) for k, (n, s) in enumerate(zip(grid.shape, grid.spacing)) if n > 1]
    if not steps:
        return
    step, axis = min(steps)
    if within(step, tau, closed):
        return
    unit = grid.units[axis]
    rule = "d <= tau" if closed else "d < tau"
    other = "" if closed or not closable else f", or {name} = {step:g} with closed=True"
    raise OneCellNeighbourhoodError(
        f"{name} = {tau:g} {unit} makes a one-cell neighbourhood: the nearest other cell is one grid step, "
        f"{step:g} {unit} (axis {axis}), away and with closed={closed} a cell counts when {rule}, so the "
        f"selection would be the argmax (greedy). Accepted: {name} > {step:g} {unit}{other}")


def check_metric(metric: str) -> None:
    """Raise ValueError unless ``metric`` is one of l2, linf, l1."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")


def combine_offsets(offsets: Sequence[np.ndarray], metric: Metric) -> np.ndarray:
    """Broadcast per-axis offset vectors into the grid of distances under ``metric``."""
    check_metric(metric)
    nd = len(offsets)
    shaped = [np.reshape(o, (-1,) + (1,) * (nd - k - 1)) if o.ndim else o for k, o in enumerate(offsets)]
    if metric == "l2":
        total = sum(o.astype(np.float64) ** 2 for o in shaped)
        return np.sqrt(total)
    if metric == "l1":
        return sum(o.astype(np.float64) for o in shaped)
    out = shaped[0].astype(np.float64)
    for o in shaped[1:]:
        out = np.maximum(out, o)
    return out
