"""What the policies over the kit's trained heads share: a frozen head, its inference precision,
its checkpoint hash, and a memo of outputs that lives for one (task, seed)."""

from __future__ import annotations

import hashlib
import os
import warnings
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import torch
from torch import nn


def state_dict_sha256(module: nn.Module) -> str:
    """sha256 over the state dict: each entry's name, dtype, shape and raw bytes, in key order."""
    return tensors_sha256(module.state_dict())


def tensors_sha256(state: Mapping[str, torch.Tensor]) -> str:
    """:func:`state_dict_sha256` of a state dict held without its module (a loaded snapshot)."""
    digest = hashlib.sha256()
    for name, t in sorted(state.items()):
        t = t.detach().cpu().contiguous()
        digest.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


class SlowBF16Warning(UserWarning):
    """bf16 autocast was asked for on a CPU without native bf16 kernels."""


#: ``ONEDNN_MAX_CPU_ISA`` values that leave oneDNN without native bf16 kernels (the ISAs below
#: AVX512_CORE_BF16); ``ATEN_CPU_CAPABILITY`` values that leave ATen without AVX-512
NO_BF16_ONEDNN_ISAS = ("SSE41", "AVX", "AVX2", "AVX2_VNNI", "AVX512_CORE", "AVX512_CORE_VNNI")
NO_BF16_ATEN_CAPABILITIES = ("default", "avx2")


def native_bf16(environ: Mapping[str, str] | None = None) -> bool:
    """Whether bf16 runs on native kernels here: oneDNN reports bf16 support (AVX-512 BF16 or
    AMX) and neither ``ONEDNN_MAX_CPU_ISA`` nor ``ATEN_CPU_CAPABILITY`` caps the kernels below
    it (the CPU flags alone would still say bf16: on a Zen 5 machine with native bf16, those caps
    made the PerAct-style bf16 forward 760 ms against 60 ms in fp32). Without native kernels bf16
    convolutions and matrix products run on reference ones: on a 2-core AMD EPYC with AVX2 only,
    one forward pass took 12.8 times as long in bf16 as in fp32 for the PerAct-style head and
    26.6 times for the RVT-style one."""
    env = os.environ if environ is None else environ
    if env.get("ONEDNN_MAX_CPU_ISA", "").upper() in NO_BF16_ONEDNN_ISAS:
        return False
    if env.get("ATEN_CPU_CAPABILITY", "").lower() in NO_BF16_ATEN_CAPABILITIES:
        return False
    return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def default_precision() -> str:
    """This machine's inference and training precision: ``"bf16"`` where it runs on native
    kernels (:func:`native_bf16`), ``"fp32"`` elsewhere."""
    return "bf16" if native_bf16() else "fp32"


def require_native_bf16(bf16: bool, what: str) -> None:
    """Refuse a long job (pre-training, a study stage) in bf16 on a CPU without native bf16,
    where it would run 10-30 times slower: the error names ``--precision fp32``, which then
    enters the job's provenance and configuration ids."""
    if bf16 and not native_bf16():
        raise ValueError(f"{what} runs in bf16, but this CPU has no native bf16 kernels (no AVX-512 BF16 or AMX, "
                         "or ONEDNN_MAX_CPU_ISA / ATEN_CPU_CAPABILITY caps them): it would run 10-30 times slower "
                         "than fp32. Pass --precision fp32 (it enters the provenance and the configuration ids), "
                         "or run it on a CPU with native bf16")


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
