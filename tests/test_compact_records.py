"""Compact episode records: the tables computed from the committed file equal the run's."""

from __future__ import annotations

import gzip
import json

import pytest

from uanb.evaluate import summarize
from uanb.evaluate.records import COMPACT_VERSION, compact, expand, read_compact, write_compact
from uanb.studies.cliport.analysis import failure_counts, pick_offsets


def _records():
    """Engine-shaped records of two tasks, two methods, three seeds (rewards that are not short decimals)."""
    out = []
    for task in ("stack-block-pyramid-seq-seen-colors", "stack-block-pyramid-seq-seen-colors-diff-sizes"):
        for seed in (12000, 12001, 12002):
            for method, bonus in (("greedy", 0.0), ("ua_pick_cal", 1 / 6)):
                steps = []
                for k in range(3):
                    reward = (1 / 6 if (seed + k) % 2 else 0.0) + (bonus if k == 2 else 0.0)
                    steps.append({"action": {"pick": [0.1 * k, 0.2, 0.0], "place": [0.3, 0.1, 1.0]},
                                  "outcome": ["grasped target", "missed", "grasped distractor"][(seed + k) % 3],
                                  "reward": reward,
                                  "diagnostics": {"pick_offset_m": 0.0012345 * (k + 1), "target": "block"},
                                  "heads": [{"head": "pick", "index": [10, k], "greedy_index": [11, k],
                                             "temperature": 1.3, "confidence": 0.123456789, "entropy": 2.0 / 3,
                                             "neighbourhood_mass": 0.987654321},
                                            {"head": "place", "index": [0, 5, k], "greedy_index": [0, 5, k],
                                             "temperature": 1.1, "confidence": 0.5, "entropy": 1.0,
                                             "neighbourhood_mass": None}]})
                out.append({"task": task, "seed": seed, "method": method, "config_id": "c" + method,
                            "checkpoint_hash": "ab" * 32, "reward": sum(s["reward"] for s in steps),
                            "success": seed % 2 == 0, "steps": 3, "truncated": False, "step_records": steps,
                            "wall_seconds": 1.5})
    return out


def test_tables_and_analyses_from_compact_records_equal_those_from_the_run(tmp_path):
    records = _records()
    path = write_compact(tmp_path / "test.jsonl.gz", records)
    back = read_compact(path)
    assert len(back) == len(records)
    assert summarize(back, bootstrap=False) == summarize(records, bootstrap=False)
    assert failure_counts(back) == failure_counts(records)
    offsets, offsets_back = pick_offsets(records), pick_offsets(back)
    assert offsets.keys() == offsets_back.keys()
    for key in offsets:
        assert offsets_back[key] == pytest.approx(offsets[key], abs=5e-6)  # 0.01 mm
    assert {r["distractors"] for r in back if r["task"].endswith("-diff-sizes")} == {True}


def test_compact_files_are_reproducible_byte_for_byte_and_small(tmp_path):
    records = _records()
    a = write_compact(tmp_path / "a.jsonl.gz", records).read_bytes()
    b = write_compact(tmp_path / "b.jsonl.gz", list(reversed(records))).read_bytes()
    assert a == b  # sorted rows, no name or time in the gzip header
    full = sum(len(json.dumps(r)) for r in records)
    assert len(a) < full / 10
    first = json.loads(gzip.decompress(a).decode().splitlines()[0])
    # engine records without an id_formula were keyed by the old formula: version 1, as written then
    assert first["v"] == 1 < COMPACT_VERSION and "action" not in first["step_records"][0]


def test_a_compact_record_of_another_version_is_refused():
    row = compact(_records()[0])
    with pytest.raises(ValueError, match="version"):
        expand({**row, "v": COMPACT_VERSION + 1})
