"""Put five planar shapes into the matching holes of a kit, one per step (CLIPort's
``assembling-kits-seq``): "put the {color} {shape} in the {shape} hole".

Twenty procedurally built shapes (:data:`uanb.sim.objects.KIT_SHAPES`); training scenes use
the first fourteen, every other split the six held-out shapes, so test shapes are never seen
in training (Ravens' split). As in Ravens the holes are drawn on a flat board: an object
counts as placed when its pose matches the hole's (xy 1 cm, yaw 15° modulo its symmetry).
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import MappingProxyType

from ..objects import HOLE_COLOR, KIT_COLOR, KIT_SHAPES, TEST_SHAPES, TRAIN_SHAPES, Design, box, kit_shape
from .base import INSTRUCTION_COLORS, Goal, Task

N_OBJECTS = 5
MAX_STEPS = 5
KIT_SIZE = (0.28, 0.2, 0.005)  # the board's extents (m)
#: hole centres in the board's frame (m)
KIT_HOLES = ((-0.09, 0.045), (0.0, 0.045), (0.09, 0.045), (-0.045, -0.045), (0.045, -0.045))


def kit_board() -> Design:
    """The fixed kit board (28 × 20 × 0.5 cm)."""
    hx, hy, hz = (v / 2 for v in KIT_SIZE)
    return Design("kit", (box((hx, hy, hz), (0, 0, hz)),), KIT_COLOR, fixed=True)


def kit_hole(shape: str, scale: float = 1.0) -> Design:
    """The dark, visual-only outline of ``shape`` drawn on the kit (no collision, as in Ravens)."""
    solid = kit_shape(shape, "gray", scale)
    parts = tuple(replace(pt, size=pt.size[:-1] + (0.0005,), collide=False,
                          position=(pt.position[0], pt.position[1], 0.0)) for pt in solid.parts)
    return Design(f"{shape} hole", parts, HOLE_COLOR, fixed=True, symmetry=solid.symmetry, tags=(shape,))


class AssemblingKitsSeq(Task):
    """Five shapes into five holes; five goals of 1/5; at most 5 steps."""

    max_steps = MAX_STEPS
    done_text = "done assembling kit."
    templates = (("put the {color} {shape} in the {shape} hole", ("color", "shape")),)
    slot_values = MappingProxyType({"color": INSTRUCTION_COLORS, "shape": KIT_SHAPES})

    def __init__(self, name: str, colors: str = "seen", **kw) -> None:
        super().__init__(name, **kw)
        self.colors = colors

    def build(self, world, rng, mode) -> None:
        board = kit_board()
        kit, (kx, ky, kyaw) = self.place_fixture(world, board, rng, radius=math.hypot(*KIT_SIZE[:2]) / 2)
        pool = TRAIN_SHAPES if mode == "train" else TEST_SHAPES
        shapes = [pool[i] for i in rng.choice(len(pool), N_OBJECTS, replace=False)]
        names = list(self.color_names(mode))
        colors = [names[i] for i in rng.choice(len(names), N_OBJECTS, replace=False)]
        c, s = math.cos(kyaw), math.sin(kyaw)
        targets = []
        for (u, v), shape in zip(KIT_HOLES, shapes):
            yaw = float(rng.uniform(0, 2 * math.pi))
            x, y = kx + c * u - s * v, ky + s * u + c * v
            world.add(kit_hole(shape), (x, y), yaw, z=KIT_SIZE[2] + 0.0005)
            targets.append((x, y, yaw))
        for k in range(N_OBJECTS):
            body = self.add_object(world, kit_shape(shapes[k], colors[k]), rng)
            self.goals.append(Goal([body], [targets[k]], 1 / N_OBJECTS,
                                   self.say(color=colors[k], shape=shapes[k])))
