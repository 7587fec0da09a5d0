"""RVT's five orthographic virtual views of the point cloud, and the maps point ↔ pixel.

RVT re-renders the fused point cloud from five virtual cameras around the workspace cube —
top, front, back, left and right — orthographically, so a view's pixel is a straight ray
through the cube and a 3-D point has one pixel in every view. View v has an orthonormal frame
(right rᵥ, down dᵥ, forward fᵥ); a world point p lands at

    col = (p·rᵥ − min_cube p·rᵥ) / s,   row = (p·dᵥ − min_cube p·dᵥ) / s,
    depth = p·fᵥ − min_cube p·fᵥ         (metres from the face of the cube the view looks through),

with s = :data:`~uanb.sim.rlbench.geometry.VIEW_PIXEL` (fractional pixels; the pixel that holds
the point is the floor). Back, a pixel (row, col) at a depth is the point whose three
coordinates along (r, d, f) are those values: :func:`pixel_to_world`. A point seen in several
views is recovered from its pixels alone by :func:`pixels_to_world` (each view fixes the two
world coordinates across its ray; they are averaged) — RVT's way back from five 2-D heatmaps.

Rendering is a z-buffer over the points: per view, the nearest point of each pixel wins
(``np.minimum.at`` over all five views at once, ties to the highest point index), then every
empty pixel takes the nearest of the points within ``fill`` pixels (a small point splat, as
RVT's point renderer draws each point with a radius). Each pixel carries RGB, depth and its point's
world coordinates; empty pixels are 0 with ``filled`` false.

Measured on a scene of six blocks (four 128² cameras, ~50 k points in the cube; 2 cores under
load): at 128² no table pixel of the top view is empty even without filling, and the five
views take ≈ 6 ms with ``fill`` = 1; at RVT's 220², 24 % of those pixels are empty without
filling, none with ``fill`` = 1, ≈ 16 ms. The z-buffer uses no BLAS call: on a busy two-core
machine a (50 k × 3) @ (3 × 15) float32 matmul took longer (≈ 9 ms) than the rest together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cameras import PointCloud
from .geometry import BOUNDS, VIEW_NAMES, VIEW_SIZE

_X, _Y, _Z = np.eye(3)
#: (right, down, forward) of each view, in world coordinates.
VIEW_FRAMES: dict[str, np.ndarray] = {
    "top": np.stack([-_Y, -_X, -_Z]),  # from above; the robot's side (x = 0) at the bottom
    "front": np.stack([_Y, -_Z, -_X]),  # from +x, looking back at the robot
    "back": np.stack([-_Y, -_Z, _X]),  # from behind the robot
    "left": np.stack([-_X, -_Z, -_Y]),  # from the robot's left (+y)
    "right": np.stack([_X, -_Z, _Y]),  # from the robot's right (−y)
}
assert tuple(VIEW_FRAMES) == VIEW_NAMES
FRAMES = np.stack([VIEW_FRAMES[v] for v in VIEW_NAMES])  # (5, 3 [r, d, f], 3 [xyz])
_CORNERS = np.array([[x, y, z] for x in BOUNDS[0] for y in BOUNDS[1] for z in BOUNDS[2]])
ORIGINS = (FRAMES @ _CORNERS.T).min(axis=-1)  # (5, 3): min over the cube of p·r, p·d, p·f
# every frame axis is ± a world axis: coordinates are signed copies (no BLAS call, which on a
# busy two-core machine costs more than the whole z-buffer)
_AXIS = np.abs(FRAMES).argmax(-1)  # (5, 3)
_SIGN = FRAMES[np.arange(5)[:, None], np.arange(3)[None, :], _AXIS]  # (5, 3) of ±1
FILL = 1  # pixels: an empty pixel takes the nearest point at most this far (a 3 × 3 splat)


def project(points, size: int = VIEW_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """Fractional (row, col) pixels (5, …, 2) and depths (5, …) of world points (…, 3) in each view."""
    pts = np.asarray(points, dtype=np.float64)
    pixel = (BOUNDS[0, 1] - BOUNDS[0, 0]) / size
    flat = pts.reshape(-1, 3)[:, _AXIS] * _SIGN - ORIGINS  # (n, 5, 3)
    coords = np.moveaxis(flat, 1, 0).reshape((5,) + pts.shape)
    rows, cols = coords[..., 1] / pixel, coords[..., 0] / pixel
    return np.stack([rows, cols], -1), coords[..., 2]


def world_to_pixel(points, size: int = VIEW_SIZE) -> np.ndarray:
    """Integer (row, col) of the pixel holding each point in each view, (5, …, 2) (unclipped)."""
    return np.floor(project(points, size)[0]).astype(np.int64)


def pixel_to_world(view: int, row, col, depth, size: int = VIEW_SIZE) -> np.ndarray:
    """World points (…, 3) at fractional pixels (row, col) and depths of view ``view``.

    A pixel's centre is (row + ½, col + ½); pass integer indices + 0.5 for centres."""
    pixel = (BOUNDS[0, 1] - BOUNDS[0, 0]) / size
    r, d, f = FRAMES[view]
    o = ORIGINS[view]
    row, col, depth = (np.asarray(a, dtype=np.float64) for a in (row, col, depth))
    return ((o[0] + col[..., None] * pixel) * r + (o[1] + row[..., None] * pixel) * d
            + (o[2] + depth[..., None]) * f)


