"""Long jobs check their precision and their settings at the start, and end a user error in one line."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from uanb.studies import runner


def _run(bf16: bool):
    policy = SimpleNamespace(bf16=bf16)
    study = SimpleNamespace(policy=policy, family=SimpleNamespace(name="peract"))
    calls = []
    r = SimpleNamespace(study=study, split="development", validate=lambda: calls.append("validate"),
                        test=lambda *a: calls.append("test"), stage=lambda s: None,
                        preregister=lambda p: calls.append("preregister"), export=lambda: calls.append("export"))
    return r, calls


def test_a_bf16_study_stage_is_refused_on_a_cpu_without_native_bf16(monkeypatch):
    monkeypatch.setattr("uanb.heads.frozen.native_bf16", lambda environ=None: False)
    r, calls = _run(bf16=True)
    with pytest.raises(ValueError, match="--precision fp32"):
        runner.run_stages(r, "test", None, 2.0)
    assert calls == [], "a stage ran before the precision was checked"
    r, calls = _run(bf16=False)
    runner.run_stages(r, "test", None, 2.0)
    assert calls == ["test"]


@pytest.mark.parametrize("argv, what", [
    (["--workers", "0"], "--workers"), (["--workers", "2.5"], "--workers"),
    (["--max-hours", "-1"], "--max-hours"), (["--max-hours", "nan"], "--max-hours")])
def test_runner_settings_out_of_range_end_in_a_usage_error(argv, what, capsys):
    p = runner.parser("d", ["quick", "paper"], "runs/x")
    with pytest.raises(SystemExit) as exit_:
        p.parse_args(argv)
    assert exit_.value.code == 2 and what in capsys.readouterr().err


def test_a_user_error_in_a_runner_ends_in_one_line(capsys):
    def failing(args):
        raise FileNotFoundError("no pre-registration figures/paper/05_preregistration.json")

    assert runner.main_of(failing, SimpleNamespace()) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "05_preregistration" in err


def test_serial_head_runs_pin_one_thread_and_restore_the_callers_count():
    import torch

    from uanb.threads import torch_threads

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with pytest.raises(RuntimeError):
            with torch_threads(1):
                assert torch.get_num_threads() == 1
                raise RuntimeError("a failing block")
        assert torch.get_num_threads() == 2
        with pytest.raises(ValueError, match="whole number"):
            with torch_threads(0):
                pass
    finally:
        torch.set_num_threads(before)
