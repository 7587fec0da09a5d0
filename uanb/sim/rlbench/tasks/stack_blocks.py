"""``stack_blocks``: "place three of the blue cubes on top of each other".

Four cubes of the variation's colour and four distractor cubes of one other colour lie on the
table with a flat target square; variation v stacks 2 + v mod 3 cubes of colour v // 3 (RLBench:
20 colours × {2, 3, 4} = 60 variations). Success, read from the physics: that many cubes of the
colour rest with their centres within ``ZONE_RADIUS`` of the square's centre — closer than half
a cube, so they can only be there stacked — and the gripper holds nothing. The expert picks the
nearest loose cube across two faces, and lowers it onto the current top of the stack.
"""

from __future__ import annotations

import math

import numpy as np

from ...objects import Design, box
from ..scene import COLOR_NAMES, COLORS, Spawner, other_colors
from .base import RLBenchTask, body_yaw, grasp_height, grasp_yaw, held_offset, top_grasp, top_place

SIZE = 0.045  # cube side (m)
N_TARGET, N_DISTRACTORS = 4, 4
PLANE_HALF = 0.04
ZONE_RADIUS = 0.022  # < SIZE / 2: two cubes side by side cannot both be inside
DROP = 0.005  # release this far above the stack
X_RANGE, Y_RANGE = (0.28, 0.72), (-0.3, 0.3)
WORDS = {2: "two", 3: "three", 4: "four"}


def cube(color: str) -> Design:
    h = SIZE / 2
    return Design(f"{color} cube", (box((h, h, h)),), COLORS[color], symmetry=math.pi / 2, color_name=color)


class StackBlocks(RLBenchTask):
    name = "stack_blocks"
    variation_count = len(COLOR_NAMES) * 3

    def build(self, world, rng, variation):
        color, self.n = COLOR_NAMES[variation // 3], 2 + variation % 3
        (other,) = other_colors(variation // 3, 1, rng)
        spawner = Spawner(rng, X_RANGE, Y_RANGE)
        x, y, yaw = spawner.sample(PLANE_HALF * 1.42, 0.03)
        plane = Design("target plane", (box((PLANE_HALF, PLANE_HALF, 0.0005), collide=False),),
                       (0.1, 0.6, 0.3, 1.0), fixed=True)
        self.plane = world.add(plane, (x, y), yaw, z=0.0006, role="fixture")
        self.targets, self.distractors = [], []
        for k in range(N_TARGET + N_DISTRACTORS):
            x, y, yaw = spawner.sample(SIZE * 0.71, 0.03)
            body = world.add(cube(color if k < N_TARGET else other), (x, y), yaw)
            (self.targets if k < N_TARGET else self.distractors).append(body)
        w = WORDS[self.n]
        return [f"stack {w} {color} blocks", f"place {w} of the {color} cubes on top of each other",
                f"pick up and set down {w} {color} blocks on top of each other",
                f"build a tall tower out of {w} {color} cubes",
                f"arrange {w} {color} blocks in a vertical stack on the table top",
                f"set {w} {color} cubes on top of each other"]

    def _stacked(self, world) -> list:
        cx, cy, _ = world.xy_yaw(self.plane)
        inside = [b for b in self.targets if math.hypot(*(world.pose(b)[0][:2] - (cx, cy))) < ZONE_RADIUS]
        return sorted(inside, key=lambda b: world.pose(b)[0][2])

    def success(self, world, gripper):
        return len(self._stacked(world)) >= self.n and gripper.held() is None

    def expert(self, world, gripper, rng):
        while len(self._stacked(world)) < self.n:
            stack = self._stacked(world)
            loose = [b for b in self.targets if b not in stack]
            tcp = gripper.pose()[0]
            body = min(loose, key=lambda b: float(np.linalg.norm(world.pose(b)[0][:2] - tcp[:2])))
            x, y, _ = world.pose(body)[0]
            yield from top_grasp((x, y, grasp_height(world, body)), grasp_yaw(body_yaw(world, body), "x", 90.0))
            if stack:
                top = world.pose(stack[-1])[0]
                centre = np.array([top[0], top[1], top[2] + SIZE + DROP])
                yaw = grasp_yaw(body_yaw(world, stack[-1]), "x", 90.0)
            else:
                x, y, yaw_rad = world.xy_yaw(self.plane)
                centre = np.array([x, y, SIZE / 2 + DROP])
                yaw = grasp_yaw(yaw_rad, "x", 90.0)
            yield from top_place(centre + held_offset(world, gripper, body), yaw)
