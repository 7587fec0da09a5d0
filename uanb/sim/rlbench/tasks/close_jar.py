"""``close_jar``: "close the azure jar".

Two jars stand on the table with a lid beside them; variation v closes the jar of colour v (one
of RLBench's 20; the other jar gets another colour). Success, read from the physics: the lid
rests on top of that jar — its centre within ``ON_TOP`` of the jar's axis and at most 2 cm above
its rim — and the gripper holds nothing. RLBench's demonstrations screw the lid on; the kit's
lid has no thread, so the expert lowers it onto the jar and lets go (the success condition is
RLBench's: the lid detected on the jar, nothing grasped).
"""

from __future__ import annotations

import math

import numpy as np

from ...objects import Design, cylinder
from ..scene import COLOR_NAMES, COLORS, METAL, Spawner, other_colors
from .base import RLBenchTask, grasp_height, held_offset, top_grasp, top_place

JAR_RADIUS, JAR_HEIGHT = 0.03, 0.08
LID_RADIUS, LID_HEIGHT = 0.032, 0.025
ON_TOP = 0.015
DROP = 0.005
X_RANGE, Y_RANGE = (0.3, 0.7), (-0.25, 0.25)


def jar(color: str) -> Design:
    body = cylinder(JAR_RADIUS, JAR_HEIGHT / 2 - 0.005, (0, 0, JAR_HEIGHT / 2 - 0.005))
    neck = cylinder(JAR_RADIUS * 0.8, 0.005, (0, 0, JAR_HEIGHT - 0.005), color=(0.9, 0.9, 0.92, 1.0))
    return Design(f"{color} jar", (body, neck), COLORS[color], fixed=True, symmetry=0.0, color_name=color)


def lid() -> Design:
    return Design("lid", (cylinder(LID_RADIUS, LID_HEIGHT / 2),), METAL, symmetry=0.0)


class CloseJar(RLBenchTask):
    name = "close_jar"
    variation_count = len(COLOR_NAMES)

    def build(self, world, rng, variation):
        color = COLOR_NAMES[variation]
        (other,) = other_colors(variation, 1, rng)
        spawner = Spawner(rng, X_RANGE, Y_RANGE)
        colors = [color, other] if variation % 2 == 0 else [other, color]
        jars = [world.add(jar(c), spawner.sample(JAR_RADIUS, 0.08)[:2]) for c in colors]
        self.jar = jars[variation % 2]
        self.lid = world.add(lid(), spawner.sample(LID_RADIUS, 0.08)[:2])
        return [f"close the {color} jar", f"screw on the {color} jar lid",
                f"grasping the lid, lift it from the table and use it to seal the {color} jar",
                f"pick up the lid from the table and put it on the {color} jar"]

    def success(self, world, gripper):
        lid_pos, jar_pos = world.pose(self.lid)[0], world.pose(self.jar)[0]
        above = lid_pos[2] - LID_HEIGHT / 2 - JAR_HEIGHT
        return bool(math.hypot(*(lid_pos[:2] - jar_pos[:2])) < ON_TOP and -0.005 < above < 0.02
                    and gripper.held() is None)

    def expert(self, world, gripper, rng):
        while not self.success(world, gripper):
            if gripper.held() is not self.lid:
                x, y, _ = world.pose(self.lid)[0]
                yield from top_grasp((x, y, grasp_height(world, self.lid)), 0.0)
                continue
            jar_pos = world.pose(self.jar)[0]
            centre = np.array([jar_pos[0], jar_pos[1], JAR_HEIGHT + LID_HEIGHT / 2 + DROP])
            yield from top_place(centre + held_offset(world, gripper, self.lid), 0.0)
