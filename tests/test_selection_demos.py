"""The teaching computations of notebook 02 show what they claim to show."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uanb import selection as sel
from uanb.teaching import selection_demos as demos


@pytest.fixture(scope="module")
def toy():
    return demos.toy_heatmap(np.random.default_rng(0))


def ua_at(logits, t, tau=demos.TOY_TAU, **kw):
    return sel.ua_select(demos.softmax_grid(logits, t), tau, **kw)


@pytest.mark.parametrize("seed", range(5))
def test_greedy_picks_the_spike_and_ua_the_object_centre_on_the_toy_heatmap(seed):
    toy = demos.toy_heatmap(np.random.default_rng(seed))
    p = demos.softmax_grid(toy.logits, 1.0)
    assert sel.greedy(p) == toy.spike
    assert demos.distance(sel.ua_select(p, demos.TOY_TAU), toy.object_centre) <= 1.0
    s = sel.neighbourhood_sum(p, demos.TOY_TAU)
    assert s[toy.object_centre] > 3 * s[toy.spike]


def test_the_toy_spike_is_the_single_largest_logit_by_the_gap(toy):
    z = np.sort(toy.logits.ravel())
    assert z[-1] - z[-2] == pytest.approx(demos.TOY_SPIKE_GAP)
    assert np.unravel_index(np.argmax(toy.logits), toy.logits.shape) == toy.spike


@pytest.mark.parametrize("seed", range(3))
def test_ua_becomes_greedy_as_the_temperature_goes_to_zero(seed):
    toy = demos.toy_heatmap(np.random.default_rng(seed))
    for t in (0.1, 0.05, 0.01):
        assert ua_at(toy.logits, t) == toy.spike
    assert ua_at(demos.edge_heatmap(), 0.01, demos.EDGE_TAU) == (0, demos.EDGE_COLUMN)


def test_greedy_never_depends_on_the_temperature(toy):
    assert {sel.greedy(demos.softmax_grid(toy.logits, t)) for t in np.geomspace(0.01, 1e4, 25)} == {toy.spike}


def test_greedy_temperature_limit_is_where_ua_stops_returning_greedy(toy):
    t_star = demos.greedy_temperature_limit(toy.logits, demos.TOY_TAU)
    assert 0.1 < t_star < 0.3
    # within a few per cent of T* round-off decides and the choice may flicker; outside, it does not
    assert all(ua_at(toy.logits, t) == toy.spike for t in np.geomspace(0.01, 0.9 * t_star, 60))
    assert ua_at(toy.logits, 1.2 * t_star) != toy.spike


def test_greedy_temperature_limit_matches_the_float64_resolution_estimate(toy):
    # T* ≈ Δ / ln(K / ε): the neighbours' mass drops below the float64 resolution of p̃(spike)
    r, c = toy.spike
    block = np.sort(toy.logits[r - 2:r + 3, c - 2:c + 3].ravel())
    estimate = (block[-1] - block[-2]) / math.log(25 / np.finfo(float).eps)
    assert demos.greedy_temperature_limit(toy.logits, demos.TOY_TAU) == pytest.approx(estimate, rel=0.1)


def test_greedy_temperature_limit_refuses_a_scan_that_starts_above_the_switch(toy):
    with pytest.raises(ValueError, match="lower `low`"):
        demos.greedy_temperature_limit(toy.logits, demos.TOY_TAU, low=1.0)


def test_the_switch_to_the_object_is_a_crossing_point(toy):
    t = demos.temperature_where_choice_becomes(toy.logits, demos.TOY_TAU, toy.object_centre, 0.2, 2.0)
    assert ua_at(toy.logits, t) == toy.object_centre
    assert ua_at(toy.logits, t * (1 - 1e-5)) != toy.object_centre
    with pytest.raises(ValueError):
        demos.temperature_where_choice_becomes(toy.logits, demos.TOY_TAU, toy.object_centre, 1.0, 2.0)


@pytest.mark.parametrize("metric", ["l2", "linf", "l1"])
def test_large_temperature_limit_is_what_ua_chooses_at_a_huge_temperature(toy, metric):
    for logits, tau in ((toy.logits, demos.TOY_TAU), (demos.edge_heatmap(), demos.EDGE_TAU)):
        predicted = demos.large_temperature_choice(logits, tau, metric)
        assert ua_at(logits, 1e5, tau, metric=metric) == predicted


def test_as_temperature_grows_border_cells_lose_and_ua_moves_to_the_first_full_row():
    edge = demos.edge_heatmap()
    full_row = demos.first_full_row(edge.shape, demos.EDGE_TAU)
    assert full_row == 4  # the open L2 ball of radius 5 reaches 4 cells
    rows = [c[0] for c in demos.choices_against_temperature(edge, np.geomspace(0.01, 1e4, 30), demos.EDGE_TAU)]
    assert rows[0] == 0 and rows[-1] == full_row
    assert rows == sorted(rows), "the choice walks inward monotonically"
    assert demos.large_temperature_choice(edge, demos.EDGE_TAU) == (full_row, demos.EDGE_COLUMN)


def test_border_cells_have_fewer_neighbours():
    counts = demos.neighbour_counts((20, 20), 3.0)
    full = len(sel.neighbourhood_offsets((20, 20), 3.0))
    assert counts.max() == full == counts[10, 10]
    assert counts[0, 0] < counts[0, 10] < full
    assert counts[0, 0] == 9  # a quarter of the 5 × 5 box (the open ball of radius 3), rounded up


def test_rotation_example_wrap_around_keeps_the_seam_cluster_and_zero_padding_splits_it():
    p = demos.rotation_example()
    assert p.sum() == pytest.approx(1.0) and p.min() > 0
    assert sel.greedy(p) == (36,)
    assert sel.gaussian_select(p, 3, 1) == (36,)  # RVT: zero padding
    assert sel.gaussian_select(p, 3, 1, periodic=True)[0] in (70, 71, 0, 1)
    assert sel.ua_select(p, 2, periodic=True)[0] in (70, 71, 0, 1)
    assert sel.ua_select(p, 2, periodic=False) == (36,)


@pytest.fixture(scope="module")
def peract_logits():
    return demos.authors_example_logits(np.random.default_rng(3))


def test_authors_probability_division_is_nearly_flat_over_a_million_voxels(peract_logits):
    for t in (1.0, 2.6, 6.9):
        p = demos.authors_peract_probs(peract_logits, t)
        assert p.size == 10**6 and p.sum() == pytest.approx(1.0)
        assert p.max() / p.min() <= math.exp(1 / t) * (1 + 1e-12)
        top = np.sort(p.ravel())[::-1][:4000].sum()
        assert top == pytest.approx(4000 / p.size, rel=0.01)
    paper = demos.softmax_grid(peract_logits, 2.6)
    assert np.sort(paper.ravel())[::-1][:4000].sum() > 2 * 4000 / paper.size


def test_authors_sparse_scores_are_counts_of_kept_voxels_whatever_the_temperature(peract_logits):
    choices = set()
    for t in (1.0, 2.6, 6.9):
        search = sel.sparse_search(demos.authors_peract_probs(peract_logits, t), 5.0)
        counts = demos.kept_counts(search, peract_logits.shape, 5.0)
        assert np.corrcoef(counts, search.scores)[0, 1] > 0.9999
        at_choice = counts[np.all(search.candidates == search.choice, axis=1)]
        assert at_choice.tolist() == [counts.max()]
        choices.add(search.choice)
    assert len(choices) == 1, "the authors' variant should hardly depend on T"
    paper = {sel.ua_sparse_select(demos.softmax_grid(peract_logits, t), 5.0) for t in (1.0, 2.6, 6.9)}
    assert len(paper) > 1, "dividing the logits makes the choice depend on T"


def test_kept_counts_match_a_direct_count():
    p = demos.blob_grid((24, 24, 24), np.random.default_rng(1))
    search = sel.sparse_search(p, 3.5, k=300, search_size=8)
    coords = np.stack(np.unravel_index(search.kept, p.shape), axis=1)
    d2 = ((search.candidates[:, None, :] - coords[None, :, :]) ** 2).sum(axis=-1)
    assert np.array_equal(demos.kept_counts(search, p.shape, 3.5), (d2 < 3.5**2).sum(axis=1))


def test_blob_grid_is_a_float32_distribution():
    p = demos.blob_grid((10, 12, 14), np.random.default_rng(0))
    assert p.dtype == np.float32 and p.shape == (10, 12, 14)
    assert float(p.sum(dtype=np.float64)) == pytest.approx(1.0, rel=1e-5)


def test_time_selectors_times_every_method_and_the_brute_force_only_on_small_grids():
    rows = demos.time_selectors([4, 6], repeats=1, brute_force_max_cells=100, rng=np.random.default_rng(0), tau=1.5)
    methods = {(r["side"], r["method"]) for r in rows}
    assert (4, "brute force, O(|A|²)") in methods and (6, "brute force, O(|A|²)") not in methods
    assert {m for _, m in methods} == set(demos.SPEED_METHODS)
    assert all(r["seconds"] > 0 and r["cells"] == r["side"] ** 3 for r in rows)
    exact_kinds = ("brute force, O(|A|²)", "Algorithm 1, full sum (FFT)", "Algorithm 1, exact (uanb)")
    assert all(r["agrees"] for r in rows if r["method"] in exact_kinds)


def test_figures_of_the_notebook_are_drawn(toy):
    import matplotlib

    matplotlib.use("Agg")
    from uanb.plots import selection as ps

    p = demos.softmax_grid(toy.logits, 1.0)
    figs = [
        ps.toy_selection_figure(toy.logits, 1.0, demos.TOY_TAU),
        ps.tau_temperature_grid(toy.logits, [1.5, 3.0], [0.3, 1.0]),
        ps.rvt_gaussian_figure(p, demos.rotation_example()),
        ps.neighbourhood_stencils_figure({"l2": sel.neighbourhood_offsets((11, 11), 5)}),
    ]
    for fig in figs:
        assert fig.axes
    toy_panels = figs[0].axes
    # greedy and UA are marked on every panel at the cells the selectors return
    for ax in toy_panels:
        marks = {line.get_label(): (line.get_ydata()[0], line.get_xdata()[0]) for line in ax.lines}
        assert marks["greedy"] == toy.spike and marks["UA (Algorithm 1)"] == toy.object_centre
    import matplotlib.pyplot as plt

    for fig in figs:
        plt.close(fig)


def test_ua_explorer_prints_the_note_and_returns_none_when_headless(toy, capsys, monkeypatch):
    from uanb import widgets

    monkeypatch.setenv("UANB_HEADLESS", "1")
    assert widgets.ua_explorer(toy.logits) is None
    assert "headless" in capsys.readouterr().out
