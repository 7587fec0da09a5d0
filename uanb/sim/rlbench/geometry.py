"""The RLBench-style observation and action geometry, defined once: bounds, voxels, views, bins.

Every other module (cameras, voxels, virtual views, keyframes, heads) reads its numbers here.

* **Workspace**: a 1 m cube over the table, x ∈ [0, 1] m (the robot's base would sit at
  x = 0, facing +x), y ∈ [−0.5, 0.5] m, z ∈ [−0.005, 0.995] m. PerAct's scene bounds are a
  1 m cube too ([−0.3, 0.7] × [−0.5, 0.5] × [0.6, 1.6] with the table at z ≈ 0.75); the kit's
  table top is z = 0, and the cube starts 5 mm below it so that the table surface lies inside
  the lowest voxel layer (of 1, 2 or 4 cm) instead of on a voxel boundary.
* **Voxels** (PerAct's translation head and input): :data:`VOXELS`³ cells of
  :data:`VOXEL_SIZE`. PerAct uses 100³ at 1 cm; the kit uses **50³ at 2 cm**, chosen by
  measurement (2 cores under load ≈ 2; the scripts are ``python -m uanb.bench.sim_rlbench
  --grids`` and ``tests/test_rlbench_experts.py``):

  - *what a perfect head loses*: every expert keyframe snapped to its voxel's centre (what a
    head that always picks the expert's voxel would execute) still succeeds on 20 consecutive
    validation seeds of every task at 50³ (close_jar and turn_tap 19/20, the others 20/20)
    as at 100³ (all 20/20): the experts grasp in the middle of each object's feasible height
    band, so ±1 cm is tolerated;
  - *observation cost*: voxelising a ~50 k-point cloud takes ≈ 2 ms at 50³ and ≈ 4 ms at 100³
    (sparse: the occupied voxels only); the dense ten-channel float32 input a network reads is
    5 MB / ≈ 1 ms at 50³ and 40 MB / ≈ 35 ms at 100³;
  - *head cost on CPU*: a small 3-D encoder–decoder (two stride-2 convolutions down, two
    transposed up; torch, 2 threads) takes 180 ms forward and 0.8 s per training step
    (batch 4) at 50³, 280 ms and 4.1 s at 100³.

  So 2 cm costs none of the tasks and makes training five times cheaper. Distances stay in
  metres (:data:`TRANSLATION_GRID` spacing 0.02 m), so the paper's τ = 5 cm is 2.5 voxels here.
* **Rotation**: three Euler angles (scipy's extrinsic ``"xyz"``), each in :data:`ROTATION_BINS`
  = 72 bins of 5°, bin k ↔ k·5° − 180° (PerAct's ``discrete_euler_to_quaternion``).
* **Virtual views** (RVT): five orthographic views of the cube (top, front, back, left,
  right) of :data:`VIEW_SIZE`² pixels; RVT uses 220². The kit uses **128² (7.8 mm pixels)**.
  Measured on a scene of six blocks (~50 k points in the cube): at 220² a quarter of the top
  view's table pixels get no point (the four 128² cameras sample the table every 5–8 mm) and
  need a 3 × 3 hole fill, 16 ms for the five views; at 128² none are empty, 6 ms. A 220² view
  carries no detail the cameras did not see, and an RVT-style network costs three times more
  per view. Pixels stay in metres (:data:`VIEW_GRID` spacing), so a blur of RVT's 3 pixels
  (1.4 cm) is about 2 pixels here.
* **Episodes**: at most :data:`EPISODE_LENGTH` = 25 keyframes (PerAct / RVT evaluation).
"""

from __future__ import annotations

import numpy as np

from uanb.geometry import Grid

BOUNDS = np.array([[0.0, 1.0], [-0.5, 0.5], [-0.005, 0.995]], dtype=np.float64)
"""(3, 2) min/max of the workspace cube per axis (m)."""
SIDE = float(BOUNDS[0, 1] - BOUNDS[0, 0])  # 1 m, the same on every axis
TABLE_Z = 0.0

VOXELS = 50
FINE_VOXELS = 100  # 1 cm: the clouds the keyframe sets store, and what the multi-view head renders from
VOXEL_SIZE = SIDE / VOXELS  # 0.02 m

CAMERA_SIZE = 128  # RLBench's 128 × 128 RGB-D cameras
CAMERA_NAMES: tuple[str, ...] = ("front", "left_shoulder", "right_shoulder", "overhead")

