"""``put_groceries_in_cupboard``: "put the soup in the cupboard".

Nine groceries (RLBench's: crackers, two jellos, soup, tuna, spam, coffee, mustard, sugar —
boxes and cans of about their proportions, scaled to the gripper's 8 cm) stand on the table
``GAP`` apart, with an open-fronted cupboard behind them whose shelf is 10 cm up, turned
by up to ±0.5 rad. Variation v puts grocery v on the shelf. Success, read from the physics: its
centre lies inside the cupboard and the gripper holds nothing. The expert picks it from above,
turns it square to the cupboard in front of the opening, slides it in level, lets go and pulls
back out.
"""

from __future__ import annotations

import math

import numpy as np

from ...objects import Design, box, centred, cylinder
from ..keyframe import Keyframe, euler_of
from ..scene import WOOD, Spawner, to_world
from .base import RLBenchTask, body_yaw, down, grasp_height, grasp_yaw, held_offset, top_grasp

GROCERIES = {  # name: (parts, colour, grasp across the body's "x" or "y")
    "crackers": ((box((0.025, 0.05, 0.06)),), (0.85, 0.2, 0.15, 1.0), "x"),
    "chocolate jello": ((box((0.02, 0.03, 0.022)),), (0.4, 0.22, 0.1, 1.0), "x"),
    "strawberry jello": ((box((0.02, 0.03, 0.022)),), (0.95, 0.35, 0.45, 1.0), "x"),
    "soup": ((cylinder(0.03, 0.045),), (0.8, 0.1, 0.1, 1.0), "x"),
    "tuna": ((cylinder(0.033, 0.018),), (0.2, 0.4, 0.8, 1.0), "x"),
    "spam": ((box((0.025, 0.045, 0.028)),), (0.2, 0.3, 0.6, 1.0), "x"),
    "coffee": ((cylinder(0.03, 0.06),), (0.25, 0.15, 0.1, 1.0), "x"),
    "mustard": ((box((0.018, 0.03, 0.06)), cylinder(0.01, 0.012, (0, 0, 0.072))), (0.95, 0.8, 0.1, 1.0), "x"),
    "sugar": ((box((0.025, 0.04, 0.055)),), (0.95, 0.95, 0.9, 1.0), "x"),
}
NAMES = tuple(GROCERIES)
SHELF_Z = 0.10  # the cupboard's floor
INNER = (0.2, 0.42, 0.26)  # depth (x), width (y), height (z) inside
WALL = 0.012
OUTSIDE = 0.15  # the expert lines the grocery up this far in front of the opening
DROP = 0.006
CUPBOARD_X, CUPBOARD_Y = (0.74, 0.78), (-0.08, 0.08)
MAX_TURN = 0.5
ITEMS_X, ITEMS_Y = (0.18, 0.52), (-0.38, 0.38)
GAP = 0.025  # between the groceries' footprints


def grocery(name: str) -> Design:
    parts, color, _ = GROCERIES[name]
    return centred(Design(name, parts, color, symmetry=0.0 if parts[0].shape == "cylinder" else math.pi))


def cupboard() -> Design:
    d, w, h = INNER
    hx, hy = d / 2 + WALL, w / 2 + WALL
    parts = (box((hx, hy, SHELF_Z / 2), (0, 0, SHELF_Z / 2)),  # plinth and floor
             box((hx, hy, WALL / 2), (0, 0, SHELF_Z + h + WALL / 2)),  # top
             box((WALL / 2, hy, h / 2), (d / 2 + WALL / 2, 0, SHELF_Z + h / 2)),  # back
             box((hx, WALL / 2, h / 2), (0, w / 2 + WALL / 2, SHELF_Z + h / 2)),
             box((hx, WALL / 2, h / 2), (0, -w / 2 - WALL / 2, SHELF_Z + h / 2)))
    return Design("cupboard", parts, WOOD, fixed=True)


class PutGroceriesInCupboard(RLBenchTask):
    name = "put_groceries_in_cupboard"
    variation_count = len(NAMES)

    def build(self, world, rng, variation):
        cx, cy = rng.uniform(*CUPBOARD_X), rng.uniform(*CUPBOARD_Y)
        yaw = float(rng.uniform(-MAX_TURN, MAX_TURN))
        self.cupboard = world.add(cupboard(), (cx, cy), yaw)
        self.pose = (float(cx), float(cy), yaw, 0.0)
        spawner = Spawner(rng, ITEMS_X, ITEMS_Y)
        self.items = []
        for name in NAMES:
            design = grocery(name)
            x, y, turn = spawner.sample(design.radius, GAP)
            self.items.append(world.add(design, (x, y), turn))
        self.item = self.items[variation]
        name = NAMES[variation]
        return [f"put the {name} in the cupboard", f"pick up the {name} and place it in the cupboard",
                f"move the {name} to the bottom shelf", f"put away the {name} in the cupboard"]

    def _local(self, world, point) -> np.ndarray:
        x, y, yaw, _ = self.pose
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = point[0] - x, point[1] - y
        return np.array([c * dx + s * dy, -s * dx + c * dy, point[2]])

    def success(self, world, gripper):
        u = self._local(world, world.pose(self.item)[0])
        d, w, h = INNER
        inside = abs(u[0]) < d / 2 and abs(u[1]) < w / 2 and SHELF_Z < u[2] < SHELF_Z + h
        return bool(inside and gripper.held() is None)

    def expert(self, world, gripper, rng):
        while not self.success(world, gripper):
            if gripper.held() is not self.item:
                x, y, _ = world.pose(self.item)[0]
                self._centre_height = world.pose(self.item)[0][2] - world.aabb(self.item)[0][2]
                across = GROCERIES[self.item.name][2]
                symmetry = 0.0 if self.item.symmetry == 0.0 else 180.0
                yield from top_grasp((x, y, grasp_height(world, self.item)),
                                     grasp_yaw(body_yaw(world, self.item), across, symmetry))
                continue
            yaw = grasp_yaw(self.pose[2], "y", 180.0)  # the hand's long side along the opening
            offset = held_offset(world, gripper, self.item)
            z = SHELF_Z + self._centre_height + DROP
            inside = to_world(self.pose, (0.0, 0.0, z))
            front = to_world(self.pose, (-(INNER[0] / 2 + WALL + OUTSIDE), 0.0, z))
            # the hand turns to the new yaw: the horizontal offset turns with it
            turn = math.radians(yaw - float(euler_of(gripper.pose()[1])[2]))
            c, s = math.cos(turn), math.sin(turn)
            offset = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]])
            yield Keyframe.from_euler(front + offset, down(yaw), False, True)
            yield Keyframe.from_euler(inside + offset, down(yaw), False, False)
            yield Keyframe.from_euler(inside + offset, down(yaw), True, False)
            yield Keyframe.from_euler(front + offset, down(yaw), True, False)

