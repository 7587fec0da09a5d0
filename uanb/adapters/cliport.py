"""CLIPort's outputs as the kit's pick and place heads (:class:`CLIPortLayout`).

CLIPort (``cliport/cliport``) works on a top-down heightmap of H × W = 320 × 160 pixels of
3.125 mm over x ∈ [0.25, 0.75], y ∈ [−0.5, 0.5] m; **axis 0 (rows, u) runs along y, axis 1
(columns, v) along x** (``utils.pix_to_xyz``: x = x_min + v·s, y = y_min + u·s, the pixel's
corner; the kit's own maps use the centre, ``pixel_origin="centre"``).

* Attention (pick), ``models/core/attention.py`` ``forward``: with ``softmax=False`` (training)
  the logits flattened to **(1, H·W·R)** in (H, W, R) order, R = 1 for CLIPort's pick; with
  ``softmax=True`` (the agent's ``act``) probabilities of shape **(H, W, R)**, one softmax
  over the whole map. Accepted: (1, H·W), (H, W, 1), (H, W) or (1, 1, H, W).
* Transport (place), ``models/core/transport.py`` ``correlate``: with ``softmax=False``
  logits **(1, R, H, W)** (rotation first); with ``softmax=True`` probabilities (R, H, W),
  which the agent permutes to **(H, W, R)**; R = 36. Rotation bin k is θ = k·2π / R and
  the agent executes the yaw −θ (``eulerXYZ_to_quatXYZW((0, 0, −p_theta))``).

Whether a map is logits or probabilities is the caller's flag (``probabilities``), and it is
checked: probabilities must be ≥ 0 and sum to 1; logits that are a distribution are refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import Grid
from ._common import HeadMap, as_logits, check_bounds, layout_error, real_array

#: CLIPort's workspace (``agents/transporter.py``): [[x_min, x_max], [y_min, y_max], [z_min, z_max]] in metres
CLIPORT_BOUNDS: tuple[tuple[float, float], ...] = ((0.25, 0.75), (-0.5, 0.5), (0.0, 0.28))
PIXEL_ORIGINS = ("corner", "centre")
AXES = ("HWR", "RHW")


@dataclass(frozen=True)
class CLIPortLayout:
    """CLIPort's pixel grid and place rotations: ``bounds`` (m), ``pixel_size`` (m),
    ``rotations`` place bins, and where a pixel's world point lies (``"corner"``: CLIPort's
    ``pix_to_xyz``; ``"centre"``: the kit's)."""

    bounds: Sequence[Sequence[float]] = CLIPORT_BOUNDS
    pixel_size: float = 0.003125
    rotations: int = 36
    pixel_origin: str = "corner"

    def __post_init__(self) -> None:
        b = check_bounds(self.bounds, flat=False)
        object.__setattr__(self, "bounds", tuple(tuple(float(v) for v in row) for row in b))
        s = float(self.pixel_size)
        if not (np.isfinite(s) and s > 0):
            raise ValueError(f"pixel_size must be a positive length in metres, got {self.pixel_size!r}")
        if min(self.image_shape) < 1:
            raise ValueError(f"bounds {self.bounds} hold no pixel of {s} m")
        if int(self.rotations) != self.rotations or self.rotations < 1:
            raise ValueError(f"rotations must be a positive integer, got {self.rotations!r}")
        object.__setattr__(self, "rotations", int(self.rotations))
        if self.pixel_origin not in PIXEL_ORIGINS:
            raise ValueError(f"pixel_origin must be one of {PIXEL_ORIGINS}, got {self.pixel_origin!r}")

    @property
    def image_shape(self) -> tuple[int, int]:
        """(H, W) = (y cells, x cells)."""
        b, s = np.asarray(self.bounds), float(self.pixel_size)
        return int(round((b[1, 1] - b[1, 0]) / s)), int(round((b[0, 1] - b[0, 0]) / s))

    @property
    def pick_grid(self) -> Grid:
        s = float(self.pixel_size)
        return Grid(shape=self.image_shape, spacing=(s, s), units=("m", "m"), periodic=(False, False))

    @property
    def place_grid(self) -> Grid:
        s = float(self.pixel_size)
        return Grid(shape=(self.rotations, *self.image_shape), spacing=(360.0 / self.rotations, s, s),
                    units=("deg", "m", "m"), periodic=(True, False, False))

    def pick(self, attention: Any, probabilities: bool = False) -> HeadMap:
        """The pick head from the attention output: logits (1, H·W) / (1, 1, H, W), or the
        ``softmax=True`` probabilities (H, W, 1); (H, W) either way. Returns (H, W) logits."""
        h, w = self.image_shape
        expected = (f"the attention map over {h} x {w} pixels (rows along y): (1, {h * w}), (1, 1, {h}, {w}), "
                    f"({h}, {w}, 1) or ({h}, {w})")
        a = real_array(attention, "attention", expected)
        if a.size != h * w or a.shape not in ((1, h * w), (1, 1, h, w), (h, w, 1), (h, w)):
            raise layout_error("attention", expected, a)
        return HeadMap(np.ascontiguousarray(as_logits(a.reshape(h, w), bool(probabilities), "attention", (0, 1))),
                       self.pick_grid)

    def place(self, transport: Any, probabilities: bool = False, axes: str | None = None) -> HeadMap:
        """The place head from the transport output: logits (1, R, H, W) (``softmax=False``),
        probabilities (R, H, W) or the agent's permuted (H, W, R). ``axes`` ("RHW" or "HWR")
        says which for a 3-D map (inferred when R differs from H and W). Returns (R, H, W)
        logits, the kit's place layout (rotation first)."""
        h, w = self.image_shape
        r = self.rotations
        expected = f"the transport map: (1, {r}, {h}, {w}), ({r}, {h}, {w}) or ({h}, {w}, {r})"
        t = real_array(transport, "transport", expected)
        if t.shape == (1, r, h, w):
            t = t[0]
            axes = axes or "RHW"
        if axes is not None and axes not in AXES:
            raise ValueError(f"axes must be one of {AXES}, got {axes!r}")
        if t.shape == (r, h, w) and t.shape == (h, w, r) and axes is None:
            raise ValueError("transport: (R, H, W) and (H, W, R) have the same shape here; give axes='RHW' or 'HWR'")
        if axes is None:
            axes = "RHW" if t.shape == (r, h, w) else "HWR"
        want = (r, h, w) if axes == "RHW" else (h, w, r)
        if t.shape != want:
            raise layout_error("transport", expected + f" (axes {axes})", t)
        if axes == "HWR":
            t = np.moveaxis(t, -1, 0)
        return HeadMap(np.ascontiguousarray(as_logits(t, bool(probabilities), "transport", (0, 1, 2))),
                       self.place_grid)

    def xy(self, pixel: Sequence[int]) -> tuple[float, float]:
        """World (x, y) in metres of pixel (row u, column v): x = x_min + v·s, y = y_min + u·s
        (+ s/2 each with ``pixel_origin="centre"``)."""
        u, v = (int(c) for c in pixel)
        h, w = self.image_shape
        if not (0 <= u < h and 0 <= v < w):
            raise ValueError(f"pixel {tuple(pixel)} is outside the {h} x {w} image")
        half = 0.5 if self.pixel_origin == "centre" else 0.0
        b, s = self.bounds, float(self.pixel_size)
        return float(b[0][0] + (v + half) * s), float(b[1][0] + (u + half) * s)

    def pixel(self, xy: Sequence[float]) -> tuple[int, int]:
        """The pixel (u, v) of a world (x, y) in metres: CLIPort's ``xyz_to_pix`` (round) with
        ``pixel_origin="corner"``, the pixel holding it (floor) with ``"centre"``; ValueError for a
        point outside the image (by more than half a pixel with "corner")."""
        b, s = np.asarray(self.bounds), float(self.pixel_size)
        rounding = np.round if self.pixel_origin == "corner" else np.floor
        u = int(rounding((float(xy[1]) - b[1, 0]) / s))
        v = int(rounding((float(xy[0]) - b[0, 0]) / s))
        h, w = self.image_shape
        if self.pixel_origin == "centre":  # a point on the far edge belongs to the last pixel
            u, v = min(u, h) - (u == h), min(v, w) - (v == w)
        if not (0 <= u < h and 0 <= v < w):
            raise ValueError(f"point (x, y) = ({float(xy[0]):.4f}, {float(xy[1]):.4f}) m is outside the heightmap's "
                             f"bounds x {tuple(b[0])}, y {tuple(b[1])} m: give metres in the workspace's frame")
        return u, v

    def theta(self, rotation_bin: int) -> float:
        """θ = k·2π / R in radians of place bin k (the executed yaw is −θ)."""
        k = int(rotation_bin)
        if not 0 <= k < self.rotations:
            raise ValueError(f"rotation bin {k} is outside [0, {self.rotations})")
        return k * 2 * np.pi / self.rotations

    def decode(self, pick_cell: Sequence[int], place_cell: Sequence[int]) -> dict[str, Any]:
        """The pick-and-place of a pick cell (row, col) and a place cell (k, row, col):
        pick and place (x, y) in metres, θ and the executed yaw −θ (radians, in (−π, π])."""
        k, u, v = (int(c) for c in place_cell)
        yaw = -self.theta(k) % (2 * np.pi)
        yaw = float(yaw - 2 * np.pi if yaw > np.pi else yaw)  # in (−π, π]
        return {"pick_xy": self.xy(pick_cell), "place_xy": self.xy((u, v)), "theta": self.theta(k),
                "place_yaw": yaw, "cells": {"pick": tuple(int(c) for c in pick_cell), "place": (k, u, v)}}
