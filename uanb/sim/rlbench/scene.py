"""What the RLBench-style tasks share: RLBench's colours, spawn boundaries, articulated bodies.

* :data:`COLORS` — RLBench's twenty named colours (``rlbench.const.colors``), in its order,
  so a variation index means the same colour as in RLBench.
* :class:`Spawner` — RLBench's ``SpawnBoundary``: uniform poses in a rectangle, at least
  ``min_distance`` apart (footprint to footprint), drawn from the episode's scene generator.
* :func:`add_articulated` — a procedurally built multibody (a fixed base and links on
  prismatic or revolute joints) made of the same :class:`~uanb.sim.objects.Part` primitives as
  every other body, with joint limits, damping and optional springs; it is registered in the
  world like a body from :meth:`World.add`. (RLBench's drawers, buttons and taps are
  CoppeliaSim models; the kit generates them.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from ..objects import Design, Part
from ..world import Body, World, quat_yaw, shape_arrays

Rgba = tuple[float, float, float, float]

_RLBENCH_COLORS = (
    ("red", (1.0, 0.0, 0.0)), ("maroon", (0.5, 0.0, 0.0)), ("lime", (0.0, 1.0, 0.0)),
    ("green", (0.0, 0.5, 0.0)), ("blue", (0.0, 0.0, 1.0)), ("navy", (0.0, 0.0, 0.5)),
    ("yellow", (1.0, 1.0, 0.0)), ("cyan", (0.0, 1.0, 1.0)), ("magenta", (1.0, 0.0, 1.0)),
    ("silver", (0.75, 0.75, 0.75)), ("gray", (0.5, 0.5, 0.5)), ("orange", (1.0, 0.5, 0.0)),
    ("olive", (0.5, 0.5, 0.0)), ("purple", (0.5, 0.0, 0.5)), ("teal", (0.0, 0.5, 0.5)),
    ("azure", (0.0, 0.5, 1.0)), ("violet", (0.5, 0.0, 1.0)), ("rose", (1.0, 0.0, 0.5)),
    ("black", (0.0, 0.0, 0.0)), ("white", (1.0, 1.0, 1.0)),
)
COLORS: dict[str, Rgba] = {name: (*rgb, 1.0) for name, rgb in _RLBENCH_COLORS}
COLOR_NAMES: tuple[str, ...] = tuple(COLORS)
WOOD: Rgba = (0.62, 0.45, 0.3, 1.0)
METAL: Rgba = (0.55, 0.56, 0.6, 1.0)
DARK: Rgba = (0.15, 0.15, 0.17, 1.0)


def other_colors(index: int, n: int, rng: np.random.Generator, names=COLOR_NAMES) -> list[str]:
    """``n`` distinct colour names other than ``names[index]`` (RLBench's distractor colours)."""
    choices = [i for i in range(len(names)) if i != index]
    return [names[i] for i in rng.choice(choices, size=n, replace=False)]


@dataclass
class Spawner:
    """Uniform (x, y, yaw) in a rectangle, footprints at least ``min_distance`` apart."""

    rng: np.random.Generator
    x_range: tuple[float, float] = (0.3, 0.7)
    y_range: tuple[float, float] = (-0.3, 0.3)
    yaw_range: tuple[float, float] = (-math.pi, math.pi)
    tries: int = 2000
    taken: list[tuple[float, float, float]] = field(default_factory=list)

    def sample(self, radius: float, min_distance: float = 0.02, yaw_range=None) -> tuple[float, float, float]:
        lo_yaw, hi_yaw = self.yaw_range if yaw_range is None else yaw_range
        for _ in range(self.tries):
            x = float(self.rng.uniform(self.x_range[0] + radius, self.x_range[1] - radius))
            y = float(self.rng.uniform(self.y_range[0] + radius, self.y_range[1] - radius))
            yaw = float(self.rng.uniform(lo_yaw, hi_yaw))
            if all(math.hypot(x - ox, y - oy) >= radius + r + min_distance for ox, oy, r in self.taken):
                self.taken.append((x, y, radius))
                return x, y, yaw
        raise RuntimeError(f"no free pose for a footprint of radius {radius:.3f} m in "
                           f"x {self.x_range}, y {self.y_range}")

    def occupy(self, x: float, y: float, radius: float) -> None:
        self.taken.append((x, y, radius))


@dataclass(frozen=True)
class Link:
    """One moving link: its parts (in the link frame), joint and limits, relative to the base."""

    name: str
    parts: tuple[Part, ...]
    position: tuple[float, float, float]  # joint (and link frame) position in the base frame
    joint: str = "prismatic"  # or "revolute"
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    limits: tuple[float, float] = (0.0, 0.1)
    mass: float = 0.2
    damping: float = 1.0
    friction: float = 0.0  # joint friction force (N or N m), a velocity motor with zero target
    spring: float = 0.0  # force of a position motor pulling the joint back to ``rest``
    rest: float = 0.0
    color: Rgba | None = None


def add_articulated(world: World, design: Design, links: tuple[Link, ...], xy, yaw: float = 0.0,
                    z: float = 0.0, role: str = "fixture") -> Body:
    """Build a fixed-base multibody: ``design`` is the base, ``links`` hang off it."""
    c, ph = world.client, world.physics
    base_col, base_vis = shape_arrays(c, design.parts, design.color)
    cols, viss = zip(*[shape_arrays(c, ln.parts, ln.color or design.color) for ln in links]) if links else ((), ())
    types = {"prismatic": p.JOINT_PRISMATIC, "revolute": p.JOINT_REVOLUTE}
    body_id = c.createMultiBody(
        baseMass=0.0, baseCollisionShapeIndex=base_col, baseVisualShapeIndex=base_vis,
        basePosition=[float(xy[0]), float(xy[1]), float(z)], baseOrientation=quat_yaw(yaw),
        linkMasses=[ln.mass for ln in links], linkCollisionShapeIndices=list(cols),
        linkVisualShapeIndices=list(viss), linkPositions=[list(ln.position) for ln in links],
        linkOrientations=[[0, 0, 0, 1]] * len(links), linkInertialFramePositions=[[0, 0, 0]] * len(links),
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(links), linkParentIndices=[0] * len(links),
        linkJointTypes=[types[ln.joint] for ln in links], linkJointAxis=[list(ln.axis) for ln in links],
        useMaximalCoordinates=False)
    c.changeDynamics(body_id, -1, lateralFriction=ph.lateral_friction, restitution=ph.restitution)
    for j, ln in enumerate(links):
        c.changeDynamics(body_id, j, lateralFriction=ph.lateral_friction, restitution=ph.restitution,
                         jointLowerLimit=ln.limits[0], jointUpperLimit=ln.limits[1], jointDamping=ln.damping,
                         linearDamping=0.0, angularDamping=0.0)
        c.resetJointState(body_id, j, ln.rest)
        if ln.spring > 0:
            c.setJointMotorControl2(body_id, j, p.POSITION_CONTROL, targetPosition=ln.rest, force=ln.spring)
        else:
            c.setJointMotorControl2(body_id, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=ln.friction)
    return world.register(Body(body_id, design, role, design.box_points()))


def joint_position(world: World, body: Body, joint: int) -> float:
    return float(world.client.getJointState(body.id, joint)[0])


def set_link_color(world: World, body: Body, link: int, rgba: Rgba) -> None:
    """Recolour one link of a body (every visual shape of it)."""
    world.client.changeVisualShape(body.id, link, rgbaColor=list(rgba))


def link_pose(world: World, body: Body, link: int) -> tuple[np.ndarray, np.ndarray]:
    """(position, quaternion) of a link's frame in the world."""
    state = world.client.getLinkState(body.id, link, computeForwardKinematics=True)
    return np.asarray(state[4]), np.asarray(state[5])


def to_world(xy_yaw_z, local) -> np.ndarray:
    """A point given in a (x, y, yaw, z)-placed body's frame, in world coordinates."""
    x, y, yaw, z = xy_yaw_z
    lx, ly, lz = local
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * lx - s * ly, y + s * lx + c * ly, z + lz])
