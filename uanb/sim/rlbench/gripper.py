"""A floating two-finger parallel-jaw gripper that holds objects by contact and friction only.

The gripper is one pybullet multibody built procedurally (no mesh, no URDF on disk): a palm
(the base) and two fingers on prismatic joints that slide along the palm's y axis. Its frame:

* origin at the **tool centre point** (TCP), midway between the finger pads, 1 cm short of the
  fingertips (RLBench's Panda tip frame);
* +z is the **approach** axis, from the palm towards the fingertips (a top-down grasp has
  +z pointing down: Euler (180°, 0°, yaw));
* ±y is the **closing** axis (the pads face each other across it); x runs across a finger's
  width.

The base is held by a fixed constraint to a moving target pose whose force is limited
(``drive_force``), so the hand is compliant like an arm under impedance control: it can be
stopped by the table or a wall, and :mod:`uanb.sim.rlbench.keyframe` notices when it trails its
target. Each finger is driven by a position motor whose force is limited (``grip_force``), and a
gear constraint between the two finger joints keeps them symmetric (the Franka hand's
linkage); a closed gripper therefore squeezes whatever lies between its pads, and the object is
carried only by the friction of the pads (with pybullet's friction anchors, which keep a static
contact from creeping). There is **no** constraint between the gripper and any
object: a grasp that misses the object, or squeezes it too little, drops it.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from ..objects import Design, box, cylinder
from ..world import Body, World
from .physics import GRIPPER, GripperParameters

PARK = (0.15, 0.0, 0.55)  # where a fresh gripper waits: above the table, near the robot's base
PARK_EULER = (180.0, 0.0, 0.0)  # pointing down
GRIPPER_COLOR = (0.85, 0.85, 0.88, 1.0)
FINGER_COLOR = (0.3, 0.3, 0.34, 1.0)


class Gripper:
    """The gripper of one world (build one after every ``World.reset``)."""

    def __init__(self, world: World, params: GripperParameters = GRIPPER,
                 position=PARK, quaternion=None) -> None:
        self.world, self.params = world, params
        c, g = world.client, params
        quat = tuple(quaternion) if quaternion is not None else tuple(
            p.getQuaternionFromEuler(np.radians(PARK_EULER).tolist()))
        self.finger_z = g.tip_beyond_tcp - g.finger_length / 2  # finger centres along z
        self.palm_z = g.tip_beyond_tcp - g.finger_length - 0.01
        half_y = g.max_opening / 2 + g.finger_thickness
        palm_half = (g.finger_width / 2 + 0.005, half_y, 0.01)
        palm_col = c.createCollisionShape(p.GEOM_BOX, halfExtents=palm_half,
                                          collisionFramePosition=[0, 0, self.palm_z])
        palm_vis = c.createVisualShapeArray(
            shapeTypes=[p.GEOM_BOX, p.GEOM_CYLINDER],
            halfExtents=[palm_half, [0, 0, 0]], radii=[0, 0.025], lengths=[0, 0.06],
            rgbaColors=[GRIPPER_COLOR, GRIPPER_COLOR],
            visualFramePositions=[[0, 0, self.palm_z], [0, 0, self.palm_z - 0.04]],
            visualFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]])
        finger_half = (g.finger_width / 2, g.finger_thickness / 2, g.finger_length / 2)
        finger_col = c.createCollisionShape(p.GEOM_BOX, halfExtents=finger_half)
        finger_vis = c.createVisualShape(p.GEOM_BOX, halfExtents=finger_half, rgbaColor=FINGER_COLOR)
        # link k: frame at the finger's centre when closed; it slides along (0, ±1, 0)
        sides = (1.0, -1.0)
        self.id = c.createMultiBody(
            baseMass=g.palm_mass, baseCollisionShapeIndex=palm_col, baseVisualShapeIndex=palm_vis,
            basePosition=list(position), baseOrientation=list(quat),
            linkMasses=[g.finger_mass] * 2, linkCollisionShapeIndices=[finger_col] * 2,
            linkVisualShapeIndices=[finger_vis] * 2,
            linkPositions=[[0, s * g.finger_thickness / 2, self.finger_z] for s in sides],
            linkOrientations=[[0, 0, 0, 1]] * 2, linkInertialFramePositions=[[0, 0, 0]] * 2,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2, linkParentIndices=[0, 0],
            linkJointTypes=[p.JOINT_PRISMATIC] * 2, linkJointAxis=[[0, s, 0] for s in sides],
            useMaximalCoordinates=False)
        c.changeDynamics(self.id, -1, localInertiaDiagonal=[g.palm_inertia] * 3,
                         lateralFriction=world.physics.lateral_friction, linearDamping=0.0,
                         angularDamping=0.0)
        for link in (0, 1):
            c.changeDynamics(self.id, link, lateralFriction=g.finger_friction,
                             spinningFriction=g.finger_spinning_friction,
                             rollingFriction=world.physics.rolling_friction,
                             jointLowerLimit=0.0, jointUpperLimit=g.max_opening / 2,
                             restitution=0.0, frictionAnchor=1)
        design = Design("gripper", (box(palm_half, (0, 0, self.palm_z)), cylinder(0.025, 0.03)),
                        GRIPPER_COLOR, mass=g.palm_mass)
        self.body = world.register(Body(self.id, design, "tool"))
        # the two fingers move as one, like the Franka hand's linkage: without this coupling
        # two force-limited motors leave a squeezed object free to drift along the closing axis
        self.coupling = c.createConstraint(self.id, 0, self.id, 1, p.JOINT_GEAR, [0, 1, 0],
                                           [0, 0, 0], [0, 0, 0])
        c.changeConstraint(self.coupling, gearRatio=-1, erp=0.2, maxForce=g.coupling_force)
        self.constraint = c.createConstraint(self.id, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0],
                                             [0, 0, 0], list(position), [0, 0, 0, 1], list(quat))
        self.target_position = np.asarray(position, dtype=np.float64)
        self.target_quaternion = np.asarray(quat, dtype=np.float64)
        self.is_open = True
        for link in (0, 1):
            c.resetJointState(self.id, link, g.max_opening / 2)
        self.drive(self.target_position, self.target_quaternion)
        self.command(True)

    # -- state -----------------------------------------------------------------------------
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(TCP position (3,), quaternion xyzw (4,)) now."""
        pos, quat = self.world.client.getBasePositionAndOrientation(self.id)
        return np.asarray(pos), np.asarray(quat)

    def opening(self) -> float:
        """Distance between the pads (m)."""
        c = self.world.client
        return float(sum(c.getJointState(self.id, j)[0] for j in (0, 1)))

    def finger_speed(self) -> float:
        c = self.world.client
        return float(max(abs(c.getJointState(self.id, j)[1]) for j in (0, 1)))

    def touching(self, link: int) -> set[int]:
        """Ids of the bodies that finger ``link`` touches now."""
        return {pt[2] for pt in self.world.client.getContactPoints(bodyA=self.id, linkIndexA=link)}

    def held(self) -> Body | None:
        """The movable body squeezed between both pads of a closed gripper, if any."""
        if self.is_open or self.opening() < self.params.hold_opening:
            return None
        both = self.touching(0) & self.touching(1)
        for body_id in sorted(both):
            body = self.world.bodies.get(body_id)
            if body is not None and body.role != "tool":
                return body
        return None

    # -- actuation -------------------------------------------------------------------------
    def drive(self, position, quaternion) -> None:
        """Move the constraint's target (the arm's set point) to a TCP pose."""
        self.target_position = np.asarray(position, dtype=np.float64)
        self.target_quaternion = np.asarray(quaternion, dtype=np.float64)
        self.world.client.changeConstraint(self.constraint, jointChildPivot=self.target_position.tolist(),
                                           jointChildFrameOrientation=self.target_quaternion.tolist(),
                                           maxForce=self.params.drive_force)

    def command(self, open_: bool) -> None:
        """Drive both fingers fully open or closed (force-limited)."""
        g, c = self.params, self.world.client
        self.is_open = bool(open_)
        target = g.max_opening / 2 if self.is_open else 0.0
        for link in (0, 1):
            c.setJointMotorControl2(self.id, link, p.POSITION_CONTROL, targetPosition=target,
                                    force=g.grip_force, maxVelocity=g.finger_speed)

    def corners(self, quaternion=None, opening: float | None = None) -> np.ndarray:
        """(n, 3) corners of the palm and fingers relative to the TCP, rotated by ``quaternion``."""
        g = self.params
        q = self.target_quaternion if quaternion is None else np.asarray(quaternion)
        half_open = (g.max_opening if opening is None else opening) / 2
        hx_p, hy_p = g.finger_width / 2 + 0.005, g.max_opening / 2 + g.finger_thickness
        boxes = [((0, 0, self.palm_z), (hx_p, hy_p, 0.01)),
                 ((0, 0, self.palm_z - 0.04), (0.025, 0.025, 0.03))]
        for s in (1, -1):
            boxes.append(((0, s * (half_open + g.finger_thickness / 2), self.finger_z),
                          (g.finger_width / 2, g.finger_thickness / 2, g.finger_length / 2)))
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=np.float64)
        local = np.concatenate([np.asarray(c0) + signs * np.asarray(h) for c0, h in boxes])
        rot = np.asarray(p.getMatrixFromQuaternion(q.tolist())).reshape(3, 3)
        return local @ rot.T


def quaternion_angle(q1, q2) -> float:
    """Angle (rad) of the rotation between two unit quaternions."""
    d = abs(float(np.dot(np.asarray(q1), np.asarray(q2))))
    return 2.0 * math.acos(min(1.0, d))
