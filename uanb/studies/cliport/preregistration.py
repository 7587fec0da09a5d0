"""The CLIPort-style study's pre-registration: the plan of its test run and the analysis it reports.

Written by ``python -m uanb.studies.cliport.run --stage preregister`` after the validation stage
(temperatures, τ sweep) and committed before the first test episode; the test stage refuses to
run anything else (:func:`uanb.studies.preregistration.require_preregistered`).

The analysis block fixes, before any test seed is seen: the primary comparison (calibrated pick
UA against greedy over the four main tasks), the secondary ones, the statistics
(:mod:`uanb.evaluate.statistics`), the prefixes of the test seeds at which results may be
reported if a compute cap stops the run, and the smallest paired effect the design can detect,
estimated from the sweep's own paired differences.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...evaluate.statistics import minimum_detectable_effect
from ...modes import CLIPORT_STUDY
from ..pipeline import sweep_paired_sd as paired_sd
from .family import AUTHORS_TAU_PX, DISTRACTOR_BASE, MAIN_TASKS, SWEPT_VARIANTS

#: test seeds per task (paper mode's), and the prefixes at which results may be reported (never chosen after looking)
N_TEST = int(CLIPORT_STUDY["paper"]["n_test"])
REPORTING_PREFIXES: tuple[int, ...] = (250, 500, 1000)
ALPHA = 0.05
POWER = 0.8
#: compute caps (CPU hours on the two-core machine) the run stops at
CAPS_HOURS = {"pretraining": 3.0, "sweep": 1.0, "test": 4.0, "chunk": 2.0}


def sweep_paired_sd(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
                    seeds: Sequence[int] | None = None, variant: str = "ua_pick_cal",
                    tasks: Sequence[str] = MAIN_TASKS) -> dict[str, Any]:
    """:func:`uanb.studies.pipeline.sweep_paired_sd` with the CLIPort-style study's primary arm and
    four main tasks as defaults."""
    return paired_sd(validation_records, taus, seeds, variant, tasks)


def analysis(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
             choices: Mapping[str, Any], seeds: Sequence[int] | None = None) -> dict[str, Any]:
    """The analysis block of the pre-registration (see the module docstring); ``choices`` records
    how the frozen settings were chosen (seeds, tasks, calibration sizes); ``seeds``: the sweep's
    validation seeds the detectable effect is estimated on."""
    sd = sweep_paired_sd(validation_records, taus, seeds)
    n_tasks = len(MAIN_TASKS) + len(DISTRACTOR_BASE)
    pooled = float(np.sqrt(np.mean([v ** 2 for v in sd["per_task_sd"].values()])))
    mde = {
        "assumptions": (f"two-sided α = {ALPHA}, power {POWER}; per-task verdicts at Holm's strictest level "
                        f"α/{n_tasks}; standard deviations of the paired differences measured on the sweep's "
                        f"{sd['n_seeds']} validation seeds per main task ({sd['method']} − greedy); the "
                        "distractor tasks, never run before the test, use the pooled main-task value"),
        "sweep_paired_sd": sd,
        "four_task_primary": {str(n): minimum_detectable_effect(sd["four_task_sd"], n, ALPHA, POWER)
                              for n in REPORTING_PREFIXES},
        "per_task": {t: {str(n): minimum_detectable_effect(sd["per_task_sd"].get(t, pooled), n, ALPHA, POWER,
                                                           tests=n_tasks) for n in REPORTING_PREFIXES}
                     for t in (*MAIN_TASKS, *DISTRACTOR_BASE)},
    }
    secondary = [{"method": v.name, "baseline": "greedy", "tasks": list(MAIN_TASKS)}
                 for v in SWEPT_VARIANTS if v.name != "ua_pick_cal"]
    secondary.insert(0, {"method": "authors_window", "baseline": "greedy", "tasks": list(MAIN_TASKS),
                         "note": f"the authors' window: τ = {AUTHORS_TAU_PX} px (11 × 11), calibrated, pick only"})
    coincide = [v.name for v in SWEPT_VARIANTS if v.name != "ua_pick_cal" and v.calibrated and v.heads == ("pick",)
                and taus[v.name] == taus["authors_window"]]
    if taus["ua_pick_cal"] == taus["authors_window"]:
        coincide.append("ua_pick_cal")
    return {
        "arms_that_coincide_with_the_authors_window": coincide,
        "primary": {"method": "ua_pick_cal", "baseline": "greedy", "tasks": list(MAIN_TASKS),
                    "statistic": "paired Δ of the four-task mean reward: per seed the mean over the four main "
                                 "tasks of (UA − greedy), mean ± SE over seeds, two-sided paired t-test",
                    "alpha": ALPHA},
        "secondary": secondary,
        "per_task_verdicts": {"methods": ["ua_pick_cal", "authors_window", *[v.name for v in SWEPT_VARIANTS
                                                                             if v.name != "ua_pick_cal"]],
                              "statistic": "paired Δ of mean reward vs greedy, two-sided paired t-test",
                              "correction": f"Holm across the {n_tasks} tasks, per method, family-wise α = {ALPHA}"},
        "calibration_claim": {"statistic": "paired Δ of ua_pick_cal − ua_pick_T1 (and ua_both_cal − ua_both_T1) "
                                           "over the four main tasks, as the primary"},
        "distractor_claim": {"pairs": dict(DISTRACTOR_BASE),
                             "statistic": "seed-level difference in differences: (greedy's drop − UA's drop) from "
                                          "the base task to its distractor task, paired by seed, mean ± SE, "
                                          "one-sample t-test", "methods": ["ua_pick_cal", "authors_window"]},
        "calibration_metrics": {"events": ["exact cell", "τ-box of 5 px around the argmax"],
                                "metrics": ["ECE (15 equal-width bins)", "NLL", "Brier"],
                                "data": "held-out demonstrations of the validation range reserved for calibration "
                                        "metrics (never the ones T was fitted on)",
                                "intervals": "percentile bootstrap over demonstrations, 2000 resamples, seed 0"},
        "claim_5": {"statistic": "Spearman's ρ of the per-task (and per-episode) maximum pick entropy against "
                                 "the UA gain, percentile bootstrap interval"},
        "reporting_prefixes": list(REPORTING_PREFIXES),
        "reporting_rule": "results are reported at the largest prefix every (task, method) completed; the "
                          "prefix is never chosen after looking at results",
        "compute_caps_hours": dict(CAPS_HOURS),
        "minimum_detectable_effect": mde,
        "choices": dict(choices),
    }
