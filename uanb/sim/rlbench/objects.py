"""Procedural RLBench-style bodies: a chest of drawers, and the small movable things of the tasks.

Everything is built from the boxes and cylinders of :mod:`uanb.sim.objects`; articulated
bodies go through :func:`uanb.sim.rlbench.scene.add_articulated`. Every body is authored in its
own frame with z up from the table; a cabinet's front faces its −x axis (towards the robot at
yaw 0), and its drawers slide out along −x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..objects import Design, box
from ..world import Body, World
from .scene import WOOD, Link, add_articulated, joint_position, link_pose

# -- the chest of drawers (open_drawer, put_item_in_drawer) ---------------------------------
DRAWERS = ("bottom", "middle", "top")
CAB_DEPTH, CAB_WIDTH = 0.28, 0.30
PANEL = 0.01  # carcass panel thickness
DRAWER_HEIGHT = 0.13  # opening of each drawer
DRAWER_TRAVEL = 0.22
HANDLE_STANDOFF = 0.035  # bar centre in front of the drawer front
HANDLE_HALF = (0.006, 0.05, 0.006)  # the bar: thin along x and z, 10 cm along y
HANDLE_COLOR = (0.25, 0.25, 0.27, 1.0)
DRAWER_COLOR = (0.78, 0.62, 0.42, 1.0)
INNER_DEPTH, INNER_WIDTH, INNER_HEIGHT = 0.24, CAB_WIDTH - 2 * PANEL - 0.02, 0.08
FRONT_THICKNESS = 0.015


def _drawer_bottom(k: int) -> float:
    """z of the bottom of drawer k's opening in the carcass."""
    return 2 * PANEL + k * (DRAWER_HEIGHT + PANEL)


CAB_HEIGHT = _drawer_bottom(len(DRAWERS)) + PANEL


@dataclass
class Cabinet:
    """A built chest of drawers: its body, pose and the geometry the tasks ask about."""

    body: Body
    x: float
    y: float
    yaw: float

    @property
    def front(self) -> np.ndarray:
        """Unit vector out of the cabinet's front (the direction a drawer opens)."""
        return np.array([-math.cos(self.yaw), -math.sin(self.yaw), 0.0])

    def opening(self, world: World, k: int) -> float:
        """How far drawer k is out (m)."""
        return joint_position(world, self.body, k)

    def handle(self, world: World, k: int) -> np.ndarray:
        """World position of the centre of drawer k's handle bar, now."""
        pos, quat = link_pose(world, self.body, k)
        rot = np.asarray(world.client.getMatrixFromQuaternion(quat.tolist())).reshape(3, 3)
        return pos + rot @ np.array([-(INNER_DEPTH / 2 + FRONT_THICKNESS + HANDLE_STANDOFF), 0.0, 0.0])

    def inside(self, world: World, k: int, point) -> bool:
        """True when a world point lies inside drawer k's box (above its floor, below its rim)."""
        pos, quat = link_pose(world, self.body, k)
        rot = np.asarray(world.client.getMatrixFromQuaternion(quat.tolist())).reshape(3, 3)
        u = rot.T @ (np.asarray(point, dtype=np.float64) - pos)
        return bool(abs(u[0]) < INNER_DEPTH / 2 and abs(u[1]) < INNER_WIDTH / 2
                    and -INNER_HEIGHT / 2 < u[2] < INNER_HEIGHT / 2 + 0.02)

    def drawer_point(self, world: World, k: int, depth_from_front: float, height: float = 0.0) -> np.ndarray:
        """A world point inside drawer k, ``depth_from_front`` behind its front panel."""
        pos, quat = link_pose(world, self.body, k)
        rot = np.asarray(world.client.getMatrixFromQuaternion(quat.tolist())).reshape(3, 3)
        local = np.array([-INNER_DEPTH / 2 + depth_from_front, 0.0, -INNER_HEIGHT / 2 + height])
        return pos + rot @ local

    @property
    def top_height(self) -> float:
        return CAB_HEIGHT


def add_cabinet(world: World, xy, yaw: float) -> Cabinet:
    """A 30 cm wide, 28 cm deep chest of three drawers whose front faces its −x axis."""
    hd, hw = CAB_DEPTH / 2, CAB_WIDTH / 2
    parts = [box((hd, hw, PANEL), (0, 0, PANEL)),  # plinth
             box((hd, hw, PANEL / 2), (0, 0, CAB_HEIGHT - PANEL / 2)),  # top
             box((hd, PANEL / 2, CAB_HEIGHT / 2), (0, hw - PANEL / 2, CAB_HEIGHT / 2)),
             box((hd, PANEL / 2, CAB_HEIGHT / 2), (0, -hw + PANEL / 2, CAB_HEIGHT / 2)),
             box((PANEL / 2, hw, CAB_HEIGHT / 2), (hd - PANEL / 2, 0, CAB_HEIGHT / 2))]  # back
    parts += [box((hd, hw, PANEL / 2), (0, 0, _drawer_bottom(k) - PANEL / 2)) for k in range(1, len(DRAWERS))]
    carcass = Design("cabinet", tuple(parts), WOOD, fixed=True)
    links = []
    ix, iw, ih = INNER_DEPTH / 2, INNER_WIDTH / 2, INNER_HEIGHT / 2
    for k, name in enumerate(DRAWERS):
        front_x = -ix - FRONT_THICKNESS / 2
        bar_x = -ix - FRONT_THICKNESS - HANDLE_STANDOFF
        drawer_parts = (
            box((ix, iw, 0.004), (0, 0, -ih)),  # floor
            box((ix, 0.004, ih), (0, iw, 0)), box((ix, 0.004, ih), (0, -iw, 0)),  # sides
            box((0.004, iw, ih), (ix, 0, 0)),  # back
            box((FRONT_THICKNESS / 2, CAB_WIDTH / 2 - PANEL - 0.003, DRAWER_HEIGHT / 2 - 0.004),
                (front_x, 0, (DRAWER_HEIGHT - INNER_HEIGHT) / 2 - 0.012)),  # front panel
            box(HANDLE_HALF, (bar_x, 0, 0), color=HANDLE_COLOR),  # bar
            box((HANDLE_STANDOFF / 2, 0.006, 0.006), (-ix - FRONT_THICKNESS - HANDLE_STANDOFF / 2, 0.044, 0),
                color=HANDLE_COLOR),
            box((HANDLE_STANDOFF / 2, 0.006, 0.006), (-ix - FRONT_THICKNESS - HANDLE_STANDOFF / 2, -0.044, 0),
                color=HANDLE_COLOR),
        )
        centre_x = -hd + FRONT_THICKNESS + ix + 0.004  # closed: the front panel flush with the carcass
        centre_z = _drawer_bottom(k) + 0.012 + ih
        links.append(Link(f"{name} drawer", drawer_parts, (centre_x, 0.0, centre_z), joint="prismatic",
                          axis=(-1.0, 0.0, 0.0), limits=(0.0, DRAWER_TRAVEL), mass=0.4, damping=2.0,
                          friction=0.3, color=DRAWER_COLOR))
    body = add_articulated(world, carcass, tuple(links), xy, yaw)
    return Cabinet(body, float(xy[0]), float(xy[1]), float(yaw))


def cube_design(name: str, size: float, color, mass: float | None = None) -> Design:
    h = size / 2
    return Design(name, (box((h, h, h)),), color, mass=mass, symmetry=math.pi / 2)
