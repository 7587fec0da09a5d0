"""The conformal pool: a family's deciding head on calibration demonstrations no fit has seen.

Split conformal needs calibration points exchangeable with the test points and independent of
anything fitted on them. The temperature of each task was fitted on the first successful
demonstrations of the calibration split (seeds 10 000 onwards; the fit records its seeds in
``figures/paper/<study>_calibration.json``). The pool is drawn from the same split but from its
:data:`POOL_START`-th seed (10 500 onwards), and :func:`check_disjoint` refuses any overlap with
a fit's seeds, so T and the conformal quantile never share a demonstration.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...artifacts import repo_root
from ...geometry import Grid
from ...sim import splits

#: the pool's first seed, as an offset into the calibration split (10 000 + 500 = 10 500); a fit
#: on n demonstrations tries at most 2n + 10 seeds from 10 000 (210 for the largest, n = 100)
POOL_START = 500


@dataclass(frozen=True)
class FamilySetup:
    """What the study takes from a family's committed study: the deciding head, its grid, the
    tasks, the pool size per task, the fitted temperatures' file and fit size, and the frozen
    neighbourhood (τ in the grid's units, metric, closed) of the family's UA method."""

    name: str
    head: str
    tasks: tuple[str, ...]
    n_pool: int
    calibration_file: str  # figures/paper/<file>: the committed fits (seeds and temperatures)
    n_fit: int  # demonstrations each committed T was fitted on
    tau: float  # in the grid's units (metres on both families' grids)
    tau_label: str
    metric: str
    closed: bool

    def grid(self) -> Grid:
        if self.name == "cliport":
            from ...sim.camera import PICK_GRID

            return PICK_GRID
        from ...sim.rlbench.geometry import TRANSLATION_GRID

        return TRANSLATION_GRID


def setups() -> dict[str, FamilySetup]:
    """Both families as their committed studies froze them: CLIPort-style pick, τ = the chosen
    τ of ``ua_pick_cal`` (L∞ box, closed) in ``04_study.json``; PerAct-style translation, τ = the
    exact arm's registered 3 cm (open L2 ball) in ``05b_preregistration.json``."""
    from ...sim.camera import PIXEL_SIZE
    from ..cliport.family import DISTRACTOR_TASKS, MAIN_TASKS
    from ..keyframe.peract import TASKS as PERACT_TASKS

    paper = repo_root() / "figures" / "paper"
    tau_px = float(json.loads((paper / "04_study.json").read_text())["taus"]["chosen"]["ua_pick_cal"])
    tau_cm = float(json.loads((paper / "05b_preregistration.json").read_text())["analysis"]["taus_cm"]["exact_cal"])
    return {
        "cliport": FamilySetup("cliport", "pick", tuple(MAIN_TASKS) + tuple(DISTRACTOR_TASKS), 100,
                               "04_calibration.json", 100, tau_px * PIXEL_SIZE, f"{tau_px:g} px", "linf", True),
        "peract": FamilySetup("peract", "translation", tuple(PERACT_TASKS), 50, "05_calibration.json", 25,
                              tau_cm / 100.0, f"{tau_cm:g} cm", "l2", False),
    }


def committed_fit(setup: FamilySetup, task: str, checkpoint_hash: str,
                  paper: Path | None = None) -> Mapping[str, Any]:
    """The committed temperature fit of ``task`` on ``setup.n_fit`` calibration demonstrations of
    this checkpoint; ValueError naming the file and key when it is missing."""
    path = (paper or repo_root() / "figures" / "paper") / setup.calibration_file
    fits = json.loads(path.read_text())
    key = f"{checkpoint_hash}|{task}|{setup.n_fit}|calibration"
    if key not in fits:
        raise ValueError(f"{path} has no fit {key!r}: the study needs the committed temperature of {task} on "
                         f"{setup.n_fit} demonstrations of the head with checkpoint {checkpoint_hash[:16]}")
    return fits[key]


def check_disjoint(pool_seeds: list[int], fit_seeds: list[int], task: str) -> None:
    """Refuse a pool sharing a demonstration with the temperature fit (ValueError naming them)."""
    shared = sorted(set(pool_seeds) & set(fit_seeds))
    if shared:
        raise ValueError(f"{task}: the conformal pool shares {len(shared)} seeds with the temperature fit "
                         f"(first {shared[:5]}): T and the conformal quantile must not see the same demonstration")
    if not all(splits.split_of(s) == "calibration" for s in pool_seeds):
        raise ValueError(f"{task}: every pool seed must lie in the calibration split")


def per_demo(logits: np.ndarray, targets: np.ndarray, demo: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Rows (logits (N, *grid), flat targets (N,), demo index (N,)) as one (logits, targets) pair
    per demonstration, in order; rows of a demonstration are consecutive."""
    demo = np.asarray(demo)
    if demo.size and np.any(np.diff(demo) < 0):
        raise ValueError("rows must be in demonstration order")
    cuts = np.flatnonzero(np.diff(demo)) + 1
    return [(logits[lo:hi], np.asarray(targets[lo:hi])) for lo, hi in
            zip(np.r_[0, cuts], np.r_[cuts, len(demo)])]
