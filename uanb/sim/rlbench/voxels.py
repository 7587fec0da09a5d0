"""PerAct's voxel grid of the fused point cloud: colour, occupancy and coordinates per voxel.

Point i falls in voxel ⌊(pᵢ − b₀)/s⌋ (b₀ the cube's lower corner, s the voxel size); a voxel
holding any point is occupied, and its colour and coordinates are the means of its points.
The reduction is one ``np.bincount`` of the points' flat voxel indices over the whole grid
(to find the occupied voxels, already in flat order) and one per channel over the occupied
voxels only; no sort. The grid is kept sparse (the occupied voxels), and the dense arrays are
built on demand.

:meth:`VoxelGrid.features` stacks PerAct's ten input channels, channel-first: mean x, y, z
(normalised to [0, 1] over the cube), mean r, g, b (in [0, 1]), occupancy, and the voxel's own
index coordinates (normalised), all zero in empty voxels except the index coordinates.

Measured on a scene of six blocks (~50 k points in the cube; 2 cores under load ≈ 2): the
voxelisation takes ≈ 2 ms at 50³ and ≈ 4 ms at 100³; the dense features take ≈ 1 ms (5 MB) at
50³ and ≈ 35 ms (40 MB) at 100³. The kit's grid is 50³ at 2 cm (:mod:`uanb.sim.rlbench.geometry`
says why).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cameras import PointCloud
from .geometry import BOUNDS, SIDE, VOXELS, voxel_to_world

N_FEATURES = 10


@dataclass
class VoxelGrid:
    """The occupied voxels of a ``voxels``³ grid (axes x, y, z), stored sparsely.

    ``index`` (n, 3) int16 voxel indices, in flat-index order; ``rgb`` (n, 3) uint8 mean
    colour, ``points`` (n, 3) float32 mean point (world metres) and ``counts`` (n,) int32 points
    per occupied voxel. The dense grids a network reads are built on demand
    (:meth:`occupancy_grid`, :meth:`rgb_grid`, :meth:`features`): at 100³ the ten float32
    channels are 40 MB, the occupied voxels of a scene a few hundred kB.
    """

    voxels: int
    index: np.ndarray
    rgb: np.ndarray
    points: np.ndarray
    counts: np.ndarray

    @property
    def size(self) -> float:
        return SIDE / self.voxels

    def __len__(self) -> int:
        return len(self.index)

    def occupied(self) -> np.ndarray:
        """(n, 3) indices of the occupied voxels."""
        return self.index.astype(np.int64)

    def centres(self, index=None) -> np.ndarray:
        """World centres of ``index`` (default: of the occupied voxels)."""
        return voxel_to_world(self.index if index is None else index, self.voxels)

    def _dense(self, values: np.ndarray, fill=0) -> np.ndarray:
        v = self.voxels
        out = np.full((v, v, v) + values.shape[1:], fill, dtype=values.dtype)
        i = self.index.astype(np.int64)
        out[i[:, 0], i[:, 1], i[:, 2]] = values
        return out

    def occupancy_grid(self) -> np.ndarray:
        """(V, V, V) bool."""
        return self._dense(np.ones(len(self.index), dtype=bool), False)

    def rgb_grid(self) -> np.ndarray:
        """(V, V, V, 3) uint8 mean colour, 0 where empty."""
        return self._dense(self.rgb)

    def points_grid(self) -> np.ndarray:
        """(V, V, V, 3) float32 mean point, 0 where empty."""
        return self._dense(self.points)

    def features(self, out: np.ndarray | None = None) -> np.ndarray:
        """PerAct's (10, V, V, V) float32 input channels (see the module docstring)."""
        v = self.voxels
        if out is None:
            out = np.empty((N_FEATURES, v, v, v), dtype=np.float32)
        out[:7] = 0.0
        i = self.index.astype(np.int64)
        sel = (slice(None), i[:, 0], i[:, 1], i[:, 2])
        lo = BOUNDS[:, 0].astype(np.float32)
        out[(slice(0, 3),) + sel[1:]] = ((self.points - lo) / np.float32(SIDE)).T
        out[(slice(3, 6),) + sel[1:]] = (self.rgb.astype(np.float32) / 255).T
        out[(6,) + sel[1:]] = 1.0
        axis = (np.arange(v, dtype=np.float32) + 0.5) / v
        out[7] = axis[:, None, None]
        out[8] = axis[None, :, None]
        out[9] = axis[None, None, :]
        return out


def voxelise(cloud: PointCloud, voxels: int = VOXELS, weights: np.ndarray | None = None) -> VoxelGrid:
    """The :class:`VoxelGrid` of ``cloud`` on a ``voxels``³ grid over the workspace cube.

    ``weights`` (n,) ≥ 0: point i stands for ``weights[i]`` points (a cloud already reduced to
    finer voxels, with their point counts): means are weighted, counts are summed weights,
    and a voxel whose weights sum to 0 is empty.
    """
    pts = np.asarray(cloud.points, dtype=np.float32)
    size = np.float32(SIDE / voxels)
    idx = ((pts - BOUNDS[:, 0].astype(np.float32)) / size).astype(np.int64)
    np.clip(idx, 0, voxels - 1, out=idx)
    flat = (idx[:, 0] * voxels + idx[:, 1]) * voxels + idx[:, 2]
    if weights is not None:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape != (len(pts),) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights must be {len(pts)} finite numbers >= 0, got shape {w.shape}")
    else:
        w = None
    per_cell = np.bincount(flat, weights=w, minlength=voxels ** 3)
    cells = np.flatnonzero(per_cell)
    slot = np.empty(voxels ** 3, dtype=np.int32)
    slot[cells] = np.arange(len(cells), dtype=np.int32)
    inverse = slot[flat]
    n = len(cells)
    counts = per_cell[cells]
    keep = slice(None) if w is None else w > 0  # a weightless point lies in no occupied voxel
    inverse, pts_k = inverse[keep], pts[keep]
    cols, wk = np.asarray(cloud.colors)[keep], (None if w is None else w[keep])
    points = np.empty((n, 3), dtype=np.float32)
    rgb = np.empty((n, 3), dtype=np.uint8)
    for ch in range(3):
        pw = pts_k[:, ch] if wk is None else pts_k[:, ch] * wk
        cw = cols[:, ch] if wk is None else cols[:, ch] * wk
        points[:, ch] = np.bincount(inverse, weights=pw, minlength=n) / counts
        rgb[:, ch] = np.rint(np.bincount(inverse, weights=cw, minlength=n) / counts)
    index = np.stack(np.unravel_index(cells, (voxels,) * 3), axis=1).astype(np.int16)
    return VoxelGrid(voxels, index, rgb, points, np.rint(counts).astype(np.int32))
