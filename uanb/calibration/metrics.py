"""Calibration metrics over (confidence, correct) pairs.

Every metric reduces a prediction to two numbers: its confidence c ∈ [0, 1] (for a top-label
prediction the largest probability; for a neighbourhood event the mass within r of the chosen
action) and whether the event happened (correct ∈ {0, 1}). So a head of 10⁶ actions costs the
same as a binary classifier here.

Binned metrics follow Guo et al. (2017): M bins B_m = ((m−1)/M, m/M] (confidence 0 goes to the
first bin), and

    ECE = Σ_m |B_m|/n · |acc(B_m) − conf(B_m)|,    MCE = max_m |acc(B_m) − conf(B_m)|.

``binning="mass"`` uses equal-mass bins whose edges are quantiles of the confidences.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._arrays import to_numpy

Binning = Literal["width", "mass"]


def check_pairs(confidences: Any, correct: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate and flatten (confidence, correct) pairs to float64 vectors."""
    c = np.asarray(to_numpy(confidences, "confidences"), dtype=np.float64).ravel()
    y = to_numpy(correct, "correct")
    if y.dtype == bool:
        y = y.astype(np.float64)
    y = np.asarray(y, dtype=np.float64).ravel()
    if c.shape != y.shape:
        raise ValueError(
            f"confidences and correct must have the same number of elements, got {c.size} and {y.size}"
        )
    if c.size == 0:
        raise ValueError("no (confidence, correct) pairs were given")
    if not np.all(np.isfinite(c)):
        raise ValueError("confidences contain NaN or inf values")
    if c.min() < 0 or c.max() > 1:
        raise ValueError(
            f"confidences must lie in [0, 1]; got values in [{c.min():.6g}, {c.max():.6g}]"
        )
    if not np.all((y == 0) | (y == 1)):
        raise ValueError("correct must hold only 0/1 or False/True values")
    return c, y


def _check_bins(n_bins: int, binning: str) -> None:
    if int(n_bins) != n_bins or n_bins < 1:
        raise ValueError(f"n_bins must be a positive integer, got {n_bins}")
    if binning not in ("width", "mass"):
        raise ValueError(f"binning must be 'width' or 'mass', got {binning!r}")


def bin_edges(confidences: np.ndarray, n_bins: int, binning: Binning) -> np.ndarray:
    """The M+1 bin edges: equal width on [0, 1], or quantiles of the confidences."""
    if binning == "width":
        return np.linspace(0.0, 1.0, n_bins + 1)
    edges = np.quantile(confidences, np.linspace(0.0, 1.0, n_bins + 1))
    edges[0], edges[-1] = 0.0, 1.0
    return edges


