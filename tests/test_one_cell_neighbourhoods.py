"""A τ whose neighbourhood is the cell alone makes UA selection greedy by construction (τ = 2 cm
on 2 cm voxels with d < τ): every selector, the engine and the τ sweep refuse it, naming τ, the
grid step and ``closed``; only the committed arms that ran it replay."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uanb.evaluate import methods as m
from uanb.evaluate.decoding import COMMITTED_ONE_CELL_ARMS, check_neighbourhood, select
from uanb.geometry import Grid, OneCellNeighbourhoodError, check_not_one_cell
from uanb.heads.peract import GRIDS as PERACT_GRIDS
from uanb.selection import gaussian_select, greedy, ua_select, ua_sparse_select

REPO = Path(__file__).resolve().parents[1]
VOXELS = PERACT_GRIDS["translation"]  # 50³ cells of 2 cm


def _probs(shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    p = np.random.default_rng(seed).random(shape)
    return p / p.sum()


@pytest.mark.parametrize("selector", [
    lambda p: ua_select(p, 0.02, grid=VOXELS),
    lambda p: ua_select(p, 0.019, grid=VOXELS, closed=True),
    lambda p: ua_sparse_select(p, 0.02, grid=VOXELS),
])
def test_every_neighbourhood_selector_refuses_a_one_cell_tau_naming_tau_step_and_closed(selector):
    with pytest.raises(OneCellNeighbourhoodError) as err:
        selector(_probs(VOXELS.shape))
    text = str(err.value)
    assert "one-cell neighbourhood" in text and "0.02 m" in text and "closed=" in text and "Accepted: tau >" in text


def test_the_first_real_neighbourhood_is_accepted_and_moves_off_the_argmax_somewhere():
    p = _probs(VOXELS.shape)
    assert ua_select(p, 0.02, grid=VOXELS, closed=True) is not None  # the voxel and its six face neighbours
    assert ua_select(p, 0.021, grid=VOXELS) != greedy(p)  # noise: the best 7-cell sum is not the argmax's
    assert ua_sparse_select(p, 0.03, grid=VOXELS) is not None


def test_allow_one_cell_replays_the_argmax_and_says_so_nowhere_else():
    p = _probs(VOXELS.shape, 1)
    assert ua_select(p, 0.02, grid=VOXELS, allow_one_cell=True) == greedy(p)


def test_gaussian_selector_refuses_an_impulse_kernel_but_not_a_real_one():
    p = _probs((20, 20))
    with pytest.raises(ValueError, match="one-cell kernel"):
        gaussian_select(p, 3.0, radius=0)
    with pytest.raises(ValueError, match="one-cell kernel"):
        gaussian_select(p, 1e-3, radius=2)  # every w(j ≠ 0) underflows: the unit impulse
    assert gaussian_select(p, 3.0, radius=1) is not None  # RVT's 3×3 kernel


def test_a_grid_of_one_cell_and_a_fine_axis_are_not_one_cell_neighbourhoods():
    check_not_one_cell(Grid((1, 1)), 0.5, closed=False)  # nothing else to reach
    check_not_one_cell(Grid((10, 10), spacing=(1.0, 0.1)), 0.5, closed=False)  # 0.1 is within 0.5


def test_the_engine_refuses_a_new_one_cell_method_and_replays_only_the_committed_ones():
    p = _probs(VOXELS.shape)
    new = m.ua(0.02, calibrated=True, heads=("translation",), name="exact_new")
    with pytest.raises(ValueError, match="method 'exact_new' on head 'translation'.*one-cell"):
        check_neighbourhood(new, "translation", VOXELS)
    with pytest.raises(ValueError, match="one-cell"):
        select(new, p, VOXELS)
    plan = json.loads((REPO / "figures" / "paper" / "05_preregistration.json").read_text())["plan"]
    committed = [m.Method.from_dict(d) for d in plan["methods"]]
    one_cell = set()
    for method in committed:
        try:
            check_not_one_cell(VOXELS, float(method.tau), method.closed) if method.tau else None
        except OneCellNeighbourhoodError:
            one_cell.add(method.id)
    assert len(one_cell) == 3 and one_cell <= COMMITTED_ONE_CELL_ARMS  # exact_T1, exact_cal, authors_division
    # and the committed sweeps' methods at 2 cm (05 and 06 swept τ ∈ {2, …, 6} cm): nothing else
    from dataclasses import replace

    from uanb.selection.multiview import MultiViewGrid
    from uanb.studies.keyframe import peract, rvt
    from uanb.studies.pipeline import sweep_method

    swept = set()
    for family, prefix in ((peract.PERACT, "05"), (rvt.RVT, "06")):
        grid_cm = json.loads((REPO / "figures" / "paper" / f"{prefix}_study.json").read_text())["settings"]["taus_cm"]
        for v in family.swept_variants:
            for tau in grid_cm:
                method = replace(family.ua_method(v.name, tau), name=sweep_method(v.name, tau))
                grid = family.grids["translation"]
                grid = grid.candidates if isinstance(grid, MultiViewGrid) else grid
                if method.selector in ("ua", "sparse"):
                    try:
                        check_not_one_cell(grid, float(method.tau), method.closed and method.selector == "ua")
                    except OneCellNeighbourhoodError:
                        swept.add(method.id)
    assert one_cell | swept == COMMITTED_ONE_CELL_ARMS
    for method in committed:
        if method.id in COMMITTED_ONE_CELL_ARMS and method.selector == "ua":
            check_neighbourhood(method, "translation", VOXELS)
            assert select(method, p, VOXELS) == greedy(p)  # replayed as registered: the argmax


def test_the_sweep_refuses_a_one_cell_tau_before_any_episode(tmp_path: Path):
    """A new study's sweep (a variant the committed studies never ran) refuses τ = 2 cm on the
    voxels and on the RVT-style candidate points; the committed sweeps' own methods replay."""
    from dataclasses import replace

    from uanb.studies import pipeline
    from uanb.studies.keyframe.peract import PERACT
    from uanb.studies.keyframe.rvt import RVT
    from uanb.studies.pipeline import Variant

    def no_policy():
        raise AssertionError("the sweep started an episode")

    for family in (PERACT, RVT):
        new = replace(family, variants=(Variant("exact_new", True, ("translation",)),), primary_variant="exact_new",
                      ua_method=lambda v, tau, name=None, f=family: replace(f.ua_method("exact_cal", tau), name=v))
        with pytest.raises(ValueError, match="exact_new@2.*one-cell neighbourhood"):
            pipeline.sweep(new, no_policy, ["reach_target"], [11500], {}, tmp_path / family.name, taus=[2.0, 3.0],
                           workers=1, progress=False)
