"""The RVT-style multi-view head: shapes and errors, per-view softmax, RVT's Gaussian target."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from uanb.heads.cliport import state_dict_sha256  # noqa: E402
from uanb.heads.peract import PROPRIO  # noqa: E402
from uanb.heads.rvt import VIEW_FEATURES, RVTHead, gaussian_target, translation_loss  # noqa: E402


def _inputs(b: int, size: int = 32):
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.uniform(0, 1, (b, 5, VIEW_FEATURES, size, size)).astype(np.float32))
    return x, torch.zeros(b, PROPRIO), ["stack the red blocks"] * b


def test_head_outputs_one_heatmap_per_view_and_the_small_heads():
    head = RVTHead(vocabulary=["stack", "the", "red", "blocks"], size=32).eval()
    with torch.no_grad():
        out = head(*_inputs(2))
    assert out["translation"].shape == (2, 5, 32, 32)
    assert out["rotation"].shape == (2, 3, 72)
    assert out["gripper"].shape == (2, 2) and out["collision"].shape == (2, 2)


def test_views_interact_only_through_the_cross_view_blocks():
    """Changing one view moves the other views' heatmaps only if a cross-view block exists."""
    x, p, t = _inputs(1)
    y = x.clone()
    y[0, 0] = torch.rand_like(y[0, 0])
    for cross, moved in ((0, False), (1, True)):
        head = RVTHead(size=32, cross_depth=cross).eval()
        with torch.no_grad():
            a, b = head(x, p, t)["translation"], head(y, p, t)["translation"]
        assert not torch.equal(a[0, 0], b[0, 0])
        assert (not torch.allclose(a[0, 1:], b[0, 1:])) == moved


def test_head_weights_follow_the_seed_and_leave_the_global_rng_alone():
    torch.manual_seed(7)
    before = torch.rand(1)
    torch.manual_seed(7)
    a, b, c = RVTHead(seed=0), RVTHead(seed=0), RVTHead(seed=1)
    assert torch.equal(torch.rand(1), before)
    assert state_dict_sha256(a) == state_dict_sha256(b) != state_dict_sha256(c)
    assert state_dict_sha256(RVTHead(seed=0, cross_depth=1)) != state_dict_sha256(a)


def test_head_parameters_fit_the_families_checkpoint_budget():
    params = sum(p.numel() for p in RVTHead().parameters())
    assert params * 4 < 8e6, f"{params} float32 parameters exceed the RVT-style family's 8 MB"


def test_head_refuses_inputs_of_the_wrong_shape():
    head = RVTHead(size=32)
    x, p, t = _inputs(1)
    with pytest.raises(ValueError, match=r"expected a \(B, 5, 7, 32, 32\)"):
        head(x[:, :4], p, t)
    with pytest.raises(ValueError, match="proprio must be"):
        head(x, torch.zeros(1, 2), t)
    with pytest.raises(ValueError, match="multiple of the patch size"):
        RVTHead(size=30)


def test_gaussian_target_is_a_normalised_bump_at_the_pixel():
    target = gaussian_target(torch.tensor([[[3.0, 5.0], [0.0, 0.0]]]), size=9, sigma=1.5)
    assert target.shape == (1, 2, 9, 9)
    np.testing.assert_allclose(target.sum((-1, -2)).numpy(), 1.0, rtol=1e-6)
    assert np.unravel_index(int(target[0, 0].argmax()), (9, 9)) == (3, 5)
    # the bump's shape: one pixel away in a row is exp(−1 / (2·1.5²)) of the peak
    ratio = float(target[0, 0, 3, 6] / target[0, 0, 3, 5])
    assert ratio == pytest.approx(np.exp(-1 / (2 * 1.5 ** 2)), rel=1e-5)
    with pytest.raises(ValueError, match="sigma"):
        gaussian_target(torch.zeros(1, 2), size=4, sigma=0.0)


def test_translation_loss_is_the_per_view_cross_entropy_averaged_over_views():
    rng = np.random.default_rng(1)
    logits = torch.from_numpy(rng.normal(size=(2, 5, 6, 6)).astype(np.float32))
    target = torch.zeros(2, 5, 6, 6)
    cells = rng.integers(0, 36, size=(2, 5))
    for b in range(2):
        for v in range(5):
            target[b, v].view(-1)[cells[b, v]] = 1.0
    want = torch.stack([torch.nn.functional.cross_entropy(logits[b].reshape(5, -1), torch.from_numpy(cells[b]))
                        for b in range(2)])
    torch.testing.assert_close(translation_loss(logits, target), want)
