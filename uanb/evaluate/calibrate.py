"""The calibration step: fit each head's temperature on calibration-split expert demonstrations.

For every step of an expert demonstration the policy reports, per head, its logits in the state
the expert was in and the flat index of the expert's action on that head's grid (for CLIPort the
place map is computed around the expert's pick, not the policy's). The logits are spooled to
disk (one ``.npy`` per head and step, float32) so a head of millions of cells never has to fit
in memory, and each head's temperature is fitted by :func:`uanb.calibration.fit_temperature`
streaming from those files — one T per head, or one shared T for all heads (PerAct/RVT style).
Only successful demonstrations are used (the environment's ``info["success"]``, from
:func:`uanb.sim.demos.expert_episodes`). Temperatures are stored per (policy, task).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..artifacts import to_jsonable, write_atomic
from ..calibration import fit_temperature


class CalibratablePolicy(Protocol):
    """A policy that can score the expert's action head by head."""

    checkpoint_hash: str

    def begin_episode(self, task: str, seed: int) -> None: ...

    def calibration_logits(self, obs: Mapping[str, Any], expert_action: Any, env: Any
                           ) -> Mapping[str, tuple[Any, int]]:
        """{head: (logits shaped like the head's grid, expert's flat index on that grid)}."""


class TemperatureStore:
    """Fitted temperatures in one JSON file, keyed by policy checkpoint hash and task."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    def _read(self) -> dict[str, Any]:
        if not self.path.is_file():
            return {}
        return json.loads(self.path.read_text(encoding="utf-8"))

    def get(self, checkpoint_hash: str, task: str) -> dict[str, float] | None:
        entry = self._read().get(checkpoint_hash, {}).get(task)
        return None if entry is None else {k: float(v) for k, v in entry["temperatures"].items()}

    def put(self, checkpoint_hash: str, task: str, temperatures: Mapping[str, float],
            details: Mapping[str, Any]) -> None:
        data = self._read()
        data.setdefault(checkpoint_hash, {})[task] = {"temperatures": dict(temperatures),
                                                      "details": to_jsonable(dict(details))}
        write_atomic(self.path, json.dumps(data, indent=2, sort_keys=True) + "\n")

    def temperatures(self, checkpoint_hash: str, tasks: Sequence[str]) -> dict[str, dict[str, float]]:
        """{task: {head: T}} for ``tasks``; KeyError names a task that was never calibrated."""
        out = {}
        for task in tasks:
            t = self.get(checkpoint_hash, task)
            if t is None:
                raise KeyError(f"no temperatures stored for task {task!r} and policy {checkpoint_hash!r}")
            out[task] = t
        return out


def collect_demonstrations(policy: CalibratablePolicy, env: Any, task: str, seeds: Sequence[int],
                           spool: Path) -> tuple[dict[str, list[Path]], dict[str, list[int]], dict[str, int]]:
    """Run the expert on every one of ``seeds`` (:func:`uanb.sim.demos.expert_episodes`); spool
    each head's logits of the successful demonstrations; count demos tried, kept and steps."""
    from ..sim.demos import expert_episodes

    def logits(obs: Mapping[str, Any], action: Any, env: Any) -> dict[str, tuple[np.ndarray, int]]:
        return {h: (np.asarray(lg, dtype=np.float32), int(i))
                for h, (lg, i) in policy.calibration_logits(obs, action, env).items()}

    files: dict[str, list[Path]] = {}
    targets: dict[str, list[int]] = {}
    steps = 0
    run = expert_episodes(task, seeds=seeds, env=env, record=logits,
                          begin=lambda seed: policy.begin_episode(task, seed))
    for episode in run:
        for step, s in enumerate(episode.steps):
            for head, (values, index) in s.record.items():
                path = spool / f"{head}-{episode.seed}-{step}.npy"
                np.save(path, values[None])
                files.setdefault(head, []).append(path)
                targets.setdefault(head, []).append(index)
            steps += 1
    return files, targets, {"demos": run.tried, "kept": len(run.kept), "steps": steps}


def _chunks(paths: list[Path], targets: list[int]) -> Callable[[], Any]:
    def source():
        for path, t in zip(paths, targets):
            yield np.load(path, mmap_mode="r"), np.array([t])
    return source


def calibrate(policy_factory: Callable[[], CalibratablePolicy], tasks: Sequence[str], seeds: Sequence[int],
              store: TemperatureStore, env_factory: Callable[[str], Any], shared: bool = False,
              heads: Sequence[str] | None = None) -> dict[str, dict[str, float]]:
    """Fit and store temperatures for each task from expert demonstrations on ``seeds``.

    ``shared=True`` fits one T for all heads (the sum of their NLLs); otherwise one T per head.
    Returns {task: {head: T}}.
    """
    policy = policy_factory()
    out = {}
    for task in tasks:
        env = env_factory(task)
        try:
            with tempfile.TemporaryDirectory(prefix="uanb-calibration-") as tmp:
                files, targets, counts = collect_demonstrations(policy, env, task, seeds, Path(tmp))
                if not files:
                    raise RuntimeError(f"task {task!r}: no successful expert demonstration among "
                                       f"{len(seeds)} calibration seeds")
                names = [h for h in files if heads is None or h in heads]
                details: dict[str, Any] = {"seeds": [int(s) for s in seeds], **counts, "shared": shared}
                if shared:
                    fit = fit_temperature([_chunks(files[h], targets[h]) for h in names])
                    temps = {h: fit.temperature for h in names}
                    details["fit"] = {"nll_before": fit.nll_before, "nll_after": fit.nll_after}
                else:
                    temps = {}
                    for h in names:
                        fit = fit_temperature(_chunks(files[h], targets[h]))
                        temps[h] = fit.temperature
                        details[f"fit_{h}"] = {"nll_before": fit.nll_before, "nll_after": fit.nll_after,
                                               "n": fit.n_samples}
        finally:
            close = getattr(env, "close", None)
            if close:
                close()
        store.put(policy.checkpoint_hash, task, temps, details)
        out[task] = temps
    return out
