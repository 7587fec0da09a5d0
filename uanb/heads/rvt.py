"""An RVT-style multi-view head at a CPU-friendly size.

Structure (RVT: a multi-view transformer over orthographic virtual views, scaled down; weights
are untrained until a checkpoint is trained by the kit):

* Input: the five 128² virtual views of the point cloud (top, front, back, left, right;
  :func:`uanb.sim.rlbench.views.render_views`) with seven channels per pixel (RGB, depth and
  the pixel's point x, y, z, normalised over the workspace cube:
  :meth:`~uanb.sim.rlbench.views.VirtualViews.features`), the proprioception of the
  PerAct-style head (gripper open, the keyframe index one-hot over 25) and the instruction.
* Language: :class:`uanb.heads.language.TextEncoder` (bidirectional GRU, trained from scratch;
  CLIP is not available offline). Its sentence vector FiLMs the patch tokens and joins the
  cross-view stage as one more token.
* Encoder, per view: a 3 × 3 convolution (``stem`` channels) at 128², then ``patch``² patches
  → 16 × 16 = 256 tokens of width ``dim`` with a learned position embedding per view and
  pixel patch. ``view_depth`` attention blocks run **within each view**, then ``cross_depth``
  blocks **across all five views** (1280 tokens and the language token), as RVT does.
* Translation: each view's tokens are upsampled to 128² by a transposed convolution
  (kernel = stride = ``patch``), joined with the view's stem features (skip), fused by a 3 × 3
  convolution, and a 1 × 1 convolution gives one logit per pixel: **one heatmap per view with
  its own softmax** (:data:`uanb.sim.rlbench.geometry.VIEW_GRID`). The 3-D point is recovered
  from the five heatmaps by :mod:`uanb.selection.multiview`.
* Rotation (3 × 72 bins of 5°), gripper (2) and collision avoidance (2): as RVT, from the fused
  features pooled with each view's heatmap (the softmax-weighted mean per view) and by the
  maximum per view, joined with the mean token, the proprioception and the sentence vector,
  through an MLP.

Measurements (development machine: 2 cores, CPU only, one torch thread, both cores busy with
an evaluation run, so wall times are inflated; :func:`measure` repeats them):

=======================================  ===========  =============
one thread, wall time under load         fp32         bf16 autocast
=======================================  ===========  =============
forward, one keyframe                    ≈ 93 ms      ≈ 51 ms
training step (forward, backward, Adam),
batch 4                                  ≈ 1.03 s     ≈ 0.73 s
=======================================  ===========  =============

1,162,893 parameters (4.7 MB as float32; the family's budget is 8 MB). Decoding the
translation on :func:`translation_space` (process CPU time, synthetic sharp or broad blobs,
one per view): RVT's recovery 2.6–2.8 ms, the authors' 3 × 3 blur then recovery 5.0–5.5 ms,
the exact 3-D UA 2.8–2.9 ms at τ = 2 cm and 7.2–7.5 ms at 5 cm; building the space once per
process ≈ 0.5 s (each view's 125 000 voxel centres fall on 2500 distinct pixel locations, read
once each).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..geometry import Grid
from ..selection.multiview import MultiViewGrid, ViewSampler
from ..sim.rlbench.geometry import N_VIEWS, ROTATION_BINS, SIDE, TRANSLATION_GRID, VIEW_SIZE, voxel_to_world
from .language import TextEncoder, Tokenizer
from .peract import GRIDS as PERACT_GRIDS
from .peract import PROPRIO, Block, PerActPolicy, proprio_of

VIEW_FEATURES = 7  # rgb, depth, x, y, z per pixel
PATCH = 8
DIM = 128
VIEW_DEPTH = 2
CROSS_DEPTH = 2
ATTENTION_HEADS = 4
STEM = 16
UP = 16
LANG_DIM = 64
#: RVT's translation target: a Gaussian of this width (pixels of the view) at the expert's pixel
TARGET_SIGMA_PX = 1.5


class RVTHead(nn.Module):
    """Six heads' logits for a batch of (5, 7, 128, 128) virtual views, proprioception and instructions.

    Weights are drawn from ``seed`` inside :func:`torch.random.fork_rng` (the global torch RNG is
    neither read nor changed). ``vocabulary``: the words the tokenizer knows (saved with the
    weights). The architecture numbers are a buffer of the state dict, so they enter the
    checkpoint hash.
    """

    def __init__(self, seed: int = 0, vocabulary: Sequence[str] = (), views: int = N_VIEWS,
                 size: int = VIEW_SIZE, patch: int = PATCH, dim: int = DIM, view_depth: int = VIEW_DEPTH,
                 cross_depth: int = CROSS_DEPTH, heads: int = ATTENTION_HEADS, stem: int = STEM, up: int = UP,
                 lang_dim: int = LANG_DIM) -> None:
        super().__init__()
        if size % patch:
            raise ValueError(f"view size ({size}) must be a multiple of the patch size ({patch})")
        if dim % heads:
            raise ValueError(f"dim ({dim}) must be a multiple of the attention heads ({heads})")
        self.n_views, self.size, self.patch, self.dim = int(views), int(size), int(patch), int(dim)
        self.view_depth, self.cross_depth, self.heads = int(view_depth), int(cross_depth), int(heads)
        self.stem_ch, self.up_ch, self.lang_dim = int(stem), int(up), int(lang_dim)
        self.vocabulary = list(vocabulary)
        self.tokenizer = Tokenizer(sentences=[" ".join(self.vocabulary)])
        tokens = (size // patch) ** 2
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.text = TextEncoder(len(self.tokenizer), dim=lang_dim, kind="bigru")
            self.stem = nn.Sequential(nn.Conv2d(VIEW_FEATURES, stem, 3, padding=1), nn.GELU())
            self.patchify = nn.Conv2d(stem, dim, patch, stride=patch)
            self.position = nn.Parameter(torch.randn(1, views, tokens, dim) * 0.02)
            self.proprio = nn.Linear(PROPRIO, dim)
            self.film = nn.Linear(lang_dim, 2 * dim)
            self.lang_token = nn.Linear(lang_dim, dim)
            self.within = nn.ModuleList(Block(dim, heads) for _ in range(view_depth))
            self.across = nn.ModuleList(Block(dim, heads) for _ in range(cross_depth))
            self.upsample = nn.ConvTranspose2d(dim, up, patch, stride=patch)
            self.fuse = nn.Sequential(nn.Conv2d(stem + up, up, 3, padding=1), nn.GELU())
            self.translation = nn.Conv2d(up, 1, 1)
            width = 2 * views * up + dim + PROPRIO + lang_dim
            self.mlp = nn.Sequential(nn.Linear(width, 256), nn.GELU(),
                                     nn.Linear(256, 3 * ROTATION_BINS + 2 + 2))
        numbers = [views, size, patch, dim, view_depth, cross_depth, heads, stem, up, lang_dim]
        self.register_buffer("config", torch.tensor(numbers, dtype=torch.int64))

    def architecture(self) -> dict[str, Any]:
        """The keyword arguments that rebuild this head's architecture (weights aside)."""
        return {"views": self.n_views, "size": self.size, "patch": self.patch, "dim": self.dim,
                "view_depth": self.view_depth, "cross_depth": self.cross_depth, "heads": self.heads,
                "stem": self.stem_ch, "up": self.up_ch, "lang_dim": self.lang_dim}

    def language(self, texts: Sequence[str]) -> torch.Tensor:
        ids, lengths = self.tokenizer.batch(list(texts))
        return self.text(ids.to(self.position.device), lengths)

    def forward(self, views: torch.Tensor, proprio: torch.Tensor, texts: Sequence[str]) -> dict[str, torch.Tensor]:
        """(B, 5, 7, S, S) views, (B, 26) proprioception and B instructions → logits per head:
        ``translation`` (B, 5, S, S: one softmax per view), ``rotation`` (B, 3, 72),
        ``gripper`` (B, 2), ``collision`` (B, 2)."""
        nv, s = self.n_views, self.size
        if views.ndim != 5 or tuple(views.shape[1:]) != (nv, VIEW_FEATURES, s, s):
            raise ValueError(f"views: expected a (B, {nv}, {VIEW_FEATURES}, {s}, {s}) tensor, "
                             f"got {tuple(views.shape)}")
        b = views.shape[0]
        if tuple(proprio.shape) != (b, PROPRIO) or len(texts) != b:
            raise ValueError(f"proprio must be ({b}, {PROPRIO}) and texts {b} strings; got "
                             f"{tuple(proprio.shape)} and {len(texts)}")
        lang = self.language(texts)
        skip = self.stem(views.reshape(b * nv, VIEW_FEATURES, s, s))  # (B·V, stem, S, S)
        tokens = self.patchify(skip)  # (B·V, D, g, g)
        g = tokens.shape[-1]
        tokens = tokens.flatten(2).transpose(1, 2).reshape(b, nv, g * g, self.dim)
        tokens = tokens + self.position + self.proprio(proprio)[:, None, None]
        gamma, beta = self.film(lang).chunk(2, dim=-1)
        tokens = tokens * (1 + gamma[:, None, None]) + beta[:, None, None]
        x = tokens.reshape(b * nv, g * g, self.dim)
        for block in self.within:  # attention within each view
            x = block(x)
        x = torch.cat([x.reshape(b, nv * g * g, self.dim), self.lang_token(lang)[:, None].to(x.dtype)], dim=1)
        for block in self.across:  # attention across all views and the language token
            x = block(x)
        out = x[:, :-1]  # (B, V·g², D)
        grid = out.reshape(b * nv, g, g, self.dim).permute(0, 3, 1, 2)
        feats = self.fuse(torch.cat([skip, self.upsample(grid)], dim=1))  # (B·V, up, S, S)
        trans = self.translation(feats)[:, 0].reshape(b, nv, s, s)
        weights = torch.softmax(trans.flatten(2).float(), dim=2).to(feats.dtype)  # per view
        flat = feats.reshape(b, nv, self.up_ch, s * s)
        pooled = torch.cat([torch.einsum("bvcn,bvn->bvc", flat, weights).flatten(1),
                            flat.amax(dim=3).flatten(1), out.mean(dim=1),
                            proprio.to(out.dtype), lang.to(out.dtype)], dim=1)
        rest = self.mlp(pooled)
        r = 3 * ROTATION_BINS
        return {"translation": trans, "rotation": rest[:, :r].reshape(b, 3, ROTATION_BINS),
                "gripper": rest[:, r:r + 2], "collision": rest[:, r + 2:r + 4]}


