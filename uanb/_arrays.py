"""Array conversion shared by the numpy-only core: torch tensors in, numpy out.

torch is never imported here; a tensor is recognised by its ``detach`` method, so the core
keeps working in environments without torch.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def is_torch_tensor(x: Any) -> bool:
    """True for a ``torch.Tensor`` (duck-typed: it has ``detach`` and ``cpu``)."""
    return hasattr(x, "detach") and hasattr(x, "cpu") and hasattr(x, "dtype")


def to_numpy(x: Any, name: str = "array") -> np.ndarray:
    """A numpy view (no copy where possible) of an array, memmap or CPU/GPU tensor.

    Half-precision tensors (float16, bfloat16) are widened to float32 because numpy has no
    bfloat16; everything else keeps its dtype.
    """
    if is_torch_tensor(x):
        t = x.detach().cpu()
        if str(t.dtype) in ("torch.bfloat16", "torch.float16"):
            t = t.float()
        return t.numpy()
    try:
        return np.asarray(x)
    except Exception as exc:  # pragma: no cover - defensive, message matters
        raise ValueError(f"{name} could not be converted to an array: {exc}") from exc


def as_float_array(x: Any, name: str) -> np.ndarray:
    """``to_numpy`` plus a check that the values are real floating point (or integer) numbers."""
    arr = to_numpy(x, name)
    if arr.dtype.kind not in "fiub":
        raise ValueError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    return arr
