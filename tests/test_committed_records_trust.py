"""Committed records prove what made them: a checksum manifest every reader checks, each
episode at most once, and every test seed inside the range its pre-registration names."""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

import pytest

from uanb.artifacts import repo_root
from uanb.evaluate.records import read_compact
from uanb.studies import committed

PAPER = repo_root() / "figures" / "paper"
RECORD_FILES = sorted(PAPER.glob("*.jsonl.gz"))


def test_the_manifest_lists_every_committed_records_file_with_its_sha256():
    listed = committed.read_manifest(PAPER)
    assert sorted(listed) == [p.name for p in RECORD_FILES]
    for path in RECORD_FILES:
        committed.check_manifest(path)


def _copy(tmp_path: Path, name: str) -> Path:
    shutil.copy(PAPER / name, tmp_path / name)
    shutil.copy(PAPER / committed.MANIFEST, tmp_path / committed.MANIFEST)
    return tmp_path / name


def _append_rows(path: Path, rows: list[dict]) -> None:
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        text = fh.read()
    text += "".join(json.dumps(r, sort_keys=True, separators=(",", ":")) + "\n" for r in rows)
    with gzip.open(path, "wt", encoding="utf-8") as fh:
        fh.write(text)


def test_a_records_file_changed_after_it_was_written_is_refused(tmp_path):
    path = _copy(tmp_path, "06_rvt_test.jsonl.gz")
    first = json.loads(gzip.open(path, "rt").readline())
    _append_rows(path, [{**first, "seed": 99999}])
    with pytest.raises(ValueError, match="differs from"):
        committed.read_committed_records(path)


def test_a_records_file_the_manifest_does_not_list_is_refused(tmp_path):
    path = tmp_path / "06_rvt_test.jsonl.gz"
    shutil.copy(PAPER / path.name, path)
    with pytest.raises(ValueError, match="not listed"):
        committed.read_committed_records(path)


def test_duplicate_episodes_are_refused_even_under_the_same_configuration(tmp_path):
    """500 repeats with reward 0 of one configuration's episodes once changed a table's mean
    with n unchanged; a committed file holds each episode once."""
    path = _copy(tmp_path, "06_rvt_test.jsonl.gz")
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        rows = [json.loads(line) for _, line in zip(range(500), fh)]
    _append_rows(path, [{**r, "reward": 0.0, "success": False} for r in rows])
    committed.record_in_manifest(path)  # even a manifest updated to match does not let them through
    with pytest.raises(ValueError, match="more than once"):
        committed.read_committed_records(path)


def _preregistration_of(records: str) -> str:
    """The pre-registration file of a committed test-records file: ``<prefix>_preregistration.json``,
    or the tau rule tests' own (``uanb.studies.tau_rule_test.TESTS``)."""
    from uanb.studies.tau_rule_test import TESTS

    own = {t.records: t.preregistration for t in TESTS.values()}
    return own.get(records, f"{records.split('_')[0]}_preregistration.json")


def _registered_seeds(records: str) -> set[int]:
    plan = json.loads((PAPER / _preregistration_of(records)).read_text())["plan"]
    return {int(s) for seeds in plan["seeds"].values() for s in seeds}


@pytest.mark.parametrize("path", [p for p in RECORD_FILES if "_test." in p.name], ids=lambda p: p.name)
def test_every_committed_test_seed_lies_in_the_range_its_preregistration_names(path):
    registered = _registered_seeds(path.name)
    seeds = {int(r["seed"]) for r in read_compact(path)}
    outside = sorted(seeds - registered)
    assert not outside, f"{path.name}: seeds outside its pre-registration: {outside[:5]}"


@pytest.mark.parametrize("path", [p for p in RECORD_FILES if "_validation." in p.name], ids=lambda p: p.name)
def test_committed_validation_records_hold_no_test_seed(path):
    from uanb.sim.splits import SPLITS

    seeds = {int(r["seed"]) for r in read_compact(path)}
    assert not [s for s in seeds if s in SPLITS["test"]], f"{path.name} holds test-split seeds"


def test_a_version_one_file_recompacts_to_the_same_bytes():
    """Records written before the id formula changed stay version 1, byte for byte."""
    from uanb.evaluate.records import write_compact

    path = PAPER / "06_rvt_validation.jsonl.gz"
    back = read_compact(path)
    assert {r["record_version"] for r in back} == {1} and {r["code_commit"] for r in back} == {None}
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:  # the text, not the gzip bytes (another zlib build packs them otherwise)
        again = write_compact(Path(tmp) / "again.jsonl.gz", back)
        assert gzip.decompress(again.read_bytes()) == gzip.decompress(path.read_bytes())


def test_new_records_keep_their_code_commit_and_id_formula(tmp_path):
    from uanb.evaluate.records import COMPACT_VERSION, compact, expand

    record = {"task": "open_drawer", "seed": 12000, "method": "greedy", "config_id": "abc", "checkpoint_hash": "f" * 64,
              "reward": 1.0, "success": True, "steps": 1, "truncated": False, "step_records": [],
              "code_commit": "0123abcd", "id_formula": 2}
    row = compact(record)
    assert row["v"] == COMPACT_VERSION == 2 and row["code_commit"] == "0123abcd"
    assert expand(row)["code_commit"] == "0123abcd" and expand(row)["id_formula"] == 2


@pytest.mark.parametrize("field, value", [("reward", "1"), ("reward", 1e9), ("reward", float("nan")),
                                          ("reward", -0.5), ("reward", True), ("success", "1"), ("success", 1)])
