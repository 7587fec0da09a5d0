"""Bad input to the selectors and to temperature scaling is refused with a clear ValueError.

Each test protects one property that once failed silently (or with an unrelated numpy error):
a periodic grid given to the sparse search, a σ far too large for the grid, a τ or σ given as
a string or a bool, NaN logits reported without their head, an empty batch of logits.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from uanb.calibration import PolicyCalibration, TemperatureScaler, apply_temperature, divide_probabilities
from uanb.evaluate import gaussian, sparse, ua
from uanb.evaluate.decoding import Decoder
from uanb.geometry import Grid
from uanb.selection import (
    gaussian_blur,
    gaussian_select,
    gaussian_weights,
    neighbourhood_offsets,
    neighbourhood_sum,
    sparse_search,
    ua_select,
    ua_sparse_select,
)

torch = pytest.importorskip("torch")


def two_modes(shape: tuple[int, ...] = (12, 10)) -> np.ndarray:
    """Normalised probabilities with a spike at the origin corner and a broad bump."""
    rng = np.random.default_rng(0)
    p = rng.random(shape) * 1e-3
    p[(0,) * len(shape)] = 0.3
    p[tuple(n // 2 for n in shape)] = 0.2
    return p / p.sum()


# ----------------------------------------------------------------------------- the sparse search
def test_sparse_search_refuses_a_grid_with_periodic_axes_naming_them_and_the_exact_selector():
    p = two_modes((36, 10))
    grid = Grid.of(p.shape, spacing=(10.0, 1.0), periodic=(True, False), units=("deg", "px"))
    for call in (lambda: sparse_search(p, 20.0, grid=grid), lambda: ua_sparse_select(p, 20.0, grid=grid)):
        with pytest.raises(ValueError, match=r"axes \(0,\) are periodic.*ua_select"):
            call()
    assert ua_select(p, 20.0, grid=grid) is not None  # the exact selector wraps them
    open_grid = dataclasses.replace(grid, periodic=False)  # unwrapped on purpose: still runs
    assert ua_sparse_select(p, 20.0, grid=open_grid) == ua_sparse_select(p, 20.0, spacing=(10.0, 1.0))


def test_the_decoder_refuses_the_sparse_method_on_a_periodic_head_naming_the_axes():
    from uanb.sim.rlbench.geometry import ROTATION_GRID

    z = np.random.default_rng(1).normal(size=ROTATION_GRID.shape).astype(np.float32)
    with pytest.raises(ValueError, match=r"axes \(0,\) are periodic"):
        Decoder(sparse(10.0, calibrated=False)).choose("rot_z", z, ROTATION_GRID)


# ----------------------------------------------------------------------------- σ too large
@pytest.mark.parametrize("sigma", [1e300, 1e18, 1e12, 22.0])
def test_gaussian_refuses_a_sigma_whose_default_kernel_is_larger_than_the_grid(sigma: float):
    p = two_modes((8, 8))
    with pytest.raises(ValueError, match=r"sigma = .* in cells .*Accepted: a finite sigma > 0 of at most 21.33+ cells"):
        gaussian_blur(p, sigma)
    metres = Grid.of(p.shape, spacing=0.01, units="m")
    with pytest.raises(ValueError, match=r"sigma = .* in the grid's units \(m;.*at most 21.3333 cells, 0.213333 in"):
        gaussian_select(p, sigma, grid=metres)


def test_gaussian_accepts_every_sigma_up_to_the_grid_bound_and_any_sigma_with_a_radius():
    p = two_modes((8, 8))  # 64 cells: the default kernel may reach 64 cells, σ ≤ 64 / 3
    assert gaussian_blur(p, 21.0).shape == p.shape
    with pytest.raises(ValueError, match="sigma"):
        gaussian_blur(p, 22.0)
    with pytest.raises(ValueError, match=r"sigma = 22.0 in cells .* is 22 cells on axis 1"):
        gaussian_blur(p, (1.0, 22.0))
    # with radius given the kernel's size is the radius: a huge σ is a box
    np.testing.assert_allclose(gaussian_weights(1e300, 1), [1 / 3, 1 / 3, 1 / 3])
    assert gaussian_select(p, 1e300, radius=1) == gaussian_select(p, 1e9, radius=1)


# ----------------------------------------------------------------------------- τ and σ types
TAU_ENTRY_POINTS: dict[str, Callable[[Any], Any]] = {
    "neighbourhood_sum": lambda tau: neighbourhood_sum(two_modes(), tau),
    "ua_select": lambda tau: ua_select(two_modes(), tau),
    "ua_select, channel axis": lambda tau: ua_select(two_modes((3, 12, 10)), tau, channel_axis=True),
    "sparse_search": lambda tau: sparse_search(two_modes(), tau),
    "ua_sparse_select": lambda tau: ua_sparse_select(two_modes(), tau),
    "neighbourhood_offsets": lambda tau: neighbourhood_offsets((12, 10), tau),
}
SIGMA_ENTRY_POINTS: dict[str, Callable[[Any], Any]] = {
    "gaussian_blur": lambda sigma: gaussian_blur(two_modes(), sigma),
    "gaussian_select": lambda sigma: gaussian_select(two_modes(), sigma),
    "gaussian_select, channel axis": lambda sigma: gaussian_select(two_modes((3, 12, 10)), sigma, channel_axis=True),
    "gaussian_weights": lambda sigma: gaussian_weights(sigma, 2),
}
NOT_REAL = ["5", "2.5", True, False, np.bool_(True), np.array(True), None, 2 + 0j, b"5", [2.0]]


@pytest.mark.parametrize("value", NOT_REAL, ids=repr)
@pytest.mark.parametrize("entry", sorted(TAU_ENTRY_POINTS))
def test_every_tau_entry_point_refuses_a_tau_that_is_not_a_real_number(entry: str, value: Any):
    with pytest.raises(ValueError, match=r"tau must be a finite real number > 0 in cells"):
        TAU_ENTRY_POINTS[entry](value)


@pytest.mark.parametrize("value", NOT_REAL[:-1], ids=repr)  # a list of σ is one per axis
@pytest.mark.parametrize("entry", sorted(SIGMA_ENTRY_POINTS))
def test_every_sigma_entry_point_refuses_a_sigma_that_is_not_a_real_number(entry: str, value: Any):
    with pytest.raises(ValueError, match=r"sigma must be a finite real number > 0 in cells"):
        SIGMA_ENTRY_POINTS[entry](value)


def test_a_per_axis_sigma_refuses_each_entry_that_is_not_a_real_number_naming_it():
    with pytest.raises(ValueError, match=r"sigma\[1\] must be a finite real number > 0 in cells.*'2'"):
        gaussian_blur(two_modes(), (1.0, "2"))
    with pytest.raises(ValueError, match=r"sigma\[0\] must be a finite real number > 0"):
        gaussian_blur(two_modes(), [True, 1.0])


def test_the_refusal_names_the_grid_units_tau_is_read_in():
    p = two_modes()
    grid = Grid.of(p.shape, spacing=0.01, units="m")
    with pytest.raises(ValueError, match=r"tau must be a finite real number > 0 in the grid's units \(m;"):
        ua_select(p, "0.02", grid=grid)
    with pytest.raises(ValueError, match=r"tau .* in the units of spacing \(0.01\)"):
        ua_sparse_select(p, True, spacing=0.01)
    with pytest.raises(ValueError, match=r"sigma .* in the grid's units \(m;"):
        gaussian_blur(p, "0.02", grid=grid)


@pytest.mark.parametrize("value", [2, 2.0, np.float32(2.0), np.int64(2), np.array(2.0)], ids=repr)
def test_real_scalars_and_0d_arrays_of_numpy_python_and_torch_are_accepted_as_tau_and_sigma(value: Any):
    p = two_modes()
    assert ua_select(p, value) == ua_select(p, 2.0)
    assert ua_sparse_select(p, value) == ua_sparse_select(p, 2.0)
    np.testing.assert_array_equal(gaussian_blur(p, value), gaussian_blur(p, 2.0))
    assert ua_select(p, torch.tensor(2.0)) == ua_select(p, 2.0)  # a 0-d tensor holds one real number


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, 10**400])
def test_tau_that_is_not_finite_and_positive_is_still_refused(value: float):
    with pytest.raises(ValueError, match="tau must be a finite real number > 0"):
        ua_select(two_modes(), value)


# ----------------------------------------------------------------------------- NaN logits
@pytest.mark.parametrize("method", [ua(2.0, calibrated=False), gaussian(1.0, calibrated=False),
                                    sparse(2.0, calibrated=False, search_size=6, search_step=1),
                                    sparse(2.0, divide_probabilities=True, search_size=6, search_step=1)],
                         ids=["ua", "gaussian", "sparse", "sparse-divided"])
def test_the_decoder_names_the_head_whose_logits_hold_nan(method):
    z = np.zeros((12, 10), np.float32)
    z[3, 4] = np.nan
    with pytest.raises(ValueError, match=r"logits of head 'pick' contain NaN or inf values \(1 NaN of 120"):
        Decoder(method, {"pick": 2.0}).choose("pick", z, Grid.of(z.shape))


def test_the_decoder_names_the_head_whose_probabilities_it_is_asked_for():
    z = torch.zeros((12, 10))
    z[0, 0] = float("nan")
    with pytest.raises(ValueError, match=r"logits of head 'place' contain NaN"):
        Decoder(ua(2.0, calibrated=False)).probabilities("place", z, Grid.of(z.shape))


def calibration_set(rows: int, actions: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Logits and labels drawn from softmax(logits): a fit that finds T near 1, no bound warning."""
    rng = np.random.default_rng(seed)
    z = 2.0 * rng.normal(size=(rows, actions))
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    return z, np.array([rng.choice(actions, p=row) for row in p])


