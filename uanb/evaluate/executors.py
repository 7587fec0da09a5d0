"""Where episodes run: this process, local worker processes, or a Ray cluster.

A job is one (task, seed) with every method: the methods of a seed run back to back on the
same worker, and jobs are submitted seed by seed, so at any moment the finished part of an
evaluation is a paired comparison. Each worker builds its policy once and one environment per
task, and fixes torch to ``torch_threads`` threads (two-thread torch ops stall when the other
core is busy). Episodes are deterministic given (task, seed), so records do not depend on the
executor or the number of workers. Local workers fail fast: one that cannot build its policy,
raises, or dies stops the run with a :class:`WorkerError` that carries its error.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from .decoding import DecodeCache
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
        cache = DecodeCache()  # shared by the methods of this (task, seed) only
        return [run_episode(env, self.policy, Method.from_dict(m), job.temperatures, job.task, job.seed, cache)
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


def _torch_threads() -> int | None:
    """torch's thread count in this process (None without torch: nothing to restore)."""
    import sys

    if "torch" not in sys.modules and not _torch_available():
        return None
    import torch

    return int(torch.get_num_threads())


def _torch_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("torch") is not None


def run_inline(jobs: Iterable[Job], policy_factory, env_factory, torch_threads: int | None = None
               ) -> Iterator[list[dict[str, Any]]]:
    """Run every job in this process, in order, with torch at ``torch_threads`` threads while it
    runs (a head run serially contends with nothing else of its own) and the process's thread
    count restored afterwards, however the run ends."""
    previous = _torch_threads()
    worker = Worker(policy_factory, env_factory, torch_threads)
    try:
        for job in jobs:
            yield worker.run(job)
    finally:
        worker.close()
        if previous is not None:
            _set_torch_threads(previous)


GUARD_HINT = ("Hint: worker processes are started with the 'spawn' method, which re-imports the main "
              "script in each worker, so a script must call evaluate() under "
              "`if __name__ == \"__main__\":`.")


class WorkerError(RuntimeError):
    """A worker process could not start, raised running an episode, or died."""


def check_not_bootstrapping() -> None:
    """Raise WorkerError when called while a spawned worker re-imports the main script.

    That happens when a script calls ``evaluate`` at module level without a
    ``__main__`` guard; running on would start workers inside every worker.
    """
    if getattr(mp.current_process(), "_inheriting", False):  # multiprocessing's own test for this
        raise WorkerError(f"evaluate() was called while a worker process was starting. {GUARD_HINT}")


_PROCESS_WORKER: Worker | None = None  # one per worker process, set by the pool initializer
_INIT_ERROR: str | None = None  # why that worker could not be built (reported by its first job)


def _init_process(policy_factory, env_factory, torch_threads) -> None:
    global _PROCESS_WORKER, _INIT_ERROR
    os.environ.setdefault("OMP_NUM_THREADS", str(torch_threads or 1))
    try:
        _PROCESS_WORKER = Worker(policy_factory, env_factory, torch_threads)
    except BaseException:  # an initializer that raises would only be logged by the pool
        _INIT_ERROR = traceback.format_exc()


def _run_in_process(job: Job) -> list[dict[str, Any]]:
    if _PROCESS_WORKER is None:
        raise WorkerError(f"worker process {os.getpid()} could not build its policy and environment:\n"
                          f"{_INIT_ERROR or 'its initializer did not run'}")
    return _PROCESS_WORKER.run(job)


def run_processes(jobs: list[Job], workers: int, policy_factory, env_factory, torch_threads: int = 1
                  ) -> Iterator[list[dict[str, Any]]]:
    """Run jobs on ``workers`` spawned processes, yielding results as they finish.

    Fails fast: when a worker cannot start, raises in a job, or dies, the results already
    finished are yielded, the other workers are stopped, and WorkerError says which job and
    why (with the ``__main__``-guard hint where it may be the cause).
    """
    pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_process,
                               initargs=(policy_factory, env_factory, torch_threads))
    pending: dict[Future, int] = {}
    failures: list[tuple[int, BaseException]] = []  # (job index, error), in the order seen
    procs: list[Any] = []
    try:
        pending = {pool.submit(_run_in_process, job): i for i, job in enumerate(jobs)}
        while pending and not failures:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                if fut.exception() is None:
                    yield fut.result()
                else:
                    failures.append((i, fut.exception()))
        if failures:
            procs = _processes(pool)  # read their exit codes once the pool has joined them
            for fut in [f for f in pending if f.done() and f.exception() is None]:
                yield fut.result()  # finished alongside the failure: keep it
    finally:
        if pending or failures:
            _stop(pool)
        else:
            pool.shutdown(wait=True)
    if failures:
        first = failures[0][1]
        if isinstance(first, BrokenProcessPool):  # every unfinished job fails: the oldest were in flight
            suspects = [jobs[i] for i in sorted(i for i, _ in failures)[:workers]]
        else:
            suspects = [jobs[failures[0][0]]]
        raise _worker_error(suspects, first, _exit_codes(procs)) from first


def _processes(pool: ProcessPoolExecutor) -> list[Any]:
    return list((getattr(pool, "_processes", None) or {}).values())  # private: best effort


def _exit_codes(procs: list[Any]) -> list[int]:
    """Exit codes of workers that ended on their own (not those terminated after the failure)."""
    return sorted({p.exitcode for p in procs if p.exitcode not in (None, 0, -signal.SIGTERM)})


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the jobs not started and end the workers now (their jobs in flight are lost)."""
    procs = _processes(pool)  # shutdown() forgets them
    for proc in procs:
        if proc.is_alive():
            proc.terminate()  # the pool sees broken workers, fails what is pending, and joins them
    pool.shutdown(wait=True, cancel_futures=True)
    for proc in procs:
        proc.join()


def _worker_error(suspects: list[Job], exc: BaseException, exit_codes: list[int]) -> WorkerError:
    where = "; ".join(f"task {j.task!r}, seed {j.seed}" for j in suspects)
    if isinstance(exc, WorkerError):
        return WorkerError(f"{exc}\n(reported by its job: {where}.) {GUARD_HINT}")
    if isinstance(exc, BrokenProcessPool):
        code = f" (exit code {', '.join(map(str, exit_codes))})" if exit_codes else ""
        return WorkerError(f"a worker process died{code} while running one of the jobs in flight ({where}) "
                           "or before it started: a crash in native code, os._exit, or a kill (e.g. for "
                           f"memory); its own error, if it printed one, is on stderr. {GUARD_HINT}")
    return WorkerError(f"running {where} in a worker process raised {type(exc).__name__}: {exc}")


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
