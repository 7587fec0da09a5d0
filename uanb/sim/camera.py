"""The workspace, its pixel grid, and the top-down orthographic RGB-D heightmap.

One source of truth for the observation geometry (Ravens / CLIPort conventions):

* workspace x ∈ [0.25, 0.75] m, y ∈ [−0.5, 0.5] m, z ∈ [0, 0.28] m above the table;
* 3.125 mm per pixel, images of **320 rows × 160 columns**: the row index runs along y
  (row 0 at y = −0.5), the column index along x (column 0 at x = 0.25), as in Ravens'
  ``get_heightmap`` (``heightmap[py, px]``);
* pixel (r, c) covers [x₀ + c·s, x₀ + (c+1)·s) × [y₀ + r·s, y₀ + (r+1)·s); its world point is
  the centre, x = x₀ + (c + ½)·s, y = y₀ + (r + ½)·s. (Ravens' ``pix_to_xyz`` uses the corner;
  the centre makes the two maps exact inverses and the affine map symmetric.)

The image is rendered straight down by pybullet's TinyRenderer through an *orthographic*
projection that covers the workspace exactly, so every pixel is a vertical ray: the map
pixel ↔ (x, y) is affine and the depth buffer is a known function of height (no point-cloud
reprojection, no holes, no perspective). Heights are clipped to [0, 0.28] m like Ravens'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from uanb.geometry import Grid


@dataclass(frozen=True)
class CameraSettings:
    """Workspace bounds (m), pixel size (m) and render settings of the heightmap."""

    x_bounds: tuple[float, float] = (0.25, 0.75)
    y_bounds: tuple[float, float] = (-0.5, 0.5)
    z_bounds: tuple[float, float] = (0.0, 0.28)
    pixel_size: float = 0.003125
    rotation_bins: int = 36  # CLIPort's place head: 36 yaw bins of 10°
    eye_height: float = 1.0  # the image plane; orthographic, so only the depth range depends on it
    render_above: float = 0.35  # m above z_max still drawn (a carried object, the tool in animations)
    light_direction: tuple[float, float, float] = (0.3, 0.2, 1.0)
    light_ambient: float = 0.6
    light_diffuse: float = 0.4
    light_specular: float = 0.0

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) = (y cells, x cells) = (320, 160)."""
        rows = round((self.y_bounds[1] - self.y_bounds[0]) / self.pixel_size)
        cols = round((self.x_bounds[1] - self.x_bounds[0]) / self.pixel_size)
        return int(rows), int(cols)


CAMERA = CameraSettings()
BOUNDS = np.array([CAMERA.x_bounds, CAMERA.y_bounds, CAMERA.z_bounds], dtype=np.float64)
PIXEL_SIZE = CAMERA.pixel_size
IMAGE_SHAPE = CAMERA.shape  # (320, 160)

#: CLIPort's pick head: one softmax over the 320 × 160 heightmap pixels.
PICK_GRID = Grid(shape=IMAGE_SHAPE, spacing=(PIXEL_SIZE, PIXEL_SIZE), units=("m", "m"),
                 periodic=(False, False))
#: CLIPort's place head: 36 yaw bins (10°) × 320 × 160 pixels.
PLACE_GRID = Grid(shape=(CAMERA.rotation_bins, *IMAGE_SHAPE),
                  spacing=(360.0 / CAMERA.rotation_bins, PIXEL_SIZE, PIXEL_SIZE),
                  units=("deg", "m", "m"), periodic=(True, False, False))


def pixel_to_world(row, col):
    """World (x, y) of pixel centres; accepts scalars or arrays (fractional pixels allowed)."""
    row, col = np.asarray(row, dtype=np.float64), np.asarray(col, dtype=np.float64)
    x = BOUNDS[0, 0] + (col + 0.5) * PIXEL_SIZE
    y = BOUNDS[1, 0] + (row + 0.5) * PIXEL_SIZE
    return (float(x), float(y)) if x.ndim == 0 else (x, y)


def world_to_pixel(x, y):
    """(row, col) of the pixel containing world (x, y) (floor); may lie outside the image."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    col = np.floor((x - BOUNDS[0, 0]) / PIXEL_SIZE).astype(np.int64)
    row = np.floor((y - BOUNDS[1, 0]) / PIXEL_SIZE).astype(np.int64)
    return (int(row), int(col)) if row.ndim == 0 else (row, col)


def clip_pixel(row: int, col: int, shape: tuple[int, int] = IMAGE_SHAPE) -> tuple[int, int]:
    """(row, col) clamped into an image of ``shape`` (the nearest pixel inside it)."""
    return int(np.clip(row, 0, shape[0] - 1)), int(np.clip(col, 0, shape[1] - 1))


def action_cells(action) -> tuple[tuple[int, int], tuple[int, int], int]:
    """The grid cells of a pick-and-place with ``.pick`` and ``.place`` = (x, y, yaw) (m, rad):
    the pick pixel and the place pixel (each clamped into the image) and the yaw bin of
    place.yaw − pick.yaw (how far the held object turns)."""
    pick = clip_pixel(*world_to_pixel(action.pick[0], action.pick[1]))
    place = clip_pixel(*world_to_pixel(action.place[0], action.place[1]))
    return pick, place, yaw_to_bin(action.place[2] - action.pick[2])


def in_workspace(x: float, y: float) -> bool:
    """True when (x, y) lies inside the workspace's x and y bounds (edges included)."""
    return bool(BOUNDS[0, 0] <= x <= BOUNDS[0, 1] and BOUNDS[1, 0] <= y <= BOUNDS[1, 1])


