"""Pre-training the kit's keyframe heads (PerAct- and RVT-style): one configuration, one export.

Both heads learn from the same keyframe demonstrations (:mod:`uanb.train.keyframes`: the kit's
experts, train split only, PerAct's SE(3) augmentation) with the kit's one pre-training loop
(:func:`uanb.train.loop.train_loop`: budget, learning-rate schedule, validation-loss checkpoint
selection, resume). What differs is a :class:`KeyframeFamily`: the untrained head, how rows
become its batch (voxels or rendered views), and its per-sample losses.

The budget and stopping rule are fields of :class:`KeyframeTrainConfig`, fixed before training
and named with the weights they make (each family's ``CONFIGS``); validation loss is measured on
keyframe demonstrations from the validation seeds reserved for checkpoint selection
(11 000–11 099), without augmentation. :func:`export` writes the chosen weights (a plain state
dict) and their provenance (family, configuration, demonstration seeds, code commit, sha256,
curve).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from .. import __version__
from ..artifacts import code_commit, repo_root, write_atomic
from ..heads.frozen import state_dict_sha256
from ..sim.rlbench.registry import task_names
from ..threads import torch_threads
from . import demos as demo_io
from .cliport import file_sha256, weights_dir
from .keyframes import MAX_SHIFT, MAX_YAW, Keyframes
from .loop import LoopResult, check_config, load_parent, train_loop

#: every RLBench-style task of the kit (PerAct's tasks that the kit has, and reach_target)
TRAIN_TASKS: tuple[str, ...] = tuple(task_names())
LOSS_TERMS: tuple[str, ...] = ("translation", "rotation", "gripper", "collision")


@dataclass(frozen=True)
class KeyframeTrainConfig:
    """Everything that decides the trained weights (fixed before any test-split evaluation)."""

    tasks: tuple[str, ...] = TRAIN_TASKS
    demos_per_task: int = 100  # train split, seeds from index 0 (PerAct: 100 per task)
    val_demos_per_task: int = 10  # validation split, checkpoint-selection seeds
    steps: int = 12_000
    batch: int = 8
    lr: float = 3e-4
    lr_final: float = 1e-5
    warmup: int = 200
    weight_decay: float = 0.0
    eval_every: int = 500
    augment: bool = True
    max_shift: float = MAX_SHIFT  # m per axis
    max_yaw: float = MAX_YAW  # degrees
    bf16: bool = True
    seed: int = 0
    head_seed: int = 0
    checkpoint_seconds: float = 180.0
    chunk: int = 50  # demonstrations per cached piece
    lr_schedule: str = "plateau"
    patience: int = 2
    lr_decay: float = 0.3
    architecture: tuple[tuple[str, int], ...] = ()  # the head's keyword overrides (name, value)
    parent: str = ""  # a continuation: the committed weights it starts from (name or folder/name)
    parent_sha256: str = ""  # their file sha256, as their provenance records it
    snapshot_every: int = 0  # keep every N-th step's weights (0: none)
    label_smoothing: float = 0.0  # of every cross-entropy term of the training loss (not of validation)

    def __post_init__(self) -> None:
        check_config(self)
        unknown = sorted(set(self.tasks) - set(task_names()))
        if unknown:
            raise ValueError(f"not RLBench-style tasks: {unknown}; the kit has {', '.join(task_names())}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tasks"] = list(self.tasks)
        d["architecture"] = [list(kv) for kv in self.architecture]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "KeyframeTrainConfig":
        d = dict(d)
        d["tasks"] = tuple(d["tasks"])
        d["architecture"] = tuple(tuple(kv) for kv in d.get("architecture", ()))
        return cls(**d)

    def demo_sets(self, split: str) -> list[demo_io.DemoSet]:
        n = self.demos_per_task if split == "train" else self.val_demos_per_task
        return [p for t in self.tasks for p in demo_io.chunked(demo_io.DemoSet(t, split, n), self.chunk)]


#: make_batch(data, rows, rng or None, head, config) → the head's inputs and targets
BatchMaker = Callable[[Keyframes, Sequence[int], "np.random.Generator | None", nn.Module, KeyframeTrainConfig],
                      dict[str, Any]]


@dataclass(frozen=True)
class KeyframeFamily:
    """What one keyframe head family brings to the shared training: its ``name`` (written into
    the provenance), ``head_for(config, vocabulary)`` (the untrained head), ``make_batch`` and
    ``per_sample_losses(head, batch)`` ((B,) nats per term of :data:`LOSS_TERMS`)."""

    name: str
    head_for: Callable[[KeyframeTrainConfig, list[str]], nn.Module]
    make_batch: BatchMaker
    #: per_sample_losses(head, batch, label_smoothing=0.0)
    per_sample_losses: Callable[..., dict[str, torch.Tensor]]
    #: load_weights(name, folder or None): committed weights of this family, checked against their provenance
    load_weights: Callable[[str, Path | None], nn.Module]


def evaluate_loss(family: KeyframeFamily, head: nn.Module, data: Keyframes, config: KeyframeTrainConfig,
                  batch: int = 8, by_task: bool = False) -> dict[str, float]:
    """Mean loss per term and their total over every row of ``data`` (no augmentation, no grad)."""
    was = head.training
    head.eval()
    sums = {k: np.zeros(len(data)) for k in LOSS_TERMS}
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.bf16):
        for s in range(0, len(data), batch):
            idx = np.arange(s, min(len(data), s + batch))
            for k, v in family.per_sample_losses(head, family.make_batch(data, idx, None, head, config)).items():
                sums[k][idx] = v.float().numpy()
    head.train(was)
    out = {k: float(v.mean()) for k, v in sums.items()}
    out["total"] = float(sum(out.values()))
    if by_task:
        tasks = data.rows["task"]
        for task in np.unique(tasks):
            out[f"total/{task}"] = float(sum(v[tasks == task].mean() for v in sums.values()))
    return out


@dataclass
class KeyframeTrainResult:
    head: nn.Module
    loop: LoopResult
    config: KeyframeTrainConfig
    demo_records: list[dict[str, Any]]
    family: str = ""


def load_keyframes(config: KeyframeTrainConfig, split: str, cache: Path | None = None, workers: int = 1,
                   progress: bool = True) -> tuple[Keyframes, list[dict[str, Any]]]:
    """The config's keyframe sets of ``split`` (generated when missing) and their records."""
    paths = demo_io.ensure_all(config.demo_sets(split), cache=cache, workers=workers, progress=progress)
    records = []
    for p in paths:
        rec = json.loads(Path(p).with_suffix(".json").read_text())
        records.append({k: rec[k] for k in ("task", "split", "start", "count", "kept", "discarded_seeds", "steps",
                                            "sim_version")} | {"seeds": [e["seed"] for e in rec["episodes"]]})
    return Keyframes(paths), records


