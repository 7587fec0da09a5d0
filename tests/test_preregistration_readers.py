"""Readers apply the gate's rules: the committed, unchanged pre-registration decides what is
reported, every record's configuration id is recomputed from it, and the plan pins the precision."""

from __future__ import annotations

import json
import subprocess

import pytest

from uanb.artifacts import repo_root
from uanb.evaluate.records import read_compact
from uanb.studies import preregistration as pr

PAPER = repo_root() / "figures" / "paper"
STUDIES = (("04", "cliport"), ("05", "peract"), ("06", "rvt"))


@pytest.mark.parametrize("prefix, family", STUDIES)
def test_every_committed_test_record_has_the_id_its_preregistration_gives(prefix, family):
    """This also proves each format-1 plan's precision (LEGACY_INFERENCE) from its records."""
    path = PAPER / f"{prefix}_preregistration.json"
    pr.check_record_ids(read_compact(PAPER / f"{prefix}_{family}_test.jsonl.gz"), path)


def test_records_whose_ids_were_replaced_are_refused():
    path = PAPER / "06_preregistration.json"
    records = read_compact(PAPER / "06_rvt_test.jsonl.gz")[:50]
    forged = [{**r, "config_id": "f" * 16} for r in records]
    with pytest.raises(ValueError, match="not made under the registered plan"):
        pr.check_record_ids(forged, path)


def test_the_gate_refuses_another_precision_than_the_plan_pins():
    path = PAPER / "05_preregistration.json"
    plan = dict(json.loads(path.read_text())["plan"])
    assert pr.require_preregistered(path, {**plan, "format": 2, "inference": "bf16"}).path == str(path)
    with pytest.raises(pr.PreregistrationError, match="inference"):
        pr.require_preregistered(path, {**plan, "format": 2, "inference": "fp32"})


def test_new_plans_carry_their_format_and_precision():
    plan = pr.make_plan("abc", "sim-1", {"t": {"h": 1.0}}, [{"name": "greedy"}], {"t": [13100]}, inference="fp32")
    assert plan["format"] == pr.PLAN_FORMAT == 2 and plan["inference"] == "fp32"
    assert pr.plan_inference("any.json", plan) == "fp32"


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


def test_a_reader_refuses_a_preregistration_edited_after_its_commit(tmp_path):
    path = tmp_path / "04_preregistration.json"
    body = {"plan": {}, "analysis": {"reporting_prefixes": [100, 200]}}
    path.write_text(json.dumps(body))
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", path.name)
    _git(tmp_path, "-c", "user.name=k", "-c", "user.email=k@k", "-c", "commit.gpgsign=false", "commit", "-qm", "plan")
    assert pr.read_registered(path)["analysis"]["reporting_prefixes"] == [100, 200]
    path.write_text(json.dumps({**body, "analysis": {"reporting_prefixes": [50]}}))
    with pytest.raises(pr.PreregistrationError, match="not committed"):
        pr.read_registered(path)
    from uanb.studies.cliport import reporting_prefixes

    with pytest.raises(pr.PreregistrationError):
        reporting_prefixes(path)


def test_the_pinned_formula_1_simulator_version_is_the_one_the_committed_ravens_plan_names():
    plan = json.loads((PAPER / "04_preregistration.json").read_text())["plan"]
    assert plan["sim_version"] == pr.FORMULA_1_SIM_VERSION


def test_writing_a_plan_of_another_precision_over_a_registered_one_is_refused(tmp_path):
    plan = pr.make_plan("abc", "sim-1", {"t": {"h": 1.0}}, [{"name": "greedy", "kind": "greedy"}], {"t": [13100]},
                        inference="bf16")
    path = pr.write_preregistration(tmp_path / "p.json", plan, {"a": 1})
    assert pr.write_preregistration(path, plan, {"a": 1}) == path
    with pytest.raises(pr.PreregistrationError, match="another plan"):
        pr.write_preregistration(path, {**plan, "inference": "fp32"}, {"a": 1})
