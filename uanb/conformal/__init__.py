"""Conformal prediction sets over a head's action grid, calibrated per demonstration.

For a map p over the grid 𝒜 and an action a, a nonconformity score s(p, a) (LAC 1 − p(a); APS
M(a) + p(a), M the mass strictly more probable; neighbourhood 1 − S_τ(a)) is taken at the
expert's action a* on every step of n calibration demonstrations, reduced to one point per
demonstration, s_d = max_t s(p_{d,t}, a*_{d,t}), and q̂ is the k-th smallest point with
k = ⌈(n + 1)(1 − α)⌉. The set of a fresh map is C(p) = {a ∈ 𝒜 : s(p, a) ≤ q̂}. If the fresh
demonstration is exchangeable with the calibration ones, every one of its steps has a* ∈ C(p)
with probability ≥ 1 − α, marginally over calibration sets (coverage given q̂ is
Beta(k, n + 1 − k)); on the policy's own trajectory, off the expert's states, nothing is
guaranteed.

Public API (numpy arrays or torch tensors in; only numpy and scipy needed):

- :class:`ConformalActionSets`, :class:`ConformalDiagnostics` — fit q̂, predict sets, diagnose;
- scores: :data:`SCORES`, :func:`lac_score`, :func:`aps_score`, :func:`randomised_aps_score`,
  :func:`neighbourhood_score`, :func:`scores_for`, :func:`cell_scores` and the per-score
  ``*_cell_scores``;
- :func:`conformal_quantile`, :func:`conformal_rank`, :func:`check_alpha`;
- :func:`prediction_sets`, :func:`lac_set`, :func:`aps_set`, :func:`neighbourhood_set`;
- :data:`AGGREGATES`, :func:`aggregate_scores`, :func:`demonstration_scores`, :func:`pooled_step_scores`;
- :func:`coverage_law`, :func:`covered_count_law`;
- :func:`set_size`, :func:`n_components`, :func:`dilate`, :func:`is_unambiguous`, :func:`set_diameter`.
"""

from .aggregate import AGGREGATES, aggregate_scores, demonstration_scores, pooled_step_scores
from .law import coverage_law, covered_count_law
from .predictor import ConformalActionSets, ConformalDiagnostics
from .quantile import check_alpha, conformal_quantile, conformal_rank
from .scores import (
    SCORES,
    aps_cell_scores,
    aps_score,
    cell_scores,
    lac_cell_scores,
    lac_score,
    neighbourhood_cell_scores,
    neighbourhood_score,
    randomised_aps_score,
    scores_for,
)
from .set_stats import CONNECTIVITIES, dilate, is_unambiguous, n_components, set_diameter, set_size
from .sets import aps_set, lac_set, neighbourhood_set, prediction_sets

__all__ = [
    "AGGREGATES",
    "CONNECTIVITIES",
    "ConformalActionSets",
    "ConformalDiagnostics",
    "SCORES",
    "aggregate_scores",
    "aps_cell_scores",
    "aps_score",
    "aps_set",
    "cell_scores",
    "check_alpha",
    "conformal_quantile",
    "conformal_rank",
    "coverage_law",
    "covered_count_law",
    "demonstration_scores",
    "dilate",
    "is_unambiguous",
    "lac_cell_scores",
    "lac_score",
    "lac_set",
    "n_components",
    "neighbourhood_cell_scores",
    "neighbourhood_score",
    "neighbourhood_set",
    "pooled_step_scores",
    "prediction_sets",
    "randomised_aps_score",
    "scores_for",
    "set_diameter",
    "set_size",
]
