"""Procedural objects: every body of the kit is a compound of boxes, cylinders and spheres.

Nothing is loaded from disk. A :class:`Design` is a plain description (parts in the body
frame, colour, mass, yaw symmetry); :meth:`uanb.sim.world.World.add` turns it into a pybullet
body. Designs are authored around their footprint's centre and re-centred on their centre of
mass (:func:`centred`), because pybullet reports a body's pose at its centre of mass.

Colours are Ravens' (Tableau) palette; CLIPort's colour split is :data:`SEEN_COLORS`
(training) and :data:`UNSEEN_COLORS` (evaluation of the ``-unseen-colors`` tasks: three
training colours plus four never seen in training).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

Rgba = tuple[float, float, float, float]


def _rgb(r: int, g: int, b: int) -> Rgba:
    return (r / 255.0, g / 255.0, b / 255.0, 1.0)


COLORS: dict[str, Rgba] = {
    "blue": _rgb(78, 121, 167), "red": _rgb(255, 87, 89), "green": _rgb(89, 169, 79),
    "orange": _rgb(242, 142, 43), "yellow": _rgb(237, 201, 72), "purple": _rgb(176, 122, 161),
    "pink": _rgb(255, 157, 167), "cyan": _rgb(118, 183, 178), "brown": _rgb(156, 117, 95),
    "white": _rgb(255, 255, 255), "gray": _rgb(186, 176, 172),
}
SEEN_COLORS: tuple[str, ...] = ("blue", "red", "green", "yellow", "brown", "gray", "cyan")
UNSEEN_COLORS: tuple[str, ...] = ("blue", "red", "green", "orange", "purple", "pink", "white")
NEW_COLORS: tuple[str, ...] = tuple(c for c in UNSEEN_COLORS if c not in SEEN_COLORS)

BROWNS: dict[str, Rgba] = {  # the stands' pads: "lightest/middle/darkest brown"
    "lightest": _rgb(214, 178, 130), "middle": _rgb(160, 118, 78), "darkest": _rgb(98, 66, 42),
}
TABLE_COLOR: Rgba = _rgb(62, 62, 68)
KIT_COLOR: Rgba = _rgb(222, 222, 214)
HOLE_COLOR: Rgba = _rgb(40, 40, 44)
CONTAINER_COLOR: Rgba = _rgb(150, 105, 65)


@dataclass(frozen=True)
class Part:
    """One primitive in the body frame.

    ``size``: box half extents (hx, hy, hz); cylinder (radius, half height), axis along the
    part's z; sphere (radius,). ``rpy``: roll, pitch, yaw of the part (rad).
    """

    shape: str
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: Rgba | None = None  # None: the design's colour
    collide: bool = True

    @property
    def volume(self) -> float:
        if self.shape == "box":
            return 8.0 * self.size[0] * self.size[1] * self.size[2]
        if self.shape == "cylinder":
            return math.pi * self.size[0] ** 2 * 2.0 * self.size[1]
        return 4.0 / 3.0 * math.pi * self.size[0] ** 3

    def corners(self) -> np.ndarray:
        """(8, 3) corners of the part's bounding box, in the body frame."""
        if self.shape == "box":
            h = np.asarray(self.size, dtype=np.float64)
        elif self.shape == "cylinder":
            h = np.array([self.size[0], self.size[0], self.size[1]])
        else:
            h = np.full(3, self.size[0])
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return signs * h @ _rotation(self.rpy).T + np.asarray(self.position)


def _rotation(rpy: tuple[float, float, float]) -> np.ndarray:
    r, p_, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p_), math.sin(p_), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


MAX_PARTS = 16  # pybullet's visual shape arrays hold at most 16 shapes


