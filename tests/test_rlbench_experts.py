"""The keyframe experts solve every RLBench-style task: success ≥ 0.9 on consecutive validation
seeds (10 in the fast suite, 50 under ``make test-slow``), printed, none dropped; and a head
that output exactly the expert's voxel (every keyframe snapped to its voxel centre) would too."""

from __future__ import annotations

from dataclasses import replace

import pytest

import uanb.sim.rlbench as rlb
from uanb.sim.rlbench.geometry import snap_to_voxel

MIN_SUCCESS = 0.9


def _successes(name: str, n: int, snap: int | None = None) -> list[bool]:
    out = []
    with rlb.make(name, observe=False) as env:
        for seed in rlb.seeds("validation", n):
            env.reset(seed=seed)
            reward = 0.0
            for _ in range(env.max_steps):
                action = env.oracle_action()
                if snap:
                    action = replace(action, position=tuple(snap_to_voxel(action.position, snap)))
                _, reward, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
            out.append(reward > 0)
    return out


def _check(name: str, n: int, snap: int | None = None) -> None:
    wins = _successes(name, n, snap)
    rate = sum(wins) / len(wins)
    where = f" (keyframes snapped to {snap}³ voxel centres)" if snap else ""
    print(f"{name}: expert success {rate:.2f} on {len(wins)} validation seeds{where}")
    assert len(wins) == n and rate >= MIN_SUCCESS, [s for s, ok in zip(rlb.seeds("validation", n), wins) if not ok]


@pytest.mark.parametrize("name", rlb.task_names())
def test_expert_succeeds_on_at_least_90_percent_of_10_consecutive_validation_seeds(name):
    _check(name, 10)


@pytest.mark.slow
@pytest.mark.parametrize("name", rlb.task_names())
def test_expert_succeeds_on_at_least_90_percent_of_50_consecutive_validation_seeds(name):
    _check(name, 50)


@pytest.mark.slow
@pytest.mark.parametrize("name", rlb.task_names())
def test_expert_snapped_to_the_kits_voxel_grid_still_succeeds(name):
    _check(name, 20, snap=rlb.VOXELS)
