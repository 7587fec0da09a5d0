"""Four RGB-D cameras (front, left shoulder, right shoulder, overhead) and the fused point cloud.

RLBench records 128 × 128 RGB-D images from a front camera facing the robot, two cameras over
the robot's shoulders and a wrist camera; PerAct and RVT fuse the front, shoulder and wrist
clouds. The kit has no arm, so its fourth camera looks straight down from above the table
(RLBench's "overhead" camera) instead of riding on the wrist: a static camera keeps every
view of a seed identical whatever the gripper did.

Each camera is a pinhole rendered by pybullet's TinyRenderer (no shadows, no segmentation).
Its depth buffer d ∈ [0, 1] is turned into metric depth along the optical axis,

    z = f·n / (f − (f − n)·d)      (n, f: near and far planes),

and every pixel (r, c) is back-projected through the intrinsics to the camera frame
(x, y, −z) with x = z·tan(fov/2)·(2c/W − 1), y = z·tan(fov/2)·(1 − 2(r + 1)/H), then to the
world by the inverse view matrix. (TinyRenderer samples each pixel at its lower-left corner,
not its centre: with the centre, a table seen at 40° from the shoulders comes out 3 mm high;
with the corner, 0.04 mm; checked in ``tests/test_rlbench_observations.py``.) The rays are
precomputed per camera, so a whole image is one (H·W, 3) multiply-add. :func:`fuse` stacks the
four clouds and keeps the points inside the workspace cube of :mod:`uanb.sim.rlbench.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from .geometry import BOUNDS, CAMERA_NAMES, CAMERA_SIZE


@dataclass(frozen=True)
class CameraSettings:
    """A pinhole camera: where it is, where it looks, its vertical field of view and planes."""

    name: str
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 50.0
    near: float = 0.05
    far: float = 3.0
    size: int = CAMERA_SIZE
    light_direction: tuple[float, float, float] = (0.4, 0.2, 1.0)
    light_ambient: float = 0.6
    light_diffuse: float = 0.4
    light_specular: float = 0.0


CAMERAS: dict[str, CameraSettings] = {c.name: c for c in (
    CameraSettings("front", eye=(1.35, 0.0, 0.62), target=(0.45, 0.0, 0.05), fov_deg=48.0),
    CameraSettings("left_shoulder", eye=(0.02, 0.55, 0.68), target=(0.55, -0.05, 0.02)),
    CameraSettings("right_shoulder", eye=(0.02, -0.55, 0.68), target=(0.55, 0.05, 0.02)),
    CameraSettings("overhead", eye=(0.5, 0.0, 1.15), target=(0.5, 0.0, 0.0), up=(1.0, 0.0, 0.0),
                   fov_deg=46.0),
)}
assert tuple(CAMERAS) == CAMERA_NAMES


class Camera:
    """One camera: render (rgb uint8 (H, W, 3), depth float32 (H, W) m) and back-project."""

    def __init__(self, settings: CameraSettings) -> None:
        self.settings = s = settings
        self.name = s.name
        self.view = s_view = p.computeViewMatrix(list(s.eye), list(s.target), list(s.up))
        self.projection = p.computeProjectionMatrixFOV(s.fov_deg, 1.0, s.near, s.far)
        view = np.asarray(s_view, dtype=np.float64).reshape(4, 4).T  # world → camera
        self.world_from_camera = np.linalg.inv(view)
        h = w = s.size
        t = math.tan(math.radians(s.fov_deg) / 2)
        cols, rows = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        x = t * (2 * cols / w - 1)  # aspect 1; TinyRenderer's sample point is the pixel's
        y = t * (1 - 2 * (rows + 1) / h)  # lower-left corner
        rays = np.stack([x, y, -np.ones_like(x)], -1).reshape(-1, 3)  # camera frame, per unit z
        rot = self.world_from_camera[:3, :3]
        self._rays_world = (rays @ rot.T).astype(np.float32)  # (H·W, 3), per metre of depth
        self.position = self.world_from_camera[:3, 3].astype(np.float32)

    def depth_to_metres(self, buffer: np.ndarray) -> np.ndarray:
        """Metric depth along the optical axis of pybullet's [0, 1] depth buffer values."""
        n, f = self.settings.near, self.settings.far
        d = np.asarray(buffer, dtype=np.float64)
        return f * n / (f - (f - n) * d)

    def render(self, client) -> tuple[np.ndarray, np.ndarray]:
        """(rgb, depth in metres) of the scene in ``client`` (a world's own BulletClient)."""
        s = self.settings
        _, _, rgba, depth, _ = client.getCameraImage(
            s.size, s.size, self.view, self.projection, renderer=p.ER_TINY_RENDERER, shadow=0,
            flags=p.ER_NO_SEGMENTATION_MASK, lightDirection=list(s.light_direction),
            lightAmbientCoeff=s.light_ambient, lightDiffuseCoeff=s.light_diffuse,
            lightSpecularCoeff=s.light_specular)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(s.size, s.size, 4)
        depth = self.depth_to_metres(np.asarray(depth, dtype=np.float32).reshape(s.size, s.size))
        return np.ascontiguousarray(rgba[..., :3]), depth.astype(np.float32)

    def point_cloud(self, depth: np.ndarray) -> np.ndarray:
        """(H·W, 3) world points of a metric depth image (row-major, like the image)."""
        z = np.asarray(depth, dtype=np.float32).reshape(-1, 1)
        return self.position + self._rays_world * z

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) fractional pixel coordinates and depth of world points (…, 3)."""
        pts = np.asarray(points, dtype=np.float64)
        cam = (pts - self.world_from_camera[:3, 3]) @ self.world_from_camera[:3, :3]  # camera frame
        z = -cam[..., 2]
        t = math.tan(math.radians(self.settings.fov_deg) / 2)
        size = self.settings.size
        col = (cam[..., 0] / (z * t) + 1) * size / 2
        row = (1 - cam[..., 1] / (z * t)) * size / 2 - 1
        return np.stack([row, col], -1), z


def make_cameras() -> dict[str, Camera]:
    return {name: Camera(s) for name, s in CAMERAS.items()}


@dataclass
class PointCloud:
    """World-frame points (N, 3) float32 and their colours (N, 3) uint8, inside the cube."""

    points: np.ndarray
    colors: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


def fuse(cameras: dict[str, Camera], images: dict[str, tuple[np.ndarray, np.ndarray]],
         bounds: np.ndarray = BOUNDS) -> PointCloud:
    """Stack every camera's back-projected cloud and keep the points inside ``bounds``."""
    pts = np.concatenate([cameras[n].point_cloud(images[n][1]) for n in images])
    rgb = np.concatenate([images[n][0].reshape(-1, 3) for n in images])
    lo, hi = bounds[:, 0].astype(np.float32), bounds[:, 1].astype(np.float32)
    keep = (pts[:, 0] >= lo[0]) & (pts[:, 0] < hi[0]) & (pts[:, 1] >= lo[1]) & (pts[:, 1] < hi[1]) \
        & (pts[:, 2] >= lo[2]) & (pts[:, 2] < hi[2])
    return PointCloud(pts[keep], rgb[keep])
