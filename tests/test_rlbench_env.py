"""The RLBench-style environment's contract: registry, variations and descriptions, errors,
truncation at 25 keyframes, and determinism in one process and across processes."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import uanb.sim as sim
import uanb.sim.rlbench as rlb
from uanb.sim.rlbench.keyframe import Keyframe

VAL = rlb.seeds("validation", 3)


def test_registry_has_at_least_eight_tasks_mostly_peracts_and_rejects_unknown_names():
    names = rlb.task_names()
    assert len(names) >= 8 and names == sorted(names)
    assert len(set(names) & set(rlb.PERACT_TASKS)) >= 7 and len(rlb.PERACT_TASKS) == 18
    with pytest.raises(ValueError, match="known tasks"):
        rlb.make("open_fridge")
    with sim.make("stack-block-pyramid-seq-seen-colors", render=False) as ravens:
        assert ravens.name == "stack-block-pyramid-seq-seen-colors"
    with sim.make("open_drawer", render=False) as drawer:  # one registry for both families
        assert drawer.name == "open_drawer"
    assert set(names) <= set(sim.task_names()) and not set(names) & set(sim.task_names("ravens"))


@pytest.mark.parametrize("name", rlb.task_names())
def test_every_task_resets_to_one_of_its_variations_with_its_descriptions(name):
    with rlb.make(name, observe=False) as env:
        _, info = env.reset(seed=VAL[0])
        assert 0 <= info["variation"] < info["variation_count"] == env.task.variation_count
        assert info["instruction"] in info["descriptions"] and len(info["descriptions"]) >= 3
        assert info["max_steps"] == 25 and info["sim_version"] == rlb.RLBENCH_SIM_VERSION
        last = env.task.variation_count - 1
        _, fixed = env.reset(seed=VAL[0], options={"variation": last})
        assert fixed["variation"] == last
        with pytest.raises(ValueError, match="variation"):
            env.reset(seed=VAL[0], options={"variation": last + 1})


def test_variations_and_language_follow_rlbench():
    counts = {name: rlb.make_task(name).variation_count for name in rlb.task_names()}
    assert counts["stack_blocks"] == 60 and counts["push_buttons"] == 50 and counts["open_drawer"] == 3
    assert counts["reach_target"] == 20 and counts["slide_block_to_color_target"] == 4
    with rlb.make("stack_blocks", observe=False) as env:
        _, info = env.reset(seed=VAL[0], options={"variation": 4 * 3 + 1})  # blue, three cubes
        assert "place three of the blue cubes on top of each other" in info["descriptions"]
    with rlb.make("push_buttons", observe=False) as env:
        _, info = env.reset(seed=VAL[0], options={"variation": 2})
        assert info["descriptions"][0] == ("push the maroon button, then push the green button, "
                                           "then push the blue button")


def test_an_action_outside_the_workspace_raises_a_clear_error_and_is_not_counted():
    with rlb.make("reach_target", observe=False) as env:
        with pytest.raises(ValueError, match="explicit seed"):
            env.reset()
        env.reset(seed=VAL[0])
        with pytest.raises(ValueError, match=r"outside the workspace x in \[0.0, 1.0\]"):
            env.step(Keyframe((1.3, 0.0, 0.2), (0, 36, 36), True, True))
        with pytest.raises(ValueError, match="outside the workspace"):
            env.step({"position": (0.5, 0.0, -0.2), "rotation": (0, 36, 36), "gripper_open": True})
        with pytest.raises(ValueError, match="integer bins"):
            env.step(np.array([0.5, 0.0, 0.2, 0, 36, 99, 1, 1]))
        assert env.steps == 0


def test_an_episode_is_truncated_after_25_keyframes_that_do_nothing():
    with rlb.make("open_drawer", observe=False) as env:
        env.reset(seed=VAL[0])
        idle = Keyframe.from_euler((0.2, -0.3, 0.3), (180, 0, 0), True, True)
        for k in range(25):
            _, reward, terminated, truncated, info = env.step(idle)
            assert reward == 0.0 and not terminated and truncated == (k == 24)
        with pytest.raises(RuntimeError, match="reset"):
            env.step(idle)
        with pytest.raises(RuntimeError, match="reset"):
            env.oracle_action()


def test_success_is_read_from_the_physics_not_from_the_expert():
    with rlb.make("open_drawer", observe=False) as env:
        env.reset(seed=VAL[0])
        cab, k = env.task.cabinet, env.task.variation
        assert not env.task.success(env.world, env.gripper)
        env.world.client.resetJointState(cab.body.id, k, 0.16)  # someone else opened it
        assert env.task.success(env.world, env.gripper)


DIGEST = """
import hashlib, numpy as np, uanb.sim.rlbench as rlb
h = hashlib.sha256()
with rlb.make({name!r}) as env:
    obs, info = env.reset(seed={seed})
    h.update(info["instruction"].encode())
    for _ in range(25):
        for key in ("front_rgb", "overhead_depth", "point_cloud"):
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        h.update(obs["voxels"].index.tobytes()); h.update(obs["views"].rgb.tobytes())
        obs, r, term, trunc, _ = env.step(env.oracle_action())
        h.update(np.float64(r).tobytes())
        if term or trunc:
            break
print(h.hexdigest())
"""


def _here(code: str) -> str:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(code, "<digest>", "exec"), {})
    return buf.getvalue().strip().splitlines()[-1]


def test_same_seed_replays_identical_observations_and_rewards_in_this_process_and_a_new_one():
    code = DIGEST.format(name="put_item_in_drawer", seed=VAL[1])
    here = _here(code)
    assert here == _here(code)
    assert here != _here(DIGEST.format(name="put_item_in_drawer", seed=VAL[2]))
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert other.stdout.strip().splitlines()[-1] == here
