"""Pre-training the CLIPort-style head: multi-task, SE(2)-augmented, resumable, bf16 autocast.

Loss per sample (Transporter / CLIPort): cross-entropy of the pick logits (one softmax over
320 × 160 pixels) at the expert's pick pixel, plus cross-entropy of the place logits (one
softmax over 36 × 320 × 160) at the expert's (rotation bin, place pixel), the place map being
computed around the expert's pick pixel. Adam after a linear warm-up, with one of two learning
rate schedules: ``cosine`` decays to ``lr_final`` over ``steps``; ``plateau`` keeps ``lr`` until
``patience`` evaluations in a row bring no new best validation loss, then multiplies it by
``lr_decay``, and stops once it would fall below ``lr_final`` (validation loss has stopped
improving) or at ``steps``. Batches are drawn from a generator seeded by (``seed``, step), so a
resumed run draws the same batches as an uninterrupted one.

Budget and stopping rule are fields of :class:`TrainConfig`, fixed before training and named
with the weights they make (:data:`CONFIGS`): at most ``steps`` optimiser steps, the validation
loss (demonstrations from the validation seeds reserved for checkpoint selection, no
augmentation) measured every ``eval_every`` steps, and the weights of the evaluation with the
lowest validation loss are the result. A checkpoint (weights, optimiser, curve, best weights) is
written atomically every ``checkpoint_seconds`` and at every evaluation; ``train`` resumes from
it. :func:`export` writes the chosen weights (a plain state dict, loadable with
``weights_only=True``) and their provenance.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from .. import __version__
from ..artifacts import code_commit, repo_root, write_atomic
from ..heads.cliport import COLOR_MEAN, COLOR_STD, HEIGHT_MEAN, HEIGHT_STD, TRAIN_TASKS, CLIPortHead, state_dict_sha256
from . import augment
from . import demos as demo_io
from .loop import check_config, learning_rate, load_parent, train_loop  # noqa: F401 (learning_rate: re-exported, the schedule of this head too)


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides the trained weights (fixed before any test-split evaluation)."""

    tasks: tuple[str, ...] = TRAIN_TASKS
    demos_per_task: int = 200  # train split, seeds from index 0
    val_demos_per_task: int = 5  # validation split, seeds from index 0
    steps: int = 6000
    batch: int = 4
    lr: float = 3e-4
    lr_final: float = 3e-5
    warmup: int = 100
    weight_decay: float = 0.0
    eval_every: int = 500
    augment: bool = True
    max_shift: float = 20.0  # pixels
    bf16: bool = True
    seed: int = 0
    head_seed: int = 0
    film_all: bool = False  # language FiLMs every decoder level too (see uanb.heads.cliport.FiLMUNet)
    text_encoder: str = "bigru"  # sentence encoder (uanb.heads.language.TextEncoder); "gru" forgets the pick word
    checkpoint_seconds: float = 180.0
    chunk: int = 50  # demonstrations per cached piece
    lr_schedule: str = "cosine"  # or "plateau" (see the module docstring)
    patience: int = 0  # evaluations without a new best before the plateau decay (0: never stop early)
    lr_decay: float = 0.3  # plateau: lr multiplier after each plateau
    parent: str = ""  # a continuation: the committed weights it starts from (name or folder/name)
    parent_sha256: str = ""  # their file sha256, as their provenance records it
    snapshot_every: int = 0  # keep every N-th step's weights (0: none)
    label_smoothing: float = 0.0  # of the pick and place cross-entropies of the training loss

    def __post_init__(self) -> None:
        check_config(self)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tasks"] = list(self.tasks)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrainConfig":
        d = dict(d)
        d["tasks"] = tuple(d["tasks"])
        d.setdefault("text_encoder", "gru")  # written before the encoder was a choice
        return cls(**d)

    def demo_sets(self, split: str) -> list[demo_io.DemoSet]:
        n = self.demos_per_task if split == "train" else self.val_demos_per_task
        return [p for t in self.tasks for p in demo_io.chunked(demo_io.DemoSet(t, split, n), self.chunk)]


def raw_inputs(color: np.ndarray, height: np.ndarray) -> torch.Tensor:
    """(B, 4, H, W) float32: colour in [0, 1] and height in metres (before any warp)."""
    c = torch.as_tensor(np.asarray(color)).permute(0, 3, 1, 2).float() / 255.0
    h = torch.as_tensor(np.asarray(height, dtype=np.float32))[:, None]
    return torch.cat([c, h], dim=1)


