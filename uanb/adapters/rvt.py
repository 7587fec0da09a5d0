"""RVT's outputs as the kit's heads (:class:`RVTLayout`).

RVT (``NVlabs/RVT``, ``rvt/mvt/mvt_single.py`` ``forward`` and ``rvt/models/rvt_agent.py``
``get_q`` / ``get_wpt``) returns per batch:

* ``trans`` — translation heatmap logits **(B, V, H, W)**, V = 5 virtual views in the order
  top, front, back, left, right (``rvt/mvt/renderer.py`` ``get_cube_R_T``), H = W = 220
  (RVT-2: 224); **one softmax per view** (``get_wpt``: softmax over h·w per view);
* ``feat`` — **(B, 3·N + 4)** logits with ``rot_ver = 0``: N = 360 / 5 = 72 bins of the x, y
  and z Euler angles, then 2 gripper logits (index 1: open), then 2 collision logits (index
  1: ignore collisions), as PerAct's.

The 3-D point: RVT places the scene in a cube, normalised = (world − centre)·scale
(``mvt/utils.place_pc_in_cube``; :class:`RVTCube`), renders the views of [−1, 1]³ with
orthographic cameras, and takes the argmax over a res³ grid of cell centres of that cube
(``linspace(−1 + 1/res, 1 − 1/res, res)``, res = the image size) of the mean over views of each
view's probability at the point's projection, read by inverse-distance weights of the four
pixels around it (``renderer.get_max_3d_frm_hm_cube``) — the kit's
:class:`~uanb.selection.multiview.ViewSampler` and :class:`~uanb.selection.multiview.MultiViewGrid`.

**The projection is given, not re-derived:** ``projection`` holds, per view, the map from a
point of the cube frame to its pixel (row, column) in index space (pixel centres at integers):
a (V, 2, 4) affine matrix (orthographic views, RVT's cameras) or a (V, 3, 4) projective one
(pinhole; row = m₀·x̃ / m₂·x̃, col = m₁·x̃ / m₂·x̃). Build it from the renderer that made the
views (RVT's screen points are (x = column, y = row): swap them).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import Grid
from ..selection.multiview import MultiViewGrid, ViewSampler
from ._common import TWO_STATES, HeadMap, as_logits, batch_of, check_shape, real_array, rotation_bins, rotation_grid
from .peract import HEADS, PerActAction, decoded_cells

RVT_VIEWS: tuple[str, ...] = ("top", "front", "back", "left", "right")


@dataclass(frozen=True)
class RVTCube:
    """Where RVT's normalised cube sits in the world: normalised = (world − centre)·scale
    (``place_pc_in_cube``: scale = 2 / the largest extent, centre = the midpoint; metres)."""

    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float = 1.0

    def __post_init__(self) -> None:
        c = np.asarray(self.centre, dtype=np.float64).reshape(-1)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise ValueError(f"cube centre must be three finite numbers (m), got {self.centre!r}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"cube scale must be positive (1/m), got {self.scale!r}")
        object.__setattr__(self, "centre", tuple(float(v) for v in c))
        object.__setattr__(self, "scale", float(self.scale))

    def to_world(self, normalised: Any) -> np.ndarray:
        return np.asarray(normalised, dtype=np.float64) / self.scale + np.asarray(self.centre)


@dataclass(frozen=True, eq=False)
class RVTLayout:
    """RVT's action space: V views of ``image_size``² pixels with their ``projection`` from
    the cube frame (see the module docstring), ``candidates``³ cell centres of the cube
    [−1, 1]³ (RVT: the image size), Euler bins of ``rotation_resolution`` degrees. The
    views' sampler is built once per layout (its cost grows with candidates³ · V)."""

    projection: Any
    image_size: int = 220
    candidates: int = 220
    rotation_resolution: float = 5.0
    views: tuple[str, ...] = RVT_VIEWS

    def __post_init__(self) -> None:
        m = np.asarray(self.projection, dtype=np.float64)
        if m.ndim != 3 or m.shape[1:] not in ((2, 4), (3, 4)) or m.shape[0] < 1 or not np.isfinite(m).all():
            raise ValueError(f"projection must be (views, 2, 4) affine or (views, 3, 4) projective matrices from the "
                             f"cube frame to (row, col) pixels, got shape {m.shape}")
        if m.shape[0] != len(self.views):
            raise ValueError(f"projection has {m.shape[0]} views, views names {len(self.views)}: {self.views}")
        for name in ("image_size", "candidates"):
            v = getattr(self, name)
            if int(v) != v or v < 2:
                raise ValueError(f"{name} must be an integer >= 2, got {v!r}")
            object.__setattr__(self, name, int(v))
        object.__setattr__(self, "projection", m)
        rotation_bins(self.rotation_resolution)

    @property
    def rotation_bins(self) -> int:
        return rotation_bins(self.rotation_resolution)

    def points(self) -> np.ndarray:
        """(res, res, res, 3) cell centres of [−1, 1]³ in the cube frame, (x, y, z) C order."""
        res = self.candidates
        axis = -1.0 + (2.0 * np.arange(res) + 1.0) / res
        return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)

    def pixels(self, points: Any) -> np.ndarray:
        """(V, …, 2) (row, col) index-space pixels of cube-frame points (…, 3)."""
        p = np.asarray(points, dtype=np.float64)
        h = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
        out = np.einsum("vij,...j->v...i", self.projection, h)
        if self.projection.shape[1] == 3:
            w = out[..., 2:3]
            if np.any(np.abs(w) < 1e-12):
                raise ValueError("a candidate point projects to infinity (w = 0) in some view")
            out = out[..., :2] / w
        return out

    @functools.cached_property
    def sampler(self) -> ViewSampler:
        """The gather reading the V heatmaps at every candidate's projection (built once)."""
        return ViewSampler.build(self.pixels(self.points()), (self.image_size, self.image_size))

    def translation_grid(self, cube: RVTCube) -> MultiViewGrid:
        """The translation action space in metres for ``cube``: each view's pixel spans
        2 / (image size · scale) m (the views cover the cube), the candidates 2 / (res · scale) m."""
        view = Grid(shape=(self.image_size,) * 2, spacing=(2.0 / (self.image_size * cube.scale),) * 2,
                    units=("m", "m"))
        points = Grid(shape=(self.candidates,) * 3, spacing=(2.0 / (self.candidates * cube.scale),) * 3,
                      units=("m",) * 3, periodic=(False,) * 3)
        return MultiViewGrid(view, points, self.sampler)

    def heads(self, trans: Any, feat: Any, cubes: RVTCube | Sequence[RVTCube] | None = None
              ) -> list[dict[str, HeadMap]]:
        """Per sample, the six heads {name: HeadMap} from RVT's ``trans`` (B, V, H, W) and
        ``feat`` (B, 3·N + 4) logits; ``cubes``: each sample's :class:`RVTCube` (one for all;
        default: the cube frame itself, scale 1 m⁻¹)."""
        v, s, n = len(self.views), self.image_size, self.rotation_bins
        trans_layout = f"trans logits of shape (B, {v}, {s}, {s}) (batch, view {self.views}, row, col)"
        feat_layout = f"feat logits of shape (B, {3 * n + 4}) (x, y, z Euler bins of {n}, 2 gripper, 2 collision)"
        t = real_array(trans, "trans", trans_layout)
        b = batch_of(t, "trans", trans_layout)
        check_shape(t, (b, v, s, s), "trans", trans_layout)
        f = real_array(feat, "feat", feat_layout)
        check_shape(f, (b, 3 * n + 4), "feat", feat_layout)
        cube_list = [cubes or RVTCube()] * b if cubes is None or isinstance(cubes, RVTCube) else list(cubes)
        if len(cube_list) != b:
            raise ValueError(f"cubes: one RVTCube per sample ({b}), got {len(cube_list)}")
        rot = rotation_grid(n)
        out = []
        for i, cube in enumerate(cube_list):
            grids = {"translation": self.translation_grid(cube), "rot_x": rot, "rot_y": rot, "rot_z": rot,
                     "gripper": TWO_STATES, "collision": TWO_STATES}
            maps = {"translation": as_logits(t[i], False, "trans", (1, 2)),
                    **{h: as_logits(f[i, k * n:(k + 1) * n], False, "feat", (0,))
                       for k, h in enumerate(("rot_x", "rot_y", "rot_z"))},
                    "gripper": f[i, 3 * n:3 * n + 2], "collision": f[i, 3 * n + 2:]}
            out.append({h: HeadMap(np.ascontiguousarray(maps[h]), grids[h]) for h in HEADS})
        return out

    def position(self, index: Sequence[int], cube: RVTCube | None = None) -> tuple[float, float, float]:
        """The world point (m) of candidate (i, j, k) in ``cube``."""
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        res = self.candidates
        if idx.shape != (3,) or np.any(idx < 0) or np.any(idx >= res):
            raise ValueError(f"candidate index must be three integers in [0, {res}), got {tuple(index)}")
        normalised = -1.0 + (2.0 * idx + 1.0) / res
        return tuple(float(x) for x in (cube or RVTCube()).to_world(normalised))

    def decode(self, cells: Mapping[str, Sequence[int]], cube: RVTCube | None = None) -> PerActAction:
        """The keyframe of one chosen cell per head (translation: a candidate index)."""
        missing = [h for h in HEADS if h not in cells]
        if missing:
            raise ValueError(f"decode needs a cell for every head {HEADS}; missing {missing}")
        c = decoded_cells(cells, self.rotation_bins)
        euler = tuple(float(c[h][0] * self.rotation_resolution - 180.0) for h in ("rot_x", "rot_y", "rot_z"))
        return PerActAction(self.position(c["translation"], cube), euler, c["gripper"][0] == 1,
                            c["collision"][0] == 1, c)
