"""``turn_tap``: "turn the left tap".

A tap stands on the table facing the robot, turned by up to 45°: a spout between two T-shaped
handles, each on a revolute joint about its vertical hub with a little friction. Variation v
turns the left (0, the robot's +y side) or right (1) handle. Success, read from the joint: the
handle turned by at least ``TURNED`` (RLBench's 1.57 rad) either way. The expert closes on the
handle's bar right above the hub, so the hub's axis runs through the TCP, and turns the hand
about it.
"""

from __future__ import annotations

import math

from ...objects import Design, box, cylinder
from ..keyframe import Keyframe
from ..scene import METAL, Link, Spawner, add_articulated, joint_position, to_world
from .base import MIN_PAD_OVERLAP, TIP, TIP_CLEARANCE, RLBenchTask, down

OPTIONS = ("left", "right")
TURNED = 1.57
TURN_DEG = 100.0  # how far the expert turns the hand
BASE_HALF, BASE_HEIGHT = (0.04, 0.13), 0.04
HANDLE_Y = 0.085  # hubs at ±this along the tap's y axis
HUB_RADIUS, HUB_HEIGHT = 0.008, 0.02
BAR_HALF = (0.04, 0.0075, 0.0125)  # the handle's bar: 8 cm long, 1.5 cm wide, 2.5 cm tall
JOINT_FRICTION = 0.05  # N m
X_RANGE, Y_RANGE = (0.5, 0.65), (-0.15, 0.15)
MAX_TURN = math.pi / 4


def tap() -> tuple[Design, tuple[Link, ...]]:
    parts = (box((*BASE_HALF, BASE_HEIGHT / 2), (0, 0, BASE_HEIGHT / 2)),
             cylinder(0.012, 0.06, (0.0, 0.0, BASE_HEIGHT + 0.06)),
             box((0.035, 0.01, 0.01), (-0.03, 0.0, BASE_HEIGHT + 0.11)))  # spout, towards the robot
    base = Design("tap", parts, METAL, fixed=True)
    links = tuple(
        Link(f"{name} handle", (cylinder(HUB_RADIUS, HUB_HEIGHT / 2, (0, 0, HUB_HEIGHT / 2)),
                                box(BAR_HALF, (0, 0, HUB_HEIGHT + BAR_HALF[2]))),
             (0.0, side * HANDLE_Y, BASE_HEIGHT), joint="revolute", axis=(0, 0, 1), limits=(-math.pi, math.pi),
             mass=0.05, damping=0.01, friction=JOINT_FRICTION, color=(0.85, 0.2, 0.2, 1.0) if name == "left"
             else (0.2, 0.35, 0.85, 1.0))
        for name, side in zip(OPTIONS, (1.0, -1.0)))
    return base, links


class TurnTap(RLBenchTask):
    name = "turn_tap"
    variation_count = len(OPTIONS)

    def build(self, world, rng, variation):
        x, y, yaw = Spawner(rng, X_RANGE, Y_RANGE).sample(0.0, yaw_range=(-MAX_TURN, MAX_TURN))
        design, links = tap()
        self.tap = add_articulated(world, design, links, (x, y), yaw)
        self.pose = (x, y, yaw, 0.0)
        option = OPTIONS[variation]
        return [f"turn the {option} tap", f"rotate the {option} tap", f"grasp the {option} tap and turn it"]

    def success(self, world, gripper):
        return abs(joint_position(world, self.tap, self.variation)) >= TURNED

    def expert(self, world, gripper, rng):
        side = 1.0 if self.variation == 0 else -1.0
        bar_bottom = BASE_HEIGHT + HUB_HEIGHT
        low, high = bar_bottom + TIP + TIP_CLEARANCE, bar_bottom + 2 * BAR_HALF[2] + TIP - MIN_PAD_OVERLAP
        hub = to_world(self.pose, (0.0, side * HANDLE_Y, (low + high) / 2))
        bar_yaw = self.pose[2] + joint_position(world, self.tap, self.variation)
        yaw = math.degrees(bar_yaw) + 90.0  # close across the bar
        yaw = (yaw + 90.0) % 180.0 - 90.0
        yield Keyframe.from_euler(hub + (0.0, 0.0, 0.08), down(yaw), True, True)
        yield Keyframe.from_euler(hub, down(yaw), False, False)
        yield Keyframe.from_euler(hub, down(yaw + TURN_DEG), False, False)
        yield Keyframe.from_euler(hub, down(yaw + TURN_DEG), True, False)
