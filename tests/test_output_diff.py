"""compare-outputs reports every moved number, and nothing when two folders agree."""

from __future__ import annotations

import json
from pathlib import Path

from uanb.repro.output_diff import compare_folders


def _folder(root: Path, name: str, numbers: dict, rows: list[str]) -> Path:
    folder = root / name
    folder.mkdir()
    (folder / "nb.json").write_text(json.dumps({"numbers": numbers, "provenance": {"commit": name}}))
    (folder / "table.csv").write_text("\n".join(rows) + "\n")
    (folder / "provenance.json").write_text(json.dumps({"commit": name}))
    return folder


def test_identical_outputs_with_other_provenance_show_no_difference(tmp_path):
    a = _folder(tmp_path, "a", {"t": 1.5, "n": 3}, ["task,reward", "x,0.5"])
    b = _folder(tmp_path, "b", {"t": 1.5, "n": 3}, ["task,reward", "x,0.5"])
    assert compare_folders(a, b) == []


def test_a_moved_number_a_lost_key_and_a_changed_cell_are_each_reported(tmp_path):
    a = _folder(tmp_path, "a", {"t": 1.5, "n": 3, "gone": 1}, ["task,reward", "x,0.5", "y,0.25"])
    b = _folder(tmp_path, "b", {"t": 1.5000001, "n": 4}, ["task,reward", "x,0.5", "y,0.3"])
    lines = compare_folders(a, b)
    assert any("'gone' only before" in line for line in lines)
    assert any(line.startswith("nb.json: n 3 -> 4") for line in lines)
    assert any("t 1.5 -> 1.5000001" in line for line in lines)
    assert any("row 2 (y), reward: 0.25 -> 0.3" in line for line in lines)
    assert not any("1.5 -> 1.5000001" in line for line in compare_folders(a, b, rel_tol=1e-6))
