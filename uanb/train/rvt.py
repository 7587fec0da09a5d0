"""Pre-training the RVT-style multi-view head on the PerAct-style head's keyframe demonstrations.

Loss per keyframe (RVT): translation — per view, the cross-entropy of the view's softmax
against a Gaussian target heatmap (σ = 1.5 px) at the keyframe position's projection, averaged
over the five views (:func:`uanb.heads.rvt.translation_loss`); rotation — the three axes'
cross-entropies at the expert's Euler bins, summed; gripper and collision avoidance as the
voxel head. The views are rendered from the 1 cm cloud after PerAct's SE(3) augmentation
(:func:`uanb.train.keyframes.make_view_batch`). Configuration, data, loop and export are the
keyframe heads' shared ones (:mod:`uanb.train.keyframe_heads`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..heads.rvt import TARGET_SIGMA_PX, RVTHead, gaussian_target, translation_loss
from . import keyframe_heads as shared
from .keyframe_heads import KeyframeTrainConfig, KeyframeTrainResult
from .keyframes import Keyframes, make_view_batch


def per_sample_losses(head: RVTHead, batch: Mapping[str, Any], label_smoothing: float = 0.0) -> dict[str, torch.Tensor]:
    """(B,) losses (nats) per term: translation (per-view Gaussian-target cross-entropy, mean
    over views), rotation (the three axes summed), gripper, collision; ``label_smoothing`` ε
    smooths the one-hot terms (rotation, gripper, collision), not the Gaussian translation target."""
    x, p = torch.from_numpy(batch["views"]), torch.from_numpy(batch["proprio"])
    out = head(x, p, batch["instruction"])
    b = x.shape[0]
    target = gaussian_target(torch.from_numpy(np.asarray(batch["pixels"])), head.size, TARGET_SIGMA_PX)

    def ce(logits: torch.Tensor, labels: Any) -> torch.Tensor:
        return F.cross_entropy(logits.float(), torch.as_tensor(labels), reduction="none",
                               label_smoothing=label_smoothing)

    rot = ce(out["rotation"].reshape(b * 3, -1), np.asarray(batch["rotation"]).reshape(-1)).reshape(b, 3).sum(1)
    return {"translation": translation_loss(out["translation"], target), "rotation": rot,
            "gripper": ce(out["gripper"], batch["gripper"]), "collision": ce(out["collision"], batch["collision"])}


def head_for(config: KeyframeTrainConfig, vocabulary: list[str]) -> RVTHead:
    """The untrained head ``config`` starts from (its seed, architecture and the words it knows)."""
    return RVTHead(seed=config.head_seed, vocabulary=vocabulary, **dict(config.architecture))


def _batch(data: Keyframes, idx: Sequence[int], rng: np.random.Generator | None, head: RVTHead,
           config: KeyframeTrainConfig) -> dict[str, Any]:
    return make_view_batch(data, idx, rng, head.size, config.max_shift, config.max_yaw)


def _load(name: str, folder: Path | None) -> RVTHead:
    from ..heads.pretrained import load_rvt

    return load_rvt(name, folder)


FAMILY = shared.KeyframeFamily("rvt", head_for, _batch, per_sample_losses, _load)


def train(config: KeyframeTrainConfig, run_dir: str | os.PathLike[str], cache: Path | None = None,
          **kwargs: Any) -> KeyframeTrainResult:
    """:func:`uanb.train.keyframe_heads.train` for the multi-view head."""
    return shared.train(FAMILY, config, run_dir, cache, **kwargs)


#: the configuration of each trained head, by the name of its weights.
CONFIGS: dict[str, KeyframeTrainConfig] = {
    # The PerAct-style head's data (100 demonstrations per task of all 11 tasks, 5191 training
    # keyframes) and augmentation. Chosen on validation loss only, with pilots on three tasks
    # (close_jar, meat_off_grill, open_drawer; 50 demonstrations each, 10 validation each; 400
    # augmented steps of batch 4, one thread, bf16): validation loss 10.85 at lr 1e-3 (translation
    # 7.71 nats; uniform over a 128² view is 9.70, the Gaussian target's own entropy ≈ 3.6),
    # 11.88 at 3e-4, 11.57 at 3e-3. The pilots (bf16, on a CPU with native bf16 kernels) took
    # 0.75–0.79 CPU-seconds per step, evaluations
    # included (110 keyframes every 200 steps, the same share as 544 every 1000), so 15 000 steps
    # were estimated at ≈ 3.2 CPU-hours, within the cap of 4. Plateau rule and stopping as the
    # voxel head. The machine that trained it (AMD EPYC, AVX2 without AVX-512 BF16 or AMX) has no
    # native bf16 kernels: there a bf16 step of batch 4 took 19–20 CPU-s against 1.43 in fp32, so
    # the head trains in fp32 (and its policy runs in fp32, the precision it was trained in). In
    # fp32 a step takes 1.43 CPU-s on one thread (0.89 s wall, 1.74 CPU-s on two) and an
    # evaluation of the 544 validation keyframes 119 CPU-s; the cap of 4 CPU-hours then holds
    # 7000 steps: ≈ 3.0 CPU-hours with the evaluations on one thread (make pretrain's default),
    # ≈ 3.7 on two — 15 000 would need ≈ 6.5 on one.
    "rvt-rlbench11": KeyframeTrainConfig(steps=7_000, batch=4, lr=1e-3, warmup=200, eval_every=1000, bf16=False),
}
DEFAULT_NAME = "rvt-rlbench11"


def config_for(name: str) -> KeyframeTrainConfig:
    return shared.config_from(CONFIGS, name, "RVT-style")


def pretrain(name: str = DEFAULT_NAME, config: KeyframeTrainConfig | None = None, **kwargs: Any) -> Path | None:
    """Train and export the multi-view head ``name`` (:func:`uanb.train.keyframe_heads.pretrain`)."""
    return shared.pretrain(FAMILY, name, config or config_for(name), **kwargs)
