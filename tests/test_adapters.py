"""uanb.adapters: the real models' native output tensors become the kit's (logits, grid) heads.
A known argmax planted in the native layout decodes to the model's own world point and rotation
(computed here by the model's own formulas); wrong layouts, dtypes and kinds are refused."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uanb.adapters import CLIPortLayout, PerActLayout, RVTCube, RVTLayout
from uanb.evaluate import Decoder, greedy


def choose_all(heads, method=None, temperatures=None):
    decoder = Decoder(method or greedy(), temperatures)
    return {h: decoder.choose(h, m.logits, m.grid).index for h, m in heads.items()}


# ---------------------------------------------------------------- PerAct


def test_a_planted_peract_voxel_and_bins_decode_to_peracts_own_point_and_euler_angles():
    layout = PerActLayout()  # PerAct's scene bounds, 100³, 5°
    q = torch.zeros(2, 1, 100, 100, 100)
    q[1, 0, 12, 40, 77] = 9.0
    rot = torch.zeros(2, 3 * 72 + 2)
    for axis, b in enumerate((10, 36, 71)):
        rot[1, axis * 72 + b] = 5.0
    rot[1, 216 + 1] = 3.0  # gripper open
    col = torch.tensor([[0.0, 1.0], [2.0, 0.0]])  # sample 1: index 0, collisions not ignored
    heads = layout.heads(q, rot, col)
    assert len(heads) == 2 and heads[1]["translation"].logits.shape == (100, 100, 100)
    cells = choose_all(heads[1])
    # PerAct's argmax: indices = [(idx // h) // d, (idx // h) % w, idx % w] over the flattened grid
    idx = int(q[1].view(1, -1).argmax(-1))
    assert cells["translation"] == ((idx // 100) // 100, (idx // 100) % 100, idx % 100) == (12, 40, 77)
    action = layout.decode(cells)
    bounds = np.array(layout.scene_bounds)
    res = (bounds[3:] - bounds[:3]) / 100
    np.testing.assert_allclose(action.position, bounds[:3] + res * np.array([12, 40, 77]) + res / 2, atol=1e-12)
    assert action.euler_deg == (10 * 5 - 180.0, 36 * 5 - 180.0, 71 * 5 - 180.0)
    assert action.gripper_open and not action.ignore_collisions
    from scipy.spatial.transform import Rotation
    q_xyzw = action.quaternion_xyzw()
    assert q_xyzw[-1] >= 0
    np.testing.assert_allclose(Rotation.from_quat(q_xyzw).as_euler("xyz", degrees=True), action.euler_deg, atol=1e-9)


def test_peract_grids_are_metres_and_periodic_degrees():
    layout = PerActLayout(scene_bounds=[[0, 1], [-0.5, 0.5], [0, 1]], voxels=50)
    g = layout.grids
    assert g["translation"].shape == (50, 50, 50) and g["translation"].spacing == (0.02, 0.02, 0.02)
    assert g["rot_x"].periodic == (True,) and g["rot_x"].spacing == (5.0,) and g["rot_x"].units == ("deg",)
    assert g["gripper"].shape == (2,)


@pytest.mark.parametrize("q_shape, rot_shape, match", [
    ((1, 100, 100, 100), (1, 218), r"q_trans: expected q_trans logits of shape \(B, 1, 100, 100, 100\)"),
    ((1, 1, 50, 50, 50), (1, 218), r"\(batch, channel, x, y, z\)"),
    ((1, 1, 100, 100, 100), (1, 216), r"rot_grip_q: expected .*\(B, 218\)"),
    ((2, 1, 100, 100, 100), (1, 218), r"rot_grip_q: expected"),
])
def test_peract_refuses_other_layouts_naming_the_expected_one(q_shape, rot_shape, match):
    with pytest.raises(ValueError, match=match):
        PerActLayout().heads(np.zeros(q_shape, np.float32), np.zeros(rot_shape, np.float32),
                             np.zeros((q_shape[0], 2), np.float32) + [0.0, 1.0])


def test_peract_refuses_integer_nan_and_probability_maps():
    rot, col = np.zeros((1, 218), np.float32), np.array([[0.0, 1.0]], np.float32)
    with pytest.raises(ValueError, match="floating-point"):
        PerActLayout(voxels=4).heads(np.zeros((1, 1, 4, 4, 4), np.int64), rot, col)
    bad = np.zeros((1, 1, 4, 4, 4), np.float32)
    bad[0, 0, 1, 1, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        PerActLayout(voxels=4).heads(bad, rot, col)
    with pytest.raises(ValueError, match="probabilities"):
        PerActLayout(voxels=4).heads(np.full((1, 1, 4, 4, 4), 1 / 64, np.float32), rot, col)


def test_peract_layout_refuses_bad_settings_and_cells():
    with pytest.raises(ValueError, match="x_min, y_min, z_min, x_max"):
        PerActLayout(scene_bounds=(0, 0, 0, 1, 1))
    with pytest.raises(ValueError, match="max > min"):
        PerActLayout(scene_bounds=(0, 0, 0, 1, -1, 1))
    with pytest.raises(ValueError, match="divide 360"):
        PerActLayout(rotation_resolution=7)
    with pytest.raises(ValueError, match=r"in \[0, 100\)"):
        PerActLayout().position((0, 0, 100))
    with pytest.raises(ValueError, match="missing"):
        PerActLayout().decode({"translation": (0, 0, 0)})


# ---------------------------------------------------------------- CLIPort


def test_a_planted_cliport_pick_and_place_decode_by_cliports_pix_to_xyz_and_theta():
    layout = CLIPortLayout()  # CLIPort's bounds, 3.125 mm, 36 rotations, corner pixels
    logits = torch.zeros(320, 160, 1)
    logits[100, 37, 0] = 8.0
    attention = torch.softmax(logits.reshape(1, -1), -1).reshape(320, 160, 1)  # softmax=True output
    transport = torch.zeros(1, 36, 320, 160)  # softmax=False output
    transport[0, 9, 200, 150] = 6.0
    pick = layout.pick(attention, probabilities=True)
    place = layout.place(transport)
    assert pick.logits.shape == (320, 160) and place.logits.shape == (36, 320, 160)
    assert pick.grid.spacing == (0.003125, 0.003125) and place.grid.periodic == (True, False, False)
    cells = choose_all({"pick": pick, "place": place})
    assert cells == {"pick": (100, 37), "place": (9, 200, 150)}
    out = layout.decode(cells["pick"], cells["place"])
    # pix_to_xyz: u, v = pixel; x = bounds[0, 0] + v * pixel_size; y = bounds[1, 0] + u * pixel_size
    assert out["pick_xy"] == (0.25 + 37 * 0.003125, -0.5 + 100 * 0.003125)
    assert out["place_xy"] == (0.25 + 150 * 0.003125, -0.5 + 200 * 0.003125)
    assert out["theta"] == pytest.approx(np.pi / 2) and out["place_yaw"] == pytest.approx(-np.pi / 2)
    centre = CLIPortLayout(pixel_origin="centre").xy((100, 37))
    assert centre == pytest.approx((0.25 + 37.5 * 0.003125, -0.5 + 100.5 * 0.003125))


def test_cliport_place_reads_the_agents_permuted_probabilities_and_every_pick_layout():
    layout = CLIPortLayout()
    z = np.random.default_rng(0).normal(size=(36, 320, 160)).astype(np.float32)
    p = np.exp(z - z.max())
    p /= p.sum()
    from_logits = layout.place(z[None]).logits
    from_hwr = layout.place(np.moveaxis(p, 0, -1), probabilities=True).logits  # place_conf.permute(1, 2, 0)
    assert from_hwr.shape == (36, 320, 160)
    assert np.unravel_index(from_hwr.argmax(), from_hwr.shape) == np.unravel_index(from_logits.argmax(), z.shape)
    d = (from_hwr - from_hwr.max()) - (from_logits - from_logits.max())
    assert np.abs(d).max() < 1e-4  # log softmax(z) = z − const
    pick = z[0]
    for arr in (pick.reshape(1, -1), pick[None, None], pick[..., None], pick):
        np.testing.assert_array_equal(layout.pick(arr).logits, pick)


@pytest.mark.parametrize("array, kwargs, match", [
    (np.zeros((160, 320)), {}, r"\(1, 51200\), \(1, 1, 320, 160\)"),
    (np.zeros((320, 160, 2)), {}, "attention: expected"),
])
def test_cliport_pick_refuses_other_layouts(array, kwargs, match):
    with pytest.raises(ValueError, match=match):
        CLIPortLayout().pick(array.astype(np.float32) + np.arange(array.size).reshape(array.shape), **kwargs)


def test_cliport_refuses_a_map_that_is_not_what_the_flag_says():
    layout = CLIPortLayout()
    z = np.random.default_rng(1).normal(size=(320, 160)).astype(np.float32)
    with pytest.raises(ValueError, match="declared probabilities"):
        layout.pick(z, probabilities=True)
    p = np.full((320, 160), 1 / (320 * 160), np.float32)
    with pytest.raises(ValueError, match="declared logits .* pass probabilities=True"):
        layout.pick(p)
    with pytest.raises(ValueError, match=r"transport: expected .*\(36, 320, 160\)"):
        layout.place(np.zeros((320, 36, 160), np.float32) + z[:, None, :])
    with pytest.raises(ValueError, match="axes must be"):
        layout.place(np.zeros((36, 320, 160), np.float32) + z, axes="WHR")
    with pytest.raises(ValueError, match="pixel_origin"):
        CLIPortLayout(pixel_origin="middle")


def test_cliport_axes_must_be_named_when_the_shape_cannot_tell():
    square = CLIPortLayout(bounds=((0, 0.1), (0, 0.1), (0, 0.1)), pixel_size=0.01, rotations=10)
    z = np.random.default_rng(2).normal(size=(10, 10, 10)).astype(np.float32)
    with pytest.raises(ValueError, match="same shape"):
        square.place(z)
    np.testing.assert_array_equal(square.place(z, axes="HWR").logits, np.moveaxis(z, -1, 0))


# ---------------------------------------------------------------- RVT


def axis_views(size: int) -> np.ndarray:
    """Five orthographic views of [−1, 1]³ (index-space pixels; each sees two cube axes)."""
    half = size / 2

    def row(axis, sign):
        r = np.zeros(4)
        r[axis] = sign * half
        r[3] = half - 0.5
        return r

    pairs = [((1, 1), (0, 1)), ((2, -1), (1, 1)), ((2, -1), (1, -1)), ((2, -1), (0, 1)), ((2, -1), (0, -1))]
    return np.stack([np.stack([row(*r), row(*c)]) for r, c in pairs])


def test_a_planted_rvt_point_is_recovered_from_the_views_and_decoded_into_the_cube():
    size = 16
    layout = RVTLayout(axis_views(size), image_size=size, candidates=size)
    ijk = (3, 11, 6)
    n = -1 + (2 * np.array(ijk) + 1) / size
    pix = np.rint(layout.pixels(n)).astype(int)  # (5, 2): each view's pixel of the point
    trans = np.zeros((1, 5, size, size), np.float32)
    for v, (r, c) in enumerate(pix):
        trans[0, v, r, c] = 6.0
    feat = np.zeros((1, 220), np.float32)
    feat[0, [5, 72 + 40, 144 + 0, 216 + 0, 218 + 1]] = 4.0
    cube = RVTCube((0.2, 0.0, 1.1), scale=2.0)
    heads = layout.heads(torch.from_numpy(trans), feat, cube)[0]
    grid = heads["translation"].grid
    assert grid.shape == (5, size, size) and grid.candidates.spacing == pytest.approx((2 / (size * 2),) * 3)
    cells = choose_all(heads)
    assert cells["translation"] == ijk
    action = layout.decode(cells, cube)
    np.testing.assert_allclose(action.position, n / 2 + np.array([0.2, 0.0, 1.1]))
    assert action.euler_deg == (5 * 5 - 180.0, 40 * 5 - 180.0, -180.0)
    assert not action.gripper_open and action.ignore_collisions


def test_rvt_refuses_other_layouts_and_projections():
    layout = RVTLayout(axis_views(8), image_size=8, candidates=8)
    with pytest.raises(ValueError, match=r"trans: expected trans logits of shape \(B, 5, 8, 8\)"):
        layout.heads(np.zeros((1, 8, 8, 5), np.float32), np.zeros((1, 220), np.float32))
    with pytest.raises(ValueError, match=r"feat: expected .*\(B, 220\)"):
        layout.heads(np.random.default_rng(0).normal(size=(1, 5, 8, 8)).astype(np.float32),
                     np.zeros((1, 218), np.float32))
    with pytest.raises(ValueError, match=r"\(views, 2, 4\) affine"):
        RVTLayout(np.zeros((5, 4, 4)))
    with pytest.raises(ValueError, match="5 views"):
        RVTLayout(np.zeros((5, 2, 4)), views=("top", "front"))
    with pytest.raises(ValueError, match="one RVTCube per sample"):
        layout.heads(np.random.default_rng(0).normal(size=(2, 5, 8, 8)).astype(np.float32),
                     np.zeros((2, 220), np.float32), [RVTCube()])