def bin_indices(confidences: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin m (0-based) of each confidence for right-closed bins (e_m, e_{m+1}]; 0 goes to bin 0."""
    idx = np.searchsorted(edges, confidences, side="left") - 1
    return np.clip(idx, 0, len(edges) - 2)


@dataclass(frozen=True)
class ReliabilityBins:
    """Per-bin statistics of a reliability diagram. Empty bins have NaN means."""

    edges: np.ndarray
    count: np.ndarray
    mean_confidence: np.ndarray
    accuracy: np.ndarray

    @property
    def n(self) -> int:
        return int(self.count.sum())

    @property
    def gap(self) -> np.ndarray:
        """acc(B_m) − conf(B_m): negative where the model is over-confident."""
        return self.accuracy - self.mean_confidence


def reliability_bins(
    confidences: Any, correct: Any, n_bins: int = 15, binning: Binning = "width"
) -> ReliabilityBins:
    """Count, mean confidence and accuracy per bin, for a reliability diagram."""
    _check_bins(n_bins, binning)
    c, y = check_pairs(confidences, correct)
    edges = bin_edges(c, n_bins, binning)
    idx = bin_indices(c, edges)
    count = np.bincount(idx, minlength=n_bins).astype(np.int64)
    sum_c = np.bincount(idx, weights=c, minlength=n_bins)
    sum_y = np.bincount(idx, weights=y, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_c = np.where(count > 0, sum_c / count, np.nan)
        acc = np.where(count > 0, sum_y / count, np.nan)
    return ReliabilityBins(edges, count, mean_c, acc)


def expected_calibration_error(
    confidences: Any, correct: Any, n_bins: int = 15, binning: Binning = "width"
) -> float:
    """Guo et al.'s ECE: Σ_m |B_m|/n · |acc(B_m) − conf(B_m)| (plug-in, biased upward)."""
    b = reliability_bins(confidences, correct, n_bins, binning)
    filled = b.count > 0
    return float(np.sum(b.count[filled] * np.abs(b.gap[filled])) / b.n)


def maximum_calibration_error(
    confidences: Any, correct: Any, n_bins: int = 15, binning: Binning = "width"
) -> float:
    """MCE: the largest |acc(B_m) − conf(B_m)| over non-empty bins."""
    b = reliability_bins(confidences, correct, n_bins, binning)
    return float(np.max(np.abs(b.gap[b.count > 0])))


def debiased_calibration_error(
    confidences: Any, correct: Any, n_bins: int = 15, binning: Binning = "width"
) -> float:
    """Debiased estimate of the binned ℓ2 calibration error (Kumar, Liang & Ma, 2019).

    The plug-in squared gap (acc − conf)² of a bin with n_m samples overestimates the true
    squared gap by the variance of its accuracy, acc(1 − acc)/(n_m − 1) unbiasedly estimated;
    subtracting it gives an unbiased estimate of Σ_m p_m (E[y|B_m] − conf(B_m))². Returns
    sqrt(max(0, that)): an RMS calibration error near 0 for a calibrated model, whatever n.
    Bins with a single sample carry no variance estimate and are skipped.
    """
    b = reliability_bins(confidences, correct, n_bins, binning)
    use = b.count > 1
    n_m = b.count[use].astype(np.float64)
    acc = b.accuracy[use]
    sq = (acc - b.mean_confidence[use]) ** 2 - acc * (1 - acc) / (n_m - 1)
    return float(np.sqrt(max(0.0, np.sum(n_m * sq) / b.n)))


def negative_log_likelihood(confidences: Any, correct: Any, eps: float = 1e-12) -> float:
    """Mean binary NLL of the events: −mean(y log c + (1 − y) log(1 − c)), nats."""
    c, y = check_pairs(confidences, correct)
    c = np.clip(c, eps, 1 - eps)
    return float(-np.mean(y * np.log(c) + (1 - y) * np.log1p(-c)))


def brier_score(confidences: Any, correct: Any) -> float:
    """Mean squared error of the confidence as a forecast of the event: mean((c − y)²)."""
    c, y = check_pairs(confidences, correct)
    return float(np.mean((c - y) ** 2))


def bootstrap_interval(
    metric: Callable[[np.ndarray, np.ndarray], float],
    confidences: Any,
    correct: Any,
    n_resamples: int = 1000,
    confidence_level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``metric(confidences, correct)`` over resampled pairs.

    Uses ``scipy.stats.bootstrap`` with paired resampling and a generator seeded by ``seed``.
    """
    from scipy.stats import bootstrap

    c, y = check_pairs(confidences, correct)
    if c.size < 2:
        raise ValueError("a bootstrap interval needs at least two pairs")
    res = bootstrap(
        (c, y),
        lambda cc, yy: metric(cc, yy),
        paired=True,
        vectorized=False,
        n_resamples=n_resamples,
        confidence_level=confidence_level,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def calibration_summary(
    confidences: Any, correct: Any, n_bins: int = 15, binning: Binning = "width"
) -> dict[str, float]:
    """ECE, MCE, debiased RMS error, NLL, Brier, accuracy and mean confidence in one dict."""
    c, y = check_pairs(confidences, correct)
    return {
        "n": float(c.size),
        "accuracy": float(y.mean()),
        "mean_confidence": float(c.mean()),
        "ece": expected_calibration_error(c, y, n_bins, binning),
        "mce": maximum_calibration_error(c, y, n_bins, binning),
        "debiased_rms_ce": debiased_calibration_error(c, y, n_bins, binning),
        "nll": negative_log_likelihood(c, y),
        "brier": brier_score(c, y),
    }


def grouped_bootstrap_interval(
    metric: Callable[..., float],
    groups: Any,
    *arrays: Any,
    n_resamples: int = 2000,
    confidence_level: float = 0.95,
    seed: int = 0,
    method: str = "percentile",
) -> tuple[float, float]:
    """Bootstrap interval of ``metric(*arrays)`` resampling whole groups.

    Rows of one group (for example the steps of one demonstration, which share a scene) are
    drawn together: each resample draws as many groups as there are, with replacement, and
    evaluates ``metric`` on the concatenation of their rows. Seeded by ``seed``.

    ``method``: ``"percentile"``, or ``"bca"`` (bias-corrected and accelerated, by
    :func:`scipy.stats.bootstrap` over the group labels, with its jackknife over groups). A
    statistic biased upward at small n, as the plug-in ECE is, has a percentile interval that
    can lie wholly above the estimate; BCa shifts the interval by the bootstrap's own bias. If
    BCa is undefined (every resample on one side of the estimate) the basic interval
    2θ̂ − q is returned instead.
    """
    if method not in ("percentile", "bca"):
        raise ValueError(f"method must be 'percentile' or 'bca', got {method!r}")
    g = np.asarray(groups)
    cols = [np.asarray(a) for a in arrays]
    if any(len(a) != len(g) for a in cols):
        raise ValueError("every array needs one entry per row of groups")
    ids, inverse = np.unique(g, return_inverse=True)
    if len(ids) < 2:
        raise ValueError("a grouped bootstrap needs at least two groups")
    members = [np.flatnonzero(inverse == k) for k in range(len(ids))]
    if method == "bca":
        return _grouped_bca(metric, members, cols, n_resamples, confidence_level, seed)
    rng = np.random.default_rng(seed)
    stats = np.empty(n_resamples)
    for b in range(n_resamples):
        rows = np.concatenate([members[k] for k in rng.integers(0, len(ids), len(ids))])
        stats[b] = metric(*(a[rows] for a in cols))
    alpha = (1.0 - confidence_level) / 2
    lo, hi = np.quantile(stats, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def _grouped_bca(metric: Callable[..., float], members: list[np.ndarray], cols: list[np.ndarray],
                 n_resamples: int, confidence_level: float, seed: int) -> tuple[float, float]:
    import warnings

    from scipy import stats

    def on_groups(labels: np.ndarray) -> float:
        rows = np.concatenate([members[int(k)] for k in labels])
        return metric(*(a[rows] for a in cols))

    labels = np.arange(len(members))
    # a jackknife of equal values (a head always right, say) makes BCa's acceleration 0/0: the
    # NaN interval that follows is replaced by the basic one below, so the warnings say nothing
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        res = stats.bootstrap((labels,), on_groups, vectorized=False, n_resamples=n_resamples,
                              confidence_level=confidence_level, method="BCa", rng=np.random.default_rng(seed))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if np.isfinite(lo) and np.isfinite(hi):
        return lo, hi
    alpha = (1.0 - confidence_level) / 2
    q_lo, q_hi = np.quantile(res.bootstrap_distribution, [alpha, 1.0 - alpha])
    theta = on_groups(labels)
    return float(2 * theta - q_hi), float(2 * theta - q_lo)
