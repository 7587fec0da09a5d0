"""The named object catalogue: distractor cubes, the kit's twenty planar shapes and the
household-like stand-ins for Google Scanned Objects. Lengths in metres, masses in kg.

Shapes shared by several tasks live here; a fixture used by one task only (the kit board,
the stands, the bowl, the packing box) lives in that task's module in :mod:`uanb.sim.tasks`.
"""

from __future__ import annotations

import math
from dataclasses import replace

from .palette import COLORS, rgb
from .primitives import Design, Part, block, box, centred, cylinder, ring_parts, sphere

# ---------------------------------------------------------------------------------------
# Distractors

DISTRACTOR_SIZE = 0.01


def distractor_cube(color_name: str, mass: float) -> Design:
    """The authors' distractor: a 1 cm cube of a task object's colour, in no goal."""
    return block(color_name, DISTRACTOR_SIZE, mass=mass, tags=("distractor",))


# ---------------------------------------------------------------------------------------
# The kit's ~20 planar shapes (extruded outlines built from boxes and cylinders)

SHAPE_THICKNESS = 0.01
STROKE = 0.012  # stroke width of the letters (≈ 4 pixels)


def _s(h_x: float, h_y: float, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> Part:
    return box((h_x, h_y, SHAPE_THICKNESS / 2), (x, y, 0.0), yaw)


def _c(r: float, x: float = 0.0, y: float = 0.0) -> Part:
    return cylinder(r, SHAPE_THICKNESS / 2, (x, y, 0.0))


def _bar(x0: float, y0: float, x1: float, y1: float, w: float = STROKE) -> Part:
    """A stroke of width ``w`` from (x0, y0) to (x1, y1), ends squared off."""
    length = math.hypot(x1 - x0, y1 - y0)
    return _s(w / 2, length / 2 + w / 2, (x0 + x1) / 2, (y0 + y1) / 2,
              math.atan2(y1 - y0, x1 - x0) - math.pi / 2)


def _shape_parts() -> dict[str, tuple[tuple[Part, ...], float]]:
    w, pi = STROKE, math.pi
    hx_r = 0.024 * math.sqrt(3) / 2
    return {
        # training shapes (Ravens: shapes 0-13)
        "square": ((_s(0.02, 0.02),), pi / 2),
        "rectangle": ((_s(0.026, 0.013),), pi),
        "circle": ((_c(0.022),), 0.0),
        "plus": ((_s(0.025, w / 2 + 0.001), _s(w / 2 + 0.001, 0.025)), pi / 2),
        "letter T": ((_s(0.025, w / 2, 0, 0.019), _s(w / 2, 0.019, 0, -0.0055)), 2 * pi),
        "letter L": ((_s(w / 2, 0.025, -0.012, 0), _s(0.0175, w / 2, 0.0, -0.019)), 2 * pi),
        "letter H": ((_s(w / 2, 0.025, -0.017, 0), _s(w / 2, 0.025, 0.017, 0), _s(0.017, w / 2)), pi),
        "letter V": ((_bar(-0.017, 0.024, 0.0, -0.022), _bar(0.017, 0.024, 0.0, -0.022)), 2 * pi),
        "heart": ((_s(0.0145, 0.0145, 0, -0.004, pi / 4), _c(0.0103, -0.0103, 0.0063),
                   _c(0.0103, 0.0103, 0.0063)), 2 * pi),
        "letter E": ((_s(w / 2, 0.025, -0.015, 0), _s(0.018, w / 2 - 0.0005, 0.003, 0.019),
                      _s(0.015, w / 2 - 0.0005, 0.0, 0.0), _s(0.018, w / 2 - 0.0005, 0.003, -0.019)), 2 * pi),
        "letter U": ((_s(w / 2, 0.025, -0.017, 0), _s(w / 2, 0.025, 0.017, 0),
                      _s(0.023, w / 2, 0, -0.019)), 2 * pi),
        "letter C": (tuple(ring_parts(0.012, 0.024, SHAPE_THICKNESS / 2, 10, start=pi / 4,
                                      span=1.5 * pi)), 2 * pi),
        "hexagon": ((_s(0.012, hx_r), _s(0.012, hx_r, yaw=pi / 3), _s(0.012, hx_r, yaw=2 * pi / 3)), pi / 3),
        "letter X": ((_bar(-0.013, 0.023, 0.013, -0.023), _bar(0.013, 0.023, -0.013, -0.023)), pi),
        # test shapes (Ravens: shapes 14-19), never seen in training
        "ring": (tuple(ring_parts(0.011, 0.024, SHAPE_THICKNESS / 2, 10)), 0.0),
        "flower": ((_c(0.011),) + tuple(_c(0.009, 0.015 * math.cos(2 * pi * k / 5 + pi / 2),
                                           0.015 * math.sin(2 * pi * k / 5 + pi / 2)) for k in range(5)),
                   2 * pi / 5),
        "letter A": ((_bar(-0.018, -0.024, 0.0, 0.022), _bar(0.018, -0.024, 0.0, 0.022),
                      _s(0.012, w / 2 - 0.001, 0, -0.006)), 2 * pi),
        "letter M": ((_s(w / 2, 0.025, -0.019, 0), _s(w / 2, 0.025, 0.019, 0),
                      _bar(-0.016, 0.021, 0.0, 0.0), _bar(0.016, 0.021, 0.0, 0.0)), 2 * pi),
        "letter Z": ((_s(0.022, w / 2, 0, 0.019), _s(0.022, w / 2, 0, -0.019),
                      _bar(0.015, 0.017, -0.015, -0.017)), pi),
        "letter N": ((_s(w / 2, 0.025, -0.017, 0), _s(w / 2, 0.025, 0.017, 0),
                      _bar(-0.015, 0.02, 0.015, -0.02)), pi),
    }


_SHAPES = _shape_parts()
KIT_SHAPES: tuple[str, ...] = tuple(_SHAPES)
TRAIN_SHAPES: tuple[str, ...] = KIT_SHAPES[:14]
TEST_SHAPES: tuple[str, ...] = KIT_SHAPES[14:]
SHAPE_SYMMETRY: dict[str, float] = {name: sym for name, (_, sym) in _SHAPES.items()}


def _scaled(part: Part, scale: float) -> Part:
    size = tuple(v * scale for v in part.size)
    return replace(part, size=size, position=tuple(v * scale for v in part.position))


def kit_shape(shape: str, color_name: str, scale: float = 1.0, tags: tuple[str, ...] = ()) -> Design:
    """A movable planar shape (1 cm thick, about 5 cm across at scale 1)."""
    parts, symmetry = _SHAPES[shape]
    design = Design(f"{color_name} {shape}", tuple(_scaled(pt, scale) for pt in parts),
                    COLORS[color_name], symmetry=symmetry, color_name=color_name, tags=(shape, *tags))
    return centred(design)


# ---------------------------------------------------------------------------------------
# Named household-like objects for packing (stand-ins for Google Scanned Objects)

def _household() -> dict[str, Design]:
    def d(name, parts, channels, symmetry=math.pi):
        return centred(Design(name, tuple(parts), rgb(*channels), symmetry=symmetry, color_name=name,
                              tags=("household",)))

    wheel = (math.pi / 2, 0.0, 0.0)
    return {o.name: o for o in (
        d("soap bar", [box((0.04, 0.025, 0.0125))], (200, 222, 240)),
        d("tin can", [cylinder(0.033, 0.035)], (170, 172, 178), 0.0),
        d("mug", [cylinder(0.033, 0.04), box((0.008, 0.006, 0.025), (0.039, 0, 0.0))], (205, 60, 60), 2 * math.pi),
        d("book", [box((0.05, 0.035, 0.01))], (40, 70, 140)),
        d("rubber duck", [cylinder(0.028, 0.018), sphere(0.017, (0.016, 0, 0.03)),
                          box((0.008, 0.006, 0.003), (0.036, 0, 0.03))], (245, 215, 40), 2 * math.pi),
        d("sponge", [box((0.045, 0.03, 0.015))], (110, 190, 90)),
        d("eraser", [box((0.03, 0.012, 0.008))], (240, 150, 180)),
        d("die", [box((0.0125, 0.0125, 0.0125))], (245, 245, 245), math.pi / 2),
        d("hockey puck", [cylinder(0.038, 0.0125)], (25, 25, 28), 0.0),
        d("toy car", [box((0.045, 0.022, 0.012), (0, 0, 0.018)), box((0.022, 0.018, 0.008), (-0.005, 0, 0.036))]
          + [cylinder(0.01, 0.004, (x, y, 0.01), wheel) for x in (-0.028, 0.028) for y in (-0.024, 0.024)],
          (60, 110, 200)),
        d("donut", ring_parts(0.012, 0.036, 0.0125, 10), (205, 140, 70), 0.0),
        d("remote control", [box((0.05, 0.022, 0.01))], (70, 70, 78)),
        d("candle", [cylinder(0.024, 0.03)], (240, 232, 200), 0.0),
        d("tissue pack", [box((0.045, 0.028, 0.018)), box((0.03, 0.004, 0.001), (0, 0, 0.019))], (150, 210, 220)),
    )}


HOUSEHOLD: dict[str, Design] = _household()
HOUSEHOLD_NAMES: tuple[str, ...] = tuple(HOUSEHOLD)


def household(name: str) -> Design:
    """The named household-like object ``name`` (one of :data:`HOUSEHOLD_NAMES`)."""
    try:
        return HOUSEHOLD[name]
    except KeyError:
        raise ValueError(f"unknown object {name!r}; known: {', '.join(HOUSEHOLD_NAMES)}") from None
