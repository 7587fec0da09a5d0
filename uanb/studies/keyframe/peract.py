"""The PerAct-style head's study: its configuration of the family-agnostic pipeline.

The stages (calibration, τ sweep, calibration-set size, test) are :mod:`uanb.studies.pipeline`;
this module says what is PerAct's, as the paper and the authors' code ran it:

* six heads: ``translation`` (one softmax over the 50³ voxels of 2 cm, spooled as float16),
  ``rot_x``, ``rot_y``, ``rot_z`` (72 bins of 5°), ``gripper`` and ``collision`` (2 states);
* **one temperature per task shared by all six heads**, fitted on 25 calibration
  demonstrations by minimising the sum of the six cross-entropies of logits / T;
* UA acts on the translation head only (rotation, gripper and collision stay greedy); τ is a
  Euclidean radius in **centimetres** (the paper's τ = 5 voxels of 1 cm is 5 cm, 2.5 of the
  kit's voxels), swept over :data:`TAUS_CM` on validation seeds, one τ per variant shared by
  the tasks, scored by mean validation success;
* five UA variants beside greedy: the paper's **sparse Algorithm 2** (α = 1/|A|, k = 4000, a
  search cube of D = 20 cm sampled every 2 cm: 10 and 1 voxels here) at T = 1 and calibrated;
  the kit's **exact Algorithm 1** at T = 1 and calibrated; and the authors' deployed variant,
  Algorithm 2 on softmax(softmax(z) / T) (:func:`uanb.calibration.divide_probabilities`);
* the primary comparison: sparse Algorithm 2, calibrated, against greedy.

Selection cost per keyframe on the 50³ grid (process CPU time, one thread, synthetic logits
with two blobs, sharp or broad; the head's bf16 forward pass is ≈ 36 ms): exact Algorithm 1
0.7–0.9 ms at τ = 2 cm, 5.5 ms at 5 cm, 9 ms at 6 cm; sparse Algorithm 2 1.5–4.6 ms at any τ,
on the paper's or the authors' divided probabilities; the softmax itself 0.3 ms.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import Any

from ...evaluate import Method, sparse, ua
from ...heads.peract import GRIDS, HEADS
from ...sim.rlbench.geometry import VOXEL_SIZE
from ...sim.rlbench.physics import RLBENCH_SIM_VERSION
from ...sim.rlbench.registry import PERACT_TASKS, task_names
from ...sim.rlbench.registry import make as make_rlbench
from ..pipeline import Study, StudyFamily, Variant
from ..pipeline import default_run_dir as _family_run_dir

#: every RLBench-style task of the kit; :data:`PAPER_TASKS` are PerAct's own, reach_target is reported apart
TASKS: tuple[str, ...] = tuple(task_names())
PAPER_TASKS: tuple[str, ...] = tuple(t for t in PERACT_TASKS if t in TASKS)
SEPARATE_TASKS: tuple[str, ...] = tuple(t for t in TASKS if t not in PAPER_TASKS)
TAUS_CM: tuple[float, ...] = (2.0, 3.0, 4.0, 5.0, 6.0)
#: Algorithm 2's settings in the kit's voxels: D = 20 cm and a 2 cm stride are 10 and 1 voxels
SPARSE_SETTINGS: dict[str, Any] = {"alpha": None, "k": 4000,
                                   "search_size": round(0.20 / VOXEL_SIZE), "search_step": round(0.02 / VOXEL_SIZE)}
VARIANTS: tuple[Variant, ...] = (
    Variant("sparse_T1", False, ("translation",)),
    Variant("sparse_cal", True, ("translation",)),
    Variant("exact_T1", False, ("translation",)),
    Variant("exact_cal", True, ("translation",)),
    Variant("authors_division", True, ("translation",)),
)
PRIMARY_VARIANT = "sparse_cal"
#: the neighbourhood event of the reliability diagrams: the expert within one voxel (L∞, 2 cm)
RELIABILITY_RADIUS_CM = 2.0
PREREGISTRATION = Path(__file__).resolve().parents[3] / "figures" / "paper" / "05_preregistration.json"
#: the name prefix of the study's committed files (``figures/paper/05_*``)
RECORDS_PREFIX = "05"


def tau_metres(tau_cm: float) -> float:
    return float(tau_cm) / 100.0


def ua_method(variant: str, tau_cm: float, name: str | None = None) -> Method:
    """The UA method ``variant`` (see :data:`VARIANTS`) on the translation head at τ centimetres."""
    v = PERACT.variant(variant)
    label = name or variant
    if variant.startswith("exact"):
        return ua(tau_metres(tau_cm), calibrated=v.calibrated, heads=v.heads, metric="l2", name=label)
    return sparse(tau_metres(tau_cm), calibrated=v.calibrated, heads=v.heads, name=label,
                  divide_probabilities=variant == "authors_division", **SPARSE_SETTINGS)


def policy_factory(name: str | None = None, bf16: bool | None = None) -> Callable[[], Any]:
    """A picklable factory of the committed (or ``directory/name``) head's policy."""
    from ...heads.pretrained import DEFAULT_PERACT, peract_policy

    return partial(peract_policy, name or DEFAULT_PERACT, bf16)


def keyframe_family(name: str, grids: Mapping[str, Any], taus: tuple[float, ...] = TAUS_CM,
                    **fields: Any) -> StudyFamily:
    """A keyframe head's study family (PerAct- or RVT-style): what the two share — the six heads
    (the translation spooled as float16), τ in centimetres (default grid :data:`TAUS_CM`), every
    RLBench-style task, success as the metric, one temperature per task shared by the heads,
    the RLBench-style simulator — and ``fields`` for the rest."""
    return StudyFamily(name=name, heads=HEADS, grids=grids,
                       spool_dtypes={h: ("float16" if h == "translation" else "float32") for h in HEADS},
                       taus=tuple(taus), tau_unit="cm", tau_to_grid=tau_metres, tasks=TASKS, metric="success",
                       shared_temperature=True, sim_version=RLBENCH_SIM_VERSION, **fields)


PERACT = keyframe_family(
    "peract", GRIDS, variants=VARIANTS, ua_method=ua_method, primary_variant=PRIMARY_VARIANT,
    policy_factory=policy_factory, default_weights="peract-rlbench11", preregistration=PREREGISTRATION,
    reliability_radius=RELIABILITY_RADIUS_CM,
    # the voxel head reads the voxel grid only: the RVT views (≈ 13 % of a keyframe's cost) are skipped
    env_factory=partial(make_rlbench, observe=("voxels",)),
)


def default_run_dir() -> Path:
    return _family_run_dir("peract")


class PerActStudy(Study):
    """The PerAct-style head's study in one run directory (see :class:`uanb.studies.pipeline.Study`)."""

    def __init__(self, run_dir: str | os.PathLike[str] | None = None, weights: str | None = None,
                 workers: int | None = None, bf16: bool | None = None, progress: bool = True) -> None:
        super().__init__(PERACT, run_dir, weights, workers, bf16, progress)
