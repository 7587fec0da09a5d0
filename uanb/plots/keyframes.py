"""Figures of the keyframe heads' notebooks (PerAct- and RVT-style): a head's outputs, the
calibration-set size, failed keyframes by cause, and claim 5 (entropy against gain).

Each draws in the kit's style (:mod:`uanb.plots.style`); the marks of a choice on a map are
those of :mod:`uanb.plots.cliport` (greedy white, UA sky blue) and the expert's bluish green."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .calibration import REFERENCE_COLOUR, SERIES_COLOURS, _pyplot
from .cliport import GREEDY_MARK, UA_MARK
from .style import MARK_COLOURS, MIN_FONT_PT, OKABE_ITO, method_colour, rc

#: the power of the colour scale of the translation maps (a voxel head's mass is very peaked)
MAP_GAMMA = 0.35
EXPERT_MARK = MARK_COLOURS["expert"]
#: the colour of each kind of :data:`uanb.studies.keyframe.analysis.FAILURE_KINDS` (in that order)
FAILURE_COLOURS = (OKABE_ITO["black"], OKABE_ITO["vermillion"], OKABE_ITO["reddish purple"], OKABE_ITO["orange"],
                   OKABE_ITO["yellow"], OKABE_ITO["sky blue"])


def _mark(ax, rc: Sequence[float], kind: str) -> None:
    style = {"greedy": ("x", GREEDY_MARK, "greedy"), "ua": ("o", UA_MARK, "UA"), "expert": ("+", EXPERT_MARK, "expert")}
    marker, colour, label = style[kind]
    ax.plot(rc[1], rc[0], marker, color=colour, markersize=10, markeredgewidth=2, fillstyle="none", label=label)


def translation_outputs_figure(probs: np.ndarray, marks: Mapping[str, Sequence[int]],
                               rotations: Mapping[str, Mapping[str, np.ndarray]], voxel_cm: float = 2.0):
    """A voxel head's translation distribution p̃ (V, V, V; axes x, y, z) seen from above (the
    maximum over z) and in the horizontal slice through the greedy voxel, with the ``marks``
    (``greedy``, ``ua``, ``expert``: voxel indices) drawn; and each rotation axis's distribution
    per label (for example T = 1 and fitted)."""
    plt = _pyplot()
    g = marks.get("greedy")
    panels = (("max over height", probs.max(axis=2)),
              (f"slice at height {g[2] * voxel_cm:.0f}–{(g[2] + 1) * voxel_cm:.0f} cm" if g is not None else "slice",
               probs[:, :, g[2]] if g is not None else probs.sum(axis=2)))
    with rc():
        fig, axes = plt.subplots(1, 2 + len(next(iter(rotations.values()), {})) if rotations else 2,
                                 figsize=(13, 3.6), squeeze=False)
        axes = axes[0]
        for ax, (title, img) in zip(axes[:2], panels):
            ax.imshow(np.power(img / max(img.max(), 1e-300), MAP_GAMMA), cmap="magma", origin="lower")
            for kind, idx in marks.items():
                _mark(ax, idx[:2], kind)
            ax.set_title(title, fontsize=9)
            ax.set_xlabel(f"y (voxels of {voxel_cm:g} cm)")
            ax.set_ylabel(f"x (voxels of {voxel_cm:g} cm)")
        axes[0].legend(fontsize=MIN_FONT_PT, loc="upper right")
        for ax, axis in zip(axes[2:], next(iter(rotations.values())) if rotations else ()):
            for k, (label, per_axis) in enumerate(rotations.items()):
                p = per_axis[axis]
                ax.plot(np.arange(len(p)) * 360.0 / len(p), p, color=SERIES_COLOURS[k % len(SERIES_COLOURS)],
                        label=label)
            ax.set_title(f"{axis} ({len(p)} bins of {360.0 / len(p):g}°)", fontsize=9)
            ax.set_xlabel("angle (°)")
            ax.legend(fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def size_study_figure(ece_rows: Sequence[Mapping[str, Any]], gain_rows: Sequence[Mapping[str, Any]],
                      head: str = "translation"):
    """Held-out ECE of ``head`` (both events; bars: the range over disjoint calibration subsets of
    one size) and the calibrated UA's validation gain against the number of calibration demos."""
    from .calibration import ece_by_size_panel, gain_by_size_panel

    plt = _pyplot()
    with rc():
        fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.2))
        ece_by_size_panel(axes[0], ece_rows, head)
        axes[0].set_title(f"{head} (mean over tasks)", fontsize=9)
        gain_by_size_panel(axes[1], gain_rows, "UA − greedy (validation success)")
        axes[1].set_title("gain of the calibrated primary arm", fontsize=9)
        fig.tight_layout()
    return fig


