"""τ from calibration demonstrations alone: the offline hit rate of a UA arm, and the rule that
picks τ by it (:func:`choose_tau`), with no episode.

At a calibration step (the expert's state, the head's logits there, the expert's action a*),
the arm at τ picks â_τ from p̃ = softmax(z / T) through :class:`~uanb.evaluate.Decoder` (the
deployed selector, nothing re-implemented); the step is a *hit* when d(â_τ, a*) ≤ r, the
family's success radius (metres), in the grid's metric. The hit rate of τ on a task is hits
over every step of every demonstration; the study's is the mean over tasks (each task weighs
the same). The rule takes the τ of the highest rate, ties to the smallest τ; a bootstrap that
resamples each task's demonstrations says how often each τ would be chosen. One-cell
neighbourhoods (UA = greedy by construction) are refused before anything is computed. The
rule's radius, grids and tie rule are frozen in ``figures/paper/08_tau_rule_design.json``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from ..geometry import Grid, check_metric, check_not_one_cell
from ..selection.multiview import MultiViewGrid
from .decoding import Decoder
from .methods import Method


@dataclass(frozen=True)
class StepsOfTask:
    """One task's calibration steps for one head: logits (N, *grid shape), the expert's flat
    index on the grid (N,) (on a multi-view grid: the candidate point's), and each step's
    demonstration (N,) (0 = first)."""

    logits: Any
    targets: np.ndarray
    demo: np.ndarray

    def __post_init__(self) -> None:
        t, d = np.asarray(self.targets), np.asarray(self.demo)
        n = len(self.logits)
        if t.shape != (n,) or d.shape != (n,):
            raise ValueError(f"targets {t.shape} and demo {d.shape} must be one per step ({n} steps), flat indices")
        if n == 0:
            raise ValueError("a task needs at least one calibration step")
        object.__setattr__(self, "targets", t.astype(np.int64))
        object.__setattr__(self, "demo", d.astype(np.int64))


@dataclass(frozen=True)
class TauRule:
    """The rule's outcome: per task and τ the hits and steps, per demonstration too (for the
    bootstrap), the study's mean hit rate per τ, the chosen τ (per task and for the study), and
    how often each τ was chosen over the bootstrap's resamples."""

    taus: tuple[float, ...]
    hits: dict[str, list[int]]
    steps: dict[str, int]
    chosen_per_task: dict[str, float]
    chosen: float
    bootstrap: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def hit_rates(self, task: str) -> list[float]:
        return [h / self.steps[task] for h in self.hits[task]]

    @property
    def study_hit_rates(self) -> list[float]:
        """Mean over tasks of the per-task hit rate, per τ."""
        return [float(np.mean([self.hits[t][i] / self.steps[t] for t in self.hits])) for i in range(len(self.taus))]

    def to_dict(self) -> dict[str, Any]:
        return {"taus": list(self.taus), "hits": self.hits, "steps": self.steps,
                "hit_rates": {t: self.hit_rates(t) for t in self.hits}, "study_hit_rates": self.study_hit_rates,
                "chosen_per_task": self.chosen_per_task, "chosen": self.chosen, "bootstrap": self.bootstrap,
                "seconds": round(self.seconds, 2)}


def _distance_grid(grid: Grid | MultiViewGrid) -> Grid:
    return grid.candidates if isinstance(grid, MultiViewGrid) else grid


def refuse_one_cell(method: Method, head: str, grid: Grid | MultiViewGrid) -> None:
    """ValueError when ``method``'s neighbourhood on ``grid`` is the cell alone — with no
    exemption (the engine replays the committed one-cell arms; the rule never picks one)."""
    if method.selector not in ("ua", "sparse") or not method.applies_to(head):
        return
    sparse = method.selector == "sparse"
    try:
        check_not_one_cell(_distance_grid(grid), float(method.tau), method.closed and not sparse, closable=not sparse)
    except ValueError as err:
        raise ValueError(f"method {method.name!r} on head {head!r}: {err}") from None


def offline_hits(steps: StepsOfTask, head: str, grid: Grid | MultiViewGrid, methods: Sequence[Method],
                 temperature: float, radius: float, metric: str = "l2") -> np.ndarray:
    """(len(methods), N) bool: whether each method's choice at each step lies within
    ``radius`` (the grid's units, closed) of the expert's cell in ``metric``."""
    check_metric(metric)
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be a length >= 0 in the grid's units, got {radius!r}")
    cells = _distance_grid(grid)
    experts = np.stack(np.unravel_index(steps.targets, cells.shape), axis=-1)
    out = np.zeros((len(methods), len(steps.targets)), dtype=bool)
    for m, method in enumerate(methods):
        refuse_one_cell(method, head, grid)
        decoder = Decoder(method, {head: float(temperature)})
        for i in range(len(steps.targets)):
            chosen = decoder.choose(head, np.asarray(steps.logits[i]), grid).index
            out[m, i] = cells.distance(chosen, tuple(experts[i]), metric) <= radius + 1e-12 * max(cells.spacing)
        decoder.choices.clear()
    return out


