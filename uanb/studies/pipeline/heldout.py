"""Reliability pairs, held-out NLL, Brier and ECE of spooled logits, with bootstrap intervals over
demonstrations."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from ...calibration import (
    apply_temperature,
    expected_calibration_error,
    neighbourhood_pairs,
    nll_profile,
    top_label_pairs,
)
from ...geometry import Grid
from ...selection.multiview import MultiViewGrid
from .family import ECE_BINS
from .spooling import HeadData

# -- 2. reliability and held-out metrics --------------------------------------------------------

def _softmax_rows(d: HeadData, grid: Grid | MultiViewGrid
                  ) -> Iterator[tuple[int, np.ndarray, int, np.ndarray | None, Grid]]:
    """Each softmax of each row of ``d``: (row, its logits, the expert's flat index on its grid,
    its target distribution or None, its grid). One per row for a plain head; one per view for
    a :class:`MultiViewGrid` head, whose expert cell per view is the mode of its target."""
    for i in range(len(d.targets)):
        if not isinstance(grid, MultiViewGrid):
            yield i, np.asarray(d.logits[i]), int(d.targets[i]), None, grid
            continue
        z = np.asarray(d.logits[i])
        t = np.asarray(d.targets[i])
        for v in range(z.shape[0]):
            if t.dtype.kind in "iu":
                yield i, z[v], int(t[v]), None, grid.view
            else:
                q = t[v].astype(np.float64)
                yield i, z[v], int(np.argmax(q)), q / q.sum(), grid.view


def reliability(d: HeadData, grid: Grid | MultiViewGrid, temperature: float, radius: float
                ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(confidence, correct) pairs at ``temperature``: the exact cell, and the neighbourhood event
    (the expert within the closed L∞ box of half-width ``radius``, grid units, of the argmax; its
    confidence is the calibrated mass in that box). A multi-view head gives one pair per view."""
    exact_c, exact_k, nb_c, nb_k = [], [], [], []
    for _, logits, target, _, g in _softmax_rows(d, grid):
        p = apply_temperature(np.asarray(logits, dtype=np.float32), temperature, event_ndim=g.ndim)
        expert = np.array(np.unravel_index(target, g.shape))[None]
        c, k = top_label_pairs(p[None], expert)
        exact_c.append(c[0]), exact_k.append(k[0])
        c, k = neighbourhood_pairs(p[None], expert, radius, spacing=g.spacing,
                                   metric="linf", periodic=g.periodic, closed=True)
        nb_c.append(c[0]), nb_k.append(k[0])
    return {"exact": (np.array(exact_c), np.array(exact_k)),
            "neighbourhood": (np.array(nb_c), np.array(nb_k))}


def heldout_nll(d: HeadData, temperature: float, grid: Grid | MultiViewGrid | None = None) -> float:
    """Mean NLL (nats) of the expert's index under softmax(logits / T), over every row of ``d``
    (:func:`~uanb.calibration.nll_profile`, fed one row at a time in float64: the spool is float16 /
    float32 and the core sums in its chunks' precision, so widening keeps the held-out NLL exact).
    For a multi-view ``grid``: the mean over rows of the mean over views of each view's
    cross-entropy against its target (what the shared T minimised)."""
    if isinstance(grid, MultiViewGrid):
        return float(np.mean(heldout_table(d, grid, temperature, None)["nll"]))

    def rows():
        for i in range(len(d.targets)):
            yield np.asarray(d.logits[i:i + 1], dtype=np.float64), d.targets[i:i + 1]

    return float(nll_profile(rows, None, [temperature])[0])


