"""Atomic, provenance-stamped outputs (uanb.artifacts)."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from uanb import __version__, artifacts

PROV = {"mode": "quick", "notebook": "00_test", "seed": 7}


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [0, 1])
    return fig


def test_write_atomic_replaces_content_and_accepts_str_and_bytes(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "out.txt"
    artifacts.write_atomic(target, "first")
    artifacts.write_atomic(target, b"second")
    assert target.read_bytes() == b"second"
    assert os.listdir(target.parent) == ["out.txt"]


def test_write_atomic_never_leaves_partial_file_under_final_name(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    existing = tmp_path / "table.csv"
    existing.write_bytes(b"old complete content")
    fresh = tmp_path / "new.csv"

    def crash(fd: int) -> None:  # the data is written but the disk "fails" before replace
        raise OSError("simulated disk failure")

    monkeypatch.setattr(os, "fsync", crash)
    for target in (existing, fresh):
        with pytest.raises(OSError, match="simulated"):
            artifacts.write_atomic(target, b"new content that must not appear" * 1000)
    assert existing.read_bytes() == b"old complete content"
    assert not fresh.exists()
    assert sorted(os.listdir(tmp_path)) == ["table.csv"], "temporary files were left behind"


def test_code_commit_is_unknown_outside_a_git_repository(tmp_path: Path) -> None:
    assert artifacts.code_commit(tmp_path) == "unknown"
    assert artifacts.code_commit(tmp_path / "does-not-exist") == "unknown"


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_code_commit_reports_head_and_marks_dirty_tree(tmp_path: Path) -> None:
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t",
                               "-c", "user.email=t@example.org", *args],
                              check=True, capture_output=True, text=True).stdout.strip()

    git("init", "-q")
    (tmp_path / "a.txt").write_text("a")
    git("add", "a.txt")
    git("commit", "-q", "-m", "init")
    head = git("rev-parse", "HEAD")
    assert artifacts.code_commit(tmp_path) == head
    (tmp_path / "runs" / "resume").mkdir(parents=True)  # run state and outputs are not code
    (tmp_path / "runs" / "resume" / "state.pt").write_text("s")
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "f.csv").write_text("f")
    assert artifacts.code_commit(tmp_path) == head
    (tmp_path / "a.txt").write_text("changed")
    assert artifacts.code_commit(tmp_path) == head + "-dirty"


def test_provenance_records_mode_versions_time_and_details() -> None:
    prov = artifacts.provenance("paper", "01_x", seeds=np.arange(3), n_episodes=np.int64(5))
    assert prov["mode"] == "paper" and prov["notebook"] == "01_x"
    assert prov["uanb_version"] == __version__
    assert prov["numpy"] == np.__version__
    assert prov["python"].count(".") == 2
    assert prov["created_utc"].endswith("+00:00")
    assert isinstance(prov["commit"], str) and prov["commit"]
    assert prov["seeds"] == [0, 1, 2] and prov["n_episodes"] == 5
    json.dumps(prov)  # serialisable as is


def test_repo_root_holds_pyproject() -> None:
    assert (artifacts.repo_root() / "pyproject.toml").is_file()


def test_save_table_writes_markdown_csv_latex_with_same_values(tmp_path: Path) -> None:
    rows = [{"method": "uncalibrated", "ece": 0.12345, "episodes": 10},
            {"method": "temperature", "ece": np.float64(0.0234), "episodes": np.int64(20)}]
    paths = artifacts.save_table(rows, tmp_path, "t1", PROV)
    assert [p.name for p in paths] == ["t1.md", "t1.csv", "t1.tex"]
    expected = [["method", "ece", "episodes"],
                ["uncalibrated", "0.123", "10"], ["temperature", "0.023", "20"]]

    md_lines = (tmp_path / "t1.md").read_text().splitlines()
    md = [[c.strip() for c in line.strip().strip("|").split("|")] for line in md_lines]
    assert md[1] == ["---"] * 3
    assert [md[0], *md[2:]] == expected

    assert list(csv.reader(io.StringIO((tmp_path / "t1.csv").read_text()))) == expected

    tex = (tmp_path / "t1.tex").read_text().splitlines()
    assert tex[0] == r"\begin{tabular}{lrr}" and tex[-1] == r"\end{tabular}"
    assert tex.count(r"\hline") == 3
    body = [line.removesuffix(r" \\").split(" & ") for line in tex if line.endswith(r"\\")]
    assert body == [["method", "ece", "episodes"], *expected[1:]]


def test_latex_table_escapes_underscore_ampersand_percent_hash(tmp_path: Path) -> None:
    artifacts.save_table([{"a_b": "x & y", "rate %": "#1"}], tmp_path, "esc", PROV,
                         formats=("tex",))
    tex = (tmp_path / "esc.tex").read_text()
    assert r"a\_b & rate \%" in tex
    assert r"x \& y & \#1" in tex


def test_save_table_honours_float_format_and_rejects_empty_tables(tmp_path: Path) -> None:
    artifacts.save_table([{"x": 1.0 / 3}], tmp_path, "f", PROV, formats=("csv",),
                         float_format="{:.1%}")
    assert (tmp_path / "f.csv").read_text().splitlines()[1] == "33.3%"
    with pytest.raises(ValueError):
        artifacts.save_table([], tmp_path, "empty", PROV)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float32("nan"),
                                 [1.0, math.nan], {"inner": math.inf}])
def test_key_numbers_reject_nan(tmp_path: Path, bad: object) -> None:
    with pytest.raises(ValueError, match="not finite"):
        artifacts.save_key_numbers({"ece": bad}, tmp_path, "k", PROV)
    assert not (tmp_path / "k.json").exists()


def test_key_numbers_reject_values_json_cannot_hold(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="JSON"):
        artifacts.save_key_numbers({"obj": object()}, tmp_path, "k", PROV)
    assert not (tmp_path / "k.json").exists()


def test_key_numbers_round_trip_numpy_scalars_as_python_numbers(tmp_path: Path) -> None:
    numbers = {"temperature": np.float64(1.75), "n": np.int64(200), "ok": np.bool_(True),
               "per_bin": np.array([0.1, 0.2])}
    path = artifacts.save_key_numbers(numbers, tmp_path, "01_x", PROV)
    assert path == tmp_path / "01_x.json"
    loaded = artifacts.load_key_numbers(tmp_path, "01_x")
    assert loaded == {"temperature": 1.75, "n": 200, "ok": True, "per_bin": [0.1, 0.2]}
    assert type(loaded["n"]) is int
    assert json.loads(path.read_text())["provenance"] == PROV


def test_save_figure_embeds_provenance_in_png_and_pdf(tmp_path: Path) -> None:
    from PIL import Image

    paths = artifacts.save_figure(_figure(), tmp_path, "fig.png", PROV, formats=("png", "pdf"))
    assert [p.name for p in paths] == ["fig.png", "fig.pdf"]
    with Image.open(tmp_path / "fig.png") as image:
        assert json.loads(image.text["Description"]) == PROV
    pdf = (tmp_path / "fig.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and b"/Subject" in pdf


def test_provenance_index_records_sha256_of_each_file(tmp_path: Path) -> None:
    artifacts.save_figure(_figure(), tmp_path, "fig", PROV)
    artifacts.save_table([{"a": 1.0}], tmp_path, "tab", PROV)
    artifacts.save_key_numbers({"a": 1.0}, tmp_path, "nums", {**PROV, "seed": 8})
    index = json.loads((tmp_path / "provenance.json").read_text())
    assert sorted(index) == ["fig.png", "nums.json", "tab.csv", "tab.md", "tab.tex"]
    for name, entry in index.items():
        assert entry["sha256"] == hashlib.sha256((tmp_path / name).read_bytes()).hexdigest()
    assert index["nums.json"]["provenance"]["seed"] == 8
    assert index["fig.png"]["provenance"] == PROV

    artifacts.save_table([{"a": 2.0}], tmp_path, "tab", PROV, formats=("csv",))
    updated = json.loads((tmp_path / "provenance.json").read_text())
    assert updated["tab.csv"]["sha256"] == hashlib.sha256(
        (tmp_path / "tab.csv").read_bytes()).hexdigest() != index["tab.csv"]["sha256"]
    assert updated["fig.png"] == index["fig.png"]
