"""``slide_block_to_color_target``: "slide the block onto the green square".

A cube sits at the centre of four flat squares (green, blue, pink, yellow) laid out around it
on the scene's axes, ``SPREAD`` from its centre; the scene is placed and turned at random.
Variation v slides the block onto the square of colour v (PerAct's four variations). Success,
read from the physics: the block's centre lies inside that square, shrunk by ``MARGIN``. The
expert pushes with the closed fingertips: it lowers the hand behind the block on the line
through the target, pushes straight, and pushes again from wherever the block ended up.
"""

from __future__ import annotations

import math

import numpy as np

from ...objects import Design, box
from ..keyframe import Keyframe
from ..scene import COLORS
from .base import RLBenchTask, down

TARGET_COLORS = ("green", "blue", "pink", "yellow")
TARGET_RGB = {"green": COLORS["lime"], "blue": COLORS["blue"], "pink": (1.0, 0.55, 0.75, 1.0),
              "yellow": COLORS["yellow"]}
SIZE = 0.05  # cube side
SQUARE_HALF = 0.05
MARGIN = 0.01
SPREAD = 0.15  # target centres from the block's start
PUSH_HEIGHT = 0.025  # TCP height while pushing (fingertips 1.5 cm above the table)
BEHIND = SIZE / 2 + 0.01 + 0.02  # start of a push: this far behind the block's centre
CENTRE_X, CENTRE_Y = (0.42, 0.58), (-0.15, 0.15)  # where the block starts


class SlideBlockToColorTarget(RLBenchTask):
    name = "slide_block_to_color_target"
    variation_count = len(TARGET_COLORS)

    def build(self, world, rng, variation):
        x, y = float(rng.uniform(*CENTRE_X)), float(rng.uniform(*CENTRE_Y))
        yaw = float(rng.uniform(-math.pi, math.pi))
        self.targets = []
        for k, name in enumerate(TARGET_COLORS):
            a = yaw + k * math.pi / 2
            tx, ty = x + SPREAD * math.cos(a), y + SPREAD * math.sin(a)
            square = Design(f"{name} target", (box((SQUARE_HALF, SQUARE_HALF, 0.0005), collide=False),),
                            TARGET_RGB[name], fixed=True, color_name=name)
            self.targets.append(world.add(square, (tx, ty), a, z=0.0006, role="fixture"))
        h = SIZE / 2
        self.block = world.add(Design("block", (box((h, h, h)),), COLORS["red"], symmetry=math.pi / 2),
                               (x, y), yaw + float(rng.uniform(-0.3, 0.3)))
        self.target = self.targets[variation]
        color = TARGET_COLORS[variation]
        return [f"push the block to the {color} area", f"slide the block onto the {color} square",
                f"push the block until it is sitting on top of the {color} target",
                f"slide the block towards the {color} plane",
                f"cover the {color} target with the block by pushing the block in its direction"]

    def _offset(self, world) -> np.ndarray:
        """The block's centre in the target square's frame (m)."""
        tx, ty, ta = world.xy_yaw(self.target)
        bx, by, _ = world.xy_yaw(self.block)
        c, s = math.cos(ta), math.sin(ta)
        return np.array([c * (bx - tx) + s * (by - ty), -s * (bx - tx) + c * (by - ty)])

    def success(self, world, gripper):
        return bool(np.all(np.abs(self._offset(world)) < SQUARE_HALF - MARGIN))

    def expert(self, world, gripper, rng):
        while not self.success(world, gripper):
            bx, by, _ = world.xy_yaw(self.block)
            tx, ty, _ = world.xy_yaw(self.target)
            d = np.array([tx - bx, ty - by])
            dist = float(np.linalg.norm(d))
            u = d / max(dist, 1e-9)
            yaw = math.degrees(math.atan2(u[1], u[0]))
            start = np.array([bx, by]) - u * BEHIND
            end = np.array([tx, ty]) - u * (BEHIND - 0.015)
            yield Keyframe.from_euler((*start, PUSH_HEIGHT), down(yaw), False, True)
            yield Keyframe.from_euler((*end, PUSH_HEIGHT), down(yaw), False, False)
