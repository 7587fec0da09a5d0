"""A PerAct-style voxel head at a CPU-friendly size, and the policy that decodes it head by head.

Structure (PerAct: a Perceiver IO over 3-D voxel patches, scaled down; weights are untrained
until :mod:`uanb.train.peract` produces a checkpoint):

* Input: the 50³ voxel grid of the fused point cloud at 2 cm with PerAct's ten channels per
  voxel (mean point xyz and mean colour in [0, 1], occupancy, the voxel's own normalised
  index; :meth:`uanb.sim.rlbench.voxels.VoxelGrid.features`), and a proprioceptive vector
  (gripper open ∈ {0, 1}, the keyframe index one-hot over 25), as PerAct's low-dimensional state.
* Language: :class:`uanb.heads.language.TextEncoder` (word embedding + bidirectional GRU,
  trained from scratch with the head; CLIP is not available offline). Its sentence vector
  FiLMs the patch tokens (x ← x·(1 + γ) + β) and joins them as one more token.
* Encoder: a 3 × 3 × 3 convolution (``stem`` channels) at 50³, then 5³ patches → 10³ = 1000
  tokens of width ``dim`` with a learned 3-D position embedding; ``latents`` learned latent
  vectors cross-attend to the tokens, ``depth`` self-attention blocks refine them, and the
  tokens cross-attend back to the latents (Perceiver IO's decoder).
* Translation: the decoded tokens are upsampled to 50³ by a transposed convolution (kernel =
  stride = 5), joined with the stem's features (skip), fused by a 3³ convolution, and a 1³
  convolution gives one logit per voxel: **one softmax over all 125 000 voxels**
  (:data:`uanb.sim.rlbench.geometry.TRANSLATION_GRID`).
* Rotation, gripper, collision: as PerAct, from the fused voxel features pooled two ways —
  the maximum over voxels and the mean weighted by the translation softmax — joined with the
  mean decoded token, the proprioception and the sentence vector, through an MLP:
  three rotation heads of 72 bins (5°, periodic; :data:`~uanb.sim.rlbench.geometry.ROTATION_GRID`),
  a gripper head (closed 0 / open 1) and a collision-avoidance head (off 0 / on 1).

Measurements (development machine: 2 cores, CPU only, two evaluation workers busy on the same
cores, so these are process CPU times, which contention inflates far less than wall time; one torch thread;
:func:`measure` gives wall times):

=======================================  ===========  =============
one thread, CPU time                     fp32         bf16 autocast
=======================================  ===========  =============
forward, one keyframe                    ≈ 70 ms      ≈ 36 ms
training step (forward, backward, Adam),
batch 4                                  ≈ 0.90 s     ≈ 0.47 s
=======================================  ===========  =============

1,356,397 parameters (5.4 MB as float32; the family's budget is 8 MB). The Perceiver itself is
cheap (cross-attention of 128 latents to 1000 tokens, four self-attention blocks: ≈ 5 ms of the
forward pass in bf16); the full-resolution 3-D convolutions dominate, which is why the stem and
the upsampled features have 8 channels: with 16 each a training step cost ≈ 0.83 s (bf16,
batch 4), and the Perceiver-IO structure fits the budget without falling back to a 3-D U-Net.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..sim.rlbench.geometry import (
    COLLISION_GRID,
    EPISODE_LENGTH,
    GRIPPER_GRID,
    ROTATION_BINS,
    ROTATION_GRID,
    TRANSLATION_GRID,
    VOXELS,
    voxel_to_world,
    world_to_voxel,
)
from ..sim.rlbench.voxels import N_FEATURES
from .frozen import FrozenHeadPolicy, state_dict_sha256  # noqa: F401 (state_dict_sha256: re-exported)
from .language import TextEncoder, Tokenizer
from .timing import measure_keyframe_head

#: the heads in decoding order, with their grids (each decoded through the method's decoder)
HEADS: tuple[str, ...] = ("translation", "rot_x", "rot_y", "rot_z", "gripper", "collision")
GRIDS = {"translation": TRANSLATION_GRID, "rot_x": ROTATION_GRID, "rot_y": ROTATION_GRID,
         "rot_z": ROTATION_GRID, "gripper": GRIPPER_GRID, "collision": COLLISION_GRID}
PROPRIO = 1 + EPISODE_LENGTH  # gripper open, and the keyframe index one-hot over the episode's 25
PATCH = 5
DIM = 128
LATENTS = 128
DEPTH = 4
ATTENTION_HEADS = 4
STEM = 8
UP = 8
LANG_DIM = 64
MLP_RATIO = 2


class Block(nn.Module):
    """Pre-norm attention (self-attention, or cross-attention to ``context``) and an MLP, both residual."""

    def __init__(self, dim: int, heads: int, cross: bool = False, mlp_ratio: int = MLP_RATIO) -> None:
        super().__init__()
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(dim) if cross else None
        self.attn = nn.MultiheadAttention(dim, heads, batch_first=True)
        self.norm_mlp = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, dim * mlp_ratio), nn.GELU(), nn.Linear(dim * mlp_ratio, dim))

    def forward(self, x: torch.Tensor, context: torch.Tensor | None = None) -> torch.Tensor:
        q = self.norm_q(x)
        kv = q if self.norm_kv is None else self.norm_kv(context)
        x = x + self.attn(q, kv, kv, need_weights=False)[0]
        return x + self.mlp(self.norm_mlp(x))


def vocabulary_of(sentences: Sequence[str]) -> list[str]:
    """The sorted words of ``sentences`` (what a head's tokenizer is built from and saved with)."""
    return list(Tokenizer(sentences=list(sentences)).vocab[2:])


class PerActHead(nn.Module):
    """Six heads' logits for a batch of (10, 50, 50, 50) voxel inputs, proprioception and instructions.

    Weights are drawn from ``seed`` inside :func:`torch.random.fork_rng` (the global torch RNG is
    neither read nor changed). ``vocabulary``: the words the tokenizer knows (the training
    instructions' words, saved with the weights; an empty one maps every word to ``<unk>``).
    The architecture numbers are a buffer of the state dict, so they enter the checkpoint hash.
    """

    def __init__(self, seed: int = 0, vocabulary: Sequence[str] = (), voxels: int = VOXELS,
                 patch: int = PATCH, dim: int = DIM, latents: int = LATENTS, depth: int = DEPTH,
                 heads: int = ATTENTION_HEADS, stem: int = STEM, up: int = UP, lang_dim: int = LANG_DIM) -> None:
        super().__init__()
        if voxels % patch:
            raise ValueError(f"voxels ({voxels}) must be a multiple of the patch size ({patch})")
        if dim % heads:
            raise ValueError(f"dim ({dim}) must be a multiple of the attention heads ({heads})")
        self.voxels, self.patch, self.dim = int(voxels), int(patch), int(dim)
        self.n_latents, self.depth, self.heads, self.stem_ch, self.up_ch = latents, depth, heads, stem, up
        self.lang_dim = lang_dim
        self.vocabulary = list(vocabulary)
        self.tokenizer = Tokenizer(sentences=[" ".join(self.vocabulary)])
        tokens = (voxels // patch) ** 3
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.text = TextEncoder(len(self.tokenizer), dim=lang_dim, kind="bigru")
            self.stem = nn.Sequential(nn.Conv3d(N_FEATURES, stem, 3, padding=1), nn.GELU())
            self.patchify = nn.Conv3d(stem, dim, patch, stride=patch)
            self.position = nn.Parameter(torch.randn(1, tokens, dim) * 0.02)
            self.proprio = nn.Linear(PROPRIO, dim)
            self.film = nn.Linear(lang_dim, 2 * dim)
            self.lang_token = nn.Linear(lang_dim, dim)
            self.latents = nn.Parameter(torch.randn(1, latents, dim) * 0.02)
            self.encode = Block(dim, heads, cross=True)
            self.process = nn.ModuleList(Block(dim, heads) for _ in range(depth))
            self.decode = Block(dim, heads, cross=True)
            self.upsample = nn.ConvTranspose3d(dim, up, patch, stride=patch)
            self.fuse = nn.Sequential(nn.Conv3d(stem + up, up, 3, padding=1), nn.GELU())
            self.translation = nn.Conv3d(up, 1, 1)
            width = 2 * up + dim + PROPRIO + lang_dim
            self.mlp = nn.Sequential(nn.Linear(width, 256), nn.GELU(),
                                     nn.Linear(256, 3 * ROTATION_BINS + 2 + 2))
        numbers = [voxels, patch, dim, latents, depth, heads, stem, up, lang_dim]
        self.register_buffer("config", torch.tensor(numbers, dtype=torch.int64))

    def architecture(self) -> dict[str, Any]:
        """The keyword arguments that rebuild this head's architecture (weights aside)."""
        return {"voxels": self.voxels, "patch": self.patch, "dim": self.dim, "latents": self.n_latents,
                "depth": self.depth, "heads": self.heads, "stem": self.stem_ch, "up": self.up_ch,
                "lang_dim": self.lang_dim}

    def language(self, texts: Sequence[str]) -> torch.Tensor:
        ids, lengths = self.tokenizer.batch(list(texts))
        return self.text(ids.to(self.position.device), lengths)

    def forward(self, voxels: torch.Tensor, proprio: torch.Tensor, texts: Sequence[str]) -> dict[str, torch.Tensor]:
        """(B, 10, V, V, V) inputs, (B, 2) proprioception and B instructions → logits per head:
        ``translation`` (B, V, V, V), ``rotation`` (B, 3, 72), ``gripper`` (B, 2), ``collision`` (B, 2)."""
        v = self.voxels
        if voxels.ndim != 5 or tuple(voxels.shape[1:]) != (N_FEATURES, v, v, v):
            raise ValueError(f"voxels: expected a (B, {N_FEATURES}, {v}, {v}, {v}) tensor, got {tuple(voxels.shape)}")
        b = voxels.shape[0]
        if tuple(proprio.shape) != (b, PROPRIO) or len(texts) != b:
            raise ValueError(f"proprio must be ({b}, {PROPRIO}) and texts {b} strings; got "
                             f"{tuple(proprio.shape)} and {len(texts)}")
        lang = self.language(texts)
        skip = self.stem(voxels)
        tokens = self.patchify(skip)  # (B, D, g, g, g)
        g = tokens.shape[-1]
        tokens = tokens.flatten(2).transpose(1, 2) + self.position + self.proprio(proprio)[:, None]
        gamma, beta = self.film(lang).chunk(2, dim=-1)
        tokens = tokens * (1 + gamma[:, None]) + beta[:, None]
        inputs = torch.cat([tokens, self.lang_token(lang)[:, None]], dim=1)
        z = self.encode(self.latents.expand(b, -1, -1), inputs)
        for block in self.process:
            z = block(z)
        out = self.decode(tokens, z)  # (B, g³, D)
        grid = out.transpose(1, 2).reshape(b, self.dim, g, g, g)
        feats = self.fuse(torch.cat([skip, self.upsample(grid)], dim=1))  # (B, up, V, V, V)
        trans = self.translation(feats)[:, 0]
        weights = torch.softmax(trans.flatten(1).float(), dim=1).to(feats.dtype)
        flat = feats.flatten(2)
        pooled = torch.cat([flat.amax(dim=2), torch.einsum("bcn,bn->bc", flat, weights), out.mean(dim=1),
                            proprio.to(out.dtype), lang.to(out.dtype)], dim=1)
        rest = self.mlp(pooled)
        r = 3 * ROTATION_BINS
        return {"translation": trans, "rotation": rest[:, :r].reshape(b, 3, ROTATION_BINS),
                "gripper": rest[:, r:r + 2], "collision": rest[:, r + 2:r + 4]}


def proprio_of(gripper_open: bool, keyframe: int) -> np.ndarray:
    """(26,) float32 proprioception: gripper open (1/0), then the keyframe index one-hot (indices
    past the episode's last share its slot). One-hot, not k/25: keyframes 0 and 1 of a task often
    differ only in what comes next (open before the grasp, closed after it), and a difference of
    0.04 in one input is slow to learn."""
    out = np.zeros(PROPRIO, dtype=np.float32)
    out[0] = float(bool(gripper_open))
    out[1 + min(max(int(keyframe), 0), EPISODE_LENGTH - 1)] = 1.0
    return out


def split_heads(out: Mapping[str, Any]) -> dict[str, Any]:
    """The six named heads of one sample's outputs (the batch axis already removed)."""
    rot = out["rotation"]
    return {"translation": out["translation"], "rot_x": rot[0], "rot_y": rot[1], "rot_z": rot[2],
            "gripper": out["gripper"], "collision": out["collision"]}


def keyframe_targets(keyframe: Any, voxels: int = VOXELS) -> dict[str, int]:
    """Each head's flat target index for a keyframe: the voxel holding its position (clipped to
    the grid), its three rotation bins, gripper open → 1, collision avoidance on → 1."""
    from ..sim.rlbench.keyframe import Keyframe

    kf = Keyframe.parse(keyframe)
    ijk = np.clip(world_to_voxel(np.asarray(kf.position), voxels), 0, voxels - 1)
    return {"translation": int(np.ravel_multi_index(tuple(int(i) for i in ijk), (voxels,) * 3)),
            "rot_x": int(kf.rotation[0]), "rot_y": int(kf.rotation[1]), "rot_z": int(kf.rotation[2]),
            "gripper": int(kf.gripper_open), "collision": int(kf.avoid_collisions)}


class PerActPolicy(FrozenHeadPolicy):
    """The engine's Policy and calibration interfaces over a :class:`PerActHead` (frozen, CPU).

    Each keyframe runs the head once and decodes its six heads in :data:`HEADS` order through
    the method's decoder, each on its own grid (translation in metres, rotations in degrees on a
    periodic axis, gripper and collision as two states). The keyframe index (for the
    proprioception) is the environment's step count. ``memo``: within one (task, seed) the
    outputs for a state seen before (the same voxels, gripper state, keyframe index and
    instruction) are reused, the same read-only arrays (the head is deterministic).
    """

    def __init__(self, head: PerActHead | None = None, seed: int = 0, bf16: bool = False,
                 name: str = "PerAct-style head", memo: bool = True, memo_size: int = 32,
                 expert_diagnostics: bool = True) -> None:
        super().__init__(head or PerActHead(seed=seed), bf16, name, memo)
        self.memo_size = int(memo_size)
        self.expert_diagnostics = bool(expert_diagnostics)

    def inputs(self, obs: Mapping[str, Any], keyframe: int) -> tuple[np.ndarray, np.ndarray]:
        """(10, V, V, V) voxel features and (2,) proprioception of an observation."""
        return obs["voxels"].features(), proprio_of(obs["gripper_open"], keyframe)

    def _memo_key(self, obs: Mapping[str, Any], keyframe: int) -> bytes:
        """What identifies a state for the memo: the head's input, digested."""
        grid = obs["voxels"]
        digest = hashlib.blake2b(digest_size=16)
        for a in (grid.index, grid.rgb, grid.points):
            digest.update(np.ascontiguousarray(a).data)
        digest.update(f"{bool(obs['gripper_open'])}|{int(keyframe)}|{obs['instruction']}".encode())
        return digest.digest()

    def logits(self, obs: Mapping[str, Any], keyframe: int) -> dict[str, np.ndarray]:
        """The six heads' float32 logits for one observation (read-only when memoised)."""
        key = None
        if self.memo:
            key = self._memo_key(obs, keyframe)
            if key in self._memo:
                self._memo.move_to_end(key)
                return self._memo[key]
        x, p = self.inputs(obs, keyframe)
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            out = self.head(torch.from_numpy(x)[None], torch.from_numpy(p)[None], [str(obs["instruction"])])
        heads = {k: np.ascontiguousarray(v) for k, v in split_heads(
            {k: t[0].float().numpy() for k, t in out.items()}).items()}
        for a in heads.values():
            a.setflags(write=False)
        if key is not None:
            self._memo[key] = heads
            while len(self._memo) > self.memo_size:
                self._memo.popitem(last=False)
        return heads

    #: each head's action space, handed to the decoder (a subclass may change the translation's)
    grids: Mapping[str, Any] = GRIDS

    def act(self, obs: Mapping[str, Any], decoder, env) -> Any:
        from ..sim.rlbench.keyframe import Keyframe

        heads = self.logits(obs, env.steps)
        chosen = {h: decoder.choose(h, heads[h], self.grids[h]).index for h in HEADS}
        position = voxel_to_world(np.asarray(chosen["translation"]), VOXELS)
        return Keyframe(tuple(float(v) for v in position),
                        (chosen["rot_x"][0], chosen["rot_y"][0], chosen["rot_z"][0]),
                        bool(chosen["gripper"][0] == 1), bool(chosen["collision"][0] == 1))

    def diagnose(self, obs: Mapping[str, Any], action, env) -> dict[str, Any]:
        """Analysis only (privileged): how the chosen keyframe differs from the expert's next one
        (:meth:`~uanb.sim.rlbench.env.RLBenchEnv.oracle_action`, asked once per step, so the k-th
        step is compared with the expert's k-th keyframe from the state the policy reached).
        ``translation_error_m`` (Euclidean, metres), ``rotation_error_bins`` (the largest
        circular bin distance over the three axes), ``gripper_match``, ``collision_match``.
        Asking the oracle moves nothing in the scene; ``expert_diagnostics=False`` skips it. When
        the expert has no valid keyframe from the state reached (its plan points outside the
        workspace: an object was knocked out of it), the result is ``{"expert_valid": False}``
        and the episode goes on: diagnostics never end an episode."""
        if not self.expert_diagnostics:
            return {}
        from ..sim.rlbench.keyframe import Keyframe

        chosen = Keyframe.parse(action)
        try:
            expert = Keyframe.parse(env.oracle_action())
        except ValueError:
            return {"expert_valid": False}
        off = np.abs(np.asarray(chosen.rotation) - np.asarray(expert.rotation)) % ROTATION_BINS
        return {"translation_error_m": float(np.linalg.norm(np.subtract(chosen.position, expert.position))),
                "rotation_error_bins": int(np.minimum(off, ROTATION_BINS - off).max()),
                "gripper_match": bool(chosen.gripper_open == expert.gripper_open),
                "collision_match": bool(chosen.avoid_collisions == expert.avoid_collisions)}

    def calibration_logits(self, obs: Mapping[str, Any], expert_action, env) -> dict[str, tuple[np.ndarray, int]]:
        """Every head's logits at the expert's state and the expert's flat index on its grid."""
        heads = self.logits(obs, env.steps)
        targets = keyframe_targets(expert_action, self.head.voxels)
        return {h: (heads[h], targets[h]) for h in HEADS}


def make_peract_policy(**kwargs: Any) -> PerActPolicy:
    """A picklable factory for the evaluation engine's workers."""
    return PerActPolicy(**kwargs)


def measure(repeats: int = 5, warmup: int = 2, threads: int = 1, batch: int = 4,
            **architecture: Any) -> dict[str, float]:
    """:func:`measure_keyframe_head` of a :class:`PerActHead` on random voxel inputs (the
    translation cross-entropy as the training objective)."""
    head = PerActHead(vocabulary=["stack", "the", "red", "blocks"], **architecture)
    v = head.voxels
    x = torch.from_numpy(np.random.default_rng(0).uniform(0, 1, (batch, N_FEATURES, v, v, v)).astype(np.float32))
    target = torch.zeros(batch, dtype=torch.int64)
    def loss(o: dict[str, torch.Tensor]) -> torch.Tensor:
        return F.cross_entropy(o["translation"].flatten(1).float(), target)

    return measure_keyframe_head(head, x, PROPRIO, loss, repeats, warmup, threads)


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name}: {value:,.1f}")
