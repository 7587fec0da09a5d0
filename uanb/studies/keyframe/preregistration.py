"""The keyframe heads' pre-registrations (PerAct- and RVT-style): the analysis their test reports.

Written by the runner's ``--stage preregister`` after the validation stage (shared
temperatures, τ sweep) and committed before the first test episode; the test stage refuses
anything else. An RLBench-style episode's reward is 1 when it succeeds and 0 otherwise, so mean
reward is the success rate, and the paired statistics of :mod:`uanb.evaluate.statistics` apply
unchanged. The two heads' analyses differ only in their arms and wording
(:class:`AnalysisTerms`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...evaluate.statistics import minimum_detectable_effect
from ..pipeline import sweep_paired_sd

N_TEST = 100  # test episodes per task (the paper's count)
REPORTING_PREFIXES: tuple[int, ...] = (50, 100)
ALPHA = 0.05
POWER = 0.8
#: compute caps (CPU hours on the two-core machine)
CAPS_HOURS = {"pretraining": 4.0, "sweep": 1.5, "test": 4.0, "chunk": 2.0}


@dataclass(frozen=True)
class AnalysisTerms:
    """What one head family's analysis names: its primary arm and the note describing it, the
    other arms, extra secondary comparisons, the tasks reported apart, the reliability events and
    the claim-5 statistic."""

    primary: str
    primary_note: str
    others: tuple[str, ...]
    extra_secondary: tuple[Mapping[str, str], ...]
    separate_tasks: tuple[str, ...]
    events: tuple[str, ...]
    claim_5: str


def analysis(terms: AnalysisTerms, validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
             choices: Mapping[str, Any], seeds: Sequence[int] | None, tasks: Sequence[str]) -> dict[str, Any]:
    """The analysis block (primary and secondary comparisons, statistics, prefixes, the smallest
    detectable paired effect estimated from the sweep's own paired differences of the primary
    arm); ``tasks``: the tasks the Table I mean is over (PerAct's tasks that the kit has and the
    study runs)."""
    tasks = list(tasks)
    sd = sweep_paired_sd(validation_records, taus, seeds, variant=terms.primary, tasks=tasks)
    n_tasks = len(tasks) + len(terms.separate_tasks)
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
    return {
        "primary": {"method": terms.primary, "baseline": "greedy", "tasks": tasks,
                    "statistic": "paired Δ of the mean success over the tasks: per seed the mean over the tasks of "
                                 "(UA − greedy), mean ± SE over seeds, two-sided paired t-test", "alpha": ALPHA,
                    "note": terms.primary_note},
        "secondary": [{"method": m, "baseline": "greedy", "tasks": tasks} for m in terms.others]
        + [{**c, "tasks": tasks} for c in terms.extra_secondary],
        "per_task_verdicts": {"methods": [terms.primary, *terms.others],
                              "statistic": "paired Δ of success vs greedy, two-sided paired t-test",
                              "correction": f"Holm across the {n_tasks} tasks, per method, family-wise α = {ALPHA}"},
        "reported_separately": list(terms.separate_tasks),
        "calibration_metrics": {"events": list(terms.events), "metrics": ["ECE (15 equal-width bins)", "NLL", "Brier"],
                                "data": "held-out demonstrations of the validation range reserved for calibration "
                                        "metrics", "intervals": "percentile bootstrap over demonstrations"},
        "claim_5": {"statistic": terms.claim_5},
        "reporting_prefixes": list(REPORTING_PREFIXES),
        "reporting_rule": "results are reported at the largest prefix every (task, method) completed; the "
                          "prefix is never chosen after looking at results",
        "compute_caps_hours": dict(CAPS_HOURS),
        "minimum_detectable_effect": mde,
        "taus_cm": {k: float(v) for k, v in taus.items()},
        "choices": dict(choices),
        "pooled_sd": float(np.sqrt(np.mean([v ** 2 for v in sd["per_task_sd"].values()]))),
    }
