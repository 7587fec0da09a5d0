"""Input the core used to accept and answer wrongly, now refused or handled (one test per case).

Temperature fits whose minimum lies outside the bounds, maps that are not distributions, a
vanishing Gaussian σ, flags and seeds of the wrong type, unchecked ``--set`` overrides, τ
spanning the whole grid or overflowing in cells, environments used after ``close()``, and
weight folders given as strings.
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.special import logsumexp

from uanb.calibration import (
    TemperatureBoundWarning,
    expected_calibration_error,
    fit_temperature,
    neighbourhood_pairs,
    top_label_pairs,
)
from uanb.geometry import Grid, NeighbourhoodCoversGridWarning
from uanb.selection import (
    gaussian_blur,
    gaussian_select,
    gaussian_weights,
    greedy,
    neighbourhood_offsets,
    neighbourhood_sum,
    ua_select,
)
from uanb.selection.reference import brute_force_sum

sys.path.insert(0, str(Path(__file__).parent))


# ----------------------------------------------------------------------------- temperature
def _labels_at(logits: np.ndarray, temperature: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.argmax(logits / temperature + rng.gumbel(size=logits.shape), axis=1)


def _reference_temperature(logits: np.ndarray, labels: np.ndarray, lo: float, hi: float) -> float:
    """argmin of the mean NLL over T ∈ [lo, hi], by a bounded search in log T."""
    def nll(log_t: float) -> float:
        z = logits / np.exp(log_t)
        return float(np.mean(logsumexp(z, axis=1) - z[np.arange(len(z)), labels]))

    res = minimize_scalar(nll, bounds=(np.log(lo), np.log(hi)), method="bounded",
                          options={"xatol": 1e-10})
    return float(np.exp(res.x))


@pytest.fixture(scope="module")
def hot_logits() -> tuple[np.ndarray, np.ndarray]:
    """Logits ×10 whose labels were drawn at T ≈ 166: the NLL minimum lies above T = 100."""
    logits = np.random.default_rng(0).normal(scale=3.0, size=(2000, 10))
    return 10 * logits, _labels_at(logits, 16.6, 1)


def test_fit_temperature_widens_the_bracket_and_warns_when_the_optimum_lies_above_it(hot_logits):
    logits, labels = hot_logits
    with pytest.warns(TemperatureBoundWarning, match=r"outside the requested bounds.*T = 100"):
        fit = fit_temperature(logits, labels)
    expected = _reference_temperature(logits, labels, 1.0, 1e4)
    assert expected > 100
    assert fit.temperature == pytest.approx(expected, rel=1e-5)
    assert fit.converged and not fit.at_bound
    assert fit.bounds[0] == pytest.approx(0.01) and fit.bounds[1] >= expected


def test_fit_temperature_widens_the_bracket_when_the_optimum_lies_below_it():
    logits = 0.01 * np.random.default_rng(2).normal(scale=3.0, size=(2000, 10))
    labels = _labels_at(logits, 0.005, 3)
    with pytest.warns(TemperatureBoundWarning, match=r"dNLL/dT > 0"):
        fit = fit_temperature(logits, labels)
    expected = _reference_temperature(logits, labels, 1e-4, 1.0)
    assert expected < 0.01
    assert fit.temperature == pytest.approx(expected, rel=1e-5)
    assert fit.converged and not fit.at_bound


def test_fit_temperature_reports_an_optimum_outside_the_bracket_as_at_bound(hot_logits):
    logits, labels = hot_logits
    with pytest.warns(TemperatureBoundWarning, match=r"lies on the search bound.*dNLL/dT < 0"):
        fit = fit_temperature(logits, labels, widen=False)
    assert fit.temperature == pytest.approx(100.0)
    assert fit.at_bound and not fit.converged


def test_fit_temperature_never_reports_converged_for_a_temperature_on_a_bound(hot_logits):
    logits, labels = hot_logits
    for bounds, widen in [((0.01, 20.0), False), ((0.01, 100.0), False), ((0.01, 1000.0), True)]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TemperatureBoundWarning)
            fit = fit_temperature(logits, labels, bounds=bounds, widen=widen)
        on_bound = any(math.isclose(fit.temperature, b, rel_tol=1e-4) for b in fit.bounds)
        assert not (on_bound and fit.converged) and fit.at_bound == on_bound


def test_fit_temperature_inside_the_bounds_does_not_warn(hot_logits):
    logits, labels = hot_logits
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = fit_temperature(logits, labels, bounds=(0.01, 1000.0))
    assert fit.converged and not fit.at_bound


def test_fit_temperature_refuses_a_widen_flag_that_is_not_a_bool(hot_logits):
    with pytest.raises(TypeError, match="widen"):
        fit_temperature(*hot_logits, widen="no")


# ----------------------------------------------------------------------------- distributions
@pytest.fixture(scope="module")
def dists() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(4)
    return rng.dirichlet(np.full(12, 0.3), size=200), rng.integers(0, 12, size=200)


def test_top_label_pairs_refuses_rows_that_do_not_sum_to_one(dists):
    probs, expert = dists
    with pytest.raises(ValueError, match=r"sums to 3 over them, not 1"):
        top_label_pairs(3 * probs, expert)


def test_top_label_pairs_refuses_a_softmax_over_the_batch_axis(dists):
    _, expert = dists
    z = np.random.default_rng(5).normal(size=(200, 12))
    wrong_axis = np.exp(z) / np.exp(z).sum(axis=0, keepdims=True)
    with pytest.raises(ValueError, match=r"action axes \(1,\).*not over the batch axis"):
        top_label_pairs(wrong_axis, expert)


def test_neighbourhood_pairs_refuses_heatmaps_that_do_not_sum_to_one():
    rng = np.random.default_rng(6)
    heat = rng.dirichlet(np.ones(64), size=5).reshape(5, 8, 8)
    with pytest.raises(ValueError, match=r"action axes \(1, 2\).*sums to 3"):
        neighbourhood_pairs(3 * heat, rng.integers(0, 64, 5), 2.0)


def test_float32_and_bfloat16_softmax_maps_pass_the_sum_check():
    torch = pytest.importorskip("torch")
    z = np.random.default_rng(7).normal(scale=3.0, size=(2, 1000, 1000)).astype(np.float32)
    p = np.exp(z - z.max(axis=(1, 2), keepdims=True))
    p /= p.sum(axis=(1, 2), keepdims=True, dtype=np.float32)
    conf, _ = top_label_pairs(p, np.array([0, 1]))
    assert np.all((conf > 0) & (conf <= 1))
    half = torch.from_numpy(z[:, :8, :8].copy()).flatten(1).softmax(-1).to(torch.bfloat16)
    conf, correct = top_label_pairs(half, np.array([0, 1]))
    ref = half.float().numpy()
    np.testing.assert_array_equal(conf, ref.max(axis=1))
    np.testing.assert_array_equal(correct, ref.argmax(axis=1) == [0, 1])
    assert not correct.any()  # every bin's accuracy is 0, so the ECE is the mean confidence
    assert expected_calibration_error(conf, correct) == pytest.approx(float(conf.mean()), rel=1e-12)


# ----------------------------------------------------------------------------- Gaussian σ
@pytest.mark.parametrize("sigma", [0, -1.0, math.nan, math.inf])
def test_gaussian_weights_refuse_a_sigma_that_is_not_positive_and_finite(sigma):
    with pytest.raises(ValueError, match="sigma"):
        gaussian_weights(sigma, 2)


def test_gaussian_select_with_a_vanishing_sigma_is_refused_as_one_cell_and_would_be_greedy():
    probs = np.random.default_rng(8).dirichlet(np.ones(100)).reshape(10, 10)
    assert gaussian_weights(1e-200, 2).tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]
    blurred = gaussian_blur(probs, 1e-200)
    assert np.array_equal(blurred, probs)
    with pytest.raises(ValueError, match="one-cell kernel"):
        gaussian_select(probs, 1e-200)
    assert gaussian_select(probs, 1e-200, allow_one_cell=True) == greedy(probs)


# ----------------------------------------------------------------------------- flags
PROBS_1D = np.array([0.0, 0.0, 0.3, 0.0, 0.4, 0.0, 0.3, 0.0, 0.0])


@pytest.mark.parametrize("call", [
    lambda: Grid.of((8,), periodic="no"),
    lambda: Grid(shape=(8, 4), periodic=(True, "False")),
    lambda: neighbourhood_sum(PROBS_1D, 2, periodic="no"),
    lambda: ua_select(PROBS_1D, 2, closed="False"),
    lambda: ua_select(PROBS_1D.reshape(1, 9), 2, channel_axis="False"),
    lambda: neighbourhood_offsets((9,), 2, closed=1),
    lambda: gaussian_select(PROBS_1D, 1.0, periodic="yes"),
    lambda: neighbourhood_pairs(PROBS_1D[None], np.array([4]), 2.0, closed="False"),
    lambda: neighbourhood_pairs(PROBS_1D[None], np.array([4]), 2.0, periodic="False"),
], ids=["grid", "grid-per-axis", "sum-periodic", "ua-closed", "ua-channel", "offsets-closed",
        "gaussian-periodic", "pairs-closed", "pairs-periodic"])
def test_flags_that_are_not_bools_are_refused_with_a_type_error(call):
    with pytest.raises(TypeError, match="must be True or False"):
        call()


def test_numpy_bools_are_accepted_as_flags():
    assert ua_select(PROBS_1D, 2, closed=np.bool_(True)) == ua_select(PROBS_1D, 2, closed=True)
    assert Grid.of((8, 4), periodic=np.array([True, False])).periodic == (True, False)


# ----------------------------------------------------------------------------- seeds
@pytest.mark.parametrize("seed", [11000.9, 11000.0, "11000", True, None])
def test_require_seed_refuses_what_is_not_an_integer_seed(seed):
    from uanb.sim.splits import require_seed

    with pytest.raises(TypeError if seed is not None else ValueError, match="seed"):
        require_seed(seed)


def test_numpy_integer_seeds_are_seeds():
    from uanb.sim.splits import require_seed, split_of

    assert require_seed(np.int64(11000)) == 11000 and type(require_seed(np.int64(11000))) is int
    assert split_of(np.int32(12000)) == "development" and split_of(np.int32(13000)) == "test"
    with pytest.raises(TypeError, match="seed"):
        split_of(True)


def test_environment_reset_refuses_a_float_seed_instead_of_truncating_it():
    from uanb import sim

    with sim.make("stack-block-pyramid-seq-seen-colors", render=False) as env:
        with pytest.raises(TypeError, match="11000.9"):
            env.reset(seed=11000.9)


def test_evaluate_refuses_seeds_that_are_not_integers(tmp_path):
    import engine_fakes

    from uanb.evaluate import evaluate
    from uanb.evaluate import greedy as greedy_method

    for seeds in ([11000.9], [True], ["11000"]):
        with pytest.raises(TypeError, match=r"seeds\[0\]"):
            evaluate(engine_fakes.make_policy, ["a"], [greedy_method()], seeds, tmp_path / "e.jsonl",
                     env_factory=engine_fakes.make_env, executor="inline", progress=False)


# ----------------------------------------------------------------------------- --set
PARAMETERS = ('mode = "quick"\noutput_dir = "."\nn_simulations = 1  # per point\n'
              'run_missing = True\nscale = 0.5\nrun_dir = "../runs/x"\ntaus_px = [5]\n')


def _fake_runs(monkeypatch) -> dict:
    """Replace run_notebook by a recorder of the overrides each notebook would receive."""
    from uanb.repro import reproduce

    seen: dict = {}

    def fake(spec, mode, output_dir, executed_path, log_progress=True, overrides=None):
        seen[spec.name] = dict(overrides or {})
        raise reproduce.ReproductionError("not executed in this test")

    monkeypatch.setattr(reproduce, "run_notebook", fake)
    return seen


def _main(tmp_path, specs, *sets):
    from uanb.repro import reproduce

    argv = ["--jobs", "1", *(a for s in sets for a in ("--set", s))]  # run_notebook is patched in this process
    return reproduce.main(argv, manifest=tuple(specs), figures_root=tmp_path / "figures",
                          runs_root=tmp_path / "runs", log_progress=False)


def _spec(path, name="00_tiny"):
    from uanb.repro.reproduce import NotebookSpec

    return NotebookSpec(name=name, path=path, parameters={"quick": {}, "paper": {}})


@pytest.mark.parametrize(("item", "message"), [
    ("n_simulatons=3", r"no parameter 'n_simulatons'.*did you mean n_simulations"),
    ("run_missing=False", r"run_missing = True \(bool\), got a str; write true or false"),
    ("run_missing=1", r"run_missing = True \(bool\), got a int"),
    ("n_simulations=NaN", r"NaN and infinite values"),
    ("scale=Infinity", r"NaN and infinite values"),
    ("scale=1e999", r"NaN and infinite values"),
    ("n_simulations=2.5", r"n_simulations = 1 \(int\), got a float"),
    ("taus_px=[2.5]", r"taus_px = \[5\] \(list\)"),
    ("run_dir=3", r"run_dir = '../runs/x' \(str\), got a int"),
    ("mode=paper", r"set by the reproduction driver"),
])
def test_set_overrides_are_checked_against_the_notebooks_parameters_cell(
        make_notebook, tmp_path, monkeypatch, capsys, item, message):
    seen = _fake_runs(monkeypatch)
    notebook = make_notebook("00_tiny", PARAMETERS, ["pass"])
    with pytest.raises(SystemExit) as info:
        _main(tmp_path, [_spec(notebook)], item)
    assert info.value.code == 2
    assert __import__("re").search(message, capsys.readouterr().err)
    assert seen == {}


def test_valid_set_overrides_reach_only_the_notebooks_that_declare_them(make_notebook, tmp_path,
                                                                       monkeypatch):
    seen = _fake_runs(monkeypatch)
    first = make_notebook("00_tiny", PARAMETERS, ["pass"])
    second = make_notebook("01_other", 'mode = "quick"\noutput_dir = "."\nseed = 0\n', ["pass"])
    specs = [_spec(first), _spec(second, "01_other")]
    _main(tmp_path, specs, "run_missing=false", "scale=2", "taus_px=[2, 5]", "seed=3")
    assert seen == {"00_tiny": {"run_missing": False, "scale": 2, "taus_px": [2, 5]}}
    seen.clear()
    _main(tmp_path, specs[1:], "seed=3")
    assert seen == {"01_other": {"seed": 3}}


def test_run_notebook_refuses_an_override_its_notebook_does_not_declare(make_notebook, tmp_path):
    from uanb.repro.reproduce import ReproductionError, run_notebook

    notebook = make_notebook("00_tiny", PARAMETERS, ["raise RuntimeError('must not run')"])
    with pytest.raises(ReproductionError, match="no parameter 'n_sims'"):
        run_notebook(_spec(notebook), "quick", tmp_path / "out", tmp_path / "runs" / "x.ipynb",
                     log_progress=False, overrides={"n_sims": 3})


def test_every_manifest_parameter_is_declared_by_its_notebook_with_its_type():
    from uanb.repro.reproduce import MANIFEST, check_override, notebook_parameters

    for spec in MANIFEST:
        declared = notebook_parameters(spec.resolved_path())
        for mode, params in spec.parameters.items():
            for name, value in params.items():
                check_override(name, value, declared, f"{spec.name} ({mode})")


def test_an_override_outside_its_parameter_s_choices_is_refused_before_any_notebook_runs():
    from uanb.repro.reproduce import MANIFEST, check_override, notebook_parameters, parameter_choices

    spec = next(s for s in MANIFEST if s.name == "06_rvt")
    declared = notebook_parameters(spec.resolved_path())
    with pytest.raises(ValueError, match=r"precision as one of 'fp32', 'bf16', 'trained'"):
        check_override("precision", "fp16", declared, spec.name)
    with pytest.raises(ValueError, match=r"source as one of 'live', 'committed'"):
        check_override("source", "cached", declared, spec.name)
    for name, choices in parameter_choices().items():
        for value in choices:
            check_override(name, value, declared, spec.name)


# ----------------------------------------------------------------------------- τ
PLACE_LIKE = Grid(shape=(6, 40, 20), spacing=(60.0, 0.003125, 0.003125), periodic=(True, False, False))


def _place_like_probs(seed: int) -> np.ndarray:
    z = np.random.default_rng(seed).normal(scale=2.0, size=PLACE_LIKE.shape)
    p = np.exp(z - z.max())
    return p / p.sum()


def test_tau_spanning_the_whole_grid_warns_and_selects_from_the_marginal_sums():
    probs = _place_like_probs(9)
    with pytest.warns(NeighbourhoodCoversGridWarning, match=r"tau = 5 spans the whole grid along axes \(1, 2\)"):
        choice = ua_select(probs, 5.0, spacing=PLACE_LIKE.spacing, periodic=PLACE_LIKE.periodic)
    rotation = int(np.argmax(probs.sum(axis=(1, 2))))  # S(a) = the mass of a's rotation
    within_rotation = np.unravel_index(int(np.argmax(probs[rotation])), probs.shape[1:])
    assert choice == (rotation, *map(int, within_rotation))


def test_tau_spanning_the_whole_grid_gives_the_brute_force_neighbourhood_sums():
    probs = _place_like_probs(10)
    kwargs = {"spacing": PLACE_LIKE.spacing, "periodic": PLACE_LIKE.periodic}
    with pytest.warns(NeighbourhoodCoversGridWarning):
        fast = neighbourhood_sum(probs, 5.0, **kwargs)
    with pytest.warns(NeighbourhoodCoversGridWarning):
        direct = neighbourhood_sum(probs, 5.0, method="direct", **kwargs)
    assert np.allclose(fast, brute_force_sum(probs, 5.0, **kwargs), rtol=0, atol=1e-12)
    assert np.allclose(fast, direct, rtol=0, atol=1e-12)


def test_tau_spanning_a_channel_grid_picks_the_heaviest_channel_then_the_greedy_cell():
    rng = np.random.default_rng(11)
    probs = rng.dirichlet(np.ones(3 * 30 * 20)).reshape(3, 30, 20)
    with pytest.warns(NeighbourhoodCoversGridWarning):
        choice = ua_select(probs, 100.0, channel_axis=True)
    channel = int(np.argmax(probs.sum(axis=(1, 2))))
    assert choice == (channel, *map(int, np.unravel_index(int(np.argmax(probs[channel])), (30, 20))))


def test_tau_spanning_a_uniform_grid_breaks_ties_by_the_lowest_index():
    with pytest.warns(NeighbourhoodCoversGridWarning):
        assert ua_select(np.full((4, 5), 0.05), 10.0) == (0, 0)


def test_neighbourhood_pairs_warn_when_the_radius_spans_the_whole_grid():
    heat = np.random.default_rng(12).dirichlet(np.ones(64), size=3).reshape(3, 8, 8)
    with pytest.warns(NeighbourhoodCoversGridWarning, match="radius"):
        conf, correct = neighbourhood_pairs(heat, np.array([0, 5, 63]), 20.0)
    assert np.allclose(conf, 1.0) and correct.all()


def test_tau_smaller_than_the_grid_does_not_warn():
    probs = _place_like_probs(13)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ua_select(probs, 0.02, spacing=PLACE_LIKE.spacing, periodic=PLACE_LIKE.periodic)


@pytest.mark.parametrize("call", [
    lambda p: ua_select(p, 1e308, spacing=1e-10),
    lambda p: neighbourhood_sum(p, 1e308, spacing=1e-10),
    lambda p: neighbourhood_offsets(p.shape, 1e308, spacing=1e-10),
    lambda p: neighbourhood_pairs(p[None], np.array([0]), 1e308, spacing=1e-10),
], ids=["ua_select", "neighbourhood_sum", "neighbourhood_offsets", "neighbourhood_pairs"])
def test_a_radius_that_overflows_in_cells_is_refused(call):
    probs = np.full((10, 10), 0.01)
    with pytest.raises(ValueError, match="overflows"):
        call(probs)


# ----------------------------------------------------------------------------- close()
def test_a_tabletop_environment_used_after_close_says_it_was_closed():
    from uanb import sim

    env = sim.make("stack-block-pyramid-seq-seen-colors", render=False)
    env.reset(seed=11000)
    action = env.oracle_action()
    env.close()
    for call in (lambda: env.reset(seed=11000), lambda: env.step(action), env.world.render):
        with pytest.raises(RuntimeError, match=r"was closed.*uanb\.sim\.make"):
            call()
    env.close()  # closing twice is fine


def test_an_rlbench_environment_used_after_close_says_it_was_closed():
    from uanb import sim

    env = sim.make("reach_target", render=False)
    env.close()
    with pytest.raises(RuntimeError, match="was closed"):
        env.reset(seed=11000)


def test_a_world_used_after_close_says_it_was_closed():
    from uanb.sim.world import World

    with World() as world:
        world.reset()
    assert world.closed
    with pytest.raises(RuntimeError, match="was closed"):
        world.step()


# ----------------------------------------------------------------------------- paths
def test_load_cliport_and_provenance_accept_a_directory_given_as_a_string():
    pytest.importorskip("torch")
    from uanb.heads import pretrained
    from uanb.heads.cliport import CLIPortHead, state_dict_sha256

    directory = str(pretrained.weights_dir())
    info = pretrained.provenance(directory=directory)
    assert info == pretrained.provenance() and info["file"]
    head = pretrained.load_cliport(directory=directory)
    assert isinstance(head, CLIPortHead) and state_dict_sha256(head) == info["state_dict_sha256"]
    assert sum(p.numel() for p in head.parameters()) == info["parameters"]
    with pytest.raises(FileNotFoundError, match="no provenance file"):
        pretrained.load_cliport(directory="w")