VIEW_NAMES: tuple[str, ...] = ("top", "front", "back", "left", "right")
VIEW_SIZE = 128
VIEW_PIXEL = SIDE / VIEW_SIZE  # 0.0078125 m

ROTATION_BINS = 72
ROTATION_RESOLUTION = 360.0 / ROTATION_BINS  # 5 degrees
EULER_AXES = 3

EPISODE_LENGTH = 25

#: PerAct's translation head: one softmax over the voxel grid (x, y, z), spacing in metres.
TRANSLATION_GRID = Grid(shape=(VOXELS,) * 3, spacing=(VOXEL_SIZE,) * 3, units=("m",) * 3,
                        periodic=(False,) * 3)
#: one Euler axis of the rotation head (three of them: x, y, z), periodic, in degrees.
ROTATION_GRID = Grid(shape=(ROTATION_BINS,), spacing=(ROTATION_RESOLUTION,), units=("deg",),
                     periodic=(True,))
#: gripper open (1) / closed (0), and collision avoidance on (1) / off (0).
GRIPPER_GRID = Grid(shape=(2,), units=("state",))
COLLISION_GRID = Grid(shape=(2,), units=("state",))
#: RVT's translation head: one softmax per virtual view over its (row, col) pixels.
VIEW_GRID = Grid(shape=(VIEW_SIZE, VIEW_SIZE), spacing=(VIEW_PIXEL, VIEW_PIXEL), units=("m", "m"),
                 periodic=(False, False))
N_VIEWS = len(VIEW_NAMES)


def in_workspace(points) -> np.ndarray | bool:
    """True where a point (…, 3) lies inside the workspace cube (faces included)."""
    pts = np.asarray(points, dtype=np.float64)
    inside = np.all((pts >= BOUNDS[:, 0]) & (pts <= BOUNDS[:, 1]), axis=-1)
    return bool(inside) if inside.ndim == 0 else inside


def check_workspace(position, name: str = "position") -> np.ndarray:
    """``position`` as a float (3,) array; ValueError if not finite or outside the cube."""
    pos = np.asarray(position, dtype=np.float64).reshape(-1)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise ValueError(f"{name} must be three finite numbers (x, y, z) in metres, got {position!r}")
    if not in_workspace(pos):
        raise ValueError(
            f"{name} ({pos[0]:.4f}, {pos[1]:.4f}, {pos[2]:.4f}) is outside the workspace "
            f"x in [{BOUNDS[0, 0]}, {BOUNDS[0, 1]}], y in [{BOUNDS[1, 0]}, {BOUNDS[1, 1]}], "
            f"z in [{BOUNDS[2, 0]}, {BOUNDS[2, 1]}] m")
    return pos


def world_to_voxel(points, voxels: int = VOXELS) -> np.ndarray:
    """Integer (…, 3) voxel indices (i, j, k) along (x, y, z) of world points (floor; unclipped)."""
    pts = np.asarray(points, dtype=np.float64)
    size = SIDE / voxels
    return np.floor((pts - BOUNDS[:, 0]) / size).astype(np.int64)


def voxel_to_world(index, voxels: int = VOXELS) -> np.ndarray:
    """World (…, 3) centres of voxel indices (fractional indices allowed)."""
    idx = np.asarray(index, dtype=np.float64)
    return BOUNDS[:, 0] + (idx + 0.5) * (SIDE / voxels)


def snap_to_voxel(points, voxels: int = VOXELS) -> np.ndarray:
    """The centre of the voxel containing each point (what a voxel head can output)."""
    idx = np.clip(world_to_voxel(points, voxels), 0, voxels - 1)
    return voxel_to_world(idx, voxels)


def euler_to_bins(euler_deg) -> np.ndarray:
    """(…, 3) Euler angles in degrees → bin indices in [0, 72) (nearest 5°, periodic)."""
    e = np.asarray(euler_deg, dtype=np.float64)
    bins = np.round((e + 180.0) / ROTATION_RESOLUTION).astype(np.int64)
    return np.mod(bins, ROTATION_BINS)


def bins_to_euler(bins) -> np.ndarray:
    """(…, 3) bin indices → Euler angles in degrees, bin k ↔ k·5° − 180°."""
    b = np.asarray(bins, dtype=np.int64)
    return np.mod(b, ROTATION_BINS) * ROTATION_RESOLUTION - 180.0
