"""The RVT-style study's pre-registration: the plan of its test run and the analysis it reports
(``figures/paper/06_preregistration.json``; the shared form is
:mod:`uanb.studies.keyframe.preregistration`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .preregistration import ALPHA, CAPS_HOURS, N_TEST, POWER, REPORTING_PREFIXES, AnalysisTerms  # noqa: F401
from .preregistration import analysis as keyframe_analysis
from .rvt import AUTHORS_SIGMA_CELLS, PAPER_TASKS, PRIMARY_VARIANT, TASKS, VARIANTS

TERMS = AnalysisTerms(
    primary=PRIMARY_VARIANT,
    primary_note=(f"the authors' deployed variant: each view's calibrated probabilities blurred 3 × 3 "
                  f"(σ = {AUTHORS_SIGMA_CELLS:g} px, a ±7.8 mm window on the kit's views), then RVT's 3-D "
                  f"recovery; each rotation axis blurred with width 3 and zero padding"),
    others=tuple(v.name for v in VARIANTS if v.name != PRIMARY_VARIANT),
    extra_secondary=({"method": "gaussian_cal", "baseline": "gaussian_T1", "note": "is calibration needed?"},
                     {"method": "gaussian_cal_circular", "baseline": "gaussian_cal",
                      "note": "circular against zero padding on the rotation axes"},
                     {"method": "exact_cal", "baseline": "gaussian_cal", "note": "the exact 3-D sum vs the blur"}),
    separate_tasks=tuple(t for t in TASKS if t not in PAPER_TASKS),
    events=("exact pixel, per view", "expert within one pixel (L∞ 7.8 mm) of the argmax, per view"),
    claim_5="Spearman's ρ of the per-task maximum entropy of the per-view heatmaps against the UA gain "
            "(gaussian_cal − greedy), percentile bootstrap interval",
)


def analysis(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
             choices: Mapping[str, Any], seeds: Sequence[int] | None = None,
             tasks: Sequence[str] = PAPER_TASKS) -> dict[str, Any]:
    """The RVT-style analysis block (:func:`uanb.studies.keyframe.preregistration.analysis`)."""
    return keyframe_analysis(TERMS, validation_records, taus, choices, seeds, tasks)