def gaussian_target(pixels: torch.Tensor, size: int, sigma: float = 1.5, cutoff: float = 3.0) -> torch.Tensor:
    """RVT's soft translation target (``generate_hm_from_pt``): per view, exp(−‖u − u*‖² / 2σ²)
    over the pixel centres, 0 beyond ``cutoff``·σ of u*, normalised to sum 1. ``pixels`` (…, 2)
    are (row, col) in index space (pixel centres at integers); σ in pixels (RVT: 1.5, cut at 3σ).
    Returns (…, size, size) float32. ValueError for σ ≤ 0 or a centre with no pixel within the cutoff."""
    if not sigma > 0:
        raise ValueError(f"sigma must be positive (pixels), got {sigma!r}")
    idx = torch.arange(size, dtype=torch.float32)
    rows = (idx - pixels[..., 0:1].float()) ** 2  # (…, S)
    cols = (idx - pixels[..., 1:2].float()) ** 2
    d2 = (rows[..., :, None] + cols[..., None, :]).flatten(-2)
    logits = (-d2 / (2.0 * sigma * sigma)).masked_fill(d2 > (cutoff * sigma) ** 2, float("-inf"))
    if bool(torch.isinf(logits).all(dim=-1).any()):
        raise ValueError(f"a target pixel lies more than {cutoff:g}σ outside the {size}² view")
    return torch.softmax(logits, dim=-1).reshape(*pixels.shape[:-1], size, size)


