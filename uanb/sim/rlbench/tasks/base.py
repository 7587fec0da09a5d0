"""What every RLBench-style task shares: variations, descriptions, success, the keyframe expert.

A task file writes four things, as in RLBench's ``Task``:

* :meth:`RLBenchTask.build` — put the scene on the table for variation ``v`` (drawing every
  random choice from the scene generator) and return the variation's descriptions (RLBench's
  ``init_episode`` returns the same list; the environment picks one as the instruction);
* :meth:`RLBenchTask.success` — read from the physics (joint positions, where bodies rest,
  what the gripper holds), never from what the expert did;
* :meth:`RLBenchTask.expert` — a generator of :class:`~uanb.sim.rlbench.keyframe.Keyframe`
  computed from the true state *when each keyframe is asked for*, so the expert adapts to how
  the previous keyframe turned out (RLBench's waypoints, re-planned each time);
* optionally :meth:`RLBenchTask.on_step`, called after every physics step (e.g. to record the
  order in which buttons were pressed).

Helpers below build the expert's usual keyframes (top-down grasps, pre-grasp and pre-place
poses) so that a task file reads like its description.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from ...world import Body, World, yaw_of
from ..geometry import EPISODE_LENGTH
from ..gripper import Gripper
from ..keyframe import Keyframe, euler_of
from ..physics import GRIPPER

APPROACH = 0.08  # m above a grasp or a place for the pre-grasp / pre-place keyframe
TIP = GRIPPER.tip_beyond_tcp  # the fingertips reach this far past the TCP
TIP_CLEARANCE = 0.003
MIN_PAD_OVERLAP = 0.008
MIN_GRASP_HEIGHT = TIP + TIP_CLEARANCE


class RLBenchTask:
    """Base class: subclasses set ``variation_count`` and write build / success / expert."""

    name: str = ""
    variation_count: int = 1
    max_keyframes: int = EPISODE_LENGTH

    def __init__(self, name: str | None = None) -> None:
        self.name = name or self.name
        self.variation = 0

    def build(self, world: World, rng: np.random.Generator, variation: int) -> list[str]:
        raise NotImplementedError

    def success(self, world: World, gripper: Gripper) -> bool:
        raise NotImplementedError

    def is_success(self, world: World, gripper: Gripper) -> bool:
        """Whether the task's success condition holds now: the name both task families share
        (the environment reports it as ``info["success"]``); task files write :meth:`success`."""
        return bool(self.success(world, gripper))

    def expert(self, world: World, gripper: Gripper, rng: np.random.Generator) -> Iterator[Keyframe]:
        raise NotImplementedError

    def on_step(self, world: World) -> None:
        """Called after every physics step of a keyframe (default: nothing)."""

    def reset(self, world: World, rng: np.random.Generator, variation: int) -> list[str]:
        if not 0 <= variation < self.variation_count:
            raise ValueError(f"{self.name}: variation {variation} is outside 0..{self.variation_count - 1}")
        self.variation = int(variation)
        descriptions = self.build(world, rng, self.variation)
        if not descriptions:
            raise RuntimeError(f"{self.name}: build returned no description")
        return descriptions


# -- the expert's keyframes -----------------------------------------------------------------

def down(yaw_deg: float) -> tuple[float, float, float]:
    """Euler angles (degrees) of a gripper pointing straight down, turned by ``yaw_deg``."""
    return (180.0, 0.0, wrap_deg(yaw_deg))


def horizontal_grasp(approach) -> np.ndarray:
    """Euler angles (degrees) of a gripper approaching along the horizontal direction
    ``approach`` with its fingers above and below (closing axis vertical)."""
    z = np.asarray(approach, dtype=np.float64)
    z = np.array([z[0], z[1], 0.0]) / math.hypot(z[0], z[1])
    y = np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    return Rotation.from_matrix(np.stack([x, y, z], axis=1)).as_euler("xyz", degrees=True)


def wrap_deg(angle: float, period: float = 360.0) -> float:
    """``angle`` wrapped into [−period/2, period/2)."""
    return float((angle + period / 2) % period - period / 2)


def grasp_yaw(body_yaw: float, across: str = "x", symmetry_deg: float = 180.0) -> float:
    """Gripper yaw (degrees) that closes across the body's ``across`` axis ("x" or "y").

    With Euler (180°, 0, ψ) the closing axis is (sin ψ, −cos ψ): across the body's x axis (at
    yaw θ) needs ψ = θ + 90°, across its y axis ψ = θ. The hand is symmetric under a half turn
    and a square body under a quarter turn (``symmetry_deg`` = 90), so the smallest equivalent
    yaw is returned; a round body (``symmetry_deg`` = 0) is grasped at yaw 0.
    """
    if symmetry_deg == 0:
        return 0.0
    psi = math.degrees(body_yaw) + (90.0 if across == "x" else 0.0)
    return wrap_deg(psi, 90.0 if symmetry_deg == 90.0 else 180.0)


def body_yaw(world: World, body: Body) -> float:
    return yaw_of(world.pose(body)[1])


def grasp_height(world: World, body: Body) -> float:
    """TCP height for a top-down grasp of ``body``: the middle of the heights that keep the
    fingertips ``TIP_CLEARANCE`` above whatever the body rests on and the pads at least
    ``MIN_PAD_OVERLAP`` down its side — as far as possible from either failure."""
    lo, hi = world.aabb(body)
    low = lo[2] + TIP + TIP_CLEARANCE
    high = hi[2] + TIP - MIN_PAD_OVERLAP
    return float((low + high) / 2) if high > low else float(low)


def held_offset(world: World, gripper: Gripper, body: Body) -> np.ndarray:
    """TCP minus the held body's centre (world frame): add it to where the body should go."""
    return gripper.pose()[0] - world.pose(body)[0]


def top_grasp(position, yaw_deg: float, approach: float = APPROACH) -> list[Keyframe]:
    """Pre-grasp above ``position`` (open, avoiding collisions), then straight down and close.

    The TCP never goes lower than ``MIN_GRASP_HEIGHT``, which keeps the fingertips 3 mm above the
    table: a low object is squeezed by the lower part of the pads."""
    pos = np.asarray(position, dtype=np.float64).copy()
    pos[2] = max(pos[2], MIN_GRASP_HEIGHT)
    above = pos + (0.0, 0.0, approach)
    return [Keyframe.from_euler(above, down(yaw_deg), True, True),
            Keyframe.from_euler(pos, down(yaw_deg), False, False)]


def top_place(position, yaw_deg: float, approach: float = APPROACH) -> list[Keyframe]:
    """Pre-place above ``position`` (closed, avoiding collisions), then straight down and open."""
    pos = np.asarray(position, dtype=np.float64)
    above = pos + (0.0, 0.0, approach)
    return [Keyframe.from_euler(above, down(yaw_deg), False, True),
            Keyframe.from_euler(pos, down(yaw_deg), True, False)]


def stay(gripper: Gripper) -> Keyframe:
    """A keyframe that keeps the hand where it is (what the expert says when it is done)."""
    pos, quat = gripper.pose()
    return Keyframe.from_euler(pos, euler_of(quat), gripper.is_open, False)
