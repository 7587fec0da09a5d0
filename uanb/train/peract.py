"""Pre-training the PerAct-style voxel head: multi-task, SE(3)-augmented, resumable, bf16 autocast.

Loss per keyframe (PerAct): the sum of six cross-entropies — translation (one softmax over
the 50³ voxels) at the voxel holding the expert's keyframe position, each of the three
rotation heads (72 bins) at the expert's Euler bin, the gripper (open / closed) and collision
avoidance (on / off) heads at the expert's choice. Inputs and targets come from
:mod:`uanb.train.keyframes` (the kit's experts, train split only), augmented as PerAct does.
The loop (budget, learning-rate schedule, validation-loss checkpoint selection, resume) is
the kit's one pre-training loop, :func:`uanb.train.loop.train_loop`.

The budget and stopping rule are fields of :class:`PerActTrainConfig`, fixed before training
and named with the weights they make (:data:`CONFIGS`); validation loss is measured on
keyframe demonstrations from the validation seeds reserved for checkpoint selection
(11 000–11 099), without augmentation. :func:`export` writes the chosen weights (a plain state
dict) and their provenance (configuration, demonstration seeds, code commit, sha256, curve).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..artifacts import code_commit, repo_root, write_atomic
from ..heads.peract import PerActHead, state_dict_sha256
from ..sim.rlbench.registry import task_names
from . import demos as demo_io
from .cliport import file_sha256, weights_dir
from .keyframes import MAX_SHIFT, MAX_YAW, Keyframes, make_batch
from .loop import LoopResult, check_config, train_loop

#: every RLBench-style task of the kit (PerAct's tasks that the kit has, and reach_target)
TRAIN_TASKS: tuple[str, ...] = tuple(task_names())
LOSS_TERMS: tuple[str, ...] = ("translation", "rotation", "gripper", "collision")


@dataclass(frozen=True)
class PerActTrainConfig:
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
    architecture: tuple[tuple[str, int], ...] = ()  # PerActHead keyword overrides (name, value)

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
    def from_dict(cls, d: dict[str, Any]) -> "PerActTrainConfig":
        d = dict(d)
        d["tasks"] = tuple(d["tasks"])
        d["architecture"] = tuple(tuple(kv) for kv in d.get("architecture", ()))
        return cls(**d)

    def demo_sets(self, split: str) -> list[demo_io.DemoSet]:
        n = self.demos_per_task if split == "train" else self.val_demos_per_task
        return [p for t in self.tasks for p in demo_io.chunked(demo_io.DemoSet(t, split, n), self.chunk)]


def _tensors(batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.from_numpy(batch["voxels"]), torch.from_numpy(batch["proprio"])


def per_sample_losses(head: PerActHead, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
    """(B,) cross-entropies (nats) per loss term: translation, rotation (the three axes
    summed), gripper, collision."""
    x, p = _tensors(batch)
    out = head(x, p, batch["instruction"])
    b = x.shape[0]
    rot = F.cross_entropy(out["rotation"].float().reshape(b * 3, -1),
                          torch.as_tensor(batch["rotation"]).reshape(-1), reduction="none").reshape(b, 3).sum(1)
    return {"translation": F.cross_entropy(out["translation"].float().reshape(b, -1),
                                           torch.as_tensor(batch["translation"]), reduction="none"),
            "rotation": rot,
            "gripper": F.cross_entropy(out["gripper"].float(), torch.as_tensor(batch["gripper"]), reduction="none"),
            "collision": F.cross_entropy(out["collision"].float(), torch.as_tensor(batch["collision"]),
                                         reduction="none")}


def evaluate_loss(head: PerActHead, data: Keyframes, bf16: bool, batch: int = 8,
                  by_task: bool = False) -> dict[str, float]:
    """Mean loss per term and their total over every row of ``data`` (no augmentation, no grad)."""
    was = head.training
    head.eval()
    sums = {k: np.zeros(len(data)) for k in LOSS_TERMS}
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        for s in range(0, len(data), batch):
            idx = np.arange(s, min(len(data), s + batch))
            for k, v in per_sample_losses(head, make_batch(data, idx, None, head.voxels)).items():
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
class PerActTrainResult:
    head: PerActHead
    loop: LoopResult
    config: PerActTrainConfig
    demo_records: list[dict[str, Any]]


def load_keyframes(config: PerActTrainConfig, split: str, cache: Path | None = None, workers: int = 1,
                   progress: bool = True) -> tuple[Keyframes, list[dict[str, Any]]]:
    """The config's keyframe sets of ``split`` (generated when missing) and their records."""
    paths = demo_io.ensure_all(config.demo_sets(split), cache=cache, workers=workers, progress=progress)
    records = []
    for p in paths:
        rec = json.loads(Path(p).with_suffix(".json").read_text())
        records.append({k: rec[k] for k in ("task", "split", "start", "count", "kept", "discarded_seeds", "steps",
                                            "sim_version")} | {"seeds": [e["seed"] for e in rec["episodes"]]})
    return Keyframes(paths), records


def head_for(config: PerActTrainConfig, vocabulary: list[str]) -> PerActHead:
    """The untrained head ``config`` starts from (its seed, architecture and the words it knows)."""
    return PerActHead(seed=config.head_seed, vocabulary=vocabulary, **dict(config.architecture))


