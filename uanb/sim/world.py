"""A tabletop world that owns its pybullet client: bodies, rays, contacts, settling, images.

``World`` never touches pybullet's global client: it holds a ``BulletClient`` (DIRECT by
default, GUI on request) and every call goes through it, so several worlds can live in one
process. The physics is stepped at a fixed 1/240 s with fixed solver iterations and
deterministic pair ordering; nothing here reads a clock, so the same calls give the same
world in any process, on any load.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass, field

import numpy as np
import pybullet as p
from pybullet_utils import bullet_client

from .camera import BOUNDS, HeightmapCamera
from .objects import TABLE_COLOR, Design, box
from .physics import PHYSICS, PhysicsParameters

_SHAPE_TYPES = {"box": p.GEOM_BOX, "cylinder": p.GEOM_CYLINDER, "sphere": p.GEOM_SPHERE}


def shape_arrays(client, parts, color) -> tuple[int, int]:
    """(collision shape, visual shape) arrays of primitive ``parts`` (collision −1 if none collide)."""
    colliding = [pt for pt in parts if pt.collide]
    col = -1
    if colliding:
        col = client.createCollisionShapeArray(
            shapeTypes=[_SHAPE_TYPES[pt.shape] for pt in colliding],
            halfExtents=[list(pt.size) if pt.shape == "box" else [0, 0, 0] for pt in colliding],
            radii=[pt.size[0] if pt.shape != "box" else 0.0 for pt in colliding],
            lengths=[2 * pt.size[1] if pt.shape == "cylinder" else 0.0 for pt in colliding],
            collisionFramePositions=[list(pt.position) for pt in colliding],
            collisionFrameOrientations=[client.getQuaternionFromEuler(pt.rpy) for pt in colliding])
    vis = client.createVisualShapeArray(
        shapeTypes=[_SHAPE_TYPES[pt.shape] for pt in parts],
        halfExtents=[list(pt.size) if pt.shape == "box" else [0, 0, 0] for pt in parts],
        radii=[pt.size[0] if pt.shape != "box" else 0.0 for pt in parts],
        lengths=[2 * pt.size[1] if pt.shape == "cylinder" else 0.0 for pt in parts],
        rgbaColors=[list(pt.color or color) for pt in parts],
        visualFramePositions=[list(pt.position) for pt in parts],
        visualFrameOrientations=[client.getQuaternionFromEuler(pt.rpy) for pt in parts])
    return col, vis


@dataclass(eq=False)
class Body:
    """A body of the world: its id in this world's client, design and role."""

    id: int
    design: Design
    role: str = "object"  # "object" (task), "distractor", "fixture", "table", "tool"
    points: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))

    @property
    def name(self) -> str:
        return self.design.name

    @property
    def movable(self) -> bool:
        return not self.design.fixed

    @property
    def symmetry(self) -> float:
        return self.design.symmetry

    def __repr__(self) -> str:
        return f"Body({self.id}, {self.name!r}, {self.role})"


@contextlib.contextmanager
def _quiet_stdout():
    """Silence the C-level stdout for a moment (pybullet prints its argv on every connect)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        yield
        return
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def yaw_of(quaternion) -> float:
    """Yaw (rad) of the body's x axis projected on the table."""
    x, y, z, w = quaternion
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def up_axis(quaternion) -> np.ndarray:
    """The body's z axis in world coordinates."""
    x, y, z, w = quaternion
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


