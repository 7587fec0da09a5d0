"""PerAct's exact arm: Algorithm 1 at τ wider than one voxel, against greedy and the sparse arm,
on its own test range, with the PerAct-style study's sparse τ and method definitions."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uanb.evaluate.decoding import check_neighbourhood
from uanb.geometry import OneCellNeighbourhoodError
from uanb.studies.keyframe import peract, peract_exact
from uanb.studies.pipeline import sweep_method_names

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "figures" / "paper"


def test_the_sparse_arm_is_the_05_study_s_registered_sparse_cal_method():
    plan = json.loads((PAPER / "05_preregistration.json").read_text())["plan"]
    registered = {m["name"]: m for m in plan["methods"]}["sparse_cal"]
    ours = {m.name: m for m in peract_exact.PERACT_EXACT.final_methods({"exact_cal": 4.0})}["sparse_cal"]
    assert ours.to_dict() == registered  # the same configuration: τ 5 cm, k, search cube, calibrated
    assert peract_exact.SPARSE_TAU_CM == 100 * registered["tau"]


def test_every_swept_tau_is_more_than_one_voxel_and_two_centimetres_would_be_refused():
    grid = peract_exact.PERACT_EXACT.grids["translation"]
    for tau in peract_exact.TAUS_CM:
        check_neighbourhood(peract_exact.ua_method("exact_cal", tau, name=f"exact_cal@{tau:g}"), "translation", grid)
    with pytest.raises((ValueError, OneCellNeighbourhoodError), match="one-cell"):
        check_neighbourhood(peract_exact.ua_method("exact_cal", 2.0, name="exact_cal_new@2"), "translation", grid)


def test_the_sweep_runs_greedy_and_exact_algorithm_1_only_and_the_sparse_tau_cannot_move():
    family = peract_exact.PERACT_EXACT
    assert sweep_method_names(family, family.taus) == ["greedy", "exact_cal@3", "exact_cal@4", "exact_cal@5",
                                                       "exact_cal@6"]
    with pytest.raises(ValueError, match="fixed τ 5"):
        family.final_taus({"exact_cal": 4.0, "sparse_cal": 3.0})
    with pytest.raises(ValueError, match="unknown variant"):
        peract_exact.ua_method("authors_division", 2.0)
    assert peract_exact.ua_method("exact_cal", 4.0).to_dict() == peract.ua_method("exact_cal", 4.0).to_dict()


def test_paper_mode_tests_on_the_arm_s_own_fresh_seeds(tmp_path):
    from uanb.sim.splits import TEST_RANGES
    from uanb.studies.keyframe.peract_exact_run import ExactArmRun

    run = ExactArmRun("paper", tmp_path / "run", 1, None, tmp_path / "records", precision="fp32")
    assert run.split == "test" and run.first_seed == 13_100 == TEST_RANGES["peract-exact"][0]
    assert run.records_prefix == "05b" and run.n_test == 100
    quick = ExactArmRun("quick", tmp_path / "quick", 1, None, tmp_path / "records", precision="fp32")
    assert quick.split == "development" and quick.first_seed is None


def _record(task: str, method: str, index, greedy) -> dict:
    return {"task": task, "method": method, "seed": 1,
            "step_records": [{"heads": [{"head": "translation", "index": list(index), "greedy_index": list(greedy)},
                                        {"head": "rot_x", "index": [3], "greedy_index": [4]}]}]}


def test_moved_fraction_counts_translation_keyframes_off_the_argmax():
    records = [_record("a", "exact_cal", (1, 2, 3), (1, 2, 3)), _record("b", "exact_cal", (1, 2, 4), (1, 2, 3)),
               _record("a", "greedy", (0, 0, 0), (0, 0, 0))]
    moved = peract_exact.moved_fraction(records)
    assert moved == {"exact_cal": {"keyframes": 2, "moved": 0.5}, "greedy": {"keyframes": 1, "moved": 0.0}}


def test_results_refuse_without_a_committed_preregistration(tmp_path):
    from uanb.studies.preregistration import PreregistrationError

    with pytest.raises(PreregistrationError, match="no pre-registration"):
        peract_exact.results(tmp_path, tmp_path / "05b_preregistration.json")


def test_tables_name_a_one_voxel_arm_so_and_only_at_a_one_voxel_tau():
    from uanb.studies.keyframe import analysis as peract_analysis

    one_voxel = peract_analysis.arm_labels(peract.PERACT, {"sparse_T1": 5, "sparse_cal": 5, "exact_T1": 2,
                                                           "exact_cal": 2, "authors_division": 2})
    assert one_voxel["exact_cal"] == "exact_cal (one-voxel neighbourhood)"
    assert one_voxel["authors_division"] == "authors_division (one-voxel neighbourhood)"
    assert one_voxel["sparse_cal"] == "sparse_cal" and one_voxel["greedy"] == "greedy"
    wider = peract_analysis.arm_labels(peract.PERACT, {"sparse_T1": 5, "sparse_cal": 5, "exact_T1": 3,
                                                       "exact_cal": 3, "authors_division": 3})
    assert wider["exact_cal"] == "exact_cal"


def test_every_study_lists_its_deviations_and_none_is_an_answer():
    from uanb.studies import deviations

    assert any("percentile" in r["what changed after the pre-registration"] for r in deviations.deviation_rows("04"))
    assert any("one-voxel" in r["what changed after the pre-registration"] for r in deviations.deviation_rows("05"))
    assert deviations.deviation_rows("05b") == [{"date": "—", "what changed after the pre-registration": "none",
                                                 "effect": "—"}]
    with pytest.raises(ValueError, match="no study '07'"):
        deviations.deviation_rows("07")
