"""Figures of the CLIPort-style study (each returns a matplotlib Figure; nothing is saved here).

Each draws in the kit's style (:mod:`uanb.plots.style`): a method's colour is
:func:`~uanb.plots.style.method_colour`, everything else comes from the Okabe–Ito palette
(:data:`uanb.plots.calibration.OUTPUT_COLOUR` and its neighbours), no text is below
:data:`~uanb.plots.style.MIN_FONT_PT`. On a heatmap a choice is marked to be seen against the
colour map: greedy a white ×, UA a sky-blue + (as in :mod:`uanb.plots.paper_figures`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .calibration import GAP_COLOUR, NEUTRAL_ALPHA, OUTPUT_COLOUR, REFERENCE_COLOUR, _pyplot
from .style import MARK_COLOURS, MIN_FONT_PT, OKABE_ITO, method_colour, rc

#: marks of a choice on a heatmap (seen against ``inferno``/``magma``; not the arms' colours)
GREEDY_MARK = MARK_COLOURS["greedy"]
UA_MARK = MARK_COLOURS["ua"]
#: the colour of each failure type of :data:`uanb.studies.cliport.analysis.FAILURES`
FAILURE_COLOURS = {"missed": OKABE_ITO["vermillion"], "wrong object": OKABE_ITO["reddish purple"],
                   "distractor": OKABE_ITO["orange"], "tilted": OKABE_ITO["yellow"],
                   "misplaced": OKABE_ITO["sky blue"]}


def _short(task: str) -> str:
    return task.replace("-seen-colors", "").replace("-seq", "")


def training_curve_figure(curve: Sequence[Mapping[str, float]], best_step: int | None = None,
                          terms: Sequence[str] = ("pick", "place")):
    """Training (mean over the interval, augmented) and validation loss of each loss term
    against optimiser steps (``terms``: the CLIPort-style head's two, or a keyframe head's four)."""
    plt = _pyplot()
    steps = [p["step"] for p in curve]
    with rc():
        fig, axes = plt.subplots(1, len(terms), figsize=(4.5 * len(terms), 3.2), squeeze=False)
        for ax, head in zip(axes[0], terms):
            ax.plot(steps, [p[f"train_{head}"] for p in curve], "o-", color=OUTPUT_COLOUR, label="train (augmented)")
            ax.plot(steps, [p[f"val_{head}"] for p in curve], "s-", color=GAP_COLOUR, label="validation")
            if best_step:
                ax.axvline(best_step, color=REFERENCE_COLOUR, linestyle=":", label=f"chosen (step {best_step})")
            ax.set_xlabel("optimiser step")
            ax.set_ylabel("cross-entropy (nats)")
            ax.set_title(f"{head} head")
            ax.legend(fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def tau_sweep_figure(rows: Sequence[Mapping[str, Any]], chosen: Mapping[str, float], tasks: Sequence[str]):
    """Validation reward against τ (pixels), one panel per task plus their mean, per variant."""
    plt = _pyplot()
    panels = list(tasks) + ["mean over tasks"]
    greedy = {r["task"]: r["reward"] for r in rows if r["method"] == "greedy"}
    with rc():
        fig, axes = plt.subplots(1, len(panels), figsize=(2.9 * len(panels), 3.0), squeeze=False, sharey=True)
        for v in chosen:
            taus = sorted({float(r["method"].split("@")[1]) for r in rows if r["method"].startswith(v + "@")})
            per = {t: {r["task"]: r["reward"] for r in rows if r["method"] == f"{v}@{t:g}"} for t in taus}
            for ax, task in zip(axes[0], panels):
                ys = [np.mean([per[t][k] for k in tasks]) if task == panels[-1] else per[t].get(task, np.nan)
                      for t in taus]
                ax.plot(taus, ys, "o-", color=method_colour(v), label=v)
        for ax, task in zip(axes[0], panels):
            g = np.mean([greedy[k] for k in tasks]) if task == panels[-1] else greedy.get(task, np.nan)
            ax.axhline(g, color=method_colour("greedy"), linestyle="--", label="greedy")
            ax.set_title(_short(task), fontsize=MIN_FONT_PT)
            ax.set_xlabel("τ (px, L∞ half-width)")
        axes[0, 0].set_ylabel("mean validation reward")
        axes[0, -1].legend(fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def results_figure(rows: Sequence[Mapping[str, Any]], tasks: Sequence[str], methods: Sequence[str],
                   value: str = "reward"):
    """Mean test ``value`` ± SE per task and method (grouped bars): ``reward`` with its sample
    SE, or ``success`` with its binomial SE √(p̂(1 − p̂)/n)."""
    if value not in ("reward", "success"):
        raise ValueError(f"value must be 'reward' or 'success', got {value!r}")
    plt = _pyplot()
    by = {(r["task"], r["method"]): r for r in rows}
    width = 0.8 / len(methods)
    x = np.arange(len(tasks))
    with rc():
        # a legend row above the axes holds three methods at 8 pt (they are 15–20 characters long)
        fig, ax = plt.subplots(figsize=(max(2.1 * len(tasks) + 2, 1.9 * min(len(methods), 3) + 1), 3.8))
        for j, m in enumerate(methods):
            ys = [by[(t, m)][value] if (t, m) in by else np.nan for t in tasks]
            es = [by[(t, m)][f"{value}_se"] if (t, m) in by else 0 for t in tasks]
            ax.bar(x + (j - (len(methods) - 1) / 2) * width, ys, width, yerr=es, capsize=2,
                   color=method_colour(m), label=m)
        ax.set_xticks(x, [_short(t) for t in tasks], fontsize=MIN_FONT_PT, rotation=15)
        ax.set_ylabel(f"mean test {value}")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=MIN_FONT_PT, ncol=min(len(methods), 3), loc="lower center", bbox_to_anchor=(0.5, 1.0),
                  frameon=False)
        fig.tight_layout()
    return fig


def offsets_figure(offsets: Mapping[tuple[str, str], np.ndarray], tasks: Sequence[str],
                   methods: Sequence[str] = ("greedy", "ua_pick_cal"), max_mm: float = 40.0):
    """Histogram of pick offsets (mm) from the nearest current-goal object's centre, per task."""
    plt = _pyplot()
    bins = np.linspace(0, max_mm, 21)
    with rc():
        # each panel's legend (method and median, 8 pt) sits below its axes, off the histograms
        fig, axes = plt.subplots(1, len(tasks), figsize=(3.3 * len(tasks), 3.8), squeeze=False)
        for ax, task in zip(axes[0], tasks):
            for m in methods:
                d = 1000 * offsets.get((task, m), np.array([]))
                if d.size:
                    ax.hist(np.clip(d, 0, max_mm), bins=bins, histtype="step", linewidth=1.6,
                            color=method_colour(m), label=f"{m} (median {np.median(d):.1f} mm)",
                            weights=np.full(d.size, 1.0 / d.size))
            ax.set_title(_short(task), fontsize=MIN_FONT_PT)
            ax.set_xlabel(f"pick offset (mm; last bin ≥ {max_mm:g})")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=MIN_FONT_PT, frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.2))
        axes[0, 0].set_ylabel("fraction of picks")
        fig.tight_layout()
    return fig


