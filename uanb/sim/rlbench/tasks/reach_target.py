"""``reach_target`` (RLBench; not one of PerAct's 18): touch the sphere of the named colour.

Three spheres float in a box of air in front of the robot, at least 20 cm apart: the target,
of variation ``v``'s colour (one of RLBench's 20), and two distractors of other colours. They
have no collision, as in RLBench. Success: the TCP within one sphere radius of the target's
centre. The expert moves there in one keyframe.
"""

from __future__ import annotations

import numpy as np

from ...objects import Design, sphere
from ..keyframe import Keyframe
from ..scene import COLOR_NAMES, COLORS, Spawner, other_colors
from .base import RLBenchTask, down

RADIUS = 0.025
X_RANGE, Y_RANGE, Z_RANGE = (0.25, 0.7), (-0.3, 0.3), (0.05, 0.45)
MIN_DISTANCE = 0.2  # between sphere centres (RLBench: 0.2)


class ReachTarget(RLBenchTask):
    name = "reach_target"
    variation_count = len(COLOR_NAMES)

    def build(self, world, rng, variation):
        color = COLOR_NAMES[variation]
        spawner = Spawner(rng, X_RANGE, Y_RANGE)
        self.target = None
        for k, name in enumerate([color, *other_colors(variation, 2, rng)]):
            x, y, _ = spawner.sample(0.0, MIN_DISTANCE)
            z = float(rng.uniform(*Z_RANGE))
            design = Design(f"{name} sphere", (sphere(RADIUS, collide=False),), COLORS[name], fixed=True,
                            color_name=name)
            body = world.add(design, (x, y), z=z, role="fixture")
            if k == 0:
                self.target = body
        return [f"reach the {color} target", f"touch the {color} ball with the panda gripper",
                f"reach the {color} sphere"]

    def success(self, world, gripper):
        return float(np.linalg.norm(gripper.pose()[0] - world.pose(self.target)[0])) < RADIUS

    def expert(self, world, gripper, rng):
        yield Keyframe.from_euler(world.pose(self.target)[0], down(0.0), True, True)
