"""Type checks shared by the whole kit: flags that must be real booleans, seeds that must be ints.

Python's ``bool("False")`` is True and ``int(11000.9)`` is 11000, so coercing an argument
silently turns a typo into a different experiment. These helpers refuse instead, with a
``TypeError`` (wrong type) or ``ValueError`` (right type, impossible value) that names the
argument, the value and what was expected. numpy only; nothing here imports torch.
"""

from __future__ import annotations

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