def translation_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B,) cross-entropy of each view's softmax against its target heatmap, mean over views:
    −(1/V) Σ_v Σ_u t_v(u) log softmax(z_v)(u), in nats (RVT's translation loss)."""
    b, nv = logits.shape[:2]
    logp = F.log_softmax(logits.float().reshape(b, nv, -1), dim=-1)
    return -(target.reshape(b, nv, -1) * logp).sum(-1).mean(-1)


@functools.lru_cache(maxsize=2)
def translation_space(size: int = VIEW_SIZE) -> MultiViewGrid:
    """The translation action space: five ``size``² heatmaps (pixels of SIDE / size metres)
    read at the projections of the 50³ voxel centres of
    :data:`~uanb.sim.rlbench.geometry.TRANSLATION_GRID` (2 cm; RVT used a res³ grid of the
    cube with res = its view size, 220), so the chosen point is a voxel centre, the same
    action set as the PerAct-style head's. Built once per size (RVT caches the same gather)."""
    from ..sim.rlbench.views import project

    centres = voxel_to_world(np.stack(np.indices(TRANSLATION_GRID.shape), axis=-1))
    pixels = project(centres, size)[0] - 0.5  # fractional pixels → index space (centres at integers)
    view = Grid(shape=(size, size), spacing=(SIDE / size,) * 2, units=("m", "m"))
    return MultiViewGrid(view, TRANSLATION_GRID, ViewSampler.build(pixels, (size, size)))


class RVTPolicy(PerActPolicy):
    """The engine's Policy interface over an :class:`RVTHead` (frozen, CPU).

    Per keyframe: the observed cloud reduced to its 1 cm voxel means (float16, as the training
    rows store them), the five views rendered from it (:func:`uanb.sim.rlbench.views.cloud_view_features`,
    the same function training uses), one forward pass, and the six heads decoded in order
    through the decoder — the translation on :func:`translation_space` (per-view softmax, RVT's
    3-D recovery; the method's selector in its multi-view form), the rotations, gripper and
    collision on their own grids. Memo and diagnostics as :class:`~uanb.heads.peract.PerActPolicy`.
    """

    def __init__(self, head: RVTHead | None = None, seed: int = 0, bf16: bool = False,
                 name: str = "RVT-style head", memo: bool = True, memo_size: int = 32,
                 expert_diagnostics: bool = True, calibration_target: str = "gaussian") -> None:
        if calibration_target not in ("gaussian", "one_hot"):
            raise ValueError(f"calibration_target must be 'gaussian' or 'one_hot', got {calibration_target!r}")
        head = head or RVTHead(seed=seed)
        super().__init__(head, seed, bf16, name, memo, memo_size, expert_diagnostics)
        self.grids = dict(PERACT_GRIDS) | {"translation": translation_space(head.size)}
        self.calibration_target = calibration_target

    def inputs(self, obs: Mapping[str, Any], keyframe: int) -> tuple[np.ndarray, np.ndarray]:
        """(5, 7, S, S) view features and (26,) proprioception of an observation."""
        from ..sim.rlbench.cameras import PointCloud
        from ..sim.rlbench.geometry import FINE_VOXELS
        from ..sim.rlbench.views import cloud_view_features
        from ..sim.rlbench.voxels import voxelise

        fine = voxelise(PointCloud(obs["point_cloud"], obs["point_colors"]), FINE_VOXELS)
        points = fine.points.astype(np.float16).astype(np.float32)
        return cloud_view_features(points, fine.rgb, self.head.size), proprio_of(obs["gripper_open"], keyframe)

    def _memo_key(self, obs: Mapping[str, Any], keyframe: int) -> bytes:
        digest = hashlib.blake2b(digest_size=16)
        for a in (obs["point_cloud"], obs["point_colors"]):
            digest.update(np.ascontiguousarray(a).data)
        digest.update(f"{bool(obs['gripper_open'])}|{int(keyframe)}|{obs['instruction']}".encode())
        return digest.digest()

    #: the translation head holds one softmax per view: its cross-entropies are averaged per keyframe
    calibration_event_ndim = {"translation": 2}

    def calibration_logits(self, obs: Mapping[str, Any], expert_action, env) -> dict[str, tuple[np.ndarray, Any]]:
        """Every head's logits at the expert's state and its target: the translation's is, per
        view, RVT's Gaussian heatmap (σ = :data:`TARGET_SIGMA_PX`) at the expert position's pixel
        (``calibration_target="gaussian"``, as the authors calibrated), or the flat index of the
        pixel holding it (``"one_hot"``); the other heads' are the expert's flat indices."""
        from ..sim.rlbench.keyframe import Keyframe
        from ..sim.rlbench.views import view_pixels
        from .peract import keyframe_targets

        heads = self.logits(obs, env.steps)
        targets: dict[str, Any] = keyframe_targets(expert_action)
        pixels = view_pixels(np.asarray(Keyframe.parse(expert_action).position), self.head.size)
        if self.calibration_target == "gaussian":
            targets["translation"] = gaussian_target(torch.from_numpy(pixels), self.head.size,
                                                     TARGET_SIGMA_PX).numpy()
        else:
            cell = np.clip(np.floor(pixels + 0.5).astype(np.int64), 0, self.head.size - 1)
            targets["translation"] = cell[:, 0] * self.head.size + cell[:, 1]
        return {h: (heads[h], targets[h]) for h in heads}


def make_rvt_policy(**kwargs: Any) -> RVTPolicy:
    """A picklable factory for the evaluation engine's workers."""
    return RVTPolicy(**kwargs)


def measure(repeats: int = 5, warmup: int = 2, threads: int = 1, batch: int = 4,
            **architecture: Any) -> dict[str, float]:
    """:func:`~uanb.heads.timing.measure_keyframe_head` of an :class:`RVTHead` on random views
    (RVT's per-view Gaussian-target loss as the training objective)."""
    from .timing import measure_keyframe_head

    head = RVTHead(vocabulary=["stack", "the", "red", "blocks"], **architecture)
    nv, s = head.n_views, head.size
    x = torch.from_numpy(np.random.default_rng(0).uniform(0, 1, (batch, nv, VIEW_FEATURES, s, s)).astype(np.float32))
    target = gaussian_target(torch.full((batch, nv, 2), s / 2.0), s)
    return measure_keyframe_head(head, x, PROPRIO, lambda o: translation_loss(o["translation"], target).mean(),
                                 repeats, warmup, threads)


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name}: {value:,.1f}")
