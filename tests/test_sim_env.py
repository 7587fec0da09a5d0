"""The environment's contract: registry, splits, observations, rewards, truncation, errors,
determinism (in one process and across processes), distractors."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import uanb.sim as sim
from uanb.sim import objects, splits
from uanb.sim.suction import Outcome, PickPlace

REQUIRED = [
    "stack-block-pyramid-seq-seen-colors", "stack-block-pyramid-seq-unseen-colors",
    "assembling-kits-seq-seen-colors", "assembling-kits-seq-unseen-colors",
    "packing-seen-objects-seq", "packing-seen-objects-group", "put-block-in-bowl-seen-colors",
    "towers-of-hanoi-seq-seen-colors", "stack-block-pyramid-seq-seen-colors-diff-sizes",
    "assembling-kits-seq-seen-colors-diff-sizes",
]
VAL = splits.seeds("validation", 3)


def test_registry_has_the_paper_tasks_and_rejects_unknown_names():
    names = sim.task_names("ravens")
    assert set(REQUIRED) <= set(names) and names == sorted(names)
    assert set(sim.PAPER_TASKS) <= set(names)
    with pytest.raises(ValueError, match="known tasks"):
        sim.make("stack-block-tower")


def test_seed_splits_are_disjoint_and_named_once():
    ranges = list(splits.SPLITS.values())
    for i, a in enumerate(ranges):
        for b in ranges[i + 1:]:
            assert not set(a) & set(b)
    assert splits.split_of(splits.seeds("test", 1)[0]) == "test"
    assert splits.mode_of(0) == "train" and splits.mode_of(VAL[0]) == "test"
    with pytest.raises(ValueError, match="overlap"):
        splits.check_disjoint({"a": range(0, 10), "b": range(5, 20)})
    with pytest.raises(ValueError):
        splits.seeds("calibration", 10**6)
    with pytest.raises(ValueError, match="no split"):
        splits.split_of(-1)


def test_sim_version_names_the_frozen_physics():
    assert sim.SIM_VERSION.startswith("ravens-sim-1+") and len(sim.SIM_VERSION) > len("ravens-sim-1+")
    from dataclasses import replace

    from uanb.sim.physics import sim_version
    assert sim_version(replace(sim.PHYSICS, lateral_friction=0.6)) != sim.SIM_VERSION


@pytest.mark.parametrize("name", REQUIRED)
def test_every_task_resets_to_goals_whose_maxima_sum_to_one(name):
    with sim.make(name, render=False) as env:
        obs, info = env.reset(seed=VAL[0])
        assert math.isclose(sum(g.max_reward for g in env.task.goals), 1.0)
        assert info["n_goals"] == len(env.task.goals) and info["sim_version"] == sim.SIM_VERSION
        assert isinstance(obs["instruction"], str) and obs["instruction"] == info["instruction"]
        assert env.max_steps >= len(env.task.goals)


def test_observation_shapes_dtypes_and_reward_bounds_over_an_expert_episode():
    with sim.make("stack-block-pyramid-seq-seen-colors") as env:
        obs, info = env.reset(seed=VAL[0])
        total = 0.0
        for _ in range(env.max_steps):
            assert obs["color"].shape == (320, 160, 3) and obs["color"].dtype == np.uint8
            assert obs["height"].shape == (320, 160) and obs["height"].dtype == np.float32
            assert 0.0 <= obs["height"].min() and obs["height"].max() <= 0.28
            obs, reward, terminated, truncated, info = env.step(env.oracle_action())
            assert -1.0 <= reward <= 1.0
            assert isinstance(info["outcome"], Outcome)
            total += reward
            if terminated or truncated:
                break
        assert terminated and not truncated and total == pytest.approx(1.0)
        assert obs["instruction"].startswith("done")
        with pytest.raises(RuntimeError, match="reset"):
            env.step({"pick": (0.5, 0.0, 0.0), "place": (0.5, 0.1, 0.0)})
        with pytest.raises(RuntimeError, match="reset"):
            env.oracle_action()


def test_episode_truncates_at_max_steps_when_every_pick_misses():
    with sim.make("towers-of-hanoi-seq-seen-colors", render=False) as env:
        env.reset(seed=VAL[0])
        ids, _ = env.world.ray_down(np.array([[0.26, -0.49]]))
        assert ids[0] == env.world.table.id  # an empty corner of the table
        miss = {"pick": (0.26, -0.49, 0.0), "place": (0.26, -0.45, 0.0)}
        for k in range(env.max_steps):
            obs, reward, terminated, truncated, info = env.step(miss)
            assert info["outcome"] is Outcome.MISSED and reward == 0.0 and not terminated
            assert truncated == (k == env.max_steps - 1)


def test_clear_errors_for_bad_actions_and_seedless_reset():
    with sim.make("put-block-in-bowl-seen-colors", render=False) as env:
        with pytest.raises(ValueError, match="explicit seed"):
            env.reset()
        env.reset(seed=VAL[0])
        with pytest.raises(ValueError, match="outside the workspace"):
            env.step({"pick": (0.9, 0.0, 0.0), "place": (0.5, 0.0, 0.0)})
        with pytest.raises(ValueError, match="outside the workspace"):
            env.step(PickPlace((0.5, 0.0, 0.0), (0.5, -0.6, 0.0)))
        with pytest.raises(ValueError, match="shape"):
            env.step(np.zeros(4))
        with pytest.raises(ValueError, match="finite"):
            env.step({"pick": (0.5, float("nan"), 0.0), "place": (0.5, 0.0, 0.0)})
        assert env.steps == 0  # rejected actions do not count


def _digest(name: str, seed: int) -> str:
    code = f"""
