"""RVT's Gaussian variant: the blur is the truncated, normalised weighted sum it claims to be."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uanb.selection import gaussian_blur, gaussian_select, gaussian_weights


def blur_by_definition(p, sigmas, radii, periodic):
    """B(a) = Σ_o Π_k w_k(o_k) p(a + o), weights normalised over |o_k| ≤ r_k, loops only."""
    weights = []
    for s, r in zip(sigmas, radii):
        w = [math.exp(-(j * j) / (2 * s * s)) for j in range(-r, r + 1)]
        total = sum(w)
        weights.append([v / total for v in w])
    out = np.zeros(p.shape)
    for a in itertools.product(*map(range, p.shape)):
        acc = 0.0
        for o in itertools.product(*[range(-r, r + 1) for r in radii]):
            b = []
            for ak, ok, n, per in zip(a, o, p.shape, periodic):
                v = ak + ok
                if per:
                    v %= n
                elif not 0 <= v < n:
                    break
                b.append(v)
            else:
                w = 1.0
                for k, ok in enumerate(o):
                    w *= weights[k][ok + radii[k]]
                acc += w * p[tuple(b)]
        out[a] = acc
    return out


@settings(deadline=None, max_examples=40)
@given(
    seed=st.integers(0, 2**31 - 1),
    shape=st.sampled_from([(9,), (5, 7), (72,), (4, 3)]),
    sigma=st.sampled_from([0.5, 1.0, 3.0]),
    radius=st.sampled_from([None, 0, 1, 2, 10]),
    periodic=st.booleans(),
)
def test_blur_equals_truncated_normalised_weighted_sum(seed, shape, sigma, radius, periodic):
    p = np.random.default_rng(seed).random(shape)
    r = int(math.ceil(3 * sigma)) if radius is None else radius
    ref = blur_by_definition(p, (sigma,) * len(shape), (r,) * len(shape), (periodic,) * len(shape))
    np.testing.assert_allclose(gaussian_blur(p, sigma, radius, periodic), ref, rtol=1e-12, atol=1e-14)


def test_views_are_blurred_separately_with_rvt_three_by_three_kernel():
    w = gaussian_weights(3.0, 1)  # RVT: 3×3, σ = 3, nearly a box
    assert np.allclose(w, 1 / 3, atol=0.02) and np.isclose(w.sum(), 1.0)
    rng = np.random.default_rng(9)
    views = rng.random((5, 12, 11))
    views[2] = 0.0
    views[2, 0, 0] = 1e-9  # keeps the all-zero check out of the way
    blurred = gaussian_blur(views, 3.0, radius=1, channel_axis=True)
    for v in range(5):
        np.testing.assert_allclose(blurred[v], blur_by_definition(views[v], (3.0, 3.0), (1, 1), (False, False)),
                                   rtol=1e-12)
    assert blurred[2].max() < 1e-9
    choice = gaussian_select(views, 3.0, radius=1, channel_axis=True)
    assert len(choice) == 3 and blurred[choice] == blurred.max()


def test_gaussian_select_with_periodic_rotation_axis():
    p = np.full(72, 1e-4)  # 72 rotation bins of 5°
    p[[70, 71, 0, 1]] = 0.2  # one broad mode across the wrap
    p[30] = 0.45  # one sharper, higher spike
    assert gaussian_select(p, 2.0, periodic=True) in [(70,), (71,), (0,), (1,)]
    assert gaussian_select(p, 2.0, periodic=False) == (30,)
    # three Euler axes, each its own head: blur every row, select per row
    heads = np.stack([p, np.roll(p, 10), np.roll(p, 40)])
    blurred = gaussian_blur(heads, 2.0, periodic=True, channel_axis=True)
    assert [int(i) for i in blurred.argmax(axis=1)] == [
        (gaussian_select(h, 2.0, periodic=True)[0]) for h in heads]


def test_blur_preserves_mass_on_periodic_axes_and_loses_it_at_zero_padded_borders():
    p = np.zeros((8, 36))
    p[0, 0] = 1.0
    b = gaussian_blur(p, (1.0, 2.0), periodic=(False, True))
    assert b.sum() < 1.0 and np.isclose(b[0].sum() + b[1:].sum(), b.sum())
    full = gaussian_blur(np.ones(36) / 36, 2.0, periodic=True)
    np.testing.assert_allclose(full, 1 / 36)


@pytest.mark.parametrize("sigma", [0.0, -1.0, float("nan"), [1.0]])
def test_bad_sigma_raises_value_error_naming_it(sigma):
    with pytest.raises(ValueError, match="sigma"):
        gaussian_blur(np.ones((4, 4)), sigma)
