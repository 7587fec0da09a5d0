"""Stage 1, calibration data: each head's logits at the expert's state and the expert's flat index,
spooled per (task, split, size) in the run directory."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...artifacts import write_atomic
from ...threads import torch_threads
from .family import StudyFamily

# -- 1. calibration data ----------------------------------------------------------------------

@dataclass
class HeadData:
    """One head's spooled logits (memmap) and its targets, with the demo of each row: the expert's
    flat indices (N,), or target distributions shaped like the logits (a memmap of float16, e.g.
    RVT's per-view Gaussian heatmaps)."""

    logits: np.ndarray
    targets: np.ndarray
    demo: np.ndarray  # index of the demonstration (0 = first seed) of each row

    def first(self, n_demos: int | None) -> "HeadData":
        if n_demos is None:
            return self
        return self.demos(0, n_demos)

    def demos(self, start: int, n_demos: int) -> "HeadData":
        """The rows of demonstrations start, …, start + n_demos − 1 (rows are in demonstration order)."""
        lo, hi = np.searchsorted(self.demo, [start, start + n_demos], side="left")
        return HeadData(self.logits[lo:hi], self.targets[lo:hi], self.demo[lo:hi])


def _collect_dir(run_dir: Path, checkpoint_hash: str, task: str, split: str, n: int, start: int = 0) -> Path:
    return run_dir / "calibration" / checkpoint_hash[:16] / (f"{task}--{split}-{n}" + (f"@{start}" if start else ""))


def collect(policy: Any, family: StudyFamily, task: str, n_demos: int, split: str, run_dir: Path,
            progress: bool = True, start: int = 0) -> dict[str, HeadData]:
    """Spool every head's logits over the first ``n_demos`` successful expert demonstrations
    (consecutive seeds of ``split`` from its ``start``-th seed; ``"holdout"``: the validation seeds
    reserved for held-out calibration metrics), each head in its family's spool dtype."""
    from ...sim import splits
    from ...sim.demos import expert_episodes, seed_budget, tries_for

    if start and split == "holdout":
        raise ValueError("start applies to the splits of uanb.sim.splits.SPLITS, not to 'holdout'")
    out = _collect_dir(run_dir, policy.checkpoint_hash, task, split, n_demos, start)
    heads = family.heads
    target_kind = str(getattr(policy, "calibration_target", ""))  # RVT's: "gaussian" or "one_hot"
    if not (out / "meta.json").is_file():
        out.mkdir(parents=True, exist_ok=True)
        rows: dict[str, list[np.ndarray]] = {h: [] for h in heads}
        targets: dict[str, list[int]] = {h: [] for h in heads}
        demo: list[int] = []
        tries = (splits.validation_seeds("holdout", tries_for(n_demos)) if split == "holdout"
                 else seed_budget(split, n_demos, start))
        env = family.env_factory(task) if family.env_factory is not None else None
        run = expert_episodes(task, seeds=tries, n=n_demos, record=policy.calibration_logits,
                              begin=lambda seed: policy.begin_episode(task, seed), env=env)
        # the head runs serially here: one torch thread, the caller's count restored afterwards
        with torch_threads(1):
            try:
                for episode in run:
                    for s in (step.record for step in episode.steps):
                        for h in heads:
                            rows[h].append(np.asarray(s[h][0], dtype=family.spool_dtypes[h]))
                            target = s[h][1]
                            if isinstance(target, np.ndarray):  # a distribution, or one index per view
                                target = target.astype(np.float16 if target.dtype.kind == "f" else np.int64)
                            else:
                                target = int(target)
                            targets[h].append(target)
                        demo.append(len(run.kept) - 1)
                    del episode  # its full-precision maps, before the expert plays the next seed
                    if progress:
                        print(f"\r{task}: {len(run.kept)}/{n_demos} calibration demonstrations", end="", flush=True)
            finally:
                if env is not None:
                    env.close()
        if progress:
            print(flush=True)
        # every file is written under a private name and renamed into place, so a killed run or
        # a second run spooling the same cache never leaves a truncated file behind
        private = f".{os.getpid()}.tmp"
        for h in heads:
            spool = np.lib.format.open_memmap(out / f"{h}{private}.npy", mode="w+", dtype=family.spool_dtypes[h],
                                              shape=(len(rows[h]), *family.grids[h].shape))
            for i, r in enumerate(rows[h]):
                spool[i] = r
            spool.flush()
            del spool
            os.replace(out / f"{h}{private}.npy", out / f"{h}.npy")
        index_targets = {}
        for h in heads:
            if targets[h] and isinstance(targets[h][0], np.ndarray) and targets[h][0].dtype == np.float16:
                # distributions: a memmap beside the logits
                spool = np.lib.format.open_memmap(out / f"{h}-targets{private}.npy", mode="w+", dtype=np.float16,
                                                  shape=(len(targets[h]), *targets[h][0].shape))
                for i, q in enumerate(targets[h]):
                    spool[i] = q
                spool.flush()
                del spool
                os.replace(out / f"{h}-targets{private}.npy", out / f"{h}-targets.npy")
            else:
                index_targets[h] = np.array(targets[h])
        np.savez(out / f"targets{private}.npz", **index_targets, demo=np.array(demo))
        os.replace(out / f"targets{private}.npz", out / "targets.npz")
        meta = {"task": task, "split": split, "seeds": run.kept, "discarded": run.discarded, "rows": len(demo)}
        if target_kind:
            meta["calibration_target"] = target_kind
        write_atomic(out / "meta.json", json.dumps(meta) + "\n")
    stored = json.loads((out / "meta.json").read_text()).get("calibration_target", "")
    if stored != target_kind:
        raise ValueError(f"{out} holds calibration targets of kind {stored or 'index'!r}, this policy makes "
                         f"{target_kind or 'index'!r} ones; give each kind its own run directory")
    t = np.load(out / "targets.npz")
    return {h: HeadData(np.load(out / f"{h}.npy", mmap_mode="r"),
                        t[h] if h in t.files else np.load(out / f"{h}-targets.npy", mmap_mode="r"), t["demo"])
            for h in heads}


def spooled_seeds(policy: Any, task: str, split: str, n_demos: int, run_dir: Path, start: int = 0) -> list[int]:
    """The seeds of the demonstrations :func:`collect` spooled (in order)."""
    meta = _collect_dir(run_dir, policy.checkpoint_hash, task, split, n_demos, start) / "meta.json"
    return [int(s) for s in json.loads(meta.read_text())["seeds"]]
