"""A committed study's replays (pictures, step-by-step cases) run in the precision its
pre-registration pins, not the one its weights were trained in: the RVT-style records were made
in fp32 although the head was trained in bf16."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from uanb.heads import frozen
from uanb.studies.keyframe import run as keyframe_run

PAPER = Path(__file__).resolve().parents[1] / "figures" / "paper"


def _plan(prefix: str) -> dict:
    return json.loads((PAPER / f"{prefix}_preregistration.json").read_text())["plan"]


def test_replays_take_the_registered_precision(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(frozen, "native_bf16", lambda environ=None: True)
    assert keyframe_run.replay_bf16(PAPER / "06_preregistration.json", _plan("06")) is False
    assert keyframe_run.replay_bf16(PAPER / "05_preregistration.json", _plan("05")) is True


def test_a_bf16_replay_without_native_bf16_warns_and_names_fp32(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(frozen, "native_bf16", lambda environ=None: False)
    with pytest.warns(UserWarning, match='precision="fp32"'):
        keyframe_run.replay_bf16(PAPER / "05_preregistration.json", _plan("05"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        keyframe_run.replay_bf16(PAPER / "06_preregistration.json", _plan("06"))  # fp32: nothing to say


def test_the_committed_rvt_study_replays_in_fp32_under_the_paper_precision() -> None:
    study = keyframe_run.study_for("rvt", "committed", None, PAPER, precision="trained")
    assert study.bf16 is False
    assert keyframe_run.study_for("rvt", "committed", None, PAPER, precision="bf16").bf16 is True
