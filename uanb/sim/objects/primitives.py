"""Generic shape builders: every body of the kit is a compound of boxes, cylinders and spheres.

Lengths in metres, angles in radians, masses in kg. Nothing is loaded from disk. A
:class:`Design` is a plain description (parts in the body frame, colour, mass, yaw symmetry);
:meth:`uanb.sim.world.World.add` turns it into a pybullet body. Designs are authored around
their footprint's centre and re-centred on their centre of mass (:func:`centred`), because
pybullet reports a body's pose at its centre of mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .palette import COLORS, Rgba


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
# Blocks

BLOCK_SIZE = 0.04


def block(color_name: str, size: float = BLOCK_SIZE, mass: float | None = None,
          tags: tuple[str, ...] = ()) -> Design:
    """A cube of side ``size`` (Ravens' stacking block is 4 cm); yaw symmetry π/2."""
    h = size / 2
    return Design(f"{color_name} block", (box((h, h, h)),), COLORS[color_name], mass=mass,
                  symmetry=math.pi / 2, color_name=color_name, tags=tags)
