"""What notebook 09 reads and computes about the premise dial.

* :func:`snapshot_rows`: every run's committed snapshot rows (step, median fitted T, held-out and
  training NLL, the generalisation gap), with the parent as step 0 where its row is known;
* :func:`h1_spearman`: H1 of the design, Spearman's ρ between continuation step and median T
  over **all** snapshots of a run, one-sided (ρ > 0), exact for the few snapshots a run has;
* :func:`level_rows`: the levels the design's rule picks (no episode read), with the fallback
  statement when the top level stays below :data:`uanb.studies.premise_dial.PREMISE_FLOOR`;
* :func:`validation_rows`: each level's validation stage (``09_validation_<run>.json``) where
  it has been committed;
* :func:`quick_continuation`: a continuation of a few steps of the CLIPort-style head on a few
  demonstrations of one task (quick mode: the same training loop, snapshot fit and rows as the
  registered run, written only under its own run directory).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import premise_dial as dial
from . import premise_dial_levels as levels


def snapshot_rows(runs: Sequence[str] = dial.RUNS) -> dict[str, list[dict[str, Any]]]:
    """{run: its committed snapshot rows, by step} (runs without rows are left out)."""
    out = {}
    for run in runs:
        rows = dial.read_rows(dial.snapshot_rows_path(run))
        if rows:
            out[run] = sorted(rows, key=lambda r: r["step"])
    return out


#: the paper's fitted PerAct temperatures, lowest and highest over tasks
PAPER_PERACT_T: tuple[float, float] = (2.6, 6.9)
#: the committed study fits of each family's parent: (file, demonstrations per fit, the dial's head)
PARENT_FITS: dict[str, tuple[str, int, str]] = {"peract": ("05_calibration.json", 25, "translation"),
                                                "cliport": ("04_calibration.json", 100, "pick")}


def parent_row(run: str, root: Path | None = None) -> dict[str, Any] | None:
    """Level 0's reading: the median over the run's tasks of the parent's T in its committed
    study (the same fit size as the snapshots'), with how many of the run's tasks that study
    fitted (the CLIPort-style study fitted four of the six training tasks); None without fits."""
    from ..artifacts import repo_root

    family = dial.registered(run)["family"]
    file, n_demos, head = PARENT_FITS[family]
    path = (root or repo_root() / "figures" / "paper") / file
    if not path.is_file():
        return None
    fits = json.loads(path.read_text())
    tasks = dial.registered(run)["config"]["tasks"]
    temps = {f["task"]: float(f["temperatures"][head]) for f in fits.values()
             if f.get("task") in tasks and int(f.get("n_demos", 0)) == n_demos and f.get("split") == "calibration"}
    if not temps:
        return None
    return {"step": 0, "median_T": float(np.median(list(temps.values()))), "temperatures": temps,
            "tasks_fitted": len(temps), "tasks": len(tasks)}


def h1_spearman(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Spearman's ρ of (step, median T) over ``rows`` and its one-sided p for ρ > 0: the exact
    permutation p (every ordering of the T values, ties as scipy ranks them) for up to 8 rows,
    scipy's t approximation above; None-valued for fewer than 3 rows."""
    from itertools import permutations

    from scipy.stats import spearmanr

    steps = np.array([float(r["step"]) for r in rows])
    temps = np.array([float(r["median_T"]) for r in rows])
    n = len(rows)
    if n < 3:
        return {"n": n, "rho": None, "p_one_sided": None, "method": "fewer than 3 snapshots"}
    rho = float(spearmanr(steps, temps).statistic)
    if n <= 8:
        null = np.array([spearmanr(steps, temps[list(p)]).statistic for p in permutations(range(n))])
        p = float(np.mean(null >= rho - 1e-12))
        method = f"exact permutation ({len(null)} orderings)"
    else:
        p = float(spearmanr(steps, temps, alternative="greater").pvalue)
        method = "t approximation"
    return {"n": n, "rho": rho, "p_one_sided": p, "method": method}


def level_rows(run: str, rows: Sequence[Mapping[str, Any]]) -> tuple[list[dict[str, Any]], str]:
    """The rule's levels of ``run`` (from ``rows``; the control: its primary's top-level step)
    as table rows, and a sentence on whether the premise's range was reached."""
    if run == "peract-control":
        chosen = dial.control_level(run)
    else:
        chosen = dial.choose_levels(rows)
    by_step = {int(r["step"]): r for r in rows}
    out = []
    for level, step in sorted(chosen.items()):
        r = by_step.get(step)
        if r is None:
            continue
        out.append({"run": run, "level": level, "step": step, "median_T": r["median_T"],
                    "heldout_nll_T1": r["heldout_nll_T1"], "heldout_nll_fitted": r["heldout_nll_fitted"],
                    "gap": r["gap"]})
    top = max((r["median_T"] for r in out), default=float("nan"))
    if run == "peract-control":
        note = (f"{run}: the control's level is its snapshot at the primary's top-level step; its median T "
                f"is {top:.2f} (label smoothing kept it calibrated)")
    elif not np.isfinite(top) or top < dial.PREMISE_FLOOR:
        note = (f"{run}: the cap ended before median T reached {dial.PREMISE_FLOOR}; the highest reached "
                f"({top:.2f}) is the top level, so the premise's range is only partly reached")
    else:
        low, high = PAPER_PERACT_T
        where = "inside" if top <= high else "above"
        note = f"{run}: the top level's median T is {top:.2f}, {where} the paper's PerAct range ({low:g}-{high:g})"
    return out, note


def validation_rows(run: str, root: Path | None = None) -> list[dict[str, Any]]:
    """Per committed level of ``run``'s validation stage: its chosen τ and the sweep's mean
    score of greedy and of each variant at its chosen τ; [] when none is committed."""
    from .pipeline.family import sweep_method

    path = levels.output_path(run, root)
    if not path.is_file():
        return []
    body = json.loads(path.read_text())
    metric = "success" if dial.registered(run)["family"] == "peract" else "reward"
    out = []
    for key, level in sorted(body["levels"].items(), key=lambda kv: int(kv[0])):
        rows = level["sweep"]["rows"]
        mean = {m: float(np.mean([r[metric] for r in rows if r["method"] == m]))
                for m in {r["method"] for r in rows}}
        row = {"run": run, "level": int(key), "step": level["step"], "median_T": level["median_T"],
               "greedy": mean.get("greedy")}
        for variant, tau in level["sweep"]["chosen"].items():
            row[f"{variant} (τ {tau:g})"] = mean.get(sweep_method(variant, tau))
        row["episodes"] = level["episodes"]
        out.append(row)
    return out


def quick_continuation(run_dir: Path, task: str = "stack-block-pyramid-seq-seen-colors", steps: int = 20,
                       snapshot_every: int = 10, n_train: int = 2, n_calibration: int = 3, workers: int = 1,
                       log: Any = print) -> list[dict[str, Any]]:
    """The registered CLIPort-style continuation shrunk to ``task``, ``n_train`` training
    demonstrations, ``steps`` steps and a snapshot every ``snapshot_every``, fitting the pick T
    on ``n_calibration`` calibration demonstrations at each snapshot; rows like the committed
    ones, step 0 the parent (resumable in ``run_dir``)."""
    import torch

    from ..train import cliport as cliport_train
    from ..train import demos as demo_io
    from ..train.cliport import TrainConfig

    if steps < snapshot_every or snapshot_every < 1:
        raise ValueError(f"steps ({steps}) must be at least snapshot_every ({snapshot_every}) >= 1")
    base = dial.registered("cliport")["config"]
    config = TrainConfig.from_dict({**base, "tasks": [task], "demos_per_task": n_train, "val_demos_per_task": 1,
                                    "steps": steps, "snapshot_every": snapshot_every, "eval_every": snapshot_every,
                                    "warmup": min(int(base["warmup"]), max(1, steps // 4)),
                                    "checkpoint_seconds": 60.0})
    cal = demo_io.ensure_all([demo_io.DemoSet(task, "calibration", n_calibration)], workers=workers, progress=False)
    train_data, _ = cliport_train.load_demos(config, "train", workers=workers, progress=False)
    val_data, _ = cliport_train.load_demos(config, "validation", workers=workers, progress=False)
    sets = {"calibration": demo_io.load(cal), "validation": val_data, "train": train_data}
    rows = {0: dial.cliport_snapshot_row(0, cliport_train.head_for(config), sets, [task])}

    def on_snapshot(step: int, path: Path) -> None:
        head = cliport_train.head_for(config)
        head.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        rows[step] = dial.cliport_snapshot_row(step, head, sets, [task])

    cliport_train.train(config, Path(run_dir), workers=workers, progress=False, log=log, on_snapshot=on_snapshot)
    for snap in sorted((Path(run_dir) / "snapshots").glob("step-*.pt")):  # a resumed run: rows of earlier calls
        step = int(snap.stem.split("-")[1])
        if step not in rows:
            on_snapshot(step, snap)
    return [rows[s] for s in sorted(rows)]


def load_snapshot_head(path: Path) -> Any:
    """A CLIPort-style head with the state dict of a continuation's snapshot file ``path``."""
    import torch

    from ..train import cliport as cliport_train
    from ..train.cliport import TrainConfig

    head = cliport_train.head_for(TrainConfig.from_dict(dial.registered("cliport")["config"]))
    head.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    return head.eval()


def pick_maps(heads: Mapping[str, Any], task: str = "stack-block-pyramid-seq-seen-colors"
              ) -> tuple[dict[str, np.ndarray], tuple[int, int]]:
    """The pick map softmax(logits) at T = 1 of each CLIPort-style head of ``heads`` on the first
    step of the first calibration demonstration of ``task``, and the expert's pixel."""
    from ..calibration import apply_temperature
    from ..sim.camera import PICK_GRID
    from ..train import demos as demo_io

    data = demo_io.load(demo_io.ensure_all([demo_io.DemoSet(task, "calibration", 1)], progress=False))
    rows = np.array([0])
    maps, target = {}, 0
    for label, head in heads.items():
        z, y = dial.cliport_pick_logits(head, data, rows)
        maps[label] = np.asarray(apply_temperature(z.astype(np.float64), 1.0, event_ndim=1)).reshape(PICK_GRID.shape)
        target = int(y[0])
    return maps, tuple(int(i) for i in np.unravel_index(target, PICK_GRID.shape))
