"""The frozen parameters of the parallel-jaw gripper and its keyframe motion, and their version.

The world itself (240 Hz, 50 solver iterations, deterministic pair ordering, table friction
0.5, object density 500 kg/m³) is the Ravens-style world's, :data:`uanb.sim.physics.PHYSICS`,
unchanged. What is new here is the end effector: a floating two-finger gripper held by a
force-limited fixed constraint, whose fingers are prismatic joints driven by force-limited
position motors, and which holds an object **only by contact and friction** (there is no
constraint between the gripper and anything it grasps).

The values were chosen once, before any head was trained, from the Franka hand that RLBench
uses (8 cm stroke, ~2 cm wide fingers; its 70 N continuous grip is far more than the kit's
light objects need, so 20 N) and from pybullet's conventions (friction is the product of the
two bodies' coefficients, so a finger coefficient of 2 against an object's 0.5 gives 1). Only
the gripper's own numbers were adjusted, on a 4 cm block alone on the table: without the gear
that couples the fingers, two independent force-limited motors let a squeezed block drift
16 mm along the closing axis during a 0.3 m carry; without pybullet's friction anchors on the
pads it turned ~8° in the grasp when the hand turned 90°; with both, it stays within 0.5 mm
and 0.5° (``tests/test_rlbench_gripper.py`` checks the carry). The drive force (150 N) holds
the hand and a load against gravity and inertia at the travel speed, and bounds how hard a
blocked motion presses. No task or seed was tuned to make an expert pass.

Checkpoints, demonstrations and results of the RLBench-style tasks record
:data:`RLBENCH_SIM_VERSION`; changing any number here (or the world's physics, or the
observation geometry) changes it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

from ..physics import PHYSICS

RLBENCH_SIM_VERSION_PREFIX = "rlbench-sim-1"


@dataclass(frozen=True)
class GripperParameters:
    """The gripper and its motion (SI units: m, s, kg, N, rad)."""

    # body: a palm and two fingers; the tool centre point (TCP) lies between the fingertips
    palm_mass: float = 0.5
    palm_inertia: float = 2e-3  # kg m², a 0.5 kg hand ~10 cm across
    finger_mass: float = 0.05
    finger_length: float = 0.05  # along the approach axis
    finger_width: float = 0.02  # across the closing axis
    finger_thickness: float = 0.01  # along the closing axis
    tip_beyond_tcp: float = 0.01  # the fingertips reach this far past the TCP
    max_opening: float = 0.08  # Franka hand: 8 cm between the pads
    # fingers: position motors with a force limit squeeze with at most `grip_force` each
    grip_force: float = 20.0
    finger_speed: float = 0.2  # m/s per finger
    coupling_force: float = 100.0  # N: the gear that keeps the two fingers symmetric
    finger_friction: float = 2.0  # against an object's 0.5: combined 1.0
    finger_spinning_friction: float = 0.02
    gripper_time: float = 0.35  # s allowed for an open or close (bounded)
    hold_opening: float = 0.004  # a closed gripper whose pads are further apart holds something
    # base: a fixed constraint to a moving target, force-limited (compliant, like an arm)
    drive_force: float = 150.0
    travel_speed: float = 0.5  # m/s, peak of a smooth (cosine) speed profile
    turn_speed: float = 3.0  # rad/s, peak
    # collision avoidance: lift, travel and descend this far above what lies below the path
    clearance: float = 0.05
    min_travel_height: float = 0.12
    # a motion is blocked when the gripper trails its target by this much for `blocked_time`
    lag_tolerance: float = 0.02
    turn_tolerance: float = 0.35  # rad
    blocked_time: float = 0.1
    max_keyframe_time: float = 6.0  # s of simulated time for one keyframe, motion and gripper
    settle_time: float = 0.1  # s of physics after every keyframe


GRIPPER = GripperParameters()


def rlbench_sim_version(gripper: GripperParameters = GRIPPER) -> str:
    """``rlbench-sim-1+<hash of the world physics, the gripper and the observation geometry>``."""
    from .cameras import CAMERAS
    from .geometry import BOUNDS, VIEW_SIZE, VOXELS

    geometry = {"bounds": BOUNDS.tolist(), "voxels": VOXELS, "view_size": VIEW_SIZE}
    payload = json.dumps([asdict(PHYSICS), asdict(gripper), [asdict(c) for c in CAMERAS.values()],
                          geometry], sort_keys=True).encode("utf-8")
    return f"{RLBENCH_SIM_VERSION_PREFIX}+{hashlib.sha256(payload).hexdigest()[:10]}"


RLBENCH_SIM_VERSION: str = rlbench_sim_version()
