"""The parallel-jaw gripper and keyframe motion: friction grasps, misses, bounded motion, no
teleporting, collision avoidance, and the frozen, versioned parameters."""

from __future__ import annotations

import math
from dataclasses import asdict, replace

import numpy as np
import pytest

from uanb.sim.objects import Design, block, box
from uanb.sim.rlbench import physics
from uanb.sim.rlbench.gripper import Gripper
from uanb.sim.rlbench.keyframe import Keyframe, Motion
from uanb.sim.world import World

SIDE = 0.04
AT = (0.5, 0.1)
G = physics.GRIPPER

#: the values frozen before any head was trained; a change here must change the version
FROZEN = {
    "palm_mass": 0.5, "palm_inertia": 2e-3, "finger_mass": 0.05, "finger_length": 0.05, "finger_width": 0.02,
    "finger_thickness": 0.01, "tip_beyond_tcp": 0.01, "max_opening": 0.08, "grip_force": 20.0,
    "finger_speed": 0.2, "coupling_force": 100.0, "finger_friction": 2.0, "finger_spinning_friction": 0.02,
    "gripper_time": 0.35, "hold_opening": 0.004, "drive_force": 150.0, "travel_speed": 0.5, "turn_speed": 3.0,
    "clearance": 0.05, "min_travel_height": 0.12, "lag_tolerance": 0.02, "turn_tolerance": 0.35,
    "blocked_time": 0.1, "max_keyframe_time": 6.0, "settle_time": 0.1,
}


def down(yaw_deg=0.0):
    return (180.0, 0.0, yaw_deg)


def _world_with_block():
    w = World()
    w.reset()
    b = w.add(block("red", SIDE), AT, 0.0)
    w.settle()
    g = Gripper(w)
    return w, b, g


def _grasp_and_lift(offset_xy=(0.0, 0.0), yaw=0.0):
    """Top-down grasp of a 4 cm block at an offset from its centre, then lift 15 cm."""
    w, b, g = _world_with_block()
    m = Motion(w, g)
    x, y = AT[0] + offset_xy[0], AT[1] + offset_xy[1]
    m.execute(Keyframe.from_euler((x, y, 0.1), down(yaw), True, True))
    m.execute(Keyframe.from_euler((x, y, SIDE / 2), down(yaw), True, False))
    closed = m.execute(Keyframe.from_euler((x, y, SIDE / 2), down(yaw), False, False))
    lifted = m.execute(Keyframe.from_euler((x, y, SIDE / 2 + 0.15), down(yaw), False, False))
    return w, b, g, m, closed, lifted


def test_gripper_parameters_are_frozen_and_named_by_the_version():
    assert asdict(G) == FROZEN, "the gripper's physics changed: update FROZEN *and* expect a new version"
    assert physics.RLBENCH_SIM_VERSION.startswith("rlbench-sim-1+")
    assert physics.rlbench_sim_version(replace(G, grip_force=21.0)) != physics.RLBENCH_SIM_VERSION
    assert physics.rlbench_sim_version() == physics.RLBENCH_SIM_VERSION


def test_a_centred_grasp_lifts_and_carries_the_block_by_friction_alone():
    w, b, g, m, closed, lifted = _grasp_and_lift()
    try:
        assert closed.held is b and lifted.held is b
        assert w.pose(b)[0][2] > SIDE / 2 + 0.14
        # nothing glues the block to the fingers: the only constraints are the hand's drive and
        # the gear that couples its two fingers
        assert w.client.getNumConstraints() == 2
        before = g.pose()[0] - w.pose(b)[0]
        m.execute(Keyframe.from_euler((0.3, -0.2, 0.25), down(90.0), False, True))
        after = g.pose()[0] - w.pose(b)[0]
        assert abs(after[2] - before[2]) < 0.005  # carried 0.3 m and turned 90° without slipping
        assert np.linalg.norm(after[:2]) < 0.005  # and still centred between the pads
        released = m.execute(Keyframe.from_euler((0.3, -0.2, 0.25), down(90.0), True, False))
        assert released.held is None
        w.settle()
        assert w.pose(b)[0][2] == pytest.approx(SIDE / 2, abs=2e-3)  # it fell to the table
    finally:
        w.close()


