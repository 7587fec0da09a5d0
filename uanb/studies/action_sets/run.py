"""``python -m uanb.studies.action_sets --family cliport``: score a family's conformal pool.

Per task (resumable: a task already in the output file with the same settings is skipped; the
file is rewritten atomically after each task), with the committed head in fp32:

1. spool the deciding head's logits on ``n_pool`` successful expert demonstrations of the
   calibration split from seed 10 500 (:data:`.pool.POOL_START`), checked disjoint from the
   seeds the task's committed temperature was fitted on;
2. at T = 1 and at the committed T: the expert's score at every step under every score;
3. on :data:`N_SET_SPLITS` random halves of the pool and each α of :data:`ALPHAS`: q̂ from the
   calibration half's demonstration scores (the maximum over steps), and the mean size,
   pieces, diameter and unambiguity of the sets on the test half's steps.

The output (``figures/paper/10_conformal_pool_<family>.json``) holds no map, only those numbers;
the validity analysis (:mod:`.validity`) and notebook 10 read it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ... import __version__
from ...artifacts import code_commit, repo_root, write_atomic
from ...conformal import check_alpha, conformal_quantile
from . import pool as pl
from . import scores as sc

ALPHAS: tuple[float, ...] = (0.05, 0.1, 0.2)
#: random halves of the pool on which the sets' shapes are measured (the coverage check in
#: :mod:`.validity` resamples its own, many more, from the stored scores)
N_SET_SPLITS = 5
SPLIT_SEED = 31
FORMAT = 1


def output_path(family: str, root: Path | None = None) -> Path:
    return (root or repo_root() / "figures" / "paper") / f"10_conformal_pool_{family}.json"


def _study(family: str, run_dir: Path) -> Any:
    if family == "cliport":
        from ..cliport.study import CLIPortStudy

        return CLIPortStudy(run_dir, bf16=False)
    from ..keyframe.peract import PerActStudy

    return PerActStudy(run_dir, bf16=False)


#: α at which a family's set diameters are measured, where not at every α: the diameter compares
#: every pair of a set's boundary cells (O(m²)), minutes per task on the 50³ voxel grid
DIAMETER_ALPHAS: dict[str, tuple[float, ...]] = {"peract": (0.1,)}


def settings(setup: pl.FamilySetup, n_pool: int, checkpoint: str) -> dict[str, Any]:
    """What a task's numbers depend on; a stored task with other settings is recomputed."""
    out = {"format": FORMAT, "head": setup.head, "checkpoint": checkpoint, "n_pool": n_pool,
           "pool_start_seed": pl.POOL_START, "tau": setup.tau, "tau_label": setup.tau_label,
           "metric": setup.metric, "closed": setup.closed, "alphas": list(ALPHAS), "n_set_splits": N_SET_SPLITS,
           "split_seed": SPLIT_SEED, "u_seed": sc.U_SEED, "precision": "fp32", "fit_demos": setup.n_fit}
    if setup.name in DIAMETER_ALPHAS:
        out["diameter_alphas"] = list(DIAMETER_ALPHAS[setup.name])
    return out


