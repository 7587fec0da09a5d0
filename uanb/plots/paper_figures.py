"""The paper's figures, drawn for the kit's heads in the paper's layout (notebook 08).

Each function returns a matplotlib Figure in the kit's style (:mod:`uanb.plots.style`); nothing
is saved here. Probability maps use a power scale (γ = :data:`MAP_GAMMA`): on a linear one the
broad, low mass of a map is black.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .calibration import _pyplot, draw_reliability
from .style import COLUMN_IN, FULL_WIDTH_IN, GREY, MARK_COLOURS, OKABE_ITO, method_colour, rc

MAP_GAMMA = 0.4
LABELS = {"greedy": "greedy", "sparse_T1": "UA, T = 1", "sparse_cal": "UA, calibrated",
          "gaussian_T1": "UA, T = 1", "gaussian_cal": "UA, calibrated", "ua_pick_T1": "UA, T = 1",
          "ua_pick_cal": "UA, calibrated"}


def _short(task: str) -> str:
    return task.replace("_", " ").replace("-seq-seen-colors", "").replace("-seen-colors", "")


def per_task_success(records: Sequence[Mapping[str, Any]], tasks: Sequence[str], methods: Sequence[str],
                     model: str):
    """The paper's per-task success bars (figures 3 and 4): per task and method the test success
    rate p̂ with its binomial SE √(p̂(1 − p̂)/n)."""
    plt = _pyplot()
    with rc():
        fig, ax = plt.subplots(figsize=(FULL_WIDTH_IN, 2.6))
        width = 0.8 / len(methods)
        x = np.arange(len(tasks))
        for j, m in enumerate(methods):
            ys, es = [], []
            for t in tasks:
                v = np.array([float(r["success"]) for r in records if r["task"] == t and r["method"] == m])
                p = v.mean() if v.size else np.nan
                ys.append(p)
                es.append(np.sqrt(p * (1 - p) / v.size) if v.size else 0.0)
            ax.bar(x + (j - (len(methods) - 1) / 2) * width, ys, width, yerr=es, capsize=1.5,
                   color=method_colour(m), label=LABELS.get(m, m), edgecolor="black", linewidth=0.3)
        ax.set_xticks(x, [_short(t) for t in tasks], rotation=30, ha="right")
        ax.set_ylabel("test success rate")
        ax.set_ylim(0, 1.05)
        ax.set_title(f"{model}-style head: success per task (± binomial SE)")
        ax.legend(ncol=len(methods), loc="upper right", frameon=False)
        fig.tight_layout()
    return fig


def max_entropy_per_task(records: Sequence[Mapping[str, Any]], tasks: Sequence[str], method: str = "greedy",
                         head: str = "translation"):
    """The paper's maximum translation entropy per task (figure 5): per task the distribution over
    test episodes of each episode's largest ``head`` entropy (nats) under ``method``."""
    per_task = []
    for t in tasks:
        values = []
        for r in records:
            if r["task"] == t and r["method"] == method:
                hs = [h["entropy"] for s in r["step_records"] for h in s.get("heads", []) if h["head"] == head]
                if hs:
                    values.append(max(hs))
        per_task.append(values)
    plt = _pyplot()
    with rc():
        fig, ax = plt.subplots(figsize=(FULL_WIDTH_IN, 2.6))
        ax.boxplot(per_task, tick_labels=[_short(t) for t in tasks], showfliers=True,
                   flierprops={"markersize": 2}, medianprops={"color": OKABE_ITO["vermillion"]})
        ax.set_ylabel("max entropy (nats)")
        ax.tick_params(axis="x", rotation=30)
        for label in ax.get_xticklabels():
            label.set_horizontalalignment("right")
        ax.set_title(f"largest {head} entropy of each test episode ({method}, T = 1)")
        fig.tight_layout()
    return fig


def reliability_pair(pairs: Mapping[str, Mapping[str, tuple[Any, Any]]], temperatures: Mapping[str, float],
                     n_bins: int = 15):
    """The paper's reliability diagrams (figure 6): for each task of ``pairs`` ({task: {"T=1":
    (confidence, correct), "fitted": (…)}}), before and after temperature scaling, with ECE (%)."""
    plt = _pyplot()
    tasks = list(pairs)
    with rc():
        fig, axes = plt.subplots(1, 2 * len(tasks), figsize=(FULL_WIDTH_IN, 2.3), squeeze=False)
        for i, t in enumerate(tasks):
            for j, label in enumerate(("T=1", "fitted")):
                ax = axes[0, 2 * i + j]
                c, k = pairs[t][label]
                title = f"{_short(t)}\n" + ("T = 1" if label == "T=1" else f"T = {temperatures[t]:.2f} (fitted)")
                draw_reliability(ax, c, k, n_bins, title)
                ax.legend().set_visible(False)
                for text in ax.texts:
                    text.set_fontsize(8)
        fig.tight_layout()
    return fig


