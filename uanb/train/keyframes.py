"""Keyframe demonstrations of the RLBench-style tasks for the PerAct- and RVT-style heads.

A set is named like every demonstration set (:class:`uanb.train.demos.DemoSet`: task, split,
first seed index, count) and made by the kit's one demonstration loop
(:func:`uanb.sim.demos.expert_episodes`: successful expert episodes only, discarded seeds
listed). Each kept keyframe stores what the heads need, before the keyframe is executed:

* the fused point cloud reduced to its occupied **1 cm** voxels (100³ over the workspace):
  mean point (float16 metres), mean colour (uint8) and point count per voxel, ragged across
  rows (``offset`` (N + 1,) into ``points``, ``rgb``, ``counts``). At 1 cm the cloud keeps
  what the 2 cm head grid needs and survives the augmentation's rotation without holes; the
  count-weighted means of the 1 cm voxels give the 2 cm grid's means (:func:`voxel_grid`);
* the proprioception (``state_open``: the gripper open before the keyframe; ``step``, the
  keyframe index), the ``instruction``, ``seed``;
* the expert's keyframe: ``position`` (3,) float32 metres, ``rotation`` (3,) int16 Euler bins,
  ``gripper_open`` and ``collision`` (avoidance on) bools.

:func:`augment` is PerAct's SE(3) augmentation (a random yaw about the workspace's vertical
centre line within ±45° and a shift within ±12.5 cm per axis, applied to the cloud and to the
keyframe alike; a draw that would move the keyframe out of the workspace is redrawn);
:func:`make_batch` turns rows into the voxel head's inputs and targets, :func:`make_view_batch`
into the multi-view head's (the five virtual views rendered from the augmented 1 cm cloud).
Draws come from the generator passed in (no global RNG).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..sim.rlbench.cameras import PointCloud
from ..sim.rlbench.geometry import (  # noqa: F401 (FINE_VOXELS: re-exported for the sets' readers)
    BOUNDS,
    FINE_VOXELS,
    VIEW_SIZE,
    VOXELS,
    bins_to_euler,
    euler_to_bins,
    in_workspace,
    world_to_voxel,
)
from ..sim.rlbench.views import cloud_view_features as views_of_cloud
from ..sim.rlbench.views import view_pixels
from ..sim.rlbench.voxels import VoxelGrid, voxelise
from .demo_set import DemoSet

MAX_SHIFT = 0.125  # m, per axis (PerAct's trans_aug_range); upward only on z, see draw_transform
MAX_YAW = 45.0  # degrees (PerAct's rot_aug_range about z)
CENTRE = np.array([(BOUNDS[0, 0] + BOUNDS[0, 1]) / 2, (BOUNDS[1, 0] + BOUNDS[1, 1]) / 2, 0.0])
ROW_KEYS = ("position", "rotation", "gripper_open", "collision", "state_open", "step", "seed", "instruction")


def generate(demo_set: DemoSet, max_tries: int | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Run the expert on ``demo_set`` (an RLBench-style task); (arrays, record) as the module says."""
    from ..sim.demos import expert_episodes
    from ..sim.rlbench.keyframe import Keyframe
    from ..sim.rlbench.physics import RLBENCH_SIM_VERSION
    from ..sim.rlbench.registry import make

    def record(obs, action, env) -> VoxelGrid:
        return voxelise(PointCloud(obs["point_cloud"], obs["point_colors"]), FINE_VOXELS)

    rows: dict[str, list] = {k: [] for k in ROW_KEYS}
    grids: list[VoxelGrid] = []
    episodes = []
    env = make(demo_set.task, observe=("cloud",))
    try:
        run = expert_episodes(demo_set.task, demo_set.split, demo_set.count, start=demo_set.start,
                              max_tries=max_tries, env=env, record=record)
        for episode in run:
            steps = []
            for k, s in enumerate(episode.steps):
                kf = Keyframe.parse(s.action)
                grids.append(s.record)
                for key, value in (("position", kf.position), ("rotation", kf.rotation),
                                   ("gripper_open", kf.gripper_open), ("collision", kf.avoid_collisions),
                                   ("state_open", bool(s.obs["gripper_open"])), ("step", k),
                                   ("seed", episode.seed), ("instruction", str(s.obs["instruction"]))):
                    rows[key].append(value)
                steps.append({"position": list(kf.position), "rotation": list(kf.rotation),
                              "gripper_open": kf.gripper_open, "avoid_collisions": kf.avoid_collisions})
            info = episode.reset_info
            episodes.append({"seed": episode.seed, "variation": info.get("variation"),
                             "instruction": info.get("instruction"), "descriptions": info.get("descriptions"),
                             "steps": steps})
    finally:
        env.close()
    arrays = {
        "position": np.asarray(rows["position"], dtype=np.float32).reshape(-1, 3),
        "rotation": np.asarray(rows["rotation"], dtype=np.int16).reshape(-1, 3),
        "gripper_open": np.asarray(rows["gripper_open"], dtype=bool),
        "collision": np.asarray(rows["collision"], dtype=bool),
        "state_open": np.asarray(rows["state_open"], dtype=bool),
        "step": np.asarray(rows["step"], dtype=np.int32),
        "seed": np.asarray(rows["seed"], dtype=np.int32),
        "instruction": np.asarray(rows["instruction"]),
        "offset": np.concatenate([[0], np.cumsum([len(g) for g in grids])]).astype(np.int64),
        "points": np.concatenate([g.points for g in grids] or [np.zeros((0, 3))]).astype(np.float16),
        "rgb": np.concatenate([g.rgb for g in grids] or [np.zeros((0, 3))]).astype(np.uint8),
        "counts": np.concatenate([g.counts for g in grids] or [np.zeros(0)]).astype(np.uint16),
    }
    rec = {"task": demo_set.task, "split": demo_set.split, "start": demo_set.start, "count": demo_set.count,
           "sim_version": RLBENCH_SIM_VERSION, "kept": len(episodes), "discarded_seeds": run.discarded,
           "steps": int(len(arrays["seed"])), "episodes": episodes}
    return arrays, rec


