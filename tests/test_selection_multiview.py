"""RVT's 3-D recovery from per-view heatmaps: the gather is the interpolation it claims to be."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from uanb.geometry import Grid
from uanb.selection import neighbourhood_sum
from uanb.selection.multiview import (
    ViewSampler,
    multiview_gaussian_select,
    multiview_ua_select,
    recover_point,
)


def rvt_value_by_definition(heatmap: np.ndarray, row: float, col: float) -> float:
    """RVT's select_feat_from_hm for one point and view, written with loops."""
    h, w = heatmap.shape
    if row < 0 or col < 0 or row > h - 1 or col > w - 1:
        return 0.0
    corners = [(math.floor(row), math.floor(col)), (math.floor(row), math.ceil(col)),
               (math.ceil(row), math.floor(col)), (math.ceil(row), math.ceil(col))]
    weights = [1.0 / (math.hypot(r - row, c - col) + 1e-10) for r, c in corners]
    total = sum(weights)
    return sum(wt / total * heatmap[r, c] for wt, (r, c) in zip(weights, corners))


def random_heatmaps(rng: np.random.Generator, views: int = 3, shape=(7, 9)) -> np.ndarray:
    h = rng.random((views, *shape))
    return h / h.sum(axis=(1, 2), keepdims=True)


def test_inverse_distance_matches_rvt_loops():
    rng = np.random.default_rng(0)
    heatmaps = random_heatmaps(rng)
    pixels = rng.uniform(-1.0, 10.0, size=(3, 40, 2))
    pixels[:, :5] = np.round(pixels[:, :5])  # on pixel centres and edges: floor == ceil
    sampler = ViewSampler.build(pixels, (7, 9))
    got = sampler.values(heatmaps)
    want = np.array([[rvt_value_by_definition(heatmaps[v], *pixels[v, n]) for n in range(40)]
                     for v in range(3)])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sampler.scores(heatmaps), want.mean(axis=0), rtol=1e-12)


def test_bilinear_matches_scipy_inside_the_view():
    rng = np.random.default_rng(1)
    heatmaps = random_heatmaps(rng, views=2)
    pixels = rng.uniform(0.0, 6.0, size=(2, 50, 2))
    got = ViewSampler.build(pixels, (7, 9), "bilinear").values(heatmaps)
    for v in range(2):
        want = map_coordinates(heatmaps[v], pixels[v].T, order=1)
        np.testing.assert_allclose(got[v], want, rtol=1e-12)


def test_a_pixel_centre_reads_that_pixel_under_every_interpolation():
    rng = np.random.default_rng(2)
    heatmaps = random_heatmaps(rng, views=1)
    rows, cols = np.meshgrid(np.arange(7), np.arange(9), indexing="ij")
    pixels = np.stack([rows, cols], -1)[None].astype(float)
    for interpolation in ("inverse_distance", "bilinear", "nearest"):
        got = ViewSampler.build(pixels, (7, 9), interpolation).values(heatmaps)
        np.testing.assert_allclose(got[0], heatmaps[0], rtol=1e-9)


def test_nearest_rounds_to_the_nearest_centre_and_outside_is_zero():
    heatmaps = np.arange(1, 13, dtype=float).reshape(1, 3, 4)
    pixels = np.array([[[0.4, 0.6], [1.6, 2.4], [-0.6, 1.0], [1.0, 3.2]]])
    got = ViewSampler.build(pixels, (3, 4), "nearest").values(heatmaps)[0]
    np.testing.assert_array_equal(got, [heatmaps[0, 0, 1], heatmaps[0, 2, 2], 0.0, 0.0])


def test_recovery_finds_the_voxel_every_view_points_at():
    """On the kit's five virtual views, one hot pixel per view recovers the voxel behind them."""
    from uanb.sim.rlbench import views
    from uanb.sim.rlbench.geometry import TRANSLATION_GRID, VIEW_SIZE, voxel_to_world

    centres = voxel_to_world(np.stack(np.indices(TRANSLATION_GRID.shape), -1))
    pixels = views.project(centres)[0] - 0.5  # fractional → index space (centres at integers)
    sampler = ViewSampler.build(pixels, (VIEW_SIZE, VIEW_SIZE))
    target = (31, 12, 7)
    heatmaps = np.full((5, VIEW_SIZE, VIEW_SIZE), 1e-6)
    for v, (r, c) in enumerate(np.floor(views.project(voxel_to_world(target))[0]).astype(int)):
        heatmaps[v, r, c] = 1.0
    assert recover_point(heatmaps, sampler) == target
    assert multiview_ua_select(heatmaps, sampler, 0.03, grid=TRANSLATION_GRID) == target


