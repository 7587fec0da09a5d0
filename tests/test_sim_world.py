"""The simulator's geometry, heightmap and suction physics (uanb.sim.camera, world, suction)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uanb.sim import camera, objects
from uanb.sim.camera import IMAGE_SHAPE, PICK_GRID, PIXEL_SIZE, PLACE_GRID, pixel_to_world, world_to_pixel
from uanb.sim.expert import place_action
from uanb.sim.suction import PickPlace, SuctionTool, pick_place
from uanb.sim.tasks.base import pose_matches
from uanb.sim.world import World


@pytest.fixture
def world():
    w = World()
    w.reset()
    yield w
    w.close()


def test_image_is_ravens_320_rows_along_y_by_160_columns_along_x():
    assert IMAGE_SHAPE == (320, 160)
    assert PIXEL_SIZE == pytest.approx(0.003125)
    assert PICK_GRID.shape == (320, 160) and PLACE_GRID.shape == (36, 320, 160)
    assert PLACE_GRID.periodic == (True, False, False) and PLACE_GRID.spacing[0] == 10.0
    assert pixel_to_world(0, 0) == pytest.approx((0.25 + PIXEL_SIZE / 2, -0.5 + PIXEL_SIZE / 2))
    assert pixel_to_world(319, 159) == pytest.approx((0.75 - PIXEL_SIZE / 2, 0.5 - PIXEL_SIZE / 2))


def test_pixel_and_world_maps_are_exact_inverses_on_pixel_centres():
    rows, cols = np.meshgrid(np.arange(0, 320, 7), np.arange(0, 160, 5), indexing="ij")
    x, y = pixel_to_world(rows, cols)
    r2, c2 = world_to_pixel(x, y)
    assert np.array_equal(r2, rows) and np.array_equal(c2, cols)
    # affine: equal steps in pixels are equal steps in metres
    assert np.allclose(np.diff(x, axis=1), 5 * PIXEL_SIZE) and np.allclose(np.diff(y, axis=0), 7 * PIXEL_SIZE)


def test_yaw_bins_round_trip_and_wrap():
    for k in range(36):
        assert camera.yaw_to_bin(camera.bin_to_yaw(k)) == k
    assert camera.yaw_to_bin(2 * math.pi + 0.01) == 0


def test_heightmap_shows_a_block_at_its_height_colour_and_place(world):
    world.add(objects.block("red"), (0.40, -0.20), 0.0)
    world.settle()
    color, height = world.render()
    assert color.shape == (320, 160, 3) and color.dtype == np.uint8
    assert height.shape == (320, 160) and height.dtype == np.float32
    r, c = world_to_pixel(0.40, -0.20)
    assert height[r, c] == pytest.approx(0.04, abs=1e-3)
    assert color[r, c, 0] > 150 and color[r, c, 1] < 120  # red
    mask = height > 0.02
    rows, cols = np.nonzero(mask)
    x, y = pixel_to_world(rows, cols)
    assert x.mean() == pytest.approx(0.40, abs=PIXEL_SIZE) and y.mean() == pytest.approx(-0.20, abs=PIXEL_SIZE)
    assert mask.sum() == pytest.approx((0.04 / PIXEL_SIZE) ** 2, rel=0.15)  # 4 cm = 12.8 px wide
    assert np.all(height[~np.isin(np.arange(320), rows)[:, None].repeat(160, 1)] < 1e-3)  # table elsewhere


def test_a_one_centimetre_distractor_is_visible_at_ravens_resolution(world):
    world.add(objects.distractor_cube("blue", 0.001), (0.6, 0.3), 0.3)
    world.settle()
    _, height = world.render()
    r, c = world_to_pixel(0.6, 0.3)
    assert height[r, c] == pytest.approx(0.01, abs=1e-3)
    assert (height > 0.005).sum() >= 4  # at least 2 × 2 pixels stand out from the table


def test_world_owns_its_client_and_two_worlds_do_not_share_bodies():
    a, b = World(), World()
    try:
        a.reset()
        b.reset()
        a.add(objects.block("red"), (0.4, 0.0))
        assert a.client._client != b.client._client
        assert a.client.getNumBodies() == b.client.getNumBodies() + 1
    finally:
        a.close()
        b.close()


def _pick_block(world, offset_xy, compensated=True):
    tool = SuctionTool(world)
    block = world.add(objects.block("red"), (0.45, -0.1), 0.0)
    world.settle()
    pick = (0.45 + offset_xy[0], -0.1 + offset_xy[1])
    action = place_action(world, block, pick, (0.55, 0.2, 0.3))
    if not compensated:
        action = PickPlace(action.pick, (0.55, 0.2, 0.3))
    result = pick_place(world, tool, action)
    return block, result


def test_a_pick_at_the_centre_grasps_and_places_the_block_on_target(world):
    block, result = _pick_block(world, (0.0, 0.0))
    assert result.grasped is block
    assert pose_matches(world, block, (0.55, 0.2, 0.3))
    assert 200 < result.steps < 1500  # one pick-place is a few hundred 240 Hz steps


def test_a_pick_a_few_mm_outside_the_top_face_does_not_grasp(world):
    block, result = _pick_block(world, (0.02 + 0.004, 0.0))  # 4 mm beyond the 2 cm half side
    assert result.grasped is None
    assert [b.role for b in result.touched] == ["table"]
    x, y, _ = world.xy_yaw(block)
    assert math.hypot(x - 0.45, y + 0.1) < 1e-3  # the block did not move


def test_an_edge_pick_places_correctly_only_when_the_place_compensates_the_offset(world):
    block, result = _pick_block(world, (0.018, 0.0))
    assert result.grasped is block and pose_matches(world, block, (0.55, 0.2, 0.3))
    world.reset()
    block, result = _pick_block(world, (0.018, 0.0), compensated=False)
    assert result.grasped is block and not pose_matches(world, block, (0.55, 0.2, 0.3))


def test_settling_is_bounded_by_simulated_time(world):
    world.add(objects.block("red"), (0.4, 0.0), z=0.2)  # dropped from 20 cm
    steps = world.settle(min_time=0.01, max_time=0.05)  # still falling at 0.05 s: stops at the bound
    assert steps == round(0.05 / world.physics.time_step)