class Keyframes:
    """Rows of one or more keyframe sets, loaded into memory; ``cloud(i)`` is row i's 1 cm cloud."""

    def __init__(self, paths: Sequence[str | Path]) -> None:
        if not paths:
            raise ValueError("no keyframe sets given")
        parts = []
        for p in paths:
            with np.load(p) as z:
                parts.append({k: z[k] for k in z.files} | {"task": Path(p).name.split("--")[0]})
        self.rows = {k: np.concatenate([q[k] for q in parts]) for k in ROW_KEYS}
        self.rows["task"] = np.concatenate([np.full(len(q["seed"]), q["task"]) for q in parts])
        self.points = np.concatenate([q["points"] for q in parts])
        self.rgb = np.concatenate([q["rgb"] for q in parts])
        self.counts = np.concatenate([q["counts"] for q in parts])
        base = np.cumsum([0] + [len(q["points"]) for q in parts])
        self.offset = np.concatenate([q["offset"][:-1] + b for q, b in zip(parts, base)] + [[base[-1]]])
        self.descriptions = sorted({d for p in paths for e in json.loads(Path(p).with_suffix(".json").read_text())
                                    ["episodes"] for d in (e.get("descriptions") or [e["instruction"]])})

    def __len__(self) -> int:
        return len(self.rows["seed"])

    def cloud(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points (n, 3) float32 m, rgb (n, 3) uint8, counts (n,) float64) of row ``i``."""
        a, b = self.offset[i], self.offset[i + 1]
        return self.points[a:b].astype(np.float32), self.rgb[a:b], self.counts[a:b].astype(np.float64)

    def tasks(self) -> list[str]:
        return sorted(set(self.rows["task"].tolist()))


def voxel_grid(points: np.ndarray, rgb: np.ndarray, counts: np.ndarray, voxels: int = VOXELS) -> VoxelGrid:
    """The ``voxels``³ grid of a weighted cloud (each point stands for ``counts`` points)."""
    return voxelise(PointCloud(points, rgb), voxels, weights=counts)


def draw_transform(rng: np.random.Generator, position: np.ndarray, max_shift: float = MAX_SHIFT,
                   max_yaw: float = MAX_YAW, tries: int = 10) -> tuple[float, np.ndarray]:
    """(yaw in degrees, shift (3,) in metres) keeping the keyframe position inside the workspace
    (one fine voxel to spare); after ``tries`` failed draws, no transform (0, 0).

    x and y shift within ±``max_shift``, z within [0, ``max_shift``]: PerAct's workspace
    reaches 15 cm below its table, so its ±12.5 cm keep the table in view, while the kit's cube
    starts at the table (z = 0), where a downward shift would drop the table and every object
    lower than the shift (about a quarter of the samples lost most of their cloud)."""
    margin = (BOUNDS[:, 1] - BOUNDS[:, 0]) / FINE_VOXELS
    low = np.array([-max_shift, -max_shift, 0.0])
    for _ in range(tries):
        yaw = float(rng.uniform(-max_yaw, max_yaw))
        shift = rng.uniform(low, max_shift)
        moved = transform_points(position[None], yaw, shift)[0]
        if np.all(moved >= BOUNDS[:, 0] + margin) and np.all(moved <= BOUNDS[:, 1] - margin):
            return yaw, shift
    return 0.0, np.zeros(3)


def transform_points(points: np.ndarray, yaw_deg: float, shift: np.ndarray) -> np.ndarray:
    """p ↦ R_z(yaw)(p − c) + c + shift, c on the workspace's vertical centre line."""
    a = math.radians(yaw_deg)
    rz = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return ((np.asarray(points, dtype=np.float64) - CENTRE) @ rz.T + CENTRE + shift).astype(np.float32)


