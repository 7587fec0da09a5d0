"""τ and σ in a grid's units: every selector converts them to cells through the grid, once."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uanb.evaluate import Decoder, gaussian, sparse, ua
from uanb.geometry import Grid
from uanb.selection import (
    gaussian_blur,
    gaussian_select,
    greedy,
    neighbourhood_offsets,
    neighbourhood_sum,
    sparse_search,
    ua_select,
    ua_sparse_select,
)

PIXEL = 0.003125  # CLIPort's pixel, metres


def spike_and_blob(shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    """Probabilities with a one-cell spike (the greedy action) and a broad blob holding more mass."""
    rng = np.random.default_rng(seed)
    z = 0.3 * rng.standard_normal(shape)
    grids = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    centre = [0.65 * n for n in shape]
    z += 5.0 * np.exp(-sum((g - c) ** 2 for g, c in zip(grids, centre)) / (2 * 3.0**2))
    z[tuple(int(0.2 * n) for n in shape)] = 7.0
    p = np.exp(z - z.max())
    return p / p.sum()


SELECT = {
    "ua": lambda p, length, **kw: ua_select(p, length, **kw),
    "sparse": lambda p, length, **kw: ua_sparse_select(p, length, search_size=60, search_step=1, **kw),
    "gaussian": lambda p, length, **kw: gaussian_select(p, length, **kw),
}


@pytest.mark.parametrize("selector", sorted(SELECT))
@pytest.mark.parametrize("spacing", [PIXEL, 0.5, 10.0])
@pytest.mark.parametrize("cells", [2.0, 3.2, 5.0])
def test_a_length_in_grid_units_chooses_as_the_same_length_in_cells_on_a_unit_grid(selector, spacing, cells):
    p = spike_and_blob((48, 40))
    grid = Grid.of(p.shape, spacing=spacing, units="m")
    want = SELECT[selector](p, cells)
    assert SELECT[selector](p, cells * spacing, grid=grid) == want
    assert SELECT[selector](p, cells * spacing, spacing=spacing) == want


def test_one_centimetre_on_pixels_of_3125_micrometres_is_3_2_cells():
    grid = Grid.of((320, 160), spacing=PIXEL, units="m")
    assert grid.cells(0.01) == pytest.approx((3.2, 3.2), rel=1e-12)
    np.testing.assert_array_equal(neighbourhood_offsets((15, 15), 0.01, spacing=PIXEL),
                                  neighbourhood_offsets((15, 15), 3.2))
    p = spike_and_blob((64, 48), seed=3)
    small = Grid.of(p.shape, spacing=PIXEL, units="m")
    assert ua_select(p, 0.01, grid=small) == ua_select(p, 3.2) != greedy(p)
    assert ua_sparse_select(p, 0.01, grid=small) == ua_sparse_select(p, 3.2)
    assert gaussian_select(p, 0.01, grid=small) == gaussian_select(p, 3.2) != greedy(p)
    np.testing.assert_allclose(gaussian_blur(p, 0.01, grid=small), gaussian_blur(p, 3.2), rtol=1e-12)
    np.testing.assert_allclose(neighbourhood_sum(p, 0.01, grid=small), neighbourhood_sum(p, 3.2), rtol=1e-12)


def test_sigma_per_axis_in_grid_units_is_divided_by_each_axis_spacing():
    p = spike_and_blob((36, 30))
    grid = Grid.of(p.shape, spacing=(10.0, 0.5), periodic=(True, False), units=("deg", "m"))
    np.testing.assert_allclose(gaussian_blur(p, (20.0, 1.5), grid=grid),
                               gaussian_blur(p, (2.0, 3.0), periodic=(True, False)), rtol=1e-12)
    np.testing.assert_allclose(gaussian_blur(p, 20.0, grid=grid),
                               gaussian_blur(p, (2.0, 40.0), periodic=(True, False)), rtol=1e-12)


def test_sparse_scores_on_an_anisotropic_grid_count_the_kept_mass_within_tau_in_grid_units():
    p = spike_and_blob((30, 40, 40), seed=5)
    spacing = np.array([0.02, 0.01, 0.01])
    tau = 0.035
    search = sparse_search(p, tau, search_size=16, search_step=2, spacing=tuple(spacing))
    coords = np.stack(np.unravel_index(search.kept, p.shape), axis=1)
    d = np.sqrt((((search.candidates[:, None, :] - coords[None, :, :]) * spacing) ** 2).sum(axis=-1))
    want = (d < tau * (1 - 1e-9)) @ p.reshape(-1)[search.kept].astype(np.float64)
    np.testing.assert_allclose(search.scores, want, rtol=1e-12, atol=1e-15)
    assert not search.fell_back
    assert search.choice == tuple(int(v) for v in search.candidates[int(np.argmax(want))])


def test_sparse_leaves_out_a_kept_cell_exactly_tau_away_in_grid_units():
    # 0.14 m on 2 cm voxels is 7.000000000000001 cells in floating point; d = τ is outside (d < τ)
    assert 0.14 / 0.02 > 7
    p = np.full((40, 40, 40), 1e-12)
    p[20, 20, 20], p[27, 20, 20] = 0.5, 0.4
    p /= p.sum()
    grid = Grid.of(p.shape, spacing=0.02, units="m")
    in_grid, in_cells = sparse_search(p, 0.14, search_step=1, grid=grid), sparse_search(p, 7.0, search_step=1)
    np.testing.assert_array_equal(in_grid.scores, in_cells.scores)
    for cell in [(20, 20, 20), (27, 20, 20)]:  # each counts itself, not the other, 7 voxels away
        at = np.all(in_grid.candidates == cell, axis=1)
        assert in_grid.scores[at].tolist() == [p[cell]]


@pytest.mark.parametrize("call", [
    lambda g: g.cells(0.0), lambda g: g.cells(-1.0), lambda g: g.cells(math.nan), lambda g: g.cells(math.inf),
    lambda g: g.cells("far"), lambda g: g.cells((1.0, 2.0, 3.0)),
])
def test_cells_refuses_a_length_that_is_not_one_positive_finite_value_per_axis(call):
    with pytest.raises(ValueError, match="tau"):
        call(Grid.of((8, 8), spacing=0.5))


def test_cells_refuses_a_length_that_overflows_or_underflows_in_cells():
    with pytest.raises(ValueError, match="overflows"):
        Grid.of((8,), spacing=1e-10).cells(1e308)
    with pytest.raises(ValueError, match="sigma.*underflows"):
        Grid.of((8,), spacing=1e300).cells(1e-300, "sigma")
    assert Grid.of((8,)).cells(2.5) == (2.5,)  # unit spacing: the length itself


@pytest.mark.parametrize("selector", sorted(SELECT))
def test_a_grid_with_spacing_or_periodic_as_well_is_refused(selector):
    p = spike_and_blob((12, 10))
    grid = Grid.of(p.shape, spacing=0.5)
    with pytest.raises(TypeError, match="not both"):
        SELECT[selector](p, 1.0, grid=grid, spacing=0.5)
    with pytest.raises(ValueError, match="does not match"):
        SELECT[selector](p, 1.0, grid=Grid.of((10, 12), spacing=0.5))
    with pytest.raises(TypeError, match="Grid"):
        SELECT[selector](p, 1.0, grid=(12, 10))


@pytest.mark.parametrize("method", [ua(0.01, calibrated=False), gaussian(0.01, calibrated=False),
                                    sparse(0.01, calibrated=False, search_size=64, search_step=1)],
                         ids=["ua", "gaussian", "sparse"])
def test_the_decoder_gives_every_selector_the_heads_grid(method):
    # τ = σ = 1 cm is 3.2 pixels: the blob wins; read as 0.01 cells it would be the spike (greedy)
    p = spike_and_blob((64, 48), seed=3)
    logits = np.log(p)
    grid = Grid.of(p.shape, spacing=PIXEL, units="m")
    choice = Decoder(method).choose("pick", logits, grid)
    probs = np.exp(logits - logits.max())
    probs /= probs.sum()
    in_cells = {"ua": lambda: ua_select(probs, 3.2),
                "gaussian": lambda: gaussian_select(probs, 3.2),
                "sparse": lambda: ua_sparse_select(probs, 3.2, search_size=64, search_step=1)}[method.selector]
    assert choice.index == in_cells()
    assert choice.index != choice.greedy_index == greedy(p)
