"""``put_item_in_drawer``: "put the block away in the top drawer".

The chest of drawers of ``open_drawer``, closed, with a cube on top of it. Variation v puts the
cube into drawer v (bottom, middle, top). Success, read from the physics: the cube's centre lies
inside that drawer's box. The expert opens the drawer as in ``open_drawer``, picks the cube off
the top, turns it so the hand's long side runs along the cabinet's front, and lowers it into
the part of the drawer that is out of the carcass.
"""

from __future__ import annotations

import math

from ..objects import DRAWERS, cube_design
from ..scene import COLORS
from .base import RLBenchTask, body_yaw, grasp_height, grasp_yaw, held_offset, top_grasp, top_place
from .open_drawer import place_cabinet, pull_drawer

SIZE = 0.04  # the item: a cube
PULL = 0.2
DROP = 0.01
FLOOR = 0.004  # drawer floor half thickness


class PutItemInDrawer(RLBenchTask):
    name = "put_item_in_drawer"
    variation_count = len(DRAWERS)

    def build(self, world, rng, variation):
        self.cabinet, x, y, yaw = place_cabinet(world, rng)
        offset = rng.uniform(-0.06, 0.06, size=2)
        c, s = math.cos(yaw), math.sin(yaw)
        ix, iy = x + c * offset[0] - s * offset[1], y + s * offset[0] + c * offset[1]
        self.item = world.add(cube_design("item", SIZE, COLORS["red"]), (ix, iy), float(rng.uniform(-math.pi, math.pi)),
                              z=self.cabinet.top_height + SIZE / 2 + 1e-4)
        option = DRAWERS[variation]
        return [f"put item in {option} drawer", f"put the block away in the {option} drawer",
                f"open the {option} drawer and place the block inside of it",
                f"leave the block in the {option} drawer"]

    def success(self, world, gripper):
        return self.cabinet.inside(world, self.variation, world.pose(self.item)[0])

    def expert(self, world, gripper, rng):
        k = self.variation
        if self.cabinet.opening(world, k) < PULL - 0.02:
            yield from pull_drawer(world, self.cabinet, k, PULL)
        x, y, _ = world.pose(self.item)[0]
        yield from top_grasp((x, y, grasp_height(world, self.item)), grasp_yaw(body_yaw(world, self.item), "x", 90.0))
        exposed = self.cabinet.opening(world, k)
        centre = self.cabinet.drawer_point(world, k, exposed / 2, FLOOR + SIZE / 2 + DROP)
        yield from top_place(centre + held_offset(world, gripper, self.item), grasp_yaw(self.cabinet.yaw, "y", 180.0))
