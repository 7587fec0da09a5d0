"""What the three adapters share: the (logits, grid) pair they return, and the checks that
refuse a tensor whose layout, dtype or kind (logits or probabilities) is not the one declared."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from .._arrays import to_numpy
from ..geometry import Grid
from ..selection.multiview import MultiViewGrid

#: the smallest probability a map converted to logits keeps (log 0 would be −inf, which the
#: decoder refuses); softmax(log max(p, PROBABILITY_FLOOR)) is p wherever p is above it
PROBABILITY_FLOOR = float(np.finfo(np.float32).tiny)
#: how far a map said to be probabilities may sum from 1 (float32 softmax outputs of 10⁶ cells)
SUM_TOLERANCE = 1e-3


class HeadMap(NamedTuple):
    """One head of one sample: its logits (the grid's shape, float32 or float64) and its action
    space, as :class:`~uanb.calibration.PolicyCalibration`, the selectors, the decoder and the
    conformal sets take them."""

    logits: np.ndarray
    grid: Grid | MultiViewGrid


def layout_error(name: str, expected: str, got: Any) -> ValueError:
    return ValueError(f"{name}: expected {expected}, got shape {tuple(np.shape(got))}")


def real_array(x: Any, name: str, expected: str) -> np.ndarray:
    """``x`` (numpy array or torch tensor, any device) as a floating numpy array; ValueError
    naming ``expected`` for a dtype that is not floating point, TypeError-free."""
    arr = to_numpy(x, name)
    if arr.dtype.kind != "f":
        raise ValueError(f"{name}: expected floating-point {expected}, got dtype {arr.dtype}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} holds NaN or infinite values")
    return arr


def check_shape(arr: np.ndarray, shape: Sequence[int | None], name: str, expected: str) -> None:
    """ValueError naming ``expected`` unless ``arr.shape`` matches ``shape`` (None: any size)."""
    if arr.ndim != len(shape) or any(s is not None and n != s for n, s in zip(arr.shape, shape)):
        raise layout_error(name, expected, arr)


def as_logits(values: np.ndarray, probabilities: bool, name: str, event_axes: tuple[int, ...]) -> np.ndarray:
    """Logits of one map: ``values`` unchanged when they are logits, log max(p, floor) when they
    are probabilities (softmax of the result is p). Refuses a map that is not what
    ``probabilities`` says: probabilities must be ≥ 0 and sum to 1 over ``event_axes`` (within
    :data:`SUM_TOLERANCE`); logits that look like probabilities (all ≥ 0, each event summing to
    1) are refused too, since a softmax of probabilities is nearly flat."""
    sums = values.sum(axis=event_axes, dtype=np.float64)
    looks_like_probabilities = bool((values >= 0).all() and np.all(np.abs(sums - 1.0) <= SUM_TOLERANCE))
    if probabilities:
        if not looks_like_probabilities:
            raise ValueError(f"{name} was declared probabilities (probabilities=True) but its values are not a "
                             f"distribution: min {float(values.min()):.3g}, sums {np.round(sums, 4).ravel()[:5]} "
                             "(expected ≥ 0, summing to 1); pass probabilities=False for logits")
        wide = values.astype(np.float32) if values.dtype.itemsize < 4 else values  # float16 has no 1e-38
        return np.log(np.maximum(wide, PROBABILITY_FLOOR))
    if looks_like_probabilities:
        raise ValueError(f"{name} was declared logits (probabilities=False) but every value is ≥ 0 and each map "
                         "sums to 1: these are probabilities (e.g. a model called with softmax=True); pass "
                         "probabilities=True")
    return values


def check_bounds(bounds: Any, name: str = "bounds", flat: bool = True) -> np.ndarray:
    """(3, 2) float64 [[x_min, x_max], [y_min, y_max], [z_min, z_max]] in metres from either
    that shape or (``flat``) PerAct's / RVT's flat ``[x_min, y_min, z_min, x_max, y_max, z_max]``."""
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape == (6,) and not flat:
        raise ValueError(f"{name} must be [[x_min, x_max], [y_min, y_max], [z_min, z_max]] in metres (CLIPort's "
                         f"layout), got a flat {b.tolist()}")
    if b.shape == (6,):
        b = np.stack([b[:3], b[3:]], axis=1)
    if b.shape != (3, 2) or not np.isfinite(b).all() or not np.all(b[:, 1] > b[:, 0]):
        raise ValueError(f"{name} must be [x_min, y_min, z_min, x_max, y_max, z_max] or [[x_min, x_max], "
                         f"[y_min, y_max], [z_min, z_max]] in metres with max > min, got {bounds!r}")
    return b


def rotation_bins(resolution_deg: float) -> int:
    """Bins of one Euler axis: 360 / resolution (PerAct's and RVT's 5° → 72); ValueError when
    360 is not a whole number of bins."""
    res = float(resolution_deg)
    bins = round(360.0 / res) if res > 0 and np.isfinite(res) else 0
    if bins < 1 or abs(bins * res - 360.0) > 1e-9:
        raise ValueError(f"rotation_resolution must divide 360 degrees, got {resolution_deg!r}")
    return int(bins)


def rotation_grid(bins: int) -> Grid:
    """One Euler axis: ``bins`` periodic bins, spacing 360 / bins degrees."""
    return Grid(shape=(bins,), spacing=(360.0 / bins,), units=("deg",), periodic=(True,))


#: gripper open/closed and collision states: two cells, no geometry
TWO_STATES = Grid(shape=(2,), units=("state",))


def batch_of(arr: np.ndarray, name: str, expected: str) -> int:
    if arr.ndim == 0 or arr.shape[0] < 1:
        raise layout_error(name, expected, arr)
    return int(arr.shape[0])


def check_cell(cell: Any, n: int, name: str) -> int:
    """The one entry of a chosen cell of an n-cell head; ValueError for another length or range."""
    c = np.atleast_1d(np.asarray(cell))
    if c.shape != (1,) or c.dtype.kind not in "iu" or not 0 <= int(c[0]) < n:
        raise ValueError(f"{name}: a cell is one integer in [0, {n}), got {cell!r}")
    return int(c[0])
