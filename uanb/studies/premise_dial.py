"""The premise dial: continue training a committed head on few demonstrations, without
augmentation, until it is over-confident, and keep the snapshots whose fitted T sits near the
paper's range.

The design (``figures/paper/09_design.json``) is written once, before the first training step,
and every run reads its configuration from that file, so what trains is what was registered.
Each run is the shared pre-training loop (:func:`uanb.train.loop.train_loop`) with a parent
(the committed weights), a constant learning rate and a snapshot every ``snapshot_every`` steps.
As each snapshot is written, its row is appended to ``figures/paper/09_snapshots_<run>.jsonl``:

* T per task: one temperature shared by the six heads, fitted (NLL, :func:`fit_temperature`)
  on the keyframes of the first 25 successful calibration-split demonstrations of the task;
  ``median_T`` over tasks is the dial's reading;
* NLL (nats per keyframe, the sum of the six heads' cross-entropies) on the calibration keyframes
  at T = 1 and at the fitted T, on the held-out validation keyframes at T = 1 and at the task's
  fitted T, and on the training keyframes at T = 1; ``gap`` = held-out − training NLL at T = 1
  (the generalisation gap that bounds the calibration error on new data).

The level rule (:func:`choose_levels`) picks, for each target T, the snapshot nearest it; the
candidates chosen so far are exported beside the committed weights (``uanb/heads/weights/dial/``)
with their provenance, replacing earlier candidates, so nothing is lost when a run is cut off.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .. import __version__
from ..artifacts import code_commit, repo_root, write_atomic
from ..threads import torch_threads

DESIGN_NAME = "09_design.json"
#: the targets of the level rule: median fitted T of levels 1, 2 and 3 (the paper's PerAct range)
TARGET_TEMPERATURES: tuple[float, ...] = (1.5, 3.0, 6.0)
#: below this median T at the end of the cap, the notebook says the premise was not fully reached
PREMISE_FLOOR = 2.5
#: the keyframe runs this module trains
KEYFRAME_RUNS = ("peract", "peract-control")
#: every run of the design: the keyframe runs and the CLIPort-style one
RUNS = (*KEYFRAME_RUNS, "cliport")
#: calibration demonstrations per task of the CLIPort-style snapshot fit (the study's 100)
CLIPORT_CALIBRATION_DEMOS = 100


def design_path() -> Path:
    return repo_root() / "figures" / "paper" / DESIGN_NAME


def snapshot_rows_path(run: str) -> Path:
    return repo_root() / "figures" / "paper" / f"09_snapshots_{run}.jsonl"


def candidates_dir() -> Path:
    return repo_root() / "uanb" / "heads" / "weights" / "dial"


def _parent_sha(name: str) -> str:
    from ..heads.pretrained import provenance

    return provenance(name)["file_sha256"]


def design() -> dict[str, Any]:
    """The premise dial's design, as :func:`write_design` commits it (see the module docstring)."""
    from ..train.cliport import TrainConfig
    from ..train.keyframe_heads import TRAIN_TASKS, KeyframeTrainConfig

    # a constant 3e-4 (the committed PerAct-style head ended at 9e-5, the CLIPort-style at 2.7e-5):
    # high enough to fit ten demonstrations per task within the cap; 100 warm-up steps because
    # Adam's moments start from zero (the parents' optimiser state was not kept)
    common = dict(demos_per_task=10, augment=False, lr_schedule="constant", lr=3e-4, warmup=100, patience=0,
                  snapshot_every=1000, eval_every=1000, bf16=False, steps=5000, checkpoint_seconds=300.0)
    peract = KeyframeTrainConfig(tasks=TRAIN_TASKS, batch=4, val_demos_per_task=10, parent="peract-rlbench11",
                                 parent_sha256=_parent_sha("peract-rlbench11"), **common)
    control = KeyframeTrainConfig(**{**peract.to_dict(), "tasks": TRAIN_TASKS, "architecture": (),
                                     "label_smoothing": 0.1})
    cliport = TrainConfig(val_demos_per_task=5, batch=4, parent="cliport-ravens6-1000",
                          parent_sha256=_parent_sha("cliport-ravens6-1000"), **common)
    return {
        "format": 1,
        "what": "the premise dial: continuations of committed heads on few demonstrations without "
                "augmentation, until over-confident; levels chosen by fitted T, never by episodes",
        "runs": {
            "peract": {"family": "peract", "role": "primary", "config": peract.to_dict()},
            "peract-control": {"family": "peract", "role": "control (label smoothing 0.1: over-training "
                               "without the over-confidence)", "config": control.to_dict()},
            "cliport": {"family": "cliport", "role": "over-training, CLIPort-style", "config": cliport.to_dict()},
        },
        "precision": {"training": "fp32", "inference": "fp32",
                      "why": "the parents were trained in bf16 autocast on a CPU with native bf16; the "
                             "2-core machine that runs the dial has AVX2 only, where bf16 is 10-30x slower, "
                             "so the continuations and their evaluation run in fp32 (level 0's committed "
                             "test records ran in the parents' bf16)"},
        "demonstrations": {"train": "train split, the first 10 successful per task of the head's "
                                    "training tasks (a subset of the parent's training demonstrations)",
                           "validation": "the checkpoint-selection seeds the parent used (loop validation)"},
        "snapshot_fit": {
            "peract": "one T per task shared by the six heads, fitted on the keyframes of the first 25 "
                      "successful calibration-split demonstrations (the study's calibration set); "
                      "median over the eleven tasks",
            "cliport": "the pick head's T per task on 100 calibration demonstrations of each training task; "
                       "median over tasks",
            "row": ["step", "temperatures", "median_T", "calibration_nll_T1", "calibration_nll_fitted",
                    "heldout_nll_T1", "heldout_nll_fitted", "train_nll_T1", "gap"],
        },
        "level_rule": {
            "level_0": "the committed parent",
            "targets": list(TARGET_TEMPERATURES),
            "rule": "for each target in increasing order, the snapshot whose median T is nearest it",
            "tie": "the earlier snapshot",
            "collision": "if a lower target already took that snapshot, the higher target takes the next "
                         "later snapshot not yet taken; if none is later, that level is absent",
            "fallback": f"if the cap ends before median T reaches {PREMISE_FLOOR}, the highest median T "
                        "reached is the top level and the notebook says so",
            "control": "the control run's snapshot at the same step as the primary's top level",
        },
        "hypotheses": {
            "H1": "median T rises with continuation steps: Spearman over all snapshots of each family "
                  "(not only the chosen levels), one-sided p <= 0.05",
            "H2": "the primary paired delta (calibrated UA - greedy) rises with the level: regression of the "
                  "per-(task, seed) differences on the level index with task fixed effects; slope interval "
                  "from a bootstrap resampling test seeds as clusters (level 0's seeds on their own), "
                  "one-sided at 0.05; SE floor 0.01 where a task's differences are all zero; the same with "
                  "log median T as regressor, descriptive",
            "H3": "at the top level, calibrated UA beats UA at T = 1 (paired delta over tasks > 0, p <= 0.05)",
            "H3c": "at the control level, calibrated UA - greedy is smaller than at the top level "
                   "(seed-paired difference of the two deltas, one-sided)",
            "H4": "under the colour shift the CLIPort-style pick T > 1 on at least three of the four "
                  "unseen-colours tasks, and calibrated UA - greedy over the four (paired by seed) > 0, p <= 0.05",
        },
        "evaluation": {
            "tau_sweep": {"peract": {"methods": ["sparse Algorithm 2, T = 1", "sparse Algorithm 2, calibrated",
                                                 "exact Algorithm 1, calibrated"],
                                     "tau_cm": [3, 4, 5, 6], "seeds_per_task": 20, "split": "validation sweep range"},
                          "cliport": {"methods": ["pick UA, T = 1", "pick UA, calibrated"], "tau_px": [1, 2, 3, 5],
                                      "seeds_per_task": 50, "tasks": "the four main tasks"}},
            "test_methods": ["greedy", "UA T = 1", "UA calibrated (primary)",
                             "PerAct-style: exact Algorithm 1 calibrated"],
            "one_cell_neighbourhoods": "refused",
        },
        "seed_ranges": {"peract_test": {"start": 14000, "count": 100},
                        "cliport_test": {"start": 14000, "count": 200}},
        "budgets": {"continuation_cpu_hours": 2, "sweep_minutes": 30, "test_hours": 1},
    }