def train(family: KeyframeFamily, config: KeyframeTrainConfig, run_dir: str | os.PathLike[str],
          cache: Path | None = None, workers: int = 1, progress: bool = True, log: Callable[[str], None] = print,
          stop_after_seconds: float | None = None, resume_dir: Path | None = None,
          on_snapshot: Callable[[int, Path], None] | None = None) -> KeyframeTrainResult:
    """Train (or resume) ``config`` in ``run_dir``; returns the best-validation weights
    (``resume_dir``, ``on_snapshot``: see :func:`uanb.train.loop.train_loop`). A continuation
    (``config.parent``) starts from those weights, their vocabulary included.

    The head's vocabulary is every word of every description of the training episodes'
    variations (what the environment can say), so it is fixed by the training seeds.
    """
    from ..heads.peract import vocabulary_of

    train_data, train_records = load_keyframes(config, "train", cache, workers, progress)
    val_data, val_records = load_keyframes(config, "validation", cache, workers, progress)
    if config.parent:
        from ..heads.pretrained import provenance

        head = load_parent(config, family.load_weights, provenance)
        log(f"continuing from the weights {config.parent} ({config.parent_sha256[:12]}…)")
    else:
        head = family.head_for(config, vocabulary_of(train_data.descriptions))
    n = len(train_data)
    log(f"{n} training keyframes from {sum(r['kept'] for r in train_records)} demonstrations; "
        f"{len(val_data)} validation keyframes")

    def sample(rng: np.random.Generator) -> dict[str, Any]:
        idx = rng.choice(n, size=config.batch, replace=False)
        return family.make_batch(train_data, idx, rng if config.augment else None, head, config)

    def terms(h: nn.Module, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        return {k: v.mean() for k, v in family.per_sample_losses(h, batch, config.label_smoothing).items()}

    out = train_loop(config, head, run_dir, sample, terms, lambda h: evaluate_loss(family, h, val_data, config),
                     log, stop_after_seconds, resume_dir, on_snapshot)
    return KeyframeTrainResult(out.head, out, config, train_records + val_records, family.name)


def export(result: KeyframeTrainResult, name: str, out_dir: Path | None = None,
           probe: dict[str, float] | None = None) -> Path:
    """Write ``<name>.pt`` (state dict) and ``<name>.json`` (provenance); returns the .pt path."""
    from ..sim.rlbench.physics import RLBENCH_SIM_VERSION

    commit = code_commit()  # before the new files exist: the weights being written are not a code change
    out_dir = out_dir or weights_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    pt = out_dir / f"{name}.pt"
    tmp = pt.with_suffix(".tmp")
    torch.save(result.head.state_dict(), tmp)
    os.replace(tmp, pt)
    loop = result.loop
    provenance = {
        "name": name, "family": result.family, "file": pt.name, "file_sha256": file_sha256(pt),
        "state_dict_sha256": state_dict_sha256(result.head),
        "parameters": int(sum(p.numel() for p in result.head.parameters())),
        "architecture": result.head.architecture(), "vocabulary": list(result.head.vocabulary),
        "config": result.config.to_dict(), "demonstrations": result.demo_records,
        "sim_version": RLBENCH_SIM_VERSION, "code_commit": commit, "uanb_version": __version__,
        "torch": torch.__version__,
        "best_step": loop.best_step, "final_validation_loss": loop.best_val, "curve": loop.curve,
        "wall_seconds": loop.wall_seconds, "cpu_seconds": loop.cpu_seconds, "stop_reason": loop.stop_reason,
        "probe": probe or {}, "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    write_atomic(out_dir / f"{name}.json", json.dumps(provenance, indent=1) + "\n")
    return pt


def config_from(configs: Mapping[str, KeyframeTrainConfig], name: str, family: str) -> KeyframeTrainConfig:
    """``configs[name]``, or a ValueError listing the known names of ``family``."""
    try:
        return configs[name]
    except KeyError:
        raise ValueError(f"no {family} training configuration named {name!r}; known: {', '.join(configs)}") from None


def pretrain(family: KeyframeFamily, name: str, config: KeyframeTrainConfig,
             run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
             stop_after_seconds: float | None = None, out_dir: Path | None = None,
             threads: int = 1) -> Path | None:
    """Train (resuming from ``run_dir``, or from the committed resume state ``runs/resume/<name>``)
    and export the weights; ``None`` if interrupted. ``threads``: torch threads (one by default,
    as the budgets were measured; the CPU-hour caps count every thread)."""
    run_dir = Path(run_dir) if run_dir else repo_root() / "runs" / "train" / name
    with torch_threads(int(threads)):
        result = train(family, config, run_dir, workers=workers, stop_after_seconds=stop_after_seconds,
                       resume_dir=repo_root() / "runs" / "resume" / name)
    if not result.loop.curve or not result.loop.finished:
        return None
    return export(result, name, out_dir)
