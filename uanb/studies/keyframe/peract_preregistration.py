"""The PerAct-style study's pre-registration: the plan of its test run and the analysis it reports
(``figures/paper/05_preregistration.json``; the shared form is
:mod:`uanb.studies.keyframe.preregistration`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .peract import PAPER_TASKS, PRIMARY_VARIANT, SEPARATE_TASKS, SPARSE_SETTINGS, VARIANTS
from .preregistration import ALPHA, CAPS_HOURS, N_TEST, POWER, REPORTING_PREFIXES, AnalysisTerms  # noqa: F401
from .preregistration import analysis as keyframe_analysis

TERMS = AnalysisTerms(
    primary=PRIMARY_VARIANT,
    primary_note=f"the paper's sparse Algorithm 2 ({SPARSE_SETTINGS}), T fitted, translation head only",
    others=tuple(v.name for v in VARIANTS if v.name != PRIMARY_VARIANT),
    extra_secondary=({"method": "sparse_cal", "baseline": "sparse_T1", "note": "is calibration needed?"},
                     {"method": "exact_cal", "baseline": "sparse_cal", "note": "Algorithm 1 vs 2"}),
    separate_tasks=SEPARATE_TASKS,
    events=("exact voxel", "expert within one voxel (L∞ 2 cm) of the argmax"),
    claim_5="Spearman's ρ of the per-task maximum translation entropy against the UA gain "
            "(sparse_cal − greedy), percentile bootstrap interval",
)


def analysis(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
             choices: Mapping[str, Any], seeds: Sequence[int] | None = None,
             tasks: Sequence[str] = PAPER_TASKS) -> dict[str, Any]:
    """The PerAct-style analysis block (:func:`uanb.studies.keyframe.preregistration.analysis`)."""
    return keyframe_analysis(TERMS, validation_records, taus, choices, seeds, tasks)
