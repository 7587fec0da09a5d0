"""The RVT-style head's study: its configuration of the family-agnostic pipeline.

What is RVT's, as the paper and the authors' code ran it:

* six heads: ``translation`` (five 128² views, one softmax each, spooled as float16; the 3-D
  point recovered at the 50³ voxel centres), ``rot_x``, ``rot_y``, ``rot_z`` (72 bins of 5°),
  ``gripper`` and ``collision``;
* **one temperature per task shared by all six heads**, fitted on 25 calibration
  demonstrations, the translation's loss taken per view against RVT's Gaussian target heatmap
  (σ = 1.5 px) and averaged over the views;
* the authors' deployed UA (a fixed arm, never swept): each view's probabilities blurred with a
  3 × 3 Gaussian of σ = 3 px — on RVT's 220² views of ≈ 4.5 mm a nearly uniform ±4.5 mm
  window, on the kit's 128² views of 7.8125 mm the nearest equivalent is the same 3 × 3 kernel,
  a ±7.8 mm window — then the usual 3-D recovery; each rotation axis blurred with width 3 and
  **zero padding** as their code did (``gaussian_T1``, ``gaussian_cal``), and the same with
  **circular padding**, the correct choice for angles (``gaussian_cal_circular``);
* the kit's exact UA in 3-D (``exact_cal``): Algorithm 1 over the recovered per-point scores
  within τ (Euclidean, centimetres), swept over :data:`TAUS_CM` on validation seeds;
* the primary comparison: the authors' Gaussian variant, calibrated, against greedy.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ...evaluate import Method, gaussian, ua
from ...heads.peract import GRIDS as VOXEL_GRIDS
from ...heads.rvt import translation_space
from ...sim.rlbench.geometry import VIEW_PIXEL
from ...sim.rlbench.registry import make as make_rlbench
from ..pipeline import Study, Variant
from ..pipeline import default_run_dir as _family_run_dir
from .peract import PAPER_TASKS as PAPER_TASKS
from .peract import SEPARATE_TASKS as SEPARATE_TASKS
from .peract import TASKS as TASKS
from .peract import keyframe_family

#: the authors' kernel, in cells on every head it blurs: σ = 3, a 3 × 3 (views) or width-3 (rotations) window
AUTHORS_SIGMA_CELLS = 3.0
AUTHORS_RADIUS = 1
#: the half-width of that window on the kit's views, centimetres (one pixel); the fixed arms' τ
AUTHORS_WINDOW_CM = 100.0 * VIEW_PIXEL
BLURRED_HEADS = ("translation", "rot_x", "rot_y", "rot_z")
VARIANTS: tuple[Variant, ...] = (
    Variant("gaussian_T1", False, BLURRED_HEADS, fixed_tau=AUTHORS_WINDOW_CM),
    Variant("gaussian_cal", True, BLURRED_HEADS, fixed_tau=AUTHORS_WINDOW_CM),
    Variant("gaussian_cal_circular", True, BLURRED_HEADS, fixed_tau=AUTHORS_WINDOW_CM),
    Variant("exact_cal", True, ("translation",)),
)
PRIMARY_VARIANT = "gaussian_cal"
#: the neighbourhood event of the reliability diagrams: the expert within one view pixel (L∞)
RELIABILITY_RADIUS_CM = AUTHORS_WINDOW_CM
PREREGISTRATION = Path(__file__).resolve().parents[3] / "figures" / "paper" / "06_preregistration.json"
RECORDS_PREFIX = "06"
GRIDS = dict(VOXEL_GRIDS) | {"translation": translation_space()}


def tau_metres(tau_cm: float) -> float:
    return float(tau_cm) / 100.0


def ua_method(variant: str, tau_cm: float, name: str | None = None) -> Method:
    """The UA method ``variant`` (see :data:`VARIANTS`); τ in centimetres (the fixed Gaussian
    arms ignore it: their kernel is the authors')."""
    v = RVT.variant(variant)
    label = name or variant
    if variant.startswith("gaussian"):
        return gaussian(AUTHORS_SIGMA_CELLS, radius=AUTHORS_RADIUS, calibrated=v.calibrated, heads=v.heads,
                        name=label, padding="grid" if variant.endswith("circular") else "zero", sigma_unit="cells")
    return ua(tau_metres(tau_cm), calibrated=v.calibrated, heads=v.heads, metric="l2", name=label)


def policy_factory(name: str | None = None, bf16: bool | None = None) -> Callable[[], Any]:
    """A picklable factory of the committed (or ``directory/name``) head's policy."""
    from ...heads.pretrained import DEFAULT_RVT, rvt_policy

    return partial(rvt_policy, name or DEFAULT_RVT, bf16)


RVT = keyframe_family(
    "rvt", GRIDS, variants=VARIANTS, ua_method=ua_method, primary_variant=PRIMARY_VARIANT,
    policy_factory=policy_factory, default_weights="rvt-rlbench11", preregistration=PREREGISTRATION,
    reliability_radius=RELIABILITY_RADIUS_CM,
    # the multi-view head renders its views from the cloud itself: the environment stops there
    env_factory=partial(make_rlbench, observe=("cloud",)),
    sweep_fixed_arms=True,  # the primary arm is the authors' fixed blur: its validation differences size the test
)


def default_run_dir() -> Path:
    return _family_run_dir("rvt")


class RVTStudy(Study):
    """The RVT-style head's study in one run directory (see :class:`uanb.studies.pipeline.Study`)."""

    def __init__(self, run_dir: str | os.PathLike[str] | None = None, weights: str | None = None,
                 workers: int | None = None, bf16: bool | None = None, progress: bool = True,
                 calibration_target: str = "gaussian") -> None:
        super().__init__(RVT, run_dir, weights, workers, bf16, progress)
        self.calibration_target = calibration_target

    @property
    def factory(self) -> Callable[[], Any]:
        """The policy factory, calibrating against ``calibration_target`` ("gaussian", RVT's, or
        "one_hot"); a run directory holds one kind (:func:`uanb.studies.pipeline.check_target_kind`)."""
        from ...heads.pretrained import DEFAULT_RVT, rvt_policy

        return partial(rvt_policy, self.weights or DEFAULT_RVT, self.bf16, self.calibration_target)

    def one_hot_study(self) -> "RVTStudy":
        """The same head calibrated against one-hot targets, in its own run directory beside
        this one (``<run_dir>-onehot``: a run directory holds one kind of target)."""
        return RVTStudy(self.run_dir.with_name(self.run_dir.name + "-onehot"), weights=self.weights,
                        workers=self.workers, bf16=self.bf16, progress=self.progress, calibration_target="one_hot")

    def target_comparison(self, tasks: Sequence[str], n_calibration: int) -> list[dict[str, Any]]:
        """Per task the shared temperature fitted on the first ``n_calibration`` calibration
        demonstrations with the translation's loss against RVT's Gaussian target heatmap
        (σ = 1.5 px, this study's) and against a one-hot target (the expert's pixel per view),
        and the translation's mean per-view NLL (nats) at T = 1 and at each fitted T."""
        if self.calibration_target != "gaussian":
            raise ValueError("the comparison is made from the Gaussian-target study")
        other = self.one_hot_study()
        t_gauss, fits_gauss = self.temperatures(tasks, n_calibration)
        t_one, fits_one = other.temperatures(tasks, n_calibration)
        rows = []
        for task in tasks:
            g, o = fits_gauss[task]["translation"], fits_one[task]["translation"]
            rows.append({"task": task, "T_gaussian": float(t_gauss[task]["translation"]),
                         "T_one_hot": float(t_one[task]["translation"]),
                         "nll_gaussian_T1": float(g["nll_before"]), "nll_gaussian_fitted": float(g["nll_after"]),
                         "nll_one_hot_T1": float(o["nll_before"]), "nll_one_hot_fitted": float(o["nll_after"])})
        return rows

    def export_extras(self, tasks: Sequence[str], settings: Mapping[str, Any]) -> dict[str, Any]:
        """The RVT study's own committed tables: :meth:`target_comparison` on the study's
        calibration demonstrations."""
        n = int(settings["n_calibration"])
        return {"target_comparison": {"arguments": {"n_calibration": n}, "rows": self.target_comparison(tasks, n)}}


def target_shift(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Summary of :meth:`RVTStudy.target_comparison`'s rows: the median ratio T(one-hot) /
    T(Gaussian) and on how many tasks the two targets disagree on the direction (T above or
    below 1)."""
    ratio = [r["T_one_hot"] / r["T_gaussian"] for r in rows]
    flips = sum((r["T_one_hot"] > 1) != (r["T_gaussian"] > 1) for r in rows)
    return {"median_ratio": float(np.median(ratio)) if ratio else float("nan"), "direction_flips": int(flips),
            "tasks": len(rows)}
