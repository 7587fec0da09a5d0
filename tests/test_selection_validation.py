"""Every selector refuses bad input with a ValueError that names the problem."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.selection import (
    gaussian_select,
    greedy,
    neighbourhood_sum,
    sparse_miss_example,
    ua_select,
    ua_sparse_select,
)

GOOD = np.full((6, 5), 1 / 30)


def with_value(value):
    p = GOOD.copy()
    p[2, 3] = value
    return p


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda f: f(with_value(-0.1)), "negative"),
        (lambda f: f(with_value(np.nan)), "NaN"),
        (lambda f: f(with_value(np.inf)), "infinite"),
        (lambda f: f(np.zeros((6, 5))), "zero total mass"),
        (lambda f: f(np.array(0.5)), "at least one axis"),
        (lambda f: f(np.array(["a", "b"])), "real numbers"),
    ],
)
@pytest.mark.parametrize("selector", [
    greedy,
    lambda p: ua_select(p, 2.0),
    lambda p: neighbourhood_sum(p, 2.0),
    lambda p: ua_sparse_select(p, 2.0),
    lambda p: gaussian_select(p, 1.0),
])
def test_bad_input_raises_value_error_naming_problem(call, message, selector):
    with pytest.raises(ValueError, match=message):
        call(selector)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"tau": 0.0}, "tau"),
        ({"tau": -1.0}, "tau"),
        ({"tau": float("nan")}, "tau"),
        ({"tau": float("inf")}, "tau"),
        ({"tau": 2.0, "metric": "cosine"}, "metric"),
        ({"tau": 2.0, "spacing": (1.0, 1.0, 1.0)}, "spacing"),
        ({"tau": 2.0, "spacing": 0.0}, "spacing"),
        ({"tau": 2.0, "periodic": (True,)}, "periodic"),
    ],
)
@pytest.mark.parametrize("function", [ua_select, neighbourhood_sum])
def test_bad_settings_raise_value_error_naming_them(kwargs, message, function):
    with pytest.raises(ValueError, match=message):
        function(GOOD, **kwargs)


def test_grids_of_the_wrong_rank_are_refused():
    with pytest.raises(ValueError, match="4 summed axes"):
        ua_select(np.ones((2, 2, 2, 2)), 1.0)
    assert ua_select(np.ones((2, 2, 2, 2)), 1.5, channel_axis=True) == (0, 0, 0, 0)
    with pytest.raises(ValueError, match="channel axis"):
        neighbourhood_sum(np.ones(5), 1.0, channel_axis=True)
    with pytest.raises(ValueError, match="method"):
        neighbourhood_sum(GOOD, 1.0, method="magic")
    with pytest.raises(ValueError, match="box"):
        neighbourhood_sum(GOOD, 2.5, method="box")  # an L2 disc is not a box


@pytest.mark.parametrize(
    "kwargs, message",
    [({"k": 0}, "k must"), ({"search_step": 0}, "search_step"), ({"search_size": -2}, "search_size"),
     ({"alpha": -1.0}, "alpha")],
)
def test_bad_sparse_settings_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ua_sparse_select(GOOD, 2.0, **kwargs)


def test_sparse_example_refuses_small_grids():
    with pytest.raises(ValueError, match="80 cells"):
        sparse_miss_example(np.random.default_rng(0), (40, 40, 40))
