"""The oracle solves every task: mean reward ≥ 0.9 on consecutive validation seeds, none dropped.

10 seeds per task in the fast suite, 50 under ``make test-slow``. The fast suite takes the tasks
in their training form; their variants (unseen colours, other sizes, tiny shapes), which share
the same expert code, run on 10 and 50 seeds under ``make test-slow``."""

from __future__ import annotations

import numpy as np
import pytest

import uanb.sim as sim
from uanb.sim.demos import collect_demos, rollout

MIN_MEAN_REWARD = 0.9


def _rewards(name: str, n: int) -> list[float]:
    with sim.make(name, render=False) as env:
        return [rollout(env, seed, keep_images=False).total_reward for seed in sim.seeds("validation", n)]


VARIANT_SUFFIXES = ("-unseen-colors", "-diff-sizes", "-tiny-shapes")


def _variants_slow(names: list[str]) -> list:
    """``names``, the variants of a task marked slow (the same expert as their training form)."""
    return [pytest.param(n, marks=pytest.mark.slow) if n.endswith(VARIANT_SUFFIXES) else n for n in names]


@pytest.mark.parametrize("name", _variants_slow(sim.task_names("ravens")))
def test_expert_mean_reward_is_at_least_0_9_on_10_consecutive_validation_seeds(name):
    rewards = _rewards(name, 10)
    assert len(rewards) == 10
    assert np.mean(rewards) >= MIN_MEAN_REWARD, rewards


@pytest.mark.slow
@pytest.mark.parametrize("name", sim.task_names("ravens"))
def test_expert_mean_reward_is_at_least_0_9_on_50_consecutive_validation_seeds(name):
    rewards = _rewards(name, 50)
    assert np.mean(rewards) >= MIN_MEAN_REWARD, rewards


def test_demonstrations_keep_only_successful_episodes_and_count_the_rest():
    demos, stats = collect_demos("put-block-in-bowl-seen-colors", "train", 3)
    assert len(demos) == stats.kept == 3 and all(d.success for d in demos)
    assert stats.tried == stats.kept + stats.discarded and stats.first_seed == 0
    step = demos[0].steps[0]
    assert step.color.shape == (320, 160, 3) and isinstance(step.instruction, str)
    assert demos[0].sim_version == sim.SIM_VERSION