def test_a_record_with_an_outcome_that_is_not_one_is_refused(field, value):
    from uanb.evaluate.records import expand

    row = {"v": 1, "task": "t", "seed": 1, "method": "m", "config_id": "c", "checkpoint": "k", "reward": 0.5,
           "success": True, "steps": 0, "truncated": False, "distractors": False, "step_records": []}
    expand(row)
    with pytest.raises(ValueError, match=field):
        expand({**row, field: value})


def test_each_task_family_s_simulator_version_enters_the_configuration_id():
    from uanb.evaluate import greedy
    from uanb.evaluate.engine import config_ids, sim_version_for
    from uanb.sim import SIM_VERSION
    from uanb.sim.rlbench.physics import RLBENCH_SIM_VERSION

    assert sim_version_for("open_drawer") == RLBENCH_SIM_VERSION
    assert sim_version_for("open_drawer", formula=1) == SIM_VERSION
    assert sim_version_for("stack-block-pyramid-seq-seen-colors") == SIM_VERSION
    policy = type("P", (), {"checkpoint_hash": "h", "inference": "fp32"})()
    new = config_ids(policy, ["open_drawer", "stack-block-pyramid-seq-seen-colors"], [greedy()], {})
    old = config_ids(policy, ["open_drawer", "stack-block-pyramid-seq-seen-colors"], [greedy()], {}, formula=1)
    assert new[("open_drawer", "greedy")] != old[("open_drawer", "greedy")]
    assert new[("stack-block-pyramid-seq-seen-colors", "greedy")] == old[("stack-block-pyramid-seq-seen-colors",
                                                                             "greedy")]


@pytest.mark.slow  # walks the history of every records file (45 s); the files change only with a chunk commit
def test_every_committed_records_file_names_the_commits_that_made_it():
    body = json.loads((PAPER / "records_provenance.json").read_text())
    assert sorted(body["files"]) == [p.name for p in RECORD_FILES]
    for name, entry in body["files"].items():
        records = read_compact(PAPER / name)
        if {r["record_version"] for r in records} == {1}:
            assert entry["code_commit"] is None  # version-1 records dropped it: it cannot be recovered
        else:  # version-2 records keep theirs: the file names each commit its episodes were made under
            commits = sorted({r["code_commit"] for r in records})
            assert entry["code_commit"] == commits and not any(c.endswith("-dirty") for c in commits), name
        assert len(entry["first_chunk_commit"]) == 40 and len(entry["last_chunk_commit"]) == 40
        assert ("preregistration_commit" in entry) == ("_test." in name)


def _in_history(commit: str) -> bool | None:
    """Whether ``commit`` is a commit of this clone's history (None where there is no full history)."""
    import subprocess

    root = repo_root()
    shallow = subprocess.run(["git", "rev-parse", "--is-shallow-repository"], cwd=root, capture_output=True,
                             text=True)
    if shallow.returncode != 0 or shallow.stdout.strip() != "false":
        return None
    return subprocess.run(["git", "cat-file", "-e", f"{commit}^{{commit}}"], cwd=root,
                          capture_output=True).returncode == 0


def test_every_commit_the_records_name_is_in_the_history_or_declared_lost():
    """A commit a records file names is one a reader can check out, unless the file lists it among
    ``lost_commits`` and names the commit of this history that restored its bytes."""
    body = json.loads((PAPER / "records_provenance.json").read_text())
    if _in_history(body["files"][RECORD_FILES[0].name]["first_chunk_commit"]) is None:
        pytest.skip("this clone has no full git history, so the named commits cannot be looked up")
    for name, entry in body["files"].items():
        named = {entry[k] for k in ("first_chunk_commit", "last_chunk_commit", "preregistration_commit")
                 if entry.get(k)} | set(entry["code_commit"] or [])
        missing = {c for c in named if not _in_history(c)}
        assert missing == set(entry.get("lost_commits", [])), name
        if missing:
            assert _in_history(entry["restored_in"]) and "lost_history" in body, name


def test_paper_mode_04_and_07_check_their_committed_records_before_running(tmp_path):
    """A truncated records file stops notebooks 04 and 07 before their first cell, naming it."""
    from uanb.repro import reproduce

    specs = {s.name: s for s in reproduce.MANIFEST}
    for name in ("04_cliport", "07_distractors"):
        assert specs[name].paper_records is not None and specs[name].paper_records.prefix == "04"
        assert specs[name].paper_shortfall() is None  # the committed files are fine
    root = tmp_path
    (root / "figures").mkdir()
    shutil.copytree(PAPER, root / "figures" / "paper",
                    ignore=shutil.ignore_patterns("*.png", "05_*", "06_*", "0[1-3]*"))
    import subprocess

    for args in (["init", "-q"], ["add", "figures/paper/04_preregistration.json"],
                 ["-c", "user.name=k", "-c", "user.email=k@k", "-c", "commit.gpgsign=false", "commit", "-qm", "p"]):
        subprocess.run(["git", *args], cwd=root, check=True, capture_output=True)
    cut = root / "figures" / "paper" / "04_cliport_test.jsonl.gz"
    cut.write_bytes(cut.read_bytes()[: len(cut.read_bytes()) // 2])
    reason = specs["04_cliport"].paper_shortfall(root)
    assert reason is not None and "04_cliport_test.jsonl.gz" in reason
