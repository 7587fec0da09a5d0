"""Exact UA selection: neighbourhood sums and argmax agree with Algorithm 1's definition."""

from __future__ import annotations

import itertools
import math
from contextlib import contextmanager
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import uanb.selection.exact as exact_module
from uanb.geometry import NeighbourhoodCoversGridWarning, OneCellNeighbourhoodError
from uanb.selection import greedy, neighbourhood_offsets, neighbourhood_sum, ua_select


# --------------------------------------------------------------------------- independent references
def pair_distance(a, b, shape, spacing, periodic, metric):
    """d(a, b) written out per axis (wrapped length on periodic axes)."""
    parts = []
    for ak, bk, n, s, p in zip(a, b, shape, spacing, periodic):
        k = abs(ak - bk)
        if p:
            k = min(k, n - k)
        parts.append(k * s)
    if metric == "l2":
        return math.sqrt(sum(x * x for x in parts))
    if metric == "l1":
        return sum(parts)
    return max(parts)


def brute_sums(p, tau, metric, spacing, periodic, closed):
    """S(a) = fsum of p(a') over all a' with d(a, a') < τ (≤ τ if closed): O(|A|²) loops."""
    shape = p.shape
    cells = list(itertools.product(*map(range, shape)))
    out = np.empty(shape)
    for a in cells:
        inside = []
        for b in cells:
            d = pair_distance(a, b, shape, spacing, periodic, metric)
            if (d <= tau) if closed else (d < tau):
                inside.append(float(p[b]))
        out[a] = math.fsum(inside)
    return out


def brute_choice(p, sums):
    """argmax S; ties: highest p, then lowest flat index."""
    best = max(range(p.size), key=lambda i: (sums.flat[i], float(p.flat[i]), -i))
    return tuple(int(v) for v in np.unravel_index(best, p.shape))


def shifted_add_reference(p, tau, metric="l2", closed=False):
    """S on a non-periodic unit grid: one zero-padded shifted copy of p per offset."""
    r = int(math.floor(tau))
    padded = np.pad(p.astype(np.float64), r)
    out = np.zeros(p.shape)
    for o in itertools.product(range(-r, r + 1), repeat=p.ndim):
        d = pair_distance(o, (0,) * p.ndim, (10**9,) * p.ndim, (1.0,) * p.ndim, (False,) * p.ndim, metric)
        if (d <= tau) if closed else (d < tau):
            out += padded[tuple(slice(r + v, r + v + n) for v, n in zip(o, p.shape))]
    return out


def peaked_grid(shape, rng, blobs=3, noise=2.0):
    """Softmax of Gaussian blobs over noise: a policy-like heatmap, float32."""
    z = rng.standard_normal(shape) * noise
    axes = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    for _ in range(blobs):
        c = [rng.uniform(0, n) for n in shape]
        sigma = rng.uniform(1.5, 4.0)
        z += rng.uniform(8, 16) * np.exp(-sum((a - ck) ** 2 for a, ck in zip(axes, c)) / (2 * sigma**2))
    p = np.exp(z - z.max())
    return (p / p.sum()).astype(np.float32)


@contextmanager
def search_path_forced():
    """Make ua_select use its branch-and-bound search on tiny grids too."""
    with mock.patch.object(exact_module, "SEARCH_MIN_SIZE", 1), \
         mock.patch.object(exact_module, "TOP_LEVEL_BLOCKS", 2):
        yield


# --------------------------------------------------------------------------- property tests
grids = st.integers(1, 3).flatmap(lambda nd: st.tuples(
    st.tuples(*[st.integers(1, 6 if nd < 3 else 5)] * nd),
    st.tuples(*[st.sampled_from([0.5, 1.0, 2.0])] * nd),
    st.tuples(*[st.booleans()] * nd),
))


def draw_probs(seed, shape, kind):
    rng = np.random.default_rng(seed)
    if kind == "continuous":
        p = rng.random(shape)
    elif kind == "quantised":  # many exact ties
        p = rng.integers(0, 3, shape).astype(np.float64)
    else:  # sparse
        p = rng.random(shape) * (rng.random(shape) < 0.25)
    if not p.any():
        p.flat[rng.integers(p.size)] = 1.0
    return p


