"""The premise dial's pre-registration and test stage: ``python -m uanb.studies.premise_dial_test``.

``--preregister`` writes ``figures/paper/09_preregistration.json`` once every level of the design
(``figures/paper/09_design.json``) is validated (``figures/paper/09_validation_<run>.json``): one
part per level — its snapshot's sha256, its temperatures, the τ its sweep chose, the design's test
methods (greedy, UA at T = 1, calibrated UA; PerAct-style also exact Algorithm 1 calibrated) and
its fresh test seeds (PerAct-style 14000-14099 on the run's eleven tasks, CLIPort-style
14000-14199 on the four main tasks and assembling-kits with distractors) — and the colour shift's
part (the committed CLIPort-style head on the four unseen-colours tasks and their seen
counterparts, the shift fits' temperatures, study 04's τ), with the hypotheses H1-H4 and their
statistics as the design states them. A CLIPort-style level's distractor task has no fit in its
validation: it is fitted here, as the level's four, on 100 calibration demonstrations, before the
file is written. The file is refused while a level is unvalidated, and never rewritten.

``--test PART [--chunk N]`` runs one part's test seeds N at a time (the gate checks the part
before every chunk), writing ``figures/paper/09_<part>_test.jsonl.gz`` after each chunk.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .._cli import exit_code
from ..artifacts import repo_root
from . import premise_dial as dial
from . import premise_dial_levels as levels

SHIFT_PART = "cliport-shift"
#: the design's test seeds per family (09_design.json "seed_ranges")
TEST_SEEDS = {"peract": 100, "cliport": 200}
FIRST_SEED = 14_000
#: the CLIPort-style levels' test tasks beyond their four main ones
CLIPORT_EXTRA_TASKS = ("assembling-kits-seq-seen-colors-diff-sizes",)


def preregistration_path() -> Path:
    return repo_root() / "figures" / "paper" / "09_preregistration.json"


def records_path(part: str) -> Path:
    return repo_root() / "figures" / "paper" / f"09_{part}_test.jsonl.gz"


def part_name(run: str, level: int) -> str:
    return f"{run}-L{level}"


def level_parts() -> list[tuple[str, int]]:
    """(run, level) of every level the design tests: levels 1-3 of each primary run, the control's one."""
    out = []
    for run in dial.RUNS:
        steps = levels.level_steps(run)
        out += [(run, level) for level in sorted(steps)]
    return out


def missing_validations() -> list[str]:
    """The parts whose level has no committed validation yet."""
    missing = []
    for run, level in level_parts():
        path = levels.output_path(run)
        validated = json.loads(path.read_text())["levels"] if path.is_file() else {}
        if str(level) not in validated:
            missing.append(part_name(run, level))
    return missing


def validation(run: str, level: int) -> dict[str, Any]:
    body = json.loads(levels.output_path(run).read_text())["levels"]
    if str(level) not in body:
        raise ValueError(f"{part_name(run, level)} is not validated: python -m uanb.studies.premise_dial_levels "
                         f"--run {run} --level {level}")
    return body[str(level)]


def test_tasks(run: str) -> list[str]:
    family = dial.registered(run)["family"]
    if family == "peract":
        return list(dial.registered(run)["config"]["tasks"])
    from .cliport.family import MAIN_TASKS

    return [*MAIN_TASKS, *CLIPORT_EXTRA_TASKS]


def level_study(run: str, level: int, workers: int = 2, runs: Path | None = None) -> Any:
    """The level's study in its validation's run directory (``runs``/dial-levels/RUN-LLEVEL,
    default the checkout's runs/): its spools and fits are reused."""
    from .pipeline import Study

    _, stem = levels.level_weights(run, level)
    return Study(levels.study_family(run), Path(runs or repo_root() / "runs") / "dial-levels" / part_name(run, level),
                 weights=str(stem), workers=workers, bf16=False)


def level_temperatures(run: str, level: int, study: Any, fit_missing: bool = True) -> dict[str, dict[str, float]]:
    """{task: {head: T}} of the level's test tasks: the validation's fits, and the family's fit on
    its calibration demonstrations for a test task the validation did not fit."""
    fitted = dict(validation(run, level)["temperatures"])
    missing = [t for t in test_tasks(run) if t not in fitted]
    if missing and not fit_missing:
        raise ValueError(f"{part_name(run, level)} has no temperatures for {missing}")
    if missing:
        sweep = levels.sweeps()[dial.registered(run)["family"]]
        temps, _ = study.temperatures(missing, sweep.calibration)
        fitted.update(temps)
    return {t: fitted[t] for t in test_tasks(run)}


def level_plan(run: str, level: int, study: Any, temperatures: dict[str, dict[str, float]]) -> dict[str, Any]:
    family = dial.registered(run)["family"]
    chosen = validation(run, level)["sweep"]["chosen"]
    if study.policy.checkpoint_hash != validation(run, level)["checkpoint_hash"]:
        raise ValueError(f"{part_name(run, level)}: the snapshot is not the one its validation ran")
    return study.test_plan(list(temperatures), TEST_SEEDS[family], chosen, temperatures, split="test",
                           first_seed=FIRST_SEED)


def shift_study(workers: int = 2) -> Any:
    from .cliport.family import CLIPORT
    from .pipeline import Study

    family = replace(CLIPORT, variants=tuple(CLIPORT.variant(v) for v in ("ua_pick_T1", "ua_pick_cal")))
    return Study(family, repo_root() / "runs" / "dial-shift", weights=json.loads(levels.shift_path().read_text())
                 ["weights"], workers=workers, bf16=False)