def fitted_calibration() -> PolicyCalibration:
    return PolicyCalibration("ckpt", "task", 200).fit({"pick": calibration_set(200, 6, 2)})


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("kind", ["numpy", "torch"])
def test_policy_calibration_transform_refuses_non_finite_logits_naming_the_head(kind: str, bad: float):
    z = np.zeros((3, 6), np.float32)
    z[1, 2] = bad
    logits = torch.from_numpy(z) if kind == "torch" else z
    with pytest.raises(ValueError, match=r"logits of head 'pick' contain NaN or inf values"):
        fitted_calibration().transform("pick", logits)


@pytest.mark.parametrize("kind", ["numpy", "torch"])
def test_apply_temperature_refuses_nan_logits_from_numpy_and_torch_alike(kind: str):
    z = np.zeros((2, 5), np.float32)
    z[0, 0] = np.nan
    logits = torch.from_numpy(z) if kind == "torch" else z
    with pytest.raises(ValueError, match=r"^logits contain NaN or inf values \(1 NaN of 10 values\)"):
        apply_temperature(logits, 1.5)
    with pytest.raises(ValueError, match=r"logits of head 'rot_x' contain NaN"):
        divide_probabilities(logits, 1.5, head="rot_x")


def test_apply_temperature_leaves_finite_torch_logits_as_before():
    z = torch.tensor([[0.0, 1.0, 2.0], [3.0, 3.0, 3.0]])
    out = apply_temperature(z, 2.0)
    assert isinstance(out, torch.Tensor)
    np.testing.assert_allclose(out.numpy(), apply_temperature(z.numpy(), 2.0), rtol=1e-6)


