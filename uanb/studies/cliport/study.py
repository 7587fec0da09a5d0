"""The CLIPort-style head's study: its configuration of the family-agnostic pipeline.

The stages (calibration, τ sweep, calibration-set size, test) are :mod:`uanb.studies.pipeline`;
this module says what is CLIPort's:

* heads ``pick`` (320 × 160 pixels) and ``place`` (36 rotations × 320 × 160, computed around the
  *expert's* pick pixel for calibration), spooled as float32 and float16;
* one temperature per head and task; τ is the half-width of a closed L∞ box in **pixels**
  (|Δrow|, |Δcol| ≤ τ): τ = 5 is the authors' 11 × 11 window (±1.6 cm); their sweep of 5, 11,
  15, 21 px windows is τ ∈ {2, 5, 7, 10}. On the place head the box is per rotation (the 10°
  rotation spacing exceeds every τ). The sweep's grid, τ ∈ {1, 2, 3, 5, 7, 10}, brackets both
  the authors' 5 px and the kit's earlier choice of 2 px;
* six methods: greedy; four swept UA variants (pick only or both heads, T = 1 or calibrated);
  and the authors' own window as a fixed arm (τ = 5 px, calibrated, pick only; never swept);
* the paper's tasks: four main tasks, on which every choice is made, and two with distractors.

The family's analyses (failure types, pick offsets, qualitative steps, distractor cases) are
:mod:`uanb.studies.cliport.analysis`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..committed import CommittedStudy
from ..pipeline import (
    ECE_BINS,
    HeadData,
    Study,
    calibration_rows,
    completed_seeds,
    fit,
    heldout_nll,
    save_json,
)
from .analysis import pick_landings
from .family import (
    AUTHORS_TAU_PX,
    CLIPORT,
    DISTRACTOR_BASE,
    DISTRACTOR_TASKS,
    HEADS,
    MAIN_TASKS,
    PREREGISTRATION,
    RECORDS_PREFIX,
    SWEPT_VARIANTS,
    TAUS_PX,
    VARIANTS,
    _default_weights,
    default_run_dir,
    final_methods,
    policy_factory,
    tau_metres,
    ua_method,
)

__all__ = [
    "AUTHORS_TAU_PX", "CLIPORT", "CLIPortStudy", "CommittedCLIPortStudy", "DISTRACTOR_BASE", "DISTRACTOR_TASKS",
    "ECE_BINS", "HEADS", "HeadData", "MAIN_TASKS", "PREREGISTRATION", "RECORDS_PREFIX", "SWEPT_VARIANTS", "TAUS_PX",
    "VARIANTS", "calibration_rows", "committed_extras", "completed_seeds", "default_run_dir", "final_methods",
    "fit", "heldout_nll", "policy_factory", "reporting_prefixes", "save_json", "study_for", "tau_metres",
    "ua_method",
]


class CLIPortStudy(Study):
    """The CLIPort-style head's study in one run directory (see :class:`uanb.studies.pipeline.Study`)."""

    def __init__(self, run_dir: str | os.PathLike[str] | None = None, weights: str | None = None,
                 workers: int | None = None, bf16: bool | None = None, progress: bool = True) -> None:
        super().__init__(CLIPORT, run_dir, weights or _default_weights(), workers, bf16, progress)

    def landings(self, task: str, n_seeds: int, temperatures: dict[str, float], taus_px: Sequence[float],
                 variant: str = "ua_pick_cal") -> list[dict[str, Any]]:
        """:func:`uanb.studies.cliport.analysis.pick_landings` at each τ on the first ``n_seeds``
        sweep seeds of ``task`` (cached in the run directory)."""
        import json

        from ...sim import splits

        cache = self.run_dir / (f"landings-{self.policy.checkpoint_hash[:16]}-{task}-{n_seeds}-{variant}-"
                                f"{'-'.join(f'{t:g}' for t in taus_px)}.json")
        if cache.is_file():
            return json.loads(cache.read_text())
        rows = []
        for tau in taus_px:
            rows += pick_landings(self.policy, task, splits.validation_seeds("sweep", n_seeds), temperatures,
                                  tau, variant)
        save_json(cache, rows)
        return json.loads(cache.read_text())


class CommittedCLIPortStudy(CommittedStudy):
    """The CLIPort-style study read from its committed files, with the family's extra tables
    (the expert's validation reward, where the picks land) as the live run stored them."""

    def landings(self, task: str, n_seeds: int, temperatures: dict[str, float], taus_px: Sequence[float],
                 variant: str = "ua_pick_cal") -> list[dict[str, Any]]:
        return self._extra("landings", task=task, n_seeds=n_seeds, taus_px=[float(t) for t in taus_px],
                           variant=variant)


def committed_extras(study: CLIPortStudy, tasks: Sequence[str], n_seeds: int, temperatures: dict[str, dict[str, float]],
                     landing_task: str, landing_taus: Sequence[float], variant: str = "ua_pick_cal") -> dict[str, Any]:
    """The extra tables :class:`CommittedCLIPortStudy` serves, computed by the live ``study``."""
    taus = [float(t) for t in landing_taus]
    return {"expert_rows": {"arguments": {"n_seeds": n_seeds}, "rows": study.expert_rows(tasks, n_seeds)},
            "landings": {"arguments": {"task": landing_task, "n_seeds": n_seeds, "taus_px": taus, "variant": variant},
                         "rows": study.landings(landing_task, n_seeds, temperatures[landing_task], taus, variant)}}




def reporting_prefixes(path: str | os.PathLike[str] | None = None) -> tuple[int, ...]:
    """The pre-registered prefixes (test seeds per task) at which results may be reported;
    empty when nothing is pre-registered yet."""
    from ..preregistration import read_registered

    path = Path(path or PREREGISTRATION)
    if not path.is_file():
        return ()
    return tuple(int(n) for n in read_registered(path)["analysis"].get("reporting_prefixes", ()))


def study_for(source: str, run_dir: str | os.PathLike[str] | None, records_dir: str | os.PathLike[str],
              weights: str | None = None, workers: int | None = None, precision: str = "trained") -> Study:
    """The study a notebook reads: ``live`` runs it in ``run_dir`` with the head in ``precision``
    (:data:`uanb.heads.pretrained.PRECISIONS`); ``committed`` reads the committed files in
    ``records_dir`` (:class:`uanb.studies.committed.CommittedStudy`; what it computes live, the
    step-by-step cases, runs the head in ``precision`` too, and ``"trained"`` is how the records
    were made), reporting only at the pre-registered prefixes."""
    from ...heads.pretrained import bf16_for
    from ...modes import SOURCES
    bf16 = bf16_for(precision)
    if source == "live":
        return CLIPortStudy(run_dir, weights=weights, workers=workers, bf16=bf16)
    if source == "committed":
        return CommittedCLIPortStudy(CLIPORT, records_dir, RECORDS_PREFIX, prefixes=reporting_prefixes(),
                                     weights=weights, bf16=bf16)
    raise ValueError(f"unknown study source {source!r}; sources: {', '.join(SOURCES)}")
