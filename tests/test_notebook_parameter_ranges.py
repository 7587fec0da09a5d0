"""Every notebook parameter has a range or choices beside its type, checked before a notebook runs."""

from __future__ import annotations

import pytest

from uanb import artifacts, modes
from uanb.repro import reproduce


def test_every_numeric_parameter_of_every_notebook_has_a_range():
    missing = []
    for spec in reproduce.MANIFEST:
        for name, default in reproduce.notebook_parameters(spec.path).items():
            items = default if isinstance(default, list) else [default]
            numeric = items and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items)
            if numeric and name not in modes.PARAMETER_RANGES:
                missing.append(f"{spec.name}: {name}")
            if numeric:
                assert modes.parameter_problem(name, default) is None, f"{spec.name}: default {name} out of range"
    assert not missing, missing


@pytest.mark.parametrize("item", ["n_simulations=-5", "n_simulations=0", "speed_sides=[8, 1]", "workers=0"])
def test_reproduce_refuses_a_parameter_outside_its_range_before_any_notebook_runs(item, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:  # argparse's usage error: one line, exit 2
        reproduce.main(["--mode", "quick", "--set", item], figures_root=tmp_path / "f", runs_root=tmp_path / "r",
                       log_progress=False)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "must be a number in" in err and item.split("=")[0] in err
    assert not (tmp_path / "f").exists() or not any((tmp_path / "f").rglob("*.png"))


def test_a_notebook_checks_its_own_parameters_for_papermill_users():
    with pytest.raises(ValueError, match="n_simulations"):
        modes.check_parameters({"n_simulations": -5, "unrelated": -1})
    modes.check_parameters({"n_simulations": 200, "speed_sides": [8, 12]})


def test_an_output_dir_naming_a_file_is_refused(tmp_path):
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        artifacts.output_folder(tmp_path / "a_file")
    with pytest.raises(ValueError, match="is a file"):
        artifacts.output_folder(tmp_path / "a_file" / "sub")
    assert artifacts.output_folder(tmp_path / "new" / "deeper").is_dir()
