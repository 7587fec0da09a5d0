"""Keyframe actions (PerAct / RVT) and their execution at a bounded speed, without teleporting.

A keyframe is what PerAct's and RVT's heads output: a TCP position (m, world frame), an
orientation as three Euler-angle bins (5° each, 72 per axis, scipy's extrinsic ``"xyz"``), the
gripper state (open / closed) and the collision-avoidance flag. :func:`execute` runs it like
RLBench's ``MoveArmThenGripper``: first the motion, then the gripper.

* Collision avoidance **on**: lift straight up to a travel height, travel horizontally
  (turning on the way), then descend straight to the target. The travel height clears what
  lies below the swept path (rays cast down along a band as wide as the hand) by
  ``clearance``, allowing for the hand and a held object hanging below the TCP — the kit's
  stand-in for RLBench's sampling-based planner with collision checking.
* Collision avoidance **off**: one straight line (and one slerp of orientation).

Every segment follows a smooth cosine speed profile whose peak is ``travel_speed`` (and
``turn_speed`` for rotation); the target of the hand's drive constraint moves along it, and
the hand follows, pushed by physics. Nothing is ever teleported. A motion ends early:

* ``"unreachable"``: the hand would be partly below the table at the target pose; nothing moves;
* ``"blocked"``: the hand trails its target by more than ``lag_tolerance`` (or
  ``turn_tolerance``) for ``blocked_time`` — it is pressing against something it cannot move.
  The drive target is set back to where the hand is, and the keyframe ends there; the gripper
  is not actuated;
* ``"timeout"``: the keyframe's simulated time (``max_keyframe_time``) ran out.

Otherwise the status is ``"reached"`` and the gripper opens or closes (until its fingers stop,
at most ``gripper_time``), after which the scene settles for ``settle_time``. Every bound is in
simulated time: nothing reads a clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..world import Body, World
from .geometry import EULER_AXES, ROTATION_BINS, TABLE_Z, bins_to_euler, check_workspace, euler_to_bins
from .gripper import Gripper, quaternion_angle

STATUSES = ("reached", "blocked", "unreachable", "timeout")
FINAL_TOLERANCE = 0.004  # m: the last waypoint counts as reached within this distance


@dataclass(frozen=True)
class Keyframe:
    """``Keyframe(position=(x, y, z), rotation=(bx, by, bz), gripper_open, avoid_collisions)``."""

    position: tuple[float, float, float]
    rotation: tuple[int, int, int]
    gripper_open: bool
    avoid_collisions: bool = True

    @classmethod
    def from_euler(cls, position, euler_deg, gripper_open: bool, avoid_collisions: bool = True) -> "Keyframe":
        """A keyframe from continuous Euler angles (degrees), snapped to the nearest 5° bins."""
        bins = euler_to_bins(np.asarray(euler_deg, dtype=np.float64).reshape(EULER_AXES))
        return cls(tuple(float(v) for v in np.asarray(position, dtype=np.float64).reshape(3)),
                   tuple(int(b) for b in bins), bool(gripper_open), bool(avoid_collisions))

    @classmethod
    def parse(cls, action) -> "Keyframe":
        """Accept a Keyframe, a mapping with its fields, or an (8,) array
        (x, y, z, bin_x, bin_y, bin_z, gripper_open, avoid_collisions); check it."""
        if isinstance(action, Keyframe):
            kf = action
        elif isinstance(action, Mapping):
            missing = {"position", "rotation", "gripper_open"} - set(action)
            if missing:
                raise ValueError(f"keyframe mapping needs keys position, rotation, gripper_open "
                                 f"(and avoid_collisions); missing {sorted(missing)}")
            kf = cls(tuple(np.asarray(action["position"], dtype=np.float64).reshape(-1)),
                     tuple(np.asarray(action["rotation"]).reshape(-1)), bool(action["gripper_open"]),
                     bool(action.get("avoid_collisions", True)))
        else:
            arr = np.asarray(action, dtype=np.float64)
            if arr.shape != (8,):
                raise ValueError(f"a keyframe must be a Keyframe, a mapping or shape (8,); got shape {arr.shape}")
            kf = cls(tuple(arr[:3]), tuple(arr[3:6]), bool(arr[6] > 0.5), bool(arr[7] > 0.5))
        pos = check_workspace(kf.position, "keyframe position")
        rot = np.asarray(kf.rotation, dtype=np.float64)
        if rot.shape != (3,) or not np.all(np.isfinite(rot)) or np.any(rot != np.round(rot)) \
                or np.any(rot < 0) or np.any(rot >= ROTATION_BINS):
            raise ValueError(f"keyframe rotation must be three integer bins in [0, {ROTATION_BINS}), "
                             f"got {kf.rotation!r}")
        return cls(tuple(float(v) for v in pos), tuple(int(v) for v in rot), bool(kf.gripper_open),
                   bool(kf.avoid_collisions))

    @property
    def euler_deg(self) -> np.ndarray:
        return bins_to_euler(np.asarray(self.rotation))

    @property
    def quaternion(self) -> np.ndarray:
        """xyzw quaternion of the target orientation."""
        return Rotation.from_euler("xyz", self.euler_deg, degrees=True).as_quat()

    def as_array(self) -> np.ndarray:
        return np.array([*self.position, *self.rotation, float(self.gripper_open),
                         float(self.avoid_collisions)])


def euler_of(quaternion) -> np.ndarray:
    """Euler angles (degrees, extrinsic xyz) of an xyzw quaternion."""
    return Rotation.from_quat(np.asarray(quaternion, dtype=np.float64)).as_euler("xyz", degrees=True)


@dataclass
class KeyframeResult:
    """What executing one keyframe did, in physical terms."""

    status: str = "reached"
    steps: int = 0  # physics steps of this keyframe
    held: Body | None = None  # what the gripper squeezes at the end
    waypoints: list[np.ndarray] = field(default_factory=list)
    error: float = 0.0  # m between the TCP and the keyframe's position at the end


def lowest_point(world: World, body_id: int) -> float:
    """The lowest z of a body's (and its links') bounding boxes."""
    c = world.client
    lows = [c.getAABB(body_id, -1)[0][2]] + [c.getAABB(body_id, j)[0][2] for j in range(c.getNumJoints(body_id))]
    return float(min(lows))


def surface_below(world: World, xy, ignore: set[int], z_from: float = 1.5) -> np.ndarray:
    """Height of the highest surface below each (x, y), seen through the bodies in ``ignore``
    (the hand and what it holds): a ray that hits one of them is cast again from below it."""
    ids, heights = world.ray_down(xy, z_from=z_from)
    blocked = np.isin(ids, list(ignore))
    if np.any(blocked):
        below = min(lowest_point(world, i) for i in ignore) - 1e-3
        ids2, heights2 = world.ray_down(np.atleast_2d(xy)[blocked], z_from=below)
        ids[blocked], heights[blocked] = ids2, heights2
    heights = np.where(ids >= 0, heights, TABLE_Z)
    return np.maximum(heights, TABLE_Z)


class Motion:
    """Runs keyframes for one gripper in one world, calling ``on_step`` after every physics step."""

    def __init__(self, world: World, gripper: Gripper, on_step: Callable[[], None] | None = None) -> None:
        self.world, self.gripper, self.on_step = world, gripper, on_step
        self.g = gripper.params
        self.dt = world.physics.time_step

    def _step(self) -> None:
        self.world.step()
        if self.on_step is not None:
            self.on_step()

    # -- planning --------------------------------------------------------------------------
    def reachable(self, position, quaternion) -> bool:
        """False when the open hand at this TCP pose would reach below the table top."""
        low = float(np.min(self.gripper.corners(quaternion)[:, 2])) + float(position[2])
        return low >= TABLE_Z - 0.002

    def travel_height(self, start: np.ndarray, goal: np.ndarray, q_start, q_goal) -> float:
        """Height for the lift–travel–descend path that clears what lies below it."""
        g, world, grip = self.g, self.world, self.gripper
        held = grip.held()
        ignore = {grip.id} | ({held.id} if held is not None else set())
        hang = max(-float(np.min(grip.corners(q)[:, 2])) for q in (q_start, q_goal))
        if held is not None:
            lo, _ = world.aabb(held)
            hang = max(hang, float(start[2] - lo[2]))
        reach = g.max_opening / 2 + g.finger_thickness + 0.02
        direction = goal[:2] - start[:2]
        length = float(np.linalg.norm(direction))
        n = max(2, int(math.ceil(length / 0.02)) + 1)
        along = np.linspace(0.0, 1.0, n)[:, None] * direction + start[:2]
        normal = np.array([-direction[1], direction[0]]) / length if length > 1e-9 else np.array([0.0, 1.0])
        tangent = direction / length if length > 1e-9 else np.array([1.0, 0.0])
        band = [along + normal * o for o in np.linspace(-reach, reach, 5)]
        band += [start[:2] + tangent * o + normal * w for o in (-reach, reach) for w in (-reach, 0, reach)]
        band += [goal[:2] + tangent * o + normal * w for o in (-reach, reach) for w in (-reach, 0, reach)]
        xy = np.concatenate([np.atleast_2d(b) for b in band])
        top = float(np.max(surface_below(world, xy, ignore)))
        return max(float(start[2]), float(goal[2]), top + g.clearance + hang, g.min_travel_height)

    def waypoints(self, keyframe: Keyframe) -> list[tuple[np.ndarray, np.ndarray]]:
        pos, quat = self.gripper.target_position.copy(), self.gripper.target_quaternion.copy()
        goal, q_goal = np.asarray(keyframe.position, dtype=np.float64), keyframe.quaternion
        if not keyframe.avoid_collisions:
            return [(goal, q_goal)]
        h = self.travel_height(pos, goal, quat, q_goal)
        out = []
        if h - pos[2] > 1e-4:
            out.append((np.array([pos[0], pos[1], h]), quat))
        out.append((np.array([goal[0], goal[1], h]), q_goal))
        if h - goal[2] > 1e-4:
            out.append((goal, q_goal))
        return out

    # -- execution -------------------------------------------------------------------------
    def _segment(self, p0, q0, p1, q1, budget: int) -> tuple[str, int]:
        g, grip = self.g, self.gripper
        dist = float(np.linalg.norm(p1 - p0))
        angle = quaternion_angle(q0, q1)
        # cosine profile: peak speed = π/2 × mean speed
        duration = max(dist * math.pi / 2 / g.travel_speed, angle * math.pi / 2 / g.turn_speed, self.dt)
        n = max(1, int(math.ceil(duration / self.dt)))
        slerp = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([q0, q1])))
        fractions = (1 - np.cos(np.pi * np.arange(1, n + 1) / n)) / 2
        quats = slerp(fractions).as_quat()
        lag_limit = max(1, int(round(g.blocked_time / self.dt)))
        lagging = steps = 0
        for k in range(n):
            if steps >= budget:
                return "timeout", steps
            target = p0 + (p1 - p0) * fractions[k]
            grip.drive(target, quats[k])
            self._step()
            steps += 1
            pos, quat = grip.pose()
            behind = np.linalg.norm(pos - target) > g.lag_tolerance or \
                quaternion_angle(quat, quats[k]) > g.turn_tolerance
            lagging = lagging + 1 if behind else 0
            if lagging >= lag_limit:
                grip.drive(pos, quat)  # hold where it is: the motion ends here
                return "blocked", steps
        return "reached", steps

    def execute(self, keyframe: Keyframe) -> KeyframeResult:
        """Move to ``keyframe`` (then actuate the gripper); see the module docstring."""
        g, grip = self.g, self.gripper
        budget = int(round(g.max_keyframe_time / self.dt))
        goal, q_goal = np.asarray(keyframe.position, dtype=np.float64), keyframe.quaternion
        result = KeyframeResult()
        if not self.reachable(goal, q_goal):
            result.status = "unreachable"
            result.held = grip.held()
            result.error = float(np.linalg.norm(grip.pose()[0] - goal))
            return result
        points = self.waypoints(keyframe)
        result.waypoints = [w for w, _ in points]
        p0, q0 = grip.target_position.copy(), grip.target_quaternion.copy()
        status, used = "reached", 0
        for p1, q1 in points:
            status, steps = self._segment(p0, q0, p1, q1, budget - used)
            used += steps
            if status != "reached":
                break
            p0, q0 = p1, q1
        if status == "reached":  # let the hand catch up with the last waypoint
            wait = int(round(0.25 / self.dt))
            for _ in range(wait):
                if np.linalg.norm(grip.pose()[0] - goal) < FINAL_TOLERANCE or used >= budget:
                    break
                self._step()
                used += 1
        if status == "reached":
            if keyframe.gripper_open != grip.is_open:
                grip.command(keyframe.gripper_open)
                limit = int(round(g.gripper_time / self.dt))
                for k in range(limit):
                    if used >= budget:
                        status = "timeout"
                        break
                    self._step()
                    used += 1
                    if k > 4 and grip.finger_speed() < 1e-3:
                        break
            for _ in range(int(round(g.settle_time / self.dt))):
                if used >= budget:
                    break
                self._step()
                used += 1
        result.status, result.steps = status, used
        result.held = grip.held()
        result.error = float(np.linalg.norm(grip.pose()[0] - goal))
        return result