@settings(deadline=None, max_examples=150)
@given(
    seed=st.integers(0, 2**31 - 1),
    grid=grids,
    metric=st.sampled_from(["l2", "linf", "l1"]),
    tau=st.sampled_from([0.5, 1.0, 1.5, 2.0, 2.25, 2.5, 3.0, 4.0, 7.0]),
    closed=st.booleans(),
    kind=st.sampled_from(["continuous", "quantised", "sparse"]),
)
def test_exact_sum_equals_brute_force_definition_on_small_grids(seed, grid, metric, tau, closed, kind):
    shape, spacing, periodic = grid
    p = draw_probs(seed, shape, kind)
    ref = brute_sums(p, tau, metric, spacing, periodic, closed)
    for method in ("auto", "fft", "direct", "rows", "box"):
        try:
            s = neighbourhood_sum(p, tau, metric, spacing, periodic, closed, method=method)
        except ValueError:
            assert method in ("rows", "box")  # only for neighbourhoods of other shapes
            continue
        assert s.shape == p.shape
        np.testing.assert_allclose(s, ref, rtol=1e-12, atol=1e-12)
    want = brute_choice(p, ref)
    if p.size > 1 and len(neighbourhood_offsets(p.shape, tau, metric, spacing, periodic, closed)) == 1:
        with pytest.raises(OneCellNeighbourhoodError, match="one-cell neighbourhood"):
            ua_select(p, tau, metric, spacing, periodic, closed)  # greedy by construction: refused
        assert ua_select(p, tau, metric, spacing, periodic, closed, allow_one_cell=True) == want == greedy(p)
        return
    assert ua_select(p, tau, metric, spacing, periodic, closed) == want
    with search_path_forced():
        assert ua_select(p, tau, metric, spacing, periodic, closed) == want


@settings(deadline=None, max_examples=25)
@given(
    seed=st.integers(0, 2**31 - 1),
    channels=st.integers(1, 4),
    shape=st.sampled_from([(7,), (5, 6), (3, 4, 4)]),
    metric=st.sampled_from(["l2", "linf", "l1"]),
    tau=st.sampled_from([1.0, 1.5, 2.5]),
    periodic=st.booleans(),
)
def test_channel_axis_is_never_summed_over(seed, channels, shape, metric, tau, periodic):
    p = draw_probs(seed, (channels, *shape), "continuous")
    s = neighbourhood_sum(p, tau, metric, periodic=periodic, channel_axis=True)
    refs = [brute_sums(p[c], tau, metric, (1.0,) * len(shape), (periodic,) * len(shape), False)
            for c in range(channels)]
    np.testing.assert_allclose(s, np.stack(refs), rtol=1e-12, atol=1e-12)
    choice = ua_select(p, tau, metric, periodic=periodic, channel_axis=True, allow_one_cell=True)
    assert len(choice) == 1 + len(shape)
    assert choice == brute_choice(p, np.stack(refs))


@settings(deadline=None, max_examples=40)
@given(
    seed=st.integers(0, 2**31 - 1),
    shape=st.sampled_from([(9,), (6, 7), (4, 5, 6), (40, 50)]),
    metric=st.sampled_from(["l2", "linf", "l1"]),
    tau=st.sampled_from([1.5, 2.0, 3.5, 6.0]),
    sharpness=st.sampled_from([60.0, 300.0]),
)
def test_ua_becomes_greedy_as_temperature_goes_to_zero(seed, shape, metric, tau, sharpness):
    logits = np.random.default_rng(seed).normal(scale=3.0, size=shape)
    top2 = np.sort(logits.ravel())[-2:]
    temperature = (top2[1] - top2[0]) / sharpness  # every other p̃ < e^-60 · max p̃
    z = logits / temperature
    p = np.exp(z - z.max())
    p /= p.sum()
    assert ua_select(p, tau, metric) == greedy(p)
    with search_path_forced():
        assert ua_select(p, tau, metric) == greedy(p)


# --------------------------------------------------------------------------- targeted properties
def test_border_cells_sum_only_existing_neighbours():
    ones = np.ones((10, 12))
    s = neighbourhood_sum(ones, 1, metric="linf", closed=True)
    assert s[0, 0] == 4 and s[0, 5] == 6 and s[5, 5] == 9 and s[9, 11] == 4
    p = np.random.default_rng(3).random((8, 9, 7))
    padded = np.pad(p, 3)  # zero padding gives the same sums inside
    inner = neighbourhood_sum(padded, 3.0)[3:-3, 3:-3, 3:-3]
    np.testing.assert_allclose(neighbourhood_sum(p, 3.0), inner, rtol=1e-12, atol=1e-14)


def test_periodic_axis_wraps_neighbourhood():
    p = np.zeros(36)  # 36 rotation bins of 10°
    p[35] = 1.0
    wrapped = neighbourhood_sum(p, 25.0, spacing=10.0, periodic=True, closed=True)
    flat = neighbourhood_sum(p, 25.0, spacing=10.0, periodic=False, closed=True)
    assert wrapped[0] == 1.0 and wrapped[1] == 1.0 and wrapped[2] == 0.0
    assert flat[0] == 0.0 and flat[33] == 1.0
    # a summed rotation axis in 36 × H × W: mass split over the wrap wins when it wraps
    q = np.full((36, 6, 5), 1e-6)
    q[0, 3, 2] = q[35, 3, 2] = 0.3
    q[17, 1, 1] = 0.4
    assert ua_select(q, 1.5, periodic=(True, False, False), closed=True)[0] in (0, 35)
    assert ua_select(q, 1.5, periodic=False, closed=True) == (17, 1, 1)