def _box_scores(p: np.ndarray, tau_px: float) -> np.ndarray:
    """S(a) = Σ of p over the closed L∞ box of half-width τ pixels around every pixel (zero outside)."""
    from scipy.ndimage import uniform_filter

    side = 2 * int(round(tau_px)) + 1
    return uniform_filter(np.asarray(p, dtype=np.float64), size=side, mode="constant") * side * side


def _map(ax, fig, image: np.ndarray, title: str) -> None:
    from matplotlib.colors import PowerNorm

    im = ax.imshow(image, cmap="inferno", norm=PowerNorm(MAP_GAMMA))
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02).ax.tick_params(labelsize=8)
    ax.set_title(title)


def _marks(ax, case: Mapping[str, Any], which: Sequence[str]) -> None:
    styles = {"greedy": ("x", MARK_COLOURS["greedy"], "greedy (argmax)"),
              "ua": ("+", MARK_COLOURS["ua"], "UA choice")}
    for name in which:
        (r, c), (marker, colour, label) = case[f"{name}_pick"], styles[name]
        ax.plot(c, r, marker, color=colour, markersize=10, markeredgewidth=2, label=label)


def _legend_below(ax) -> None:
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=2, fontsize=8, frameon=False,
              handletextpad=0.3, columnspacing=0.8)


def _wrapped(text: str, width: int = 28) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


def _clean(axes) -> None:
    for ax in np.ravel(axes):
        ax.set_xticks([])
        ax.set_yticks([])


def overview(case: Mapping[str, Any], tau_px: float):
    """The paper's overview (figure 1) on one real scene of the kit: the observation, the head's
    pick heatmap with its argmax (greedy), and the calibrated UA map S(a) — the calibrated
    probability within the τ-box around each pixel — with the UA choice."""
    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(1, 3, figsize=(FULL_WIDTH_IN, 2.6))
        axes[0].imshow(case["color"])
        axes[0].set_title(_wrapped(f"observation: “{case['instruction']}”"), fontsize=8)
        _map(axes[1], fig, case["pick_probs"], "calibrated pick p(a)")
        _marks(axes[1], case, ("greedy",))
        _map(axes[2], fig, _box_scores(case["pick_probs"], tau_px), f"UA map S(a), τ = {tau_px:g} px")
        _marks(axes[2], case, ("greedy", "ua"))
        _legend_below(axes[2])
        _clean(axes)
        fig.tight_layout()
    return fig


def qualitative(cases: Sequence[Mapping[str, Any]]):
    """The paper's CLIPort examples (figure 2): a column per instruction, rows observation, pick
    heatmap (greedy and UA picks), place heatmap (best rotation) around the executed UA pick, and
    the observation after executing it."""
    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(4, len(cases), figsize=(FULL_WIDTH_IN, 8.0), squeeze=False)
        for j, case in enumerate(cases):
            axes[0, j].imshow(case["color"])
            axes[0, j].set_title(_wrapped(f"“{case['instruction']}”"), fontsize=8)
            _map(axes[1, j], fig, case["pick_probs"], "pick (calibrated)")
            _marks(axes[1, j], case, ("greedy", "ua"))
            _map(axes[2, j], fig, case["place_probs"], f"place ({case['rotation_deg']:.0f}°)")
            r, c = case["place"]
            axes[2, j].plot(c, r, "+", color=OKABE_ITO["sky blue"], markersize=10, markeredgewidth=2)
            axes[3, j].imshow(case["color_after"])
            axes[3, j].set_title(f"after: reward {case['reward']:+.2f}")
        _legend_below(axes[1, 0])
        for i, label in enumerate(("observation", "pick heatmap", "place heatmap", "after the step")):
            axes[i, 0].set_ylabel(label)
        _clean(axes)
        fig.tight_layout()
    return fig


def distractor_example(case: Mapping[str, Any], tau_px: float):
    """The paper's distractor example (figure 7): a greedy pick on a small distractor's spike
    against the UA choice on the calibrated map, and the scene each leads to."""
    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(1, 4, figsize=(FULL_WIDTH_IN, 2.2))
        axes[0].imshow(case["color"])
        axes[0].set_title("observation")
        _map(axes[1], fig, case["pick_probs"], "calibrated pick p(a)")
        _marks(axes[1], case, ("greedy", "ua"))
        _legend_below(axes[1])
        axes[2].imshow(case["greedy_after"])
        axes[2].set_title(f"greedy: {case['greedy_outcome']}")
        axes[3].imshow(case["ua_after"])
        axes[3].set_title(f"UA: {case['ua_outcome']}")
        _clean(axes)
        fig.tight_layout()
    return fig


__all__ = ["COLUMN_IN", "GREY", "MAP_GAMMA", "distractor_example", "max_entropy_per_task", "overview",
           "per_task_success", "qualitative", "reliability_pair"]