def write_design(path: Path | None = None) -> Path:
    """Write the design once; refuse to change a design that exists (it is frozen before training)."""
    path = path or design_path()
    text = json.dumps(design(), indent=1) + "\n"
    if path.is_file():
        if path.read_text() == text:
            return path
        raise ValueError(f"{path} exists and differs from the design this code makes; the design is frozen "
                         f"before the first training step and is never edited")
    write_atomic(path, text)
    return path


def registered(run: str, path: Path | None = None) -> dict[str, Any]:
    """The registered entry of ``run`` (family, role, config) from the committed design file."""
    path = path or design_path()
    if not path.is_file():
        raise FileNotFoundError(f"no design file {path}: write and commit it (`python -m uanb.studies.premise_dial "
                                f"--write-design`) before the first training step")
    runs = json.loads(path.read_text())["runs"]
    if run not in runs:
        raise ValueError(f"no run {run!r} in {path}; registered: {', '.join(runs)}")
    return runs[run]


# -- snapshot fits ----------------------------------------------------------------------------

def keyframe_logits(head: torch.nn.Module, data: Any, rows: np.ndarray, family: Any, config: Any,
                    batch: int = 8) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The six heads' float32 logits (rows, *grid) and flat target indices of ``rows`` of ``data``
    (no augmentation, fp32 or the config's precision)."""
    from ..heads.peract import HEADS, split_heads

    logits: dict[str, list[np.ndarray]] = {h: [] for h in HEADS}
    targets: dict[str, list[int]] = {h: [] for h in HEADS}
    head.eval()
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.bf16):
        for s in range(0, len(rows), batch):
            idx = rows[s:s + batch]
            b = family.make_batch(data, idx, None, head, config)
            out = head(torch.from_numpy(b["voxels"]), torch.from_numpy(b["proprio"]), b["instruction"])
            out = {k: v.float().numpy() for k, v in out.items()}
            for i in range(len(idx)):
                for h, v in split_heads({k: v[i] for k, v in out.items()}).items():
                    logits[h].append(np.asarray(v, dtype=np.float32).reshape(-1))
            rot = np.asarray(b["rotation"]).reshape(len(idx), 3)
            targets["translation"] += [int(t) for t in np.asarray(b["translation"])]
            for a, h in enumerate(("rot_x", "rot_y", "rot_z")):
                targets[h] += [int(t) for t in rot[:, a]]
            targets["gripper"] += [int(t) for t in np.asarray(b["gripper"])]
            targets["collision"] += [int(t) for t in np.asarray(b["collision"])]
    return ({h: np.stack(v) for h, v in logits.items()}, {h: np.asarray(v) for h, v in targets.items()})


