"""Neighbourhood calibration pairs agree with their O(|A|) definition on small grids."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uanb.calibration import neighbourhood_pairs, top_label_pairs
from uanb.geometry import Grid, within


def brute_distance(a, b, shape, spacing, periodic, metric):
    d = []
    for ak, bk, n, s, p in zip(a, b, shape, spacing, periodic):
        k = abs(ak - bk)
        d.append(s * (min(k, n - k) if p else k))
    d = np.array(d, dtype=float)
    return {"l2": np.sqrt((d**2).sum()), "l1": d.sum(), "linf": d.max()}[metric]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    shape=st.sampled_from([(7,), (5, 6), (3, 4, 5)]),
    metric=st.sampled_from(["l2", "l1", "linf"]),
    radius=st.floats(0.5, 4.0),
    periodic=st.booleans(),
    closed=st.booleans(),
    spacing=st.sampled_from([1.0, 0.5, 2.0]),
)
def test_neighbourhood_mass_equals_the_sum_over_actions_within_radius(
    seed, shape, metric, radius, periodic, closed, spacing
):
    rng = np.random.default_rng(seed)
    probs = rng.dirichlet(np.ones(int(np.prod(shape))), size=3).reshape(3, *shape)
    expert = rng.integers(0, np.prod(shape), 3)
    conf, correct = neighbourhood_pairs(probs, expert, radius, spacing=spacing, metric=metric,
                                        periodic=periodic, closed=closed)
    for i in range(3):
        chosen = np.unravel_index(probs[i].argmax(), shape)
        # the kit's boundary rule (geometry.within: d ≤ r(1 + 1e-9) closed, d < r(1 − 1e-9) open), so a
        # distance equal to the radius up to rounding counts the same here as in the kit
        inside = lambda d: bool(within(d, radius, closed))  # noqa: E731
        mass = sum(
            probs[i][a] for a in itertools.product(*map(range, shape))
            if inside(brute_distance(a, chosen, shape, (spacing,) * len(shape), (periodic,) * len(shape), metric))
        )
        e = np.unravel_index(expert[i], shape)
        assert conf[i] == pytest.approx(mass, abs=1e-12)
        distance = brute_distance(e, chosen, shape, (spacing,) * len(shape), (periodic,) * len(shape), metric)
        assert correct[i] == inside(distance)


def test_top_label_pairs_are_max_probability_and_argmax_hit():
    probs = np.array([[[0.1, 0.6], [0.2, 0.1]], [[0.25, 0.25], [0.4, 0.1]]])
    conf, correct = top_label_pairs(probs, np.array([1, 0]))
    assert conf.tolist() == [0.6, 0.4]
    assert correct.tolist() == [True, False]
    conf2, correct2 = top_label_pairs(probs, np.array([[0, 1], [1, 0]]))
    assert correct2.tolist() == [True, True]


def test_periodic_axis_wraps_rotation_bins():
    grid = Grid.of((36,), spacing=10.0, periodic=True, units="deg")
    assert grid.distance((0,), (35,)) == pytest.approx(10.0)
    assert Grid.of((36,), spacing=10.0).distance((0,), (35,)) == pytest.approx(350.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"radius": 0.0}, "radius"), ({"radius": np.nan}, "radius"), ({"radius": 1.0, "metric": "cos"}, "metric")],
)
def test_bad_neighbourhood_arguments_raise(kwargs, message):
    probs = np.full((1, 4, 4), 1 / 16)
    with pytest.raises(ValueError, match=message):
        neighbourhood_pairs(probs, np.array([0]), **kwargs)


def test_expert_outside_the_grid_is_refused():
    with pytest.raises(ValueError, match="outside"):
        neighbourhood_pairs(np.full((1, 4), 0.25), np.array([4]), 1.0)
    with pytest.raises(ValueError, match="non-negative"):
        top_label_pairs(np.array([[0.5, -0.5]]), np.array([0]))


@pytest.mark.parametrize("metric", ["l2", "linf", "l1"])
@pytest.mark.parametrize("closed", [False, True])
def test_window_mass_equals_full_distance_grid(metric, closed):
    from uanb.calibration.neighbourhood import mass_within
    from uanb.geometry import Grid, within

    rng = np.random.default_rng(3)
    grid = Grid.of((12, 20, 16), spacing=(10.0, 0.003125, 0.003125), periodic=(True, False, False))
    p = rng.random(grid.shape)
    for _ in range(20):
        index = tuple(int(rng.integers(n)) for n in grid.shape)
        tau = float(rng.choice([0.003125 * 5, 0.01, 25.0, 0.02]))
        full = float(p[within(grid.distance_from(index, metric), tau, closed)].sum())
        assert mass_within(p, grid, index, tau, metric, closed) == pytest.approx(full, rel=1e-12, abs=1e-15)
