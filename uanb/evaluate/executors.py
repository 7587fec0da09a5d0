"""Where episodes run: this process, local worker processes, or a Ray cluster.

A job is one (task, seed) with every method: the methods of a seed run back to back on the
same worker, and jobs are submitted seed by seed, so at any moment the finished part of an
evaluation is a paired comparison. Each worker builds its policy once and one environment per
task, and fixes torch to ``torch_threads`` threads (two-thread torch ops stall when the other
core is busy). Episodes are deterministic given (task, seed), so records do not depend on the
executor or the number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from .methods import Method
from .policy import run_episode


@dataclass(frozen=True)
class Job:
    """Every method on one (task, seed)."""

    task: str
    seed: int
    methods: tuple[dict[str, Any], ...]
    temperatures: Mapping[str, float]


class Worker:
    """A policy and one environment per task, built once per process."""

    def __init__(self, policy_factory: Callable[[], Any], env_factory: Callable[[str], Any],
                 torch_threads: int | None = 1) -> None:
        if torch_threads is not None:
            _set_torch_threads(torch_threads)
        self.policy = policy_factory()
        self.env_factory = env_factory
        self.envs: dict[str, Any] = {}

    def run(self, job: Job) -> list[dict[str, Any]]:
        env = self.envs.get(job.task)
        if env is None:
            env = self.envs[job.task] = self.env_factory(job.task)
        return [run_episode(env, self.policy, Method.from_dict(m), job.temperatures, job.task, job.seed)
                for m in job.methods]

    def close(self) -> None:
        for env in self.envs.values():
            close = getattr(env, "close", None)
            if close:
                close()
        self.envs.clear()


def _set_torch_threads(n: int) -> None:
    import sys

    if "torch" in sys.modules or _torch_available():
        import torch

        torch.set_num_threads(n)


def _torch_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("torch") is not None


def run_inline(jobs: Iterable[Job], policy_factory, env_factory, torch_threads: int | None = None
               ) -> Iterator[list[dict[str, Any]]]:
    """Run every job in this process, in order."""
    worker = Worker(policy_factory, env_factory, torch_threads)
    try:
        for job in jobs:
            yield worker.run(job)
    finally:
        worker.close()


_PROCESS_WORKER: Worker | None = None  # one per worker process, set by the pool initializer


def _init_process(policy_factory, env_factory, torch_threads) -> None:
    global _PROCESS_WORKER
    os.environ.setdefault("OMP_NUM_THREADS", str(torch_threads or 1))
    _PROCESS_WORKER = Worker(policy_factory, env_factory, torch_threads)


def _run_in_process(job: Job) -> list[dict[str, Any]]:
    assert _PROCESS_WORKER is not None, "worker process was not initialised"
    return _PROCESS_WORKER.run(job)


def run_processes(jobs: list[Job], workers: int, policy_factory, env_factory, torch_threads: int = 1
                  ) -> Iterator[list[dict[str, Any]]]:
    """Run jobs on ``workers`` spawned processes, yielding results as they finish."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers, initializer=_init_process,
                  initargs=(policy_factory, env_factory, torch_threads)) as pool:
        yield from pool.imap_unordered(_run_in_process, jobs, chunksize=1)


def run_ray(jobs: list[Job], workers: int, policy_factory, env_factory, torch_threads: int = 1,
            address: str | None = None) -> Iterator[list[dict[str, Any]]]:
    """Run jobs on ``workers`` Ray actors (a local Ray instance unless ``address`` is given)."""
    try:
        import ray
        from ray.util import ActorPool
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError("executor='ray' needs the 'cluster' extra: pip install ray") from exc
    started = False
    if not ray.is_initialized():
        ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
        started = True
    try:
        actor_cls = ray.remote(num_cpus=1)(Worker)
        actors = [actor_cls.remote(policy_factory, env_factory, torch_threads) for _ in range(workers)]
        pool = ActorPool(actors)
        yield from pool.map_unordered(lambda actor, job: actor.run.remote(job), jobs)
    finally:
        if started:
            ray.shutdown()
