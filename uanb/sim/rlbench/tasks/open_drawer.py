"""``open_drawer``: "open the middle drawer".

A chest of three drawers stands on the table facing the robot, turned by up to 45° (RLBench's
base rotation bounds). Variation v opens drawer v (bottom, middle, top). Success, read from the
joint: the drawer is out by at least ``OPENED`` (RLBench's 0.15 m). The expert approaches the
handle level and head-on with the fingers above and below the bar, closes on it, pulls
straight out, lets go and backs away.
"""

from __future__ import annotations

import math

from ..keyframe import Keyframe
from ..objects import DRAWERS, add_cabinet
from ..scene import Spawner
from .base import RLBenchTask, horizontal_grasp

OPENED = 0.15
PULL = 0.2  # how far the expert pulls
STANDOFF = 0.1  # pre-grasp distance in front of the handle
X_RANGE, Y_RANGE = (0.6, 0.72), (-0.15, 0.15)  # where the cabinet stands
MAX_TURN = math.pi / 4


def place_cabinet(world, rng):
    """The chest of drawers at a free pose drawn from ``rng``: (cabinet body, x, y, yaw)."""
    x, y, yaw = Spawner(rng, X_RANGE, Y_RANGE).sample(0.0, yaw_range=(-MAX_TURN, MAX_TURN))
    return add_cabinet(world, (x, y), yaw), x, y, yaw


class OpenDrawer(RLBenchTask):
    name = "open_drawer"
    variation_count = len(DRAWERS)

    def build(self, world, rng, variation):
        self.cabinet, *_ = place_cabinet(world, rng)
        option = DRAWERS[variation]
        return [f"open {option} drawer", f"grip the {option} handle and pull the {option} drawer open",
                f"slide the {option} drawer open"]

    def success(self, world, gripper):
        return self.cabinet.opening(world, self.variation) >= OPENED

    def expert(self, world, gripper, rng):
        yield from pull_drawer(world, self.cabinet, self.variation, PULL)


def pull_drawer(world, cabinet, k: int, pull: float):
    """Keyframes that open drawer k by ``pull``: pre-grasp, grasp, pull, release, back off."""
    out = cabinet.front
    euler = horizontal_grasp(-out)
    handle = cabinet.handle(world, k)
    yield Keyframe.from_euler(handle + STANDOFF * out, euler, True, True)
    yield Keyframe.from_euler(handle, euler, False, False)
    yield Keyframe.from_euler(cabinet.handle(world, k) + pull * out, euler, False, False)
    yield Keyframe.from_euler(cabinet.handle(world, k), euler, True, False)
    yield Keyframe.from_euler(cabinet.handle(world, k) + 0.08 * out, euler, True, False)