@dataclass(frozen=True)
class Design:
    """What to build: parts, colour, mass (None: density × volume), yaw symmetry.

    ``symmetry`` is the yaw period used by pose matching (Ravens' convention): 2π means no
    symmetry, π/2 a square, 0 "any yaw matches" (circles, rings).
    """

    name: str
    parts: tuple[Part, ...]
    color: Rgba = (1.0, 1.0, 1.0, 1.0)
    fixed: bool = False
    mass: float | None = None
    symmetry: float = 2 * math.pi
    color_name: str = ""
    tags: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not 1 <= len(self.parts) <= MAX_PARTS:
            raise ValueError(f"design {self.name!r} has {len(self.parts)} parts; 1 to {MAX_PARTS} allowed")

    @property
    def volume(self) -> float:
        return sum(part.volume for part in self.parts if part.collide)

    def bounds(self) -> np.ndarray:
        """(2, 3) min/max corner of the design's bounding box in the body frame."""
        corners = np.concatenate([part.corners() for part in self.parts])
        return np.stack([corners.min(axis=0), corners.max(axis=0)])

    @property
    def bottom(self) -> float:
        """Height of the body origin above its lowest point."""
        return float(-self.bounds()[0, 2])

    @property
    def radius(self) -> float:
        """Footprint radius: the largest horizontal distance of a part corner from the origin."""
        reach = []
        for part in self.parts:
            upright = part.shape == "sphere" or (part.shape == "cylinder" and part.rpy[:2] == (0.0, 0.0))
            if upright:
                reach.append(math.hypot(*part.position[:2]) + part.size[0])
            else:
                corners = part.corners()
                reach.append(float(np.max(np.hypot(corners[:, 0], corners[:, 1]))))
        return float(max(reach))

    def box_points(self, spacing: float = 0.01) -> np.ndarray:
        """(3, n) points on a grid filling the bounding box (Ravens' zone-match points)."""
        lo, hi = self.bounds()
        axes = [np.arange(lo[k] + spacing / 2, hi[k], spacing) if hi[k] - lo[k] > spacing
                else np.array([(lo[k] + hi[k]) / 2]) for k in range(3)]
        grid = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.reshape(-1) for g in grid])


def centred(design: Design) -> Design:
    """The same design with its origin moved to the (volume-weighted) centre of mass."""
    parts = [pt for pt in design.parts if pt.collide] or list(design.parts)
    weights = np.array([pt.volume for pt in parts])
    com = (np.array([pt.position for pt in parts]) * weights[:, None]).sum(0) / weights.sum()
    shifted = tuple(replace(pt, position=tuple(float(v) for v in np.asarray(pt.position) - com))
                    for pt in design.parts)
    return replace(design, parts=shifted)


def box(half: tuple[float, float, float], at=(0.0, 0.0, 0.0), yaw: float = 0.0, **kw) -> Part:
    return Part("box", tuple(half), tuple(at), (0.0, 0.0, yaw), **kw)


def cylinder(radius: float, half_height: float, at=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), **kw) -> Part:
    return Part("cylinder", (radius, half_height), tuple(at), tuple(rpy), **kw)


def sphere(radius: float, at=(0.0, 0.0, 0.0), **kw) -> Part:
    return Part("sphere", (radius,), tuple(at), **kw)


def ring_parts(r_in: float, r_out: float, half_height: float, segments: int = 16,
               z: float = 0.0, start: float = 0.0, span: float = 2 * math.pi, **kw) -> list[Part]:
    """An annulus (or an arc of it) from ``segments`` boxes tangent to the mid circle."""
    r_mid, width = (r_in + r_out) / 2, r_out - r_in
    full = math.isclose(span, 2 * math.pi)
    n = segments if full else max(1, round(segments * span / (2 * math.pi)))
    step = span / n
    half_len = r_out * math.tan(step / 2) * 1.02
    out = []
    for k in range(n):
        a = start + (k + 0.5) * step
        out.append(box((width / 2, half_len, half_height), (r_mid * math.cos(a), r_mid * math.sin(a), z),
                       yaw=a, **kw))
    return out


# ---------------------------------------------------------------------------------------
# Blocks, distractors, bowls, stands, containers

BLOCK_SIZE = 0.04
DISTRACTOR_SIZE = 0.01


def block(color_name: str, size: float = BLOCK_SIZE, mass: float | None = None,
          tags: tuple[str, ...] = ()) -> Design:
    """A cube of side ``size`` (Ravens' stacking block is 4 cm); yaw symmetry π/2."""
    h = size / 2
    return Design(f"{color_name} block", (box((h, h, h)),), COLORS[color_name], mass=mass,
                  symmetry=math.pi / 2, color_name=color_name, tags=tags)


