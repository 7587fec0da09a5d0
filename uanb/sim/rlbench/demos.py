"""Expert rollouts of the RLBench-style tasks: keyframes, outcomes, and what a camera saw.

A demonstration is kept only when its episode succeeds (RLBench discards failed demos too);
:func:`expert_success` reports the expert's success rate over consecutive seeds of a split,
none dropped, which is what the tests check (≥ 0.9).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import splits
from .keyframe import Keyframe
from .physics import RLBENCH_SIM_VERSION
from .registry import make


@dataclass
class Rollout:
    """One episode: its keyframes, what came of each, and optional camera frames."""

    task: str
    seed: int
    variation: int
    instruction: str
    keyframes: list[Keyframe]
    motions: list[str]
    success: bool
    frames: list[np.ndarray] = field(default_factory=list)  # before each keyframe, and after the last
    captions: list[str] = field(default_factory=list)
    sim_version: str = RLBENCH_SIM_VERSION


def rollout(env, seed: int, policy: Callable[[dict], object] | None = None, camera: str | None = None) -> Rollout:
    """Run one episode of ``env`` from ``seed`` with ``policy(obs)`` (default: the expert);
    keep ``camera``'s RGB image before every keyframe and after the last one."""
    obs, info = env.reset(seed=seed)
    keyframes, motions, frames, captions = [], [], [], []
    success = False
    for k in range(env.max_steps):
        action = Keyframe.parse(env.oracle_action() if policy is None else policy(obs))
        if camera:
            frames.append(obs[f"{camera}_rgb"])
            captions.append(f"{k}: {'open' if action.gripper_open else 'close'}"
                            f"{', avoid' if action.avoid_collisions else ''}")
        obs, reward, terminated, truncated, step = env.step(action)
        keyframes.append(action)
        motions.append(step["motion"])
        success = reward > 0
        if terminated or truncated:
            break
    if camera:
        frames.append(obs[f"{camera}_rgb"])
        captions.append("success" if success else "failure")
    return Rollout(env.name, int(seed), info["variation"], info["instruction"], keyframes, motions, success,
                   frames, captions)


def expert_success(names, split: str = "validation", n: int = 10, start: int = 0) -> list[dict]:
    """Per task: the expert's success rate over ``n`` consecutive seeds of ``split`` (none dropped)."""
    rows = []
    for name in names:
        with make(name, observe=False) as env:
            runs = [rollout(env, seed) for seed in splits.seeds(split, n, start)]
        rows.append({"task": name, "episodes": n, "success": float(np.mean([r.success for r in runs])),
                     "keyframes": float(np.mean([len(r.keyframes) for r in runs])),
                     "blocked": int(sum(m == "blocked" for r in runs for m in r.motions))})
    return rows
