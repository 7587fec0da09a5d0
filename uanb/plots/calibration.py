"""Figures of the kit. Each function returns a matplotlib Figure (nothing is shown or saved),
so a notebook and a test draw exactly the same thing; save with :func:`uanb.artifacts.save_figure`.
Each draws in the kit's style (:func:`uanb.plots.style.rc`); the ``*_panel`` functions and
:func:`draw_reliability` draw on a given axes and leave the style to the figure that holds it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..calibration.metrics import expected_calibration_error, reliability_bins
from . import style
from .style import MIN_FONT_PT, OKABE_ITO

#: the colours of what is not a method (a method's is :func:`uanb.plots.style.method_colour`), all
#: from the Okabe–Ito palette with one meaning each: a measured output (a reliability diagram's
#: accuracy bars, the quantity a curve follows) blue; its gap or error (the gap to the mean
#: confidence, the alternative it is set against) vermillion; reference lines (perfect calibration,
#: zero, a chosen step) black; neutral fills (histograms of what is not a method) light black
OUTPUT_COLOUR = OKABE_ITO["blue"]
GAP_COLOUR = OKABE_ITO["vermillion"]
REFERENCE_COLOUR = OKABE_ITO["black"]
NEUTRAL_ALPHA = 0.35
#: colours of a series of curves that are not methods (numbers of bins, shapes, loss curves), in order
SERIES_COLOURS = (OKABE_ITO["blue"], OKABE_ITO["vermillion"], OKABE_ITO["bluish green"], OKABE_ITO["orange"],
                  OKABE_ITO["reddish purple"], OKABE_ITO["sky blue"], OKABE_ITO["yellow"], OKABE_ITO["black"])


def _pyplot():
    """matplotlib.pyplot, imported on first use (the core of the kit does not need it)."""
    import matplotlib.pyplot as plt

    return plt


def draw_reliability(ax, confidences: Any, correct: Any, n_bins: int = 15, title: str | None = None,
                     binning: str = "width", hist_ax=None) -> float:
    """Draw a reliability diagram on ``ax`` in the style of Guo et al. and the paper.

    Bars: accuracy per confidence bin ("outputs", blue); hatched vermillion: the gap to the bin's
    mean confidence; dashed black diagonal: perfect calibration; the ECE in a box. If ``hist_ax`` is
    given, the confidence histogram with the mean confidence and the accuracy goes there.
    Returns the ECE.
    """
    b = reliability_bins(confidences, correct, n_bins, binning)
    ece = expected_calibration_error(confidences, correct, n_bins, binning)
    left, width = b.edges[:-1], np.diff(b.edges)
    filled = b.count > 0
    acc = np.where(filled, b.accuracy, 0.0)
    conf = np.where(filled, b.mean_confidence, 0.0)
    ax.bar(left, acc, width=width, align="edge", color=OUTPUT_COLOUR, edgecolor="black",
           linewidth=0.6, label="outputs (accuracy)")
    ax.bar(left[filled], (conf - acc)[filled], bottom=acc[filled], width=width[filled], align="edge",
           color=GAP_COLOUR, alpha=0.45, edgecolor=GAP_COLOUR, hatch="//", linewidth=0.6, label="gap")
    ax.plot([0, 1], [0, 1], "--", color=REFERENCE_COLOUR, linewidth=1.0)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("confidence")
    ax.set_ylabel("accuracy")
    ax.set_aspect("equal")
    ax.text(0.96, 0.04, f"ECE = {100 * ece:.2f} %", transform=ax.transAxes, ha="right", va="bottom",
            fontsize=11, bbox={"boxstyle": "round", "facecolor": "lavender", "alpha": 0.9})
    ax.legend(loc="upper left", fontsize=MIN_FONT_PT, frameon=False)
    if title:
        ax.set_title(title)
    if hist_ax is not None:
        c = np.asarray(confidences, dtype=float).ravel()
        y = np.asarray(correct, dtype=float).ravel()
        hist_ax.hist(c, bins=b.edges, color=REFERENCE_COLOUR, alpha=NEUTRAL_ALPHA, edgecolor=REFERENCE_COLOUR,
                     linewidth=0.5,
                     weights=np.full(c.size, 1.0 / c.size))
        hist_ax.axvline(c.mean(), color=GAP_COLOUR, linestyle="--", label=f"mean conf. {c.mean():.2f}")
        hist_ax.axvline(y.mean(), color=OUTPUT_COLOUR, linestyle="-", label=f"accuracy {y.mean():.2f}")
        hist_ax.set_xlim(0, 1)
        hist_ax.set_ylabel("fraction")
        hist_ax.legend(fontsize=MIN_FONT_PT, frameon=False, loc="upper left")
    return ece


def reliability_diagrams(panels: Mapping[str, tuple[Any, Any]], n_bins: int = 15,
                         binning: str = "width", suptitle: str | None = None):
    """One column per panel (title → (confidences, correct)): diagram above, histogram below."""
    plt = _pyplot()
    n = len(panels)
    with style.rc():
        fig, axes = plt.subplots(2, n, figsize=(3.6 * n, 5.4), squeeze=False,
                                 gridspec_kw={"height_ratios": [3, 1]})
        for j, (title, (c, y)) in enumerate(panels.items()):
            draw_reliability(axes[0, j], c, y, n_bins, title, binning, hist_ax=axes[1, j])
        if suptitle:
            fig.suptitle(suptitle)
        fig.tight_layout()
    return fig


def ece_bias_figure(rows: Sequence[Mapping[str, float]]):
    """ECE estimates on perfectly calibrated data against n, one line per estimator and M (a
    colour per M, a marker and line style per estimator)."""
    plt = _pyplot()
    bins = sorted({int(r["bins"]) for r in rows})
    with style.rc():
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for k, m in enumerate(bins):
            colour = SERIES_COLOURS[k % len(SERIES_COLOURS)]
            sel = [r for r in rows if r["bins"] == m]
            n = [r["n"] for r in sel]
            axes[0].plot(n, [r["ece_width"] for r in sel], "o-", color=colour, label=f"plug-in, M = {m}")
            axes[1].plot(n, [r["ece_mass"] for r in sel], "s--", color=colour, label=f"equal mass, M = {m}")
            axes[1].plot(n, [r["debiased"] for r in sel], "^:", color=colour, label=f"debiased RMS, M = {m}")
        for ax, title in zip(axes, ("equal-width bins (plug-in ECE)", "equal-mass bins and debiased")):
            ax.set_xscale("log")
            ax.set_xlabel("number of predictions n")
            ax.set_ylabel("estimate (true value 0)")
            ax.set_title(title)
            ax.axhline(0, color=REFERENCE_COLOUR, linewidth=0.8)
            ax.legend(fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def nll_convexity_figure(betas: np.ndarray, nll: np.ndarray, fitted_beta: float):
    """Mean NLL against β = 1/T (convex) and against T (not convex), with the fitted optimum."""
    plt = _pyplot()
    with style.rc():
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
        axes[0].plot(betas, nll, color=OUTPUT_COLOUR)
        axes[0].axvline(fitted_beta, color=GAP_COLOUR, linestyle="--", label=f"fitted β = {fitted_beta:.3f}")
        axes[0].set_xlabel("β = 1 / T")
        axes[0].set_title("NLL is convex in β")
        axes[1].plot(1 / betas, nll, color=OUTPUT_COLOUR)
        axes[1].axvline(1 / fitted_beta, color=GAP_COLOUR, linestyle="--",
                        label=f"fitted T = {1 / fitted_beta:.2f}")
        axes[1].set_xscale("log")
        axes[1].set_xlabel("T (log scale)")
        axes[1].set_title("…but not in T")
        for ax in axes:
            ax.set_ylabel("mean NLL (nats)")
            ax.legend(fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def temperature_sweep_figure(logits: np.ndarray, labels: np.ndarray, temperatures: Sequence[float],
                             n_bins: int = 15, fitted: float | None = None):
    """Reliability diagrams of softmax(logits / T) for several T (the static slider)."""
    from ..calibration import apply_temperature, top_label_pairs

    panels = {}
    for t in temperatures:
        tag = " (fitted)" if fitted is not None and np.isclose(t, fitted) else ""
        c, y = top_label_pairs(apply_temperature(logits, t, logits.ndim - 1), labels)
        panels[f"T = {t:.2f}{tag}"] = (c, y)
    with style.rc():
        return reliability_diagrams(panels, n_bins)


def heatmap_panels(images: Mapping[str, np.ndarray], markers: Mapping[str, Sequence[tuple]] | None = None,
                   cmap: str = "viridis"):
    """Heatmaps side by side; ``markers`` maps a panel to [(row, col, style, label), ...]."""
    plt = _pyplot()
    n = len(images)
    with style.rc():
        fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.2), squeeze=False)
        for ax, (title, img) in zip(axes[0], images.items()):
            ax.imshow(img, cmap=cmap, origin="upper")
            for r, c, fmt, label in (markers or {}).get(title, ()):
                ax.plot(c, r, fmt, markersize=10, markeredgewidth=2, label=label)
            if (markers or {}).get(title):
                ax.legend(fontsize=MIN_FONT_PT, loc="lower right")
            ax.set_title(title, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
        fig.tight_layout()
    return fig


def ece_by_size_panel(ax, ece_rows: Sequence[Mapping[str, Any]], head: str) -> None:
    """Held-out ECE (%) of ``head`` against the number of calibration demonstrations, both events;
    each point the mean over the disjoint calibration subsets of one size (of the task-mean ECE),
    its bar the range over those subsets."""
    sizes = sorted({r["n_demos"] for r in ece_rows})
    for event, fmt, colour in (("exact", "o-", OUTPUT_COLOUR), ("neighbourhood", "s--", GAP_COLOUR)):
        per_subset = [[np.mean([r["ece"] for r in ece_rows if r["n_demos"] == n and r["head"] == head
                                and r["event"] == event and r.get("subset", 0) == k])
                       for k in sorted({r.get("subset", 0) for r in ece_rows if r["n_demos"] == n})]
                      for n in sizes]
        ys = np.array([np.mean(v) for v in per_subset]) * 100
        spread = np.array([[np.mean(v) - min(v), max(v) - np.mean(v)] for v in per_subset]).T * 100
        ax.errorbar(sizes, ys, yerr=spread, fmt=fmt, capsize=3, color=colour, label=event)
    ax.set_xscale("log")
    ax.set_xlabel("calibration demonstrations")
    ax.set_ylabel("held-out ECE (%)")
    ax.legend(fontsize=MIN_FONT_PT)


def gain_by_size_panel(ax, gain_rows: Sequence[Mapping[str, Any]], ylabel: str) -> None:
    """The calibrated UA's validation gain over greedy (mean over tasks ± SE) against the number
    of calibration demonstrations its T was fitted on."""
    ua = [r for r in gain_rows if r["method"] != "greedy"]
    sizes = sorted({r["n_demos"] for r in ua})
    means = [np.mean([r["gain"] for r in ua if r["n_demos"] == n]) for n in sizes]
    ses = [np.sqrt(np.sum([r["gain_se"] ** 2 for r in ua if r["n_demos"] == n]))
           / max(1, len([r for r in ua if r["n_demos"] == n])) for n in sizes]
    ax.errorbar(sizes, means, yerr=ses, fmt="o-", capsize=3, color=OUTPUT_COLOUR)
    ax.axhline(0, color=REFERENCE_COLOUR, linewidth=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("calibration demonstrations")
    ax.set_ylabel(ylabel)
