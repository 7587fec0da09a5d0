"""The premise dial's design, level rule and snapshot rows."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from uanb.studies import premise_dial as dial


def _rows(temps):
    return [{"step": 1000 * (i + 1), "median_T": t} for i, t in enumerate(temps)]


def test_the_level_rule_takes_the_nearest_snapshot_to_each_target():
    assert dial.choose_levels(_rows([1.1, 1.6, 2.8, 4.0, 6.5])) == {1: 2000, 2: 3000, 3: 5000}


def test_a_tie_goes_to_the_earlier_snapshot():
    assert dial.choose_levels(_rows([1.0, 2.0]), targets=(1.5,)) == {1: 1000}


def test_a_higher_target_whose_snapshot_is_taken_takes_the_next_later_one():
    # every snapshot is nearest 1.5: level 2 and 3 move on to the next later free ones
    got = dial.choose_levels(_rows([1.2, 1.3, 1.4]))
    assert got[1] == 3000 and 2 not in got and 3 not in got, got
    got = dial.choose_levels(_rows([1.5, 1.6, 1.7]))
    assert got == {1: 1000, 2: 3000}, got


def test_the_design_is_frozen_once_written(tmp_path):
    path = tmp_path / "design.json"
    dial.write_design(path)
    assert dial.write_design(path) == path  # unchanged: accepted
    entry = dial.registered("peract", path)
    assert entry["config"]["parent"] == "peract-rlbench11" and entry["config"]["augment"] is False
    assert dial.registered("peract-control", path)["config"]["label_smoothing"] == 0.1
    edited = json.loads(path.read_text())
    edited["runs"]["peract"]["config"]["lr"] = 1e-2
    path.write_text(json.dumps(edited))
    with pytest.raises(ValueError, match="frozen"):
        dial.write_design(path)


def test_the_committed_design_is_the_one_this_code_makes():
    assert dial.design_path().is_file(), "figures/paper/09_design.json is not committed"
    assert json.loads(dial.design_path().read_text()) == json.loads(json.dumps(dial.design()))


def test_nll_at_a_higher_temperature_of_an_overconfident_head_is_lower():
    rng = np.random.default_rng(0)
    z = rng.standard_normal((200, 10)).astype(np.float32) * 20  # sharp, random: over-confident
    t = rng.integers(0, 10, 200)
    assert dial.nll({"h": z}, {"h": t}, 5.0) < dial.nll({"h": z}, {"h": t}, 1.0)
    lp = torch.log_softmax(torch.from_numpy(z), 1)[torch.arange(200), torch.from_numpy(t)]
    assert dial.nll({"h": z}, {"h": t}, 1.0) == pytest.approx(float(-lp.mean()), rel=1e-6)


@pytest.mark.usefixtures("one_thread_and_tmp_demo_cache")
def test_a_snapshot_row_fits_one_shared_temperature_per_task_and_measures_the_gap():
    from uanb.heads.pretrained import load_peract
    from uanb.train import demos as demo_io
    from uanb.train.keyframes import Keyframes
    from uanb.train.peract import FAMILY, PerActTrainConfig

    config = PerActTrainConfig(tasks=("reach_target",), bf16=False)
    sets = {split: Keyframes(demo_io.ensure_all([demo_io.DemoSet("reach_target", split, 2)], progress=False))
            for split in ("calibration", "validation", "train")}
    row = dial.keyframe_snapshot_row(7, load_peract(), FAMILY, config, sets)
    assert row["step"] == 7 and set(row["temperatures"]) == {"reach_target"}
    assert row["median_T"] == row["temperatures"]["reach_target"] > 0
    assert row["calibration_nll_fitted"] <= row["calibration_nll_T1"] + 1e-6, "the fit did not lower its own NLL"
    assert row["gap"] == pytest.approx(row["heldout_nll_T1"] - row["train_nll_T1"])


def test_a_snapshot_whose_median_t_is_not_finite_is_never_a_level():
    rows = _rows([1.4, float("nan"), 3.1])
    assert dial.choose_levels(rows) == {1: 1000, 2: 3000}


@pytest.mark.usefixtures("one_thread_and_tmp_demo_cache")
def test_a_cliport_snapshot_row_fits_the_pick_temperature_per_task_and_measures_the_gap():
    from uanb.heads.pretrained import load_cliport
    from uanb.train import demos as demo_io

    task = "stack-block-pyramid-seq-seen-colors"
    sets = {split: demo_io.load(demo_io.ensure_all([demo_io.DemoSet(task, split, 1)], progress=False))
            for split in ("calibration", "validation", "train")}
    row = dial.cliport_snapshot_row(3, load_cliport(), sets, [task])
    assert row["step"] == 3 and set(row["temperatures"]) == {task}
    assert row["median_T"] == row["temperatures"][task] > 0
    assert row["calibration_nll_fitted"] <= row["calibration_nll_T1"] + 1e-6, "the fit did not lower its own NLL"
    assert row["gap"] == pytest.approx(row["heldout_nll_T1"] - row["train_nll_T1"])
    with pytest.raises(ValueError, match="no calibration demonstrations of 'packing-seen-objects-seq'"):
        dial.cliport_snapshot_row(3, load_cliport(), sets, [task, "packing-seen-objects-seq"])


def test_the_cliport_run_is_registered_and_runnable_from_the_command_line():
    assert "cliport" in dial.RUNS and dial.registered("cliport")["family"] == "cliport"
    with pytest.raises(SystemExit):  # argparse exits on an unknown run
        dial.main(["--run", "nonsense"])


def test_the_levels_of_the_committed_keyframe_runs_follow_the_rule_and_are_committed():
    from uanb.studies import premise_dial_levels as levels

    assert levels.level_steps("peract") == {1: 1000, 2: 2000, 3: 5000}
    assert levels.level_steps("peract-control") == {3: 5000}  # the primary's top-level step
    for run, steps in (("peract", (1, 2, 3)), ("peract-control", (3,))):
        for level in steps:
            step, stem = levels.level_weights(run, level)
            assert stem.name == f"{run}-step-{step:06d}" and stem.with_suffix(".pt").is_file()
    with pytest.raises(ValueError, match=r"no level 1; its levels by the design.s rule: \{3: 5000\}"):
        levels.level_weights("peract-control", 1)
    with pytest.raises(ValueError, match="unknown run 'rvt'; the design's runs: peract, peract-control, cliport"):
        levels.level_weights("rvt", 1)


def test_the_level_sweep_is_the_one_the_design_registers():
    from uanb.studies import premise_dial_levels as levels
    from uanb.studies.cliport.family import MAIN_TASKS

    design = json.loads(dial.design_path().read_text())["evaluation"]["tau_sweep"]
    for run, unit, variants in (("peract", "cm", ["sparse_T1", "sparse_cal", "exact_cal"]),
                                ("cliport", "px", ["ua_pick_T1", "ua_pick_cal"])):
        family, sweep = levels.study_family(run), levels.sweeps()[run]
        assert list(family.taus) == [float(t) for t in design[run][f"tau_{unit}"]] == list(sweep.taus)
        assert sweep.seeds == design[run]["seeds_per_task"] and family.tau_unit == unit
        assert [v.name for v in family.swept_variants] == variants == list(sweep.variants)
        assert [v.calibrated for v in family.variants] == [False, True, True][:len(variants)]
    assert levels.sweeps()["cliport"].tasks == tuple(MAIN_TASKS) and levels.sweeps()["peract"].calibration == 25


def test_a_smaller_level_sweep_never_writes_beside_the_registered_one():
    from uanb.studies import premise_dial_levels as levels

    with pytest.raises(ValueError, match="must name out_root"):
        levels.validate_level("peract", 3, n_seeds=2)


def test_the_colour_shift_report_names_the_colour_words_no_training_instruction_held():
    from uanb.heads.language import Tokenizer
    from uanb.sim.objects.palette import SEEN_COLORS, UNSEEN_COLORS
    from uanb.studies import premise_dial_levels as levels

    tokenizer = Tokenizer(tasks=["put-block-in-bowl-seen-colors"])  # templates hold every colour word
    report = levels.colour_words(tokenizer, ["put-block-in-bowl-unseen-colors", "put-block-in-bowl-seen-colors"],
                                 n_seeds=3)
    unseen, seen = report["put-block-in-bowl-unseen-colors"], report["put-block-in-bowl-seen-colors"]
    assert unseen["instructions"] == 3 and unseen["unknown_to_tokenizer"] == []
    assert unseen["in_vocabulary_never_in_training"]
    assert set(unseen["in_vocabulary_never_in_training"]) <= set(UNSEEN_COLORS) - set(SEEN_COLORS)
    assert seen["in_vocabulary_never_in_training"] == []
    narrow = Tokenizer(sentences=["put the blocks in a bowl"])
    words = levels.colour_words(narrow, ["put-block-in-bowl-unseen-colors"], n_seeds=3)
    assert words["put-block-in-bowl-unseen-colors"]["unknown_to_tokenizer"]  # colours become <unk>


def test_the_level_command_line_takes_a_level_or_the_shift():
    from uanb.studies import premise_dial_levels as levels

    assert levels.main(["--run", "peract"]) == 2
    assert levels.main(["--shift", "--run", "peract", "--level", "1"]) == 2
    assert levels.main(["--run", "peract-control", "--level", "1"]) == 2  # no such level: a clear error
    with pytest.raises(ValueError, match="must name out_root"):
        levels.shift_stage(n_calibration=3)


def test_h1_is_an_exact_one_sided_spearman_test_over_all_snapshots():
    from uanb.studies import premise_dial_report as report

    rising = report.h1_spearman(_rows([1.0, 2.0, 3.0, 4.0, 5.0]))
    assert rising["rho"] == pytest.approx(1.0) and rising["p_one_sided"] == pytest.approx(1 / 120)
    peaked = report.h1_spearman(_rows([5.27, 8.37, 17.18, 16.31, 15.30]))  # the CLIPort-style run's shape
    assert peaked["rho"] == pytest.approx(0.6) and peaked["p_one_sided"] == pytest.approx(21 / 120)
    assert report.h1_spearman(_rows([1.0, 2.0]))["rho"] is None


def test_the_level_note_says_where_the_top_level_lies_against_the_papers_range():
    from uanb.studies import premise_dial_report as report

    def rows(temps):
        return [{**r, "heldout_nll_T1": 1.0, "heldout_nll_fitted": 1.0, "gap": 0.0} for r in _rows(temps)]

    assert "inside the paper's PerAct range" in report.level_rows("peract", rows([2.0, 3.0, 4.0]))[1]
    assert "above the paper's PerAct range" in report.level_rows("cliport", rows([5.0, 9.0, 17.0]))[1]
    assert "only partly reached" in report.level_rows("cliport", rows([1.1, 1.3, 2.0]))[1]


def test_the_pre_registration_waits_for_every_level_and_each_part_plans_its_own_fresh_seeds(monkeypatch, tmp_path):
    from uanb.studies import premise_dial_test as t

    parts = t.level_parts()
    assert [t.part_name(r, lv) for r, lv in parts] == ["peract-L1", "peract-L2", "peract-L3", "peract-control-L3",
                                                         "cliport-L1", "cliport-L2", "cliport-L3"]
    missing = t.missing_validations()
    if missing:  # committed validations so far: the gate-keeping refusal names what is left
        with pytest.raises(ValueError, match="every level is validated before the pre-registration; not yet: "
                                             + missing[0]):
            t.preregister()
    study = t.level_study("cliport", 1, runs=tmp_path)
    v = t.validation("cliport", 1)
    plan = t.level_plan("cliport", 1, study, dict(v["temperatures"]))
    taus = {m["name"]: m["tau"] for m in plan["methods"]}
    assert taus["greedy"] is None
    assert taus["ua_pick_cal"] == pytest.approx(v["sweep"]["chosen"]["ua_pick_cal"] * 0.003125)
    assert all(s == list(range(14000, 14200)) for s in plan["seeds"].values()) and plan["inference"] == "fp32"
    with pytest.raises(ValueError, match="has no temperatures for"):
        t.level_temperatures("cliport", 1, study, fit_missing=False)  # the distractor task is fitted at registration
    shift = t.shift_plan(t.shift_study())
    assert len(shift["seeds"]) == 8 and {m["name"] for m in shift["methods"]} == {"greedy", "ua_pick_T1", "ua_pick_cal"}