def transform_rotation(bins: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Euler bins of R_z(yaw)·R(bins): the gripper's orientation after the scene's yaw."""
    r = Rotation.from_euler("z", yaw_deg, degrees=True) * Rotation.from_euler("xyz", bins_to_euler(bins), degrees=True)
    return euler_to_bins(r.as_euler("xyz", degrees=True)).astype(np.int16)


def augment(points: np.ndarray, rgb: np.ndarray, counts: np.ndarray, position: np.ndarray,
            rotation: np.ndarray, rng: np.random.Generator, max_shift: float = MAX_SHIFT,
            max_yaw: float = MAX_YAW) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """PerAct's augmentation of one row: the cloud and the keyframe moved by one random yaw and
    shift; points leaving the workspace are dropped. Returns (points, rgb, counts, position, rotation)."""
    yaw, shift = draw_transform(rng, np.asarray(position, dtype=np.float64), max_shift, max_yaw)
    if yaw == 0.0 and not shift.any():
        return points, rgb, counts, np.asarray(position, dtype=np.float32), np.asarray(rotation, dtype=np.int16)
    moved = transform_points(points, yaw, shift)
    keep = in_workspace(moved)
    return (moved[keep], rgb[keep], counts[keep], transform_points(np.asarray(position)[None], yaw, shift)[0],
            transform_rotation(np.asarray(rotation), yaw))


def _augmented_row(data: Keyframes, i: int, rng: np.random.Generator | None, max_shift: float,
                   max_yaw: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Row ``i``'s (points, rgb, counts, position, rotation bins), augmented when ``rng`` is given."""
    pts, rgb, cnt = data.cloud(i)
    pos, bins = data.rows["position"][i], data.rows["rotation"][i]
    if rng is not None:
        pts, rgb, cnt, pos, bins = augment(pts, rgb, cnt, pos, bins, rng, max_shift, max_yaw)
    return pts, rgb, cnt, pos, bins


def _small_heads(data: Keyframes, idx: list[int]) -> dict[str, Any]:
    """The proprioception, instructions and the gripper and collision targets of rows ``idx``."""
    from ..heads.peract import proprio_of

    r = data.rows
    return {"proprio": np.stack([proprio_of(r["state_open"][i], r["step"][i]) for i in idx]),
            "instruction": [str(r["instruction"][i]) for i in idx],
            "gripper": r["gripper_open"][idx].astype(np.int64), "collision": r["collision"][idx].astype(np.int64)}


def make_batch(data: Keyframes, idx: Sequence[int], rng: np.random.Generator | None,
               voxels: int = VOXELS, max_shift: float = MAX_SHIFT, max_yaw: float = MAX_YAW) -> dict[str, Any]:
    """Rows ``idx`` as the voxel head's inputs and targets, augmented when ``rng`` is given:
    ``voxels`` (B, 10, V, V, V) float32, ``proprio`` (B, 26), ``instruction`` (B,) and the flat
    targets ``translation`` (B,), ``rotation`` (B, 3), ``gripper`` (B,), ``collision`` (B,)."""
    idx = [int(i) for i in idx]
    x = np.empty((len(idx), 10, voxels, voxels, voxels), dtype=np.float32)
    trans, rot = np.empty(len(idx), dtype=np.int64), np.empty((len(idx), 3), dtype=np.int64)
    for b, i in enumerate(idx):
        pts, rgb, cnt, pos, bins = _augmented_row(data, i, rng, max_shift, max_yaw)
        voxel_grid(pts, rgb, cnt, voxels).features(out=x[b])
        ijk = np.clip(world_to_voxel(pos, voxels), 0, voxels - 1)
        trans[b] = np.ravel_multi_index(tuple(int(v) for v in ijk), (voxels,) * 3)
        rot[b] = bins
    return {"voxels": x, "translation": trans, "rotation": rot} | _small_heads(data, idx)


def make_view_batch(data: Keyframes, idx: Sequence[int], rng: np.random.Generator | None,
                    size: int = VIEW_SIZE, max_shift: float = MAX_SHIFT, max_yaw: float = MAX_YAW) -> dict[str, Any]:
    """Rows ``idx`` as the multi-view head's inputs and targets, augmented when ``rng`` is given
    (the same augmentation as :func:`make_batch`, applied before rendering): ``views``
    (B, 5, 7, S, S) float32, ``pixels`` (B, 5, 2) the keyframe position's continuous pixel in
    each view, ``rotation`` (B, 3), and the proprioception, instructions, gripper and collision."""
    idx = [int(i) for i in idx]
    x = np.empty((len(idx), 5, 7, size, size), dtype=np.float32)
    pixels, rot = np.empty((len(idx), 5, 2)), np.empty((len(idx), 3), dtype=np.int64)
    for b, i in enumerate(idx):
        pts, rgb, _, pos, bins = _augmented_row(data, i, rng, max_shift, max_yaw)
        x[b] = views_of_cloud(pts, rgb, size)
        pixels[b] = view_pixels(pos, size)
        rot[b] = bins
    return {"views": x, "pixels": pixels.astype(np.float32), "rotation": rot} | _small_heads(data, idx)
