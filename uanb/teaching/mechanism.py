"""The physics of failure, measured: single pick-and-places at a chosen offset from an object's centre.

The paper's argument rests on a mechanical fact: a pick is not equally good everywhere on an
object. With Ravens' nearly point-like suction tip, a pick on the top face holds the object,
and a pick just beyond the face's edge touches the table instead (a miss). A greedy policy
whose probability peak sits near an edge therefore fails more often than one that picks where
the neighbourhood carries mass. This module measures that fact in the kit's own physics:

* :func:`offset_trial` — one object alone on the table, one pick at distance ``offset`` from
  its centre (its centre of mass, the body origin) in direction ``angle``, one place onto a
  target pose, then Ravens' pose match (xy 1 cm, yaw 15° modulo symmetry);
* :func:`offset_sweep` — success rate against offset over several directions, for a block
  and for kit shapes, with two places: the oracle's (the pick offset compensated) and a place
  computed as if the pick had been at the centre (what an uncompensated policy does).

Every trial is a real pybullet episode with the frozen physics; nothing is tuned here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..sim.expert import place_action
from ..sim.objects import KIT_SHAPES, block, kit_shape
from ..sim.suction import PickPlace, SuctionTool, pick_place
from ..sim.tasks.base import pose_matches
from ..sim.world import World

START = (0.45, -0.2)
TARGET = (0.55, 0.2, 0.6)  # x, y, yaw of the place target


def design_for(shape: str, color: str = "red"):
    """``"block"`` (Ravens' 4 cm block) or a kit shape name."""
    return block(color) if shape == "block" else kit_shape(shape, color)


@dataclass(frozen=True)
class Trial:
    shape: str
    offset: float  # m from the centre
    angle: float  # rad, direction of the offset in the object's frame
    compensated: bool
    grasped: bool
    tilt_deg: float
    placed_error: float  # m, xy distance of the object from the target after settling
    success: bool


def offset_trial(world: World, shape: str, offset: float, angle: float, yaw: float = 0.0,
                 compensated: bool = True, images: bool = False):
    """One pick at ``offset`` from the centre of ``shape`` (direction ``angle`` in its frame), one place.

    Returns a :class:`Trial`; with ``images=True`` also (color before, color after, action).
    """
    world.reset()
    tool = SuctionTool(world)
    body = world.add(design_for(shape), START, yaw)
    world.settle(min_time=0.1, max_time=0.5)
    x, y, oyaw = world.xy_yaw(body)
    a = oyaw + angle
    pick = (x + offset * math.cos(a), y + offset * math.sin(a))
    action = place_action(world, body, pick, TARGET)
    if not compensated:  # place as if the pick had been at the object's centre
        centred = place_action(world, body, (x, y), TARGET)
        action = PickPlace(action.pick, centred.place)
    before = world.render()[0] if images else None
    result = pick_place(world, tool, action)
    ox, oy, _ = world.xy_yaw(body)
    trial = Trial(shape, float(offset), float(angle), compensated, result.grasped is body, result.tilt_deg,
                  float(math.hypot(ox - TARGET[0], oy - TARGET[1])), pose_matches(world, body, TARGET))
    if images:
        return trial, before, world.render()[0], action
    return trial


def offset_sweep(shapes: Sequence[str] = ("block",), offsets: Sequence[float] = tuple(np.arange(0, 0.0351, 0.0025)),
                 n_directions: int = 8, seed: int = 0, compensated: Sequence[bool] = (True, False),
                 world: World | None = None) -> list[Trial]:
    """Trials over shapes × offsets × directions (× place kinds); object yaws drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    own = world is None
    world = World() if own else world
    trials = []
    try:
        for shape in shapes:
            for k in range(n_directions):
                angle = 2 * math.pi * (k + rng.uniform()) / n_directions
                yaw = float(rng.uniform(0, 2 * math.pi))
                for d in offsets:
                    for comp in compensated:
                        trials.append(offset_trial(world, shape, float(d), angle, yaw, comp))
    finally:
        if own:
            world.close()
    return trials


def success_curve(trials: Sequence[Trial], compensated: bool = True, shapes: Sequence[str] | None = None):
    """(offsets, success rate, grasp rate, n) averaged over directions and the given shapes."""
    sel = [t for t in trials if t.compensated == compensated and (shapes is None or t.shape in shapes)]
    offsets = sorted({round(t.offset, 6) for t in sel})
    rate, grasp, n = [], [], []
    for d in offsets:
        at = [t for t in sel if round(t.offset, 6) == d]
        rate.append(float(np.mean([t.success for t in at])))
        grasp.append(float(np.mean([t.grasped for t in at])))
        n.append(len(at))
    return np.array(offsets), np.array(rate), np.array(grasp), np.array(n)


def curve_rows(trials: Sequence[Trial], groups: dict[str, Sequence[str]]) -> list[dict]:
    """One table row per (group, place kind, offset): success and grasp rates with their n."""
    rows = []
    for label, shapes in groups.items():
        for comp in sorted({t.compensated for t in trials}, reverse=True):
            offs, rate, grasp, n = success_curve(trials, comp, shapes)
            for d, r, g, k in zip(offs, rate, grasp, n):
                rows.append({"object": label, "place": "compensated" if comp else "as if centred",
                             "offset_mm": round(1000 * d, 2), "success": r, "grasped": g, "trials": int(k)})
    return rows


def edge_offset(rate_offsets: np.ndarray, rate: np.ndarray, level: float = 0.5) -> float:
    """The first offset (m) where the success rate falls below ``level`` (linear interpolation)."""
    for k in range(1, len(rate)):
        if rate[k] < level <= rate[k - 1]:
            f = (rate[k - 1] - level) / (rate[k - 1] - rate[k])
            return float(rate_offsets[k - 1] + f * (rate_offsets[k] - rate_offsets[k - 1]))
    return float(rate_offsets[0] if rate[0] < level else rate_offsets[-1])


ALL_SHAPES: tuple[str, ...] = KIT_SHAPES


def shape_subset(n: int) -> tuple[str, ...]:
    """``n`` kit shapes spread evenly over the list (training and held-out shapes both)."""
    n = max(1, min(int(n), len(KIT_SHAPES)))
    idx = np.unique(np.round(np.linspace(0, len(KIT_SHAPES) - 1, n)).astype(int))
    return tuple(KIT_SHAPES[i] for i in idx)

#: the notebook's side-by-side cases on one block: (label, offset m, place compensated?)
PICK_CASES: tuple[tuple[str, float, bool], ...] = (
    ("centred pick", 0.0, True),
    ("edge pick, place compensated", 0.017, True),
    ("edge pick, place as if centred", 0.017, False),
    ("pick 4 mm beyond the edge", 0.024, True),
)


def pick_cases(cases=PICK_CASES, shape: str = "block", angle: float = 0.0, yaw: float = 0.3):
    """[(label, Trial, color before, color after, action)] for each case, on one world."""
    with World() as world:
        return [(label, *offset_trial(world, shape, d, angle, yaw, comp, images=True))
                for label, d, comp in cases]