def failures_figure(counts: Sequence[Mapping[str, Any]], tasks: Sequence[str],
                    methods: Sequence[str] = ("greedy", "ua_pick_cal")):
    """Failure types per step (fraction of steps) for each task and method, stacked bars."""
    from ..studies.cliport.analysis import FAILURES

    plt = _pyplot()
    by = {(c["task"], c["method"]): c for c in counts}
    x = np.arange(len(tasks) * len(methods))
    fractions = np.array([[by[(t, m)][f] / max(1, by[(t, m)]["steps"]) if (t, m) in by else 0.0
                           for t in tasks for m in methods] for f in FAILURES])
    with rc():
        # two-line tick labels (task, method) at 8 pt need about 1.1 inch a bar
        fig, ax = plt.subplots(figsize=(1.1 * len(x) + 2.2, 3.6))
        bottoms = np.zeros(len(x))
        for f, frac in zip(FAILURES, fractions):
            ax.bar(x, frac, bottom=bottoms, color=FAILURE_COLOURS.get(f, REFERENCE_COLOUR), label=f)
            bottoms += frac
        labels = [f"{_short(t)}\n{m}" for t in tasks for m in methods]
        ax.set_xticks(x, labels, fontsize=MIN_FONT_PT, rotation=20, ha="right", rotation_mode="anchor")
        ax.set_ylabel("failed steps / steps")
        ax.legend(fontsize=MIN_FONT_PT, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
        fig.tight_layout()
    return fig


#: the power of the colour scale of the heatmaps in :func:`step_figure`
MAP_GAMMA = 0.35


def step_figure(case: Mapping[str, Any], title: str = ""):
    """The paper's qualitative panel: observation; pick heatmap with the greedy and UA choices;
    place heatmap (best rotation) around the executed pick; the scene after the step."""
    from matplotlib.colors import PowerNorm

    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(1, 4, figsize=(9.6, 4.4))
        axes[0].imshow(case["color"])
        axes[0].set_title("observation", fontsize=9)
        # a power scale (γ = MAP_GAMMA): on a linear one the broad, low mass of a map is black
        im = axes[1].imshow(case["pick_probs"], cmap="inferno", norm=PowerNorm(MAP_GAMMA))
        fig.colorbar(im, ax=axes[1], fraction=0.05, pad=0.02).ax.tick_params(labelsize=MIN_FONT_PT)
        for (r, c), marker, label in ((case["greedy_pick"], "x", "greedy"), (case["ua_pick"], "+", "UA")):
            axes[1].plot(c, r, marker, color=UA_MARK if label == "UA" else GREEDY_MARK, markersize=12,
                         markeredgewidth=2, label=label)
        axes[1].legend(fontsize=MIN_FONT_PT, loc="lower right")
        axes[1].set_title(f"pick probability\n(calibrated, γ = {MAP_GAMMA:g})", fontsize=9)
        im = axes[2].imshow(case["place_probs"], cmap="inferno", norm=PowerNorm(MAP_GAMMA))
        fig.colorbar(im, ax=axes[2], fraction=0.05, pad=0.02).ax.tick_params(labelsize=MIN_FONT_PT)
        r, c = case["place"]
        axes[2].plot(c, r, "+", color=UA_MARK, markersize=12, markeredgewidth=2)
        axes[2].set_title(f"place probability\n(rotation {case['rotation_deg']:.0f}°, γ = {MAP_GAMMA:g})", fontsize=9)
        axes[3].imshow(case["color_after"])
        axes[3].set_title(f"after: reward {case['reward']:+.2f},\n{case['outcome']}", fontsize=9)
        for ax in axes:
            ax.set_xticks([])
            ax.set_yticks([])
        if title:
            fig.suptitle(title, fontsize=9)
        fig.tight_layout()
    return fig


def size_study_figure(ece_rows: Sequence[Mapping[str, Any]], gain_rows: Sequence[Mapping[str, Any]]):
    """ECE (held-out, both events; bars: the range over disjoint calibration subsets of one size)
    and the UA gain against the number of calibration demos."""
    from .calibration import ece_by_size_panel, gain_by_size_panel

    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
        for ax, head in zip(axes[:2], ("pick", "place")):
            ece_by_size_panel(ax, ece_rows, head)
            ax.set_title(f"{head} head (mean over tasks)")
        gain_by_size_panel(axes[2], gain_rows, "UA − greedy (validation reward)")
        axes[2].set_title("gain of calibrated UA (pick)")
        fig.tight_layout()
    return fig


def offset_success_figure(rows: Sequence[Mapping[str, Any]], expert: Sequence[Mapping[str, Any]] = (),
                          methods: Sequence[str] = ("greedy", "ua_pick_cal")):
    """Step success against the pick's offset from the goal object's centre (mm): the learned
    head's steps per method (points ± SE, :func:`uanb.studies.cliport.analysis.offset_success`)
    beside the expert's compensated and uncompensated curves (notebook 03's ``03_offset_curve``)."""
    plt = _pyplot()
    styles = {"compensated": "-", "uncompensated": ":"}
    with rc():
        # the legend (up to seven entries at 8 pt) sits beside the axes, not over the curves
        fig, ax = plt.subplots(figsize=(7.4, 3.4))
        for m in methods:
            r = [x for x in rows if x["method"] == m and x["steps"] > 0]
            if r:
                mid = [(x["low_mm"] + min(x["high_mm"], x["low_mm"] + 10)) / 2 for x in r]
                ax.errorbar(mid, [x["success"] for x in r], yerr=[x["success_se"] for x in r], marker="o", ms=3,
                            capsize=2, color=method_colour(m), label=f"learned head, {m}")
        # the expert is no method: black, the block opaque and the kit shapes faint
        for (obj, place), grp in _groups(expert).items():
            ax.plot([float(x["offset_mm"]) for x in grp], [float(x["success"]) for x in grp],
                    styles.get(place, "--"), color=REFERENCE_COLOUR, alpha=1.0 if obj == "block" else 2 * NEUTRAL_ALPHA,
                    linewidth=1.2, label=f"expert, {obj}, {place}")
        ax.set_xlabel("pick offset from the goal object's centre (mm)")
        ax.set_ylabel("steps that earned reward")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=MIN_FONT_PT, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
        fig.tight_layout()
    return fig


def _groups(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    out: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["object"], r["place"]), []).append(r)
    return out


