"""Put every block of one colour into bowls of another colour (CLIPort's
``put-block-in-bowl``): "put the {pick} blocks in a {place} bowl", with distractor blocks and
bowls of other colours. One goal over all such blocks; a block counts when it is within 5 cm
of a distinct bowl's centre."""

from __future__ import annotations

from types import MappingProxyType

from ..objects import COLORS, Design, block, cylinder, ring_parts
from .base import INSTRUCTION_COLORS, Goal, Task

BOWL_EPS = 0.05
MAX_DISTRACTORS = 6


def bowl(color_name: str, radius: float = 0.06, height: float = 0.04) -> Design:
    """A fixed bowl of 12 cm diameter (radius and height in m): a floor disc and a wall of 15 segments."""
    floor = cylinder(radius, 0.0025, (0, 0, 0.0025))
    wall = ring_parts(radius - 0.006, radius, height / 2, segments=15, z=height / 2)
    return Design(f"{color_name} bowl", (floor, *wall), COLORS[color_name], fixed=True,
                  symmetry=0.0, color_name=color_name)


class PutBlockInBowl(Task):
    """1–3 bowls, 1–n_bowls blocks; one goal worth 1; at most n_blocks + 1 steps."""

    done_text = "done placing blocks in bowls."
    templates = (("put the {color} blocks in a {color2} bowl", ("color", "color2")),)
    slot_values = MappingProxyType({"color": INSTRUCTION_COLORS, "color2": INSTRUCTION_COLORS})

    def __init__(self, name: str, colors: str = "seen", **kw) -> None:
        super().__init__(name, **kw)
        self.colors = colors

    def build(self, world, rng, mode) -> None:
        n_bowls = int(rng.integers(1, 4))
        n_blocks = int(rng.integers(1, n_bowls + 1))
        names = list(self.color_names(mode))
        pick, place = (names[i] for i in rng.choice(len(names), 2, replace=False))
        bowls = [self.place_fixture(world, bowl(place), rng)[1] for _ in range(n_bowls)]
        blocks = [self.add_object(world, block(pick), rng) for _ in range(n_blocks)]
        self.goals.append(Goal(blocks, [(x, y, 0.0) for x, y, _ in bowls], 1.0,
                               self.say(color=pick, color2=place), pos_eps=BOWL_EPS))
        self.max_steps = n_blocks + 1  # one mistake allowed, as in CLIPort
        others = [c for c in COLORS if c not in (pick, place)]
        for _ in range(MAX_DISTRACTORS):
            color = others[int(rng.integers(len(others)))]
            if rng.random() > 0.5:
                self.add_object(world, block(color), rng)
            else:
                self.place_fixture(world, bowl(color), rng)
