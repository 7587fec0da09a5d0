"""Scores of the expert's action and prediction-set shapes, per demonstration step of a pool.

For each step t of demonstration d, with the head's map p = softmax(logits / T) at T = 1 and at
the task's fitted T, the expert's score s_{d,t} under every score of
:data:`uanb.conformal.SCORES` (randomised APS with one U per map from a seeded generator); and,
for a set of quantiles q̂, the set {a : s(p, a) ≤ q̂} of each step: its size (cells), connected
pieces, diameter (the grid's units) and whether it is unambiguous after a dilation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...calibration import apply_temperature
from ...conformal import cell_scores, is_unambiguous, n_components, set_diameter
from ...conformal.scores import gather
from ...geometry import Grid

SCORE_NAMES: tuple[str, ...] = ("lac", "aps", "aps_randomised", "neighbourhood")
#: temperature labels: the head as trained, and as its study calibrated it
TEMPERATURES: tuple[str, ...] = ("T1", "cal")
#: the seed of the generator that draws randomised APS's U (one per map, in pool order)
U_SEED = 20_240


def probabilities(logits: np.ndarray, temperature: float, grid: Grid) -> np.ndarray:
    """softmax(logits / T) over each map's grid axes, float64 (N, *grid)."""
    x = np.asarray(logits, dtype=np.float64)
    return np.asarray(apply_temperature(x, float(temperature), event_ndim=grid.ndim), dtype=np.float64)


def step_cells(probs: np.ndarray, score: str, u: np.ndarray | None, grid: Grid, tau: float, metric: str,
               closed: bool) -> np.ndarray:
    """Every cell's ``score`` on each map of ``probs`` (N, *grid)."""
    return cell_scores(probs, score, u=u if score == "aps_randomised" else None,
                       tau=tau if score == "neighbourhood" else None, grid=grid, metric=metric, closed=closed)


def expert_scores(cells: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The expert's score per map, read from the same cell array the set thresholds (N,)."""
    return gather(cells, np.asarray(targets, dtype=np.int64))


def set_shape(cells: np.ndarray, quantile: float, grid: Grid, dilate_cells: int,
              diameter: bool = True) -> dict[str, np.ndarray]:
    """Per map of ``cells`` (N, *grid): the set's size, pieces (face connectivity), diameter
    (grid units; NaN when empty or not asked) and unambiguity after ``dilate_cells``."""
    sets = cells <= quantile
    sizes = sets.reshape(len(sets), -1).sum(axis=1)
    return {
        "size": sizes.astype(np.int64),
        "components": np.asarray(n_components(sets, grid), dtype=np.int64),
        "diameter": (np.asarray(set_diameter(sets, grid), dtype=np.float64) if diameter
                     else np.full(len(sets), np.nan)),
        "unambiguous": np.asarray(is_unambiguous(sets, dilate_cells, grid), dtype=bool),
    }


def dilation_cells(grid: Grid, metres: float = 0.01) -> int:
    """Cells of dilation for about ``metres`` on the grid's finest axis (at least one)."""
    return max(1, int(round(metres / min(grid.spacing))))


def summarise(values: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Means over steps (the diameter over non-empty sets) of :func:`set_shape`'s arrays."""
    d = values["diameter"]
    return {"mean_size": float(np.mean(values["size"])), "median_size": float(np.median(values["size"])),
            "mean_components": float(np.mean(values["components"])),
            "mean_diameter": float(np.nanmean(d)) if np.isfinite(d).any() else float("nan"),
            "unambiguous": float(np.mean(values["unambiguous"])),
            "empty": float(np.mean(values["size"] == 0))}


def random_halves(n: int, n_splits: int, seed: int) -> list[np.ndarray]:
    """``n_splits`` random calibration halves of n points (index arrays of ⌊n/2⌋), one
    generator seeded with ``seed``; the rest of each permutation is the test half."""
    rng = np.random.default_rng(seed)
    return [np.sort(rng.permutation(n)[: n // 2]) for _ in range(n_splits)]


def demo_max(step_scores: Sequence[np.ndarray]) -> np.ndarray:
    """One score per demonstration: the largest of its steps' (the sequence-level point)."""
    return np.array([float(np.max(s)) for s in step_scores])


def rounded(values: Any, digits: int = 9) -> Any:
    """Floats rounded to ``digits`` significant digits for a compact committed file (lists kept)."""
    if isinstance(values, (list, tuple)):
        return [rounded(v, digits) for v in values]
    if isinstance(values, np.ndarray):
        return rounded(values.tolist(), digits)
    if isinstance(values, float):
        return float(f"{values:.{digits}g}") if np.isfinite(values) else None
    return values
