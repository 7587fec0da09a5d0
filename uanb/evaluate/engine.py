"""``evaluate``: a paired, seed-major, resumable evaluation of methods on tasks.

Every method runs on the same episode seeds (common random numbers), so differences between
methods are paired. Jobs are submitted seed by seed (all tasks and methods of seed i before
seed i + 1). Finished episodes are appended to an :class:`EpisodeStore` as they arrive; a rerun
with the same configuration skips them and runs only what is missing.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from .. import __version__
from .._validate import check_seeds
from ..artifacts import code_commit
from .executors import Job, WorkerError, check_not_bootstrapping, run_inline, run_processes, run_ray
from .methods import Method, check_unique
from .registration import Registration, check_test_seeds
from .store import EpisodeStore, episode_key

EXECUTORS = ("inline", "local", "ray")


def default_env_factory(task: str) -> Any:
    """The kit's simulator registry: ``uanb.sim.make(task)``."""
    from .. import sim

    return sim.make(task)


#: the configuration-id formula of new episodes: 2 puts each task family's own simulator version
#: into the id (RLBench-style tasks the RLBench-style physics); 1, the old one, put the
#: Ravens-style version for every task. Each record says which formula keyed it (``id_formula``).
ID_FORMULA = 2


def _sim_version() -> str:
    """The Ravens-style simulator's version (formula 1's for every task)."""
    try:
        from ..sim import SIM_VERSION
    except Exception:  # the simulator is an optional extra
        return "unknown"
    return str(SIM_VERSION)


def sim_version_for(task: str, formula: int = ID_FORMULA) -> str:
    """The simulator version in the configuration id of an episode of ``task``: its family's
    (formula 2), or the Ravens-style one for every task (formula 1, records written before)."""
    if formula < 2:
        return _sim_version()
    try:
        from ..sim.registry import is_rlbench
    except Exception:  # the simulator is an optional extra
        return "unknown"
    if is_rlbench(task):
        from ..sim.rlbench.physics import RLBENCH_SIM_VERSION

        return str(RLBENCH_SIM_VERSION)
    return _sim_version()


