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


def _registered_seeds(prefix: str) -> set[int]:
    plan = json.loads((PAPER / f"{prefix}_preregistration.json").read_text())["plan"]
    return {int(s) for seeds in plan["seeds"].values() for s in seeds}


@pytest.mark.parametrize("path", [p for p in RECORD_FILES if "_test." in p.name], ids=lambda p: p.name)
def test_every_committed_test_seed_lies_in_the_range_its_preregistration_names(path):
    registered = _registered_seeds(path.name.split("_")[0])
    seeds = {int(r["seed"]) for r in read_compact(path)}
    outside = sorted(seeds - registered)
    assert not outside, f"{path.name}: seeds outside its pre-registration: {outside[:5]}"


@pytest.mark.parametrize("path", [p for p in RECORD_FILES if "_validation." in p.name], ids=lambda p: p.name)
def test_committed_validation_records_hold_no_test_seed(path):
    from uanb.sim.splits import SPLITS

    seeds = {int(r["seed"]) for r in read_compact(path)}
    assert not [s for s in seeds if s in SPLITS["test"]], f"{path.name} holds test-split seeds"
