"""Transporter-style SE(2) augmentation: one random rotation and shift of the whole heightmap.

For each sample an angle θ ~ U[0, 2π) and a shift t (pixels) are drawn; the image is warped
so that the content at pixel-centre position p moves to R(θ)(p − c) + c + t, with c the image
centre, (columns, rows) as the plane's axes (columns along world x, rows along world y, so a
rotation of the image is a rotation of the scene about the vertical axis). Pixel labels move the
same way. A rigid motion of the whole scene turns the held object and its target alike, so the
place *rotation* label (place.yaw − pick.yaw) does not change. A draw that would push a label
outside the image (with ``margin`` pixels to spare) is redrawn, up to ``tries`` times, then the
sample is left as it was. Pixels uncovered by the warp are zero: black colour, height 0 m
(the table), as in Ravens. Draws come from the generator passed in (no global RNG).
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F


def draw_transforms(rng: np.random.Generator, labels: np.ndarray, shape: tuple[int, int],
                    max_shift: float = 20.0, margin: int = 2, tries: int = 10
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per sample (θ radians, shift (dx, dy) pixels) keeping every label inside the image.

    ``labels``: (B, L, 2) pixel (row, col) labels of each sample. Returns θ (B,) and t (B, 2).
    """
    h, w = shape
    b = labels.shape[0]
    theta, shift = np.zeros(b), np.zeros((b, 2))
    centre = np.array([w / 2, h / 2])
    for i in range(b):
        pts = labels[i][:, ::-1].astype(np.float64) + 0.5  # (col, row) pixel centres
        for _ in range(tries):
            a = rng.uniform(0, 2 * math.pi)
            t = rng.uniform(-max_shift, max_shift, size=2)
            moved = _move(pts, a, t, centre)
            if np.all((moved >= margin) & (moved < np.array([w, h]) - margin)):
                theta[i], shift[i] = a, t
                break
    return theta, shift


def _move(pts: np.ndarray, a: float, t: np.ndarray, centre: np.ndarray) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    rot = np.array([[c, -s], [s, c]])
    return (pts - centre) @ rot.T + centre + t


def move_labels(labels: np.ndarray, theta: np.ndarray, shift: np.ndarray,
                shape: tuple[int, int]) -> np.ndarray:
    """(B, L, 2) integer (row, col) labels after each sample's transform (floor of the moved centre)."""
    h, w = shape
    centre = np.array([w / 2, h / 2])
    out = np.empty_like(labels)
    for i in range(labels.shape[0]):
        moved = _move(labels[i][:, ::-1].astype(np.float64) + 0.5, theta[i], shift[i], centre)
        col = np.clip(np.floor(moved[:, 0]), 0, w - 1)
        row = np.clip(np.floor(moved[:, 1]), 0, h - 1)
        out[i] = np.stack([row, col], axis=1).astype(labels.dtype)
    return out


def warp(images: torch.Tensor, theta: np.ndarray, shift: np.ndarray) -> torch.Tensor:
    """(B, C, H, W) images warped by each sample's (θ, shift); bilinear, zeros outside."""
    b, _, h, w = images.shape
    cols = torch.arange(w, dtype=torch.float64) + 0.5
    rows = torch.arange(h, dtype=torch.float64) + 0.5
    qy, qx = torch.meshgrid(rows, cols, indexing="ij")
    a = torch.as_tensor(theta, dtype=torch.float64)[:, None, None]
    tx = torch.as_tensor(shift[:, 0], dtype=torch.float64)[:, None, None]
    ty = torch.as_tensor(shift[:, 1], dtype=torch.float64)[:, None, None]
    # source = R(−θ)(q − c − t) + c
    dx, dy = qx - w / 2 - tx, qy - h / 2 - ty
    sx = torch.cos(a) * dx + torch.sin(a) * dy + w / 2
    sy = -torch.sin(a) * dx + torch.cos(a) * dy + h / 2
    grid = torch.stack([2 * sx / w - 1, 2 * sy / h - 1], dim=-1).to(images.dtype)
    return F.grid_sample(images, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