def failures_figure(table: Sequence[Mapping[str, Any]], kinds: Sequence[str], methods: Sequence[str]):
    """Failed episodes by the kind of their first wrong keyframe, per method, summed over tasks
    (stacked bars, a fraction of the method's episodes)."""
    plt = _pyplot()
    episodes = {m: sum(r["episodes"] for r in table if r["method"] == m) for m in methods}
    with rc():
        # the legend beside the bars (it would hide them at 8 pt); the method names slanted
        fig, ax = plt.subplots(figsize=(1.4 * len(methods) + 3.4, 3.5))
        bottoms = np.zeros(len(methods))
        for kind, colour in zip(kinds, FAILURE_COLOURS):
            frac = np.array([sum(r.get(kind, 0) for r in table if r["method"] == m) / max(1, episodes[m])
                             for m in methods])
            ax.bar(np.arange(len(methods)), frac, bottom=bottoms, color=colour, label=kind)
            bottoms += frac
        ax.set_xticks(np.arange(len(methods)), methods, fontsize=MIN_FONT_PT, rotation=20, ha="right",
                      rotation_mode="anchor")
        ax.set_ylabel("failed episodes / episodes")
        ax.legend(fontsize=MIN_FONT_PT, title="first wrong keyframe", title_fontsize=MIN_FONT_PT, loc="upper left",
                  bbox_to_anchor=(1.0, 1.0), frameon=False)
        fig.tight_layout()
    return fig


def entropy_gain_figure(rows: Sequence[Mapping[str, Any]], spearman: Mapping[str, Any] | None, method: str):
    """Claim 5: per task, the maximum translation entropy (nats) against the gain of ``method``
    over greedy, with Spearman's ρ and its bootstrap interval."""
    plt = _pyplot()
    x = [r["max_entropy"] for r in rows]
    y = [r["gain"] for r in rows]
    with rc():
        # larger than before so that the tasks' names, now at 8 pt, crowd each other less
        fig, ax = plt.subplots(figsize=(6.0, 4.2))
        ax.plot(x, y, "o", color=method_colour(method), label=method)
        for r in rows:
            ax.annotate(r["task"].replace("_", " "), (r["max_entropy"], r["gain"]), fontsize=MIN_FONT_PT,
                        xytext=(3, 3), textcoords="offset points")
        ax.axhline(0, color=REFERENCE_COLOUR, linewidth=0.8)
        ax.set_xlabel("maximum translation entropy (nats)")
        ax.set_ylabel(f"{method} − greedy (success)")
        if spearman:
            ax.set_title(f"Spearman ρ = {spearman['rho']:.2f} [{spearman['ci_low']:.2f}, {spearman['ci_high']:.2f}] "
                         f"({spearman['n']} tasks)", fontsize=9)
        fig.tight_layout()
    return fig


def heldout_reliability_figure(tables: Mapping[tuple[str, str, str], Mapping[str, np.ndarray]],
                               tasks: Sequence[str], head: str = "translation", n_bins: int = 15):
    """Per task (one row) the reliability diagrams of ``head`` on held-out demonstrations
    (``tables``: :meth:`uanb.studies.pipeline.Study.heldout_tables`), one column per event
    (exact cell, neighbourhood) and temperature (T = 1, fitted), each with its ECE (15 equal-width
    bins)."""
    from .calibration import draw_reliability

    plt = _pyplot()
    columns = [(event, label) for event in ("exact", "neighbourhood") for label in ("T=1", "fitted")]
    with rc():
        fig, axes = plt.subplots(len(tasks), len(columns), figsize=(2.8 * len(columns), 2.6 * len(tasks)),
                                 squeeze=False)
        for i, task in enumerate(tasks):
            for j, (event, label) in enumerate(columns):
                t = tables[(task, head, label)]
                # the task's name on a line of its own: at 8 pt it does not fit beside the event
                draw_reliability(axes[i, j], t[f"{event}_confidence"], t[f"{event}_correct"], n_bins,
                                 f"{task[:26]}\n{event} · {label}" if j == 0 else f"\n{event} · {label}")
                axes[i, j].title.set_fontsize(MIN_FONT_PT)
                if (i, j) != (0, 0) and axes[i, j].get_legend() is not None:
                    axes[i, j].get_legend().remove()
                if i < len(tasks) - 1:
                    axes[i, j].set_xlabel("")
                if j:
                    axes[i, j].set_ylabel("")
        fig.suptitle(f"{head} head on held-out demonstrations, per task", fontsize=10)
        fig.tight_layout()
    return fig
