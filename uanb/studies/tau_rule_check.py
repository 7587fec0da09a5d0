"""The τ rule against the validation sweeps: for a premise-dial level (or a committed study), the τ
:func:`uanb.evaluate.tau_rule.choose_tau` picks from the calibration demonstrations alone beside
the τ the sweep picked from episodes.

``python -m uanb.studies.tau_rule_check --run cliport --level 1 [--holdout N]`` reads the rule
from ``figures/paper/08_tau_rule_design.json`` (radius, metric, arms, frozen before any hit rate),
the level's temperatures and sweep rows from ``figures/paper/09_validation_<run>.json``, spools
(or reuses) the level's calibration logits in its run directory, and writes
``figures/paper/08_tau_rule_<run>-L<level>.json``: per arm the rule's outcome (hits per task and
τ, the chosen τ per task and for the study, the bootstrap's frequencies), the swept τ, the
validation score per τ (mean over tasks of the family's metric), optionally the hit rates on
``N`` held-out demonstrations per task, and the seconds each took.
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

from .._cli import exit_code
from ..artifacts import code_commit, repo_root, write_atomic
from ..evaluate.tau_rule import StepsOfTask, choose_tau, offline_hits
from . import premise_dial as dial
from . import premise_dial_levels as levels

DESIGN = "08_tau_rule_design.json"


def design(root: Path | None = None) -> dict[str, Any]:
    return json.loads(((root or repo_root() / "figures" / "paper") / DESIGN).read_text())


def output_path(run: str, level: int, root: Path | None = None) -> Path:
    return (root or repo_root() / "figures" / "paper") / f"08_tau_rule_{run}-L{level}.json"


def _family_rule(family: str) -> dict[str, Any]:
    rule = design()["families"][family]
    return {"radius": float(rule["success_radius"]["value_m"]), "metric": rule["success_radius"]["metric"],
            "head": rule["head"]}


def _design_arms(key: str) -> tuple[str, ...]:
    """The arms the design file names for ``key`` (a study's one arm; the premise dial's per family)."""
    rule = design()["families"][key]
    return (rule["arm"],) if "arm" in rule else ()


def validation_scores(rows: Sequence[dict[str, Any]], variant: str, taus: Sequence[float], metric: str
                      ) -> dict[str, float]:
    """{τ: mean over tasks of the sweep's ``metric``} of ``variant`` (its rows ``variant@τ``)."""
    out = {}
    for t in taus:
        vals = [r[metric] for r in rows if r["method"] == f"{variant}@{t:g}"]
        out[f"{t:g}"] = float(np.mean(vals)) if vals else float("nan")
    return out


def check_level(run: str, level: int, n_holdout: int = 0, workers: int = 2, run_dir: Path | None = None,
                log: Any = print) -> Path:
    """The comparison of the module docstring for one validated level; returns the file written."""
    from .pipeline import Study

    family_name = dial.registered(run)["family"]
    validated = json.loads(levels.output_path(run).read_text())["levels"].get(str(level))
    if validated is None:
        raise ValueError(f"{run} level {level} has no validation in {levels.output_path(run).name}: run "
                         f"python -m uanb.studies.premise_dial_levels --run {run} --level {level} first")
    sweep = levels.sweeps()[family_name]
    rule = _family_rule(family_name)
    step, stem = levels.level_weights(run, level)
    family = levels.study_family(run)
    run_dir = Path(run_dir or repo_root() / "runs" / "dial-levels" / f"{run}-L{level}")
    study = Study(family, run_dir, weights=str(stem), workers=workers, bf16=False)
    if study.policy.checkpoint_hash != validated["checkpoint_hash"]:
        raise ValueError(f"{stem.name} is not the snapshot {run} level {level} was validated with")
    tasks = list(validated["tasks"])
    temperatures = {t: validated["temperatures"][t][rule["head"]] for t in tasks}
    started = time.perf_counter()
    data = {}
    for task in tasks:
        d = study.calibration_data(task, sweep.calibration)[rule["head"]]
        data[task] = StepsOfTask(d.logits, d.targets, d.demo)
    spool_seconds = time.perf_counter() - started
    rule = {**rule, "arms": tuple(design()["families"]["premise-dial"]["arms"][family_name])}
    arms = compare_arms(study, family, data, tasks, temperatures, sweep.variants, tuple(sweep.taus),
                        validated["sweep"]["rows"], validated["sweep"]["chosen"], rule, n_holdout,
                        f"{run} level {level}", log)
    body = {"run": run, "level": level, "step": step, "family": family_name, "design": DESIGN,
            "success_radius_m": rule["radius"], "metric": rule["metric"], "head": rule["head"],
            "tau_unit": family.tau_unit, "calibration_demos_per_task": sweep.calibration, "arms": arms,
            "spool_seconds": round(spool_seconds, 1), "sweep_wall_seconds": validated["wall_seconds"],
            "code_commit": code_commit()}
    path = output_path(run, level)
    write_atomic(path, json.dumps(body, indent=1, sort_keys=True) + "\n")
    log(f"written to {path}")
    return path


def compare_arms(study: Any, family: Any, data: dict[str, StepsOfTask], tasks: Sequence[str],
                 temperatures: dict[str, float], variants: Sequence[str], taus: tuple[float, ...],
                 rows: Sequence[dict[str, Any]], swept: dict[str, float], rule: dict[str, Any], n_holdout: int,
                 label: str, log: Any) -> dict[str, Any]:
    """Per arm: the rule on ``data`` against the sweep's τ and its validation score per τ, and
    (``n_holdout`` > 0) the hit rates on held-out demonstrations."""
    grid = family.grids[rule["head"]]
    design_arms = set(rule.get("arms", ()))
    arms = {}
    for variant in variants:
        temps = temperatures if variant.endswith("cal") else dict.fromkeys(tasks, 1.0)
        outcome = choose_tau(data, rule["head"], grid, lambda t, v=variant: family.ua_method(v, t), taus, temps,
                             rule["radius"], rule["metric"], progress=lambda msg, v=variant: log(f"  {v} {msg}"))
        entry = {"rule": outcome.to_dict(), "swept_tau": float(swept[variant]),
                 "design_arm": variant in design_arms,
                 "validation_score": validation_scores(rows, variant, taus, family.metric),
                 "agree": bool(outcome.chosen == float(swept[variant]))}
        if n_holdout:
            t_held = time.perf_counter()
            held = {}
            for task in tasks:
                h = study.calibration_data(task, n_holdout, split="holdout")[rule["head"]]
                hits = offline_hits(StepsOfTask(h.logits, h.targets, h.demo), rule["head"], grid,
                                    [family.ua_method(variant, t) for t in taus], temps[task],
                                    rule["radius"], rule["metric"])
                held[task] = [float(v) for v in hits.mean(axis=1)]
            entry["heldout_hit_rates"] = held
            entry["heldout_seconds"] = round(time.perf_counter() - t_held, 1)
        arms[variant] = entry
        log(f"{label} {variant}: rule tau {outcome.chosen:g} (bootstrap {outcome.bootstrap['study']}), "
            f"swept {entry['swept_tau']:g}; {outcome.seconds:.1f} s")
    return arms


#: the committed studies the rule is compared with: (family module attribute, records prefix,
#: the arms, the family key of the design file)
COMMITTED = {"cliport": ("04", ("ua_pick_T1", "ua_pick_cal"), "cliport"),
             "peract": ("05", ("sparse_T1", "sparse_cal"), "peract"),
             "peract-exact": ("05b", ("exact_cal",), "peract-exact"),
             "rvt": ("06", ("exact_cal",), "rvt")}
#: the run directory whose spools a study reads (05b's calibration demonstrations are 05's, same head)
SPOOL_DIRS = {"cliport": "cliport", "peract": "peract", "peract-exact": "peract", "rvt": "rvt"}


def committed_family(name: str) -> Any:
    if name == "cliport":
        from .cliport.family import CLIPORT

        return CLIPORT
    if name == "peract-exact":
        from .keyframe.peract_exact import PERACT_EXACT

        return PERACT_EXACT
    if name == "rvt":
        from .keyframe.rvt import RVT

        return RVT
    from .keyframe.peract import PERACT

    return PERACT


def expert_candidates(targets: Any, grid: Any) -> np.ndarray:
    """The expert's candidate point (flat index) of each step of an RVT-style spool, whose
    targets are per-view Gaussian heatmaps at the expert position's pixels: RVT's own recovery
    applied to them (the candidate whose projections carry the most target mass on average;
    within a voxel of the expert's position)."""
    from ..selection.multiview import recover_point

    shape = grid.candidates.shape
    return np.array([np.ravel_multi_index(recover_point(np.asarray(t, dtype=np.float32), grid.sampler), shape)
                     for t in targets], dtype=np.int64)


def study_output_path(name: str, root: Path | None = None) -> Path:
    return (root or repo_root() / "figures" / "paper") / f"08_tau_rule_{name}.json"


def check_study(name: str, n_holdout: int = 0, workers: int = 2, run_dir: Path | None = None,
                log: Any = print) -> Path:
    """The comparison for a committed study: its pre-registered temperatures, its committed sweep
    (recomputed from its validation records), the rule on its calibration demonstrations spooled
    by the committed head (fp32 on this machine) in ``run_dir`` (default runs/tau-rule/NAME)."""
    from .committed import CommittedStudy
    from .pipeline import Study

    if name not in COMMITTED:
        raise ValueError(f"study must be one of {sorted(COMMITTED)}, got {name!r}")
    prefix, variants, key = COMMITTED[name]
    family = committed_family(name)
    paper = repo_root() / "figures" / "paper"
    body = json.loads((paper / f"{prefix}_study.json").read_text())
    prereg = json.loads((paper / f"{prefix}_preregistration.json").read_text())
    rule = _family_rule(key)
    taus = tuple(float(t) for t in design()["families"][key][f"taus_{family.tau_unit}"])
    tasks = list(body["taus"]["tasks"])
    all_temps = prereg["plan"]["temperatures"]
    if "sweep_rows" in body:  # the exact arm (05b) stores its sweep's summary rows and choice itself
        swept, rows = {k: float(v) for k, v in body["taus"]["chosen"].items()}, body["sweep_rows"]
    else:  # the other studies' sweeps are recomputed from their validation records and checked
        swept, rows = CommittedStudy(family, paper, prefix).sweep(tasks, body["settings"]["n_validation"], all_temps,
                                                                  body["settings"][f"taus_{family.tau_unit}"])
    study = Study(family, Path(run_dir or repo_root() / "runs" / "tau-rule" / SPOOL_DIRS[name]),
                  weights=body["weights"], workers=workers, bf16=False)
    started = time.perf_counter()
    n_cal = int(body["settings"]["n_calibration"])
    registered_n = int(design()["families"][key]["calibration_demos_per_task"])
    if n_cal != registered_n:
        raise ValueError(f"study {prefix} fitted on {n_cal} calibration demonstrations per task, the design names "
                         f"{registered_n}")
    rule = {**rule, "arms": _design_arms(key)}
    data = {}
    for task in tasks:
        d = study.calibration_data(task, n_cal)[rule["head"]]
        targets = expert_candidates(d.targets, family.grids[rule["head"]]) if name == "rvt" else d.targets
        data[task] = StepsOfTask(d.logits, targets, d.demo)
    spool_seconds = time.perf_counter() - started
    temperatures = {t: float(all_temps[t][rule["head"]]) for t in tasks}
    arms = compare_arms(study, family, data, tasks, temperatures, variants, taus, rows, swept, rule, n_holdout,
                        f"study {prefix} ({name})", log)
    out = {"study": prefix, "family": name, "weights": body["weights"], "design": DESIGN,
           "success_radius_m": rule["radius"], "metric": rule["metric"], "head": rule["head"],
           "tau_unit": family.tau_unit, "calibration_demos_per_task": n_cal, "arms": arms,
           "temperatures": "the pre-registered ones (fitted on the study's bf16 or fp32 logits as it ran); the "
                           "rule's logits are the committed head's in fp32 on this machine",
           "spool_seconds": round(spool_seconds, 1), "code_commit": code_commit()}
    path = study_output_path(name)
    write_atomic(path, json.dumps(out, indent=1, sort_keys=True) + "\n")
    log(f"written to {path}")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.tau_rule_check", description=__doc__.split("\n")[0])
    parser.add_argument("--run", choices=dial.RUNS, help="a premise-dial run (with --level)")
    parser.add_argument("--level", type=int)
    parser.add_argument("--study", choices=sorted(COMMITTED), help="a committed study instead of a level")
    parser.add_argument("--holdout", type=int, default=0, help="held-out demonstrations per task (0: none)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--run-dir", help="the level's run directory (default: runs/dial-levels/RUN-LLEVEL), "
                                          "where its validation spooled the calibration logits")
    args = parser.parse_args(argv)
    if (args.study is None) == (args.run is None or args.level is None):
        print("error: give --run and --level, or --study", file=sys.stderr)
        return 2
    if args.study:
        return exit_code(lambda: check_study(args.study, args.holdout, args.workers, args.run_dir))
    return exit_code(lambda: check_level(args.run, args.level, args.holdout, args.workers, args.run_dir))



def committed_files(root: Path | None = None) -> list[Path]:
    """The committed comparisons (``08_tau_rule_<name>.json``), studies first, then levels."""
    root = root or repo_root() / "figures" / "paper"
    files = [p for p in root.glob("08_tau_rule_*.json") if p.name != DESIGN and "arms" in json.loads(p.read_text())]
    return sorted(files, key=lambda p: ("-L" in p.stem, p.stem))


def summary_rows(root: Path | None = None) -> list[dict[str, Any]]:
    """One row per (comparison, arm): the rule's τ, how often the bootstrap chose it, the swept
    τ, their validation scores, the rule's hit rate at both, steps, and the seconds it took."""
    rows = []
    for path in committed_files(root):
        body = json.loads(path.read_text())
        name = f"study {body['study']} ({body['family']})" if "study" in body else \
            f"{body['run']} level {body['level']}"
        named = _design_arms(COMMITTED[body["family"]][2]) if "study" in body else \
            tuple(design()["families"]["premise-dial"]["arms"][body["family"]])
        for arm, a in body["arms"].items():
            r = a["rule"]
            taus = [f"{t:g}" for t in r["taus"]]
            rule, swept = f"{r['chosen']:g}", f"{a['swept_tau']:g}"
            rates = dict(zip(taus, r["study_hit_rates"]))
            rows.append({"comparison": name, "arm": arm, "design_arm": arm in named, "unit": body["tau_unit"],
                         "rule_tau": rule,
                         "bootstrap_share": round(r["bootstrap"]["study"][rule], 3), "swept_tau": swept,
                         "agree": a["agree"], "hit_rate_rule": round(rates[rule], 4),
                         "hit_rate_swept": round(rates[swept], 4) if swept in rates else None,
                         "validation_rule": round(a["validation_score"][rule], 4),
                         "validation_swept": round(a["validation_score"][swept], 4)
                         if swept in a["validation_score"] else None,
                         "steps": int(sum(r["steps"].values())), "rule_seconds": r["seconds"]})
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
