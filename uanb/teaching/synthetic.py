"""Synthetic data with a known calibration, for teaching and for testing estimators.

Everything here is synthetic by construction (no policy, no simulator): it shows what a
metric does when the truth is known, and is never evidence for the paper's claims.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..calibration.metrics import debiased_calibration_error, expected_calibration_error


def calibrated_pairs(n: int, rng: np.random.Generator, a: float = 4.0, b: float = 1.5):
    """n (confidence, correct) pairs of a perfectly calibrated forecaster.

    Confidences c ~ Beta(a, b) (mostly confident, like a classifier's top label) and
    correct ~ Bernoulli(c), so P(correct | c) = c exactly.
    """
    conf = rng.beta(a, b, size=n)
    return conf, rng.uniform(size=n) < conf


def ece_bias_study(
    sample_sizes: Sequence[int],
    bin_counts: Sequence[int],
    n_simulations: int,
    rng: np.random.Generator,
) -> list[dict[str, float]]:
    """Mean and spread of ECE estimates on perfectly calibrated data (true ECE = 0).

    One row per (n, M): the plug-in ECE with equal-width and equal-mass bins and the debiased
    RMS estimate, each averaged over ``n_simulations`` data sets of n pairs.
    """
    rows = []
    for n in sample_sizes:
        for m in bin_counts:
            width, mass, debiased = [], [], []
            for _ in range(n_simulations):
                c, y = calibrated_pairs(int(n), rng)
                width.append(expected_calibration_error(c, y, m, "width"))
                mass.append(expected_calibration_error(c, y, m, "mass"))
                debiased.append(debiased_calibration_error(c, y, m, "width"))
            rows.append({
                "n": int(n), "bins": int(m),
                "ece_width": float(np.mean(width)), "ece_width_sd": float(np.std(width)),
                "ece_mass": float(np.mean(mass)), "ece_mass_sd": float(np.std(mass)),
                "debiased": float(np.mean(debiased)), "debiased_sd": float(np.std(debiased)),
            })
    return rows


def heatmap_logits(
    n: int,
    shape: tuple[int, int],
    rng: np.random.Generator,
    overconfidence: float = 3.0,
    blob_sigma: tuple[float, float] = (2.0, 5.0),
    noise: float = 0.6,
):
    """Policy-like heatmap logits whose calibrated temperature is about ``overconfidence``.

    For each sample the "true" action distribution q is a Gaussian blob (an object, σ drawn in
    ``blob_sigma`` pixels) and the expert action is drawn from q. The model's logits are
    ``overconfidence · (log q + ε)`` with a smooth-free pixel noise ε ~ N(0, noise²): the
    shape is right but the scale too sharp, which temperature scaling undoes.

    Returns logits (n, H, W) float32, expert flat indices (n,), and blob centres (n, 2).
    """
    h, w = shape
    yy, xx = np.mgrid[:h, :w]
    logits = np.empty((n, h, w), np.float32)
    expert = np.empty(n, np.int64)
    centres = np.empty((n, 2))
    for i in range(n):
        cy, cx = rng.uniform(0.2, 0.8) * h, rng.uniform(0.2, 0.8) * w
        s = rng.uniform(*blob_sigma)
        log_q = -((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * s**2)
        log_q -= np.log(np.exp(log_q).sum())
        q = np.exp(log_q).ravel()
        expert[i] = rng.choice(h * w, p=q / q.sum())
        logits[i] = overconfidence * (log_q + noise * rng.standard_normal((h, w)))
        centres[i] = cy, cx
    return logits, expert, centres
