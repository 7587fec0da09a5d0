"""A floating suction tool and Ravens' pick-and-place primitive.

The tool is a small body whose tip is a sphere of 1.5 mm radius (nearly a point), held in
the air by a fixed constraint whose force is limited (``tool_max_force``), so it is
compliant like Ravens' suction head on its arm. The primitive follows Ravens:

1. appear above the pick point, descend (fast to a few cm above the surface below, then at
   ``descent_speed``) until the tip touches something;
2. if what it touches is a movable object, *attach*: a fixed constraint freezes the object at
   its current offset and tilt from the tip; otherwise nothing is held (a miss);
3. lift; if something is held, move above the place point while turning by the place yaw,
   descend until the held object touches anything, release, lift;
4. let the scene settle (bounded by simulated time).

The result says what the tip touched, what it held and how tilted the held object was; the
environment turns that into an :class:`Outcome` with the task's knowledge of the target.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from .camera import BOUNDS, in_workspace
from .objects import Design, cylinder, sphere
from .world import Body, World, quat_yaw, up_axis

PARK = (0.05, 0.0, 0.6)  # outside the camera's view
TILT_LIMIT_DEG = 10.0  # a held object tilted more than this counts as TILTED


class Outcome(str, enum.Enum):
    """What one pick-and-place did."""

    GRASPED_TARGET = "grasped target"  # held an object the current goal asks to move
    TILTED = "tilted"  # held a goal object, but tilted by more than TILT_LIMIT_DEG
    GRASPED_OTHER = "grasped other"  # held a task object that is not in the current goal
    GRASPED_DISTRACTOR = "grasped distractor"  # held a distractor
    MISSED = "missed"  # the tip touched no movable object: nothing was held


@dataclass(frozen=True)
class PickPlace:
    """An action: pick at (x, y, yaw), place at (x, y, yaw), world coordinates (m, rad).

    The held object turns by ``place.yaw − pick.yaw`` between the two.
    """

    pick: tuple[float, float, float]
    place: tuple[float, float, float]

    @classmethod
    def parse(cls, action) -> "PickPlace":
        """Accept a PickPlace, {"pick": (x, y, yaw), "place": ...}, or a (2, 3) array."""
        if isinstance(action, PickPlace):
            return action
        if isinstance(action, Mapping):
            try:
                pick, place = action["pick"], action["place"]
            except KeyError as exc:
                raise ValueError(f"action mapping needs keys 'pick' and 'place', got {sorted(action)}") from exc
        else:
            arr = np.asarray(action, dtype=np.float64)
            if arr.shape != (2, 3):
                raise ValueError(f"action must be a PickPlace, a mapping or shape (2, 3); got shape {arr.shape}")
            pick, place = arr
        pick, place = (tuple(float(v) for v in np.ravel(q)) for q in (pick, place))
        for name, q in (("pick", pick), ("place", place)):
            if len(q) != 3 or not all(math.isfinite(v) for v in q):
                raise ValueError(f"action {name} must be three finite numbers (x, y, yaw), got {q}")
        return cls(pick, place)

    def check_workspace(self) -> None:
        """ValueError when the pick or the place (x, y) lies outside the workspace."""
        for name, (x, y, _) in (("pick", self.pick), ("place", self.place)):
            if not in_workspace(x, y):
                raise ValueError(
                    f"action {name} (x={x:.4f}, y={y:.4f}) is outside the workspace "
                    f"x in [{BOUNDS[0, 0]}, {BOUNDS[0, 1]}], y in [{BOUNDS[1, 0]}, {BOUNDS[1, 1]}] m")


@dataclass
class PrimitiveResult:
    """What the primitive did, in physical terms."""

    touched: list[Body] = field(default_factory=list)  # what the tip touched at the pick
    grasped: Body | None = None
    tilt_deg: float = 0.0  # held object's tilt after the lift, relative to before the pick
    contact_height: float = float("nan")  # tip height at the pick contact
    released_on: list[Body] = field(default_factory=list)  # what the held object touched
    steps: int = 0  # physics steps of the whole primitive (settling included)


def tool_design(tip_radius: float, mass: float) -> Design:
    return Design("suction tool", (sphere(tip_radius), cylinder(0.006, 0.04, (0, 0, 0.042), collide=False),
                                   cylinder(0.02, 0.01, (0, 0, 0.09), collide=False)),
                  (0.75, 0.75, 0.8, 1.0), mass=mass)


class SuctionTool:
    """The floating tool of one world (built after every ``World.reset``)."""

    def __init__(self, world: World) -> None:
        self.world = world
        ph = world.physics
        self.body = world.add(tool_design(ph.tip_radius, ph.tool_mass), PARK[:2], z=PARK[2], role="tool")
        c = world.client
        c.changeDynamics(self.body.id, -1, localInertiaDiagonal=[ph.tool_inertia] * 3)
        self.constraint = c.createConstraint(self.body.id, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0],
                                             [0, 0, 0], list(PARK))
        self.target = np.array(PARK, dtype=np.float64)
        self.yaw = 0.0
        self.held: Body | None = None
        self._grasp: int | None = None
        self._drive()

    # -- motion ----------------------------------------------------------------------------
    def _drive(self) -> None:
        self.world.client.changeConstraint(self.constraint, jointChildPivot=self.target.tolist(),
                                           jointChildFrameOrientation=quat_yaw(self.yaw),
                                           maxForce=self.world.physics.tool_max_force)

    def position(self) -> np.ndarray:
        return np.asarray(self.world.client.getBasePositionAndOrientation(self.body.id)[0])

    def teleport(self, xyz, yaw: float = 0.0) -> None:
        """Jump (empty-handed, in free space) to ``xyz``; used above the scene only."""
        if self.held is not None:
            raise RuntimeError("the tool cannot teleport while holding an object")
        c = self.world.client
        self.target, self.yaw = np.asarray(xyz, dtype=np.float64), float(yaw)
        c.resetBasePositionAndOrientation(self.body.id, self.target.tolist(), quat_yaw(self.yaw))
        c.resetBaseVelocity(self.body.id, [0, 0, 0], [0, 0, 0])
        self._drive()

    def move(self, goal, yaw: float | None = None, speed: float | None = None,
             stop: Callable[[], bool] | None = None, max_time: float | None = None) -> bool:
        """Drive the constraint target in a straight line to ``goal``; True if ``stop()`` fired."""
        ph, world = self.world.physics, self.world
        speed = ph.travel_speed if speed is None else speed
        goal = np.asarray(goal, dtype=np.float64)
        start, yaw0 = self.target.copy(), self.yaw
        yaw1 = yaw0 if yaw is None else float(yaw)
        turn = math.remainder(yaw1 - yaw0, 2 * math.pi)
        n = max(1, math.ceil(float(np.linalg.norm(goal - start)) / (speed * ph.time_step)))
        if max_time is not None:
            n = min(n, max(1, round(max_time / ph.time_step)))
        for k in range(1, n + 1):
            self.target = start + (goal - start) * (k / n)
            self.yaw = yaw0 + turn * (k / n)
            self._drive()
            world.step()
            if stop is not None and stop():
                return True
        for _ in range(round(ph.max_wait_time / ph.time_step)):
            if np.linalg.norm(self.position() - goal) < ph.motion_tolerance:
                break
            world.step()
            if stop is not None and stop():
                return True
        return False

    # -- suction ---------------------------------------------------------------------------
    def touching(self) -> list[int]:
        held = self.held.id if self.held is not None else None
        return [i for i in self.world.contacts(self.body) if i != held]

    def attach(self, body: Body) -> None:
        """Freeze ``body`` to the tip at its current relative pose (offset and tilt)."""
        c = self.world.client
        self.world.wake([body])
        tip_pos, tip_quat = c.getBasePositionAndOrientation(self.body.id)
        obj_pos, obj_quat = c.getBasePositionAndOrientation(body.id)
        inv_pos, inv_quat = c.invertTransform(tip_pos, tip_quat)
        rel_pos, rel_quat = c.multiplyTransforms(inv_pos, inv_quat, obj_pos, obj_quat)
        self._grasp = c.createConstraint(self.body.id, -1, body.id, -1, p.JOINT_FIXED, [0, 0, 0],
                                         rel_pos, [0, 0, 0], rel_quat, [0, 0, 0, 1])
        c.setCollisionFilterPair(self.body.id, body.id, -1, -1, 0)
        self.held = body

    def release(self) -> None:
        if self.held is None:
            return
        c = self.world.client
        c.removeConstraint(self._grasp)
        c.setCollisionFilterPair(self.body.id, self.held.id, -1, -1, 1)
        self._grasp, self.held = None, None
        self.world.wake()


def _surface_below(world: World, xy: np.ndarray, z_from: float, ignore: set[int]) -> float:
    ids, heights = world.ray_down(xy, z_from=z_from)
    ok = [h for i, h in zip(ids, heights) if i >= 0 and i not in ignore]
    return float(max(ok)) if ok else 0.0


def pick_place(world: World, tool: SuctionTool, action: PickPlace) -> PrimitiveResult:
    """Run Ravens' suction pick-and-place for ``action`` in ``world``; see the module doc."""
    ph = world.physics
    start_steps = world.steps
    result = PrimitiveResult()
    (px, py, pyaw), (qx, qy, qyaw) = action.pick, action.place
    travel = ph.travel_height
    tip = ph.tip_radius
    floor = BOUNDS[2, 0] - 0.02

    # 1. above the pick point, descend until the tip touches something
    tool.teleport((px, py, travel), pyaw)
    surface = _surface_below(world, np.array([[px, py]]), travel - 0.01, {tool.body.id})
    tool.move((px, py, surface + tip + ph.approach_clearance), stop=lambda: bool(tool.touching()))
    if not tool.touching():
        tool.move((px, py, floor), speed=ph.descent_speed, stop=lambda: bool(tool.touching()),
                  max_time=ph.max_descent_time)
    touched = [world.bodies[i] for i in tool.touching() if i in world.bodies]
    result.touched = touched
    result.contact_height = float(tool.position()[2])

    # 2. attach only to a movable object (the deepest contact if several)
    movable = [b for b in touched if b.movable]
    if movable:
        if len(movable) > 1:
            depth = {b.id: min(pt[8] for pt in world.client.getContactPoints(bodyA=tool.body.id, bodyB=b.id))
                     for b in movable}
            movable.sort(key=lambda b: depth[b.id])
        target = movable[0]
        up_before = up_axis(world.pose(target)[1])
        tool.attach(target)
        result.grasped = target

    # 3. lift; carry, turn, descend until the held object touches anything, release, lift
    tool.move((px, py, ph.lift_height))
    if tool.held is not None:
        held = tool.held
        up_after = up_axis(world.pose(held)[1])
        result.tilt_deg = float(np.degrees(np.arccos(np.clip(np.dot(up_before, up_after), -1.0, 1.0))))
        tool.move((qx, qy, travel), yaw=qyaw)
        lo, hi = world.aabb(held)
        grid = np.stack(np.meshgrid(np.linspace(lo[0] + 1e-3, hi[0] - 1e-3, 4),
                                    np.linspace(lo[1] + 1e-3, hi[1] - 1e-3, 4)), -1).reshape(-1, 2)
        below = _surface_below(world, grid, lo[2] - 0.002, {tool.body.id, held.id})
        drop = lo[2] - (below + ph.approach_clearance)
        def held_touches() -> bool:
            return bool([i for i in world.contacts(held) if i != tool.body.id]) or bool(tool.touching())
        here = tool.target.copy()
        if drop > 0 and not held_touches():
            tool.move(here - np.array([0, 0, drop]), stop=held_touches)
        if not held_touches():
            tool.move((qx, qy, floor), speed=ph.descent_speed, stop=held_touches, max_time=ph.max_descent_time)
        result.released_on = [world.bodies[i] for i in world.contacts(held)
                              if i in world.bodies and i != tool.body.id]
        tool.release()
        tool.move((qx, qy, ph.lift_height))
    tool.teleport(PARK)
    world.settle()
    result.steps = world.steps - start_steps
    return result
