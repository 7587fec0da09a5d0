"""Colours of the Ravens-style scenes: RGBA tuples with channels in [0, 1].

Colours are Ravens' (Tableau) palette; CLIPort's colour split is :data:`SEEN_COLORS`
(training) and :data:`UNSEEN_COLORS` (evaluation of the ``-unseen-colors`` tasks: three
training colours plus four never seen in training).
"""

from __future__ import annotations

Rgba = tuple[float, float, float, float]


def rgb(r: int, g: int, b: int) -> Rgba:
    """An opaque colour from 0–255 channels."""
    return (r / 255.0, g / 255.0, b / 255.0, 1.0)


COLORS: dict[str, Rgba] = {
    "blue": rgb(78, 121, 167), "red": rgb(255, 87, 89), "green": rgb(89, 169, 79),
    "orange": rgb(242, 142, 43), "yellow": rgb(237, 201, 72), "purple": rgb(176, 122, 161),
    "pink": rgb(255, 157, 167), "cyan": rgb(118, 183, 178), "brown": rgb(156, 117, 95),
    "white": rgb(255, 255, 255), "gray": rgb(186, 176, 172),
}
SEEN_COLORS: tuple[str, ...] = ("blue", "red", "green", "yellow", "brown", "gray", "cyan")
UNSEEN_COLORS: tuple[str, ...] = ("blue", "red", "green", "orange", "purple", "pink", "white")
NEW_COLORS: tuple[str, ...] = tuple(c for c in UNSEEN_COLORS if c not in SEEN_COLORS)

BROWNS: dict[str, Rgba] = {  # the stands' pads: "lightest/middle/darkest brown"
    "lightest": rgb(214, 178, 130), "middle": rgb(160, 118, 78), "darkest": rgb(98, 66, 42),
}
TABLE_COLOR: Rgba = rgb(62, 62, 68)
KIT_COLOR: Rgba = rgb(222, 222, 214)
HOLE_COLOR: Rgba = rgb(40, 40, 44)
CONTAINER_COLOR: Rgba = rgb(150, 105, 65)