def shift_taus() -> dict[str, float]:
    """τ (px) of the shift's UA arms: the ones study 04 chose for pick UA at T = 1 and calibrated."""
    registered = json.loads((repo_root() / "figures" / "paper" / "04_preregistration.json").read_text())
    return {k: float(v) for k, v in registered["analysis"]["choices"]["taus_px"].items()
            if k in ("ua_pick_T1", "ua_pick_cal")}


def shift_plan(study: Any) -> dict[str, Any]:
    body = json.loads(levels.shift_path().read_text())
    taus = shift_taus()
    temps = {t: body["temperatures"][t] for t in sorted(body["temperatures"])}
    return study.test_plan(list(temps), TEST_SEEDS["cliport"], taus, temps, split="test", first_seed=FIRST_SEED)


def analysis() -> dict[str, Any]:
    design = json.loads(dial.design_path().read_text())
    return {
        "design": dial.DESIGN_NAME, "hypotheses": design["hypotheses"],
        "primary_arm": {"peract": "sparse_cal", "cliport": "ua_pick_cal"},
        "level_0": "each family's committed study (04, 05): its pre-registered test records, nothing reruns",
        "statistics": {
            "H1": "Spearman rho of median T against the step over every committed snapshot row of each run, "
                  "exact one-sided permutation p",
            "H2": "per-(task, seed) differences (calibrated UA - greedy) regressed on the level index with task "
                  "fixed effects; slope's one-sided 95 % interval from 2000 bootstrap resamples of test seeds as "
                  "clusters (level 0's seeds on their own), numpy default_rng(0); SE floor 0.01 where a task's "
                  "differences are all zero; with log median T as regressor, descriptive",
            "H3": "top level: paired difference calibrated UA - UA at T = 1 of the mean over tasks per seed, "
                  "one-sided paired t-test at 0.05",
            "H3c": "control level against the primary's top level: per seed the difference of the two "
                   "(calibrated UA - greedy) task means, one-sided paired t-test at 0.05",
            "H4": "pick T > 1 on at least three of the four unseen-colours tasks (the shift fits, already "
                  "committed), and calibrated UA - greedy over the four unseen-colours tasks paired by seed, "
                  "one-sided paired t-test at 0.05",
            "per_task": "Holm over tasks at 0.05 for each level's primary difference",
        },
        "reporting_rule": "every hypothesis is reported whatever its outcome",
        "test_seeds": {"first": FIRST_SEED, "peract": TEST_SEEDS["peract"], "cliport": TEST_SEEDS["cliport"]},
        "shift_taus": "study 04's chosen tau for pick UA at T = 1 and calibrated",
        "extra_cliport_tasks": list(CLIPORT_EXTRA_TASKS),
    }


def preregister(workers: int = 2, runs: Path | None = None, log: Any = print) -> Path:
    from .preregistration import write_preregistrations

    missing = missing_validations()
    if missing:
        raise ValueError(f"every level is validated before the pre-registration; not yet: {', '.join(missing)}")
    plans = {}
    for run, level in level_parts():
        study = level_study(run, level, workers, runs)
        plans[part_name(run, level)] = level_plan(run, level, study, level_temperatures(run, level, study))
    plans[SHIFT_PART] = shift_plan(shift_study(workers))
    out = write_preregistrations(preregistration_path(), plans, analysis())
    log(f"pre-registration written: {out} ({len(plans)} parts; commit it before the test stage)")
    return out


def _part_setup(part: str, workers: int) -> tuple[Any, list[str], int, dict[str, float], dict[str, dict[str, float]]]:
    """(study, tasks, seeds per task, τ, temperatures) of a registered part."""
    registered = json.loads(preregistration_path().read_text())["plans"]
    if part not in registered:
        raise ValueError(f"no part {part!r} in {preregistration_path().name}; parts: {', '.join(registered)}")
    plan = registered[part]
    if part == SHIFT_PART:
        study, taus = shift_study(workers), shift_taus()
    else:
        run, level = part.rsplit("-L", 1)
        study = level_study(run, int(level), workers)
        taus = validation(run, int(level))["sweep"]["chosen"]
    tasks = sorted(plan["seeds"])
    return study, tasks, len(plan["seeds"][tasks[0]]), taus, plan["temperatures"]


def test(part: str, chunk: int = 25, workers: int = 2, log: Any = print) -> Path:
    """Run ``part``'s test seeds ``chunk`` at a time; the records file after each chunk."""
    from ..evaluate.records import write_compact
    from .committed import record_in_manifest, unique_configurations

    study, tasks, n, taus, temps = _part_setup(part, workers)
    written = records_path(part)
    for upto in range(min(chunk, n), n + chunk, chunk):
        upto = min(upto, n)
        started = time.perf_counter()
        records = study.test(tasks, upto, taus, temps, split="test", preregistration=preregistration_path(),
                             first_seed=FIRST_SEED, preregistration_part=part)
        written = write_compact(records_path(part), unique_configurations(records, "test"))
        record_in_manifest(written)
        log(f"{part}: {upto} of {n} seeds per task, {len(records)} episodes; chunk "
            f"{(time.perf_counter() - started) / 60:.1f} min; written to {written}")
        if upto == n:
            break
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.premise_dial_test",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--preregister", action="store_true", help="write 09_preregistration.json")
    parser.add_argument("--test", metavar="PART", help="run a registered part's test seeds (e.g. peract-L3)")
    parser.add_argument("--chunk", type=int, default=25, help="test seeds per task per chunk")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", help="the folder holding dial-levels/ of the validations (default: runs/)")
    args = parser.parse_args(argv)
    if args.preregister == bool(args.test):
        parser.error("give --preregister or --test PART")
    if args.preregister:
        return exit_code(lambda: preregister(args.workers, Path(args.runs) if args.runs else None))
    return exit_code(lambda: test(args.test, args.chunk, args.workers), (ValueError, RuntimeError))


if __name__ == "__main__":
    raise SystemExit(main())