def normalise(raw: torch.Tensor) -> torch.Tensor:
    """(B, 4, H, W) raw → (B, 6, H, W) head inputs, exactly as :func:`uanb.heads.cliport.obs_to_tensor`."""
    color = (raw[:, :3] - COLOR_MEAN) / COLOR_STD
    height = ((raw[:, 3:4] - HEIGHT_MEAN) / HEIGHT_STD).expand(-1, 3, -1, -1)
    return torch.cat([color, height], dim=1).contiguous()


def losses(head: CLIPortHead, batch: dict[str, Any], label_smoothing: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean pick and place cross-entropy (nats) of a batch (inputs already normalised);
    ``label_smoothing`` ε: each target is (1 − ε) one-hot + ε uniform over the head's cells."""
    x, text = batch["x"], list(batch["instruction"])
    pick = head.pick_logits(x, text).float()
    b, h, w = pick.shape
    pick_target = torch.as_tensor(batch["pick_rc"][:, 0] * w + batch["pick_rc"][:, 1], dtype=torch.int64)
    pick_loss = F.cross_entropy(pick.reshape(b, -1), pick_target, label_smoothing=label_smoothing)
    place = head.place_logits(x, text, batch["pick_rc"]).float()
    r = place.shape[1]
    place_target = torch.as_tensor((batch["rotation"] * h + batch["place_rc"][:, 0]) * w
                                   + batch["place_rc"][:, 1], dtype=torch.int64)
    place_loss = F.cross_entropy(place.reshape(b, r * h * w), place_target, label_smoothing=label_smoothing)
    return pick_loss, place_loss


def make_batch(data: dict[str, np.ndarray], idx: np.ndarray, rng: np.random.Generator | None,
               max_shift: float = 20.0) -> dict[str, Any]:
    """Rows ``idx`` of ``data`` as a training batch, SE(2)-augmented when ``rng`` is given."""
    raw = raw_inputs(data["color"][idx], data["height"][idx])
    pick = data["pick_rc"][idx].astype(np.int64)
    place = data["place_rc"][idx].astype(np.int64)
    if rng is not None:
        labels = np.stack([pick, place], axis=1)
        theta, shift = augment.draw_transforms(rng, labels, raw.shape[-2:], max_shift=max_shift)
        raw = augment.warp(raw, theta, shift)
        moved = augment.move_labels(labels, theta, shift, raw.shape[-2:])
        pick, place = moved[:, 0], moved[:, 1]
    return {"x": normalise(raw), "instruction": data["instruction"][idx], "pick_rc": pick,
            "place_rc": place, "rotation": data["rotation"][idx].astype(np.int64)}


def evaluate_loss(head: CLIPortHead, data: dict[str, np.ndarray], bf16: bool, batch: int = 8,
                  by_task: bool = False) -> dict[str, float]:
    """Mean pick, place and total loss over every row of ``data`` (no augmentation, no grad)."""
    was = head.training
    head.eval()
    n = len(data["seed"])
    pick_sum = np.zeros(n)
    place_sum = np.zeros(n)
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        for s in range(0, n, batch):
            idx = np.arange(s, min(n, s + batch))
            b = make_batch(data, idx, None)
            pl, ql = _per_sample(head, b)
            pick_sum[idx], place_sum[idx] = pl, ql
    head.train(was)
    out = {"pick": float(pick_sum.mean()), "place": float(place_sum.mean())}
    out["total"] = out["pick"] + out["place"]
    if by_task:
        for task in np.unique(data["task"]):
            m = data["task"] == task
            out[f"pick/{task}"] = float(pick_sum[m].mean())
            out[f"place/{task}"] = float(place_sum[m].mean())
    return out


def _per_sample(head: CLIPortHead, batch: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    x, text = batch["x"], list(batch["instruction"])
    pick = head.pick_logits(x, text).float()
    b, h, w = pick.shape
    pt = torch.as_tensor(batch["pick_rc"][:, 0] * w + batch["pick_rc"][:, 1], dtype=torch.int64)
    place = head.place_logits(x, text, batch["pick_rc"]).float()
    qt = torch.as_tensor((batch["rotation"] * h + batch["place_rc"][:, 0]) * w + batch["place_rc"][:, 1],
                         dtype=torch.int64)
    pl = F.cross_entropy(pick.reshape(b, -1), pt, reduction="none")
    ql = F.cross_entropy(place.reshape(b, -1), qt, reduction="none")
    return pl.numpy(), ql.numpy()


@dataclass
class TrainResult:
    head: CLIPortHead
    best_step: int
    best_val: dict[str, float]
    curve: list[dict[str, float]]
    wall_seconds: float
    config: TrainConfig
    demo_records: list[dict[str, Any]] = field(default_factory=list)
    #: "budget" (ran ``steps``), "plateau" (validation loss stopped improving) or "interrupted"
    #: (``stop_after_seconds``: resume to go on)
    stop_reason: str = "budget"
    cpu_seconds: float = 0.0

    @property
    def finished(self) -> bool:
        return self.stop_reason != "interrupted"


def load_demos(config: TrainConfig, split: str, cache: Path | None = None, workers: int = 1,
               progress: bool = True) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
    """The config's demonstrations of ``split`` (generated when missing) and their records; an
    episode two pieces hold is kept once (:func:`uanb.train.demos.drop_repeated`) and listed
    under ``repeated`` in the record of the piece that held it second."""
    sets = config.demo_sets(split)
    paths = demo_io.ensure_all(sets, cache=cache, workers=workers, progress=progress)
    data, repeated = demo_io.drop_repeated(demo_io.load(paths))
    if repeated and progress:
        print(f"{len(repeated)} episode(s) held by two pieces, kept once: {repeated}", flush=True)
    records, held = [], set()
    for p in paths:
        rec = json.loads(Path(p).with_suffix(".json").read_text())
        seeds = [e["seed"] for e in rec["episodes"]]
        again = [s for s in seeds if (rec["task"], s) in held]
        held.update((rec["task"], s) for s in seeds)
        records.append({k: rec[k] for k in ("task", "split", "start", "count", "kept", "discarded_seeds",
                                            "steps", "sim_version")}
                       | {"seeds": seeds} | ({"repeated": again} if again else {}))
    return data, records


def head_for(config: TrainConfig) -> CLIPortHead:
    """The head ``config`` starts from: the untrained one of its seed and architecture options,
    or for a continuation the parent's weights (:func:`uanb.train.loop.load_parent`)."""
    if config.parent:
        from ..heads.pretrained import load_cliport, provenance

        return load_parent(config, load_cliport, provenance)
    return CLIPortHead(seed=config.head_seed, film_all=config.film_all, text_encoder=config.text_encoder)


def train(config: TrainConfig, run_dir: str | os.PathLike[str], cache: Path | None = None,
          workers: int = 1, progress: bool = True, log: Callable[[str], None] = print,
          stop_after_seconds: float | None = None,
          on_snapshot: Callable[[int, Path], None] | None = None,
          resume_dir: Path | None = None) -> TrainResult:
    """Train (or resume) ``config`` in ``run_dir``; returns the best-validation weights
    (``on_snapshot``, ``resume_dir``: see :func:`uanb.train.loop.train_loop`).

    ``stop_after_seconds`` ends this call early (the checkpoint keeps the state; call again to
    go on): the budget itself is ``config.steps`` and does not depend on it.
    """
    train_data, train_records = load_demos(config, "train", cache, workers, progress)
    val_data, val_records = load_demos(config, "validation", cache, workers, progress)
    n = len(train_data["seed"])
    log(f"{n} training samples from {sum(r['kept'] for r in train_records)} demonstrations; "
        f"{len(val_data['seed'])} validation samples")

    def sample(rng: np.random.Generator) -> dict[str, Any]:
        idx = rng.choice(n, size=config.batch, replace=False)
        return make_batch(train_data, idx, rng if config.augment else None, config.max_shift)

    def terms(head: CLIPortHead, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        pick_loss, place_loss = losses(head, batch, config.label_smoothing)
        return {"pick": pick_loss, "place": place_loss}

    out = train_loop(config, head_for(config), run_dir, sample, terms,
                     lambda head: evaluate_loss(head, val_data, config.bf16), log, stop_after_seconds,
                     resume_dir=resume_dir, on_snapshot=on_snapshot)
    return TrainResult(out.head, out.best_step, out.best_val, out.curve, out.wall_seconds, config,
                       train_records + val_records, out.stop_reason, out.cpu_seconds)


def file_sha256(path: str | os.PathLike[str]) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def weights_dir() -> Path:
    return repo_root() / "uanb" / "heads" / "weights"


def export(result: TrainResult, name: str | None = None, out_dir: Path | None = None,
           probe: dict[str, float] | None = None) -> Path:
    """Write ``<name>.pt`` (state dict) and ``<name>.json`` (provenance; name default
    :data:`DEFAULT_NAME`); returns the .pt path."""
    from ..sim import SIM_VERSION

    name = name or DEFAULT_NAME
    commit = code_commit()  # before the new files exist: the weights being written are not a code change
    out_dir = out_dir or weights_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    pt = out_dir / f"{name}.pt"
    tmp = pt.with_suffix(".tmp")
    torch.save(result.head.state_dict(), tmp)
    os.replace(tmp, pt)
    provenance = {
        "name": name,
        "file": pt.name,
        "file_sha256": file_sha256(pt),
        "state_dict_sha256": state_dict_sha256(result.head),
        "parameters": int(sum(p.numel() for p in result.head.parameters())),
        "architecture": result.head.architecture(),
        "vocabulary": list(result.head.tokenizer.vocab),
        "config": result.config.to_dict(),
        "demonstrations": result.demo_records,
        "sim_version": SIM_VERSION,
        "code_commit": commit,
        "uanb_version": __version__,
        "torch": torch.__version__,
        "best_step": result.best_step,
        "final_validation_loss": result.best_val,
        "curve": result.curve,
        "wall_seconds": result.wall_seconds,
        "cpu_seconds": result.cpu_seconds,
        "stop_reason": result.stop_reason,
        "probe": probe or {},
        "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    write_atomic(out_dir / f"{name}.json", json.dumps(provenance, indent=1) + "\n")
    return pt


#: the rows :func:`probe_loss` scores: the first validation demonstration of these tasks
PROBE_TASKS: tuple[str, ...] = ("stack-block-pyramid-seq-seen-colors", "assembling-kits-seq-seen-colors")


def probe_data(cache: Path | None = None) -> dict[str, np.ndarray]:
    """Every step of the first validation-split demonstration of each :data:`PROBE_TASKS` task."""
    paths = demo_io.ensure_all([demo_io.DemoSet(t, "validation", 1) for t in PROBE_TASKS], cache=cache,
                               progress=False)
    return demo_io.load(paths)


def probe_loss(head: CLIPortHead, data: dict[str, np.ndarray] | None = None) -> dict[str, float]:
    """fp32 validation loss of ``head`` on :func:`probe_data` (a check that weights reproduce)."""
    data = probe_data() if data is None else data
    out = evaluate_loss(head, data, bf16=False)
    out["rows"] = float(len(data["seed"]))
    return out


#: the configuration of each trained head, by the name of its weights: ``make pretrain`` trains
#: ``ARGS="--name NAME"`` with exactly this configuration
CONFIGS: dict[str, TrainConfig] = {
    # the first two heads: 200 demonstrations per task, a fixed cosine budget (best step = last)
    "cliport-ravens6": TrainConfig(text_encoder="gru"),
    "cliport-ravens6-bigru": TrainConfig(),
    # 1000 demonstrations per task; the learning rate drops ×0.3 whenever the validation loss on
    # 20 checkpoint-selection demonstrations per task brings no new best for 2 evaluations in a
    # row, and training stops at the third such plateau or at 15 000 steps: about 0.7 CPU-seconds
    # per step and 40 s per evaluation on this 2-core machine, so at most about 3 CPU-hours
    "cliport-ravens6-1000": TrainConfig(demos_per_task=1000, val_demos_per_task=20, steps=15_000,
                                        eval_every=500, lr_schedule="plateau", patience=2, lr_decay=0.3,
                                        lr_final=1e-5),
}
DEFAULT_NAME = "cliport-ravens6-1000"


def config_for(name: str) -> TrainConfig:
    """The training configuration of the weights ``name`` (see :data:`CONFIGS`)."""
    try:
        return CONFIGS[name]
    except KeyError:
        raise ValueError(f"no training configuration named {name!r}; known: {', '.join(CONFIGS)}") from None


def pretrain(name: str = DEFAULT_NAME, config: TrainConfig | None = None,
             run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
             stop_after_seconds: float | None = None, out_dir: Path | None = None) -> Path | None:
    """Train (resuming from ``run_dir``) and export the weights; ``None`` if interrupted."""
    config = config or config_for(name)
    run_dir = Path(run_dir) if run_dir else repo_root() / "runs" / "train" / name
    result = train(config, run_dir, workers=workers, stop_after_seconds=stop_after_seconds)
    if not result.curve or not result.finished:
        return None
    return export(result, name, out_dir, probe=probe_loss(result.head))
