"""A study's committed files: what export writes, CommittedStudy reads back to the same tables,
the τ choice is recomputed from the records, and the test stage stops at a pre-registered prefix."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from test_studies_cliport import _record, _stub_study, _synthetic_collect

from uanb.artifacts import to_jsonable
from uanb.sim import splits
from uanb.studies import cliport as st
from uanb.studies import committed, pipeline

TASK = "stack-block-pyramid-seq-seen-colors"
TAUS = (2, 5)
SETTINGS = {"n_calibration": 2, "calibration_sizes": [1, 2], "n_holdout": 2, "n_validation": 3, "taus_px": list(TAUS)}


def _live(tmp_path, monkeypatch):
    """A live study of one task on synthetic spools, with synthetic sweep and test records."""
    _synthetic_collect(monkeypatch)
    study = _stub_study(tmp_path / "run")
    checkpoint = study.policy.checkpoint_hash
    rng = np.random.default_rng(0)
    val = []
    for s in splits.validation_seeds("sweep", SETTINGS["n_validation"]):
        for m in pipeline.sweep_method_names(st.CLIPORT, TAUS):
            reward = 0.2 * rng.integers(0, 6) if m != "ua_pick_cal@5" else 1.0  # τ = 5 wins for ua_pick_cal
            val.append({**_record(TASK, s, m, ["grasped target"], [reward]), "checkpoint_hash": checkpoint})
        for n in SETTINGS["calibration_sizes"]:
            m = pipeline.size_gain_method("ua_pick_cal", 5, n)
            val.append({**_record(TASK, s, m, ["missed"], [0.0]), "checkpoint_hash": checkpoint})
    study.validation_store().append(val)
    from uanb.evaluate import summarize

    rows = summarize(val, bootstrap=False)
    chosen = pipeline.choose_taus(st.CLIPORT, rows, TAUS)
    pipeline.save_json(study.run_dir / "taus.json", {"chosen": chosen, "rows": rows, "tasks": [TASK],
                                                     "validation_seeds": SETTINGS["n_validation"]})
    methods = [m.name for m in st.final_methods(chosen)]
    test = [{**_record(TASK, s, m, ["grasped target"], [float(rng.integers(0, 2))]), "checkpoint_hash": checkpoint}
            for s in splits.seeds("development", 7) for m in methods]
    study.test_store().append(test)
    return study, chosen


def test_export_and_read_back(tmp_path, monkeypatch):
    study, chosen = _live(tmp_path, monkeypatch)
    assert chosen["ua_pick_cal"] == 5.0 and chosen["authors_window"] == 5.0
    dest = tmp_path / "figures"
    dest.mkdir()
    files = committed.export(study, dest, "04", [TASK], [TASK], SETTINGS)
    from uanb.evaluate.records import write_compact

    write_compact(files["test"], study.test_store().records())
    committed.record_in_manifest(files["test"])  # as the test stage does after each chunk
    back = committed.CommittedStudy(st.CLIPORT, dest, "04", prefixes=(2, 5))
    back._policy = study.policy
    # temperatures and the calibration table
    assert back.temperatures([TASK], 2) == study.temperatures([TASK], 2)
    rows, pairs = study.calibration_table([TASK], 2)
    rows_b, pairs_b = back.calibration_table([TASK], 2)
    assert json.dumps(rows_b, sort_keys=True) == json.dumps(to_jsonable(rows), sort_keys=True)
    assert set(pairs_b) == set(pairs)
    for k in pairs:
        np.testing.assert_array_equal(pairs_b[k][0], pairs[k][0])
        np.testing.assert_array_equal(pairs_b[k][1], pairs[k][1])
    assert back.size_study([TASK], [1, 2], 2) == to_jsonable(study.size_study([TASK], [1, 2], 2))
    held = back.heldout_rows([TASK], 2, 2)
    assert {(r["head"], r["temperature"]) for r in held} == {(h, t) for h in ("pick", "place")
                                                              for t in ("T=1", "fitted")}
    for r in held:
        assert r["demos"] == 2 and r["nll_ci"][0] <= r["nll"] <= r["nll_ci"][1]
    # the τ sweep, recomputed from the compact records
    temps = back.temperatures([TASK], 2)[0]
    again, sweep_rows = back.sweep([TASK], SETTINGS["n_validation"], temps, TAUS)
    assert again == chosen and len(sweep_rows) == len(pipeline.sweep_method_names(st.CLIPORT, TAUS))
    gain = back.size_gain([TASK], [1, 2], SETTINGS["n_validation"], 5)
    assert {r["n_demos"] for r in gain} == {1, 2}
    # the test stage: 7 seeds complete → the largest prefix reached is 5
    recs = back.test([TASK], 7, chosen, temps)
    assert sorted({r["seed"] for r in recs}) == splits.seeds("development", 5)
    assert len(recs) == 5 * len(st.final_methods(chosen))
    with pytest.raises(RuntimeError, match="smallest pre-registered prefix"):
        committed.CommittedStudy(st.CLIPORT, dest, "04", prefixes=(10,)).test([TASK], 7, chosen, temps)
    # nothing can be fitted or spooled from the committed files
    with pytest.raises(RuntimeError, match="no spooled logits"):
        back.calibration_data(TASK, 3)
    with pytest.raises(ValueError, match="n_calibration = 2, not 5"):
        back.calibration_table([TASK], 5)


def test_a_tampered_choice_is_refused(tmp_path, monkeypatch):
    study, chosen = _live(tmp_path, monkeypatch)
    dest = tmp_path / "figures"
    dest.mkdir()
    files = committed.export(study, dest, "04", [TASK], [TASK], SETTINGS)
    body = json.loads(files["study"].read_text())
    body["taus"]["chosen"]["ua_pick_cal"] = 2.0
    files["study"].write_text(json.dumps(body))
    back = committed.CommittedStudy(st.CLIPORT, dest, "04")
    back._policy = study.policy
    with pytest.raises(ValueError, match="recomputed from the records chose"):
        back.sweep([TASK], SETTINGS["n_validation"], {}, TAUS)


def test_missing_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="04_study.json"):
        committed.CommittedStudy(st.CLIPORT, tmp_path, "04")



def test_the_committed_heldout_table_is_regenerated_from_the_committed_pairs():
    """``heldout_display`` of the committed CLIPort-style study's held-out rows (recomputed from
    its pairs, seeded bootstrap) gives the committed table cell for cell."""
    import csv

    from uanb.artifacts import repo_root
    from uanb.evaluate.summary import heldout_display

    paper = repo_root() / "figures" / "paper"
    study = st.study_for("committed", None, paper)
    settings = json.loads((paper / "04_study.json").read_text())["settings"]
    rows = heldout_display(study.heldout_rows(list(st.MAIN_TASKS), settings["n_calibration"], settings["n_holdout"]),
                           neighbourhood="τ-box")
    with open(paper / "04_heldout_calibration.csv", newline="", encoding="utf-8") as fh:
        committed_rows = list(csv.DictReader(fh))
    assert [{k: str(v) for k, v in r.items()} for r in rows] == committed_rows


@pytest.mark.parametrize("family", ["cliport", "peract", "rvt"])
def test_a_committed_study_runs_its_live_pictures_in_the_precision_asked_for(family):
    """What a committed study computes live (step-by-step cases, views) runs the head in the
    ``precision`` the notebook names; ``"trained"`` leaves it to the weights for the CLIPort-style
    study and, for the keyframe studies, takes the precision their pre-registration pins (bf16
    for PerAct-style, fp32 for RVT-style, whose records ran in fp32). The policy itself is not
    built: its factory carries the choice."""
    from uanb.artifacts import repo_root
    from uanb.studies.keyframe import run as keyframe_run

    paper = repo_root() / "figures" / "paper"
    if family == "cliport":
        make = lambda precision: st.study_for("committed", None, paper, precision=precision)  # noqa: E731
    else:
        make = lambda precision: keyframe_run.study_for(family, "committed", None, paper,  # noqa: E731
                                                        precision=precision)
    registered = {"cliport": "trained", "peract": True, "rvt": False}[family]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # bf16 without native kernels: the replay warns it is slow
        assert [make(p).bf16 for p in ("fp32", "bf16", "trained")] == [False, True, registered]
    with pytest.raises(ValueError, match="unknown precision"):
        make("fp16")


def test_committed_episode_records_are_named_by_their_head_family():
    """Each study's committed test and validation records carry its head family's name; its other
    files (pre-registration, fits, pairs, settings) only the notebook's number."""
    from uanb.artifacts import repo_root
    from uanb.studies.keyframe import peract, rvt

    assert committed.file_name("06", "rvt", "test.jsonl.gz") == "06_rvt_test.jsonl.gz"
    assert committed.file_name("06", "rvt", "calibration.json") == "06_calibration.json"
    with pytest.raises(ValueError, match="unknown committed study file"):
        committed.file_name("06", "rvt", "records.jsonl.gz")
    with pytest.raises(ValueError, match="family"):
        committed.file_name("06", "", "test.jsonl.gz")
    paper = repo_root() / "figures" / "paper"
    for prefix, family in ((st.RECORDS_PREFIX, st.CLIPORT), (peract.RECORDS_PREFIX, peract.PERACT),
                           (rvt.RECORDS_PREFIX, rvt.RVT)):
        p = committed.paths(paper, prefix, family.name)
        assert all(family.name in p[k].name for k in ("test", "validation"))
        assert all(p[k].is_file() for k in p), prefix
