"""Stack six blocks into a pyramid on a three-pad stand, bottom row first (CLIPort's
``stack-block-pyramid-seq``): "put the {pick} block on {place}", one block per step."""

from __future__ import annotations

import math
from types import MappingProxyType

from ..objects import BROWNS, Design, block, box
from .base import INSTRUCTION_COLORS, Goal, Task

N_BLOCKS = 6
MAX_STEPS = 12
#: block centres in the stand's frame: bottom row on the pads, then two, then one
PLACES = ((0.0, -0.05), (0.0, 0.0), (0.0, 0.05), (0.0, -0.025), (0.0, 0.025), (0.0, 0.0))
PAD_NAMES = ("the lightest brown block", "the middle brown block", "the darkest brown block")


def pyramid_stand() -> Design:
    """Ravens' 3-pad stand (5 × 15 cm): lightest, middle and darkest brown pads along y."""
    pads = tuple(box((0.025, 0.025, 0.005), (0.0, y, 0.005), color=BROWNS[shade])
                 for y, shade in zip((-0.05, 0.0, 0.05), ("lightest", "middle", "darkest")))
    return Design("stand", pads, BROWNS["middle"], fixed=True)


class StackBlockPyramidSeq(Task):
    """Six blocks of 4 cm onto the stand; six goals of 1/6; at most 12 steps."""

    max_steps = MAX_STEPS
    done_text = "done stacking block pyramid."
    templates = (
        ("put the {color} block on {pad}", ("color", "pad")),  # the bottom row, onto the pads
        ("put the {color} block on the {color2} and {color3} blocks", ("color", "color2", "color3")),
    )
    slot_values = MappingProxyType({"color": INSTRUCTION_COLORS, "color2": INSTRUCTION_COLORS,
                                    "color3": INSTRUCTION_COLORS, "pad": PAD_NAMES})

    def __init__(self, name: str, colors: str = "seen", **kw) -> None:
        super().__init__(name, **kw)
        self.colors = colors

    def build(self, world, rng, mode) -> None:
        stand, (sx, sy, syaw) = self.place_fixture(world, pyramid_stand(), rng, radius=0.085)
        names = list(self.color_names(mode))
        rng.shuffle(names)
        blocks = [self.add_object(world, block(c), rng) for c in names[:N_BLOCKS]]
        c, s = math.cos(syaw), math.sin(syaw)
        targets = [(sx + c * u - s * v, sy + s * u + c * v, syaw) for u, v in PLACES]
        below = [(names[0], names[1]), (names[1], names[2]), (names[3], names[4])]
        texts = [self.say(0, color=names[k], pad=PAD_NAMES[k]) for k in range(3)]
        texts += [self.say(1, color=names[k], color2=a, color3=b) for k, (a, b) in zip(range(3, 6), below)]
        for k in range(N_BLOCKS):
            self.goals.append(Goal([blocks[k]], [targets[k]], 1 / N_BLOCKS, texts[k]))
