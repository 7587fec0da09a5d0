"""Algorithm 2 (the authors' sparse PerAct search): literal agreement, ties, and where it misses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uanb.selection import greedy, sparse_miss_example, sparse_search, ua_select, ua_sparse_select


def paper_algorithm_reference(p, tau, k=4000, search_size=20, search_step=2):
    """Algorithm 2 step by step as the authors' PerAct code runs it (dense distance matrix)."""
    shape = p.shape
    flat = p.reshape(-1)
    actions = np.stack(np.unravel_index(np.arange(flat.size), shape), axis=1)
    mask = flat > 1.0 / flat.size
    scores, kept = flat[mask], actions[mask]
    if len(scores) > k:
        top = np.argsort(-scores, kind="stable")[:k]  # values are distinct in these tests
        keep = np.zeros(len(scores), bool)
        keep[top] = True
        scores, kept = scores[keep], kept[keep]
    centre = kept.astype(np.float64).mean(axis=0).astype(int)
    half = search_size // 2
    axes = []
    for c, n in zip(centre, shape):
        lo, hi = c - half, c + half
        if lo < 0:
            hi, lo = hi - lo, 0
        elif hi > n - 1:
            lo, hi = lo - (hi - (n - 1)), n - 1
        steps = int((hi - lo) / search_step)
        axes.append(np.linspace(lo, hi, steps + 1).astype(int))
    search = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    dist = np.linalg.norm((search[:, None, :] - kept[None, :, :]).astype(float), axis=-1)
    accum = ((dist < tau) * scores[None, :]).sum(axis=1)
    if (accum == accum.max()).sum() > 1:
        return tuple(int(v) for v in kept[int(np.argmax(scores))])
    return tuple(int(v) for v in search[int(np.argmax(accum))])


def blobs(shape, rng, count):
    z = rng.standard_normal(shape)
    grids = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    for _ in range(count):
        c = [rng.uniform(0.2 * n, 0.8 * n) for n in shape]
        s = rng.uniform(2.0, 5.0)
        z += rng.uniform(6, 12) * np.exp(-sum((g - ck) ** 2 for g, ck in zip(grids, c)) / (2 * s * s))
    p = np.exp(z - z.max())
    return p / p.sum()


@settings(deadline=None, max_examples=15)
@given(
    seed=st.integers(0, 2**31 - 1),
    shape=st.sampled_from([(100, 100, 100), (60, 70, 50), (120, 90), (300,)]),
    count=st.integers(1, 4),
    tau=st.sampled_from([2.0, 3.0, 5.0]),
)
def test_sparse_select_matches_paper_algorithm_reference(seed, shape, count, tau):
    p = blobs(shape, np.random.default_rng(seed), count)
    assert ua_sparse_select(p, tau) == paper_algorithm_reference(p, tau)


def test_sparse_search_uses_1331_candidates_shifted_inside_the_grid():
    p = np.full((100, 100, 100), 1e-9)
    p[2:6, 95:99, 40:44] = 1.0  # kept mass near two faces
    p /= p.sum()
    result = sparse_search(p, 5.0)
    assert result.centre == (3, 96, 41)
    assert len(result.candidates) == 11**3
    assert result.candidates.min(axis=0).tolist() == [0, 79, 31]
    assert result.candidates.max(axis=0).tolist() == [20, 99, 51]


def test_sparse_ties_fall_back_to_the_greedy_action():
    p = np.full((50, 50, 50), 1e-9)
    p[2, 2, 2] = 0.5  # two far-apart kept cells: the cube sits between them, every score is 0
    p[47, 47, 47] = 0.4
    result = sparse_search(p, 2.0)
    assert result.fell_back and result.scores.max() == 0.0
    assert result.choice == greedy(p) == (2, 2, 2)
    uniform = np.full((20, 20), 1 / 400)  # nothing above α = 1/|A|
    assert ua_sparse_select(uniform, 3.0) == greedy(uniform) == (0, 0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("shape", [(100, 100, 100), (120, 100)])
def test_sparse_example_misses_exact_optimum(seed, shape):
    p = sparse_miss_example(np.random.default_rng(seed), shape)
    np.testing.assert_array_equal(p, sparse_miss_example(np.random.default_rng(seed), shape))
    assert p.dtype == np.float32 and p.shape == shape and np.isclose(p.sum(), 1.0)
    exact = ua_select(p, 5.0)
    result = sparse_search(p, 5.0)
    assert result.choice != exact
    # the exact optimum sits on the corner blob, outside the candidate cube
    assert all(i < 0.2 * n for i, n in zip(exact, shape))
    lo = result.candidates.min(axis=0)
    assert any(e < lo_k - 5 for e, lo_k in zip(exact, lo))
    # and its neighbourhood holds far more mass than the sparse choice's
    from uanb.selection import neighbourhood_sum
    s = neighbourhood_sum(p, 5.0)
    assert s[exact] > 10 * s[result.choice]


def test_top_k_keeps_the_most_probable_actions():
    rng = np.random.default_rng(8)
    p = rng.random((30, 30, 30)) ** 4
    result = sparse_search(p / p.sum(), 3.0, k=500)
    assert len(result.kept) == 500
    assert p.reshape(-1)[result.kept].min() >= np.sort(p.reshape(-1))[-500]
