"""PerAct's outputs as the kit's heads (:class:`PerActLayout`).

PerAct's network (``peract/peract``, ``agents/peract_bc/perceiver_lang_io.py``, its
``forward``) returns three tensors per batch:

* ``q_trans`` — translation Q-values, **(B, 1, V, V, V)**, logits; the spatial axes are
  (x, y, z) (``qattention_peract_bc_agent.py`` builds its one-hot target at
  ``[b, :, i_x, i_y, i_z]`` from ``helpers/utils.point_to_voxel_index``), one softmax over
  all V³ voxels; V = 100 in the paper;
* ``rot_grip_q`` — **(B, 3·N + 2)**, logits: N = 360 / rotation_resolution bins (5° → 72) of
  the x, then y, then z Euler angle, then 2 gripper logits (index 1: open); each block its
  own softmax;
* ``collision_q`` — **(B, 2)**, logits (index 1: ignore collisions).

The voxel (i, j, k) is the world point ``bounds_min + res·(i, j, k) + res / 2`` (the voxel's
centre, as the agent's ``act``; res = (max − min) / V per axis); Euler bin b is b·res − 180°
(``helpers/utils.discrete_euler_to_quaternion``: scipy's extrinsic "xyz", degrees).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..geometry import Grid
from ._common import (
    TWO_STATES,
    HeadMap,
    as_logits,
    batch_of,
    check_bounds,
    check_cell,
    check_shape,
    real_array,
    rotation_bins,
    rotation_grid,
)

#: the heads, in PerAct's decoding order and the kit's names
HEADS: tuple[str, ...] = ("translation", "rot_x", "rot_y", "rot_z", "gripper", "collision")
#: PerAct's SCENE_BOUNDS (``conf/config.yaml``): [x_min, y_min, z_min, x_max, y_max, z_max] in metres
PERACT_SCENE_BOUNDS: tuple[float, ...] = (-0.3, -0.5, 0.6, 0.7, 0.5, 1.6)


def decoded_cells(cells: Mapping[str, Sequence[int]], rotation_bins: int) -> dict[str, tuple[int, ...]]:
    """The chosen cells as index tuples, each small head's one entry checked against its size."""
    out = {"translation": tuple(int(v) for v in np.atleast_1d(cells["translation"]))}
    for h in ("rot_x", "rot_y", "rot_z"):
        out[h] = (check_cell(cells[h], rotation_bins, h),)
    for h in ("gripper", "collision"):
        out[h] = (check_cell(cells[h], 2, h),)
    return out


@dataclass(frozen=True)
class PerActAction:
    """A decoded PerAct keyframe: the voxel centre (m), the three Euler angles (degrees,
    extrinsic "xyz"), the gripper and collision states, and the chosen cells."""

    position: tuple[float, float, float]
    euler_deg: tuple[float, float, float]
    gripper_open: bool
    ignore_collisions: bool
    cells: dict[str, tuple[int, ...]] = field(compare=False)

    def quaternion_xyzw(self) -> np.ndarray:
        """The rotation as scipy's (x, y, z, w) quaternion, w ≥ 0 (as PerAct's ``_get_action``)."""
        from scipy.spatial.transform import Rotation

        q = Rotation.from_euler("xyz", self.euler_deg, degrees=True).as_quat()
        return -q if q[-1] < 0 else q


