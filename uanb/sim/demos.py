"""Expert rollouts and demonstrations: run the oracle, keep the episodes that reach reward 1.

As in Ravens, a demonstration is kept only when its episode's total reward reaches 1
(> 0.99); the others are discarded and counted, never silently dropped. Seeds are taken
consecutively from one split (:mod:`uanb.sim.splits`), so a demonstration set is named by
(task, split, first seed, count) and regenerated bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import splits
from .env import TabletopEnv
from .physics import SIM_VERSION
from .registry import make
from .suction import PickPlace

SUCCESS = 0.99


@dataclass
class Step:
    """One step of an episode: what was seen, what was done, what came of it."""

    color: np.ndarray | None
    height: np.ndarray | None
    instruction: str
    action: PickPlace
    reward: float
    outcome: str
    info: dict = field(default_factory=dict)


@dataclass
class Episode:
    task: str
    seed: int
    steps: list[Step]
    final_color: np.ndarray | None
    final_height: np.ndarray | None
    total_reward: float
    terminated: bool
    sim_version: str = SIM_VERSION
    physics_steps: int = 0

    @property
    def success(self) -> bool:
        return self.total_reward > SUCCESS


def rollout(env: TabletopEnv, seed: int, policy: Callable[[dict], object] | None = None,
            keep_images: bool = True) -> Episode:
    """Run one episode of ``env`` from ``seed`` with ``policy(obs)`` (default: the oracle)."""
    obs, _ = env.reset(seed=seed)
    steps: list[Step] = []
    terminated = False
    for _ in range(env.max_steps):  # bounded: truncation ends the loop at max_steps anyway
        action = PickPlace.parse(env.oracle_action() if policy is None else policy(obs))
        seen = (obs["color"], obs["height"]) if keep_images else (None, None)
        obs, reward, terminated, truncated, info = env.step(action)
        steps.append(Step(*seen, info["instruction"], action, reward, info["outcome"].value,
                          {k: v for k, v in info.items() if k != "outcome"}))
        if terminated or truncated:
            break
    return Episode(env.name, int(seed), steps, obs["color"] if keep_images else None,
                   obs["height"] if keep_images else None, float(env.total_reward), bool(terminated),
                   physics_steps=env.world.steps)


@dataclass
class DemoStats:
    task: str
    split: str
    kept: int
    discarded: int
    discarded_seeds: list[int]
    first_seed: int
    last_seed: int

    @property
    def tried(self) -> int:
        return self.kept + self.discarded


def collect_demos(task: str, split: str, n: int, start: int = 0, max_tries: int | None = None,
                  keep_images: bool = True) -> tuple[list[Episode], DemoStats]:
    """``n`` successful expert episodes from consecutive seeds of ``split``, and what was discarded."""
    max_tries = 2 * n + 10 if max_tries is None else max_tries
    available = len(splits.SPLITS[split]) - start
    candidates = splits.seeds(split, min(max_tries, available), start)
    kept, dropped = [], []
    with make(task, render=keep_images) as env:
        for seed in candidates:
            if len(kept) == n:
                break
            episode = rollout(env, seed, keep_images=keep_images)
            (kept if episode.success else dropped).append(episode if episode.success else seed)
    if len(kept) < n:
        raise RuntimeError(f"{task}: only {len(kept)} of {n} demonstrations succeeded in "
                           f"{len(kept) + len(dropped)} seeds of {split!r}")
    last = kept[-1].seed if kept else candidates[0]
    stats = DemoStats(task, split, len(kept), len(dropped), dropped, candidates[0], last)
    return kept, stats


def expert_success(names, split: str = "validation", n: int = 10, start: int = 0) -> list[dict]:
    """Per task: the oracle's mean reward over ``n`` consecutive seeds of ``split`` (none dropped),
    and how many of those episodes a demonstration set would discard (reward ≤ 0.99)."""
    rows = []
    for name in names:
        with make(name, render=False) as env:
            rewards = [rollout(env, seed, keep_images=False).total_reward
                       for seed in splits.seeds(split, n, start)]
        rows.append({"task": name, "episodes": n, "mean_reward": float(np.mean(rewards)),
                     "min_reward": float(np.min(rewards)),
                     "discarded": int(sum(r <= SUCCESS for r in rewards))})
    return rows
