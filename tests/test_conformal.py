"""Conformal action sets: scores, q̂ and sets against their definitions; coverage against its law."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy import stats

from uanb.calibration import apply_temperature
from uanb.conformal import (
    ConformalActionSets,
    aggregate_scores,
    aps_score,
    cell_scores,
    check_alpha,
    conformal_quantile,
    conformal_rank,
    coverage_law,
    covered_count_law,
    demonstration_scores,
    dilate,
    is_unambiguous,
    lac_score,
    n_components,
    neighbourhood_score,
    pooled_step_scores,
    prediction_sets,
    randomised_aps_score,
    scores_for,
    set_diameter,
    set_size,
)
from uanb.geometry import Grid

SCORE_KWARGS = {
    "lac": {},
    "aps": {},
    "aps_randomised": {"rng": True},
    "neighbourhood": {"tau": 1.5},
}


def textbook_rank(n: int, alpha: float) -> int:
    """⌈(n + 1)(1 − α)⌉ in exact rational arithmetic (α read as the decimal it was written as)."""
    return math.ceil((n + 1) * (1 - Fraction(str(alpha))))


def textbook_quantile(scores: np.ndarray, alpha: float) -> float:
    """The k-th smallest score as the empirical quantile at level k/n, numpy's ``method="lower"``.

    numpy's virtual index is (n − 1)·k/n = k − k/n, strictly between k − 1 and k for k < n, so
    "lower" gives the 0-based index k − 1 with a margin of 1/n against round-off. (``"higher"``
    at this level gives the (k + 1)-th smallest, one rank too many; ``"inverted_cdf"`` is the
    definition but rounds n · (k/n) above k for some n, e.g. k = 500, n = 999.)
    """
    n = len(scores)
    return float(np.quantile(scores, textbook_rank(n, alpha) / n, method="lower"))


def tied_maps(rng: np.random.Generator, n: int, shape: tuple[int, ...]) -> np.ndarray:
    """Maps with many exactly equal cells: small integer weights, normalised (ties by construction)."""
    w = rng.integers(0, 4, size=(n, *shape)).astype(np.float64)
    w.reshape(n, -1)[:, 0] += 1.0  # no all-zero map
    return w / w.reshape(n, -1).sum(axis=1).reshape((n,) + (1,) * len(shape))


def sample_experts(rng: np.random.Generator, maps: np.ndarray) -> np.ndarray:
    """Flat expert indices drawn from the maps themselves (a* ~ p)."""
    flat = maps.reshape(len(maps), -1)
    return np.array([rng.choice(flat.shape[1], p=row) for row in flat])


def brute_distance(a, b, grid: Grid, metric: str) -> float:
    d = []
    for ak, bk, n, s, p in zip(a, b, grid.shape, grid.spacing, grid.periodic):
        k = abs(ak - bk)
        d.append(s * (min(k, n - k) if p else k))
    d = np.array(d, dtype=np.float64)
    return float({"l2": np.sqrt((d**2).sum()), "l1": d.sum(), "linf": d.max()}[metric])


def demos_pool(seed: int, n_demos: int, steps: int, shape: tuple[int, ...], concentration: float = 0.3):
    """Exchangeable synthetic demonstrations: Dirichlet maps, experts drawn from each map."""
    rng = np.random.default_rng(seed)
    k = int(np.prod(shape))
    maps = [rng.dirichlet(np.full(k, concentration), size=steps).reshape(steps, *shape) for _ in range(n_demos)]
    return maps, [sample_experts(rng, m) for m in maps]


# --------------------------------------------------------------------------- the quantile
@pytest.mark.parametrize("n, alpha", [(n, a) for n in (1, 9, 10, 19, 57, 100, 999)
                                      for a in (0.05, 0.1, 0.2, 0.3, 0.5, 0.9) if a >= 1 / (n + 1)])
def test_quantile_is_the_kth_smallest_score_with_k_the_ceiling_of_n_plus_one_times_one_minus_alpha(n, alpha):
    s = np.random.default_rng(n).normal(size=n)
    k = textbook_rank(n, alpha)
    assert conformal_rank(n, alpha) == k
    assert conformal_quantile(s, alpha) == np.sort(s)[k - 1] == textbook_quantile(s, alpha)


@pytest.mark.parametrize("n, alpha", [(9, 0.09), (18, 0.05), (1, 0.4), (99, 0.0099)])
def test_alpha_below_one_over_n_plus_one_is_refused_naming_alpha_and_n(n, alpha):
    with pytest.raises(ValueError, match=rf"alpha = {alpha:g} is below 1/\(n \+ 1\).*n = {n} "):
        conformal_quantile(np.arange(n, dtype=float), alpha)
    with pytest.raises(ValueError, match="alpha"):
        ConformalActionSets(alpha=alpha).fit(*demos_pool(0, n, 1, (3,)))


@pytest.mark.parametrize("n, alpha", [(9, 0.1), (19, 0.05), (1, 0.5)])
def test_alpha_exactly_one_over_n_plus_one_is_accepted_with_q_the_largest_score(n, alpha):
    s = np.random.default_rng(1).random(n)
    assert check_alpha(alpha, n) == alpha and conformal_quantile(s, alpha) == s.max()


@pytest.mark.parametrize("alpha", [0.0, 1.0, -0.1, 1.5, float("nan"), "0.1", True])
def test_alpha_outside_the_open_unit_interval_is_refused(alpha):
    with pytest.raises(ValueError, match="alpha"):
        ConformalActionSets(alpha=alpha)


# --------------------------------------------------------------------------- the scores
@pytest.mark.parametrize("shape", [(7,), (3, 4), (2, 3, 3)])
def test_every_score_equals_its_brute_force_definition_on_maps_with_ties(shape):
    rng = np.random.default_rng(sum(shape))
    maps = tied_maps(rng, 25, shape)
    experts = rng.integers(0, int(np.prod(shape)), 25)
    flat = maps.reshape(25, -1)
    u = np.random.default_rng(7).random(25)  # the draws randomised APS takes from its own rng(7)
    lac, aps, aps_r = [], [], []
    for p, a, ui in zip(flat, experts, u):
        above = sum(x for x in p if x > p[a])  # M(a*): mass strictly more probable
        lac.append(1 - p[a])
        aps.append(above + p[a])
        aps_r.append(above + ui * p[a])
    assert np.allclose(lac_score(maps, experts), lac, rtol=0, atol=1e-12)
    assert np.allclose(aps_score(maps, experts), aps, rtol=0, atol=1e-12)
    assert np.allclose(randomised_aps_score(maps, experts, np.random.default_rng(7)), aps_r, rtol=0, atol=1e-12)
    index_rows = np.stack(np.unravel_index(experts, shape), axis=1)
    assert np.array_equal(aps_score(maps, index_rows), aps_score(maps, experts))


@pytest.mark.parametrize("metric", ["l2", "linf", "l1"])
@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("tau", [2.0, 2.3])
def test_neighbourhood_score_is_one_minus_the_mass_within_tau_on_a_spaced_periodic_grid(metric, closed, tau):
    # axis 0 wraps (10 bins of 0.5: at most 2.5 apart), axis 1 does not (5 cells of 2.0); τ = 2.0
    # is a distance that occurs (4 bins, or 1 cell), τ = 2.3 is none
    grid = Grid(shape=(10, 5), spacing=(0.5, 2.0), units=("deg", "m"), periodic=(True, False))
    rng = np.random.default_rng(3)
    maps = rng.dirichlet(np.ones(50), size=4).reshape(4, 10, 5)
    cells = list(itertools.product(range(10), range(5)))
    for i, p in enumerate(maps):
        for a in cells:
            d = [brute_distance(a, b, grid, metric) for b in cells]
            mass = sum(p[b] for b, db in zip(cells, d) if (db <= tau if closed else db < tau))
            expert = np.full(4, np.ravel_multi_index(a, grid.shape))
            got = neighbourhood_score(maps, expert, tau, grid=grid, metric=metric, closed=closed)[i]
            assert got == pytest.approx(1 - mass, abs=1e-12)


def test_neighbourhood_ball_wraps_across_the_seam_of_a_periodic_axis():
    grid = Grid(shape=(8,), spacing=(10.0,), units=("deg",), periodic=(True,))
    p = np.array([[0.4, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]])
    # τ = 15°: the ball of bin 0 is bins 7, 0, 1 (10° each way across the seam)
    assert neighbourhood_score(p, [0], 15.0, grid=grid)[0] == pytest.approx(0.0, abs=1e-12)
    assert neighbourhood_score(p, [1], 15.0, grid=grid)[0] == pytest.approx(0.5, abs=1e-12)
    flat = Grid(shape=(8,), spacing=(10.0,))
    assert neighbourhood_score(p, [0], 15.0, grid=flat)[0] == pytest.approx(0.5, abs=1e-12)


def test_aps_tied_cells_enter_a_set_together_and_sets_are_prefixes_of_the_greedy_order():
    rng = np.random.default_rng(11)
    maps = tied_maps(rng, 40, (4, 5))
    flat = maps.reshape(40, -1)
    for q in np.linspace(0.05, 1.0, 12):
        for score in ("aps", "aps_randomised"):
            masks = prediction_sets(maps, q, score, rng=np.random.default_rng(2)).reshape(40, -1)
            for p, m in zip(flat, masks):
                same = p[:, None] == p[None, :]
                assert not np.any(same & (m[:, None] != m[None, :])), "a tie group was split"
                more = p[:, None] > p[None, :]  # cell i more probable than cell j
                assert not np.any(more & m[None, :] & ~m[:, None]), "a set skipped a more probable cell"


@pytest.mark.parametrize("score", sorted(SCORE_KWARGS))
def test_expert_is_in_the_set_exactly_when_its_score_is_at_most_q(score):
    rng = np.random.default_rng(5)
    maps = tied_maps(rng, 60, (5, 6))
    experts = rng.integers(0, 30, 60)
    kw = dict(SCORE_KWARGS[score])
    with_rng = (lambda: {**kw, "rng": np.random.default_rng(9)}) if kw.pop("rng", False) else (lambda: kw)
    s = scores_for(maps, experts, score, **with_rng())
    for q in np.unique(s):  # q̂ equal to an expert's score: the boundary case of ≤
        masks = prediction_sets(maps, q, score, **with_rng()).reshape(60, -1)
        assert np.array_equal(masks[np.arange(60), experts], s <= q)


@pytest.mark.parametrize("score", sorted(SCORE_KWARGS))
def test_sets_grow_as_alpha_decreases(score):
    maps, experts = demos_pool(21, 60, 2, (6, 6))
    kw = dict(SCORE_KWARGS[score])
    kw.pop("rng", None)
    test_maps = np.concatenate(demos_pool(22, 10, 2, (6, 6))[0])
    previous, q_previous = None, -np.inf
    for alpha in (0.5, 0.3, 0.2, 0.1, 0.05, 1 / 61):
        rng = np.random.default_rng(4) if score == "aps_randomised" else None
        model = ConformalActionSets(alpha=alpha, score=score, rng=rng, **kw).fit(maps, experts)
        model.rng = np.random.default_rng(8) if rng is not None else None  # the same U for every α
        masks = model.predict_set(test_maps)
        assert model.quantile_ >= q_previous
        if previous is not None:
            assert np.all(masks | ~previous), f"the set at alpha={alpha} lost an action"
        previous, q_previous = masks, model.quantile_
    assert previous.sum() > 0


# --------------------------------------------------------------------------- set statistics
def test_a_set_across_the_seam_of_a_periodic_axis_is_one_piece():
    mask = np.zeros((8, 5), dtype=bool)
    mask[0, 2] = mask[7, 2] = True
    assert n_components(mask, Grid.of((8, 5), periodic=(True, False))) == 1
    assert n_components(mask, Grid.of((8, 5))) == 2
    assert n_components(mask.T, Grid.of((5, 8), periodic=(False, True))) == 1
    corner = np.zeros((4, 4), dtype=bool)
    corner[0, 0] = corner[3, 3] = True  # diagonal neighbours across both seams
    both = Grid.of((4, 4), periodic=True)
    assert n_components(corner, both) == 2
    assert n_components(corner, both, connectivity="full") == 1


def test_components_of_a_batch_are_counted_per_set():
    masks = np.zeros((3, 6, 6), dtype=bool)
    masks[0, 0, 0] = masks[0, 5, 5] = True  # two pieces
    masks[1, 2:4, 2:4] = True  # one piece
    assert n_components(masks, Grid.of((6, 6))).tolist() == [2, 1, 0]
    assert set_size(masks, Grid.of((6, 6))).tolist() == [2, 4, 0]


def test_diameter_is_the_largest_distance_in_the_grid_units():
    mask = np.zeros((6, 7), dtype=bool)
    mask[0, 0] = mask[3, 4] = True
    assert set_diameter(mask) == pytest.approx(5.0)
    assert set_diameter(mask, Grid.of((6, 7), spacing=(2.0, 0.5))) == pytest.approx(math.sqrt(36 + 4))
    assert set_diameter(mask, metric="linf") == pytest.approx(4.0)
    assert set_diameter(mask, metric="l1") == pytest.approx(7.0)
    ring = np.zeros(8, dtype=bool)
    ring[[0, 7]] = True
    assert set_diameter(ring, Grid.of((8,), spacing=10.0, periodic=True)) == pytest.approx(10.0)
    # on a periodic axis the farthest cell from bin 0 is its antipode 4, inside the piece 3..5
    arc = np.zeros(8, dtype=bool)
    arc[[0, 3, 4, 5]] = True
    assert set_diameter(arc, Grid.of((8,), spacing=10.0, periodic=True)) == pytest.approx(40.0)
    one = np.zeros((3, 3), dtype=bool)
    one[1, 1] = True
    assert set_diameter(one) == 0.0


@pytest.mark.parametrize("periodic", [(False, False), (True, False)])
def test_diameter_equals_the_brute_force_maximum_over_all_pairs(periodic):
    grid = Grid.of((7, 6), spacing=(1.5, 0.5), periodic=periodic)
    rng = np.random.default_rng(13)
    masks = rng.random((20, 7, 6)) < 0.3
    masks[0] = True  # a full rectangle: only its corners are far apart
    masks[1, 2:5, 1:5] = True
    for metric in ("l2", "linf", "l1"):
        got = set_diameter(masks, grid, metric=metric)
        for m, g in zip(masks, got):
            pts = list(zip(*np.nonzero(m)))
            want = max(brute_distance(a, b, grid, metric) for a in pts for b in pts) if pts else np.nan
            assert g == pytest.approx(want, nan_ok=True)


def test_dilation_joins_two_near_pieces_and_leaves_far_ones_apart():
    mask = np.zeros((5, 10), dtype=bool)
    mask[2, 2] = mask[2, 4] = True  # one cell apart
    mask[2, 9] = True  # far
    near = mask.copy()
    near[2, 9] = False
    assert n_components(near) == 2 and not is_unambiguous(near, 0)
    assert is_unambiguous(near, 1)
    assert dilate(near, 1)[2, 3] and dilate(near, 1).sum() == 5 + 5 - 1
    assert not is_unambiguous(mask, 1) and is_unambiguous(mask, 3)
    # the far cell and its seam neighbour are adjacent when the axis wraps
    wrap = Grid.of((5, 10), periodic=(False, True))
    edge = np.zeros((5, 10), dtype=bool)
    edge[1, 0] = edge[1, 9] = True
    assert is_unambiguous(edge, 0, wrap) and not is_unambiguous(edge, 0)
    assert dilate(edge, 1, wrap)[1, 8] and dilate(edge, 1, wrap)[1, 1]


def test_an_empty_set_is_ambiguous_with_no_piece_and_no_diameter():
    empty = np.zeros((4, 4), dtype=bool)
    assert not is_unambiguous(empty, 0) and not is_unambiguous(empty, 3)
    assert n_components(empty) == 0 and set_size(empty) == 0
    assert math.isnan(set_diameter(empty))


# --------------------------------------------------------------------------- aggregation
def test_a_demonstration_scores_as_its_worst_step():
    steps = [np.array([0.1, 0.5]), np.array([0.3]), np.array([0.2, 0.9, 0.4])]
    assert demonstration_scores(steps).tolist() == [0.5, 0.3, 0.9]
    assert aggregate_scores(steps).tolist() == [0.5, 0.3, 0.9]
    assert pooled_step_scores(steps).tolist() == [0.1, 0.5, 0.3, 0.2, 0.9, 0.4]
    assert aggregate_scores(steps, "step").tolist() == [0.1, 0.5, 0.3, 0.2, 0.9, 0.4]
    with pytest.raises(ValueError, match="aggregate must be one of"):
        aggregate_scores(steps, "episode")
    with pytest.raises(ValueError, match=r"step_scores\[1\] is empty"):
        demonstration_scores([[0.1], []])


def test_the_predictor_calibrates_on_per_demonstration_maxima_and_covers_whole_demonstrations():
    maps, experts = demos_pool(31, 40, 4, (5, 5))
    model = ConformalActionSets(alpha=0.2).fit(maps, experts)
    per_step = [scores_for(m, e, "lac") for m, e in zip(maps, experts)]
    assert np.array_equal(model.scores_, [s.max() for s in per_step])
    assert model.n_ == 40 and model.quantile_ == conformal_quantile([s.max() for s in per_step], 0.2)
    pooled = ConformalActionSets(alpha=0.2, aggregate="step").fit(maps, experts)
    assert pooled.n_ == 160 and np.array_equal(pooled.scores_, np.concatenate(per_step))
    test_maps, test_experts = demos_pool(32, 30, 4, (5, 5))
    diag = model.diagnostics(test_maps, test_experts)
    hits = [model.predict_set(m).reshape(4, -1)[np.arange(4), e] for m, e in zip(test_maps, test_experts)]
    assert diag.demo_coverage == np.mean([h.all() for h in hits])
    assert diag.step_coverage == np.mean(np.concatenate(hits))
    assert diag.demo_coverage < diag.step_coverage  # a demonstration needs all four steps


# --------------------------------------------------------------------------- validity
POOL_DEMOS, CAL, SPLITS = 200, 100, 300


@pytest.fixture(scope="module")
def pool_scores() -> dict[str, np.ndarray]:
    """Per-demonstration scores of a fixed pool of 200 exchangeable demonstrations (3 steps, 4×5)."""
    maps, experts = demos_pool(41, POOL_DEMOS, 3, (4, 5))
    grid = Grid.of((4, 5), spacing=(1.0, 1.0))
    out = {}
    for score, kw in SCORE_KWARGS.items():
        kw = {k: (np.random.default_rng(43) if k == "rng" else v) for k, v in kw.items()}
        steps = [scores_for(m, e, score, grid=grid, **kw) for m, e in zip(maps, experts)]
        out[score] = demonstration_scores(steps)
    return out


def covered_counts(scores: np.ndarray, alpha: float, seed: int) -> np.ndarray:
    """Test demonstrations covered, for SPLITS random calibration/test splits of the pool."""
    rng = np.random.default_rng(seed)
    out = np.empty(SPLITS, dtype=np.int64)
    for i in range(SPLITS):
        order = rng.permutation(scores.size)
        cal, test = scores[order[:CAL]], scores[order[CAL:]]
        out[i] = int(np.sum(test <= conformal_quantile(cal, alpha)))
    return out


def betabinom_chi_square(counts: np.ndarray, law, min_expected: float = 5.0) -> float:
    """p-value of a chi-square test of counts against a discrete law, adjacent bins merged until
    each expects at least ``min_expected`` (the tails go into the end bins)."""
    support = np.arange(law.args[0] + 1)
    expected = law.pmf(support) * counts.size
    observed = np.bincount(counts, minlength=support.size).astype(np.float64)
    bins_o, bins_e, o, e = [], [], 0.0, 0.0
    for ob, ex in zip(observed, expected):
        o, e = o + ob, e + ex
        if e >= min_expected:
            bins_o.append(o)
            bins_e.append(e)
            o, e = 0.0, 0.0
    bins_o[-1] += o
    bins_e[-1] += e
    return float(stats.chisquare(bins_o, np.array(bins_e) * sum(bins_o) / sum(bins_e)).pvalue)


@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.2])
@pytest.mark.parametrize("score", sorted(SCORE_KWARGS))
def test_coverage_over_random_splits_follows_the_beta_binomial_law(pool_scores, score, alpha):
    scores = pool_scores[score]
    assert np.unique(scores).size == scores.size  # continuous scores: the law is exact
    m = POOL_DEMOS - CAL
    counts = covered_counts(scores, alpha, seed=int(alpha * 1000) + len(score))
    law = covered_count_law(CAL, alpha, m)
    k = conformal_rank(CAL, alpha)
    sd_mean = math.sqrt(law.var() / SPLITS) / m
    assert counts.mean() / m >= 1 - alpha - 4 * sd_mean
    assert abs(counts.mean() / m - k / (CAL + 1)) <= 4 * sd_mean
    assert betabinom_chi_square(counts, law) > 1e-3


def test_pooling_steps_leaves_whole_demonstrations_under_covered():
    maps, experts = demos_pool(51, 200, 5, (4, 5))
    rng = np.random.default_rng(52)
    demo_cov = {"demonstration": [], "step": []}
    for _ in range(20):
        order = rng.permutation(200)
        cal, test = order[:100], order[100:]
        for agg in demo_cov:
            model = ConformalActionSets(alpha=0.1, aggregate=agg).fit([maps[i] for i in cal],
                                                                      [experts[i] for i in cal])
            demo_cov[agg].append(model.diagnostics([maps[i] for i in test], [experts[i] for i in test],
                                                   diameters=False).demo_coverage)
    assert np.mean(demo_cov["demonstration"]) >= 0.9 - 0.03
    assert np.mean(demo_cov["step"]) < 0.9 - 0.15


def test_coverage_law_has_mean_k_over_n_plus_one_and_matches_the_order_statistic_of_uniforms():
    for n, alpha in [(10, 0.1), (57, 0.05), (100, 0.2), (999, 0.1)]:
        k = textbook_rank(n, alpha)
        law = coverage_law(n, alpha)
        assert law.mean() == pytest.approx(k / (n + 1), rel=1e-12)
        assert 1 - alpha <= law.mean() < 1 - alpha + 1 / (n + 1)
        assert covered_count_law(n, alpha, 50).mean() == pytest.approx(50 * k / (n + 1), rel=1e-12)
    # the coverage of Uniform(0, 1) scores given q̂ is q̂ itself: its law must be Beta(k, n + 1 − k)
    rng = np.random.default_rng(61)
    qs = [conformal_quantile(rng.random(20), 0.1) for _ in range(2000)]
    assert stats.kstest(qs, coverage_law(20, 0.1).cdf).pvalue > 1e-3
    assert stats.kstest(qs, coverage_law(20, 0.2).cdf).pvalue < 1e-6  # the test tells laws apart


# --------------------------------------------------------------------------- the predictor
def test_fit_predict_and_diagnose_round_trip_on_a_grid():
    grid = Grid(shape=(6, 8), spacing=(0.5, 0.5), units=("m", "m"), periodic=(False, True))
    maps, experts = demos_pool(71, 50, 3, (6, 8))
    model = ConformalActionSets(alpha=0.1, score="neighbourhood", tau=0.75, grid=grid)
    assert not model.fitted
    assert model.fit(maps, experts) is model and model.fitted
    assert model.n_ == 50 and model.k_ == 46 and model.scores_.shape == (50,)
    test_maps, test_experts = demos_pool(72, 20, 3, (6, 8))
    masks = model.predict_set(np.concatenate(test_maps))
    assert masks.shape == (60, 6, 8) and masks.dtype == np.bool_
    want = cell_scores(np.concatenate(test_maps), "neighbourhood", tau=0.75, grid=grid) <= model.quantile_
    assert np.array_equal(masks, want)
    d = model.diagnostics(test_maps, test_experts, dilate_cells=1)
    size = masks.reshape(60, -1).sum(axis=1)
    assert d.n_demos == 20 and d.n_steps == 60 and d.dilate_cells == 1
    assert d.mean_set_size == pytest.approx(size.mean()) and d.median_set_size == np.median(size)
    assert d.mean_components == pytest.approx(np.mean(n_components(masks, grid)))
    assert d.fraction_unambiguous == pytest.approx(np.mean(is_unambiguous(masks, 1, grid)))
    assert d.mean_diameter == pytest.approx(np.nanmean(set_diameter(masks, grid)))
    law = coverage_law(50, 0.1)
    assert (d.law_mean, d.law_low, d.law_high) == pytest.approx((46 / 51, law.ppf(0.05), law.ppf(0.95)))
    assert d.law_low < d.law_mean < d.law_high


def test_with_a_temperature_logits_give_the_sets_of_their_tempered_probabilities():
    rng = np.random.default_rng(81)
    logits = [rng.normal(scale=3.0, size=(3, 5, 7)) for _ in range(30)]
    experts = [rng.integers(0, 35, 3) for _ in range(30)]
    probs = [apply_temperature(z, 2.5, event_ndim=2) for z in logits]
    test_logits = rng.normal(scale=3.0, size=(10, 5, 7))
    for score in ("lac", "aps"):
        from_logits = ConformalActionSets(alpha=0.2, score=score, temperature=2.5).fit(logits, experts)
        from_probs = ConformalActionSets(alpha=0.2, score=score).fit(probs, experts)
        assert from_logits.quantile_ == pytest.approx(from_probs.quantile_, abs=1e-12)
        assert np.array_equal(from_logits.predict_set(test_logits),
                              from_probs.predict_set(apply_temperature(test_logits, 2.5, event_ndim=2)))
        untempered = ConformalActionSets(alpha=0.2, score=score, temperature=1.0).fit(logits, experts)
        assert untempered.quantile_ != pytest.approx(from_logits.quantile_)
    torch = pytest.importorskip("torch", reason="torch is optional; the tensor input path needs it")
    as_tensors = ConformalActionSets(alpha=0.2, temperature=2.5).fit([torch.from_numpy(z) for z in logits], experts)
    assert as_tensors.quantile_ == pytest.approx(ConformalActionSets(alpha=0.2).fit(probs, experts).quantile_,
                                                 abs=1e-12)


def test_randomised_aps_needs_a_generator_and_replays_with_the_same_seed():
    maps, experts = demos_pool(91, 30, 2, (4, 4))
    with pytest.raises(ValueError, match="rng is required with score='aps_randomised'"):
        ConformalActionSets(score="aps_randomised")
    with pytest.raises(TypeError, match="numpy.random.Generator"):
        ConformalActionSets(score="aps_randomised", rng=0)
    a = ConformalActionSets(alpha=0.2, score="aps_randomised", rng=np.random.default_rng(5)).fit(maps, experts)
    b = ConformalActionSets(alpha=0.2, score="aps_randomised", rng=np.random.default_rng(5)).fit(maps, experts)
    assert a.quantile_ == b.quantile_ and np.array_equal(a.predict_set(maps[0]), b.predict_set(maps[0]))


def test_bad_input_is_refused_naming_the_argument():
    maps, experts = demos_pool(101, 12, 2, (3, 4))
    model = ConformalActionSets(alpha=0.2)
    with pytest.raises(RuntimeError, match="not fitted yet"):
        model.predict_set(maps[0])
    with pytest.raises(RuntimeError, match="not fitted yet"):
        model.diagnostics(maps, experts)
    with pytest.raises(ValueError, match=r"maps_per_demo\[1\] must be normalised maps: map \d sums to 2"):
        model.fit([maps[0], 2 * maps[1]], experts[:2])
    with pytest.raises(ValueError, match=r"maps_per_demo\[0\] .* probabilities ≥ 0"):
        model.fit([maps[0] - 0.1] + maps[1:], experts)
    with pytest.raises(ValueError, match="the grid is \\(4, 3\\)"):
        ConformalActionSets(alpha=0.2, grid=Grid.of((4, 3))).fit(maps, experts)
    with pytest.raises(ValueError, match="12 demonstrations but experts_per_demo has 11"):
        model.fit(maps, experts[:11])
    with pytest.raises(ValueError, match=r"experts_per_demo\[0\] holds a flat index outside 0..11"):
        model.fit(maps, [np.array([0, 12])] + experts[1:])
    with pytest.raises(ValueError, match=r"experts_per_demo\[0\] must have shape \(2,\)"):
        model.fit(maps, [np.zeros((2, 3), dtype=int)] + experts[1:])
    model.fit(maps, experts)
    with pytest.raises(ValueError, match=r"maps has maps of shape \(4, 3\).*the grid is \(3, 4\)"):
        model.predict_set(np.full((2, 4, 3), 1 / 12))
    with pytest.raises(ValueError, match="for one map add a leading axis"):
        model.predict_set(maps[0][0].ravel())
    with pytest.raises(ValueError, match="score must be one of"):
        ConformalActionSets(score="raps")
    with pytest.raises(ValueError, match="tau is required with score='neighbourhood'"):
        ConformalActionSets(score="neighbourhood")
    with pytest.raises(ValueError, match="tau is used only by score='neighbourhood'"):
        ConformalActionSets(score="lac", tau=2.0)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        ConformalActionSets(temperature=0.0)
    with pytest.raises(ValueError, match="aggregate must be one of"):
        ConformalActionSets(aggregate="steps")
    with pytest.raises(ValueError, match="logits of head 'maps' contain NaN"):
        ConformalActionSets(temperature=1.0).fit(maps, experts).predict_set(np.full((1, 3, 4), np.nan))


# --------------------------------------------------------------------------- reference implementations
def test_lac_sets_match_a_textbook_implementation_on_flattened_maps():
    rng = np.random.default_rng(111)
    cal = rng.dirichlet(np.full(24, 0.4), size=300)
    y = sample_experts(rng, cal)
    test = rng.dirichlet(np.full(24, 0.4), size=200)
    for alpha in (0.05, 0.1, 0.2):
        s = 1.0 - cal[np.arange(300), y]
        q = textbook_quantile(s, alpha)
        model = ConformalActionSets(alpha=alpha, aggregate="step").fit([cal], [y])
        assert model.quantile_ == q
        assert np.array_equal(model.predict_set(test), 1.0 - test <= q)


def test_lac_sets_match_mapie_on_flattened_maps():
    pytest.importorskip("mapie", reason="MAPIE is not installed: the cross-check against it is optional")
    from mapie.classification import SplitConformalClassifier
    from sklearn.base import BaseEstimator, ClassifierMixin

    class GivenProbabilities(ClassifierMixin, BaseEstimator):
        """A prefit classifier whose features are its own predicted probabilities."""

        def fit(self, x, y):
            self.classes_ = np.arange(x.shape[1])
            return self

        def predict_proba(self, x):
            return np.asarray(x)

        def predict(self, x):
            return np.asarray(x).argmax(axis=1)

    rng = np.random.default_rng(121)
    cal = rng.dirichlet(np.full(24, 0.4), size=300)
    y = sample_experts(rng, cal)
    test = rng.dirichlet(np.full(24, 0.4), size=200)
    clf = GivenProbabilities().fit(cal, y)
    for alpha in (0.05, 0.1, 0.2):
        mapie = SplitConformalClassifier(clf, confidence_level=1 - alpha, conformity_score="lac", prefit=True)
        _, sets = mapie.conformalize(cal, y).predict_set(test)
        model = ConformalActionSets(alpha=alpha, aggregate="step").fit([cal], [y])
        assert np.array_equal(model.predict_set(test), sets[:, :, 0])


def test_the_diameter_of_a_large_set_from_its_hull_equals_the_pairwise_one():
    from uanb.conformal import set_stats

    grid = Grid.of((20, 20, 20), spacing=(0.02, 0.02, 0.01))
    mask = np.random.default_rng(11).random(grid.shape) < 0.4
    assert int(mask.sum()) > set_stats.HULL_ABOVE
    fast = set_stats.set_diameter(mask, grid)
    pts = np.argwhere(mask) * np.asarray(grid.spacing)
    brute = max(float(np.sqrt(((pts[i:i + 500, None] - pts[None]) ** 2).sum(-1)).max())
                for i in range(0, len(pts), 500))
    assert fast == pytest.approx(brute, rel=1e-12)
