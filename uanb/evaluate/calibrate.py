"""The calibration step: fit each head's temperature on calibration-split expert demonstrations.

For every step of an expert demonstration the policy reports, per head, its logits in the state
the expert was in and the flat index of the expert's action on that head's grid (for CLIPort the
place map is computed around the expert's pick, not the policy's). The logits are spooled to
disk (one ``.npy`` per head and step, float32) so a head of millions of cells never has to fit
in memory, and each head's temperature is fitted by :func:`uanb.calibration.fit_temperature`
streaming from those files — one T per head, or one shared T for all heads (PerAct/RVT style).
Only successful demonstrations are used (the environment's ``info["success"]``, from
:func:`uanb.sim.demos.expert_episodes`). Each task's fit is a :class:`~uanb.calibration.PolicyCalibration`, kept in a
:class:`~uanb.calibration.CalibrationStore` under (policy, task, calibration-set size).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..calibration import CalibrationStore, PolicyCalibration


class CalibratablePolicy(Protocol):
    """A policy that can score the expert's action head by head."""

    checkpoint_hash: str

    def begin_episode(self, task: str, seed: int) -> None: ...

    def calibration_logits(self, obs: Mapping[str, Any], expert_action: Any, env: Any
                           ) -> Mapping[str, tuple[Any, Any]]:
        """{head: (logits shaped like the head's grid, expert's flat index on that grid, or a
        target distribution shaped like the logits)}. A policy whose head holds several softmaxes
        (RVT's views) names their trailing axes in ``calibration_event_ndim`` ({head: e})."""


def collect_demonstrations(policy: CalibratablePolicy, env: Any, task: str, seeds: Sequence[int],
                           spool: Path) -> tuple[dict[str, list[Path]], dict[str, list[int]], dict[str, int]]:
    """Run the expert on every one of ``seeds`` (:func:`uanb.sim.demos.expert_episodes`); spool
    each head's logits of the successful demonstrations; count demos tried, kept and steps."""
    from ..sim.demos import expert_episodes

    def logits(obs: Mapping[str, Any], action: Any, env: Any) -> dict[str, tuple[np.ndarray, Any]]:
        return {h: (np.asarray(lg, dtype=np.float32), _target(t))
                for h, (lg, t) in policy.calibration_logits(obs, action, env).items()}

    files: dict[str, list[Path]] = {}
    targets: dict[str, list[Any]] = {}
    steps = 0
    run = expert_episodes(task, seeds=seeds, env=env, record=logits,
                          begin=lambda seed: policy.begin_episode(task, seed))
    for episode in run:
        for step, s in enumerate(episode.steps):
            for head, (values, target) in s.record.items():
                path = spool / f"{head}-{episode.seed}-{step}.npy"
                np.save(path, values[None])
                if isinstance(target, np.ndarray):  # per-group indices or a distribution: spooled beside
                    target_path = spool / f"{head}-{episode.seed}-{step}-target.npy"
                    np.save(target_path, target[None])
                    target = target_path
                files.setdefault(head, []).append(path)
                targets.setdefault(head, []).append(target)
            steps += 1
    return files, targets, {"demos": run.tried, "kept": len(run.kept), "steps": steps}


def _target(t: Any) -> int | np.ndarray:
    """An expert's flat index (an integer), flat indices per softmax group (an integer array),
    or a target distribution (a float32 array)."""
    if isinstance(t, (int, np.integer)):
        return int(t)
    a = np.asarray(t)
    return a.astype(np.int64) if a.dtype.kind in "iu" else a.astype(np.float32)


def _chunks(paths: list[Path], targets: list[Any]) -> Callable[[], Any]:
    def source():
        for path, t in zip(paths, targets):
            target = np.load(t, mmap_mode="r") if isinstance(t, Path) else np.array([t])
            yield np.load(path, mmap_mode="r"), target
    return source


def calibrate(policy_factory: Callable[[], CalibratablePolicy], tasks: Sequence[str], seeds: Sequence[int],
              store: CalibrationStore, env_factory: Callable[[str], Any], shared: bool = False,
              heads: Sequence[str] | None = None) -> dict[str, dict[str, float]]:
    """Fit and store a :class:`~uanb.calibration.PolicyCalibration` per task from the expert
    demonstrations on ``seeds`` (its size is ``len(seeds)``, the demonstrations tried).

    ``shared=True`` fits one T for all heads (the sum of their NLLs); otherwise one T per head.
    Returns {task: {head: T}}.
    """
    policy = policy_factory()
    out = {}
    for task in tasks:
        env = env_factory(task)
        calibration = PolicyCalibration(policy.checkpoint_hash, task, len(seeds), shared=shared,
                                        heads=tuple(heads) if heads is not None else None,
                                        seeds=[int(s) for s in seeds])
        try:
            with tempfile.TemporaryDirectory(prefix="uanb-calibration-") as tmp:
                files, targets, counts = collect_demonstrations(policy, env, task, seeds, Path(tmp))
                if not files:
                    raise RuntimeError(f"task {task!r}: no successful expert demonstration among "
                                       f"{len(seeds)} calibration seeds")
                calibration.fit({h: _chunks(files[h], targets[h]) for h in files},
                                event_ndim=getattr(policy, "calibration_event_ndim", None))
                calibration.diagnostics_["demonstrations"] = counts
        finally:
            close = getattr(env, "close", None)
            if close:
                close()
        store.put(calibration)
        out[task] = dict(calibration.temperatures_)
    return out
