"""Expert rollouts of the RLBench-style tasks: keyframes, outcomes, and what a camera saw.

A demonstration is kept only when its episode succeeds (RLBench discards failed demos too):
:func:`uanb.sim.demos.expert_episodes` serves both task families;
:func:`expert_success` reports the expert's success rate over consecutive seeds of a split,
none dropped, which is what the tests check (≥ 0.9).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import splits
from ..demos import play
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
    keep ``camera``'s RGB image before every keyframe and after the last one. ``success`` is the
    environment's ``info["success"]`` after the last keyframe."""
    played = play(env, seed, policy=policy)
    info = played.reset_info
    keyframes = [Keyframe.parse(s.action) for s in played.steps]
    frames, captions = [], []
    if camera:
        for k, (s, action) in enumerate(zip(played.steps, keyframes)):
            frames.append(s.obs[f"{camera}_rgb"])
            captions.append(f"{k}: {'open' if action.gripper_open else 'close'}"
                            f"{', avoid' if action.avoid_collisions else ''}")
        frames.append(played.final_obs[f"{camera}_rgb"])
        captions.append("success" if played.success else "failure")
    return Rollout(env.name, int(seed), info["variation"], info["instruction"], keyframes,
                   [s.info["motion"] for s in played.steps], played.success, frames, captions)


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
