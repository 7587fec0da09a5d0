"""Pack named household-like objects into a brown box (CLIPort's
``packing-seen-google-objects-seq`` / ``-group``).

The kit cannot ship Google Scanned Objects, so the objects are procedurally built stand-ins
with names (:data:`uanb.sim.objects.HOUSEHOLD_NAMES`: "tin can", "rubber duck", ...); the
task names say ``packing-seen-objects-*`` for that reason. Success is Ravens' zone match: the
fraction of an object's box points inside the box's footprint.

* ``seq``: "pack the {obj} in the brown box", one object per goal, the rest stay out.
* ``group``: "pack all the {obj} objects in the brown box", 2–3 objects of one kind among
  objects of another kind; one goal worth 1.
"""

from __future__ import annotations

import math
from types import MappingProxyType

from ..objects import CONTAINER_COLOR, HOUSEHOLD_NAMES, Design, box, household
from .base import Goal, Task

N_SEQ_OBJECTS = (3, 6)  # objects on the table: 3..5
CELL = (0.115, 0.085)  # one object's slot in the box (m), fits every named object
WALL = 0.01


def container(inner_x: float, inner_y: float, height: float = 0.05, wall: float = 0.01) -> Design:
    """The brown box (inner size and height in m): a floor and four walls, open at the top."""
    hx, hy = inner_x / 2 + wall, inner_y / 2 + wall
    parts = (
        box((hx, hy, 0.0025), (0, 0, 0.0025)),
        box((wall / 2, hy, height / 2), (hx - wall / 2, 0, height / 2)),
        box((wall / 2, hy, height / 2), (-hx + wall / 2, 0, height / 2)),
        box((hx, wall / 2, height / 2), (0, hy - wall / 2, height / 2)),
        box((hx, wall / 2, height / 2), (0, -hy + wall / 2, height / 2)),
    )
    return Design("brown box", parts, CONTAINER_COLOR, fixed=True)


def _grid(n: int) -> tuple[int, int]:
    return {1: (1, 1), 2: (2, 1), 3: (3, 1), 4: (2, 2), 5: (3, 2), 6: (3, 2)}[n]


class _Packing(Task):
    done_text = "done packing objects."
    slot_values = MappingProxyType({"object": HOUSEHOLD_NAMES})

    def _box(self, world, rng, n_slots: int):
        """The box with ``n_slots`` slots; returns the zone and the slot poses (x, y, yaw)."""
        nx, ny = _grid(n_slots)
        inner = (nx * CELL[0], ny * CELL[1])
        design = container(*inner, wall=WALL)
        box, (bx, by, byaw) = self.place_fixture(world, design, rng)
        c, s = math.cos(byaw), math.sin(byaw)
        slots = []
        for j in range(ny):
            for i in range(nx):
                u = (i + 0.5) * CELL[0] - inner[0] / 2
                v = (j + 0.5) * CELL[1] - inner[1] / 2
                slots.append((bx + c * u - s * v, by + s * u + c * v, byaw))
        order = rng.permutation(len(slots))
        zone = (bx, by, byaw, inner[0] / 2 + WALL, inner[1] / 2 + WALL)
        return zone, [slots[k] for k in order]


class PackingSeenObjectsSeq(_Packing):
    """Pack 1..n−1 of n named objects, named one at a time; goals of 1/k; k + 1 steps."""

    templates = (("pack the {object} in the brown box", ("object",)),)

    def build(self, world, rng, mode) -> None:
        n = int(rng.integers(*N_SEQ_OBJECTS))
        names = [HOUSEHOLD_NAMES[i] for i in rng.choice(len(HOUSEHOLD_NAMES), n, replace=False)]
        k = int(rng.integers(1, n))
        zone, slots = self._box(world, rng, k)
        bodies = [self.add_object(world, household(name), rng) for name in names]
        for body, name, slot in zip(bodies[:k], names, slots):
            self.goals.append(Goal([body], [slot], 1 / k, self.say(object=name),
                                   metric="zone", zone=zone))
        self.max_steps = k + 1


class PackingSeenObjectsGroup(_Packing):
    """Pack the 2–3 objects of one kind, not the 2–3 of another kind; one goal; k + 1 steps."""

    templates = (("pack all the {object} objects in the brown box", ("object",)),)

    def build(self, world, rng, mode) -> None:
        kind, other = (HOUSEHOLD_NAMES[i] for i in rng.choice(len(HOUSEHOLD_NAMES), 2, replace=False))
        k, m = int(rng.integers(2, 4)), int(rng.integers(2, 4))
        zone, slots = self._box(world, rng, k)
        chosen = [self.add_object(world, household(kind), rng) for _ in range(k)]
        for _ in range(m):
            self.add_object(world, household(other), rng)
        self.goals.append(Goal(chosen, slots[:k], 1.0, self.say(object=kind),
                               metric="zone", zone=zone))
        self.max_steps = k + 1