def landings_figure(rows: Sequence[Mapping[str, Any]], variant: str = "ua_pick_cal"):
    """Where picks land (:func:`uanb.studies.cliport.analysis.pick_landings` rows, one panel
    per τ): what lies under each selector's pick, and the share of its τ-box on a goal object.
    ``variant`` is the UA arm the rows' ``ua`` selector ran (pick_landings' own default): its colour."""
    from ..studies.cliport.analysis import LANDINGS

    plt = _pyplot()
    taus = sorted({r["tau_px"] for r in rows})
    colours = {"greedy": method_colour("greedy"), "ua": method_colour(variant)}
    with rc():
        fig, axes = plt.subplots(2, len(taus), figsize=(3.4 * len(taus), 5.6), squeeze=False)
        for j, tau in enumerate(taus):
            sub = [r for r in rows if r["tau_px"] == tau]
            for k, sel in enumerate(("greedy", "ua")):
                picks = [r for r in sub if r["selector"] == sel]
                label = "greedy" if sel == "greedy" else f"UA ({variant})"
                frac = [sum(r["on"] == what for r in picks) / max(1, len(picks)) for what in LANDINGS]
                axes[0, j].bar(np.arange(len(LANDINGS)) + 0.4 * k - 0.2, frac, width=0.4,
                               color=colours[sel], label=label)
                axes[1, j].hist([r["box_goal_pixels"] for r in picks], bins=np.linspace(0, 1, 11),
                                histtype="step", linewidth=1.5, color=colours[sel], label=label)
            axes[0, j].set_xticks(np.arange(len(LANDINGS)), LANDINGS, rotation=40, fontsize=MIN_FONT_PT, ha="right",
                                  rotation_mode="anchor")
            axes[0, j].set_title(f"τ = {tau:g} px ({len(sub) // 2} states)", fontsize=MIN_FONT_PT)
            # two lines: at 8 pt one is wider than a panel
            axes[1, j].set_xlabel(f"share of the {2 * int(tau) + 1}-px box\non the goal object", fontsize=MIN_FONT_PT)
        axes[0, 0].set_ylabel("fraction of picks")
        axes[1, 0].set_ylabel("picks")
        # one legend above the panels: at 8 pt one inside would hide the bars
        fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", ncol=2, fontsize=MIN_FONT_PT,
                   frameon=False)
        fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig
