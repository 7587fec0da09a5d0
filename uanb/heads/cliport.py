"""A CLIPort-style two-stream head at a CPU-friendly size, and the policy that decodes it.

Structure (CLIPort / Transporter, scaled down; weights are untrained until the kit's training
code produces a checkpoint):

* Input: the 320 × 160 top-down heightmap as 6 channels: RGB and the height repeated three
  times, each normalised with Ravens' constants (:func:`obs_to_tensor`).
* Language: :class:`uanb.heads.language.TextEncoder` (word embedding + GRU, trained from
  scratch; CLIP is not available offline) gives a d-dimensional sentence vector that FiLMs
  (x ← x·(1 + γ) + β, per channel) the bottleneck of every stream. ``text_encoder="bigru"``
  (the committed default head) reads the instruction in both directions; ``"gru"`` (the first
  checkpoint) keeps the forward state after the last word, which all but loses the first words
  — the colour or shape that names what to pick (:meth:`CLIPortHead.sentence_spread`).
* Pick: a small fully convolutional U-Net (a stride-2 stem, three more stride-2 levels to
  1/16 resolution, FiLM at the bottleneck, bilinear upsampling with skip connections back to
  1/2, a 1×1 conv, bilinear upsampling to 320 × 160), one logit per pixel: one softmax over
  :data:`uanb.sim.camera.PICK_GRID`.
* Place (Transporter): a key U-Net over the whole image gives C = 3 feature channels; a query
  U-Net over the 64 × 64 input crop centred on the pick pixel (the input is zero-padded by
  half a crop, so crops at the border work) gives C-channel crop features, which are rotated
  to the 36 yaw bins with one batched ``affine_grid``/``grid_sample`` (bin k turns the crop by
  +k·10° in the world x–y plane: the object turns by place.yaw − pick.yaw). Each rotated crop
  is cross-correlated with the key features (zero-padded by half a crop) by FFT
  (``torch.fft.rfft2``, always float32; :func:`correlate_conv` is the direct ``conv2d``
  reference). Logits (36, 320, 160): one softmax over :data:`uanb.sim.camera.PLACE_GRID`.
  By default (``place_scale=2``) the correlation runs at half resolution (160 × 80 key
  features, 32 × 32 kernels, 6.25 mm cells) and the 36 maps are bilinearly upsampled to
  320 × 160; ``place_scale=1`` correlates at full resolution, ≈ 3–4× slower.

Measurements (development machine: 2 cores, CPU only, another long job running on the same
cores the whole time, so every number is noisy; median of 7 after 2 warm-ups, one observation
including ``obs_to_tensor``, ``torch.no_grad()``, random weights; repeat with
``python -c "from uanb.heads.cliport import measure; print(measure())"``):

=====================================  ===========  ==============  =====================
forward, one observation, 1 thread     fp32         bf16 autocast   fp32, 2 threads (busy)
=====================================  ===========  ==============  =====================
pick logits (320×160)                  ≈ 18 ms      ≈ 11–12 ms      ≈ 45 ms
place logits, ``place_scale=2``        ≈ 44 ms      ≈ 30 ms         ≈ 740 ms
place logits, ``place_scale=1``        ≈ 140–170 ms ≈ 140 ms        ≈ 1000 ms
=====================================  ===========  ==============  =====================

The correlation alone (1 thread, fp32): at full resolution FFT ≈ 104–120 ms against
≈ 560–590 ms for ``conv2d`` with the 36 rotated crops as kernels; at half resolution FFT
≈ 13–18 ms against ≈ 35 ms. The FFT is used at both.

With the other core busy, two-thread torch ops stall (the last column), as §5 of the reference
notes: run one torch thread per worker. bf16 autocast speeds the convolutions up (the CPU has
``avx512_bf16``); the FFT correlation stays in float32, so it gains little at full resolution.

Parameters: 1,391,383 (≈ 5.6 MB as float32) with the forward GRU: text encoder 30,656, pick
U-Net 453,553, key and query U-Nets 453,587 each; 1,385,239 with the bidirectional one (text
encoder 24,512: 32 units each way).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .frozen import FrozenHeadPolicy, SlowBF16Warning, state_dict_sha256  # noqa: F401 (re-exported)
from .language import TextEncoder, Tokenizer
from .timing import median_ms

#: Ravens' input normalisation (transporter.py): colour in [0, 1], height in metres.
COLOR_MEAN, COLOR_STD = 0.18877631, 0.07276466
HEIGHT_MEAN, HEIGHT_STD = 0.00509261, 0.00903967
CROP = 64  # query crop side (pixels)
ROTATIONS = 36  # place yaw bins (10°), as PLACE_GRID
WIDTHS = (16, 32, 64, 128)  # U-Net channels per level: 1/2, 1/4, 1/8, 1/16 resolution
FEATURES = 3  # key/query feature channels (Transporter's output dimension)
LANG_DIM = 64
PLACE_SCALE = 2  # correlate at half resolution (2) and upsample the logits, or at full (1)
#: the family's six Ravens-style training tasks: the paper's four (packing stand-ins) and two
#: more; the default tokenizer's vocabulary is built from their instruction templates
TRAIN_TASKS: tuple[str, ...] = (
    "stack-block-pyramid-seq-seen-colors", "packing-seen-objects-seq", "packing-seen-objects-group",
    "assembling-kits-seq-seen-colors", "put-block-in-bowl-seen-colors", "towers-of-hanoi-seq-seen-colors",
)


def obs_to_tensor(obs: Mapping[str, Any]) -> torch.Tensor:
    """(1, 6, 320, 160) float32: normalised RGB, then the normalised height three times."""
    color = torch.as_tensor(np.asarray(obs["color"]), dtype=torch.float32).permute(2, 0, 1) / 255.0
    height = torch.as_tensor(np.asarray(obs["height"], dtype=np.float32))
    color = (color - COLOR_MEAN) / COLOR_STD
    height = ((height - HEIGHT_MEAN) / HEIGHT_STD).expand(3, *height.shape)
    return torch.cat([color, height], dim=0)[None].contiguous()


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1), nn.ReLU(inplace=True))


class FiLMUNet(nn.Module):
    """A small U-Net working from 1/2 resolution; the language vector FiLMs its bottleneck.

    A stride-2 stem, then ``len(widths) − 1`` stride-2 levels (so the bottleneck is at
    1/2^len(widths)), bilinear upsampling with skip connections back to 1/2 resolution, a 1×1
    output conv, and, when ``size`` is given, bilinear upsampling of the output to ``size``.
    Input sides must divide by 2^len(widths).
    """

    def __init__(self, in_ch: int, out_ch: int, widths: Sequence[int] = WIDTHS,
                 lang_dim: int = LANG_DIM, film_all: bool = False) -> None:
        super().__init__()
        self.stem = _conv(in_ch, widths[0], stride=2)
        self.down = nn.ModuleList(nn.Sequential(_conv(a, b, stride=2), _conv(b, b))
                                  for a, b in zip(widths[:-1], widths[1:]))
        self.film = nn.Linear(lang_dim, 2 * widths[-1])
        self.up = nn.ModuleList(_conv(b + a, a) for a, b in zip(widths[:-1], widths[1:]))
        # film_all: language also FiLMs the output of every decoder level (CLIPort fuses language
        # at several decoder layers), so it can select among objects at high resolution
        self.up_film = (nn.ModuleList(nn.Linear(lang_dim, 2 * a) for a in widths[:-1])
                        if film_all else None)
        self.out = nn.Conv2d(widths[0], out_ch, 1)

    def forward(self, x: torch.Tensor, lang: torch.Tensor,
                size: tuple[int, int] | None = None) -> torch.Tensor:
        skips = [self.stem(x)]
        for block in self.down:
            skips.append(block(skips[-1]))
        h = skips.pop()
        gamma, beta = self.film(lang).to(h.dtype)[:, :, None, None].chunk(2, dim=1)
        h = h * (1 + gamma) + beta
        films = reversed(self.up_film) if self.up_film is not None else [None] * len(self.up)
        for block, skip, film in zip(reversed(self.up), reversed(skips), films):
            h = F.interpolate(h, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            h = block(torch.cat([h, skip.to(h.dtype)], dim=1))
            if film is not None:
                g, b = film(lang).to(h.dtype)[:, :, None, None].chunk(2, dim=1)
                h = h * (1 + g) + b
        h = self.out(h)
        if size is not None and tuple(h.shape[-2:]) != tuple(size):
            h = F.interpolate(h, size=size, mode="bilinear", align_corners=False)
        return h


def rotation_thetas(n: int = ROTATIONS) -> torch.Tensor:
    """(n, 2, 3) ``affine_grid`` matrices that turn an image's content by +k·360°/n (k = 0..n−1).

    Columns are world x and rows world y, so the normalised (x, y) of ``affine_grid`` are the
    world axes and a content rotation by θ samples the input at R(−θ)·p.
    """
    a = torch.arange(n, dtype=torch.float64) * (2 * math.pi / n)
    c, s = torch.cos(a), torch.sin(a)
    z = torch.zeros_like(a)
    return torch.stack([torch.stack([c, s, z], -1), torch.stack([-s, c, z], -1)], 1).float()


def rotate(features: torch.Tensor, thetas: torch.Tensor) -> torch.Tensor:
    """(B, C, k, k) crop features → (B, R, C, k, k), one copy turned per row of ``thetas``."""
    b, c, h, w = features.shape
    r = thetas.shape[0]
    grid = F.affine_grid(thetas.to(features.dtype), [r, c, h, w], align_corners=False)
    grid = grid.repeat(b, 1, 1, 1)
    x = features[:, None].expand(b, r, c, h, w).reshape(b * r, c, h, w)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros",
                         align_corners=False).reshape(b, r, c, h, w)


def correlate_fft(key: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
    """Cross-correlation of (B, C, H, W) ``key`` with (B, R, C, k, k) kernels → (B, R, H, W).

    Output (u, v) = Σ key_padded[u + i, v + j] · kernel[i, j] with ``key`` zero-padded by k/2,
    so a kernel's centre sits on pixel (u, v). Exact up to float rounding; float32 throughout.
    """
    key, kernels = key.float(), kernels.float()
    _, _, h, w = key.shape
    k = kernels.shape[-1]
    p = k // 2
    size = (h + 2 * p, w + 2 * p)  # no circular wrap reaches the kept (H, W) corner
    kf = torch.fft.rfft2(F.pad(key, (p, p, p, p)), s=size)
    qf = torch.fft.rfft2(kernels, s=size)
    out = torch.fft.irfft2(torch.einsum("bchw,brchw->brhw", kf, qf.conj()), s=size)
    return out[..., :h, :w].contiguous()


def correlate_conv(key: torch.Tensor, kernels: torch.Tensor) -> torch.Tensor:
    """The same cross-correlation as :func:`correlate_fft`, by ``conv2d`` (the slow reference)."""
    key, kernels = key.float(), kernels.float()
    b, _, h, w = key.shape
    k = kernels.shape[-1]
    p = k // 2
    padded = F.pad(key, (p, p, p, p))
    out = [F.conv2d(padded[i:i + 1], kernels[i])[0, :, :h, :w] for i in range(b)]
    return torch.stack(out)


class CLIPortHead(nn.Module):
    """Pick and place logits for a batch of 6 × 320 × 160 inputs and instructions.

    Weights are drawn from ``seed`` inside :func:`torch.random.fork_rng`, so building a head
    neither reads nor changes the global torch RNG and the same seed gives the same weights.
    The state dict also holds ``config`` (crop, rotations, features, place_scale, widths,
    lang_dim), so two heads that compute different maps never share a checkpoint hash.
    """

    def __init__(self, seed: int = 0, crop: int = CROP, rotations: int = ROTATIONS,
                 features: int = FEATURES, widths: Sequence[int] = WIDTHS, lang_dim: int = LANG_DIM,
                 place_scale: int = PLACE_SCALE, tokenizer: Tokenizer | None = None,
                 film_all: bool = False, text_encoder: str = "gru") -> None:
        super().__init__()
        if crop % (2 ** len(widths)):
            raise ValueError(f"crop must be divisible by {2 ** len(widths)}, got {crop}")
        if place_scale not in (1, 2):
            raise ValueError(f"place_scale must be 1 (full resolution) or 2 (half), got {place_scale}")
        self.crop, self.rotations, self.features = crop, rotations, features
        self.place_scale = place_scale
        self.tokenizer = tokenizer or Tokenizer(tasks=TRAIN_TASKS)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.text = TextEncoder(len(self.tokenizer), dim=lang_dim, kind=text_encoder)
            self.pick_net = FiLMUNet(6, 1, widths, lang_dim, film_all)
            self.key_net = FiLMUNet(6, features, widths, lang_dim, film_all)
            self.query_net = FiLMUNet(6, features, widths, lang_dim, film_all)
        self.register_buffer("thetas", rotation_thetas(rotations), persistent=False)
        # the architecture numbers travel with the weights (and so enter the checkpoint hash)
        self.film_all, self.text_encoder = bool(film_all), text_encoder
        numbers = ([crop, rotations, features, place_scale, *widths, lang_dim] + ([1] if film_all else [])
                   + ([2] if text_encoder == "bigru" else []))
        self.register_buffer("config", torch.tensor(numbers, dtype=torch.int64))

    def architecture(self) -> dict[str, Any]:
        """The keyword arguments that rebuild this head's architecture (weights aside)."""
        return {"crop": self.crop, "rotations": self.rotations, "features": self.features,
                "place_scale": self.place_scale, "film_all": self.film_all,
                "text_encoder": self.text_encoder}

    def language(self, text: str | Sequence[str], batch: int) -> torch.Tensor:
        """(B, d) sentence vectors; one string is shared by the whole batch."""
        texts = [text] * batch if isinstance(text, str) else list(text)
        if len(texts) != batch:
            raise ValueError(f"text: expected 1 or {batch} instructions, got {len(texts)}")
        ids, lengths = self.tokenizer.batch(texts)
        return self.text(ids.to(self.thetas.device), lengths)

    def sentence_spread(self, texts: Sequence[str]) -> float:
        """How far apart the sentence vectors of ``texts`` lie: the mean distance of each from
        their mean, divided by their mean norm. Near 0, the encoder gives the streams (almost) the
        same vector whatever the differing words say."""
        with torch.no_grad():
            v = self.language(list(texts), len(texts)).double()
        return float((v - v.mean(0)).norm(dim=1).mean() / v.norm(dim=1).mean())

    def pick_logits(self, obs: torch.Tensor, text: str | Sequence[str]) -> torch.Tensor:
        """(B, 6, H, W) inputs → (B, H, W) pick logits."""
        _check_input(obs)
        return self.pick_net(obs, self.language(text, obs.shape[0]), size=obs.shape[-2:])[:, 0]

    def place_logits(self, obs: torch.Tensor, text: str | Sequence[str], pick_rc: Any) -> torch.Tensor:
        """(B, 6, H, W) inputs and (B, 2) pick pixels (row, col) → (B, 36, H, W) place logits."""
        _check_input(obs)
        b, _, h, w = obs.shape
        rc = torch.as_tensor(np.asarray(pick_rc), dtype=torch.int64).reshape(-1, 2)
        if rc.shape[0] != b:
            raise ValueError(f"pick_rc: expected {b} (row, col) pairs, got shape {tuple(rc.shape)}")
        rc = torch.stack([rc[:, 0].clamp(0, h - 1), rc[:, 1].clamp(0, w - 1)], 1)
        lang = self.language(text, b)
        p = self.crop // 2
        padded = F.pad(obs, (p, p, p, p))
        crops = torch.stack([padded[i, :, r:r + self.crop, c:c + self.crop]
                             for i, (r, c) in enumerate(rc.tolist())])
        s = self.place_scale
        key = self.key_net(obs, lang, size=(h // s, w // s))
        query = self.query_net(crops, lang, size=(self.crop // s, self.crop // s))
        with torch.autocast("cpu", enabled=False):
            kernels = rotate(query.float(), self.thetas)
            logits = correlate_fft(key.float(), kernels)
            if s != 1:
                logits = F.interpolate(logits, size=(h, w), mode="bilinear", align_corners=False)
        return logits / math.sqrt(self.features * (self.crop // s) ** 2)


def _check_input(obs: torch.Tensor) -> None:
    if obs.ndim != 4 or obs.shape[1] != 6:
        raise ValueError(f"obs: expected a (B, 6, H, W) tensor, got shape {tuple(obs.shape)}")


class CLIPortPolicy(FrozenHeadPolicy):
    """The Policy and calibration interfaces over a :class:`CLIPortHead` (frozen, CPU).

    Pick is decoded first (``decoder.choose("pick", ...)``); the place map is then computed
    around the chosen pick pixel. For calibration the place map is computed around the
    expert's pick pixel (the reference notes CLIPort's own code centred it on the place pixel).

    ``memo`` (default on): within one (task, seed), a state seen before (the same colour,
    height and instruction bytes) gets the logits computed for it then, the same read-only
    array, instead of a second forward pass. The methods of a seed start from the same
    observation and often take the same actions, so they share most forward passes; the head is
    deterministic, so the logits are those a fresh pass would give. ``memo_places`` place maps
    (7 MB each) and four times as many pick maps are kept, the least recently used dropped first.
    """

    def __init__(self, head: CLIPortHead | None = None, seed: int = 0, bf16: bool = False,
                 name: str = "CLIPort-style head", memo: bool = True, memo_places: int = 12) -> None:
        super().__init__(head or CLIPortHead(seed=seed), bf16, name, memo)
        self.memo_places = int(memo_places)

    def _run(self, fn, *args) -> np.ndarray:
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            out = fn(*args)
        return out[0].float().numpy()

    def _memoised(self, key: tuple | None, compute) -> np.ndarray:
        if key is None:
            return compute()
        found = self._memo.get(key)
        if found is None:
            found = compute()
            found.setflags(write=False)
            self._memo[key] = found
            for kind, keep in (("place", self.memo_places), ("pick", 4 * self.memo_places)):
                keys = [k for k in self._memo if k[0] == kind]
                for k in keys[:max(0, len(keys) - keep)]:
                    del self._memo[k]
        else:
            self._memo.move_to_end(key)
        return found

    def _state(self, obs: Mapping[str, Any]) -> bytes | None:
        """A digest of what the head sees (colour, height, instruction), or None without a memo."""
        if not self.memo:
            return None
        digest = hashlib.blake2b(digest_size=16)
        for name in ("color", "height"):
            a = np.ascontiguousarray(obs[name])
            digest.update(f"{a.dtype}{a.shape}".encode())
            digest.update(a.data)
        digest.update(str(obs["instruction"]).encode())
        return digest.digest()

    def pick_logits(self, obs: Mapping[str, Any]) -> np.ndarray:
        """(320, 160) float32 pick logits for one observation (read-only when memoised)."""
        state = self._state(obs)
        return self._memoised(None if state is None else ("pick", state), lambda: self._run(
            self.head.pick_logits, obs_to_tensor(obs), str(obs["instruction"])))

    def place_logits(self, obs: Mapping[str, Any], pick_rc: tuple[int, int]) -> np.ndarray:
        """(36, 320, 160) float32 place logits around pick pixel ``pick_rc`` = (row, col)."""
        rc = tuple(int(v) for v in pick_rc)
        state = self._state(obs)
        return self._memoised(None if state is None else ("place", state, rc), lambda: self._run(
            self.head.place_logits, obs_to_tensor(obs), str(obs["instruction"]), [rc]))

    def act(self, obs: Mapping[str, Any], decoder, env) -> Any:
        from .pick_place import decode_pick_place

        return decode_pick_place(decoder, self.pick_logits(obs), lambda rc, xy: self.place_logits(obs, rc))

    def diagnose(self, obs: Mapping[str, Any], action, env) -> dict[str, Any]:
        """Analysis only (privileged state): the pick's xy distance (m) to the nearest object of
        the current goal, and that object's name; ``None`` values when the task has no goal left."""
        goal = env.task.goal_objects()
        if not goal:
            return {"pick_offset_m": None, "target": None}
        xy = np.array([env.world.xy_yaw(b)[:2] for b in goal])
        d = np.hypot(*(xy - np.asarray(action.pick[:2])).T)
        k = int(np.argmin(d))
        return {"pick_offset_m": float(d[k]), "target": goal[k].name}

    def calibration_logits(self, obs: Mapping[str, Any], expert_action, env
                           ) -> dict[str, tuple[np.ndarray, int]]:
        """Both heads at the expert's state; the place map is computed around the expert's pick."""
        from .pick_place import expert_targets

        pick_rc, pick_index, place_index = expert_targets(expert_action)
        return {"pick": (self.pick_logits(obs), pick_index),
                "place": (self.place_logits(obs, pick_rc), place_index)}


def make_cliport_policy(**kwargs: Any) -> CLIPortPolicy:
    """A picklable factory for the evaluation engine's workers."""
    return CLIPortPolicy(**kwargs)


def measure(repeats: int = 5, warmup: int = 2, threads: int = 1) -> dict[str, float]:
    """Median forward milliseconds (pick, place, fp32 and bf16; correlation by FFT and conv2d).

    Runs with ``threads`` torch threads (restored afterwards): on a shared 2-core machine,
    two-thread ops stall whenever the other core is busy.
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        return _measure(repeats, warmup)
    finally:
        torch.set_num_threads(previous)


def _measure(repeats: int, warmup: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    obs = {"color": rng.integers(0, 256, (320, 160, 3), dtype=np.uint8),
           "height": rng.uniform(0, 0.05, (320, 160)).astype(np.float32),
           "instruction": "put the red block on the lightest brown block"}
    out: dict[str, float] = {"parameters": float(sum(p.numel() for p in CLIPortHead().parameters()))}

    def timed(fn) -> float:
        return median_ms(fn, repeats, warmup)

    for bf16 in (False, True):
        for scale in (1, 2):
            policy = CLIPortPolicy(CLIPortHead(place_scale=scale), bf16=bf16)
            tag = ("bf16" if bf16 else "fp32") + f"_scale{scale}"
            if scale == 1:
                out[f"pick_ms_{tag[:4]}"] = timed(lambda: policy.pick_logits(obs))
            out[f"place_ms_{tag}"] = timed(lambda: policy.place_logits(obs, (160, 80)))
    g = torch.Generator().manual_seed(0)
    for scale in (1, 2):
        key = torch.randn(1, FEATURES, 320 // scale, 160 // scale, generator=g)
        kernels = torch.randn(1, ROTATIONS, FEATURES, CROP // scale, CROP // scale, generator=g)
        with torch.no_grad():
            out[f"correlate_fft_ms_scale{scale}"] = timed(lambda: correlate_fft(key, kernels))
            out[f"correlate_conv_ms_scale{scale}"] = timed(lambda: correlate_conv(key, kernels))
    return out


if __name__ == "__main__":
    for name, value in measure().items():
        print(f"{name}: {value:,.1f}")