def pixels_to_world(pixels, views=range(5), size: int = VIEW_SIZE) -> np.ndarray:
    """The world point (…, 3) whose projections are ``pixels`` (len(views), …, 2) (fractional).

    Each view fixes the coordinates along its right and down axes; every world axis seen by
    at least one of ``views`` is the mean of what they say (a least-squares fit)."""
    pixel = (BOUNDS[0, 1] - BOUNDS[0, 0]) / size
    pix = np.asarray(pixels, dtype=np.float64)
    total = np.zeros(pix.shape[1:-1] + (3,))
    weight = np.zeros(3)
    for k, v in enumerate(views):
        r, d, _ = FRAMES[v]
        o = ORIGINS[v]
        for axis_vec, value in ((r, o[0] + pix[k, ..., 1] * pixel), (d, o[1] + pix[k, ..., 0] * pixel)):
            total += value[..., None] * axis_vec  # axis_vec is ± a unit world axis
            weight += np.abs(axis_vec)
    if np.any(weight == 0):
        raise ValueError(f"views {list(views)} do not fix every world axis")
    return total / weight


@dataclass
class VirtualViews:
    """Per view and pixel: rgb (5, S, S, 3) uint8, depth (5, S, S) float32 m, points
    (5, S, S, 3) float32 world m, filled (5, S, S) bool."""

    rgb: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    filled: np.ndarray

    @property
    def size(self) -> int:
        return int(self.depth.shape[-1])

    def features(self) -> np.ndarray:
        """(5, 7, S, S) float32: rgb in [0, 1], depth and x, y, z normalised to [0, 1] over the cube."""
        side = np.float32(BOUNDS[0, 1] - BOUNDS[0, 0])
        rgb = np.moveaxis(self.rgb, -1, 1).astype(np.float32) / 255
        depth = (self.depth / side)[:, None]
        xyz = (np.moveaxis(self.points, -1, 1) - BOUNDS[:, 0].astype(np.float32)[None, :, None, None]) / side
        xyz *= self.filled[:, None]
        return np.concatenate([rgb, depth, xyz], axis=1).astype(np.float32)


def render_views(cloud: PointCloud, size: int = VIEW_SIZE, fill: int = FILL) -> VirtualViews:
    """Render the five views of ``cloud`` (see the module docstring); an empty cloud gives
    empty views."""
    pts = np.asarray(cloud.points, dtype=np.float32)
    n, nv, ss = len(pts), len(VIEW_NAMES), size * size
    if n == 0:
        shape = (nv, size, size)
        return VirtualViews(np.zeros((*shape, 3), np.uint8), np.zeros(shape, np.float32),
                            np.zeros((*shape, 3), np.float32), np.zeros(shape, bool))
    pixel = np.float32((BOUNDS[0, 1] - BOUNDS[0, 0]) / size)
    coords = pts.T[_AXIS] * _SIGN.astype(np.float32)[..., None]  # (5, 3, N): right, down, forward
    coords -= ORIGINS.astype(np.float32)[..., None]
    coords = np.moveaxis(coords, 2, 1)  # (5, N, 3)
    scaled = (coords[..., :2] * (1 / pixel)).astype(np.int64)
    np.clip(scaled, 0, size - 1, out=scaled)
    cols, rows = scaled[..., 0], scaled[..., 1]
    depth = np.ascontiguousarray(coords[..., 2])
    flat = (np.arange(nv)[:, None] * ss + rows * size + cols).reshape(-1)
    depth = depth.reshape(-1)
    # z-buffer: the nearest depth per (view, pixel), then the highest point index among the
    # points at that depth (a deterministic tie-break)
    z = np.full(nv * ss, np.inf, dtype=np.float32)
    np.minimum.at(z, flat, depth)
    wins = np.flatnonzero(depth == z[flat])
    owner = np.full(nv * ss, -1, dtype=np.int64)
    np.maximum.at(owner, flat[wins], wins % n)
    z = z.reshape(nv, size, size)
    owner = owner.reshape(nv, size, size)
    if fill > 0:  # each empty pixel takes the nearest point within `fill` pixels
        zp = np.pad(z, ((0, 0), (fill, fill), (fill, fill)), constant_values=np.inf)
        op = np.pad(owner, ((0, 0), (fill, fill), (fill, fill)), constant_values=-1)
        empty = ~np.isfinite(z)
        best_z, best_o = z.copy(), owner.copy()
        for dr in range(-fill, fill + 1):
            for dc in range(-fill, fill + 1):
                if (dr, dc) == (0, 0):
                    continue
                cand_z = zp[:, fill + dr:fill + dr + size, fill + dc:fill + dc + size]
                better = empty & (cand_z < best_z)
                best_z = np.where(better, cand_z, best_z)
                best_o = np.where(better, op[:, fill + dr:fill + dr + size, fill + dc:fill + dc + size], best_o)
        z, owner = best_z, best_o
    filled = owner >= 0
    idx = np.where(filled, owner, 0)
    rgb = cloud.colors[idx] * filled[..., None]
    points = pts[idx] * filled[..., None]
    return VirtualViews(rgb.astype(np.uint8), np.where(filled, z, 0).astype(np.float32),
                        points.astype(np.float32), filled)


def cloud_view_features(points, rgb, size: int = VIEW_SIZE) -> np.ndarray:
    """(5, 7, S, S) float32 view features (:meth:`VirtualViews.features`) of a 1 cm cloud (the
    mean point and colour of each occupied 1 cm voxel): what the multi-view head sees, in
    training and at deployment alike."""
    return render_views(PointCloud(np.asarray(points, dtype=np.float32), np.asarray(rgb, dtype=np.uint8)),
                        size).features()


def view_pixels(position, size: int = VIEW_SIZE) -> np.ndarray:
    """(5, 2) continuous (row, col) of a world point in each view, in index space (pixel centres
    at integers): the centre of the multi-view head's Gaussian target."""
    return project(np.asarray(position, dtype=np.float64), size)[0] - 0.5