# ----------------------------------------------------------------------------- empty batches
EMPTY_BATCHES = [(np.zeros((0, 5)), 1), (np.zeros((0, 4, 4)), 2), (np.zeros((0, 4, 4)), 1),
                 (np.zeros((2, 0, 4, 4)), 2)]


@pytest.mark.parametrize(("logits", "event_ndim"), EMPTY_BATCHES, ids=lambda v: str(getattr(v, "shape", v)))
@pytest.mark.parametrize("kind", ["numpy", "torch"])
def test_apply_temperature_refuses_an_empty_batch_saying_so(kind: str, logits: np.ndarray, event_ndim: int):
    x = torch.from_numpy(logits) if kind == "torch" else logits
    with pytest.raises(ValueError, match=r"the batch is empty"):
        apply_temperature(x, 2.0, event_ndim)


def test_temperature_scaler_and_policy_calibration_refuse_an_empty_batch():
    scaler = TemperatureScaler().fit(*calibration_set(200, 5, 3))
    with pytest.raises(ValueError, match=r"the batch is empty"):
        scaler.transform(np.zeros((0, 5)))
    with pytest.raises(ValueError, match=r"the batch is empty"):
        scaler.fit_.apply(torch.zeros((0, 5)))
    with pytest.raises(ValueError, match=r"logits of head 'pick': the batch is empty"):
        fitted_calibration().transform("pick", np.zeros((0, 6)))


@pytest.mark.parametrize("shape", [(3, 0), (0,), (2, 4, 0)])
def test_apply_temperature_refuses_an_empty_action_grid(shape: tuple[int, ...]):
    with pytest.raises(ValueError, match=r"the action grid is empty"):
        apply_temperature(np.zeros(shape), 1.0, 1)