def distractor_cube(color_name: str, mass: float) -> Design:
    """The authors' distractor: a 1 cm cube of a task object's colour, in no goal."""
    return block(color_name, DISTRACTOR_SIZE, mass=mass, tags=("distractor",))


def bowl(color_name: str, radius: float = 0.06, height: float = 0.04) -> Design:
    """A fixed bowl of 12 cm diameter: a floor disc and a wall of 15 segments."""
    floor = cylinder(radius, 0.0025, (0, 0, 0.0025))
    wall = ring_parts(radius - 0.006, radius, height / 2, segments=15, z=height / 2)
    return Design(f"{color_name} bowl", (floor, *wall), COLORS[color_name], fixed=True,
                  symmetry=0.0, color_name=color_name)


def pyramid_stand() -> Design:
    """Ravens' 3-pad stand (5 × 15 cm): lightest, middle and darkest brown pads along y."""
    pads = tuple(box((0.025, 0.025, 0.005), (0.0, y, 0.005), color=BROWNS[shade])
                 for y, shade in zip((-0.05, 0.0, 0.05), ("lightest", "middle", "darkest")))
    return Design("stand", pads, BROWNS["middle"], fixed=True)


def container(inner_x: float, inner_y: float, height: float = 0.05, wall: float = 0.01) -> Design:
    """The brown box of the packing tasks: a floor and four walls, open at the top."""
    hx, hy = inner_x / 2 + wall, inner_y / 2 + wall
    parts = (
        box((hx, hy, 0.0025), (0, 0, 0.0025)),
        box((wall / 2, hy, height / 2), (hx - wall / 2, 0, height / 2)),
        box((wall / 2, hy, height / 2), (-hx + wall / 2, 0, height / 2)),
        box((hx, wall / 2, height / 2), (0, hy - wall / 2, height / 2)),
        box((hx, wall / 2, height / 2), (0, -hy + wall / 2, height / 2)),
    )
    return Design("brown box", parts, CONTAINER_COLOR, fixed=True)


HANOI_ROD_Y = (-0.12, 0.0, 0.12)
HANOI_ROD_NAMES = ("lighter brown side", "middle of the stand", "darker brown side")
HANOI_BASE_TOP = 0.01


def hanoi_stand(rod_radius: float = 0.006, rod_height: float = 0.06) -> Design:
    """A 12 × 36 cm base with three rods; its ends are lighter and darker brown."""
    t = HANOI_BASE_TOP / 2
    parts = [box((0.06, 0.06, t), (0, y, t), color=BROWNS[s])
             for y, s in zip(HANOI_ROD_Y, ("lightest", "middle", "darkest"))]
    parts += [cylinder(rod_radius, rod_height / 2, (0, y, HANOI_BASE_TOP + rod_height / 2),
                       color=_rgb(120, 90, 60)) for y in HANOI_ROD_Y]
    return Design("hanoi stand", tuple(parts), BROWNS["middle"], fixed=True)


HANOI_RING_OUTER = (0.028, 0.035, 0.042)  # smallest (ring 0) to largest
HANOI_RING_INNER = 0.0125
HANOI_RING_THICKNESS = 0.015


def hanoi_ring(index: int, color_name: str) -> Design:
    """Ring ``index`` (0 = smallest) of the towers: an annulus 1.5 cm thick around a 12.5 mm hole."""
    parts = ring_parts(HANOI_RING_INNER, HANOI_RING_OUTER[index], HANOI_RING_THICKNESS / 2,
                       segments=10)
    return Design(f"{color_name} ring", tuple(parts), COLORS[color_name], symmetry=0.0,
                  color_name=color_name)


# ---------------------------------------------------------------------------------------
# The kit and its ~20 planar shapes (extruded outlines built from boxes and cylinders)

KIT_SIZE = (0.28, 0.2, 0.005)
KIT_HOLES = ((-0.09, 0.045), (0.0, 0.045), (0.09, 0.045), (-0.045, -0.045), (0.045, -0.045))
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


# ---------------------------------------------------------------------------------------
# Named household-like objects for packing (stand-ins for Google Scanned Objects)

def _household() -> dict[str, Design]:
    def d(name, parts, rgb, symmetry=math.pi):
        return centred(Design(name, tuple(parts), _rgb(*rgb), symmetry=symmetry, color_name=name,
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
