"""Demo data and teaching computations of notebook 02 (uncertainty-aware selection).

Everything here is built on :mod:`uanb.selection` and :mod:`uanb.calibration`; nothing here is
needed to *use* the selectors. The pieces:

- :func:`toy_heatmap` — a 2-D logit map with a broad object and a sharp, isolated distractor
  spike one logit above the object's peak: greedy picks the spike, UA the object's centre;
  :func:`edge_heatmap` — an object centred on the grid's border (UA moves inward as T grows);
- :func:`choices_against_temperature`, :func:`greedy_temperature_limit` and
  :func:`large_temperature_choice` — Algorithm 1's choice as a function of T, the T below
  which it returns the greedy action, and its T → ∞ limit;
- :func:`rotation_example` — 72 rotation bins with a cluster across the 355°/0° seam;
- :func:`authors_peract_probs`, :func:`authors_example_logits` and :func:`kept_counts` — the
  authors' PerAct deployment code divides *probabilities* by T and takes a second softmax;
- :func:`blob_grid` and :func:`time_selectors` — the speed study.

The toy numbers (40 × 40, object σ = 4 cells of height 6, spike 1 logit above) are written once
below, so the notebook, its tests and its exercises agree on them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..calibration import apply_temperature
from ..geometry import Metric
from ..selection import SparseSearch, greedy, neighbourhood_sum, ua_select, ua_sparse_select
from ..selection.reference import brute_force_sum, sparse_select_dense

TOY_SHAPE = (40, 40)
TOY_OBJECT = (24, 14)  # row, col of the object's centre
TOY_OBJECT_SIGMA = 4.0  # cells
TOY_OBJECT_HEIGHT = 6.0  # logits above the background
TOY_SPIKE = (10, 29)
TOY_SPIKE_GAP = 1.0  # the spike's logit is this much above the highest other logit
TOY_NOISE = 0.1  # standard deviation of the background logits
TOY_TAU = 3.0  # cells

EDGE_COLUMN = 20
EDGE_SIGMA = 2.5
EDGE_TAU = 5.0


@dataclass(frozen=True)
class ToyHeatmap:
    """A 2-D logit map z with one broad object and one isolated spike (float64)."""

    logits: np.ndarray
    object_centre: tuple[int, int]
    spike: tuple[int, int]


def _gaussian(shape: tuple[int, ...], centre: Sequence[float], sigma: float) -> np.ndarray:
    """exp(−|a − c|² / 2σ²) on the integer grid of ``shape`` (separable, float64)."""
    out = np.ones(shape)
    for axis, (n, c) in enumerate(zip(shape, centre)):
        g = np.exp(-((np.arange(n) - c) ** 2) / (2.0 * sigma**2))
        out = out * g.reshape([-1 if k == axis else 1 for k in range(len(shape))])
    return out


def toy_heatmap(rng: np.random.Generator, shape: tuple[int, int] = TOY_SHAPE,
                object_centre: tuple[int, int] = TOY_OBJECT, object_sigma: float = TOY_OBJECT_SIGMA,
                object_height: float = TOY_OBJECT_HEIGHT, spike: tuple[int, int] = TOY_SPIKE,
                spike_gap: float = TOY_SPIKE_GAP, noise: float = TOY_NOISE) -> ToyHeatmap:
    """Logits z = h·exp(−|a − c|²/2σ²) + noise, and one cell (the spike) set to max z + gap.

    The spike is the greedy action; the object holds far more probability mass, so a
    neighbourhood sum of a few cells prefers the object's centre.
    """
    z = object_height * _gaussian(shape, object_centre, object_sigma)
    z = z + noise * rng.standard_normal(shape)
    z[spike] = float(z.max()) + spike_gap
    return ToyHeatmap(z, tuple(object_centre), tuple(spike))


def edge_heatmap(shape: tuple[int, int] = TOY_SHAPE, column: int = EDGE_COLUMN, sigma: float = EDGE_SIGMA,
                 height: float = TOY_OBJECT_HEIGHT) -> np.ndarray:
    """Logits of an object centred on the top border (row 0, ``column``), no noise."""
    return height * _gaussian(shape, (0, column), sigma)


def softmax_grid(logits: Any, temperature: float) -> np.ndarray:
    """p̃ = softmax(z / T) over the whole grid, in float64 (the paper's calibrated model)."""
    z = np.asarray(logits, dtype=np.float64)
    return apply_temperature(z, temperature, event_ndim=z.ndim)


def choices_against_temperature(logits: Any, temperatures: Sequence[float], tau: float,
                                metric: Metric = "l2", closed: bool = False) -> list[tuple[int, ...]]:
    """Algorithm 1's choice argmax_a Σ_{d(a,a')<τ} softmax(z/T)(a') for each T."""
    return [ua_select(softmax_grid(logits, t), tau, metric, closed=closed) for t in temperatures]


def greedy_temperature_limit(logits: Any, tau: float, metric: Metric = "l2", closed: bool = False,
                             low: float = 1e-3, high: float = 1e3, per_decade: int = 100,
                             rtol: float = 1e-4) -> float:
    """The temperature T* up to which Algorithm 1 returns the greedy action.

    Scans T on a log grid from ``low`` to ``high`` (``per_decade`` points a decade) for the
    first T where UA ≠ greedy, then bisects (in log T, to ``rtol``) between it and the
    previous grid point. Near T* the choice is decided by float64 round-off (the other cells'
    mass is at the resolution of p̃(a*)), so within a few per cent of T* it can flicker
    between greedy and a neighbour: T* is sharp to the scan's resolution only, and isolated
    temperatures slightly below it may already differ. Returns ``high`` when UA equals greedy
    on the whole scan; raises ValueError when it already differs at ``low``.
    """
    target = greedy(softmax_grid(logits, 1.0))  # the argmax of z, whatever T

    def same(t: float) -> bool:
        return ua_select(softmax_grid(logits, t), tau, metric, closed=closed) == target

    grid = np.geomspace(low, high, int(round(per_decade * np.log10(high / low))) + 1)
    if not same(float(grid[0])):
        raise ValueError(f"UA already differs from greedy at T = {low:g}; lower `low`")
    lo = float(grid[0])
    for t in grid[1:]:
        if not same(float(t)):
            hi = float(t)
            break
        lo = float(t)
    else:
        return float(high)
    while hi / lo > 1 + rtol:
        mid = float(np.sqrt(lo * hi))
        lo, hi = (mid, hi) if same(mid) else (lo, mid)
    return lo


def temperature_where_choice_becomes(logits: Any, tau: float, target: Sequence[int], low: float, high: float,
                                     metric: Metric = "l2", closed: bool = False, rtol: float = 1e-6) -> float:
    """The T in [low, high] (to ``rtol``) from which Algorithm 1 chooses ``target``, by bisection.

    Assumes one switch: UA ≠ target at ``low`` and = target at ``high`` (ValueError otherwise).
    Unlike :func:`greedy_temperature_limit`, a switch between two regions of the heatmap is a
    genuine crossing of two sums, so it does not depend on floating-point round-off.
    """
    target = tuple(int(v) for v in target)

    def hit(t: float) -> bool:
        return ua_select(softmax_grid(logits, t), tau, metric, closed=closed) == target

    if hit(low) or not hit(high):
        raise ValueError(f"need UA ≠ {target} at T = {low:g} and UA = {target} at T = {high:g}")
    while high / low > 1 + rtol:
        mid = float(np.sqrt(low * high))
        low, high = (low, mid) if hit(mid) else (mid, high)
    return float(high)


def neighbour_counts(shape: tuple[int, ...], tau: float, metric: Metric = "l2", closed: bool = False) -> np.ndarray:
    """|N(a)|: how many actions of the grid lie within τ of each action (fewer at the border)."""
    return np.rint(neighbourhood_sum(np.ones(shape), tau, metric, closed=closed)).astype(np.int64)


def large_temperature_choice(logits: Any, tau: float, metric: Metric = "l2", closed: bool = False) -> tuple[int, ...]:
    """The T → ∞ limit of Algorithm 1's choice, from the first-order expansion of the softmax.

    p̃(a') ≈ (1 + z(a')/T) / |A|, so S(a) ≈ (|N(a)| + Σ_{N(a)} z / T) / |A|: first the most
    neighbours, then, among those cells, the largest neighbourhood sum of the logits
    (further ties: highest z, then lowest flat index).
    """
    z = np.asarray(logits, dtype=np.float64)
    counts = neighbour_counts(z.shape, tau, metric, closed)
    # a constant shift adds the same amount to every cell with |N(a)| = max, so the ranking holds
    zsum = neighbourhood_sum(z - z.min() + 1.0, tau, metric, closed=closed)
    interior = counts == counts.max()
    best = zsum[interior].max()
    cand = np.flatnonzero(interior.ravel() & (zsum.ravel() >= best - 1e-12 * abs(best)))
    top = z.ravel()[cand]
    winner = int(cand[top == top.max()].min())
    return tuple(int(i) for i in np.unravel_index(winner, z.shape))


def first_full_row(shape: tuple[int, ...], tau: float, metric: Metric = "l2", closed: bool = False) -> int:
    """The first row (axis 0) whose cells have the full neighbourhood |N(a)| = max (mid column)."""
    counts = neighbour_counts(shape, tau, metric, closed)
    column = counts[:, shape[1] // 2]
    return int(np.flatnonzero(column == counts.max())[0])


def distance(a: Sequence[int], b: Sequence[int]) -> float:
    """Euclidean distance between two index tuples, in cells."""
    return float(np.linalg.norm(np.subtract(a, b)))


# --------------------------------------------------------------------------- rotation axis
ROTATION_BINS = 72  # 5° bins, as in PerAct and RVT


def rotation_example(n_bins: int = ROTATION_BINS) -> np.ndarray:
    """Probabilities over ``n_bins`` angles: a broad cluster across the 355°/0° seam (bins
    n−2, n−1, 0, 1; 40 % of the mass) and a sharper isolated peak at 180° (17 % in one bin,
    4 % in each neighbour), the rest spread evenly. Greedy picks 180°; a blur that wraps
    around the seam picks the cluster; RVT's zero-padded blur splits the cluster and picks
    180° too.
    """
    p = np.full(n_bins, 0.0)
    half = n_bins // 2
    for b in (-2, -1, 0, 1):
        p[b % n_bins] = 0.10
    p[half] = 0.17
    p[half - 1] = p[half + 1] = 0.04
    rest = p == 0
    p[rest] = (1.0 - p.sum()) / rest.sum()
    return p


# --------------------------------------------------------------------------- the authors' PerAct code
def authors_peract_probs(logits: Any, temperature: float) -> np.ndarray:
    """softmax(softmax(z) / T): what the authors' PerAct deployment code feeds Algorithm 2.

    The paper's calibrated model is softmax(z / T) (:func:`softmax_grid`). Dividing the
    *probabilities* p ∈ [0, 1] by T ≥ 1 leaves the second softmax's inputs in [0, 1/T], so any
    two actions differ by at most a factor e^{1/T}: over 10⁶ voxels it is almost flat.
    """
    from ..calibration import divide_probabilities

    z = np.asarray(logits, dtype=np.float64)
    return divide_probabilities(z, temperature, event_ndim=z.ndim)


def authors_example_logits(rng: np.random.Generator, shape: tuple[int, int, int] = (100, 100, 100)) -> np.ndarray:
    """PerAct-sized logits: noise (σ 0.5), a broad low region (height 5, σ 4 cells) at the
    centre and a sharp, high peak (height 14, σ 1.5) 10 voxels away along the last axis.

    At T = 1 the peak holds about two thirds of the probability; the broad region holds more
    voxels of above-average probability. The paper's UA weighs mass, the authors' variant
    counts voxels.
    """
    shape = tuple(int(n) for n in shape)
    centre = np.array([n // 2 for n in shape], dtype=float)
    peak = centre.copy()
    peak[-1] += 10
    z = 0.5 * rng.standard_normal(shape)
    z += 5.0 * _gaussian(shape, centre, 4.0)
    z += 14.0 * _gaussian(shape, peak, 1.5)
    return z


def kept_counts(search: SparseSearch, shape: tuple[int, ...], tau: float) -> np.ndarray:
    """For each candidate of Algorithm 2's cube: how many kept actions lie within d < τ."""
    coords = np.stack(np.unravel_index(search.kept, shape), axis=1)
    tree = cKDTree(coords)
    # integer coordinates: d < τ ⇔ d² < τ², checked exactly below
    pairs = cKDTree(search.candidates).sparse_distance_matrix(tree, tau + 1e-9, output_type="ndarray")
    i, j = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    inside = np.sum((search.candidates[i] - coords[j]) ** 2, axis=1) < tau * tau
    return np.bincount(i[inside], minlength=len(search.candidates))


# --------------------------------------------------------------------------- speed study
def blob_grid(shape: tuple[int, ...], rng: np.random.Generator, blobs: int = 3) -> np.ndarray:
    """Policy-like float32 probabilities: softmax of Gaussian blobs (σ 1.5–4, heights 8–16)
    over noise of standard deviation 2."""
    z = 2.0 * rng.standard_normal(shape)
    for _ in range(blobs):
        c = [rng.uniform(0.1 * n, 0.9 * n) for n in shape]
        z += rng.uniform(8, 16) * _gaussian(tuple(shape), c, rng.uniform(1.5, 4.0))
    return softmax_grid(z, 1.0).astype(np.float32)


SPEED_METHODS: dict[str, str] = {
    "brute force, O(|A|²)": "every distance d(a, a'), the definition of Algorithm 1",
    "Algorithm 2, dense matrix": "the authors' PerAct code: 1331 candidates × 4000 kept",
    "Algorithm 2, k-d tree": "uanb.selection.ua_sparse_select",
    "Algorithm 1, full sum (FFT)": "S everywhere by FFT, then argmax",
    "Algorithm 1, exact (uanb)": "uanb.selection.ua_select (branch and bound)",
}


def _median_seconds(run: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def time_selectors(sides: Sequence[int], repeats: int, brute_force_max_cells: int, rng: np.random.Generator,
                   tau: float = 5.0, brute_force_repeats: int = 1) -> list[dict[str, Any]]:
    """Median wall time of each selector of :data:`SPEED_METHODS` on n × n × n blob grids.

    One row per (side, method): ``side``, ``cells``, ``method``, ``seconds``, ``agrees``
    (whether the method chose the exact action). The brute force runs only on grids of at most
    ``brute_force_max_cells`` cells (its cost grows like |A|²). Each method is called once
    before timing (caches, first-call imports).
    """
    rows = []
    for n in sides:
        p = blob_grid((n, n, n), rng)
        exact = ua_select(p, tau)
        runs: dict[str, Callable[[], Any]] = {
            "Algorithm 2, dense matrix": lambda: sparse_select_dense(p, tau),
            "Algorithm 2, k-d tree": lambda: ua_sparse_select(p, tau),
            "Algorithm 1, full sum (FFT)": lambda: np.unravel_index(
                int(np.argmax(neighbourhood_sum(p, tau, method="fft"))), p.shape),
            "Algorithm 1, exact (uanb)": lambda: ua_select(p, tau),
        }
        if p.size <= brute_force_max_cells:
            runs = {"brute force, O(|A|²)": lambda: np.unravel_index(
                int(np.argmax(brute_force_sum(p, tau))), p.shape), **runs}
        for name, run in runs.items():
            choice = tuple(int(v) for v in run())
            reps = brute_force_repeats if name.startswith("brute") else repeats
            seconds = _median_seconds(run, reps)
            rows.append({"side": int(n), "cells": int(p.size), "method": name, "seconds": seconds,
                         "agrees": choice == exact})
    return rows


__all__ = [
    "EDGE_COLUMN", "EDGE_SIGMA", "EDGE_TAU", "ROTATION_BINS", "SPEED_METHODS", "TOY_OBJECT", "TOY_SHAPE",
    "TOY_SPIKE", "TOY_TAU", "ToyHeatmap", "authors_example_logits", "authors_peract_probs", "blob_grid",
    "choices_against_temperature", "distance", "edge_heatmap", "first_full_row", "greedy_temperature_limit",
    "kept_counts", "large_temperature_choice", "neighbour_counts", "rotation_example", "softmax_grid",
    "temperature_where_choice_becomes", "time_selectors", "toy_heatmap",
]
