"""The oracle's two moves, shared by every task: where to pick, and where to place.

* **Pick** (Ravens' oracle): a point drawn *uniformly over the target's visible top face*,
  eroded by one pixel, not its centre. Rays are cast straight down, like the heightmap's
  pixels: a candidate is visible when the ray and its four neighbours one pixel away all hit
  the target first. Demonstrations therefore spread over the whole object, which is why a
  head trained on them spreads its probability mass over the object.
* **Place**: the target pose of the object, with the object-to-pick offset compensated, so
  the object (not the tool) lands on the target: T_tool' = T_target · (T_pick⁻¹ · T_object)⁻¹,
  restricted to translations and a turn about z (the smallest turn modulo the symmetry).
"""

from __future__ import annotations

import math

import numpy as np

from .camera import PIXEL_SIZE
from .suction import PickPlace
from .world import Body, World

EROSION = PIXEL_SIZE  # Ravens erodes the object mask by one pixel (3 × 3 kernel)
BATCH, ROUNDS = 64, 6


def sample_pick(world: World, body: Body, rng: np.random.Generator, erosion: float = EROSION) -> tuple[float, float]:
    """A point drawn uniformly over ``body``'s visible top face (eroded), as (x, y)."""
    lo, hi = world.aabb(body)
    offsets = np.array([[0, 0], [erosion, 0], [-erosion, 0], [0, erosion], [0, -erosion]])
    for _ in range(ROUNDS):
        xy = rng.uniform(lo[:2], hi[:2], size=(BATCH, 2))
        ids, _ = world.ray_down((xy[:, None, :] + offsets[None]).reshape(-1, 2))
        ok = np.all(ids.reshape(BATCH, 5) == body.id, axis=1)
        if ok.any():
            x, y = xy[int(np.argmax(ok))]
            return float(x), float(y)
    x, y, _ = world.xy_yaw(body)  # nothing visible: aim at the centre (a miss is possible)
    return x, y


def smallest_turn(angle: float, symmetry: float) -> float:
    """The turn equivalent to ``angle`` under the yaw ``symmetry`` with the smallest size."""
    if symmetry <= 0:
        return 0.0
    angle = math.remainder(angle, 2 * math.pi)
    period = min(symmetry, 2 * math.pi)
    return float(((angle + period / 2) % period) - period / 2)


def place_action(world: World, body: Body, pick_xy: tuple[float, float],
                 target: tuple[float, float, float], symmetry: float | None = None) -> PickPlace:
    """The pick-place that moves ``body`` picked at ``pick_xy`` onto ``target`` (x, y, yaw)."""
    ox, oy, oyaw = world.xy_yaw(body)
    symmetry = body.symmetry if symmetry is None else symmetry
    turn = smallest_turn(target[2] - oyaw, symmetry)
    c, s = math.cos(turn), math.sin(turn)
    rx, ry = ox - pick_xy[0], oy - pick_xy[1]
    place = (target[0] - (c * rx - s * ry), target[1] - (s * rx + c * ry), turn)
    return PickPlace((float(pick_xy[0]), float(pick_xy[1]), 0.0), tuple(float(v) for v in place))
