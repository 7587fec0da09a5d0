"""The exact law of split-conformal coverage (Vovk 2012; Angelopoulos & Bates 2021, §3.2).

With n calibration scores, continuous (no ties, almost surely) and exchangeable with the test
scores, and k = ⌈(n + 1)(1 − α)⌉:

- the coverage of fresh data *given* the calibration set, C = P(s ≤ q̂ | calibration), is
  distributed as Beta(k, n + 1 − k): mean k/(n + 1) ∈ [1 − α, 1 − α + 1/(n + 1));
- the number of m test points covered is beta-binomial BetaBinom(m, k, n + 1 − k): Binomial(m, C)
  mixed over C. The same law holds when a fixed pool of n + m points with distinct scores is
  split at random into n calibration and m test points (the arrangement of ranks is uniform).

With ties (a discrete score such as non-randomised APS on maps with equal cells) coverage is
only stochastically larger than these laws.
"""

from __future__ import annotations

from typing import Any

from scipy import stats

from ._inputs import check_count
from .quantile import conformal_rank


def coverage_law(n: int, alpha: float) -> Any:
    """Beta(k, n + 1 − k) (a frozen ``scipy.stats.beta``): the coverage given n calibration scores."""
    k = conformal_rank(n, alpha)
    return stats.beta(k, n + 1 - k)


def covered_count_law(n: int, alpha: float, m: int) -> Any:
    """BetaBinom(m, k, n + 1 − k) (a frozen ``scipy.stats.betabinom``): how many of m test points are covered."""
    k = conformal_rank(n, alpha)
    return stats.betabinom(check_count(m, "m"), k, n + 1 - k)
