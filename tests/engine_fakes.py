"""A tiny deterministic environment and heatmap policy for testing the evaluation engine.

Not a task of the kit: a 1-D line of 24 cells with a hidden target; each of 3 steps rewards
1/3 when the chosen cell is within one cell of the target, and the episode succeeds on 3 hits
(``info["success"]``). The policy's logits have a broad bump on the target and, on some steps,
an isolated spike elsewhere, all drawn from (seed, step), so greedy and neighbourhood selection
differ in a known way.
"""

from __future__ import annotations

import time

import numpy as np

from uanb.geometry import Grid

CELLS = 24
GRID = Grid.of((CELLS,), spacing=1.0, units="cell")


class LineEnv:
    max_steps = 3

    def __init__(self, task: str, delay: float = 0.0) -> None:
        self.task, self.delay = task, delay
        self.offset = 5 if task.endswith("b") else 0

    def reset(self, seed: int):
        self.rng = np.random.default_rng(seed + 1000 * self.offset)
        self.target = int(self.rng.integers(3, CELLS - 3))
        self.t, self.hits = 0, 0
        return {"step": 0, "target_hint": self.target}, {}

    def step(self, action: int):
        if self.delay:
            time.sleep(self.delay)
        self.t += 1
        hit = abs(int(action) - self.target) <= 1
        self.hits += hit
        reward = (1 / 3) if hit else 0.0
        truncated = self.t >= self.max_steps
        info = {"outcome": "hit" if hit else "miss", "success": self.hits == self.max_steps}
        return {"step": self.t, "target_hint": self.target}, reward, False, truncated, info

    def oracle_action(self) -> int:
        return self.target

    def close(self) -> None:
        pass


class SpikyPolicy:
    name = "spiky-test-policy"
    checkpoint_hash = "test-0"
    synthetic = True

    def begin_episode(self, task: str, seed: int) -> None:
        self.rng = np.random.default_rng([seed, len(task)])

    def logits(self, obs) -> np.ndarray:
        x = np.arange(CELLS)
        logits = -((x - obs["target_hint"]) ** 2) / (2 * 2.0**2) * 3.0
        if self.rng.uniform() < 0.5:
            spike = int(self.rng.integers(0, CELLS))
            if abs(spike - obs["target_hint"]) > 3:
                logits[spike] = 1.0
        return logits

    def act(self, obs, decoder, env):
        return decoder.choose("pick", self.logits(obs), GRID).index[0]

    def calibration_logits(self, obs, expert_action, env):
        return {"pick": (self.logits(obs), int(expert_action))}


def make_policy() -> SpikyPolicy:
    return SpikyPolicy()


def make_env(task: str) -> LineEnv:
    return LineEnv(task)


def make_slow_env(task: str) -> LineEnv:
    return LineEnv(task, delay=0.01)
