"""The noisy expert: a SYNTHETIC heatmap policy built from the expert's action.

It reads the oracle's next action (privileged state) and builds CLIPort-shaped logits around
it, so the evaluation engine can be exercised and taught before any head is trained. Never
cite it as evidence for the paper's claims: every record it produces carries
``synthetic = True`` and tables label it.

Pick head (H × W pixels): the expert's pick lies on an object's top face, found as the
connected region of the heightmap within ``face_tolerance`` of the height at the expert's
pick. Calibrated log-probabilities are 0 on that face and ``off_face`` elsewhere, plus
independent per-pixel noise N(0, ``pixel_noise``²) (so the argmax lands anywhere on the face,
edges included), plus, with probability ``spike_prob`` per step, one isolated spike of height
``spike`` at a random off-face pixel (a confident single-pixel mistake). The logits are those
log-probabilities times ``overconfidence``: temperature scaling should find T ≈ overconfidence.

Both heads are decoded by :func:`uanb.heads.pick_place.decode_pick_place`, as the CLIPort-style
head's are.

Place head (36 yaw bins × H × W): a Gaussian of ``place_sigma_px`` pixels around the place
pixel, compensated for the chosen pick's offset from the expert's pick (the object turns by
the place rotation), on the expert's rotation bin, minus ``bin_penalty`` per bin away from it,
plus per-cell noise, times ``overconfidence``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class NoisyExpertSettings:
    """Shape of the synthetic heatmaps (log-probability units before over-confidence)."""

    overconfidence: float = 4.0
    pixel_noise: float = 0.5
    off_face: float = -8.0
    face_tolerance: float = 0.004  # metres
    spike_prob: float = 0.3
    spike: float = 3.0
    place_sigma_px: float = 2.0
    place_noise: float = 0.3
    bin_penalty: float = 3.0


class NoisyExpertPolicy:
    """A synthetic CLIPort-shaped policy around the oracle (see the module docstring)."""

    synthetic = True

    def __init__(self, settings: NoisyExpertSettings | None = None) -> None:
        self.settings = settings or NoisyExpertSettings()
        blob = json.dumps(asdict(self.settings), sort_keys=True).encode()
        self.checkpoint_hash = "noisy-expert-" + hashlib.sha256(blob).hexdigest()[:12]
        self.name = "noisy expert (synthetic)"
        self.rng = np.random.default_rng(0)

    def begin_episode(self, task: str, seed: int) -> None:
        """Noise depends on (task, seed, step) only, so every method sees the same draws."""
        tag = int.from_bytes(hashlib.sha256(task.encode()).digest()[:4], "little")
        self.rng = np.random.default_rng([int(seed), tag])

    # ------------------------------------------------------------------ heatmaps
    def pick_logits(self, obs: dict[str, Any], expert) -> np.ndarray:
        from scipy import ndimage

        from ..sim.camera import clip_pixel, world_to_pixel

        s = self.settings
        height = np.asarray(obs["height"], dtype=np.float64)
        r0, c0 = clip_pixel(*world_to_pixel(expert.pick[0], expert.pick[1]), height.shape)
        face = np.abs(height - height[r0, c0]) < s.face_tolerance
        labels, _ = ndimage.label(face)
        face = labels == labels[r0, c0]
        logp = np.where(face, 0.0, s.off_face) + s.pixel_noise * self.rng.standard_normal(height.shape)
        if self.rng.uniform() < s.spike_prob:
            off = np.flatnonzero(~face.ravel())
            if off.size:
                logp.ravel()[off[self.rng.integers(off.size)]] = s.spike
        return (s.overconfidence * logp).astype(np.float32)

    def place_logits(self, obs: dict[str, Any], expert, pick_xy: tuple[float, float]) -> np.ndarray:
        from ..sim.camera import PLACE_GRID, world_to_pixel, yaw_to_bin

        s = self.settings
        bins, h, w = PLACE_GRID.shape
        turn = expert.place[2] - expert.pick[2]
        dx, dy = pick_xy[0] - expert.pick[0], pick_xy[1] - expert.pick[1]
        cx = expert.place[0] + np.cos(turn) * dx - np.sin(turn) * dy
        cy = expert.place[1] + np.sin(turn) * dx + np.cos(turn) * dy
        r0, c0 = world_to_pixel(cx, cy)
        rows = np.arange(h, dtype=np.float32)[:, None]
        cols = np.arange(w, dtype=np.float32)[None, :]
        spatial = -((rows - r0) ** 2 + (cols - c0) ** 2) / np.float32(2 * s.place_sigma_px**2)
        k0 = yaw_to_bin(turn, bins)
        dk = np.abs((np.arange(bins) - k0 + bins // 2) % bins - bins // 2).astype(np.float32)
        logp = self.rng.standard_normal((bins, h, w), dtype=np.float32)
        logp *= np.float32(s.place_noise)
        logp += spatial[None]
        logp -= np.float32(s.bin_penalty) * dk[:, None, None]
        logp *= np.float32(s.overconfidence)
        return logp

    # ------------------------------------------------------------------ the policy interface
    def act(self, obs: dict[str, Any], decoder, env) -> Any:
        from .pick_place import decode_pick_place

        expert = env.oracle_action()
        return decode_pick_place(decoder, self.pick_logits(obs, expert),
                                 lambda rc, xy: self.place_logits(obs, expert, xy))

    def calibration_logits(self, obs: dict[str, Any], expert_action, env) -> dict[str, tuple[np.ndarray, int]]:
        """Both heads at the expert's state; the place map is built around the expert's pick."""
        from .pick_place import expert_targets

        pick = self.pick_logits(obs, expert_action)
        place = self.place_logits(obs, expert_action, expert_action.pick[:2])
        _, pick_index, place_index = expert_targets(expert_action)
        return {"pick": (pick, pick_index), "place": (place, place_index)}


def make_noisy_expert(**settings: Any) -> NoisyExpertPolicy:
    """A picklable factory for the evaluation engine's workers."""
    return NoisyExpertPolicy(NoisyExpertSettings(**settings))