def nll(logits: Mapping[str, np.ndarray], targets: Mapping[str, np.ndarray], temperature: float) -> float:
    """Mean over rows of Σ_heads −log softmax(z / T)[target] (nats per keyframe)."""
    total = 0.0
    for h, z in logits.items():
        lp = torch.log_softmax(torch.from_numpy(z) / temperature, dim=1)
        total += float(-lp[torch.arange(len(z)), torch.from_numpy(targets[h])].mean())
    return total


def keyframe_snapshot_row(step: int, head: torch.nn.Module, family: Any, config: Any,
                          sets: Mapping[str, Any]) -> dict[str, Any]:
    """One row of the snapshot table (see the module docstring) for ``head`` after ``step`` steps;
    ``sets``: the calibration, held-out (validation) and train :class:`Keyframes`."""
    from ..calibration.temperature import fit_temperature

    temps, rows = {}, {"calibration_nll_T1": [], "calibration_nll_fitted": [], "heldout_nll_T1": [],
                       "heldout_nll_fitted": [], "train_nll_T1": []}
    weights = {"calibration": [], "heldout": [], "train": []}
    for task in sets["calibration"].tasks():
        cal_rows = np.flatnonzero(sets["calibration"].rows["task"] == task)
        lg, tg = keyframe_logits(head, sets["calibration"], cal_rows, family, config)
        fitted = fit_temperature([lg[h] for h in lg], [tg[h] for h in lg]).temperature
        temps[task] = float(fitted)
        rows["calibration_nll_T1"].append(nll(lg, tg, 1.0))
        rows["calibration_nll_fitted"].append(nll(lg, tg, fitted))
        weights["calibration"].append(len(cal_rows))
        del lg
        for name, key in (("heldout", "validation"), ("train", "train")):
            part = np.flatnonzero(sets[key].rows["task"] == task)
            if not len(part):
                continue
            lg, tg = keyframe_logits(head, sets[key], part, family, config)
            rows[f"{name}_nll_T1"].append(nll(lg, tg, 1.0))
            if name == "heldout":
                rows["heldout_nll_fitted"].append(nll(lg, tg, fitted))
            weights[name].append(len(part))
    out: dict[str, Any] = {"step": int(step), "temperatures": temps,
                           "median_T": float(np.median(list(temps.values())))}
    for k, v in rows.items():
        w = weights[k.split("_")[0]]
        out[k] = float(np.average(v, weights=w))
    out["gap"] = out["heldout_nll_T1"] - out["train_nll_T1"]
    return out


