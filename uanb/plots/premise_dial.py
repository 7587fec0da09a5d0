"""Figures of notebook 09: what continued training does to a head's temperature and NLL, and to
one scene's heatmap."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .calibration import _pyplot


def dial_curves_figure(rows: Mapping[str, Sequence[Mapping[str, Any]]],
                       parents: Mapping[str, Mapping[str, Any] | None] | None = None,
                       targets: Sequence[float] = (1.5, 3.0, 6.0)):
    """Per run, against continuation steps: the median fitted T (log scale, the level rule's
    targets dashed; the parent's T at step 0 where known), the held-out NLL at T = 1 and fitted,
    and the generalisation gap (held-out − training NLL at T = 1)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for run, rr in rows.items():
        steps = [r["step"] for r in rr]
        temps = [r["median_T"] for r in rr]
        parent = (parents or {}).get(run)
        if parent is not None:
            steps, temps = [0, *steps], [parent["median_T"], *temps]
        (line,) = axes[0].plot(steps, temps, marker="o", label=run)
        axes[1].plot([r["step"] for r in rr], [r["heldout_nll_T1"] for r in rr], marker="o", color=line.get_color(),
                     label=f"{run}, T = 1")
        axes[1].plot([r["step"] for r in rr], [r["heldout_nll_fitted"] for r in rr], marker="s", ls="--",
                     color=line.get_color(), label=f"{run}, fitted T")
        axes[2].plot([r["step"] for r in rr], [r["gap"] for r in rr], marker="o", color=line.get_color(), label=run)
    for t in targets:
        axes[0].axhline(t, color="0.6", ls=":", lw=1)
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].set_yscale("log")
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    axes[0].yaxis.set_major_locator(FixedLocator([0.5, 0.75, 1, 1.5, 2, 3, 4, 6, 8]))
    axes[0].yaxis.set_major_formatter(ScalarFormatter())
    axes[0].yaxis.set_minor_formatter(NullFormatter())
    axes[0].set_ylabel("median fitted T")
    axes[1].set_ylabel("held-out NLL (nats per step)")
    axes[2].set_ylabel("held-out − training NLL at T = 1")
    for ax in axes:
        ax.set_xlabel("continuation steps")
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=6)
    fig.tight_layout()
    return fig


def heatmaps_figure(maps: Mapping[str, np.ndarray], expert_rc: Sequence[int] | None = None):
    """The same scene's pick map (log10 probability, one colour scale) under each head of ``maps``."""
    plt = _pyplot()
    logs = {k: np.log10(np.maximum(np.asarray(v, dtype=np.float64), 1e-12)) for k, v in maps.items()}
    low = min(float(v.min()) for v in logs.values())
    fig, axes = plt.subplots(1, len(logs), figsize=(3.0 * len(logs), 4.6), squeeze=False)
    for ax, (label, image) in zip(axes[0], logs.items()):
        shown = ax.imshow(image, cmap="viridis", vmin=low, vmax=0.0)
        ax.set_title(f"{label}\nmax p = {10 ** image.max():.3f}", fontsize=9)
        if expert_rc is not None:
            ax.plot(expert_rc[1], expert_rc[0], marker="x", color="red", markersize=8, mew=2)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(shown, ax=list(axes[0]), fraction=0.03, label="log10 p")
    return fig
