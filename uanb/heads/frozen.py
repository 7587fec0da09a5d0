"""What the policies over the kit's trained heads share: a frozen head, its inference precision,
its checkpoint hash, and a memo of outputs that lives for one (task, seed)."""

from __future__ import annotations

import hashlib
import warnings
from collections import OrderedDict
from typing import Any

import torch
from torch import nn


def state_dict_sha256(module: nn.Module) -> str:
    """sha256 over the state dict: each entry's name, dtype, shape and raw bytes, in key order."""
    digest = hashlib.sha256()
    for name, t in sorted(module.state_dict().items()):
        t = t.detach().cpu().contiguous()
        digest.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


class SlowBF16Warning(UserWarning):
    """bf16 autocast was asked for on a CPU without native bf16 kernels."""


def native_bf16() -> bool:
    """Whether oneDNN has native bf16 kernels here (AVX-512 BF16 or AMX), honouring
    ``ONEDNN_MAX_CPU_ISA``. Without them bf16 convolutions and matrix products run on reference
    kernels: on a 2-core AMD EPYC with AVX2 only, one forward pass took 12.8 times as long in
    bf16 as in fp32 for the PerAct-style head and 26.6 times for the RVT-style one (on a machine
    capped at AVX2, the CLIPort-style pick forward 365 ms against 15.6 ms)."""
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


class FrozenHeadPolicy:
    """Base of the kit's head policies: ``head`` in eval mode without gradients, run in bf16
    autocast or fp32, and a memo (``self._memo``) emptied whenever a new (task, seed) begins,
    kept across the methods of one seed (they share its first observation)."""

    synthetic = False

    def __init__(self, head: nn.Module, bf16: bool, name: str, memo: bool) -> None:
        self.head = head.eval()
        for param in self.head.parameters():
            param.requires_grad_(False)
        self.bf16, self.name, self.memo = bool(bf16), name, bool(memo)
        if self.bf16 and not native_bf16():
            warnings.warn(f"{name}: bf16 autocast was requested, but this CPU has no native bf16 kernels (no "
                          "AVX-512 BF16 or AMX): the head will run many times slower than in fp32. The results "
                          "are the same, only slow; bf16=False (to the policy or a live study; notebooks 04 to 07 "
                          "run their live studies in fp32 in quick mode) runs in fp32, "
                          "whose episodes are other configurations: they agree with the bf16 ones "
                          "statistically, not bit for bit, and a live study runs them anew.",
                          SlowBF16Warning, stacklevel=2)
        self._memo: OrderedDict[Any, Any] = OrderedDict()
        self._memo_episode: tuple[str, int] | None = None

    @property
    def inference(self) -> str:
        """How the head is run, part of an episode's configuration id (bf16 changes the logits)."""
        return "bf16" if self.bf16 else "fp32"

    @property
    def checkpoint_hash(self) -> str:
        """sha256 of the head's state dict (recomputed, so loaded weights change it)."""
        return state_dict_sha256(self.head)

    def begin_episode(self, task: str, seed: int) -> None:
        """A new (task, seed) empties the memo; another method on the same seed keeps it."""
        if self._memo_episode != (task, int(seed)):
            self._memo.clear()
            self._memo_episode = (task, int(seed))
