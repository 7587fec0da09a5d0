"""PerAct's exact arm: Algorithm 1 with a neighbourhood wider than one voxel, on fresh test seeds.

The PerAct-style study (``05``) pre-registered ``exact_T1`` and ``exact_cal`` at the τ its
sweep chose, 2 cm: on the kit's 2 cm voxel grid the open ball d < 2 cm holds the voxel alone, so
both arms were greedy by construction (0 of 17 676 translation keyframes moved). This study gives
Algorithm 1 a real test, with the same head and the same rules:

* arms: greedy; ``exact_cal`` — exact Algorithm 1 on softmax(z / T), T fitted — with τ swept
  over :data:`TAUS_CM` (3 to 6 cm: every one of them holds the voxel's six face neighbours at
  2 cm, and more) on the validation seeds reserved for sweeps, best mean success over the eleven
  tasks, ties to the smaller τ; ``sparse_cal`` — the paper's Algorithm 2, calibrated — at
  :data:`SPARSE_TAU_CM`, the τ the ``05`` sweep chose for it (fixed, not swept again);
* temperatures: one per task shared by the six heads, fitted on the same first 25 calibration
  demonstrations as ``05``, with the head run in this study's precision;
* test: the eleven tasks on the study's own fresh seeds (:data:`uanb.sim.splits.TEST_RANGES`
  ``"peract-exact"``: 13100–13199), after ``05b_preregistration.json`` is committed;
* files: ``figures/paper/05b_*`` (records ``05b_peract-exact_{validation,test}.jsonl.gz``).

The questions: does exact Algorithm 1 with a real neighbourhood beat greedy, and does it beat
the sparse approximation the paper deploys (exact − sparse, paired per seed)?
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...evaluate import Method
from ...heads.peract import GRIDS
from ..pipeline import Study, Variant
from ..pipeline import default_run_dir as _family_run_dir
from .peract import PAPER_TASKS, PERACT, RELIABILITY_RADIUS_CM, SEPARATE_TASKS, TASKS, keyframe_family, policy_factory
from .peract import ua_method as peract_ua_method

__all__ = ["PAPER_TASKS", "SEPARATE_TASKS", "TASKS"]

NAME = "peract-exact"
#: Algorithm 1's sweep grid (cm): the smallest τ whose open ball is more than the voxel (2 cm
#: grid: the face neighbours lie at 2 cm < 3) up to the ``05`` grid's largest
TAUS_CM: tuple[float, ...] = (3.0, 4.0, 5.0, 6.0)
#: the τ (cm) the ``05`` sweep chose for ``sparse_cal`` (its pre-registration's plan; a test checks it)
SPARSE_TAU_CM = 5.0
VARIANTS: tuple[Variant, ...] = (
    Variant("exact_cal", True, ("translation",)),
    Variant("sparse_cal", True, ("translation",), fixed_tau=SPARSE_TAU_CM),
)
PRIMARY_VARIANT = "exact_cal"
PREREGISTRATION = Path(__file__).resolve().parents[3] / "figures" / "paper" / "05b_preregistration.json"
RECORDS_PREFIX = "05b"
#: what each arm is called in every table of this study
ARM_LABELS: dict[str, str] = {"greedy": "greedy (argmax)", "exact_cal": "exact Algorithm 1, calibrated",
                              "sparse_cal": "sparse Algorithm 2, calibrated"}


def ua_method(variant: str, tau_cm: float, name: str | None = None) -> Method:
    """The UA method ``variant`` on the translation head at τ centimetres: the PerAct-style
    study's own (:func:`uanb.studies.keyframe.peract.ua_method`), so a ``sparse_cal`` episode here and in
    ``05`` is the same configuration."""
    if variant not in {v.name for v in VARIANTS}:
        raise ValueError(f"unknown variant {variant!r} of the exact arm; variants: {[v.name for v in VARIANTS]}")
    return peract_ua_method(variant, tau_cm, name)


PERACT_EXACT = keyframe_family(
    NAME, GRIDS, taus=TAUS_CM, variants=VARIANTS, ua_method=ua_method, primary_variant=PRIMARY_VARIANT,
    policy_factory=policy_factory, default_weights="peract-rlbench11", preregistration=PREREGISTRATION,
    reliability_radius=RELIABILITY_RADIUS_CM,
    env_factory=PERACT.env_factory,  # the same voxel-only environments as the 05 study
)


def default_run_dir() -> Path:
    return _family_run_dir(NAME)


class ExactArmStudy(Study):
    """The exact arm's study in one run directory (see :class:`uanb.studies.pipeline.Study`)."""

    def __init__(self, run_dir: str | os.PathLike[str] | None = None, weights: str | None = None,
                 workers: int | None = None, bf16: bool | None = None, progress: bool = True) -> None:
        super().__init__(PERACT_EXACT, run_dir, weights, workers, bf16, progress)


