"""Benchmark: fit T on 100 samples × 10⁶ classes (a PerAct-sized 100³ head).

Logits are policy-like: three Gaussian blobs on a 100³ grid over unit-variance noise, scaled
so the model is over-confident; targets are drawn from softmax(logits / T*) with T* = 2.5 by
the Gumbel-max trick, so the fit has a known answer. Timed: ``fit_temperature`` on the
float32 array (no copy). Reported: wall time, Newton passes, peak resident memory of the whole
process (the 400 MB of logits included) and its increase during the fit. ``--baseline`` also
times the textbook in-memory float64 fit (``scipy.optimize.minimize_scalar`` over T) in the same
process and prints the ratio.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..calibration import fit_temperature
from .memory import current_rss, peak_rss

GOAL_SECONDS = 3.0
GOAL_BYTES = 1.5 * 2**30


def policy_like_logits(n: int, side: int, rng: np.random.Generator, true_t: float):
    """(n, side³) float32 logits with blobs, and targets drawn at temperature ``true_t``."""
    k = side**3
    logits = np.empty((n, k), np.float32)
    targets = np.empty(n, np.int64)
    axis = np.arange(side, dtype=np.float32)
    for i in range(n):
        row = rng.standard_normal(k, dtype=np.float32)
        cube = row.reshape(side, side, side)
        for _ in range(3):
            c = rng.uniform(10, side - 10, 3).astype(np.float32)
            g = [np.exp(-((axis - ck) ** 2) / (2 * 3.0**2)) for ck in c]
            cube += 8.0 * rng.uniform(0.5, 1.0) * (g[0][:, None, None] * g[1][None, :, None] * g[2][None, None, :])
        row *= 2.0
        logits[i] = row
        gumbel = rng.gumbel(size=k).astype(np.float32)
        targets[i] = int(np.argmax(row / true_t + gumbel))
    return logits, targets


def float64_reference_fit(logits: np.ndarray, targets: np.ndarray) -> float:
    """The textbook fit: a float64 copy in memory, bounded scalar search over log T."""
    from scipy.optimize import minimize_scalar
    from scipy.special import logsumexp

    z = logits.astype(np.float64)
    picked = z[np.arange(len(z)), targets]

    def nll(log_t: float) -> float:
        t = np.exp(log_t)
        return float(np.mean(logsumexp(z / t, axis=1) - picked / t))

    res = minimize_scalar(nll, bounds=(np.log(1e-2), np.log(1e2)), method="bounded")
    return float(np.exp(res.x))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench calibration", description=__doc__)
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--side", type=int, default=100, help="grid side: classes = side³")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline", action="store_true", help="also time the float64 reference fit")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    logits, targets = policy_like_logits(args.samples, args.side, rng, true_t=2.5)
    k = logits.shape[1]
    print(f"temperature fit: {args.samples} samples x {k:,} classes float32 "
          f"({logits.nbytes / 2**20:.0f} MiB of logits), T* = 2.5")
    rss0 = current_rss()
    times, fit = [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        fit = fit_temperature(logits, targets)
        times.append(time.perf_counter() - t0)
    peak = peak_rss()
    best, median = min(times), float(np.median(times))
    print(f"  fitted T = {fit.temperature:.4f} in {fit.iterations} passes; "
          f"NLL {fit.nll_before:.4f} -> {fit.nll_after:.4f}")
    print(f"  time: median {median:.3f} s, min {best:.3f} s over {args.repeats} runs "
          f"(goal < {GOAL_SECONDS:.1f} s) -> {'OK' if median < GOAL_SECONDS else 'OVER GOAL'}")
    print(f"  peak memory: {peak / 2**30:.2f} GiB whole process (logits included), "
          f"+{max(0, peak - rss0) / 2**20:.0f} MiB during the fit "
          f"(goal < {GOAL_BYTES / 2**30:.1f} GiB) -> {'OK' if peak < GOAL_BYTES else 'OVER GOAL'}")
    if args.baseline:
        t0 = time.perf_counter()
        t_ref = float64_reference_fit(logits, targets)
        ref_time = time.perf_counter() - t0
        print(f"  float64 in-memory reference: T = {t_ref:.4f} in {ref_time:.2f} s, peak "
              f"{peak_rss() / 2**30:.2f} GiB; relative T difference "
              f"{abs(t_ref - fit.temperature) / t_ref:.1e}; speed-up x{ref_time / median:.1f}")
    return 0