def test_physical_units_compare_tau_with_distances_consistently():
    p = np.random.default_rng(4).random((30, 30))
    cells = neighbourhood_sum(p, 5.0)
    metres = neighbourhood_sum(p, 0.05, spacing=0.01)
    np.testing.assert_allclose(cells, metres, rtol=1e-12)
    # 3 · 0.1 m is 0.30000000000000004 in floating point; it still lies on the τ = 0.3 m sphere
    offsets = {tuple(o) for o in neighbourhood_offsets((20,), 0.3, spacing=0.1, closed=True).tolist()}
    assert offsets == {(k,) for k in range(-3, 4)}
    offsets = {tuple(o) for o in neighbourhood_offsets((20,), 0.3, spacing=0.1, closed=False).tolist()}
    assert offsets == {(k,) for k in range(-2, 3)}


def test_cliport_pick_box_is_eleven_by_eleven():
    offsets = neighbourhood_offsets((320, 160), 5, metric="linf", closed=True)
    assert len(offsets) == 121 and offsets.min() == -5 and offsets.max() == 5


def test_torch_tensors_give_the_same_selection_as_numpy():
    torch = pytest.importorskip("torch")
    p = peaked_grid((24, 30), np.random.default_rng(5))
    t = torch.from_numpy(p)
    assert ua_select(t, 3.0) == ua_select(p, 3.0)
    assert greedy(t) == greedy(p)
    np.testing.assert_allclose(neighbourhood_sum(t.to(torch.bfloat16), 2.0),
                               neighbourhood_sum(t.to(torch.bfloat16).float().numpy(), 2.0))
    assert all(type(i) is int for i in ua_select(t, 3.0))


@pytest.mark.parametrize("metric,tau,closed", [("l2", 5.0, False), ("linf", 5.0, True), ("l1", 4.0, False)])
def test_search_on_large_grids_matches_shifted_add_reference(metric, tau, closed):
    rng = np.random.default_rng(6)
    for shape in [(48, 40, 36), (256, 200)]:
        p = peaked_grid(shape, rng)
        ref = shifted_add_reference(p, tau, metric, closed)
        want = np.unravel_index(int(np.argmax(ref)), shape)
        assert ua_select(p, tau, metric, closed=closed) == tuple(int(v) for v in want)


@pytest.mark.parametrize("temperature", [1.0, 7.0])
def test_exact_sums_on_100_cubed_grid_match_shifted_add_reference(temperature):
    rng = np.random.default_rng(7)
    base = peaked_grid((100, 100, 100), rng).astype(np.float64)
    p = base ** (1.0 / temperature)  # T = 7: the flat, calibrated regime (search falls back)
    p = (p / p.sum()).astype(np.float32)
    ref = shifted_add_reference(p, 5.0)
    np.testing.assert_allclose(neighbourhood_sum(p, 5.0), ref, rtol=1e-9, atol=1e-12)
    want = tuple(int(v) for v in np.unravel_index(int(np.argmax(ref)), ref.shape))
    assert ua_select(p, 5.0) == want
    box = shifted_add_reference(p, 5.0, "linf", closed=True)
    np.testing.assert_allclose(neighbourhood_sum(p, 5.0, "linf", closed=True), box, rtol=1e-9, atol=1e-12)
    expected = tuple(int(v) for v in np.unravel_index(int(np.argmax(box)), box.shape))
    assert ua_select(p, 5.0, "linf", closed=True) == expected


def test_uniform_plateau_picks_the_first_cell_with_a_full_neighbourhood():
    p = np.full((60, 60, 60), 1.0)
    assert ua_select(p, 3.0) == (2, 2, 2)
    assert ua_select(np.ones((9, 9)), 1.0, metric="linf", closed=True) == (1, 1)


def test_greedy_returns_first_maximum_as_python_ints():
    p = np.array([[0.1, 0.4], [0.4, 0.1]])
    assert greedy(p) == (0, 1)
    assert all(type(i) is int for i in greedy(p))
    assert greedy(np.array([0.2, 0.8])) == (1,)


@pytest.mark.parametrize("search", [False, True])
def test_neighbourhoods_covering_the_whole_grid_tie_and_go_to_the_most_probable_cell(search):
    rng = np.random.default_rng(10)
    for shape in [(7, 9), (5, 6, 4), (37,)]:
        for _ in range(5):
            p = rng.random(shape) / 3.0  # non-dyadic values: sums depend on their order
            with search_path_forced() if search else mock.patch.object(exact_module, "SEARCH_MIN_SIZE", 10**9):
                with pytest.warns(NeighbourhoodCoversGridWarning, match="spans the whole grid"):
                    assert ua_select(p, 100.0) == greedy(p)
                with pytest.warns(NeighbourhoodCoversGridWarning, match="spans the whole grid"):
                    assert ua_select(p, 100.0, "linf", periodic=True) == greedy(p)
