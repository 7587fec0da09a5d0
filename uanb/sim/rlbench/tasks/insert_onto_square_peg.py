"""``insert_onto_square_peg``: "put the ring on the teal spoke".

A stand with three square spokes, and a square ring lying beside it. Variation v puts the ring
onto the spoke of colour v (one of RLBench's 20); the chosen spoke is drawn at random and the
other two get other colours. Success, read from the physics: the ring has slid down the spoke —
its centre within ``ON_PEG`` of the spoke's axis and below the spoke's top. The expert grasps
one side of the ring across its bar, carries it above the spoke and lowers it straight down.
"""

from __future__ import annotations

import math

import numpy as np

from ...objects import Design, box
from ..keyframe import euler_of
from ..scene import COLOR_NAMES, COLORS, WOOD, other_colors, to_world
from .base import RLBenchTask, body_yaw, grasp_height, grasp_yaw, held_offset, top_grasp, top_place

PEG_HALF, PEG_HEIGHT = 0.0125, 0.09
PEG_SPACING = 0.1
BASE_HALF, BASE_HEIGHT = (0.05, 0.16), 0.02
RING_HOLE, RING_BAR, RING_HEIGHT = 0.045, 0.015, 0.02  # inner side, bar width, thickness
ON_PEG = 0.015
RELEASE_BELOW_TOP = 0.03  # the expert lets go with the ring this far down the spoke
STAND_X, STAND_Y = (0.55, 0.65), (-0.2, 0.0)
RING_X, RING_Y = (0.3, 0.45), (0.05, 0.3)


def stand(colors: list[str]) -> Design:
    parts = [box((*BASE_HALF, BASE_HEIGHT / 2), (0, 0, BASE_HEIGHT / 2), color=WOOD)]
    for k, c in enumerate(colors):
        parts.append(box((PEG_HALF, PEG_HALF, PEG_HEIGHT / 2), (0, (k - 1) * PEG_SPACING, BASE_HEIGHT + PEG_HEIGHT / 2),
                         color=COLORS[c]))
    return Design("square pegs", tuple(parts), WOOD, fixed=True)


def square_ring() -> Design:
    a = RING_HOLE / 2 + RING_BAR / 2  # bar centre from the ring's centre
    half = RING_HOLE / 2 + RING_BAR
    h = RING_HEIGHT / 2
    parts = (box((RING_BAR / 2, half, h), (a, 0, 0)), box((RING_BAR / 2, half, h), (-a, 0, 0)),
             box((RING_HOLE / 2, RING_BAR / 2, h), (0, a, 0)), box((RING_HOLE / 2, RING_BAR / 2, h), (0, -a, 0)))
    return Design("square ring", parts, (0.9, 0.75, 0.2, 1.0), symmetry=math.pi / 2)


class InsertOntoSquarePeg(RLBenchTask):
    name = "insert_onto_square_peg"
    variation_count = len(COLOR_NAMES)

    def build(self, world, rng, variation):
        chosen = int(rng.integers(3))
        others = other_colors(variation, 2, rng)
        colors = [others.pop() if k != chosen else COLOR_NAMES[variation] for k in range(3)]
        x, y = rng.uniform(*STAND_X), rng.uniform(*STAND_Y)
        yaw = float(rng.uniform(-0.4, 0.4))
        self.stand = world.add(stand(colors), (x, y), yaw)
        self.peg = to_world((x, y, yaw, 0.0), (0.0, (chosen - 1) * PEG_SPACING, BASE_HEIGHT + PEG_HEIGHT))
        self.ring = world.add(square_ring(), (rng.uniform(*RING_X), rng.uniform(*RING_Y)),
                              float(rng.uniform(-math.pi, math.pi)))
        color = COLOR_NAMES[variation]
        return [f"put the ring on the {color} spoke", f"slide the ring onto the {color} colored spoke",
                f"place the ring onto the {color} spoke"]

    def success(self, world, gripper):
        pos = world.pose(self.ring)[0]
        return bool(math.hypot(*(pos[:2] - self.peg[:2])) < ON_PEG and pos[2] < self.peg[2] - RING_HEIGHT)

    def expert(self, world, gripper, rng):
        while not self.success(world, gripper):
            if gripper.held() is not self.ring:
                centre, yaw = world.pose(self.ring)[0], body_yaw(world, self.ring)
                bar = centre + (RING_HOLE / 2 + RING_BAR / 2) * np.array([math.cos(yaw), math.sin(yaw), 0.0])
                bar[2] = grasp_height(world, self.ring)
                yield from top_grasp(bar, grasp_yaw(yaw, "x", 180.0))
                continue
            yaw = float(euler_of(gripper.pose()[1])[2])
            centre = np.array([self.peg[0], self.peg[1], self.peg[2] - RELEASE_BELOW_TOP])
            target = centre + held_offset(world, gripper, self.ring)
            yield from top_place(target, yaw, approach=RELEASE_BELOW_TOP + 0.05)
