"""The CLIPort-style family: what is CLIPort's in the family-agnostic pipeline — its tasks, heads
and grids, the τ grid in pixels, its variants and their UA methods, the policy factory — shared
by the study (:mod:`.study`) and its analyses (:mod:`.analysis`)."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from ...evaluate import Method, ua
from ...sim.camera import PICK_GRID, PIXEL_SIZE, PLACE_GRID
from ...sim.registry import PAPER_TASKS
from ..pipeline import StudyFamily, Variant
from ..pipeline import default_run_dir as _family_run_dir

MAIN_TASKS: tuple[str, ...] = PAPER_TASKS[:4]
DISTRACTOR_TASKS: tuple[str, ...] = PAPER_TASKS[4:]
#: each distractor task and the task it adds distractors to
DISTRACTOR_BASE: dict[str, str] = {t: t.removesuffix("-diff-sizes") for t in DISTRACTOR_TASKS}
TAUS_PX: tuple[int, ...] = (1, 2, 3, 5, 7, 10)  # windows of 3, 5, 7, 11, 15, 21 pixels
#: τ (pixels) of the authors' window, 11 × 11 (±1.6 cm)
AUTHORS_TAU_PX = 5
#: the four swept UA variants and the authors' window as a fixed arm
VARIANTS: tuple[Variant, ...] = (
    Variant("ua_pick_T1", False, ("pick",)),
    Variant("ua_pick_cal", True, ("pick",)),
    Variant("ua_both_T1", False, ("pick", "place")),
    Variant("ua_both_cal", True, ("pick", "place")),
    Variant("authors_window", True, ("pick",), fixed_tau=AUTHORS_TAU_PX),
)
#: the variants the τ sweep chooses a τ for
SWEPT_VARIANTS: tuple[Variant, ...] = tuple(v for v in VARIANTS if v.swept)
HEADS = ("pick", "place")
#: radius (pixels) of the neighbourhood event of the reliability diagrams
RELIABILITY_RADIUS_PX = 5.0

PREREGISTRATION = Path(__file__).resolve().parents[3] / "figures" / "paper" / "04_preregistration.json"
"""The committed pre-registration of the CLIPort-style study's test-split run."""



def default_run_dir() -> Path:
    """``$UANB_RUNS/cliport`` (default ``<repo>/runs/cliport``)."""
    return _family_run_dir("cliport")


def tau_metres(tau_px: float) -> float:
    """τ in pixels → metres (the pick and place grids' spacing)."""
    return float(tau_px) * PIXEL_SIZE


def ua_method(variant: str, tau_px: float, name: str | None = None) -> Method:
    """The UA method ``variant`` (see :data:`VARIANTS`) with an L∞ box of half-width τ pixels."""
    v = CLIPORT.variant(variant)
    return ua(tau_metres(tau_px), calibrated=v.calibrated, heads=v.heads, metric="linf", closed=True,
              name=name or variant)


def final_methods(taus: dict[str, float]) -> list[Method]:
    """Greedy and each variant at its τ (pixels): the chosen one of each swept variant, the
    authors' 5 px for their window."""
    return CLIPORT.final_methods(taus)


def policy_factory(name: str | None = None, bf16: bool | None = None) -> Callable[[], Any]:
    """A picklable factory of the committed head's policy (for the engine's workers)."""
    from ...heads.pretrained import DEFAULT_CLIPORT, cliport_policy

    return partial(cliport_policy, name or DEFAULT_CLIPORT, bf16)


def _default_weights() -> str:
    from ...heads.pretrained import DEFAULT_CLIPORT

    return DEFAULT_CLIPORT


CLIPORT = StudyFamily(
    name="cliport",
    heads=HEADS,
    grids={"pick": PICK_GRID, "place": PLACE_GRID},
    spool_dtypes={"pick": "float32", "place": "float16"},
    variants=VARIANTS,
    taus=TAUS_PX,
    tau_unit="px",
    ua_method=ua_method,
    primary_variant="ua_pick_cal",
    policy_factory=policy_factory,
    default_weights="",  # resolved by CLIPortStudy (importing the heads is not free)
    preregistration=PREREGISTRATION,
    reliability_radius=RELIABILITY_RADIUS_PX,
    tau_to_grid=tau_metres,
    tasks=PAPER_TASKS,
    metric="reward",
)


#: the name prefix of the study's committed files (``figures/paper/04_*``)
RECORDS_PREFIX = "04"
