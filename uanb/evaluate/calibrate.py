"""The calibration step: fit each head's temperature on calibration-split expert demonstrations.

For every step of an expert demonstration the policy reports, per head, its logits in the state
the expert was in and the flat index of the expert's action on that head's grid (for CLIPort the
place map is computed around the expert's pick, not the policy's). The logits are spooled to
disk (one ``.npy`` per head and step, float32) so a head of millions of cells never has to fit
in memory, and each head's temperature is fitted by :func:`uanb.calibration.fit_temperature`
streaming from those files — one T per head, or one shared T for all heads (PerAct/RVT style).
Only demonstrations that reach reward 1 are used. Temperatures are stored per (policy, task).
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
    """Run the expert on ``seeds``; spool each head's logits; keep only successful demos."""
    files: dict[str, list[Path]] = {}
    targets: dict[str, list[int]] = {}
    counts = {"demos": 0, "kept": 0, "steps": 0}
    for seed in seeds:
        policy.begin_episode(task, seed)
        obs, _ = env.reset(seed=seed)
        demo: list[dict[str, tuple[Any, int]]] = []
        total, done = 0.0, False
        while not done:
            action = env.oracle_action()
            demo.append({h: (np.asarray(lg, dtype=np.float32), int(i))
                         for h, (lg, i) in policy.calibration_logits(obs, action, env).items()})
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        counts["demos"] += 1
        if total < 1.0 - 1e-6:
            continue
        counts["kept"] += 1
        for step, heads in enumerate(demo):
            for head, (logits, index) in heads.items():
                path = spool / f"{head}-{seed}-{step}.npy"
                np.save(path, logits[None])
                files.setdefault(head, []).append(path)
                targets.setdefault(head, []).append(index)
            counts["steps"] += 1
    return files, targets, counts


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