def cliport_pick_logits(head: torch.nn.Module, data: Mapping[str, np.ndarray], rows: np.ndarray,
                        batch: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The pick head's float32 logits (rows, H·W) and flat target pixels of ``rows`` of the
    CLIPort-style demonstration arrays ``data`` (no augmentation, fp32)."""
    from ..train import cliport as cliport_train

    logits, targets = [], []
    head.eval()
    with torch.no_grad():
        for s in range(0, len(rows), batch):
            b = cliport_train.make_batch(data, rows[s:s + batch], None)
            z = head.pick_logits(b["x"], list(b["instruction"])).float()
            n, h, w = z.shape
            logits.append(z.reshape(n, -1).numpy())
            targets.append(b["pick_rc"][:, 0] * w + b["pick_rc"][:, 1])
    return np.concatenate(logits), np.concatenate(targets).astype(np.int64)


def cliport_snapshot_row(step: int, head: torch.nn.Module, sets: Mapping[str, Mapping[str, np.ndarray]],
                         tasks: Sequence[str]) -> dict[str, Any]:
    """One snapshot row of the CLIPort-style run: per task the pick head's T fitted (NLL) on the
    ``calibration`` demonstrations, and the pick NLL (nats per pick) on the calibration,
    held-out (``validation``) and ``train`` demonstrations at T = 1 and fitted, averaged over the
    tasks' rows; ``median_T`` over ``tasks`` is the dial's reading and ``gap`` = held-out − train
    NLL at T = 1."""
    from ..calibration.temperature import fit_temperature

    temps, rows = {}, {"calibration_nll_T1": [], "calibration_nll_fitted": [], "heldout_nll_T1": [],
                       "heldout_nll_fitted": [], "train_nll_T1": []}
    weights: dict[str, list[int]] = {"calibration": [], "heldout": [], "train": []}
    for task in tasks:
        cal = np.flatnonzero(sets["calibration"]["task"] == task)
        if not len(cal):
            raise ValueError(f"no calibration demonstrations of {task!r} for the snapshot fit")
        z, y = cliport_pick_logits(head, sets["calibration"], cal)
        fitted = float(fit_temperature(z, y).temperature)
        temps[task] = fitted
        one = {"pick": z}
        rows["calibration_nll_T1"].append(nll(one, {"pick": y}, 1.0))
        rows["calibration_nll_fitted"].append(nll(one, {"pick": y}, fitted))
        weights["calibration"].append(len(cal))
        for name, key in (("heldout", "validation"), ("train", "train")):
            part = np.flatnonzero(sets[key]["task"] == task)
            if not len(part):
                continue
            z, y = cliport_pick_logits(head, sets[key], part)
            rows[f"{name}_nll_T1"].append(nll({"pick": z}, {"pick": y}, 1.0))
            if name == "heldout":
                rows["heldout_nll_fitted"].append(nll({"pick": z}, {"pick": y}, fitted))
            weights[name].append(len(part))
    out: dict[str, Any] = {"step": int(step), "temperatures": temps,
                           "median_T": float(np.median(list(temps.values())))}
    for k, v in rows.items():
        w = weights[k.split("_")[0]]
        if not v:
            raise ValueError(f"no {k.split('_')[0]} demonstrations for the snapshot fit")
        out[k] = float(np.average(v, weights=w))
    out["gap"] = out["heldout_nll_T1"] - out["train_nll_T1"]
    return out


# -- the level rule ---------------------------------------------------------------------------

def choose_levels(rows: Sequence[Mapping[str, Any]], targets: Sequence[float] = TARGET_TEMPERATURES
                  ) -> dict[int, int]:
    """{level: step} of the snapshots the rule picks (levels 1.. for ``targets``; see the design):
    nearest median T to each target in increasing order, ties to the earlier step, a target whose
    snapshot a lower one took takes the next later free snapshot (absent when none is later)."""
    ordered = sorted((r for r in rows if np.isfinite(float(r["median_T"]))), key=lambda r: r["step"])
    steps = [int(r["step"]) for r in ordered]
    temps = np.array([float(r["median_T"]) for r in ordered])
    taken: dict[int, int] = {}
    for level, target in enumerate(sorted(targets), start=1):
        if not steps:
            break
        i = int(np.argmin(np.abs(temps - target)))  # argmin keeps the first of equal distances
        used = set(taken.values())
        while i < len(steps) and steps[i] in used:
            i += 1
        if i < len(steps):
            taken[level] = steps[i]
    return taken


def control_level(run: str, primary: str = "peract") -> dict[int, int]:
    """{top level: step} of the control ``run``: its snapshot at the step of the primary run's top
    level (the design's control rule), from the primary's committed snapshot rows."""
    levels = choose_levels(read_rows(snapshot_rows_path(primary)))
    return {max(levels): levels[max(levels)]} if levels else {}


def read_rows(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []


def _append_row(path: Path, row: Mapping[str, Any]) -> None:
    kept = [r for r in read_rows(path) if r["step"] != row["step"]]
    write_atomic(path, "".join(json.dumps(r, sort_keys=True) + "\n"
                               for r in sorted([*kept, dict(row)], key=lambda r: r["step"])))


def export_candidate(run: str, step: int, snapshot: Path, parent: str, config: Any, row: Mapping[str, Any],
                     demo_records: Sequence[Mapping[str, Any]], out_dir: Path | None = None) -> Path:
    """Write the snapshot of ``run`` at ``step`` as committed-style weights
    (``<out>/<run>-step-<step>.pt`` and ``.json``: the parent's architecture and vocabulary, the
    parent sha256, the continuation config, demonstration seeds, step, the snapshot row)."""
    from ..heads.frozen import tensors_sha256
    from ..heads.pretrained import provenance
    from ..train.cliport import file_sha256

    out_dir = out_dir or candidates_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    name = f"{run}-step-{step:06d}"
    pt = out_dir / f"{name}.pt"
    write_atomic(pt, snapshot.read_bytes())
    info = provenance(parent)
    state = torch.load(pt, map_location="cpu", weights_only=True)
    record = {"name": name, "family": info.get("family", "cliport"), "file": pt.name,
              "file_sha256": file_sha256(pt), "state_dict_sha256": tensors_sha256(state),
              "architecture": info["architecture"],
              "vocabulary": info["vocabulary"], "parent": parent, "parent_sha256": info["file_sha256"],
              "config": config.to_dict(), "demonstrations": list(demo_records), "step": int(step),
              "snapshot": dict(row), "code_commit": code_commit(), "uanb_version": __version__,
              "torch": torch.__version__,
              "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    write_atomic(out_dir / f"{name}.json", json.dumps(record, indent=1) + "\n")
    return pt


def keep_candidates(run: str, chosen: Mapping[int, int], out_dir: Path | None = None) -> None:
    """Delete the candidates of ``run`` that no level holds any longer."""
    out_dir = out_dir or candidates_dir()
    keep = {f"{run}-step-{s:06d}" for s in chosen.values()}
    for p in out_dir.glob(f"{run}-step-*"):
        if p.stem not in keep:
            p.unlink()


def run_keyframe_continuation(run: str, workers: int = 2, threads: int = 1,
                              stop_after_seconds: float | None = None, log: Any = print) -> None:
    """Train the registered keyframe run ``run`` (resumable in ``runs/dial/<run>``), fitting and
    recording every snapshot as it is written and exporting the current level candidates."""
    from ..train import demos as demo_io
    from ..train import peract as peract_train
    from ..train.keyframe_heads import KeyframeTrainConfig, load_keyframes
    from ..train.keyframes import Keyframes

    entry = registered(run)
    if entry["family"] != "peract":
        raise ValueError(f"{run!r} is a {entry['family']}-style run; this runner trains the keyframe runs "
                         f"{', '.join(KEYFRAME_RUNS)}")
    config = KeyframeTrainConfig.from_dict(entry["config"])
    family = peract_train.FAMILY
    cal_paths = demo_io.ensure_all([demo_io.DemoSet(t, "calibration", 25) for t in config.tasks],
                                   workers=workers, progress=True)
    train_data, train_records = load_keyframes(config, "train", workers=workers)
    val_data, _ = load_keyframes(config, "validation", workers=workers)
    sets = {"calibration": Keyframes(cal_paths), "validation": val_data, "train": train_data}
    rows_path = snapshot_rows_path(run)

    def on_snapshot(step: int, path: Path) -> None:
        if any(r["step"] == step for r in read_rows(rows_path)):
            return
        head = family.load_weights(*_parent_name(config.parent))
        head.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        started = time.process_time()
        row = keyframe_snapshot_row(step, head, family, config, sets)
        row["fit_cpu_seconds"] = time.process_time() - started
        _append_row(rows_path, row)
        log(f"snapshot {step}: median T {row['median_T']:.3f}, held-out NLL {row['heldout_nll_T1']:.3f} "
            f"(fitted {row['heldout_nll_fitted']:.3f}), gap {row['gap']:.3f}")
        chosen = control_level(run) if entry["role"].startswith("control") else choose_levels(read_rows(rows_path))
        for s in chosen.values():
            snap = path.parent / f"step-{s:06d}.pt"
            if not snap.is_file():
                continue  # the control's step is not reached yet
            if not (candidates_dir() / f"{run}-step-{s:06d}.json").is_file():  # provenance last: the mark of done
                export_candidate(run, s, snap, config.parent, config,
                                 next(r for r in read_rows(rows_path) if r["step"] == s), train_records)
        keep_candidates(run, chosen)

    with torch_threads(int(threads)):
        # the state also goes to runs/resume/dial-<run> at every evaluation, in parts small enough
        # to commit, so a run cut off on one machine resumes on another
        out = peract_train.train(config, repo_root() / "runs" / "dial" / run, workers=workers, log=log,
                                 stop_after_seconds=stop_after_seconds, on_snapshot=on_snapshot,
                                 resume_dir=repo_root() / "runs" / "resume" / f"dial-{run}")
    log(f"{run}: {out.loop.stop_reason} at {out.loop.curve[-1]['step'] if out.loop.curve else 0} steps, "
        f"{out.loop.cpu_seconds / 3600:.2f} CPU-hours")


def run_cliport_continuation(workers: int = 2, threads: int = 1, stop_after_seconds: float | None = None,
                             log: Any = print) -> None:
    """Train (or resume) the registered CLIPort-style run (``runs/dial/cliport``), fitting the
    pick head's T on the first :data:`CLIPORT_CALIBRATION_DEMOS` calibration demonstrations of
    each training task as each snapshot is written, recording the row and exporting the current
    level candidates, as the keyframe runs do."""
    from ..train import cliport as cliport_train
    from ..train import demos as demo_io
    from ..train.cliport import TrainConfig

    entry = registered("cliport")
    config = TrainConfig.from_dict(entry["config"])
    cal_paths = demo_io.ensure_all([demo_io.DemoSet(t, "calibration", CLIPORT_CALIBRATION_DEMOS)
                                    for t in config.tasks], workers=workers, progress=True)
    train_data, train_records = cliport_train.load_demos(config, "train", workers=workers)
    val_data, _ = cliport_train.load_demos(config, "validation", workers=workers)
    sets = {"calibration": demo_io.load(cal_paths), "validation": val_data, "train": train_data}
    rows_path = snapshot_rows_path("cliport")

    def on_snapshot(step: int, path: Path) -> None:
        if any(r["step"] == step for r in read_rows(rows_path)):
            return
        head = cliport_train.head_for(config)
        head.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        started = time.process_time()
        row = cliport_snapshot_row(step, head, sets, config.tasks)
        row["fit_cpu_seconds"] = time.process_time() - started
        _append_row(rows_path, row)
        log(f"snapshot {step}: median pick T {row['median_T']:.3f}, held-out NLL {row['heldout_nll_T1']:.3f} "
            f"(fitted {row['heldout_nll_fitted']:.3f}), gap {row['gap']:.3f}")
        chosen = choose_levels(read_rows(rows_path))
        for s in chosen.values():
            snap = path.parent / f"step-{s:06d}.pt"
            if snap.is_file() and not (candidates_dir() / f"cliport-step-{s:06d}.json").is_file():
                export_candidate("cliport", s, snap, config.parent, config,
                                 next(r for r in read_rows(rows_path) if r["step"] == s), train_records)
        keep_candidates("cliport", chosen)

    with torch_threads(int(threads)):
        # as the keyframe runs: the state also goes to runs/resume/dial-cliport in committable
        # parts, so a run cut off on one machine resumes on another
        out = cliport_train.train(config, repo_root() / "runs" / "dial" / "cliport", workers=workers, log=log,
                                  stop_after_seconds=stop_after_seconds, on_snapshot=on_snapshot,
                                  resume_dir=repo_root() / "runs" / "resume" / "dial-cliport")
    log(f"cliport: {out.stop_reason} at {out.curve[-1]['step'] if out.curve else 0} steps, "
        f"{out.cpu_seconds / 3600:.2f} CPU-hours")


def _parent_name(parent: str) -> tuple[str, Path | None]:
    from ..heads.pretrained import split_weights_name

    return split_weights_name(parent)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.premise_dial", description=__doc__.split("\n")[0])
    parser.add_argument("--write-design", action="store_true", help="write figures/paper/09_design.json once")
    parser.add_argument("--run", choices=RUNS, help="train (or resume) a registered run")
    parser.add_argument("--workers", type=int, default=2, help="processes generating demonstrations (>= 1)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads while training (>= 1)")
    parser.add_argument("--max-hours", type=float, default=None, help="stop (resumably) after this many hours")
    args = parser.parse_args(argv)
    if args.workers < 1 or args.threads < 1 or (args.max_hours is not None and not args.max_hours > 0):
        print("error: --workers and --threads must be >= 1 and --max-hours > 0", file=sys.stderr)
        return 2
    try:
        if args.write_design:
            print(write_design())
        stop = None if args.max_hours is None else args.max_hours * 3600
        if args.run == "cliport":
            run_cliport_continuation(args.workers, args.threads, stop)
        elif args.run:
            run_keyframe_continuation(args.run, args.workers, args.threads, stop)
    except (ValueError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
