"""The RLBench-style observation geometry: cameras, fused cloud, voxels, virtual views, bins.

Each projection is checked against its inverse (within one voxel or one pixel) and against a
rendered scene whose geometry is known (a table at z = 0, a block of known size and colour)."""

from __future__ import annotations

import numpy as np
import pytest

import uanb.sim.rlbench as rlb
from uanb.sim.objects import block
from uanb.sim.rlbench import geometry, views
from uanb.sim.rlbench.cameras import fuse, make_cameras
from uanb.sim.rlbench.voxels import voxelise
from uanb.sim.world import World

RED_BLOCK = (0.55, 0.1, 0.08)  # x, y, side


def _reddish(rgb) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.int64)
    return (rgb[..., 0] > rgb[..., 1] + 60) & (rgb[..., 0] > rgb[..., 2] + 60)


@pytest.fixture(scope="module")
def scene():
    """One red 8 cm block on the table, seen by the four cameras."""
    with World() as w:
        w.reset()
        x, y, side = RED_BLOCK
        w.add(block("red", side), (x, y), 0.0)
        cams = make_cameras()
        images = {n: c.render(w.client) for n, c in cams.items()}
        yield cams, images, fuse(cams, images)


def test_geometry_is_written_once_and_every_head_grid_reads_it():
    env_cls = rlb.RLBenchEnv
    assert env_cls.translation_grid is geometry.TRANSLATION_GRID
    assert geometry.TRANSLATION_GRID.shape == (geometry.VOXELS,) * 3
    assert geometry.TRANSLATION_GRID.spacing == (geometry.VOXEL_SIZE,) * 3
    assert geometry.VOXELS * geometry.VOXEL_SIZE == pytest.approx(1.0)
    assert np.allclose(np.diff(geometry.BOUNDS, axis=1), 1.0)  # a 1 m cube
    assert geometry.ROTATION_GRID.shape == (72,) and geometry.ROTATION_GRID.spacing == (5.0,)
    assert geometry.ROTATION_GRID.periodic == (True,)
    assert geometry.GRIPPER_GRID.shape == (2,) and geometry.COLLISION_GRID.shape == (2,)
    assert geometry.VIEW_GRID.shape == (geometry.VIEW_SIZE,) * 2 and geometry.N_VIEWS == 5


def test_euler_bins_round_trip_and_wrap():
    bins = np.arange(72)
    assert np.array_equal(geometry.euler_to_bins(geometry.bins_to_euler(bins)), bins)
    assert geometry.euler_to_bins(180.0) == 0 and geometry.euler_to_bins(-180.0) == 0
    assert geometry.euler_to_bins(2.4) == 36 and geometry.euler_to_bins(2.6) == 37
    assert geometry.bins_to_euler(36) == 0.0


def test_voxel_index_and_centre_invert_each_other_within_one_voxel():
    rng = np.random.default_rng(0)
    pts = rng.uniform(geometry.BOUNDS[:, 0], geometry.BOUNDS[:, 1], size=(5000, 3))
    idx = geometry.world_to_voxel(pts)
    assert idx.min() >= 0 and idx.max() < geometry.VOXELS
    centres = geometry.voxel_to_world(idx)
    assert np.abs(centres - pts).max() <= geometry.VOXEL_SIZE / 2 + 1e-12
    assert np.array_equal(geometry.world_to_voxel(centres), idx)


def test_virtual_view_projection_and_its_inverse_agree_within_one_pixel():
    rng = np.random.default_rng(1)
    lo, hi = geometry.BOUNDS[:, 0] + 1e-6, geometry.BOUNDS[:, 1] - 1e-6
    pts = rng.uniform(lo, hi, size=(4000, 3))
    pix, depth = views.project(pts)
    assert pix.shape == (5, 4000, 2) and depth.shape == (5, 4000)
    assert pix.min() >= 0 and pix.max() < geometry.VIEW_SIZE and depth.min() >= 0 and depth.max() <= 1.0
    for v in range(5):  # exact back from the fractional pixel, within a pixel from its centre
        assert np.allclose(views.pixel_to_world(v, pix[v, :, 0], pix[v, :, 1], depth[v]), pts, atol=1e-9)
        cell = np.floor(pix[v]) + 0.5
        back = views.pixel_to_world(v, cell[:, 0], cell[:, 1], depth[v])
        assert np.abs(back - pts).max() <= geometry.VIEW_PIXEL / 2 + 1e-9
    # RVT's way back: the point from its five pixels alone, within a pixel
    rec = views.pixels_to_world(np.floor(pix) + 0.5)
    assert np.abs(rec - pts).max() <= geometry.VIEW_PIXEL / 2 + 1e-9
    with pytest.raises(ValueError, match="do not fix"):
        views.pixels_to_world(pix[:1], views=[1])  # the front view alone cannot fix x


def test_view_frames_are_right_handed_and_look_the_way_they_are_named():
    for name, (r, d, f) in views.VIEW_FRAMES.items():
        assert np.allclose(np.cross(r, d), f), name
    assert np.allclose(views.VIEW_FRAMES["top"][2], (0, 0, -1))
    assert np.allclose(views.VIEW_FRAMES["front"][2], (-1, 0, 0))  # from +x, like RLBench's front camera


