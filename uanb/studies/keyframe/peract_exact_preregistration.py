"""PerAct's exact arm's pre-registration: the plan of its test run and the analysis it reports
(``figures/paper/05b_preregistration.json``; the shared form is
:mod:`uanb.studies.keyframe.preregistration`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .peract import SPARSE_SETTINGS
from .peract_exact import PAPER_TASKS, PRIMARY_VARIANT, SEPARATE_TASKS, SPARSE_TAU_CM
from .preregistration import ALPHA, CAPS_HOURS, N_TEST, POWER, REPORTING_PREFIXES, AnalysisTerms  # noqa: F401
from .preregistration import analysis as keyframe_analysis

TERMS = AnalysisTerms(
    primary=PRIMARY_VARIANT,
    primary_note="exact Algorithm 1 (open Euclidean ball d < τ on the 2 cm voxel grid, more than one voxel), "
                 "T fitted, translation head only",
    others=("sparse_cal",),
    extra_secondary=({"method": "exact_cal", "baseline": "sparse_cal",
                      "note": "Algorithm 1 against the paper's sparse Algorithm 2, both calibrated"},),
    separate_tasks=SEPARATE_TASKS,
    events=("exact voxel", "expert within one voxel (L∞ 2 cm) of the argmax"),
    claim_5="",  # not part of this arm (removed from its analysis below)
)


def analysis(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
             choices: Mapping[str, Any], seeds: Sequence[int] | None = None,
             tasks: Sequence[str] = PAPER_TASKS) -> dict[str, Any]:
    """The exact arm's analysis block (:func:`uanb.studies.keyframe.preregistration.analysis`)
    without the calibration metrics and claim 5 (the same head and temperatures as the 05 study,
    which reports them), and what this arm adds: the sparse arm's fixed τ and settings, and the
    descriptive fraction of keyframes each UA arm moves off the argmax."""
    out = keyframe_analysis(TERMS, validation_records, taus, choices, seeds, tasks)
    # the head and its calibration are the 05 study's: its held-out metrics and claim 5 report them
    for key in ("calibration_metrics", "claim_5"):
        out.pop(key)
    out["sparse_arm"] = {"tau_cm": SPARSE_TAU_CM, "settings": dict(SPARSE_SETTINGS),
                         "source": "the τ the 05 sweep chose for sparse_cal (05_preregistration.json), not swept again"}
    out["descriptive"] = {"moved": "per UA arm, the fraction of translation keyframes (every task and seed "
                                   "pooled) whose chosen voxel is not the greedy argmax"}
    return out