def test_a_grasp_that_misses_by_a_fingers_width_lifts_nothing():
    # across the finger's width (the hand's x axis is world −x at yaw 0 pointing down): the
    # fingers come down one finger width beyond the block's side and close on air
    miss = SIDE / 2 + G.finger_width / 2 + G.finger_width
    w, b, g, m, closed, lifted = _grasp_and_lift(offset_xy=(miss, 0.0))
    try:
        assert closed.held is None and lifted.held is None
        assert w.pose(b)[0][2] == pytest.approx(SIDE / 2, abs=2e-3)
    finally:
        w.close()
    # the same offset, half as far, still grasps: the failure is the miss, not the offset
    w, b, g, m, closed, lifted = _grasp_and_lift(offset_xy=(miss / 4, 0.0))
    try:
        assert lifted.held is b
    finally:
        w.close()


def _trace(m: Motion, g: Gripper):
    log = []
    m.on_step = lambda: log.append(g.pose()[0].copy())
    return log


def test_motion_is_bounded_in_speed_and_never_teleports():
    w, b, g = _world_with_block()
    try:
        m = Motion(w, g)
        log = _trace(m, g)
        start = g.pose()[0]
        r = m.execute(Keyframe.from_euler((0.8, -0.35, 0.3), down(45.0), True, False))
        assert r.status == "reached" and r.error < 0.005
        path = np.array([start] + log)
        speed = np.linalg.norm(np.diff(path, axis=0), axis=1) / w.physics.time_step
        assert speed.max() < 1.15 * G.travel_speed
        assert r.steps <= round(G.max_keyframe_time / w.physics.time_step)
    finally:
        w.close()


def test_an_unreachable_target_ends_the_keyframe_without_moving_anything():
    w, b, g = _world_with_block()
    try:
        m = Motion(w, g)
        before = g.pose()[0]
        r = m.execute(Keyframe.from_euler((0.5, -0.2, 0.0), down(), False, True))  # fingertips in the table
        assert r.status == "unreachable" and r.steps == 0
        assert np.allclose(g.pose()[0], before) and g.is_open
    finally:
        w.close()


def test_a_blocked_straight_motion_stops_where_it_is_and_avoidance_goes_over():
    w = World()
    w.reset()
    wall = Design("wall", (box((0.02, 0.2, 0.1), (0, 0, 0.1)),), (0.5, 0.5, 0.5, 1.0), fixed=True)
    w.add(wall, (0.5, 0.0))
    g = Gripper(w)
    try:
        m = Motion(w, g)
        m.execute(Keyframe.from_euler((0.35, 0.0, 0.08), down(), False, False))
        log = _trace(m, g)
        r = m.execute(Keyframe.from_euler((0.65, 0.0, 0.08), down(), False, False))
        assert r.status == "blocked"
        x = np.array(log)[:, 0]
        assert x.max() < 0.5 - 0.02 + 0.005  # stopped at the wall's face, not through it
        assert np.all(np.abs(np.diff(np.array(log), axis=0)).max(axis=1) < 0.01)  # no jumps
        assert g.is_open is False  # the gripper was not actuated
        log.clear()
        r = m.execute(Keyframe.from_euler((0.65, 0.0, 0.08), down(), False, True))
        assert r.status == "reached" and r.error < 0.005
        z = np.array(log)[:, 2]
        assert z.max() > 0.2 + G.clearance  # lifted over the wall's top
    finally:
        w.close()


def test_keyframes_parse_arrays_and_mappings_and_reject_bad_ones():
    kf = Keyframe.from_euler((0.5, 0.0, 0.2), (180.0, 0.0, 92.0), False, True)
    assert kf.rotation == (0, 36, 54)  # 92° → the nearest 5° bin, 90°
    assert Keyframe.parse(kf.as_array()) == kf
    assert Keyframe.parse({"position": kf.position, "rotation": kf.rotation, "gripper_open": False}) == kf
    with pytest.raises(ValueError, match="outside the workspace"):
        Keyframe.parse({"position": (1.2, 0.0, 0.2), "rotation": (0, 36, 36), "gripper_open": True})
    with pytest.raises(ValueError, match="finite"):
        Keyframe.parse(np.array([0.5, math.nan, 0.2, 0, 36, 36, 1, 1]))
    with pytest.raises(ValueError, match="integer bins"):
        Keyframe.parse(np.array([0.5, 0.0, 0.2, 0, 36, 72, 1, 1]))
    with pytest.raises(ValueError, match="shape"):
        Keyframe.parse(np.zeros(7))
    with pytest.raises(ValueError, match="missing"):
        Keyframe.parse({"position": (0.5, 0.0, 0.2)})