def _best(rates: Sequence[Fraction] | np.ndarray) -> int:
    """Index of the highest rate, the first (smallest τ) among equal ones."""
    best = max(rates)
    return next(i for i, r in enumerate(rates) if r == best)


def choose_tau(data: Mapping[str, StepsOfTask], head: str, grids: Mapping[str, Grid | MultiViewGrid] | Grid,
               method_for: Callable[[float], Method], taus: Sequence[float], temperatures: Mapping[str, float],
               radius: float, metric: str = "l2", resamples: int = 1000, rng: np.random.Generator | None = None,
               progress: Callable[[str], None] | None = None) -> TauRule:
    """The rule of the module docstring on ``data`` ({task: steps}): ``method_for(τ)`` is the
    arm at τ (the family's units), ``temperatures`` {task: T of ``head``}, ``grids`` one grid
    or {task: grid}. Refuses unsorted or repeated τ, and one-cell neighbourhoods."""
    taus = tuple(float(t) for t in taus)
    if not taus or list(taus) != sorted(set(taus)):
        raise ValueError(f"taus must be increasing and distinct (ties go to the smallest), got {taus}")
    if not data:
        raise ValueError("choose_tau needs at least one task's calibration steps")
    if int(resamples) < 0:
        raise ValueError(f"resamples must be >= 0, got {resamples!r}")
    missing = [t for t in data if t not in temperatures]
    if missing:
        raise ValueError(f"no temperature for tasks {missing}")
    methods = [method_for(t) for t in taus]
    started = time.perf_counter()
    hits, steps, per_demo = {}, {}, {}
    for task, s in data.items():
        grid = grids if isinstance(grids, (Grid, MultiViewGrid)) else grids[task]
        for m in methods:  # refuse a degenerate τ before computing any hit rate
            refuse_one_cell(m, head, grid)
        h = offline_hits(s, head, grid, methods, temperatures[task], radius, metric)
        hits[task] = [int(v) for v in h.sum(axis=1)]
        steps[task] = int(h.shape[1])
        demos, inverse = np.unique(s.demo, return_inverse=True)
        per_demo[task] = (np.stack([np.bincount(inverse, weights=row, minlength=len(demos)) for row in h], axis=1),
                          np.bincount(inverse, minlength=len(demos)))
        if progress is not None:
            progress(f"{task}: hit rates {[round(v / steps[task], 3) for v in hits[task]]} over {steps[task]} steps")
    per_task = {t: taus[_best([Fraction(v, steps[t]) for v in hits[t]])] for t in hits}
    study = [sum((Fraction(hits[t][i], steps[t]) for t in hits), Fraction(0)) / len(hits) for i in range(len(taus))]
    chosen = taus[_best(study)]
    boot = _bootstrap(per_demo, taus, int(resamples), rng or np.random.default_rng(0))
    return TauRule(taus, hits, steps, per_task, chosen, boot, time.perf_counter() - started)


def _bootstrap(per_demo: Mapping[str, tuple[np.ndarray, np.ndarray]], taus: tuple[float, ...], resamples: int,
               rng: np.random.Generator) -> dict[str, Any]:
    """How often each τ is the rule's choice when each task's demonstrations are resampled
    with replacement (tasks independently), per task and for the study."""
    if resamples == 0:
        return {}
    rates = {}
    for task, (hit_counts, step_counts) in per_demo.items():
        pick = rng.integers(0, len(step_counts), size=(resamples, len(step_counts)))
        rates[task] = hit_counts[pick].sum(axis=1) / step_counts[pick].sum(axis=1)[:, None]  # (B, taus)

    def freq(choice: np.ndarray) -> dict[str, float]:
        return {f"{t:g}": float(np.mean(choice == i)) for i, t in enumerate(taus)}

    def first_best(r: np.ndarray) -> np.ndarray:
        return np.argmax(r >= r.max(axis=1, keepdims=True) - 1e-12, axis=1)

    mean = np.mean(np.stack(list(rates.values())), axis=0)
    return {"resamples": resamples, "study": freq(first_best(mean)),
            "per_task": {t: freq(first_best(r)) for t, r in rates.items()}}
