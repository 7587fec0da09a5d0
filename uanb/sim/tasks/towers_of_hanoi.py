"""Solve a three-ring tower of Hanoi on a three-rod stand, one move per step (CLIPort's
``towers-of-hanoi-seq``): "move the {color} ring to the {rod}". The seven moves of the
optimal solution are the seven goals; a ring counts when it is within 1 cm of its rod."""

from __future__ import annotations

import math
from types import MappingProxyType

from ..objects import BROWNS, COLORS, Design, box, cylinder, rgb, ring_parts
from .base import INSTRUCTION_COLORS, Goal, Task

N_RINGS = 3
MAX_STEPS = 14

HANOI_ROD_Y = (-0.12, 0.0, 0.12)  # rod positions along the stand (m)
HANOI_ROD_NAMES = ("lighter brown side", "middle of the stand", "darker brown side")
HANOI_BASE_TOP = 0.01  # height of the base's top (m)


def hanoi_stand(rod_radius: float = 0.006, rod_height: float = 0.06) -> Design:
    """A 12 × 36 cm base with three rods; its ends are lighter and darker brown."""
    t = HANOI_BASE_TOP / 2
    parts = [box((0.06, 0.06, t), (0, y, t), color=BROWNS[s])
             for y, s in zip(HANOI_ROD_Y, ("lightest", "middle", "darkest"))]
    parts += [cylinder(rod_radius, rod_height / 2, (0, y, HANOI_BASE_TOP + rod_height / 2),
                       color=rgb(120, 90, 60)) for y in HANOI_ROD_Y]
    return Design("hanoi stand", tuple(parts), BROWNS["middle"], fixed=True)


HANOI_RING_OUTER = (0.028, 0.035, 0.042)  # outer radii (m), smallest (ring 0) to largest
HANOI_RING_INNER = 0.0125
HANOI_RING_THICKNESS = 0.015


def hanoi_ring(index: int, color_name: str) -> Design:
    """Ring ``index`` (0 = smallest) of the towers: an annulus 1.5 cm thick around a 12.5 mm hole."""
    parts = ring_parts(HANOI_RING_INNER, HANOI_RING_OUTER[index], HANOI_RING_THICKNESS / 2,
                       segments=10)
    return Design(f"{color_name} ring", tuple(parts), COLORS[color_name], symmetry=0.0,
                  color_name=color_name)


def hanoi_moves(n: int, source: int = 0, target: int = 2, spare: int = 1) -> list[tuple[int, int, int]]:
    """The optimal moves (ring, from rod, to rod) moving rings 0..n-1 (0 smallest)."""
    if n == 0:
        return []
    return (hanoi_moves(n - 1, source, spare, target) + [(n - 1, source, target)]
            + hanoi_moves(n - 1, spare, target, source))


class TowersOfHanoiSeq(Task):
    """Three rings from the lighter to the darker side; seven goals of 1/7; 14 steps."""

    max_steps = MAX_STEPS
    done_text = "solved towers of hanoi."
    templates = (("move the {color} ring to the {rod}", ("color", "rod")),)
    slot_values = MappingProxyType({"color": INSTRUCTION_COLORS, "rod": HANOI_ROD_NAMES})

    def __init__(self, name: str, colors: str = "seen", **kw) -> None:
        super().__init__(name, **kw)
        self.colors = colors

    def build(self, world, rng, mode) -> None:
        stand, (sx, sy, syaw) = self.place_fixture(world, hanoi_stand(), rng, radius=0.19)
        c, s = math.cos(syaw), math.sin(syaw)
        rods = [(sx - s * v, sy + c * v) for v in HANOI_ROD_Y]
        names = list(self.color_names(mode))
        colors = [names[i] for i in rng.choice(len(names), N_RINGS, replace=False)]
        rings = []
        for i in reversed(range(N_RINGS)):  # largest first, at the bottom of rod 0
            level = N_RINGS - 1 - i
            z = HANOI_BASE_TOP + HANOI_RING_THICKNESS * (level + 0.5) + 1e-4
            rings.append(world.add(hanoi_ring(i, colors[i]), rods[0], syaw, z=z))
        rings.reverse()
        self.objects.extend(rings)
        moves = hanoi_moves(N_RINGS)
        for ring, _, to in moves:
            self.goals.append(Goal([rings[ring]], [(*rods[to], 0.0)], 1 / len(moves),
                                   self.say(color=colors[ring], rod=HANOI_ROD_NAMES[to])))
