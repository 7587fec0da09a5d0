"""What the policies over the kit's trained heads share: a frozen head, its inference precision,
its checkpoint hash, and a memo of outputs that lives for one (task, seed)."""

from __future__ import annotations

import hashlib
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
