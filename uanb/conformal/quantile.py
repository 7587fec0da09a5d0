"""The split-conformal quantile q̂ with its finite-sample correction.

For n calibration scores s_1..s_n and a miscoverage level α ∈ (0, 1),

    k = ⌈(n + 1)(1 − α)⌉,    q̂ = s_(k), the k-th smallest score,

i.e. the k/n empirical quantile with "higher" interpolation. If a fresh score is exchangeable
with the n calibration scores, P(s_{n+1} ≤ q̂) ≥ k / (n + 1) ≥ 1 − α (and < k/(n+1) + 1/(n+1)
when scores have no ties). k ≤ n needs α ≥ 1/(n + 1): below that no calibration score is large
enough, the set would have to be the whole grid, and the level is refused.

Floating point: (n + 1)(1 − α) within 1e-9 of an integer counts as that integer, so α = 0.1 and
n = 9 give k = 9 whichever way 1 − 0.1 rounds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._arrays import to_numpy
from ._inputs import check_count, check_real

RANK_ATOL = 1e-9
"""(n + 1)(1 − α) within this of an integer is taken as that integer (decimal α such as 0.1)."""


def check_alpha(alpha: Any, n: int | None = None) -> float:
    """α as a float in (0, 1); with ``n`` calibration scores also α ≥ 1/(n + 1).

    ValueError naming α, n and the smallest α allowed (or the scores needed for this α).
    """
    a = check_real(alpha, "alpha")
    if not 0.0 < a < 1.0:
        raise ValueError(f"alpha (the miscoverage level) must lie strictly between 0 and 1, got {alpha!r}; "
                         f"e.g. alpha=0.1 for sets that cover the expert's action with probability ≥ 0.9")
    if n is not None:
        n = check_count(n, "n")
        k = _rank(n, a)
        if k > n:
            need = math.ceil(1.0 / a - 1.0 - RANK_ATOL)
            raise ValueError(
                f"alpha = {a:g} is below 1/(n + 1) = {1.0 / (n + 1):.6g} for n = {n} calibration scores: "
                f"the rank k = ⌈(n + 1)(1 − alpha)⌉ = {k} exceeds n, so no calibration score bounds the set "
                f"(it would have to be the whole grid). Accepted: 1/(n + 1) = {1.0 / (n + 1):.6g} ≤ alpha < 1, "
                f"or at least {need} calibration scores for alpha = {a:g}")
    return a


def _rank(n: int, alpha: float) -> int:
    return max(1, math.ceil((n + 1) * (1.0 - alpha) - RANK_ATOL))


def conformal_rank(n: int, alpha: float) -> int:
    """k = ⌈(n + 1)(1 − α)⌉, the rank of q̂ among n calibration scores (1 ≤ k ≤ n)."""
    n = check_count(n, "n")
    return _rank(n, check_alpha(alpha, n))


def check_scores(scores: Any, name: str = "scores") -> np.ndarray:
    """A non-empty 1-D float64 array of finite scores, or ValueError naming ``name``."""
    s = np.asarray(to_numpy(scores, name))
    if s.dtype.kind not in "fiu":
        raise ValueError(f"{name} must hold real numbers, got dtype {s.dtype}")
    if s.ndim != 1:
        raise ValueError(f"{name} must be one score per calibration point, a 1-D array, got shape {s.shape}; "
                         f"reduce per-step scores with uanb.conformal.demonstration_scores")
    if s.size == 0:
        raise ValueError(f"{name} is empty: the conformal quantile needs at least one calibration score")
    s = s.astype(np.float64)
    bad = ~np.isfinite(s)
    if bad.any():
        raise ValueError(f"{name} must be finite: {int(np.isnan(s).sum())} NaN and "
                         f"{int(np.isinf(s).sum())} ±inf among {s.size} scores (first at position "
                         f"{int(np.argmax(bad))})")
    return s


def conformal_quantile(scores: Any, alpha: float) -> float:
    """q̂ = the ⌈(n + 1)(1 − α)⌉-th smallest of the n ``scores`` (see the module docstring)."""
    s = check_scores(scores)
    k = conformal_rank(s.size, alpha)
    return float(np.partition(s, k - 1)[k - 1])
