"""Calibration of discrete action heads: temperature scaling, metrics, neighbourhood events.

Public API (numpy arrays or torch tensors in; only numpy and scipy needed):

- :func:`fit_temperature`, :class:`TemperatureFit`, :class:`TemperatureScaler`,
  :func:`apply_temperature`, :func:`divide_probabilities`, :func:`iter_row_chunks`, :func:`nll_profile`,
  :class:`TemperatureBoundWarning`
- :func:`expected_calibration_error`, :func:`maximum_calibration_error`,
  :func:`debiased_calibration_error`, :func:`negative_log_likelihood`, :func:`brier_score`,
  :func:`bootstrap_interval`, :func:`reliability_bins`, :func:`calibration_summary`
- :func:`top_label_pairs`, :func:`neighbourhood_pairs`
- :class:`PolicyCalibration` (per-head temperatures of a policy on a task), :class:`CalibrationStore`
"""

from .metrics import (
    ReliabilityBins,
    bootstrap_interval,
    brier_score,
    calibration_summary,
    debiased_calibration_error,
    expected_calibration_error,
    grouped_bootstrap_interval,
    maximum_calibration_error,
    negative_log_likelihood,
    reliability_bins,
)
from .neighbourhood import neighbourhood_pairs, top_label_pairs
from .policy import CalibrationStore, PolicyCalibration
from .temperature import (
    TemperatureBoundWarning,
    TemperatureFit,
    TemperatureScaler,
    apply_temperature,
    divide_probabilities,
    fit_temperature,
    iter_row_chunks,
    nll_profile,
)

__all__ = [
    "CalibrationStore",
    "PolicyCalibration",
    "ReliabilityBins",
    "TemperatureBoundWarning",
    "TemperatureFit",
    "TemperatureScaler",
    "apply_temperature",
    "divide_probabilities",
    "bootstrap_interval",
    "grouped_bootstrap_interval",
    "brier_score",
    "calibration_summary",
    "debiased_calibration_error",
    "expected_calibration_error",
    "fit_temperature",
    "iter_row_chunks",
    "maximum_calibration_error",
    "negative_log_likelihood",
    "neighbourhood_pairs",
    "nll_profile",
    "reliability_bins",
    "top_label_pairs",
]
