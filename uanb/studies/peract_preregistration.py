"""The PerAct-style study's pre-registration: the plan of its test run and the analysis it reports.

Written by ``python -m uanb.studies.peract_run --stage preregister`` after the validation stage
(shared temperatures, τ sweep) and committed before the first test episode
(``figures/paper/05_preregistration.json``); the test stage refuses anything else.

An RLBench-style episode's reward is 1 when it succeeds and 0 otherwise, so mean reward is the
success rate, and the paired statistics of :mod:`uanb.evaluate.statistics` apply unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..evaluate.statistics import minimum_detectable_effect
from .cliport_preregistration import sweep_paired_sd
from .peract import PAPER_TASKS, PRIMARY_VARIANT, SEPARATE_TASKS, SPARSE_SETTINGS, VARIANTS

N_TEST = 100  # test episodes per task (the paper's count)
REPORTING_PREFIXES: tuple[int, ...] = (50, 100)
ALPHA = 0.05
POWER = 0.8
#: compute caps (CPU hours on the two-core machine)
CAPS_HOURS = {"pretraining": 4.0, "sweep": 1.5, "test": 4.0, "chunk": 2.0}


def analysis(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
             choices: Mapping[str, Any], seeds: Sequence[int] | None = None,
             tasks: Sequence[str] = PAPER_TASKS) -> dict[str, Any]:
    """The analysis block (primary and secondary comparisons, statistics, prefixes, the smallest
    detectable paired effect estimated from the sweep's own paired differences); ``tasks``: the
    tasks the Table I mean is over (PerAct's tasks that the kit has and the study runs)."""
    tasks = list(tasks)
    sd = sweep_paired_sd(validation_records, taus, seeds, variant=PRIMARY_VARIANT, tasks=tasks)
    n_tasks = len(tasks) + len(SEPARATE_TASKS)
    mde = {
        "assumptions": (f"two-sided α = {ALPHA}, power {POWER}; per-task verdicts at Holm's strictest level "
                        f"α/{n_tasks}; standard deviations of the paired differences measured on the sweep's "
                        f"{sd['n_seeds']} validation seeds per task ({sd['method']} − greedy)"),
        "sweep_paired_sd": sd,
        "mean_over_tasks": {str(n): minimum_detectable_effect(sd["four_task_sd"], n, ALPHA, POWER)
                            for n in REPORTING_PREFIXES},
        "per_task": {t: {str(n): minimum_detectable_effect(max(v, 1e-9), n, ALPHA, POWER, tests=n_tasks)
                         for n in REPORTING_PREFIXES} for t, v in sd["per_task_sd"].items()},
    }
    others = [v.name for v in VARIANTS if v.name != PRIMARY_VARIANT]
    return {
        "primary": {"method": PRIMARY_VARIANT, "baseline": "greedy", "tasks": tasks,
                    "statistic": "paired Δ of the mean success over the tasks: per seed the mean over the tasks of "
                                 "(UA − greedy), mean ± SE over seeds, two-sided paired t-test", "alpha": ALPHA,
                    "note": f"the paper's sparse Algorithm 2 ({SPARSE_SETTINGS}), T fitted, translation head only"},
        "secondary": [{"method": m, "baseline": "greedy", "tasks": tasks} for m in others]
        + [{"method": "sparse_cal", "baseline": "sparse_T1", "tasks": tasks, "note": "is calibration needed?"},
           {"method": "exact_cal", "baseline": "sparse_cal", "tasks": tasks, "note": "Algorithm 1 vs 2"}],
        "per_task_verdicts": {"methods": [PRIMARY_VARIANT, *others],
                              "statistic": "paired Δ of success vs greedy, two-sided paired t-test",
                              "correction": f"Holm across the {n_tasks} tasks, per method, family-wise α = {ALPHA}"},
        "reported_separately": list(SEPARATE_TASKS),
        "calibration_metrics": {"events": ["exact voxel", "expert within one voxel (L∞ 2 cm) of the argmax"],
                                "metrics": ["ECE (15 equal-width bins)", "NLL", "Brier"],
                                "data": "held-out demonstrations of the validation range reserved for calibration "
                                        "metrics", "intervals": "percentile bootstrap over demonstrations"},
        "claim_5": {"statistic": "Spearman's ρ of the per-task maximum translation entropy against the UA gain "
                                 "(sparse_cal − greedy), percentile bootstrap interval"},
        "reporting_prefixes": list(REPORTING_PREFIXES),
        "reporting_rule": "results are reported at the largest prefix every (task, method) completed; the "
                          "prefix is never chosen after looking at results",
        "compute_caps_hours": dict(CAPS_HOURS),
        "minimum_detectable_effect": mde,
        "taus_cm": {k: float(v) for k, v in taus.items()},
        "choices": dict(choices),
        "pooled_sd": float(np.sqrt(np.mean([v ** 2 for v in sd["per_task_sd"].values()]))),
    }