import hashlib, numpy as np, uanb.sim as sim
h = hashlib.sha256()
with sim.make({name!r}) as env:
    obs, _ = env.reset(seed={seed})
    h.update(obs["color"].tobytes()); h.update(obs["height"].tobytes())
    for _ in range(env.max_steps):
        obs, r, term, trunc, _ = env.step(env.oracle_action())
        h.update(obs["color"].tobytes()); h.update(obs["height"].tobytes()); h.update(np.float64(r).tobytes())
        if term or trunc:
            break
print(h.hexdigest())
"""
    return code


def _run_here(code: str) -> str:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(code, "<digest>", "exec"), {})
    return buf.getvalue().strip()


@pytest.mark.parametrize("name", ["stack-block-pyramid-seq-seen-colors-diff-sizes", "assembling-kits-seq-seen-colors"])
def test_same_seed_replays_identical_images_and_rewards_in_this_process(name):
    code = _digest(name, VAL[1])
    assert _run_here(code) == _run_here(code)
    assert _run_here(code) != _run_here(_digest(name, VAL[2]))


def test_same_seed_replays_identical_images_and_rewards_in_a_new_process():
    code = _digest("stack-block-pyramid-seq-seen-colors-diff-sizes", VAL[1])
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert other.stdout.strip().splitlines()[-1] == _run_here(code)


def test_a_reused_environment_replays_a_seed_exactly():
    with sim.make("packing-seen-objects-group") as env:
        first = env.reset(seed=VAL[0])[0]["color"].copy()
        env.step(env.oracle_action())
        env.reset(seed=VAL[1])
        again = env.reset(seed=VAL[0])[0]["color"]
        assert np.array_equal(first, again)


def test_distractor_scene_is_the_plain_scene_plus_six_small_cubes_of_task_colours():
    seed = VAL[0]
    with sim.make("stack-block-pyramid-seq-seen-colors") as plain, \
            sim.make("stack-block-pyramid-seq-seen-colors-diff-sizes") as noisy:
        plain.reset(seed=seed)
        noisy.reset(seed=seed)
        a = [plain.world.xy_yaw(b) for b in plain.task.objects]
        b = [noisy.world.xy_yaw(o) for o in noisy.task.objects]
        assert np.allclose(a, b, atol=2e-3)
        extra = [o for o in noisy.world.bodies.values() if o.role == "distractor"]
        assert len(extra) == 6
        task_colors = {o.design.color_name for o in noisy.task.objects}
        for d in extra:
            assert d.design.color_name in task_colors
            assert noisy.world.client.getDynamicsInfo(d.id, -1)[0] == pytest.approx(0.001)
            assert np.allclose(d.design.bounds()[1] - d.design.bounds()[0], 0.01)
            assert all(d not in g.objects for g in noisy.task.goals)


def test_a_pick_on_a_distractor_cube_lifts_the_distractor():
    with sim.make("stack-block-pyramid-seq-seen-colors-diff-sizes") as env:
        env.reset(seed=VAL[0])
        cube = next(o for o in env.world.bodies.values() if o.role == "distractor")
        x, y, _ = env.world.xy_yaw(cube)
        _, _, _, _, info = env.step({"pick": (x, y, 0.0), "place": (0.5, 0.0, 0.0)})
        assert info["outcome"] is Outcome.GRASPED_DISTRACTOR
        nx, ny, _ = env.world.xy_yaw(cube)
        assert math.hypot(nx - x, ny - y) > 0.05


def test_unseen_colour_tasks_use_evaluation_colours_off_the_training_split():
    with sim.make("stack-block-pyramid-seq-unseen-colors", render=False) as env:
        env.reset(seed=0)
        train = {o.design.color_name for o in env.task.objects}
        env.reset(seed=VAL[0])
        test = {o.design.color_name for o in env.task.objects}
    assert train <= set(objects.SEEN_COLORS) and test <= set(objects.UNSEEN_COLORS)
    assert test & set(objects.NEW_COLORS)


def test_kit_test_shapes_are_disjoint_from_training_shapes():
    assert not set(objects.TRAIN_SHAPES) & set(objects.TEST_SHAPES)
    assert len(objects.KIT_SHAPES) == 20
    with sim.make("assembling-kits-seq-seen-colors", render=False) as env:
        env.reset(seed=1)
        train = {o.design.tags[0] for o in env.task.objects}
        env.reset(seed=VAL[0])
        test = {o.design.tags[0] for o in env.task.objects}
    assert train <= set(objects.TRAIN_SHAPES) and test <= set(objects.TEST_SHAPES)


def test_expert_picks_spread_over_the_top_face_not_only_the_centre():
    with sim.make("stack-block-pyramid-seq-seen-colors", render=False) as env:
        env.reset(seed=VAL[0])
        body = env.task.goal_objects()[0]
        x, y, _ = env.world.xy_yaw(body)
        rng = np.random.default_rng(0)
        offsets = [math.hypot(a.pick[0] - x, a.pick[1] - y)
                   for a in (env.task.expert(env.world, rng) for _ in range(200))]
    assert max(offsets) > 0.014 and np.median(offsets) > 0.006  # up to the eroded edge
    assert max(offsets) < 0.02 * math.sqrt(2)