def heldout_table(d: HeadData, grid: Grid | MultiViewGrid, temperature: float, radius: float | None
                  ) -> dict[str, np.ndarray]:
    """Per softmax of held-out data at ``temperature`` (one per row; one per view of a row for a
    multi-view head): the demonstration, the full-grid NLL −log p̃(expert) (nats; −Σ q log p̃
    against a target distribution q), the full-grid Brier score Σ_a (p̃(a) − 1[a = expert])² =
    Σ p̃² − 2 p̃(expert) + 1, and the (confidence, correct) pairs of the exact cell and of the
    neighbourhood event (as :func:`reliability`, ``radius`` in grid units; skipped when None);
    one float64 softmax per row. Small enough to commit."""
    demo, nll, brier, exact_c, exact_k, nb_c, nb_k = [], [], [], [], [], [], []
    for i, logits, t, q, g in _softmax_rows(d, grid):
        z = np.asarray(logits, dtype=np.float64) / float(temperature)
        z -= z.max()
        log_p = z - np.log(np.exp(z).sum())
        p = np.exp(log_p)
        demo.append(d.demo[i])
        nll.append(-log_p.reshape(-1)[t] if q is None else -float(np.dot(q.reshape(-1), log_p.reshape(-1))))
        brier.append(float(np.dot(p.reshape(-1), p.reshape(-1))) - 2.0 * p.reshape(-1)[t] + 1.0)
        if radius is None:
            continue
        expert = np.array(np.unravel_index(t, g.shape))[None]
        c, k = top_label_pairs(p[None], expert)
        exact_c.append(c[0]), exact_k.append(k[0])
        c, k = neighbourhood_pairs(p[None], expert, radius, spacing=g.spacing, metric="linf",
                                   periodic=g.periodic, closed=True)
        nb_c.append(c[0]), nb_k.append(k[0])
    return {"demo": np.asarray(demo, dtype=np.int32), "nll": np.asarray(nll, dtype=np.float64),
            "brier": np.asarray(brier, dtype=np.float64),
            "exact_confidence": np.asarray(exact_c, dtype=np.float64), "exact_correct": np.asarray(exact_k, dtype=bool),
            "neighbourhood_confidence": np.asarray(nb_c, dtype=np.float64),
            "neighbourhood_correct": np.asarray(nb_k, dtype=bool)}


def heldout_metrics(table: Mapping[str, np.ndarray], n_resamples: int = 2000, seed: int = 0
                    ) -> dict[str, float]:
    """Mean NLL, mean Brier and the ECE (15 equal-width bins) of both events of a
    :func:`heldout_table`, each with a 95 % bootstrap interval over demonstrations (their steps
    resampled together; None with fewer than two demonstrations): the percentile interval, as
    every pre-registration names (``<metric>_ci``), and for the ECE the bias-corrected one beside
    it (``ece_<event>_ci_bca``, BCa, floored at 0). The plug-in ECE is biased upward at these
    sizes, so a resample's ECE tends to exceed the sample's: the percentile interval can lie
    wholly above the estimate, and BCa's bias correction moves it down, past the estimate too
    when the bias is large; neither is wrong, they answer with different corrections."""
    from ...calibration import grouped_bootstrap_interval

    out: dict[str, Any] = {"rows": int(len(table["demo"])), "demos": int(len(np.unique(table["demo"])))}

    def interval(metric: Callable[..., float], *arrays: np.ndarray, method: str = "percentile"
                 ) -> tuple[float, float] | None:
        if out["demos"] < 2:
            return None  # one demonstration: no interval
        return grouped_bootstrap_interval(metric, table["demo"], *arrays, n_resamples=n_resamples, seed=seed,
                                          method=method)

    for name in ("nll", "brier"):
        out[name] = float(np.mean(table[name]))
        out[f"{name}_ci"] = interval(np.mean, table[name])
    for event in ("exact", "neighbourhood"):
        c, k = table[f"{event}_confidence"], table[f"{event}_correct"]

        def ece(cc: np.ndarray, kk: np.ndarray) -> float:
            return expected_calibration_error(cc, kk, n_bins=ECE_BINS)

        out[f"ece_{event}"] = ece(c, k)
        out[f"ece_{event}_ci"] = interval(ece, c, k)
        ci = interval(ece, c, k, method="bca")
        out[f"ece_{event}_ci_bca"] = None if ci is None else (max(0.0, ci[0]), max(0.0, ci[1]))
    return out
