"""Figures of notebook 10: conformal action sets on a heatmap, their coverage against its exact
law, and their shapes with and without temperature scaling."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .calibration import _pyplot

SCORE_LABELS: dict[str, str] = {"lac": "LAC", "aps": "APS", "aps_randomised": "APS (randomised)",
                                "neighbourhood": "neighbourhood (1 − S_τ)"}


def _window(masks: Mapping[str, np.ndarray], point: Sequence[int], shape: tuple[int, int],
            margin: int) -> tuple[slice, slice]:
    """Rows and columns around every set and ``point``, ``margin`` pixels wider on each side."""
    union = np.zeros(shape, dtype=bool)
    for mask in masks.values():
        union |= np.asarray(mask, dtype=bool)
    union[int(point[0]), int(point[1])] = True
    rows, cols = np.nonzero(union)
    return (slice(max(0, rows.min() - margin), min(shape[0], rows.max() + margin + 1)),
            slice(max(0, cols.min() - margin), min(shape[1], cols.max() + margin + 1)))


def sets_figure(probs: np.ndarray, masks: Mapping[str, np.ndarray], expert_rc: Sequence[int], title: str = "",
                margin: int = 12):
    """The calibrated pick map (log10 probability) beside each score's prediction set (a
    boolean mask over the same pixels), cropped to the sets and the expert's pixel with
    ``margin`` pixels around them; the expert's pixel marked on every panel."""
    plt = _pyplot()
    rows, cols = _window(masks, expert_rc, probs.shape, margin)
    shown = np.log10(np.maximum(probs[rows, cols], 1e-12))
    point = (expert_rc[0] - rows.start, expert_rc[1] - cols.start)
    fig, axes = plt.subplots(1, 1 + len(masks), figsize=(2.6 * (1 + len(masks)), 3.6))
    image = axes[0].imshow(shown, cmap="viridis")
    fig.colorbar(image, ax=axes[0], fraction=0.046, label="log10 p")
    axes[0].set_title("calibrated pick map")
    for ax, (name, mask) in zip(axes[1:], masks.items()):
        part = np.asarray(mask, dtype=bool)[rows, cols]
        ax.imshow(shown, cmap="gray_r", alpha=0.4)
        ax.imshow(np.ma.masked_where(~part, part), cmap="autumn", vmin=0, vmax=1, alpha=0.85)
        ax.set_title(f"{SCORE_LABELS.get(name, name)}\n{int(np.sum(mask))} px", fontsize=9)
    for ax in axes:
        ax.plot(point[1], point[0], marker="x", color="cyan", markersize=9, mew=2)
        ax.set_xticks([])
        ax.set_yticks([])
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def coverage_figure(panels: Mapping[str, Sequence[Mapping[str, Any]]]):
    """One row per family: for each α, the histogram of the test-half coverage over random splits
    (``coverages``) with the beta-binomial law's 5–95 % range and 1 − α marked."""
    plt = _pyplot()
    rows = list(panels.items())
    n_cols = max(len(s) for _, s in rows)
    fig, axes = plt.subplots(len(rows), n_cols, figsize=(3.4 * n_cols, 2.8 * len(rows)), squeeze=False)
    for r, (family, summaries) in enumerate(rows):
        for c, s in enumerate(summaries):
            ax = axes[r][c]
            ax.hist(s["coverages"], bins=np.linspace(0.5, 1.0, 26), color="0.6", density=True)
            ax.axvspan(s["law_p05"], s["law_p95"], color="tab:blue", alpha=0.15, label="law 5–95 %")
            ax.axvline(1 - s["alpha"], color="tab:red", lw=1.5, label="1 − α")
            ax.axvline(s["mean"], color="k", lw=1, ls="--", label="mean")
            ax.set_title(f"{family}, α = {s['alpha']:g} (n = {s['n_cal']})", fontsize=9)
            ax.set_xlabel("coverage on the test half")
        for c in range(len(summaries), n_cols):
            axes[r][c].axis("off")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def efficiency_figure(rows: Sequence[Mapping[str, Any]], scores: Sequence[str]):
    """Mean set size (log) and mean number of pieces per score, at T = 1 and calibrated, one
    panel pair per family (``rows``: efficiency rows with a ``family`` key)."""
    plt = _pyplot()
    families = list(dict.fromkeys(r["family"] for r in rows))
    fig, axes = plt.subplots(len(families), 2, figsize=(9, 2.9 * len(families)), squeeze=False)
    width = 0.38
    for i, family in enumerate(families):
        for j, key in enumerate(("mean_size", "mean_components")):
            ax = axes[i][j]
            for k, temperature in enumerate(("T1", "cal")):
                values = [np.mean([r[key] for r in rows if r["family"] == family and r["score"] == s
                                   and r["temperature"] == temperature]) for s in scores]
                ax.bar(np.arange(len(scores)) + (k - 0.5) * width, values, width,
                       label="T = 1" if temperature == "T1" else "calibrated")
            ax.set_xticks(np.arange(len(scores)), [SCORE_LABELS.get(s, s) for s in scores], fontsize=7,
                          rotation=15)
            ax.set_title(f"{family}: {'set size (cells)' if key == 'mean_size' else 'pieces'}", fontsize=9)
            if key == "mean_size":
                ax.set_yscale("log")
        axes[i][0].legend(fontsize=7)
    fig.tight_layout()
    return fig