def score_task(study: Any, setup: pl.FamilySetup, task: str, n_pool: int, log=print) -> dict[str, Any]:
    """One task's pool: seeds, the committed T, every step's expert score per (T, score), and
    the sets' shapes per (T, score, α) on the random halves (see the module docstring)."""
    from ..pipeline.spooling import spooled_seeds

    grid = setup.grid()
    checkpoint = study.policy.checkpoint_hash
    fit = pl.committed_fit(setup, task, checkpoint)
    start = time.perf_counter()
    data = study.calibration_data(task, n_pool, "calibration", start=pl.POOL_START)[setup.head]
    seeds = spooled_seeds(study.policy, task, "calibration", n_pool, study.run_dir, start=pl.POOL_START)
    pl.check_disjoint(seeds, fit["seeds"], task)
    demos = pl.per_demo(data.logits, data.targets, data.demo)
    temperature = float(fit["temperatures"][setup.head])
    log(f"{task}: {len(demos)} demonstrations, {len(data.demo)} steps spooled in {time.perf_counter() - start:.0f} s; "
        f"T = {temperature:.3f}")
    u_all = np.random.default_rng(sc.U_SEED).random(len(data.demo))
    bounds = np.cumsum([0] + [len(t) for _, t in demos])
    halves = sc.random_halves(len(demos), N_SET_SPLITS, SPLIT_SEED)
    dilate = sc.dilation_cells(grid)
    out_scores: dict[str, dict[str, list[list[float]]]] = {}
    out_sets: dict[str, dict[str, dict[str, list[dict[str, Any]]]]] = {}
    for label, t in (("T1", 1.0), ("cal", temperature)):
        probs = [sc.probabilities(x, t, grid) for x, _ in demos]
        out_scores[label], out_sets[label] = {}, {}
        for score in sc.SCORE_NAMES:
            tick = time.perf_counter()
            cells = [sc.step_cells(p, score, u_all[bounds[i]:bounds[i + 1]], grid, setup.tau, setup.metric,
                                   setup.closed) for i, p in enumerate(probs)]
            steps = [sc.expert_scores(c, tg) for c, (_, tg) in zip(cells, demos)]
            out_scores[label][score] = [s.tolist() for s in steps]
            per_demo = sc.demo_max(steps)
            rows: dict[str, list[dict[str, Any]]] = {}
            for alpha in ALPHAS:
                rows[str(alpha)] = []
                try:
                    check_alpha(alpha, len(halves[0]))
                except ValueError:  # too few calibration demonstrations for this α: no set
                    continue
                for k, cal in enumerate(halves):
                    test = np.setdiff1d(np.arange(len(demos)), cal)
                    q = conformal_quantile(per_demo[cal], alpha)
                    measure = alpha in DIAMETER_ALPHAS.get(setup.name, ALPHAS)
                    shape = [sc.set_shape(cells[d], q, grid, dilate, diameter=measure) for d in test]
                    merged = {key: np.concatenate([s[key] for s in shape]) for key in shape[0]}
                    covered = [bool(np.all(steps[d] <= q)) for d in test]
                    rows[str(alpha)].append({"split": k, "quantile": q, "demo_coverage": float(np.mean(covered)),
                                             "step_coverage": float(np.mean(np.concatenate(
                                                 [steps[d] <= q for d in test]))),
                                             **sc.summarise(merged)})
            out_sets[label][score] = rows
            del cells
            log(f"  {task} {label} {score}: {time.perf_counter() - tick:.1f} s")
        del probs
    return {"seeds": seeds, "temperature": temperature, "fit_seeds": [min(fit["seeds"]), max(fit["seeds"])],
            "steps_per_demo": [len(t) for _, t in demos], "dilate_cells": dilate,
            "scores": sc.rounded(out_scores), "sets": sc.rounded(out_sets)}


def run(family: str, tasks: Sequence[str] | None = None, n_pool: int | None = None, run_dir: Path | None = None,
        out: Path | None = None, log=print) -> Path:
    """Score every task of ``family`` (or ``tasks``) into :func:`output_path`, resumably."""
    setup = pl.setups()[family]
    n = int(n_pool or setup.n_pool)
    path = out or output_path(family)
    run_dir = Path(run_dir or repo_root() / "runs" / f"conformal-{family}")
    study = _study(family, run_dir)
    wanted = settings(setup, n, study.policy.checkpoint_hash)
    body = json.loads(path.read_text()) if path.is_file() else {}
    body = body if body.get("settings") == wanted else {"settings": wanted, "tasks": {}}
    body.setdefault("family", family)
    for task in tasks or setup.tasks:
        if task in body["tasks"]:
            log(f"{task}: stored, skipped")
            continue
        body["tasks"][task] = {**score_task(study, setup, task, n, log), "code_commit": code_commit(),
                             "uanb_version": __version__}
        write_atomic(path, json.dumps(body, sort_keys=True, separators=(",", ":")) + "\n")
        log(f"{task}: written to {path}")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.action_sets", description=__doc__.split("\n")[0])
    parser.add_argument("--family", required=True, choices=("cliport", "peract"))
    parser.add_argument("--tasks", nargs="*", default=None, help="default: every task of the family")
    parser.add_argument("--n-pool", type=int, default=None, help="demonstrations per task (>= 4)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output JSON (default: figures/paper/10_conformal_pool_<family>.json)")
    parser.add_argument("--run-dir", type=Path, default=None, help="spool folder (default: runs/conformal-<family>)")
    args = parser.parse_args(argv)
    if args.n_pool is not None and args.n_pool < 4:
        print("--n-pool must be at least 4 (two demonstrations each side of a split)", file=sys.stderr)
        return 2
    known = pl.setups()[args.family].tasks
    unknown = [t for t in args.tasks or () if t not in known]
    if unknown:
        print(f"unknown task(s) {unknown} for {args.family}; known: {', '.join(known)}", file=sys.stderr)
        return 2
    run(args.family, args.tasks, args.n_pool, args.run_dir, args.out)
    return 0