def test_back_projected_cameras_put_the_table_at_zero_and_the_block_top_at_its_height(scene):
    cams, images, _ = scene
    x, y, side = RED_BLOCK
    for name, cam in cams.items():
        pts = cam.point_cloud(images[name][1])
        table = pts[(np.abs(pts[:, 2]) < 0.01) & (np.hypot(pts[:, 0] - x, pts[:, 1] - y) > 0.1)
                    & geometry.in_workspace(pts)]
        assert len(table) > 1000 and np.abs(table[:, 2]).max() < 2e-3, name
        top = pts[(np.abs(pts[:, 0] - x) < side / 2 - 0.01) & (np.abs(pts[:, 1] - y) < side / 2 - 0.01)
                  & (pts[:, 2] > side / 2)]
        assert len(top) > 20 and np.abs(top[:, 2] - side).max() < 2e-3, name
        # project(point_cloud(depth)) returns each pixel's own sample point
        pix, z = cam.project(pts[:50])
        rows, cols = np.divmod(np.arange(50), cam.settings.size)
        assert np.allclose(pix[:, 0], rows, atol=1e-3) and np.allclose(pix[:, 1], cols, atol=1e-3)


def test_fused_cloud_is_inside_the_cube_and_coloured(scene):
    _, _, cloud = scene
    assert cloud.points.dtype == np.float32 and cloud.colors.dtype == np.uint8
    assert len(cloud) > 20_000 and np.all(geometry.in_workspace(cloud.points))
    red = _reddish(cloud.colors)
    x, y, side = RED_BLOCK
    near = np.all(np.abs(cloud.points[red] - (x, y, side / 2)) <= side / 2 + 0.004, axis=1)
    assert red.sum() > 300 and near.mean() > 0.99


def test_voxel_grid_marks_the_block_occupied_in_its_colour_and_the_air_above_empty(scene):
    _, _, cloud = scene
    grid = voxelise(cloud)
    occ = grid.occupancy_grid()
    x, y, side = RED_BLOCK
    top = tuple(geometry.world_to_voxel((x, y, side - 0.005)))
    assert occ[top] and _reddish(grid.rgb_grid()[top])
    above = tuple(geometry.world_to_voxel((x, y, side + 0.05)))
    assert not occ[above]
    assert np.all(np.abs(grid.points - grid.centres()) <= grid.size / 2 + 1e-6)
    assert grid.counts.sum() == len(cloud)
    feats = grid.features()
    assert feats.shape == (10, 50, 50, 50) and feats.dtype == np.float32
    assert feats[6].sum() == len(grid) and 0.0 <= feats.min() and feats.max() <= 1.0
    fine = voxelise(cloud, 100)  # any grid size on request
    assert fine.voxels == 100 and len(fine) > len(grid)


def test_virtual_views_see_the_block_where_the_projection_says(scene):
    _, _, cloud = scene
    vv = views.render_views(cloud)
    assert vv.rgb.shape == (5, geometry.VIEW_SIZE, geometry.VIEW_SIZE, 3) and vv.rgb.dtype == np.uint8
    assert vv.depth.dtype == np.float32 and vv.points.shape == vv.rgb.shape
    x, y, side = RED_BLOCK
    pix, depth = views.project((x, y, side))  # the centre of the block's top face
    row, col = np.floor(pix[0]).astype(int)
    assert vv.filled[0, row, col] and _reddish(vv.rgb[0, row, col])
    assert vv.depth[0, row, col] == pytest.approx(depth[0], abs=0.003)
    assert np.allclose(vv.points[0, row, col], (x, y, side), atol=geometry.VIEW_PIXEL * 1.5)
    # every filled pixel's point projects back into (or next to) that pixel
    v, r, c = np.nonzero(vv.filled)
    back, _ = views.project(vv.points[v, r, c])
    own = back[v, np.arange(len(v))]
    assert np.abs(np.floor(own) - np.stack([r, c], 1)).max() <= views.FILL
    assert vv.features().shape == (5, 7, geometry.VIEW_SIZE, geometry.VIEW_SIZE)


def test_observation_has_the_four_cameras_cloud_voxels_views_and_gripper_state():
    with rlb.make("stack_blocks") as env:
        obs, info = env.reset(seed=rlb.seeds("validation", 1)[0])
    for cam in geometry.CAMERA_NAMES:
        assert obs[f"{cam}_rgb"].shape == (128, 128, 3) and obs[f"{cam}_rgb"].dtype == np.uint8
        assert obs[f"{cam}_depth"].shape == (128, 128) and obs[f"{cam}_depth"].dtype == np.float32
    assert obs["point_cloud"].shape[1] == 3 and len(obs["point_colors"]) == len(obs["point_cloud"])
    assert len(obs["voxels"]) > 0 and obs["views"].filled.any()
    assert obs["gripper_pose"].shape == (7,) and obs["gripper_open"] is True
    assert obs["instruction"] == info["instruction"] and info["instruction"] in info["descriptions"]


def test_an_empty_cloud_renders_empty_views() -> None:
    from uanb.sim.rlbench.cameras import PointCloud

    vv = views.render_views(PointCloud(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8)), size=16)
    assert vv.rgb.shape == (5, 16, 16, 3) and not vv.filled.any() and not vv.depth.any()