def test_ua_over_scores_is_the_neighbourhood_sum_of_the_scores():
    rng = np.random.default_rng(3)
    heatmaps = random_heatmaps(rng, views=2, shape=(6, 6)) ** 4
    grid = Grid.of((4, 5, 3), spacing=0.02, units="m")
    pixels = rng.uniform(0, 5, size=(2, *grid.shape, 2))
    sampler = ViewSampler.build(pixels, (6, 6))
    sums = neighbourhood_sum(sampler.scores(heatmaps), 0.03, grid=grid)
    want = np.unravel_index(int(np.argmax(sums)), grid.shape)
    assert multiview_ua_select(heatmaps, sampler, 0.03, grid=grid) == tuple(int(i) for i in want)


def test_a_vanishing_blur_is_greedy_recovery():
    rng = np.random.default_rng(4)
    heatmaps = random_heatmaps(rng, views=3, shape=(8, 8)) ** 3
    sampler = ViewSampler.build(rng.uniform(0, 7, size=(3, 30, 2)), (8, 8))
    assert multiview_gaussian_select(heatmaps, sampler, sigma=1e-3) == recover_point(heatmaps, sampler)


def test_the_authors_blur_can_move_the_choice():
    """A sharp lone peak loses to a broad bump once each view is blurred 3 × 3."""
    heatmaps = np.full((1, 9, 9), 1e-4)
    heatmaps[0, 1, 1] = 0.30
    heatmaps[0, 5:8, 5:8] = 0.12
    pixels = np.array([[[1.0, 1.0], [6.0, 6.0]]])
    sampler = ViewSampler.build(pixels, (9, 9))
    assert recover_point(heatmaps, sampler) == (0,)
    assert multiview_gaussian_select(heatmaps, sampler, sigma=3.0, radius=1) == (1,)


@pytest.mark.parametrize("pixels, shape, interpolation, message", [
    (np.zeros((2, 3, 2)), (4, 4), "cubic", "interpolation"),
    (np.zeros((2, 3, 3)), (4, 4), "bilinear", r"\(views, \*points, 2\)"),
    (np.zeros((3, 2)), (4, 4), "bilinear", r"\(views, \*points, 2\)"),
    (np.full((2, 3, 2), np.nan), (4, 4), "bilinear", "NaN"),
    (np.zeros((2, 3, 2)), (4,), "bilinear", "view_shape"),
])
def test_bad_sampler_input_is_refused(pixels, shape, interpolation, message):
    with pytest.raises(ValueError, match=message):
        ViewSampler.build(pixels, shape, interpolation)


def test_heatmaps_must_match_the_sampler():
    sampler = ViewSampler.build(np.zeros((2, 3, 2)), (4, 4))
    with pytest.raises(ValueError, match="this sampler reads"):
        sampler.values(np.ones((3, 4, 4)))
    with pytest.raises(ValueError, match="negative"):
        sampler.values(-np.ones((2, 4, 4)))
    with pytest.raises(ValueError, match="points shape"):
        multiview_ua_select(np.ones((2, 4, 4)), sampler, 1.0, grid=Grid.of((4,)))


def test_no_point_inside_any_view_is_an_error_not_an_answer():
    sampler = ViewSampler.build(np.full((2, 3, 2), -5.0), (4, 4))
    with pytest.raises(ValueError, match="scores 0"):
        multiview_ua_select(np.ones((2, 4, 4)), sampler, 1.0, grid=Grid.of((3,)))


# ---------------------------------------------------------------- decoding an RVT-style head

def _softmax_views(z: np.ndarray, t: float) -> np.ndarray:
    u = z / t
    u = np.exp(u - u.max(axis=(1, 2), keepdims=True))
    return u / u.sum(axis=(1, 2), keepdims=True)


@pytest.fixture
def multiview():
    from uanb.selection import MultiViewGrid

    rng = np.random.default_rng(5)
    candidates = Grid.of((4, 4, 3), spacing=0.02, units="m")
    sampler = ViewSampler.build(rng.uniform(0, 7, size=(3, *candidates.shape, 2)), (8, 8))
    grid = MultiViewGrid(Grid.of((8, 8), spacing=0.01, units="m"), candidates, sampler)
    logits = rng.normal(scale=3.0, size=(3, 8, 8)).astype(np.float32)
    return grid, logits


