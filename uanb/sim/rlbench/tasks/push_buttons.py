"""``push_buttons``: "push the maroon button, then push the green button".

Three buttons stand on the table, at least 10 cm apart: a coloured base and a red plunger on a
spring (a prismatic joint pulled up by a force-limited motor). Variation v pushes the first
1 + v mod 3 of them, in order, with the colours of RLBench's (v // 3)-th ordered triple of its
18 button colours; the buttons not to be pushed get other colours. Success, read from the
joints: each button to push went down by at least ``PRESSED`` (RLBench's 3 mm), in the given
order (a button pressed out of turn does not count until the ones before it are done).
The expert closes the gripper above each button and presses it with the fingertips.
"""

from __future__ import annotations

import itertools

from ...objects import Design, box, cylinder
from ..keyframe import Keyframe
from ..scene import COLORS, Link, Spawner, add_articulated, joint_position, set_link_color
from .base import TIP, RLBenchTask, down

BUTTON_COLORS = ("maroon", "green", "blue", "navy", "yellow", "cyan", "magenta", "silver", "gray",
                 "orange", "olive", "purple", "teal", "azure", "violet", "rose", "black", "white")
PERMUTATIONS = list(itertools.permutations(BUTTON_COLORS, 3))
MAX_VARIATIONS = 50
BASE_HALF, BASE_HEIGHT = 0.035, 0.03
PLUNGER_RADIUS, PLUNGER_HEIGHT, TRAVEL = 0.02, 0.02, 0.015
PRESSED = 0.003  # m of plunger travel that counts as pushed (RLBench: 3 mm)
SPRING = 4.0  # N pulling each plunger back up
PRESS_DEPTH = 0.01  # the expert's fingertips go this far below the plunger's resting top
X_RANGE, Y_RANGE = (0.3, 0.7), (-0.3, 0.3)


def button(color: str) -> tuple[Design, tuple[Link, ...]]:
    base = Design(f"{color} button", (box((BASE_HALF, BASE_HALF, BASE_HEIGHT / 2), (0, 0, BASE_HEIGHT / 2)),),
                  COLORS[color], fixed=True, color_name=color)
    plunger = Link("plunger", (cylinder(PLUNGER_RADIUS, PLUNGER_HEIGHT / 2),),
                   (0.0, 0.0, BASE_HEIGHT + PLUNGER_HEIGHT / 2 - 0.005), joint="prismatic", axis=(0, 0, 1),
                   limits=(-TRAVEL, 0.0), mass=0.02, damping=0.5, spring=SPRING, color=COLORS["red"])
    return base, (plunger,)


class PushButtons(RLBenchTask):
    name = "push_buttons"
    variation_count = min(len(PERMUTATIONS) * 3, MAX_VARIATIONS)

    def build(self, world, rng, variation):
        names = list(PERMUTATIONS[variation // 3])
        self.n = 1 + variation % 3
        spare = [c for c in BUTTON_COLORS if c not in names[:self.n]]
        for k in range(self.n, 3):
            names[k] = spare[int(rng.integers(len(spare)))]
            spare.remove(names[k])
        spawner = Spawner(rng, X_RANGE, Y_RANGE)
        self.buttons = []
        for name in names:
            x, y, yaw = spawner.sample(BASE_HALF * 1.42, 0.1)
            design, links = button(name)
            self.buttons.append(add_articulated(world, design, links, (x, y), yaw))
        self.done = 0
        first, rest = names[0], names[1:self.n]
        push = f"push the {first} button" + "".join(f", then push the {c} button" for c in rest)
        press = f"press the {first} button" + "".join(f", then press the {c} button" for c in rest)
        base = f"push down the button with the {first} base" + "".join(f", then the {c} one" for c in rest)
        return [push, press, base]

    def on_step(self, world):
        while self.done < self.n and joint_position(world, self.buttons[self.done], 0) <= -PRESSED:
            set_link_color(world, self.buttons[self.done], 0, COLORS["lime"])  # RLBench lights it green
            self.done += 1

    def success(self, world, gripper):
        return self.done >= self.n

    def expert(self, world, gripper, rng):
        while self.done < self.n:
            x, y, yaw = world.xy_yaw(self.buttons[self.done])
            top = BASE_HEIGHT + PLUNGER_HEIGHT - 0.005
            yield Keyframe.from_euler((x, y, top + TIP + 0.05), down(0.0), False, True)
            yield Keyframe.from_euler((x, y, top + TIP - PRESS_DEPTH), down(0.0), False, False)
