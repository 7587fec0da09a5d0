"""choose_tau: the offline hit rate of a UA arm on calibration steps, the τ it picks (ties to the
smallest), the bootstrap of that choice, and the refusals (one-cell τ, unsorted grids)."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.evaluate import ua
from uanb.evaluate.tau_rule import StepsOfTask, choose_tau, offline_hits
from uanb.geometry import Grid

GRID = Grid.of((41, 41), spacing=0.01, units="m")


def spike_and_blob(target: tuple[int, int], spike: tuple[int, int], blob_sigma: float = 3.0) -> np.ndarray:
    """Logits whose argmax is an isolated spike (probability ≈ 0.2) at ``spike`` while most of the
    mass is a blob around ``target``: greedy misses, UA with a wide enough τ hits."""
    r, c = np.indices(GRID.shape)
    blob = np.exp(-((r - target[0]) ** 2 + (c - target[1]) ** 2) / (2 * blob_sigma ** 2))
    p = 0.8 * blob / blob.sum()
    p[spike] = 0.2
    return np.log(p + 1e-12)


def task_steps(n_demos: int, hit_from_tau: bool, seed: int) -> StepsOfTask:
    rng = np.random.default_rng(seed)
    logits, targets, demo = [], [], []
    for d in range(n_demos):
        for _ in range(3):
            target = tuple(int(v) for v in rng.integers(10, 21, size=2))
            spike = (target[0] + 12, target[1]) if hit_from_tau else target
            logits.append(spike_and_blob(target, spike))
            targets.append(np.ravel_multi_index(target, GRID.shape))
            demo.append(d)
    return StepsOfTask(np.stack(logits), np.array(targets), np.array(demo))


def method_for(tau: float):
    return ua(tau, calibrated=True, heads=("pick",), metric="linf", closed=True)


def test_ua_hits_where_greedy_misses_and_the_rule_takes_the_smallest_of_the_best():
    data = {"a": task_steps(6, True, 0), "b": task_steps(5, True, 1)}
    rule = choose_tau(data, "pick", GRID, method_for, (0.01, 0.02, 0.03), {"a": 1.0, "b": 1.0}, radius=0.0,
                      resamples=200)
    # τ = 1 cell: a 3 × 3 box holds ≈ 0.12 of the blob (σ = 3 cells), less than the spike's 0.2, so
    # UA stays on the spike; from 2 cells (≈ 0.28) on, the box on the blob's centre wins every step
    assert rule.hits == {"a": [0, 18, 18], "b": [0, 15, 15]}
    assert rule.chosen == 0.02 and rule.chosen_per_task == {"a": 0.02, "b": 0.02}
    assert rule.study_hit_rates[1] == 1.0
    freq = rule.bootstrap["study"]
    assert sum(freq.values()) == pytest.approx(1.0) and freq["0.02"] == 1.0
    assert set(rule.bootstrap["per_task"]) == {"a", "b"}
    assert rule.to_dict()["hit_rates"]["a"][2] == 1.0


def test_when_every_tau_ties_the_smallest_is_chosen():
    data = {"a": task_steps(4, False, 2)}  # the argmax is the target: every τ hits every step
    rule = choose_tau(data, "pick", GRID, method_for, (0.01, 0.02, 0.05), {"a": 1.0}, radius=0.0, resamples=50)
    assert rule.hits["a"] == [12, 12, 12] and rule.chosen == 0.01
    assert rule.bootstrap["study"]["0.01"] == 1.0


def test_the_success_radius_is_closed_and_in_the_grids_units():
    s = task_steps(2, True, 3)
    greedy_like = [ua(0.01, calibrated=True, heads=("pick",), metric="linf", closed=True)]
    far = offline_hits(s, "pick", GRID, greedy_like, 1.0, radius=0.0, metric="linf")
    near = offline_hits(s, "pick", GRID, greedy_like, 1.0, radius=0.12, metric="linf")  # the spike is 12 cells off
    assert near.all() and near.sum() >= far.sum()


def test_one_cell_and_badly_ordered_taus_are_refused_before_any_hit_is_counted():
    data = {"a": task_steps(1, True, 4)}
    open_ball = lambda tau: ua(tau, calibrated=True, heads=("pick",), metric="l2", closed=False)  # noqa: E731
    with pytest.raises(ValueError, match="one-cell neighbourhood"):
        choose_tau(data, "pick", GRID, open_ball, (0.01, 0.02), {"a": 1.0}, radius=0.0)
    with pytest.raises(ValueError, match="increasing and distinct"):
        choose_tau(data, "pick", GRID, method_for, (0.02, 0.01), {"a": 1.0}, radius=0.0)
    with pytest.raises(ValueError, match="no temperature"):
        choose_tau(data, "pick", GRID, method_for, (0.02,), {}, radius=0.0)
    with pytest.raises(ValueError, match="one per step"):
        StepsOfTask(np.zeros((3, 41, 41)), np.zeros(2), np.zeros(3))


def test_the_bootstrap_is_reproducible_from_its_generator():
    data = {"a": task_steps(5, True, 5)}
    one = choose_tau(data, "pick", GRID, method_for, (0.01, 0.02), {"a": 1.0}, radius=0.0, resamples=100,
                     rng=np.random.default_rng(7))
    two = choose_tau(data, "pick", GRID, method_for, (0.01, 0.02), {"a": 1.0}, radius=0.0, resamples=100,
                     rng=np.random.default_rng(7))
    assert one.bootstrap == two.bootstrap


def test_the_frozen_rule_names_every_familys_radius_metric_and_grid():
    from uanb.studies.tau_rule_check import _family_rule, design

    d = design()
    assert d["tie_rule"].startswith("among the taus with the highest hit rate") and d["bootstrap"]["resamples"] == 1000
    assert _family_rule("cliport") == {"radius": 0.0015, "metric": "l2", "head": "pick"}
    assert _family_rule("peract") == {"radius": 0.02, "metric": "linf", "head": "translation"}
    assert d["families"]["peract"]["taus_cm"] == [3, 4, 5, 6]  # no one-cell tau
    assert d["test_trigger"]["seeds"].startswith("fresh test seeds 16000-16099")


def test_validation_scores_average_the_sweeps_rows_over_tasks_per_tau():
    from uanb.studies.tau_rule_check import validation_scores

    rows = [{"method": "ua_pick_cal@1", "reward": 0.2, "task": "a"},
            {"method": "ua_pick_cal@1", "reward": 0.4, "task": "b"},
            {"method": "ua_pick_cal@2", "reward": 0.5, "task": "a"},
            {"method": "greedy", "reward": 0.9, "task": "a"}]
    scores = validation_scores(rows, "ua_pick_cal", (1.0, 2.0, 3.0), "reward")
    assert scores["1"] == pytest.approx(0.3) and scores["2"] == 0.5 and np.isnan(scores["3"])


def test_a_level_without_validation_is_refused_with_the_command_to_validate_it(monkeypatch, tmp_path):
    import json

    from uanb.studies import premise_dial_levels, tau_rule_check

    (tmp_path / "v.json").write_text(json.dumps({"levels": {}}))
    monkeypatch.setattr(premise_dial_levels, "output_path", lambda run, root=None: tmp_path / "v.json")
    with pytest.raises(ValueError, match="premise_dial_levels --run cliport --level 2"):
        tau_rule_check.check_level("cliport", 2)


def test_the_rule_test_runs_the_committed_taus_on_its_own_fresh_seeds_only_after_its_preregistration(
        monkeypatch, tmp_path):
    from uanb.studies import tau_rule_test as t
    from uanb.studies.preregistration import PreregistrationError

    taus = t.taus()
    assert taus == {"ua_pick_cal": 2.0, "ua_pick_cal_rule": 7.0}  # 08_tau_rule_cliport.json: swept 2, rule 7
    methods = {m.name: m for m in t.family().final_methods({})}
    assert set(methods) == {"greedy", "ua_pick_cal", "ua_pick_cal_rule"}
    assert methods["ua_pick_cal_rule"].tau == pytest.approx(7 * 0.003125) and methods["ua_pick_cal"].closed
    plan = t.study(run_dir=tmp_path).test_plan(t.tasks(), t.N_SEEDS, {}, t.temperatures(), split="test",
                                               first_seed=t.first_seed())
    assert all(s == list(range(16000, 16100)) for s in plan["seeds"].values())
    monkeypatch.setattr(t, "preregistration_path", lambda name="cliport": tmp_path / "missing.json")
    monkeypatch.setattr(t, "study", lambda workers=2, run_dir=None, name="cliport": t.Study(
        t.family(), tmp_path / "run", weights="cliport-ravens6-1000", workers=1, bf16=False))
    with pytest.raises(PreregistrationError, match="no pre-registration"):
        t.test(workers=1)


def test_rvt_expert_candidates_are_recovered_from_the_per_view_gaussian_targets():
    import torch

    from uanb.heads.rvt import TARGET_SIGMA_PX, gaussian_target, translation_space
    from uanb.sim.rlbench.geometry import voxel_to_world
    from uanb.sim.rlbench.views import view_pixels
    from uanb.studies.tau_rule_check import expert_candidates

    space = translation_space()
    voxels = [(10, 25, 3), (40, 7, 20)]
    targets = [gaussian_target(torch.from_numpy(view_pixels(voxel_to_world(np.array(v)), 128)), 128,
                               TARGET_SIGMA_PX).numpy().astype(np.float16) for v in voxels]
    got = expert_candidates(targets, space)
    assert [tuple(int(i) for i in np.unravel_index(g, (50, 50, 50))) for g in got] == voxels


def test_the_peract_style_rule_test_runs_sparse_algorithm_2_at_both_taus_on_every_task_of_study_05():
    from uanb.studies import tau_rule_test as t

    assert t.taus("peract") == {"sparse_cal": 5.0, "sparse_cal_rule": 4.0}  # 08_tau_rule_peract.json
    methods = {m.name: m for m in t.family("peract").final_methods({})}
    assert methods["sparse_cal_rule"].selector == methods["sparse_cal"].selector == "sparse"
    assert methods["sparse_cal_rule"].tau == pytest.approx(0.04) and methods["sparse_cal"].tau == pytest.approx(0.05)
    assert len(t.tasks("peract")) == 11 and "reach_target" not in t.primary_tasks("peract")
    assert t.preregistration_path("peract").name == "08_tau_rule_peract_preregistration.json"
    with pytest.raises(ValueError, match="study must be one of"):
        t.spec("rvt")