def config_id(policy_hash: str, sim_version: str, method: Method, temperatures: Mapping[str, float],
              inference: str = "") -> str:
    """Identity of an episode's configuration: policy (weights and, when it has one, its
    inference setting such as ``"bf16"``), simulator, method and temperatures used."""
    used = {k: round(v, 12) for k, v in method.temperatures_used(temperatures).items()}
    policy = policy_hash + (f"|{inference}" if inference else "")
    blob = json.dumps({"policy": policy, "sim": sim_version, "method": method.to_dict(),
                       "temperatures": used}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def config_ids(policy: Any, tasks: Sequence[str], methods: Sequence[Method],
               temperatures: Mapping[str, Mapping[str, float]], unregistered: bool = False,
               formula: int = ID_FORMULA) -> dict[tuple[str, str], str]:
    """{(task, method name): :func:`config_id`} of ``policy``'s episodes as :func:`evaluate`
    stores them (its checkpoint hash and inference setting, each task's simulator version under
    ``formula``)."""
    inference = str(getattr(policy, "inference", "")) + ("|unregistered" if unregistered else "")
    policy_hash = str(getattr(policy, "checkpoint_hash", "unknown"))
    return {(task, m.name): config_id(policy_hash, sim_version_for(task, formula), m, temperatures.get(task, {}),
                                      inference)
            for task in tasks for m in methods}


def evaluate(
    policy_factory: Callable[[], Any],
    tasks: Sequence[str],
    methods: Sequence[Method],
    seeds: Sequence[int],
    store: EpisodeStore | str | os.PathLike[str],
    *,
    temperatures: Mapping[str, Mapping[str, float]] | None = None,
    env_factory: Callable[[str], Any] = default_env_factory,
    executor: str = "local",
    workers: int | None = None,
    torch_threads: int = 1,
    address: str | None = None,
    progress: bool = True,
    registration: Registration | None = None,
    unregistered: bool = False,
    read_only: bool = False,
) -> list[dict[str, Any]]:
    """Run every (task, seed, method) episode not yet in ``store``; return this config's records.

    ``policy_factory`` builds the policy (called once per worker; it must be picklable for the
    process and Ray executors: a module-level function or a ``functools.partial`` of one).
    ``temperatures[task][head]`` are the fitted temperatures used by methods with
    ``temperature="fitted"``. ``executor``: "local" (``workers`` processes, default one per
    core), "inline" (this process) or "ray" (``address`` of a cluster, or a local instance).

    When there is something to run, the store is checked writable and held for the run
    (:meth:`EpisodeStore.exclusive`): a second evaluation with episodes to run on the same
    store fails at once, naming this one's pid. A worker that cannot start, raises or dies
    stops the run with a WorkerError; the episodes finished before it stay in the store.

    Test-split seeds run only with a ``registration`` (what
    :func:`uanb.studies.preregistration.require_preregistered` returns for a committed plan that
    registers them) or ``unregistered=True`` (exploratory: the records carry
    ``"unregistered": true`` and a configuration id of their own, so they never count for a
    pre-registered table). ``read_only=True`` never runs an episode: it returns the stored
    records and raises RuntimeError if any asked-for episode is missing.
    """
    check_not_bootstrapping()
    methods = list(methods)
    check_unique(methods)
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    seeds = check_seeds(seeds)  # 11000.9, "11000" or True are not episode seeds
    if not tasks or not methods or not len(seeds):
        raise ValueError("evaluate needs at least one task, one method and one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError("seeds must be distinct: a repeated seed would repeat an episode")
    check_workers(workers)
    store = store if isinstance(store, EpisodeStore) else EpisodeStore(store)
    temperatures = {t: dict(v) for t, v in (temperatures or {}).items()}
    for m in methods:
        if m.uses_fitted_temperatures:
            missing = [t for t in tasks if not temperatures.get(t)]
            if missing:
                raise ValueError(f"method {m.name!r} needs fitted temperatures for tasks {missing}")

    probe = policy_factory()
    policy_hash = str(getattr(probe, "checkpoint_hash", "unknown"))
    policy_name = str(getattr(probe, "name", type(probe).__name__))
    synthetic = bool(getattr(probe, "synthetic", False))
    # the inference setting (e.g. bf16 autocast: other logits, other episodes) enters the ids
    ids = config_ids(probe, tasks, methods, temperatures, unregistered)
    # an episode stored under the old id formula (the Ravens-style simulator's version for every
    # task) is the same configuration: it counts as done and is returned, never run again
    legacy = config_ids(probe, tasks, methods, temperatures, unregistered, formula=1)
    del probe
    sims = {task: sim_version_for(task) for task in tasks}  # what each record says it ran on
    if not read_only:
        check_test_seeds(tasks, seeds, registration, unregistered, set(ids.values()))
    commit = code_commit()

    with contextlib.ExitStack() as held:
        done = store.keys()
        jobs = _missing_jobs(done, seeds, tasks, methods, ids, temperatures, legacy)
        if jobs and read_only:
            raise RuntimeError(f"{sum(len(j.methods) for j in jobs)} of the asked-for episodes are not in "
                               f"{store.path} (first: task {jobs[0].task}, seed {jobs[0].seed}); a read-only "
                               "evaluation never runs one")
        if jobs:  # checked writable and held before any episode runs
            held.enter_context(store.exclusive())
            done = store.keys()  # another run may have finished some meanwhile
            jobs = _missing_jobs(done, seeds, tasks, methods, ids, temperatures, legacy)
        total = sum(len(j.methods) for j in jobs)
        bar = _progress(total, progress, len(done))
        results = _dispatch(jobs, executor, workers, policy_factory, env_factory, torch_threads, address)
        stored = 0
        try:
            for batch in results:
                for rec in batch:
                    rec.update(config_id=ids[(rec["task"], rec["method"])], policy=policy_name,
                               checkpoint_hash=policy_hash, synthetic=synthetic,
                               sim_version=sims[rec["task"]], id_formula=ID_FORMULA,
                               code_commit=commit, uanb_version=__version__,
                               **({"unregistered": True} if unregistered else {}))
                store.append(batch)
                stored += len(batch)
                if bar is not None:
                    bar.update(len(batch))
        except WorkerError as exc:
            raise WorkerError(f"{exc}\nThe {stored} episodes finished before it are in {store.path}; "
                              "evaluate again to run the rest.") from exc.__cause__
        finally:
            close = getattr(results, "close", None)
            if close is not None:
                close()  # stops worker processes at once if the loop ends early
            if bar is not None:
                bar.close()
    wanted = set(ids.values()) | set(legacy.values())
    seed_set = {int(s) for s in seeds}
    return [r for r in store.records() if r["config_id"] in wanted and r["task"] in tasks
            and r["seed"] in seed_set]


def check_workers(workers: Any) -> None:
    """Refuse a worker count that is not a whole number >= 1 (None: one per core)."""
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1 (or None: one per core), got {workers!r}")


def _missing_jobs(done: set[str], seeds: Sequence[int], tasks: Sequence[str], methods: Sequence[Method],
                  ids: Mapping[tuple[str, str], str], temperatures: Mapping[str, Mapping[str, float]],
                  legacy: Mapping[tuple[str, str], str] | None = None) -> list[Job]:
    """Seed-major jobs of the (task, seed, method) episodes whose keys (under ``ids`` or the
    ``legacy`` formula's ids) are not in ``done``."""
    legacy = legacy or {}

    def stored(task: str, seed: int, name: str) -> bool:
        return any(episode_key({"config_id": i, "task": task, "seed": seed, "method": name}) in done
                   for i in {ids[(task, name)], legacy.get((task, name), ids[(task, name)])})

    jobs = []
    for seed in seeds:
        for task in tasks:
            todo = tuple(m.to_dict() for m in methods if not stored(task, seed, m.name))
            if todo:
                jobs.append(Job(task, int(seed), todo, temperatures.get(task, {})))
    return jobs


def _dispatch(jobs, executor, workers, policy_factory, env_factory, torch_threads, address):
    if not jobs:
        return iter(())
    n = workers or os.cpu_count() or 1
    if executor == "inline" or (executor == "local" and n == 1):
        return run_inline(jobs, policy_factory, env_factory, torch_threads)
    for name, obj in (("policy_factory", policy_factory), ("env_factory", env_factory)):
        try:
            pickle.dumps(obj)
        except Exception as exc:
            raise ValueError(f"{name} must be picklable for executor={executor!r} "
                             f"(use a module-level function or functools.partial): {exc}") from exc
    if executor == "ray":
        return run_ray(jobs, n, policy_factory, env_factory, torch_threads, address)
    return run_processes(jobs, min(n, len(jobs)), policy_factory, env_factory, torch_threads)


def _progress(total: int, enabled: bool, already: int):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="episode", desc=f"evaluate ({already} already in store)",
                dynamic_ncols=True)
