"""``meat_off_grill``: "take the steak off the grill".

A grill (a box with a grate of bars on top) stands on the table with a chicken leg and a steak
lying on the grate. Variation v takes the chicken (0) or the steak (1) off and sets it down
beside the grill. Success, read from the physics: that piece rests on the table (its centre
below the grate) inside the area beside the grill's +y side (RLBench's success sensor), and the
gripper holds nothing. The expert grasps the piece across its narrow side and puts it down in
the middle of that area.
"""

from __future__ import annotations

import math

import numpy as np

from ...objects import Design, box, centred, cylinder
from ..scene import DARK, METAL, Spawner, to_world
from .base import RLBenchTask, body_yaw, grasp_height, grasp_yaw, held_offset, top_grasp, top_place

MEAT = ("chicken", "steak")
GRILL_HALF = (0.16, 0.11)  # x, y half extents of the grill
GRILL_HEIGHT = 0.08
BARS = 7
AREA_Y = (0.04, 0.2)  # the success area, beyond the grill's +y side (grill frame, m)
AREA_X = 0.12  # half length along the grill's x
DROP = 0.01
X_RANGE, Y_RANGE = (0.45, 0.6), (-0.15, 0.0)  # where the grill stands
MAX_TURN = math.pi / 6


def grill() -> Design:
    hx, hy = GRILL_HALF
    parts = [box((hx, hy, (GRILL_HEIGHT - 0.01) / 2), (0, 0, (GRILL_HEIGHT - 0.01) / 2), color=DARK)]
    for k in range(BARS):
        y = -hy + 0.01 + k * (2 * hy - 0.02) / (BARS - 1)
        parts.append(box((hx, 0.004, 0.005), (0, y, GRILL_HEIGHT - 0.005), color=METAL))
    return Design("grill", tuple(parts), DARK, fixed=True)


def chicken() -> Design:
    """A drumstick that lies still on a grate: a flattened thigh and a bone."""
    thigh = box((0.035, 0.026, 0.016))
    bone = cylinder(0.008, 0.018, (0.05, 0, -0.004), rpy=(0.0, math.pi / 2, 0.0), color=(0.95, 0.92, 0.85, 1.0))
    return centred(Design("chicken", (thigh, bone), (0.86, 0.62, 0.36, 1.0)))


def steak() -> Design:
    return Design("steak", (box((0.05, 0.034, 0.011)),), (0.55, 0.16, 0.12, 1.0))


class MeatOffGrill(RLBenchTask):
    name = "meat_off_grill"
    variation_count = len(MEAT)

    def build(self, world, rng, variation):
        spawner = Spawner(rng, X_RANGE, Y_RANGE)
        x, y, yaw = spawner.sample(0.0, yaw_range=(-MAX_TURN, MAX_TURN))
        self.grill = world.add(grill(), (x, y), yaw)
        self.pose = (x, y, yaw, 0.0)
        pieces = []
        for k, design in enumerate((chicken(), steak())):
            local = (-0.07 + 0.14 * k + rng.uniform(-0.01, 0.01), rng.uniform(-0.03, 0.03), 0.0)
            at = to_world(self.pose, local)
            turn = yaw + math.pi / 2 + float(rng.uniform(-0.4, 0.4))
            pieces.append(world.add(design, at[:2], turn, z=GRILL_HEIGHT + design.bottom + 1e-3))
        self.meat = pieces[variation]
        name = MEAT[variation]
        return [f"take the {name} off the grill", f"pick up the {name} and place it next to the grill",
                f"remove the {name} from the grill and set it down to the side"]

    def _area_local(self, world) -> np.ndarray:
        x, y, yaw, _ = self.pose
        px, py, _ = world.pose(self.meat)[0]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * (px - x) + s * (py - y), -s * (px - x) + c * (py - y)])

    def success(self, world, gripper):
        u, v = self._area_local(world)
        hy = GRILL_HALF[1]
        on_table = world.pose(self.meat)[0][2] < GRILL_HEIGHT / 2
        return bool(on_table and abs(u) < AREA_X and hy + AREA_Y[0] < v < hy + AREA_Y[1]
                    and gripper.held() is None)

    def expert(self, world, gripper, rng):
        while not self.success(world, gripper):
            if gripper.held() is not self.meat:
                x, y, _ = world.pose(self.meat)[0]
                self._centre_height = world.pose(self.meat)[0][2] - world.aabb(self.meat)[0][2]
                yield from top_grasp((x, y, grasp_height(world, self.meat)),
                                     grasp_yaw(body_yaw(world, self.meat), "y", 180.0))
                continue
            target = to_world(self.pose, (0.0, GRILL_HALF[1] + sum(AREA_Y) / 2, self._centre_height + DROP))
            yield from top_place(target + held_offset(world, gripper, self.meat), math.degrees(self.pose[2]) + 90.0)
