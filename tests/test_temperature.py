"""Temperature scaling: correctness of the fit, streaming, heads, and refusal of bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar
from scipy.special import logsumexp

from uanb.calibration import (
    TemperatureScaler,
    apply_temperature,
    fit_temperature,
    iter_row_chunks,
)


def sample_labels(logits: np.ndarray, temperature: float, rng: np.random.Generator) -> np.ndarray:
    """Draw y ~ softmax(logits / T) by the Gumbel-max trick."""
    flat = logits.reshape(len(logits), -1)
    return np.argmax(flat / temperature + rng.gumbel(size=flat.shape), axis=1)


def reference_nll(logits: np.ndarray, targets: np.ndarray, temperature: float) -> float:
    """Mean NLL of index targets at T, in float64 (the O(NK) textbook definition)."""
    z = logits.reshape(len(logits), -1).astype(np.float64) / temperature
    return float(np.mean(logsumexp(z, axis=1) - z[np.arange(len(z)), targets]))


def reference_temperature(nll) -> float:
    """argmin over T of a 1-D loss, by a bounded search in log T (independent of the kit)."""
    res = minimize_scalar(lambda lt: nll(np.exp(lt)), bounds=(np.log(1e-2), np.log(1e2)),
                          method="bounded", options={"xatol": 1e-10})
    return float(np.exp(res.x))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    temperature=st.floats(0.05, 20.0),
    shape=st.sampled_from([(3, 7), (2, 4, 5), (1, 3, 3, 2)]),
)
def test_temperature_never_changes_the_greedy_action(seed, temperature, shape):
    logits = np.random.default_rng(seed).normal(scale=4.0, size=shape)
    probs = apply_temperature(logits, temperature, event_ndim=len(shape) - 1)
    flat_l = logits.reshape(shape[0], -1)
    flat_p = probs.reshape(shape[0], -1)
    assert np.array_equal(flat_l.argmax(axis=1), flat_p.argmax(axis=1))
    assert np.allclose(flat_p.sum(axis=1), 1.0)


@pytest.mark.parametrize("true_temperature", [0.5, 1.0, 2.0, 4.0])
def test_temperature_is_recovered_within_3_percent_from_labels_drawn_at_known_T(true_temperature):
    rng = np.random.default_rng(int(true_temperature * 100))
    logits = rng.normal(scale=3.0, size=(20000, 10))
    labels = sample_labels(logits, true_temperature, rng)
    fit = fit_temperature(logits, labels)
    assert fit.converged
    assert fit.temperature == pytest.approx(true_temperature, rel=0.03)


def test_fit_finds_the_same_minimum_as_an_independent_bounded_search():
    rng = np.random.default_rng(1)
    logits = rng.normal(scale=5.0, size=(300, 50))
    labels = sample_labels(logits, 2.7, rng)
    fit = fit_temperature(logits, labels)
    expected = reference_temperature(lambda t: reference_nll(logits, labels, t))
    assert fit.temperature == pytest.approx(expected, rel=1e-5)
    assert fit.nll_before == pytest.approx(reference_nll(logits, labels, 1.0), rel=1e-9)
    assert fit.nll_after == pytest.approx(reference_nll(logits, labels, fit.temperature), rel=1e-9)
    assert fit.nll_after <= fit.nll_before


def test_streamed_memmap_float32_fit_equals_in_memory_float64_fit(tmp_path):
    rng = np.random.default_rng(2)
    n, shape = 40, (60, 80)
    logits64 = rng.normal(scale=2.0, size=(n, *shape))
    logits64[np.arange(n), rng.integers(0, 60, n), rng.integers(0, 80, n)] += 12.0  # peaks
    labels = sample_labels(logits64, 3.0, rng)
    mm = np.lib.format.open_memmap(tmp_path / "logits.npy", mode="w+", dtype=np.float32,
                                   shape=logits64.shape)
    mm[:] = logits64
    mm.flush()
    mm = np.load(tmp_path / "logits.npy", mmap_mode="r")
    in_memory = fit_temperature(logits64, labels)
    streamed = fit_temperature(mm, labels, chunk_elements=1000)  # < one sample per chunk
    chunked = fit_temperature(iter_row_chunks(mm, labels, rows=7))
    assert streamed.temperature == pytest.approx(in_memory.temperature, rel=1e-4)
    assert chunked.temperature == pytest.approx(in_memory.temperature, rel=1e-4)
    assert streamed.nll_after == pytest.approx(in_memory.nll_after, rel=1e-4)


def test_list_of_chunks_and_callable_sources_match_the_array_fit():
    rng = np.random.default_rng(3)
    logits = rng.normal(scale=3.0, size=(90, 12))
    labels = sample_labels(logits, 0.7, rng)
    whole = fit_temperature(logits, labels).temperature
    pairs = [(logits[i:i + 30], labels[i:i + 30]) for i in range(0, 90, 30)]
    assert fit_temperature(pairs).temperature == pytest.approx(whole, rel=1e-9)
    assert fit_temperature(lambda: iter(pairs)).temperature == pytest.approx(whole, rel=1e-9)


def test_one_shot_iterator_is_refused_because_the_fit_needs_several_passes():
    rng = np.random.default_rng(4)
    pairs = [(rng.normal(size=(5, 4)), rng.integers(0, 4, 5))]
    with pytest.raises(ValueError, match="one-shot iterator"):
        fit_temperature(iter(pairs))


def test_one_hot_distribution_targets_give_the_index_target_fit():
    rng = np.random.default_rng(5)
    logits = rng.normal(scale=3.0, size=(200, 6, 5))
    labels = sample_labels(logits, 1.8, rng)
    onehot = np.zeros((200, 30))
    onehot[np.arange(200), labels] = 1.0
    a = fit_temperature(logits, labels)
    b = fit_temperature(logits, onehot.reshape(200, 6, 5))
    assert b.temperature == pytest.approx(a.temperature, rel=1e-9)
    assert b.nll_after == pytest.approx(a.nll_after, rel=1e-9)


def test_gaussian_heatmap_targets_minimise_the_soft_cross_entropy():
    rng = np.random.default_rng(6)
    n, h, w = 50, 16, 16
    yy, xx = np.mgrid[:h, :w]
    centres = rng.integers(3, 13, size=(n, 2))
    q = np.exp(-((yy - centres[:, :1, None]) ** 2 + (xx - centres[:, 1:, None]) ** 2) / (2 * 1.5**2))
    q /= q.sum(axis=(1, 2), keepdims=True)
    logits = 6.0 * np.log(q + 1e-3) + rng.normal(size=q.shape)

    def soft_ce(t: float) -> float:
        z = logits.reshape(n, -1) / t
        return float(np.mean(logsumexp(z, axis=1) - np.sum(q.reshape(n, -1) * z, axis=1)))

    fit = fit_temperature(logits, q)
    assert fit.temperature == pytest.approx(reference_temperature(soft_ce), rel=1e-5)


def test_shared_temperature_minimises_the_sum_of_the_heads_nlls():
    rng = np.random.default_rng(7)
    trans = rng.normal(scale=4.0, size=(80, 10, 10, 10))
    rot = rng.normal(scale=4.0, size=(80, 72))
    grip = rng.normal(scale=4.0, size=(80, 2))
    heads = [trans, rot, grip]
    targets = [sample_labels(h, 2.5, rng) for h in heads]

    def total(t: float) -> float:
        return sum(reference_nll(h, y, t) for h, y in zip(heads, targets))

    fit = fit_temperature(heads, targets)
    assert fit.temperature == pytest.approx(reference_temperature(total), rel=1e-5)
    assert fit.nll_before == pytest.approx(total(1.0), rel=1e-9)
    probs = fit.apply(rot)
    assert probs.shape == rot.shape and np.allclose(probs.sum(axis=1), 1.0)
    assert fit.apply(trans).shape == trans.shape


def test_grid_shaped_logits_fit_like_their_flattened_version():
    rng = np.random.default_rng(8)
    logits = rng.normal(scale=2.0, size=(60, 4, 9))
    labels = sample_labels(logits, 1.3, rng)
    a = fit_temperature(logits, labels).temperature
    b = fit_temperature(logits.reshape(60, 36), labels).temperature
    assert a == pytest.approx(b, rel=1e-12)


def test_torch_tensors_fit_like_numpy_and_apply_returns_a_tensor():
    torch = pytest.importorskip("torch", reason="torch is not installed (heads extra)")
    rng = np.random.default_rng(9)
    logits = rng.normal(scale=3.0, size=(100, 20)).astype(np.float32)
    labels = sample_labels(logits, 2.0, rng)
    a = fit_temperature(logits, labels)
    b = fit_temperature(torch.from_numpy(logits), torch.from_numpy(labels))
    c = fit_temperature(torch.from_numpy(logits).bfloat16(), torch.from_numpy(labels))
    assert b.temperature == pytest.approx(a.temperature, rel=1e-9)
    assert c.temperature == pytest.approx(a.temperature, rel=0.05)
    out = b.apply(torch.from_numpy(logits))
    assert isinstance(out, torch.Tensor)
    assert np.allclose(out.numpy(), a.apply(logits), atol=1e-6)


def test_perfectly_separated_calibration_set_warns_that_T_hit_its_bound():
    from uanb.calibration.temperature import WIDEST_BOUNDS

    logits = np.eye(5)[np.arange(40) % 5] * 10.0
    labels = np.arange(40) % 5
    with pytest.warns(RuntimeWarning, match="bound"):
        fit = fit_temperature(logits, labels)  # the NLL falls all the way to T -> 0
    assert fit.at_bound and not fit.converged
    assert fit.temperature == pytest.approx(WIDEST_BOUNDS[0])
    with pytest.warns(RuntimeWarning, match="bound"):
        strict = fit_temperature(logits, labels, widen=False)
    assert strict.at_bound and strict.temperature == pytest.approx(1e-2)


def test_scaler_refuses_to_transform_before_fit_and_keeps_underscored_state():
    rng = np.random.default_rng(10)
    logits = rng.normal(size=(30, 4))
    with pytest.raises(RuntimeError, match="not fitted"):
        TemperatureScaler().transform(logits)
    scaler = TemperatureScaler().fit(logits, sample_labels(logits, 1.0, rng))
    assert scaler.temperature_ > 0
    assert scaler.transform(logits).shape == logits.shape


@pytest.mark.parametrize(
    ("logits", "targets", "message"),
    [
        (np.array([[0.0, np.nan], [1.0, 2.0]]), np.array([0, 1]), "NaN or inf"),
        (np.array([[0.0, np.inf], [1.0, 2.0]]), np.array([0, 1]), "NaN or inf"),
        (np.array([[0.0, -np.inf], [1.0, 2.0]]), np.array([0, 1]), "NaN or inf"),
        (np.zeros((0, 3)), np.zeros(0, dtype=int), "empty"),
        (np.zeros((2, 3)), np.array([0, 3]), "out of range"),
        (np.zeros((2, 3)), np.array([0, -1]), "out of range"),
        (np.zeros((2, 3)), np.array([0, 1, 2]), "shape"),
        (np.zeros((2, 3)), np.array([0.5, 1.0]), "integer"),
        (np.zeros(3), np.array([0]), "shape"),
        (np.zeros((2, 3)), np.full((2, 3), 0.5), "sums to"),
        (np.zeros((2, 3)), -np.ones((2, 3)) / 3, "non-negative"),
    ],
)
def test_bad_input_raises_a_value_error_naming_the_problem(logits, targets, message):
    with pytest.raises(ValueError, match=message):
        fit_temperature(logits, targets)


def test_bad_bounds_and_mismatched_heads_are_refused():
    logits, labels = np.zeros((4, 3)), np.zeros(4, dtype=int)
    with pytest.raises(ValueError, match="bounds"):
        fit_temperature(logits, labels, bounds=(0.0, 10.0))
    with pytest.raises(ValueError, match="same number of samples"):
        fit_temperature([logits, logits[:2]], [labels, labels[:2]])
    with pytest.raises(ValueError, match="2 heads of logits but 1"):
        fit_temperature([logits, logits], [labels])
    with pytest.raises(ValueError, match="positive"):
        apply_temperature(logits, -1.0)


def test_nll_profile_matches_the_reference_nll_and_its_minimum_is_the_fit():
    from uanb.calibration import nll_profile

    rng = np.random.default_rng(11)
    logits = rng.normal(scale=3.0, size=(200, 8))
    labels = sample_labels(logits, 1.7, rng)
    temps = [0.5, 1.0, 2.0]
    prof = nll_profile(logits, labels, temps)
    assert np.allclose(prof, [reference_nll(logits, labels, t) for t in temps], rtol=1e-10)
    fit = fit_temperature(logits, labels)
    around = nll_profile(logits, labels, [fit.temperature * 0.99, fit.temperature, fit.temperature * 1.01])
    assert around[1] <= around[0] and around[1] <= around[2]


@pytest.mark.slow
def test_streamed_fit_of_a_million_class_memmap_equals_the_float64_fit(tmp_path):
    rng = np.random.default_rng(12)
    n, k = 12, 10**6
    mm = np.lib.format.open_memmap(tmp_path / "big.npy", mode="w+", dtype=np.float32, shape=(n, k))
    for i in range(n):
        mm[i] = rng.normal(scale=2.0, size=k)
        mm[i, rng.integers(0, k, 50)] += 9.0
    mm.flush()
    labels = sample_labels(np.asarray(mm), 2.0, rng)
    streamed = fit_temperature(np.load(tmp_path / "big.npy", mmap_mode="r"), labels)
    expected = reference_temperature(lambda t: reference_nll(np.asarray(mm, dtype=np.float64), labels, t))
    assert streamed.temperature == pytest.approx(expected, rel=1e-4)


def test_softmax_groups_average_their_cross_entropies_per_sample():
    """RVT's translation: five per-view softmaxes per sample, their NLLs averaged, sharing T with a
    one-softmax head; the fit equals the same problem written out with the weights by hand."""
    from uanb.calibration import fit_temperature, nll_profile

    rng = np.random.default_rng(11)
    n, views, k = 40, 5, 30

    def draw(z, t):  # targets drawn from softmax(z / t): an over-confident head when t > 1
        p = np.exp(z / t - (z / t).max(-1, keepdims=True))
        c = np.cumsum(p / p.sum(-1, keepdims=True), -1)
        return (c < rng.random(z.shape[:-1] + (1,))).sum(-1)

    view_logits = rng.normal(scale=6.0, size=(n, views, k))
    view_targets = draw(view_logits, 2.5)
    other = rng.normal(scale=4.0, size=(n, 8))
    other_targets = draw(other, 1.5)
    fit = fit_temperature([view_logits, other], [view_targets, other_targets], event_ndim=[1, None])
    assert fit.event_shapes == ((k,), (8,)) and fit.n_samples == n

    def mean_nll(t):
        def nll(z, y):
            u = z / t
            u = u - u.max(-1, keepdims=True)
            return np.log(np.exp(u).sum(-1)) - np.take_along_axis(u, y[..., None], -1)[..., 0]
        return float(nll(view_logits, view_targets).mean(-1).mean() + nll(other, other_targets).mean())

    ts = np.linspace(0.3, 8.0, 4000)
    best = ts[np.argmin([mean_nll(t) for t in ts])]
    assert fit.temperature == pytest.approx(best, abs=5e-3)
    assert fit.nll_after == pytest.approx(mean_nll(fit.temperature), rel=1e-9)
    profile = nll_profile(view_logits, view_targets, (1.0, 2.0), event_ndim=1)
    one = [float(np.mean([nll_profile(view_logits[:, v], view_targets[:, v], (t,))[0] for v in range(views)]))
           for t in (1.0, 2.0)]
    np.testing.assert_allclose(profile, one, rtol=1e-10)
    # distributions shaped like the logits are accepted too; wrong target shapes are refused
    q = np.eye(k)[view_targets]
    assert fit_temperature(view_logits, q, event_ndim=1).temperature == pytest.approx(
        fit_temperature(view_logits, view_targets, event_ndim=1).temperature, rel=1e-9)
    with pytest.raises(ValueError, match="softmax groups"):
        fit_temperature(view_logits, view_targets[:, :3], event_ndim=1)
    with pytest.raises(ValueError, match="event_ndim must be a positive integer"):
        fit_temperature(view_logits, view_targets, event_ndim=0)
