"""Policies and environments that fail inside worker processes, for the executors' tests."""

from __future__ import annotations

import multiprocessing as mp
import os

from engine_fakes import LineEnv, SpikyPolicy


def make_policy_failing_in_workers() -> SpikyPolicy:
    """A policy that builds in the main process (the engine's probe) but not in a worker."""
    if mp.current_process().name != "MainProcess":
        raise RuntimeError("checkpoint not found in this worker (test)")
    return SpikyPolicy()


class DyingEnv(LineEnv):
    """Ends its process with exit code 3 when reset to ``seed == die_at``."""

    die_at = 4

    def reset(self, seed: int):
        if seed == self.die_at:
            os._exit(3)
        return super().reset(seed)


def make_dying_env(task: str) -> DyingEnv:
    return DyingEnv(task)