@dataclass(frozen=True)
class PerActLayout:
    """PerAct's action space: V³ voxels over ``scene_bounds`` (metres), Euler bins of
    ``rotation_resolution`` degrees. ``heads`` turns the network's three output tensors into
    the kit's six (logits, Grid) pairs per sample; ``decode`` turns chosen cells into a keyframe."""

    scene_bounds: Sequence[float] = PERACT_SCENE_BOUNDS
    voxels: int = 100
    rotation_resolution: float = 5.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "scene_bounds", tuple(float(v) for v in check_bounds(self.scene_bounds).T.ravel()))
        if int(self.voxels) != self.voxels or self.voxels < 2:
            raise ValueError(f"voxels must be an integer >= 2, got {self.voxels!r}")
        object.__setattr__(self, "voxels", int(self.voxels))
        rotation_bins(self.rotation_resolution)

    @property
    def bounds(self) -> np.ndarray:
        """(3, 2) [[min, max]] per axis, metres."""
        return check_bounds(self.scene_bounds)

    @property
    def voxel_size(self) -> np.ndarray:
        """(3,) res = (max − min) / V per axis, metres."""
        b = self.bounds
        return (b[:, 1] - b[:, 0]) / self.voxels

    @property
    def rotation_bins(self) -> int:
        return rotation_bins(self.rotation_resolution)

    @property
    def grids(self) -> dict[str, Grid]:
        """Each head's grid: the voxels in metres, each Euler axis periodic in degrees."""
        v = self.voxels
        rot = rotation_grid(self.rotation_bins)
        return {"translation": Grid(shape=(v, v, v), spacing=tuple(self.voxel_size), units=("m",) * 3,
                                    periodic=(False,) * 3),
                "rot_x": rot, "rot_y": rot, "rot_z": rot, "gripper": TWO_STATES, "collision": TWO_STATES}

    def heads(self, q_trans: Any, rot_grip_q: Any, collision_q: Any) -> list[dict[str, HeadMap]]:
        """Per sample of the batch, the six heads {name: HeadMap} from PerAct's ``q_trans``
        (B, 1, V, V, V), ``rot_grip_q`` (B, 3·N + 2) and ``collision_q`` (B, 2), all logits
        (numpy or torch, any float dtype). ValueError naming the expected layout otherwise."""
        v, n = self.voxels, self.rotation_bins
        trans_layout = f"q_trans logits of shape (B, 1, {v}, {v}, {v}) (batch, channel, x, y, z)"
        rot_layout = f"rot_grip_q logits of shape (B, {3 * n + 2}) (x, y, z Euler bins of {n}, then 2 gripper)"
        col_layout = "collision_q logits of shape (B, 2) (index 1: ignore collisions)"
        q = real_array(q_trans, "q_trans", trans_layout)
        b = batch_of(q, "q_trans", trans_layout)
        check_shape(q, (b, 1, v, v, v), "q_trans", trans_layout)
        r = real_array(rot_grip_q, "rot_grip_q", rot_layout)
        check_shape(r, (b, 3 * n + 2), "rot_grip_q", rot_layout)
        c = real_array(collision_q, "collision_q", col_layout)
        check_shape(c, (b, 2), "collision_q", col_layout)
        grids = self.grids
        out = []
        for i in range(b):
            maps = {"translation": as_logits(q[i, 0], False, "q_trans", (0, 1, 2)),
                    **{h: as_logits(r[i, k * n:(k + 1) * n], False, "rot_grip_q", (0,))
                       for k, h in enumerate(("rot_x", "rot_y", "rot_z"))},
                    "gripper": r[i, 3 * n:], "collision": c[i]}
            out.append({h: HeadMap(np.ascontiguousarray(maps[h]), grids[h]) for h in HEADS})
        return out

    def position(self, index: Sequence[int]) -> tuple[float, float, float]:
        """The world point (m) of voxel (i, j, k): bounds_min + res·(i, j, k) + res / 2."""
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        if idx.shape != (3,) or np.any(idx < 0) or np.any(idx >= self.voxels):
            raise ValueError(f"voxel index must be three integers in [0, {self.voxels}), got {tuple(index)}")
        res = self.voxel_size
        return tuple(float(x) for x in self.bounds[:, 0] + res * idx + res / 2)

    def euler_deg(self, bins: Sequence[int]) -> tuple[float, float, float]:
        """Euler angles (degrees) of bins (b_x, b_y, b_z): b·resolution − 180."""
        return tuple(float(int(b) * self.rotation_resolution - 180.0) for b in bins)

    def decode(self, cells: Mapping[str, Sequence[int]]) -> PerActAction:
        """The keyframe of one chosen cell per head ({head: index tuple}, as the selectors and
        :meth:`uanb.evaluate.Decoder.choose` return them)."""
        missing = [h for h in HEADS if h not in cells]
        if missing:
            raise ValueError(f"decode needs a cell for every head {HEADS}; missing {missing}")
        c = decoded_cells(cells, self.rotation_bins)
        return PerActAction(self.position(c["translation"]),
                            self.euler_deg((c["rot_x"][0], c["rot_y"][0], c["rot_z"][0])),
                            c["gripper"][0] == 1, c["collision"][0] == 1, c)