def yaw_to_bin(yaw: float, bins: int = CAMERA.rotation_bins) -> int:
    """Nearest of ``bins`` yaw bins (bin k ↔ k·360°/bins), yaw in radians."""
    return int(np.round(yaw / (2 * np.pi / bins))) % bins


def bin_to_yaw(k: int, bins: int = CAMERA.rotation_bins) -> float:
    """Yaw in radians of bin ``k``, in (−π, π]."""
    yaw = (int(k) % bins) * 2 * np.pi / bins
    return float(yaw - 2 * np.pi if yaw > np.pi else yaw)


def orthographic_matrix(left: float, right: float, bottom: float, top: float, near: float,
                        far: float) -> list[float]:
    """OpenGL orthographic projection as 16 floats, column-major (what pybullet expects)."""
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1], m[2, 2] = 2 / (right - left), 2 / (top - bottom), -2 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    m[3, 3] = 1.0
    return m.T.reshape(-1).tolist()


class HeightmapCamera:
    """Renders (color uint8 (320, 160, 3), height float32 (320, 160) m) straight down."""

    def __init__(self, settings: CameraSettings = CAMERA) -> None:
        self.settings = s = settings
        self.shape = s.shape
        xc, yc = (s.x_bounds[0] + s.x_bounds[1]) / 2, (s.y_bounds[0] + s.y_bounds[1]) / 2
        half_x, half_y = (s.x_bounds[1] - s.x_bounds[0]) / 2, (s.y_bounds[1] - s.y_bounds[0]) / 2
        near = s.eye_height - (s.z_bounds[1] + s.render_above)
        far = s.eye_height - (s.z_bounds[0] - 0.01)
        self._eye_height = s.eye_height
        # eye above the workspace centre, looking down, image "up" = +y (rows are flipped back)
        self.view = p.computeViewMatrix([xc, yc, s.eye_height], [xc, yc, 0.0], [0.0, 1.0, 0.0])
        self.projection = orthographic_matrix(-half_x, half_x, -half_y, half_y, near, far)
        # pybullet turns TinyRenderer's clip z into a [0, 1] depth with a near/far pair it reads
        # off the projection matrix as if it were perspective; invert exactly that map.
        m10, m14 = self.projection[10], self.projection[14]
        self._m10, self._m14 = m10, m14
        self._far_p = m14 / (m10 + 1.0)
        self._near_p = m14 / (m10 - 1.0)

    def depth_to_height(self, depth: np.ndarray) -> np.ndarray:
        """Height above the table (m) of pybullet's depth-buffer values for this projection."""
        d = depth.astype(np.float64)
        f, n = self._far_p, self._near_p
        z_ndc = f * n * (1.0 - 2.0 * d) / (d * (f - n) - f)
        distance = (z_ndc - self._m14) / (-self._m10)
        return self._eye_height - distance

    def render(self, client) -> tuple[np.ndarray, np.ndarray]:
        """(color, height) of the scene in ``client`` (a world's own BulletClient)."""
        s = self.settings
        rows, cols = self.shape
        _, _, rgba, depth, _ = client.getCameraImage(
            cols, rows, self.view, self.projection, renderer=p.ER_TINY_RENDERER, shadow=0,
            flags=p.ER_NO_SEGMENTATION_MASK, lightDirection=list(s.light_direction),
            lightAmbientCoeff=s.light_ambient, lightDiffuseCoeff=s.light_diffuse,
            lightSpecularCoeff=s.light_specular)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(rows, cols, 4)
        depth = np.asarray(depth, dtype=np.float32).reshape(rows, cols)
        color = np.ascontiguousarray(rgba[::-1, :, :3])  # image row 0 is +y: flip to y-ascending
        height = self.depth_to_height(depth[::-1])
        np.clip(height, s.z_bounds[0], s.z_bounds[1], out=height)
        return color, height.astype(np.float32)

    def segmentation(self, client) -> np.ndarray:
        """The pybullet body id seen at every pixel (int32 (320, 160), rows along +y as in
        :meth:`render`; -1 where nothing is). Analysis only: no policy reads it."""
        rows, cols = self.shape
        _, _, _, _, seg = client.getCameraImage(cols, rows, self.view, self.projection,
                                                renderer=p.ER_TINY_RENDERER, shadow=0)
        seg = np.asarray(seg, dtype=np.int64).reshape(rows, cols)[::-1]
        ids = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)  # the low 24 bits hold the body id
        return np.ascontiguousarray(ids.astype(np.int32))
