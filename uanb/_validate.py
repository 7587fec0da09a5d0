"""Type checks shared by the whole kit: real booleans, int seeds, real lengths τ and σ.

Python's ``bool("False")`` is True and ``int(11000.9)`` is 11000, so coercing an argument
silently turns a typo into a different experiment. These helpers refuse instead, with a
``TypeError`` (wrong type) or ``ValueError`` (right type, impossible value) that names the
argument, the value and what was expected; a radius τ or width σ (:func:`check_length`) is
refused with ``ValueError`` either way, as the selectors always have. numpy only; nothing
here imports torch.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np


def check_bool(value: Any, name: str) -> bool:
    """``value`` as a Python bool; only ``True``/``False`` (or numpy bools) are accepted.

    Strings ("False", "no"), numbers (0, 1) and None raise TypeError: their truth value is
    rarely what the caller meant.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")


def check_bools(value: Any, ndim: int, name: str) -> tuple[bool, ...]:
    """A per-axis flag: one bool for every axis, or a sequence of ``ndim`` bools."""
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != ndim:
            raise ValueError(f"{name} has {len(value)} entries for a grid with {ndim} axes")
        return tuple(check_bool(v, f"{name}[{k}]") for k, v in enumerate(value))
    return (check_bool(value, name),) * ndim


def check_seed(seed: Any, name: str = "seed") -> int:
    """An episode seed as a Python int; floats, strings and bools raise TypeError.

    ``True`` is an int to Python (seed 1, a training episode) and ``11000.9`` truncates to
    11000; both are refused rather than run as a different episode. numpy integers are fine.
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} must be an integer episode seed, got {seed!r} "
                        f"({type(seed).__name__}); see uanb.sim.splits.seeds")
    return int(seed)


def check_seeds(seeds: Sequence[Any], name: str = "seeds") -> list[int]:
    """Every seed of ``seeds`` checked by :func:`check_seed` (the message names its position)."""
    return [check_seed(s, f"{name}[{i}]") for i, s in enumerate(seeds)]


def check_length(value: Any, name: str, unit: str = "cells") -> float:
    """A radius or width (τ, σ) as a float: a finite real number > 0, measured in ``unit``.

    ``float("5")`` is 5.0 and ``True`` is 1, so coercing would run a typo as another radius:
    bool, str, None, complex and every other non-real value raise ValueError, as do NaN, ±inf,
    0 and negative numbers; the message names ``name``, the value and what is accepted.
    Python and numpy real scalars are accepted, and so are 0-d real arrays or tensors
    (duck-typed: ``ndim == 0`` and ``item()``), whose bool items are refused too.
    """
    accepted = f"{name} must be a finite real number > 0 in {unit}"
    item = value
    if getattr(value, "ndim", None) == 0 and hasattr(value, "item") and not isinstance(value, numbers.Real):
        item = value.item()
    if isinstance(item, (bool, np.bool_, str, bytes)) or not isinstance(item, numbers.Real):
        raise ValueError(f"{accepted}, got {value!r} ({type(value).__name__})")
    try:
        v = float(item)
    except OverflowError:  # an int beyond float64
        v = math.inf
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{accepted}, got {value!r}")
    return v


def check_lengths(value: Any, name: str, unit: str = "cells") -> float | tuple[float, ...]:
    """:func:`check_length` of a scalar, or of every entry of a per-axis list, tuple or 1-D array.

    The message names the entry (``sigma[1]``); whether there is one entry per axis is left to
    the caller (:meth:`uanb.geometry.Grid.cells` checks it).
    """
    if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim == 1):
        return tuple(check_length(v, f"{name}[{k}]", unit) for k, v in enumerate(value))
    return check_length(value, name, unit)


def length_unit(grid: Any = None, spacing: Any = None) -> str:
    """The unit a τ or σ is read in, for messages: the grid's units, spacing's, or cells.

    ``grid`` is duck-typed (its ``units`` and ``spacing``) so that this module needs no geometry.
    """
    if grid is not None and hasattr(grid, "units"):
        units = ", ".join(dict.fromkeys(str(u) for u in grid.units))
        return f"the grid's units ({units}; spacing {tuple(getattr(grid, 'spacing', ()))})"
    if spacing is not None:
        return f"the units of spacing ({spacing!r})"
    return "cells (no spacing or grid given)"
