"""Pre-training the PerAct-style voxel head: multi-task, SE(3)-augmented, resumable, bf16 autocast.

Loss per keyframe (PerAct): the sum of six cross-entropies — translation (one softmax over
the 50³ voxels) at the voxel holding the expert's keyframe position, each of the three
rotation heads (72 bins) at the expert's Euler bin, the gripper (open / closed) and collision
avoidance (on / off) heads at the expert's choice. Configuration, data, loop and export are
the keyframe heads' shared ones (:mod:`uanb.train.keyframe_heads`); this module is the voxel
head's :data:`FAMILY` and its named configurations (:data:`CONFIGS`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..heads.peract import PerActHead
from . import keyframe_heads as shared
from .keyframe_heads import (  # noqa: F401 (the shared names, re-exported for this family's users)
    LOSS_TERMS,
    TRAIN_TASKS,
    KeyframeTrainConfig,
    KeyframeTrainResult,
    export,
    load_keyframes,
)
from .keyframes import Keyframes, make_batch

PerActTrainConfig = KeyframeTrainConfig
PerActTrainResult = KeyframeTrainResult


def per_sample_losses(head: PerActHead, batch: Mapping[str, Any],
                      label_smoothing: float = 0.0) -> dict[str, torch.Tensor]:
    """(B,) cross-entropies (nats) per loss term: translation, rotation (the three axes
    summed), gripper, collision; ``label_smoothing`` ε: each target is (1 − ε) one-hot + ε uniform."""
    x, p = torch.from_numpy(batch["voxels"]), torch.from_numpy(batch["proprio"])
    out = head(x, p, batch["instruction"])
    b = x.shape[0]

    def ce(logits: torch.Tensor, target: Any) -> torch.Tensor:
        return F.cross_entropy(logits.float(), torch.as_tensor(target), reduction="none",
                               label_smoothing=label_smoothing)

    rot = ce(out["rotation"].reshape(b * 3, -1), np.asarray(batch["rotation"]).reshape(-1)).reshape(b, 3).sum(1)
    return {"translation": ce(out["translation"].reshape(b, -1), batch["translation"]), "rotation": rot,
            "gripper": ce(out["gripper"], batch["gripper"]), "collision": ce(out["collision"], batch["collision"])}


def head_for(config: KeyframeTrainConfig, vocabulary: list[str]) -> PerActHead:
    """The untrained head ``config`` starts from (its seed, architecture and the words it knows)."""
    return PerActHead(seed=config.head_seed, vocabulary=vocabulary, **dict(config.architecture))


def _batch(data: Keyframes, idx: Sequence[int], rng: np.random.Generator | None, head: PerActHead,
           config: KeyframeTrainConfig) -> dict[str, Any]:
    return make_batch(data, idx, rng, head.voxels, config.max_shift, config.max_yaw)


def _load(name: str, folder: Path | None) -> PerActHead:
    from ..heads.pretrained import load_peract

    return load_peract(name, folder)


FAMILY = shared.KeyframeFamily("peract", head_for, _batch, per_sample_losses, _load)


def evaluate_loss(head: PerActHead, data: Keyframes, bf16: bool, batch: int = 8,
                  by_task: bool = False) -> dict[str, float]:
    """Mean loss per term and their total over every row of ``data`` (no augmentation, no grad)."""
    return shared.evaluate_loss(FAMILY, head, data, KeyframeTrainConfig(tasks=tuple(sorted(set(data.tasks()))),
                                                                        bf16=bf16), batch, by_task)


def train(config: KeyframeTrainConfig, run_dir: str | os.PathLike[str], cache: Path | None = None,
          **kwargs: Any) -> KeyframeTrainResult:
    """:func:`uanb.train.keyframe_heads.train` for the voxel head."""
    return shared.train(FAMILY, config, run_dir, cache, **kwargs)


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
    # training stops when it would fall below 1e-5. (The pilots and a first run to step 7000 drew
    # the vertical shift within ±12.5 cm, which cut the table out of a quarter of the samples; the
    # shift is now upward only, and the run was restarted from scratch with the same budget.)
    "peract-rlbench11": PerActTrainConfig(steps=20_000, batch=4, lr=1e-3, warmup=200, eval_every=1000),
}
DEFAULT_NAME = "peract-rlbench11"


def config_for(name: str) -> KeyframeTrainConfig:
    return shared.config_from(CONFIGS, name, "PerAct-style")


def pretrain(name: str = DEFAULT_NAME, config: KeyframeTrainConfig | None = None, **kwargs: Any) -> Path | None:
    """Train and export the voxel head ``name`` (:func:`uanb.train.keyframe_heads.pretrain`)."""
    return shared.pretrain(FAMILY, name, config or config_for(name), **kwargs)