def moved_fraction(records: Sequence[Mapping[str, Any]], head: str = "translation") -> dict[str, dict[str, float]]:
    """{method: {"keyframes": n, "moved": fraction of ``head``'s keyframes whose chosen cell is
    not the greedy argmax}} over ``records`` (every task pooled)."""
    counts: dict[str, list[int]] = {}
    for r in records:
        for s in r["step_records"]:
            for h in s.get("heads", []):
                if h["head"] == head:
                    greedy = h.get("greedy_index", h.get("greedy"))
                    c = counts.setdefault(r["method"], [0, 0])
                    c[0] += 1
                    c[1] += int(list(h["index"]) != list(greedy))
    return {m: {"keyframes": n, "moved": moved / n if n else float("nan")} for m, (n, moved) in sorted(counts.items())}


def results(records_dir: str | os.PathLike[str], preregistration: str | os.PathLike[str] | None = None
            ) -> dict[str, Any]:
    """The exact arm's pre-registered results from its committed files in ``records_dir``:
    the test records checked against the committed pre-registration (configuration ids recomputed
    from its plan) and the records manifest, at the largest complete reporting prefix.

    Returns {"n_seeds", "tau_cm", "tasks", "main_tasks", "per_task" rows (task, method, n,
    success, SE), "paired" rows (every registered comparison: entry, method, baseline, diff,
    diff_se, p, seeds over the pre-registered tasks), "verdicts" (Holm over the tasks, as
    registered), "moved" (:func:`moved_fraction`), "records"}. FileNotFoundError when the test
    has not run."""
    from ...evaluate import summarize
    from ...evaluate.statistics import multi_task_paired
    from ..committed import check_manifest, paths, read_committed_records, reportable_seeds
    from ..preregistration import check_record_ids, read_registered

    path = Path(preregistration or PREREGISTRATION)
    registered = read_registered(path)
    test_file = paths(records_dir, RECORDS_PREFIX, NAME)["test"]
    if not test_file.is_file():
        raise FileNotFoundError(f"no {test_file}: the exact arm's test stage has not run "
                                f"(python -m uanb.studies.keyframe.peract_exact_run --stage test)")
    check_manifest(test_file)
    records = read_committed_records(test_file)
    check_record_ids(records, path, registered)
    plan, analysis = registered["plan"], registered["analysis"]
    tasks = sorted(plan["seeds"])
    methods = sorted({m["name"] for m in plan["methods"]})
    seeds, n = reportable_seeds(records, tasks, methods, plan["seeds"][tasks[0]], analysis["reporting_prefixes"])
    if n == 0:
        raise ValueError(f"{test_file} completes {len(seeds)} seeds per task and method, fewer than the smallest "
                         f"reporting prefix {min(analysis['reporting_prefixes'])}")
    from ...evaluate.statistics import holm_verdicts
    from ..preregistration import registered_comparisons

    keep = set(seeds[:n])
    records = [r for r in records if r["seed"] in keep]
    main = list(analysis["primary"]["tasks"])
    paired = []
    for entry, method, base in registered_comparisons(analysis):
        d = multi_task_paired(records, main, method, base)
        paired.append({"entry": entry, "method": method, "baseline": base, "tasks": len(main), "seeds": d["n"],
                       "diff": d["diff"], "diff_se": d["diff_se"], "p": d["p_value"],
                       "method_mean": d["method_mean"], "base_mean": d["base_mean"]})
    rows = summarize(records, bootstrap=False)
    per_task = [{k: row[k] for k in ("task", "method", "n", "success", "success_se")} for row in rows]
    verdicts = holm_verdicts(rows, analysis["per_task_verdicts"]["methods"], tasks)
    return {"n_seeds": n, "tau_cm": dict(analysis["taus_cm"]), "tasks": tasks, "main_tasks": main,
            "per_task": per_task, "paired": paired, "verdicts": verdicts, "moved": moved_fraction(records),
            "records": records}


def sweep_table(records_dir: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The committed sweep's mean success per method over the tasks (rows method, τ cm, success,
    SE over the tasks' episodes, episodes) from ``05b_study.json``."""
    from ..committed import paths

    body = json.loads(paths(records_dir, RECORDS_PREFIX, NAME)["study"].read_text(encoding="utf-8"))
    out: dict[str, list[float]] = {}
    for r in body["sweep_rows"]:
        out.setdefault(r["method"], []).append(float(r["success"]))
    return [{"method": m, "success": float(np.mean(v)), "tasks": len(v)} for m, v in out.items()]
