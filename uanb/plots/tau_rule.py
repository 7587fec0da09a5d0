"""The τ rule's figure: per comparison and arm, the offline hit rate per τ (calibration
demonstrations, no episode; dotted: held-out demonstrations where computed) beside the
validation score per τ of the committed sweep."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import style


def tau_rule_figure(paths: Sequence[Path]):
    """One panel per (comparison, arm): hit rate (left axis) and validation score (right axis)
    against τ, the rule's τ and the swept τ marked."""
    import matplotlib.pyplot as plt

    panels = []
    for path in paths:
        body = json.loads(Path(path).read_text())
        name = f"{body['study']} {body['family']}" if "study" in body else f"{body['run']} L{body['level']}"
        for arm, a in body["arms"].items():
            panels.append((f"{name}, {arm}", body["tau_unit"], a))
    with style.rc():
        cols = min(4, max(1, len(panels)))
        rows = -(-max(1, len(panels)) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
        for ax in axes.ravel()[len(panels):]:
            ax.axis("off")
        for ax, (title, unit, a) in zip(axes.ravel(), panels):
            taus = a["rule"]["taus"]
            ax.plot(taus, a["rule"]["study_hit_rates"], "o-", color="C0", label="hit rate, calibration")
            if a.get("heldout_hit_rates"):  # held-out demonstrations, the mean over tasks
                held = np.mean(list(a["heldout_hit_rates"].values()), axis=0)
                ax.plot(taus, held, "o:", color="C0", alpha=0.6, label="hit rate, held out")
                ax.legend(fontsize=6, loc="lower left")
            ax.set_xlabel(f"τ ({unit})")
            ax.set_ylabel("hit rate (calibration steps)", color="C0")
            twin = ax.twinx()
            twin.plot(taus, [a["validation_score"][f"{t:g}"] for t in taus], "s--", color="C1",
                      label="validation score")
            twin.set_ylabel("validation score (episodes)", color="C1")
            ax.axvline(a["rule"]["chosen"], color="C0", lw=1, alpha=0.6)
            ax.axvline(a["swept_tau"], color="C1", lw=1, ls=":", alpha=0.8)
            ax.set_title(title, fontsize=8)
        fig.tight_layout()
    return fig
