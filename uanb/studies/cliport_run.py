"""Run the CLIPort-style study in the background, resumably: ``python -m uanb.studies.cliport_run``.

Stages, in order (each is cached or resumable in the run directory, so an interrupted run
goes on where it stopped): per-task calibration (collect + fit), the validation τ sweep, the
calibration-set-size study (held-out ECE), the first ``--first-test`` test episodes per task,
the size study's validation rewards, then the remaining test episodes up to ``--test``.
Notebooks 04 and 07 in paper mode read what this run stored.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ..artifacts import repo_root
from ..modes import CLIPORT_STUDY
from ..sim.registry import PAPER_TASKS
from . import cliport as st


@dataclass(frozen=True)
class Settings:
    """A mode's sizes (demonstrations and episodes per task), from :data:`uanb.modes.CLIPORT_STUDY`."""

    run_dir: str  # relative to the repository root
    n_cal: int
    n_holdout: int
    sizes: tuple[int, ...]
    n_val: int
    n_val_gain: int
    taus_px: tuple[float, ...]
    n_test: int
    first_test: int


#: Settings field → its name in :data:`uanb.modes.CLIPORT_STUDY` (shared with notebooks 04 and 07).
STUDY_NAMES = {"run_dir": "run_dir", "n_cal": "n_calibration", "n_holdout": "n_holdout",
               "sizes": "calibration_sizes", "n_val": "n_validation", "n_val_gain": "n_validation_gain",
               "taus_px": "taus_px", "n_test": "n_test", "first_test": "first_test"}


def settings(mode: str) -> Settings:
    """The run's sizes for ``mode`` (quick or paper)."""
    if mode not in CLIPORT_STUDY:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(CLIPORT_STUDY)}")
    p = CLIPORT_STUDY[mode]
    return Settings(**{f: tuple(p[n]) if isinstance(p[n], list) else p[n] for f, n in STUDY_NAMES.items()})


MODES = {mode: settings(mode) for mode in CLIPORT_STUDY}


def _collect_task(args: tuple[str, str, int, str, str]) -> str:
    import torch

    torch.set_num_threads(1)
    run_dir, task, n, split, weights = args
    study = st.CLIPortStudy(run_dir, weights=weights, progress=False)
    study.calibration_data(task, n, split)
    return task


def collect_all(run_dir: Path, tasks, n: int, split: str, weights: str | None, workers: int) -> None:
    """Spool calibration logits for every task, ``workers`` tasks at a time."""
    args = [(str(run_dir), t, n, split, weights) for t in tasks]
    with ProcessPoolExecutor(workers) as pool:
        for task in pool.map(_collect_task, args):
            print(f"  spooled {n} {split} demonstrations of {task}", flush=True)


def run(mode: str = "paper", run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
        weights: str | None = None) -> None:
    from ..sim import splits

    s = MODES[mode]
    test_split = splits.reported_split(mode)
    run_dir = Path(run_dir) if run_dir else repo_root() / s.run_dir
    tasks = list(PAPER_TASKS)
    study = st.CLIPortStudy(run_dir, weights=weights, workers=workers)
    t0 = time.perf_counter()

    def stage(name: str) -> None:
        print(f"[{(time.perf_counter() - t0) / 60:6.1f} min] {name}", flush=True)

    stage(f"calibration: {s.n_cal} demonstrations per task")
    collect_all(run_dir, tasks, s.n_cal, "calibration", weights, workers)
    temps, _ = study.temperatures(tasks, s.n_cal)
    stage(f"τ sweep on {s.n_val} validation seeds per task")
    taus, _ = study.sweep(tasks, s.n_val, temps, s.taus_px)
    print(f"  chosen τ (px): {taus}", flush=True)
    stage("calibration-set size: held-out demonstrations")
    collect_all(run_dir, st.MAIN_TASKS, s.n_holdout, "holdout", weights, workers)
    study.size_study(st.MAIN_TASKS, s.sizes, s.n_holdout)
    stage(f"test: first {s.first_test} episodes per task")
    study.test(tasks, s.first_test, taus, temps, split=test_split)
    stage("calibration-set size: validation rewards")
    st.save_json(run_dir / "size_study_gain.json",
                 study.size_gain(st.MAIN_TASKS, s.sizes, s.n_val_gain, taus["ua_pick_cal"]))
    stage(f"test: up to {s.n_test} episodes per task (seed-major)")
    step = max(s.first_test, 50)
    for n in range(s.first_test + step, s.n_test + step, step):
        study.test(tasks, min(n, s.n_test), taus, temps, split=test_split)
        stage(f"  {min(n, s.n_test)} test episodes per task stored")
    stage("done")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=sorted(MODES), default="paper")
    parser.add_argument("--run-dir", default=None,
                        help="default: the mode's directory (runs/cliport, runs/cliport-quick)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--weights", default=None)
    args = parser.parse_args(argv)
    run(args.mode, args.run_dir, args.workers, args.weights)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
