"""The premise dial's validation stage: each level's snapshot through its family's pipeline.

``python -m uanb.studies.premise_dial_levels --run peract --level 3`` (resumable: the episodes
are stored in ``runs/dial-levels/<run>-L<level>/`` as they finish). For one level of one run of
the design (``figures/paper/09_design.json``):

1. the level's snapshot — the committed candidate the level rule picked from the run's
   committed snapshot rows (:func:`uanb.studies.premise_dial.choose_levels`; the control run's
   level is its snapshot at the primary's top-level step) — loaded after its sha256 checks;
2. the family's temperatures fitted as its study fits them (PerAct-style: one T per task shared
   by the six heads, on the first 25 calibration demonstrations; CLIPort-style: pick and place
   T per task on 100);
3. the τ sweep the design registers (:func:`sweeps`; PerAct-style: sparse Algorithm 2 at T = 1
   and calibrated, exact Algorithm 1 calibrated, τ ∈ {3, 4, 5, 6} cm, the first 20 seeds of the
   validation sweep range of each of the eleven tasks; CLIPort-style: pick UA at T = 1 and
   calibrated, τ ∈ {1, 2, 3, 5} px, 50 seeds of each of the four main tasks; greedy on the same
   seeds), τ per variant by mean validation score (ties to the smaller τ), one-cell
   neighbourhoods refused;
4. written to ``figures/paper/09_validation_<run>.json`` (one entry per level: snapshot, sha256,
   temperatures, chosen τ, the sweep's rows, episodes and wall time, code commit, version) and
   the level's episodes to ``figures/paper/09_<run>-L<level>_validation.jsonl.gz``.

No test seed is touched here; the test stage reads these files through the pre-registration.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..artifacts import code_commit, repo_root, write_atomic
from . import premise_dial as dial


@dataclass(frozen=True)
class LevelSweep:
    """A family's registered validation of a level (the design's ``evaluation.tau_sweep``): the
    swept variants, the τ grid (the family's unit: cm or px), sweep seeds per task, calibration
    demonstrations per task, the head whose fitted T is the dial's, and the tasks (None: the
    run's training tasks)."""

    variants: tuple[str, ...]
    taus: tuple[float, ...]
    seeds: int
    calibration: int
    dial_head: str
    tasks: tuple[str, ...] | None = None


def sweeps() -> dict[str, LevelSweep]:
    """{family: LevelSweep}, as the design registers them."""
    from .cliport.family import MAIN_TASKS

    return {"peract": LevelSweep(("sparse_T1", "sparse_cal", "exact_cal"), (3.0, 4.0, 5.0, 6.0), 20, 25,
                                 "translation"),
            "cliport": LevelSweep(("ua_pick_T1", "ua_pick_cal"), (1.0, 2.0, 3.0, 5.0), 50, 100, "pick",
                                  tuple(MAIN_TASKS))}


def level_steps(run: str) -> dict[int, int]:
    """{level: snapshot step} of ``run`` by the design's rule, from the committed snapshot rows."""
    if run not in dial.RUNS:
        raise ValueError(f"unknown run {run!r}; the design's runs: {', '.join(dial.RUNS)}")
    if run == "peract-control":
        return dial.control_level(run)
    return dial.choose_levels(dial.read_rows(dial.snapshot_rows_path(run)))


def level_weights(run: str, level: int) -> tuple[int, Path]:
    """(step, path without suffix) of the committed candidate of ``run`` at ``level``;
    ValueError naming what is missing."""
    steps = level_steps(run)
    if level not in steps:
        raise ValueError(f"run {run!r} has no level {level}; its levels by the design's rule: "
                         f"{dict(sorted(steps.items())) or 'none (no snapshot rows committed)'}")
    step = steps[level]
    stem = dial.candidates_dir() / f"{run}-step-{step:06d}"
    if not stem.with_suffix(".pt").is_file() or not stem.with_suffix(".json").is_file():
        raise ValueError(f"level {level} of {run!r} is the snapshot at step {step}, but {stem}.pt/.json "
                         "is not committed")
    return step, stem


def study_family(run: str) -> Any:
    """The run's study family restricted to the design's swept variants and τ grid."""
    family = dial.registered(run)["family"]
    if family == "peract":
        from .keyframe.peract import PERACT as base
    else:
        from .cliport.family import CLIPORT as base
    sweep = sweeps()[family]
    return replace(base, variants=tuple(base.variant(v) for v in sweep.variants), taus=sweep.taus)


def output_path(run: str, root: Path | None = None) -> Path:
    return (root or repo_root() / "figures" / "paper") / f"09_validation_{run}.json"


def records_path(run: str, level: int, root: Path | None = None) -> Path:
    return (root or repo_root() / "figures" / "paper") / f"09_{run}-L{level}_validation.jsonl.gz"


def _fit_seeds(study: Any, checkpoint: str, tasks: Sequence[str], n_demos: int) -> dict[str, list[int]]:
    """{task: [first, last] calibration seed} of the fits of ``checkpoint`` on ``n_demos``
    demonstrations, read from the study's calibration store."""
    stored = json.loads(study.calibration_store.path.read_text()) if study.calibration_store.path.is_file() else {}
    out = {}
    for fit in stored.values():
        if fit.get("checkpoint_hash") == checkpoint and fit.get("task") in tasks and fit.get("n_demos") == n_demos:
            out[fit["task"]] = [min(fit["seeds"]), max(fit["seeds"])]
    return out


def validate_level(run: str, level: int, workers: int = 2, run_dir: Path | None = None,
                   n_seeds: int | None = None, n_calibration: int | None = None,
                   tasks: Sequence[str] | None = None, out_root: Path | None = None, log: Any = print) -> Path:
    """Steps 1-4 of the module docstring for one level; returns the JSON it updated. ``n_seeds``,
    ``n_calibration`` and ``tasks`` other than the design's write to ``out_root`` only (a
    smaller run is never mistaken for the registered one)."""
    from ..evaluate.records import write_compact
    from .committed import record_in_manifest, unique_configurations
    from .pipeline import Study

    if run not in dial.RUNS:
        raise ValueError(f"unknown run {run!r}; the design's runs: {', '.join(dial.RUNS)}")
    sweep = sweeps()[dial.registered(run)["family"]]
    registered_run = (n_seeds in (None, sweep.seeds) and n_calibration in (None, sweep.calibration)
                      and tasks is None)
    n_seeds, n_calibration = int(n_seeds or sweep.seeds), int(n_calibration or sweep.calibration)
    if not registered_run and out_root is None:
        raise ValueError("a sweep smaller than the design's (seeds, calibration demonstrations or tasks) must "
                         "name out_root: figures/paper holds the registered run only")
    step, stem = level_weights(run, level)
    family = study_family(run)
    tasks = list(tasks or sweep.tasks or dial.registered(run)["config"]["tasks"])
    run_dir = Path(run_dir or repo_root() / "runs" / "dial-levels" / f"{run}-L{level}")
    study = Study(family, run_dir, weights=str(stem), workers=workers, bf16=False)
    started = time.perf_counter()
    temperatures, fits = study.temperatures(tasks, n_calibration)
    median_t = float(np.median([temperatures[t][sweep.dial_head] for t in tasks]))
    log(f"{run} level {level} (step {step}): median fitted T {median_t:.3f} over {len(tasks)} tasks")
    chosen, rows = study.sweep(tasks, n_seeds, temperatures, sweep.taus)
    seconds = time.perf_counter() - started
    checkpoint = study.policy.checkpoint_hash
    records = [r for r in study.validation_store().records() if r.get("checkpoint_hash") == checkpoint]
    path = output_path(run, out_root)
    body = json.loads(path.read_text()) if path.is_file() else {"run": run, "design": dial.DESIGN_NAME, "levels": {}}
    info = json.loads(stem.with_suffix(".json").read_text())
    body["levels"][str(level)] = {
        "level": level, "step": step, "weights": stem.name, "file_sha256": info["file_sha256"],
        "checkpoint_hash": checkpoint, "tasks": tasks, "temperatures": temperatures,
        "median_T": median_t, "snapshot_median_T": info["snapshot"]["median_T"],
        "fit_seeds": _fit_seeds(study, checkpoint, tasks, n_calibration), "fits": fits,
        "sweep": {"variants": list(sweep.variants), f"taus_{family.tau_unit}": list(sweep.taus),
                  "seeds_per_task": n_seeds, "calibration_demos": n_calibration, "chosen": chosen, "rows": rows},
        "episodes": len(records), "wall_seconds": round(seconds, 1),
        "code_commit": code_commit(), "uanb_version": __version__,
    }
    write_atomic(path, json.dumps(body, indent=1, sort_keys=True, default=float) + "\n")
    written = write_compact(records_path(run, level, out_root), unique_configurations(records, "validation"))
    if out_root is None:  # the committed records folder's checksum manifest lists every records file
        record_in_manifest(written)
    log(f"{run} level {level}: τ {chosen}; {len(records)} episodes in {seconds / 60:.1f} min "
        f"({len(records) / max(seconds, 1e-9):.2f} episodes/s); written to {path}")
    return path


#: the design's colour shift: each unseen-colours task beside its seen-colours counterpart
SHIFT_PAIRS: dict[str, str] = {
    "stack-block-pyramid-seq-unseen-colors": "stack-block-pyramid-seq-seen-colors",
    "assembling-kits-seq-unseen-colors": "assembling-kits-seq-seen-colors",
    "put-block-in-bowl-unseen-colors": "put-block-in-bowl-seen-colors",
    "towers-of-hanoi-seq-unseen-colors": "towers-of-hanoi-seq-seen-colors",
}
SHIFT_CALIBRATION_DEMOS = 100
#: validation sweep seeds whose instructions the colour-word report reads (no episode is run)
SHIFT_WORD_SEEDS = 20


def shift_path(root: Path | None = None) -> Path:
    return (root or repo_root() / "figures" / "paper") / "09_shift_cliport.json"


def colour_words(tokenizer: Any, tasks: Sequence[str], n_seeds: int = SHIFT_WORD_SEEDS) -> dict[str, Any]:
    """What the text encoder receives under the colour shift, per task: the instructions of the
    first ``n_seeds`` validation sweep seeds, the words ``tokenizer`` maps to ``<unk>``, and the
    colour words in its vocabulary that no training instruction holds (training scenes use the
    seen colours only): their embeddings were never trained."""
    from ..sim import make, splits
    from ..sim.objects.palette import SEEN_COLORS, UNSEEN_COLORS

    never_trained = set(UNSEEN_COLORS) - set(SEEN_COLORS)  # training scenes draw the seen colours only
    out = {}
    for task in tasks:
        texts = []
        with make(task) as env:
            for seed in splits.validation_seeds("sweep", n_seeds):
                obs, _ = env.reset(seed=int(seed))
                texts.append(str(obs["instruction"]))
        unknown = sorted({w for t in texts for w in tokenizer.unknown(t)})
        words = {w.strip(".,") for t in texts for w in t.split()}
        untrained = sorted(w for w in words & never_trained if w in tokenizer.index)
        out[task] = {"instructions": len(texts), "examples": texts[:3], "unknown_to_tokenizer": unknown,
                     "in_vocabulary_never_in_training": untrained}
    return out


def shift_stage(workers: int = 2, run_dir: Path | None = None, n_calibration: int = SHIFT_CALIBRATION_DEMOS,
                out_root: Path | None = None, log: Any = print) -> Path:
    """The colour shift's calibration (no training, no episode): the committed CLIPort-style head's
    pick and place T fitted on ``n_calibration`` calibration demonstrations of each unseen-colours
    task and of its seen counterpart, with the fits' NLL before and after, and
    :func:`colour_words`; written to ``figures/paper/09_shift_cliport.json``."""
    from .cliport.study import CLIPortStudy

    if n_calibration != SHIFT_CALIBRATION_DEMOS and out_root is None:
        raise ValueError("a shift fit on other than the design's 100 demonstrations must name out_root")
    run_dir = Path(run_dir or repo_root() / "runs" / "dial-levels" / "cliport-shift")
    study = CLIPortStudy(run_dir, workers=workers, bf16=False)
    tasks = [t for pair in SHIFT_PAIRS.items() for t in pair]
    started = time.perf_counter()
    temperatures, fits = study.temperatures(tasks, n_calibration)
    above = [t for t in SHIFT_PAIRS if temperatures[t]["pick"] > 1.0]
    body = {"design": dial.DESIGN_NAME, "weights": study.weights, "checkpoint_hash": study.policy.checkpoint_hash,
            "calibration_demos": n_calibration, "pairs": SHIFT_PAIRS, "temperatures": temperatures, "fits": fits,
            "unseen_pick_T_above_1": above,
            "colour_words": colour_words(study.policy.head.tokenizer, list(SHIFT_PAIRS)),
            "wall_seconds": round(time.perf_counter() - started, 1),
            "code_commit": code_commit(), "uanb_version": __version__}
    path = shift_path(out_root)
    write_atomic(path, json.dumps(body, indent=1, sort_keys=True, default=float) + "\n")
    for unseen, seen in SHIFT_PAIRS.items():
        log(f"{unseen:<40} pick T {temperatures[unseen]['pick']:.2f} (seen {temperatures[seen]['pick']:.2f})")
    log(f"pick T > 1 on {len(above)} of {len(SHIFT_PAIRS)} unseen-colours tasks; written to {path}")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.premise_dial_levels",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--run", choices=dial.RUNS)
    parser.add_argument("--level", type=int, help="1, 2 or 3 (the control run: its one level)")
    parser.add_argument("--shift", action="store_true",
                        help="the CLIPort-style colour shift's temperature fits instead of a level")
    parser.add_argument("--workers", type=int, default=2, help="episode processes (>= 1)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        print("error: --workers must be >= 1", file=sys.stderr)
        return 2
    if args.shift == (args.run is not None or args.level is not None) or \
            (not args.shift and (args.run is None or args.level is None)):
        print("error: give --run and --level, or --shift alone", file=sys.stderr)
        return 2
    try:
        if args.shift:
            shift_stage(args.workers)
        else:
            validate_level(args.run, args.level, args.workers)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
