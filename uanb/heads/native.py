"""The kit's heads' outputs in the real models' native layouts, and the layouts that read them back.

What a practitioner's PerAct, RVT or CLIPort would hand to :mod:`uanb.adapters`, made from the
kit's own heads so the whole path runs offline:

* PerAct-style: ``q_trans`` (1, 1, 50, 50, 50), ``rot_grip_q`` (1, 3·72 + 2), ``collision_q``
  (1, 2) with PerAct's collision index (1: ignore collisions = the kit's avoidance off);
* RVT-style: ``trans`` (1, 5, 128, 128), ``feat`` (1, 3·72 + 4); the projection of the kit's
  five orthographic views from the cube frame as (5, 2, 4) affine matrices;
* CLIPort-style: the attention logits (1, 320·160) and the transport logits (1, 36, 320, 160)
  with CLIPort's rotation sense (bin k executes yaw −k·10°; the kit's bin k executes +k·10°, so
  bin k of the kit is CLIPort's bin −k mod 36).

:data:`PERACT_LAYOUT`, :func:`rvt_layout` and :data:`CLIPORT_LAYOUT` describe the kit's geometry
in those layouts (bounds, voxels, views, pixel centres).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..adapters import CLIPortLayout, PerActLayout, RVTCube, RVTLayout
from ..sim.camera import BOUNDS as RAVENS_BOUNDS
from ..sim.camera import CAMERA
from ..sim.rlbench.geometry import BOUNDS, ROTATION_RESOLUTION, SIDE, VIEW_SIZE, VOXELS

#: the kit's RLBench-style workspace as PerAct's flat scene bounds, 50³ voxels of 2 cm, 5° bins
PERACT_LAYOUT = PerActLayout(scene_bounds=tuple(BOUNDS[:, 0]) + tuple(BOUNDS[:, 1]), voxels=VOXELS,
                             rotation_resolution=ROTATION_RESOLUTION)
#: the kit's workspace cube in RVT's normalisation: centre the cube's midpoint, scale 2 / side
RVT_CUBE = RVTCube(tuple(BOUNDS.mean(axis=1)), 2.0 / SIDE)
#: the kit's Ravens-style heightmap: its bounds and pixels, pixel centres, 36 place rotations
CLIPORT_LAYOUT = CLIPortLayout(bounds=RAVENS_BOUNDS, pixel_size=CAMERA.pixel_size, rotations=CAMERA.rotation_bins,
                               pixel_origin="centre")


def view_projection(size: int = VIEW_SIZE) -> np.ndarray:
    """(5, 2, 4) affine maps from RVT's cube frame to (row, col) index-space pixels of the kit's
    views (:func:`uanb.sim.rlbench.views.project`, which is affine: signed axis copies and
    offsets), read off at the cube frame's origin and unit points."""
    from ..sim.rlbench.views import project

    basis = np.vstack([np.zeros(3), np.eye(3)])  # cube frame: origin, then e_x, e_y, e_z
    pix = project(RVT_CUBE.to_world(basis), size)[0] - 0.5  # (5, 4, 2)
    linear = pix[:, 1:] - pix[:, :1]  # (5, 3, 2)
    return np.concatenate([np.moveaxis(linear, 1, 2), pix[:, 0, :, None]], axis=-1)


@functools.lru_cache(maxsize=2)
def rvt_layout(size: int = VIEW_SIZE) -> RVTLayout:
    """The kit's RVT-style action space as an :class:`~uanb.adapters.RVTLayout`: its five views
    of ``size``² pixels, 50 candidates per axis (the 2 cm voxel centres)."""
    return RVTLayout(view_projection(size), image_size=size, candidates=VOXELS,
                     rotation_resolution=ROTATION_RESOLUTION)


def peract_native(heads: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The six kit heads of one keyframe ({name: logits}) as PerAct's ``q_trans``,
    ``rot_grip_q`` and ``collision_q`` (batch of one; collision reversed to PerAct's index)."""
    rot = np.concatenate([heads["rot_x"], heads["rot_y"], heads["rot_z"], heads["gripper"]])
    return {"q_trans": np.asarray(heads["translation"])[None, None], "rot_grip_q": rot[None],
            "collision_q": np.asarray(heads["collision"])[::-1][None].copy()}


def rvt_native(heads: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The six kit heads of one RVT-style keyframe as RVT's ``trans`` and ``feat`` (``rot_ver``
    0; batch of one; collision reversed to RVT's index)."""
    feat = np.concatenate([heads["rot_x"], heads["rot_y"], heads["rot_z"], heads["gripper"],
                           np.asarray(heads["collision"])[::-1]])
    return {"trans": np.asarray(heads["translation"])[None], "feat": feat[None]}


def cliport_native(pick: Any = None, place: Any = None) -> dict[str, np.ndarray]:
    """The kit's pick logits (320, 160) as CLIPort's flattened attention logits (1, 320·160),
    and its place logits (36, 320, 160) as the transport's (1, 36, 320, 160) in CLIPort's
    rotation sense (kit bin k → bin −k mod 36)."""
    out = {}
    if pick is not None:
        out["attention"] = np.asarray(pick).reshape(1, -1)
    if place is not None:
        p = np.asarray(place)
        out["transport"] = np.roll(p[::-1], 1, axis=0)[None].copy()
    return out


def native_collision_to_kit(ignore_collisions: bool) -> bool:
    """The kit's collision-avoidance flag of PerAct's / RVT's ``ignore_collisions``."""
    return not bool(ignore_collisions)