def test_the_decoder_recovers_and_selects_through_a_multiview_grid(multiview):
    from uanb.evaluate import Decoder, gaussian, greedy, ua

    grid, z = multiview
    t = 2.5
    p = _softmax_views(z.astype(np.float64), t)
    chosen = Decoder(greedy()).choose("translation", z, grid)
    assert chosen.index == chosen.greedy_index == recover_point(_softmax_views(z.astype(np.float64), 1.0),
                                                                grid.sampler)
    fitted = {"translation": t}
    blur = Decoder(gaussian(0.03, radius=1), fitted).choose("translation", z, grid)
    assert blur.index == multiview_gaussian_select(p, grid.sampler, sigma=3.0, radius=1)
    exact = Decoder(ua(0.03), fitted).choose("translation", z, grid)
    assert exact.index == multiview_ua_select(p, grid.sampler, 0.03, grid=grid.candidates)
    assert exact.confidence == pytest.approx(grid.sampler.scores(p)[exact.index], rel=1e-5)
    per_view = [-(pv * np.log(pv)).sum() for pv in p]
    assert exact.entropy == pytest.approx(max(per_view), rel=1e-4)


def test_a_selector_without_a_multiview_form_is_refused(multiview):
    from uanb.evaluate import Decoder, sparse

    grid, z = multiview
    with pytest.raises(ValueError, match="no multi-view form"):
        Decoder(sparse(0.03, calibrated=False)).choose("translation", z, grid)


def test_zero_padding_on_a_periodic_axis_is_its_own_method():
    """Mass split across the wrap of a rotation axis: wrapping keeps it together, zero padding halves it."""
    from uanb.evaluate import Decoder, gaussian
    from uanb.sim.rlbench.geometry import ROTATION_GRID

    p = np.full(72, 1e-4)
    p[[0, 71]] = 0.3
    p[35], p[34], p[36] = 0.35, 0.01, 0.01
    z = np.log(p / p.sum()).astype(np.float32)
    wrap = Decoder(gaussian(15.0, radius=1, calibrated=False)).choose("rot_z", z, ROTATION_GRID)
    zero = Decoder(gaussian(15.0, radius=1, calibrated=False, padding="zero")).choose("rot_z", z, ROTATION_GRID)
    assert wrap.index in {(0,), (71,)} and zero.index == (35,)


def test_padding_is_checked_and_leaves_old_method_ids_alone():
    from uanb.evaluate import Method, gaussian

    m = gaussian(3.0, radius=1)
    assert "padding" not in m.to_dict() and Method.from_dict(m.to_dict()) == m
    z = gaussian(3.0, radius=1, padding="zero")
    assert z.to_dict()["padding"] == "zero" and Method.from_dict(z.to_dict()) == z and z.id != m.id
    with pytest.raises(ValueError, match="padding must be one of"):
        Method("x", "gaussian", sigma=1.0, padding="reflect")
    with pytest.raises(ValueError, match="gaussian selector only"):
        Method("x", "ua", tau=1.0, padding="zero")


def test_sigma_in_cells_is_the_same_blur_on_every_head(multiview):
    """RVT's σ = 3 means three pixels on a view and three bins on a rotation axis."""
    from uanb.evaluate import Decoder, gaussian
    from uanb.sim.rlbench.geometry import ROTATION_GRID

    grid, z = multiview
    rng = np.random.default_rng(9)
    rot = rng.normal(scale=2.0, size=72).astype(np.float32)
    cells = gaussian(3.0, radius=1, calibrated=False, sigma_unit="cells", padding="zero")
    by_units = {"rot": gaussian(15.0, radius=1, calibrated=False, padding="zero"),
                "view": gaussian(0.03, radius=1, calibrated=False)}
    assert Decoder(cells).choose("rot_x", rot, ROTATION_GRID).index == \
        Decoder(by_units["rot"]).choose("rot_x", rot, ROTATION_GRID).index
    assert Decoder(cells).choose("translation", z, grid).index == \
        Decoder(by_units["view"]).choose("translation", z, grid).index
    assert cells.to_dict()["sigma_unit"] == "cells" and "sigma_unit" not in by_units["rot"].to_dict()
    with pytest.raises(ValueError, match="sigma_unit"):
        gaussian(3.0, sigma_unit="pixels")