def train(config: PerActTrainConfig, run_dir: str | os.PathLike[str], cache: Path | None = None,
          workers: int = 1, progress: bool = True, log: Callable[[str], None] = print,
          stop_after_seconds: float | None = None, resume_dir: Path | None = None) -> PerActTrainResult:
    """Train (or resume) ``config`` in ``run_dir``; returns the best-validation weights
    (``resume_dir``: see :func:`uanb.train.loop.train_loop`).

    The head's vocabulary is every word of every description of the training episodes'
    variations (what the environment can say), so it is fixed by the training seeds.
    """
    train_data, train_records = load_keyframes(config, "train", cache, workers, progress)
    val_data, val_records = load_keyframes(config, "validation", cache, workers, progress)
    from ..heads.peract import vocabulary_of

    head = head_for(config, vocabulary_of(train_data.descriptions))
    n = len(train_data)
    log(f"{n} training keyframes from {sum(r['kept'] for r in train_records)} demonstrations; "
        f"{len(val_data)} validation keyframes")

    def sample(rng: np.random.Generator) -> dict[str, Any]:
        idx = rng.choice(n, size=config.batch, replace=False)
        return make_batch(train_data, idx, rng if config.augment else None, head.voxels, config.max_shift,
                          config.max_yaw)

    def terms(h: PerActHead, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        return {k: v.mean() for k, v in per_sample_losses(h, batch).items()}

    out = train_loop(config, head, run_dir, sample, terms, lambda h: evaluate_loss(h, val_data, config.bf16),
                     log, stop_after_seconds, resume_dir)
    return PerActTrainResult(out.head, out, config, train_records + val_records)


def export(result: PerActTrainResult, name: str, out_dir: Path | None = None,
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
        "name": name, "family": "peract", "file": pt.name, "file_sha256": file_sha256(pt),
        "state_dict_sha256": state_dict_sha256(result.head),
        "parameters": int(sum(p.numel() for p in result.head.parameters())),
        "architecture": result.head.architecture(), "vocabulary": list(result.head.vocabulary),
        "config": result.config.to_dict(), "demonstrations": result.demo_records,
        "sim_version": RLBENCH_SIM_VERSION, "code_commit": commit, "torch": torch.__version__,
        "best_step": loop.best_step, "final_validation_loss": loop.best_val, "curve": loop.curve,
        "wall_seconds": loop.wall_seconds, "cpu_seconds": loop.cpu_seconds, "stop_reason": loop.stop_reason,
        "probe": probe or {}, "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    write_atomic(out_dir / f"{name}.json", json.dumps(provenance, indent=1) + "\n")
    return pt


#: the configuration of each trained head, by the name of its weights
CONFIGS: dict[str, PerActTrainConfig] = {
    # 100 demonstrations per task of all 11 tasks (5191 training keyframes), PerAct's augmentation
    # on every sample. Chosen on validation loss only, with pilots on three tasks (open_drawer,
    # meat_off_grill, close_jar; 50 demonstrations each; 400 steps of batch 4): at lr 3e-4 the
    # validation translation loss stayed at 10.0 nats, at 1e-3 it fell to 4.0 without augmentation
    # and to 8.6 with it, so augmented training needs many steps; batch 4 gives twice the updates
    # of batch 8 for the same CPU time. The pilots took ≈ 0.6 CPU-seconds per step of batch 4 in
    # bf16 on one thread of this 2-core machine, evaluations on 110 keyframes included; scaled to
    # 544 validation keyframes per evaluation, 20 000 steps are estimated at ≈ 3.5 CPU-hours,
    # within the cap of 4. The learning rate drops ×0.3 after 2 evaluations (2000 steps) without a new best, and
    # training stops when it would fall below 1e-5
    "peract-rlbench11": PerActTrainConfig(steps=20_000, batch=4, lr=1e-3, warmup=200, eval_every=1000),
}
DEFAULT_NAME = "peract-rlbench11"


def config_for(name: str) -> PerActTrainConfig:
    try:
        return CONFIGS[name]
    except KeyError:
        raise ValueError(f"no PerAct-style training configuration named {name!r}; "
                         f"known: {', '.join(CONFIGS)}") from None


def pretrain(name: str = DEFAULT_NAME, config: PerActTrainConfig | None = None,
             run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
             stop_after_seconds: float | None = None, out_dir: Path | None = None,
             threads: int = 1) -> Path | None:
    """Train (resuming from ``run_dir``, or from the committed resume state ``runs/resume/<name>``)
    and export the weights; ``None`` if interrupted. ``threads``: torch threads (one by default,
    as the budget was measured; the CPU-hour cap counts every thread)."""
    config = config or config_for(name)
    run_dir = Path(run_dir) if run_dir else repo_root() / "runs" / "train" / name
    previous = torch.get_num_threads()
    torch.set_num_threads(int(threads))
    try:
        result = train(config, run_dir, workers=workers, stop_after_seconds=stop_after_seconds,
                       resume_dir=repo_root() / "runs" / "resume" / name)
    finally:
        torch.set_num_threads(previous)
    if not result.loop.curve or not result.loop.finished:
        return None
    return export(result, name, out_dir)