class World:
    """One pybullet world: ``with World() as w: w.reset(); w.add(design, (x, y), yaw)``."""

    def __init__(self, physics: PhysicsParameters = PHYSICS, gui: bool = False) -> None:
        self.physics = physics
        self._closed = False
        with _quiet_stdout():
            self._client = bullet_client.BulletClient(connection_mode=p.GUI if gui else p.DIRECT)
        self.camera = HeightmapCamera()
        self.bodies: dict[int, Body] = {}
        self.steps = 0  # physics steps since the last reset
        self.table: Body | None = None
        self.observer = None  # optional callable(world), called every `observe_every` steps
        self.observe_every = 0

    @property
    def client(self) -> bullet_client.BulletClient:
        """This world's pybullet client; RuntimeError once :meth:`close` has disconnected it.

        Every use of the physics server goes through here, so a world (or an environment that
        owns one) used after ``close()`` says so instead of pybullet's "Not connected".
        """
        if self._closed:
            raise RuntimeError("this environment was closed (close() or the end of its with block) "
                               "and its physics server disconnected; make a new one with "
                               "uanb.sim.make(...) (or World() for a bare world)")
        return self._client

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    # -- lifecycle -------------------------------------------------------------------------
    def reset(self) -> None:
        """Empty the world and rebuild the table, with the frozen physics settings."""
        c, ph = self.client, self.physics
        c.resetSimulation()
        c.setPhysicsEngineParameter(fixedTimeStep=ph.time_step, numSolverIterations=ph.solver_iterations,
                                    numSubSteps=0, deterministicOverlappingPairs=1,
                                    enableFileCaching=0)
        c.setGravity(0.0, 0.0, ph.gravity)
        self.bodies = {}
        self.steps = 0
        table = Design("table", (box((1.0, 1.0, 0.005), (0.0, 0.0, -0.005)),), TABLE_COLOR, fixed=True)
        self.table = self.add(table, (0.5, 0.0), z=0.0, role="table")

    def close(self) -> None:
        """Disconnect the physics server (idempotent); later use raises RuntimeError."""
        if not self._closed:
            self._closed = True
            try:
                self._client.disconnect()
            except p.error:
                pass

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # a forgotten world must not leak its server
        try:
            self.close()
        except Exception:
            pass

    # -- building --------------------------------------------------------------------------
    def register(self, body: Body) -> Body:
        """Track a body built outside :meth:`add` (a gripper, an articulated fixture)."""
        self.bodies[body.id] = body
        return body

    def add(self, design: Design, xy, yaw: float = 0.0, z: float | None = None,
            role: str | None = None) -> Body:
        """Build ``design`` resting on the table at (x, y) with ``yaw`` (or at height ``z``)."""
        c, ph = self.client, self.physics
        col, vis = shape_arrays(c, design.parts, design.color)
        if design.fixed or col < 0:
            mass = 0.0
        else:
            mass = design.mass if design.mass is not None else ph.density * design.volume
        height = design.bottom + 1e-4 if z is None else z
        body_id = c.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                    basePosition=[float(xy[0]), float(xy[1]), float(height)],
                                    baseOrientation=quat_yaw(yaw),
                                    useMaximalCoordinates=role != "tool")
        if col >= 0:
            c.changeDynamics(body_id, -1, lateralFriction=ph.lateral_friction,
                             spinningFriction=ph.spinning_friction, rollingFriction=ph.rolling_friction,
                             restitution=ph.restitution)
        if mass > 0 and role != "tool":
            c.changeDynamics(body_id, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING
                             if ph.sleeping else p.ACTIVATION_STATE_DISABLE_SLEEPING)
        role = role or ("fixture" if design.fixed else "object")
        body = Body(body_id, design, role, design.box_points())
        self.bodies[body_id] = body
        return body

    # -- state -----------------------------------------------------------------------------
    def pose(self, body: Body):
        """((x, y, z), quaternion xyzw) of ``body``."""
        pos, quat = self.client.getBasePositionAndOrientation(body.id)
        return np.asarray(pos), quat

    def xy_yaw(self, body: Body) -> tuple[float, float, float]:
        pos, quat = self.client.getBasePositionAndOrientation(body.id)
        return float(pos[0]), float(pos[1]), yaw_of(quat)

    def aabb(self, body: Body) -> np.ndarray:
        lo, hi = self.client.getAABB(body.id)
        return np.array([lo, hi])

    def movable(self) -> list[Body]:
        return [b for b in self.bodies.values() if b.movable and b.role != "tool"]

    def world_points(self, body: Body) -> np.ndarray:
        """(3, n) of the body's box points in world coordinates."""
        pos, quat = self.client.getBasePositionAndOrientation(body.id)
        rot = np.asarray(self.client.getMatrixFromQuaternion(quat)).reshape(3, 3)
        return rot @ body.points + np.asarray(pos)[:, None]

    # -- physics ---------------------------------------------------------------------------
    def wake(self, bodies=None) -> None:
        """Wake sleeping bodies (all movable ones by default)."""
        for b in bodies if bodies is not None else self.movable():
            self.client.changeDynamics(b.id, -1, activationState=p.ACTIVATION_STATE_WAKE_UP)

    def step(self, n: int = 1) -> None:
        for _ in range(int(n)):
            self.client.stepSimulation()
            self.steps += 1
            if self.observer is not None and self.observe_every and self.steps % self.observe_every == 0:
                self.observer(self)  # e.g. record animation frames; never changes the physics

    def max_speed(self, bodies=None) -> float:
        """Largest linear (m/s) or angular (rad/s) speed among movable bodies."""
        top = 0.0
        for b in bodies if bodies is not None else self.movable():
            lin, ang = self.client.getBaseVelocity(b.id)
            top = max(top, math.sqrt(sum(v * v for v in lin)), math.sqrt(sum(v * v for v in ang)))
        return top

    def settle(self, min_time: float | None = None, max_time: float | None = None, chunk: int = 6) -> int:
        """Step until every movable body is still, between ``min_time`` and ``max_time`` (s)."""
        ph = self.physics
        lo = round((ph.settle_min_time if min_time is None else min_time) / ph.time_step)
        hi = round((ph.settle_max_time if max_time is None else max_time) / ph.time_step)
        done = 0
        self.step(lo)
        done += lo
        while done < hi and self.max_speed() > ph.settle_speed:
            n = min(chunk, hi - done)
            self.step(n)
            done += n
        return done

    def contacts(self, body: Body) -> list[int]:
        """Ids of the bodies touching ``body`` now (sorted, unique)."""
        return sorted({pt[2] for pt in self.client.getContactPoints(bodyA=body.id)})

    def ray_down(self, xy: np.ndarray, z_from: float = BOUNDS[2, 1] + 0.2, z_to: float = -0.05):
        """Vertical rays at (n, 2) points: (body ids (-1: none), hit heights (n,))."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        z_from = np.broadcast_to(np.asarray(z_from, dtype=np.float64), (len(xy),))
        starts = [[x, y, z] for (x, y), z in zip(xy, z_from)]
        ends = [[x, y, z_to] for x, y in xy]
        ids, heights = np.full(len(xy), -1, dtype=np.int64), np.full(len(xy), z_to)
        for k in range(0, len(xy), 256):
            hits = self.client.rayTestBatch(starts[k:k + 256], ends[k:k + 256])
            for j, hit in enumerate(hits):
                if hit[0] >= 0:
                    ids[k + j], heights[k + j] = hit[0], hit[3][2]
        return ids, heights

    # -- observation -----------------------------------------------------------------------
    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """(color uint8 (320, 160, 3), height float32 (320, 160) m) of the workspace."""
        return self.camera.render(self.client)

    def segmentation(self) -> np.ndarray:
        """Body id per heightmap pixel, -1 for none (analysis only; see ``HeightmapCamera.segmentation``)."""
        return self.camera.segmentation(self.client)
