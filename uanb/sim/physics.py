"""Every physical parameter of the simulator, in one frozen record, and its version string.

The values below were chosen before any head was trained, from Ravens' own settings where
Ravens has one (240 Hz, a suction tip that freezes the contacted object, a 50 N position
constraint, ~1 m/s travel and ~0.3 m/s descent) and from pybullet's defaults otherwise
(friction 0.5, 50 solver iterations, no restitution). They were then frozen by measurement,
not tuned to make any claim come out: the pick-offset curve of :mod:`uanb.teaching.mechanism`
(notebook 03) was measured *with* these numbers and is reported as it came out.

Measured with these numbers (``uanb.teaching.mechanism.offset_sweep``, 15 offsets 0–35 mm; block
16 directions, each of the 20 kit shapes 8 directions; 5280 real pick-and-places, 93 s on one
core): a 4 cm block is placed on target from every pick up to 20 mm from its centre, by 56 % of
picks at 22.5 mm, 19 % at 25 mm and none from 30 mm (50 % at 22.9 mm); the kit shapes, whose
strokes are 12 mm wide, from 80 % of picks at their centre (rings and C's have a hole there),
69 % at 20 mm and 12 % at 30 mm. With the place computed as if the pick were centred, every
pick 10 mm or more off centre fails the 1 cm pose match. The largest tilt of a held object in
those trials was 0.005°: the grasp is rigid, as Ravens' fixed constraint intends.

Checkpoints, demonstrations and results record :data:`SIM_VERSION`; a later change of any
number here changes the version, so stale artefacts are detected instead of silently mixed.
Do not retune these numbers to make a head or a method look better.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

SIM_VERSION_PREFIX = "ravens-sim-1"


@dataclass(frozen=True)
class PhysicsParameters:
    """The frozen physics of every world (SI units: m, s, kg, N, rad)."""

    # integration: fixed step, fixed iterations, deterministic pair ordering
    time_step: float = 1.0 / 240.0
    solver_iterations: int = 50
    gravity: float = -9.8
    # contact of every body (pybullet defaults, written down so they cannot drift)
    lateral_friction: float = 0.5
    spinning_friction: float = 0.001
    rolling_friction: float = 0.0001
    restitution: float = 0.0
    # object materials
    density: float = 500.0  # kg/m³ for procedurally built movable objects (light wood)
    distractor_mass: float = 0.001  # the authors' 1 cm distractor cubes
    # suction tool: a floating body held by a force-limited fixed constraint (compliant)
    tool_mass: float = 0.1
    # the inertia of a 0.1 kg, ~10 cm head (kg m²). A point-mass tool (the tip sphere's own
    # inertia, ~1e-7) makes the fixed grasp constraint ill-conditioned: the held object then
    # sags by 2–8° with the grasp offset, a solver artefact rather than physics.
    tool_inertia: float = 1e-4
    tip_radius: float = 0.0015  # nearly point-like, as Ravens' suction tip
    tool_max_force: float = 50.0
    travel_speed: float = 1.0  # m/s, free motion
    descent_speed: float = 0.3  # m/s, the last part of every descent, until contact
    travel_height: float = 0.32  # m above the table for every transfer (Ravens: 0.32)
    approach_clearance: float = 0.03  # fast descent ends this far above the surface below
    lift_height: float = 0.32
    motion_tolerance: float = 0.003  # m: a waypoint is reached within this distance
    max_wait_time: float = 0.25  # s of extra steps to let the tool catch up with a waypoint
    max_descent_time: float = 1.5  # s: a descent that finds no contact gives up
    # settling after release: bounded by simulated time, never unbounded
    settle_min_time: float = 0.1
    settle_max_time: float = 1.0
    settle_speed: float = 0.005  # m/s and rad/s: every movable body slower than this = settled
    reset_settle_time: float = 0.25  # s of physics after a scene is built
    # Bullet's deactivation: bodies at rest for 2 s stop being integrated until something
    # touches them (the grasped body and every body after a release are woken explicitly).
    # Halves the cost of scenes with many small or compound objects; deterministic.
    sleeping: bool = True


PHYSICS = PhysicsParameters()


def parameters_digest(*records: object) -> str:
    """Short sha256 of the JSON of dataclass records (stable across processes)."""
    payload = json.dumps([asdict(r) for r in records], sort_keys=True).encode("utf-8")
    return hashlib.sha256(payload).hexdigest()[:10]


def sim_version(physics: PhysicsParameters = PHYSICS) -> str:
    """``ravens-sim-1+<hash of the physics and camera settings>``."""
    from .camera import CAMERA

    return f"{SIM_VERSION_PREFIX}+{parameters_digest(physics, CAMERA)}"


SIM_VERSION: str = sim_version()
