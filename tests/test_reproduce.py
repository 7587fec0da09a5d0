"""The papermill reproduction driver (uanb.repro.reproduce), on tiny throwaway notebooks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uanb.repro import reproduce
from uanb.repro.reproduce import NotebookSpec, ReproductionError

PARAMETERS = 'mode = "quick"\noutput_dir = "."\nn_simulations = 1\n'

WRITE_OUTPUTS = """
import os
from matplotlib.figure import Figure
from uanb import artifacts
prov = artifacts.provenance(mode, "00_tiny", n_simulations=n_simulations,
                            cwd=os.getcwd(), headless=os.environ.get("UANB_HEADLESS"))
fig = Figure(figsize=(1, 1))
fig.add_subplot().plot([0, 1])
artifacts.save_figure(fig, output_dir, "00_fig.png", prov)
artifacts.save_table([{"n": n_simulations, "value": 0.5}], output_dir, "00_table", prov)
artifacts.save_key_numbers({"n_simulations": n_simulations, "value": 0.5}, output_dir,
                           "00_tiny", prov)
"""


def _spec(path: Path, figures: tuple[str, ...] = ("00_fig.png",),
          key_numbers: tuple[str, ...] = ("n_simulations", "value")) -> NotebookSpec:
    return NotebookSpec(name="00_tiny", path=path,
                        parameters={"quick": {"n_simulations": 3}, "paper": {"n_simulations": 30}},
                        figures=figures, key_numbers=key_numbers)


def test_manifest_names_are_unique_and_every_mode_has_parameters() -> None:
    names = [spec.name for spec in reproduce.MANIFEST]
    assert len(names) == len(set(names))
    for spec in reproduce.MANIFEST:
        assert spec.path == Path("notebooks") / f"{spec.name}.ipynb"
        assert set(spec.parameters) == set(reproduce.MODES)
        assert spec.figures and all(f.startswith(spec.name[:3]) for f in spec.figures)


def test_unknown_only_name_lists_valid_names(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    manifest = (_spec(tmp_path / "a.ipynb"), NotebookSpec(name="01_other", parameters={}))
    with pytest.raises(SystemExit) as exit_info:
        reproduce.main(["--only", "nope"], manifest=manifest, figures_root=tmp_path / "f",
                       runs_root=tmp_path / "r")
    assert exit_info.value.code != 0
    err = capsys.readouterr().err
    assert "nope" in err and "00_tiny" in err and "01_other" in err
    assert not (tmp_path / "f").exists() and not (tmp_path / "r").exists()


def test_only_selects_in_manifest_order() -> None:
    a, b = NotebookSpec("a", {}), NotebookSpec("b", {})
    assert reproduce.select((a, b), ["b", "a"]) == [a, b]
    assert reproduce.select((a, b), []) == [a, b]


def test_promises_require_every_figure_and_finite_key_numbers(tmp_path: Path) -> None:
    spec = _spec(tmp_path / "x.ipynb", figures=("a.png", "b.png"), key_numbers=("x", "y", "z"))
    (tmp_path / "a.png").write_bytes(b"png")
    assert reproduce.check_promises(spec, tmp_path) == [
        "missing figure b.png", "missing key-numbers file 00_tiny.json"]
    (tmp_path / "00_tiny.json").write_text(
        json.dumps({"numbers": {"x": 1.0, "y": "text"}}).replace("1.0", "NaN"))
    problems = reproduce.check_promises(spec, tmp_path)
    assert "key number 'x' is not a finite number: nan" in problems
    assert "key number 'y' is not a finite number: 'text'" in problems
    assert "missing key number 'z'" in problems


def test_successful_run_moves_staged_files_and_verifies_promises(
        make_notebook, kernel_can_import_uanb, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    notebook = make_notebook("00_tiny", PARAMETERS, [WRITE_OUTPUTS])
    figures = tmp_path / "figures"
    (figures / "quick").mkdir(parents=True)
    (figures / "quick" / "provenance.json").write_text(
        json.dumps({"99_kept.png": {"sha256": "x", "provenance": {}}}))

    code = reproduce.main(["--mode", "quick"], manifest=(_spec(notebook),),
                          figures_root=figures, runs_root=tmp_path / "runs", log_progress=False)

    out = capsys.readouterr().out
    assert code == 0, out
    assert "[00_tiny] (quick) started" in out and "00_tiny done in" in out and "5 files" in out
    published = figures / "quick"
    assert sorted(p.name for p in published.iterdir()) == [
        "00_fig.png", "00_table.csv", "00_table.md", "00_table.tex", "00_tiny.json",
        "provenance.json"]
    assert not (published / ".staging").exists()
    index = json.loads((published / "provenance.json").read_text())
    assert "99_kept.png" in index and "00_fig.png" in index
    numbers = json.loads((published / "00_tiny.json").read_text())
    assert numbers["numbers"]["n_simulations"] == 3  # the spec's quick parameter was injected
    prov = numbers["provenance"]
    assert prov["mode"] == "quick"
    assert prov["headless"] == "1"
    assert Path(prov["cwd"]) == notebook.parent
    executed = tmp_path / "runs" / "quick" / "00_tiny.ipynb"
    assert executed.is_file() and not (executed.parent / "00_tiny.failed.ipynb").exists()


def test_failed_notebook_error_names_cell_and_keeps_previous_figures(
        make_notebook, kernel_can_import_uanb, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    notebook = make_notebook("00_tiny", PARAMETERS, [
        WRITE_OUTPUTS,
        "raise ZeroDivisionError('deliberate failure')",
    ])
    published = tmp_path / "figures" / "quick"
    published.mkdir(parents=True)
    (published / "00_fig.png").write_bytes(b"previous good figure")

    code = reproduce.main([], manifest=(_spec(notebook),), figures_root=tmp_path / "figures",
                          runs_root=tmp_path / "runs", log_progress=False)

    err = capsys.readouterr().err
    assert code == 1
    # cells: 0 parameters, 1 injected parameters, 2 writes outputs, 3 raises
    assert "00_tiny" in err and "cell 3" in err and "execution count 4" in err
    assert "ZeroDivisionError: deliberate failure" in err
    failed = tmp_path / "runs" / "quick" / "00_tiny.failed.ipynb"
    assert failed.is_file() and str(failed) in err
    assert not (tmp_path / "runs" / "quick" / "00_tiny.ipynb").exists()
    assert "keeps its previous files" in err
    assert (published / "00_fig.png").read_bytes() == b"previous good figure"
    assert sorted(p.name for p in published.iterdir()) == [".staging", "00_fig.png"]


def test_missing_promised_figure_is_reported(make_notebook, kernel_can_import_uanb,
                                             tmp_path: Path) -> None:
    notebook = make_notebook("00_tiny", PARAMETERS, [WRITE_OUTPUTS])
    spec = _spec(notebook, figures=("00_fig.png", "00_never_written.png"),
                 key_numbers=("value", "not_computed"))
    with pytest.raises(ReproductionError) as info:
        reproduce.run_notebook(spec, "paper", tmp_path / "out", tmp_path / "runs" / "x.ipynb",
                               log_progress=False)
    message = str(info.value)
    assert "00_tiny" in message
    assert "missing figure 00_never_written.png" in message
    assert "missing key number 'not_computed'" in message
    assert "missing figure 00_fig.png" not in message  # delivered, so not reported
    assert json.loads((tmp_path / "out" / "00_tiny.json").read_text())["numbers"][
        "n_simulations"] == 30


def test_parse_overrides_reads_json_values_and_refuses_malformed_items():
    from uanb.repro.reproduce import parse_overrides

    assert parse_overrides(["run_missing=false", "n_test=1000", "taus_px=[2, 5]", "run_dir=../runs/x"]) == {
        "run_missing": False, "n_test": 1000, "taus_px": [2, 5], "run_dir": "../runs/x"}
    for bad in ("run_missing", "=3", "not a name=1"):
        with pytest.raises(ValueError, match="name=value"):
            parse_overrides([bad])


def _value(v):
    return list(v) if isinstance(v, tuple) else v


@pytest.mark.parametrize("mode", reproduce.MODES)
def test_the_cliport_run_uses_the_settings_notebooks_04_and_07_read(mode) -> None:
    """`python -m uanb.studies.cliport.run --mode M` produces what notebooks 04 and 07 read in mode M."""
    from uanb.studies import cliport
    from uanb.studies.cliport import run as cliport_run

    settings = cliport_run.MODES[mode]
    specs = {s.name: s for s in reproduce.MANIFEST}
    for notebook in ("04_cliport", "07_distractors"):
        params = specs[notebook].parameters[mode]
        shared = {f: n for f, n in cliport_run.STUDY_NAMES.items() if n in params}
        assert {"run_dir", "n_cal", "n_val", "taus_px", "n_test"} <= set(shared), notebook
        for field_name, name in shared.items():
            value = _value(getattr(settings, field_name))
            if field_name == "run_dir":  # the notebooks run in notebooks/
                value = "../" + value
            assert value == params[name], (notebook, mode, name)
    assert set(cliport_run.STUDY_NAMES) == set(cliport_run.Settings.__dataclass_fields__)
    if mode == "paper":
        assert list(cliport.TAUS_PX) == specs["04_cliport"].parameters["paper"]["taus_px"]


def test_quick_and_paper_studies_never_share_a_run_directory() -> None:
    from uanb.studies.cliport import run as cliport_run

    assert cliport_run.MODES["quick"].run_dir != cliport_run.MODES["paper"].run_dir


def test_every_notebook_defaults_to_its_quick_settings() -> None:
    """A notebook opened by hand runs what `make reproduce` runs: its parameters cell restates
    the quick values of :mod:`uanb.modes` (only ``mode`` and ``output_dir`` differ)."""
    for spec in reproduce.MANIFEST:
        declared = reproduce.notebook_parameters(spec.resolved_path())
        quick = spec.parameters["quick"]
        assert set(quick) <= set(declared), spec.name
        assert {k: declared[k] for k in quick} == quick, spec.name


def test_unknown_modes_and_notebooks_are_refused() -> None:
    from uanb import modes
    from uanb.studies.cliport import run as cliport_run

    with pytest.raises(ValueError, match="valid modes: quick, paper"):
        modes.notebook_parameters("01_calibration_and_ece", "interactive")
    with pytest.raises(ValueError, match="no settings for notebook"):
        modes.notebook_parameters("99_missing", "quick")
    with pytest.raises(ValueError, match="valid modes"):
        cliport_run.settings("fast")


def _paper_run_beside_another_notebook(spec: NotebookSpec, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> tuple[int, str]:
    """A paper reproduction of ``spec`` and one plain notebook (neither executed: only the plain
    one may reach run_notebook); its exit code and output."""
    ran = NotebookSpec(name="00_other", path=tmp_path / "other.ipynb", parameters={"quick": {}, "paper": {}})

    def fake_run(run_spec, mode, staging, executed, **kwargs):
        assert run_spec.name == "00_other", f"{run_spec.name} should have been skipped"
        Path(staging).mkdir(parents=True)
        return reproduce.NotebookRun(run_spec.name, 0.0, Path(executed), Path(staging))

    monkeypatch.setattr(reproduce, "run_notebook", fake_run)
    code = reproduce.main(["--mode", "paper"], manifest=(spec, ran), figures_root=tmp_path / "f",
                          runs_root=tmp_path / "r", log_progress=False)
    return code, capsys.readouterr().out


def test_paper_mode_skips_a_notebook_whose_committed_study_is_missing_and_says_why(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    spec = NotebookSpec(name="00_tiny", path=tmp_path / "never-run.ipynb",
                        parameters={"quick": {}, "paper": {"source": "committed"}}, figures=("00_fig.png",),
                        paper_cost="run its study first", paper_requires=("figures/paper/00_nowhere.json",))
    assert spec.missing_for_paper(tmp_path) == ["figures/paper/00_nowhere.json"]
    code, out = _paper_run_beside_another_notebook(spec, tmp_path, capsys, monkeypatch)
    assert code == 0 and "SKIPPED" in out and "figures/paper/00_nowhere.json" in out and "run its study" in out
    assert "skipped (their studies' committed files are missing or fall short): 00_tiny" in out
    # asked for alone, a skipped notebook is a failure; run live, or from other records, it is not skipped
    assert reproduce.main(["--mode", "paper", "--only", "00_tiny"], manifest=(spec,), figures_root=tmp_path / "f",
                          runs_root=tmp_path / "r", log_progress=False) == 1
    assert spec.missing_for_paper(tmp_path, {"source": "live"}) == []
    assert spec.missing_for_paper(tmp_path, {"records_dir": "/elsewhere"}) == []
    (tmp_path / "figures" / "paper").mkdir(parents=True)
    (tmp_path / "figures" / "paper" / "00_nowhere.json").write_text("{}")
    assert spec.missing_for_paper(tmp_path) == []


def test_paper_mode_skips_a_notebook_whose_committed_test_records_fall_short_of_every_prefix(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    import subprocess

    from uanb.evaluate import greedy, ua
    from uanb.evaluate.records import write_compact as write_records
    from uanb.studies.committed import record_in_manifest
    from uanb.studies.preregistration import make_plan, registered_config_ids

    def write_compact(path, records):  # as the test stage writes a chunk: the records, then their checksum
        record_in_manifest(write_records(path, records))

    paper = tmp_path / "figures" / "paper"
    paper.mkdir(parents=True)
    tasks, methods, seeds = ("a", "b"), ("greedy", "ua"), list(range(100, 104))
    plan = make_plan("ckpt", "sim-1", {t: {} for t in tasks},
                     [greedy().to_dict(), ua(2.0, calibrated=False, name="ua").to_dict()],
                     {t: seeds for t in tasks}, inference="fp32")
    body = {"plan": plan, "analysis": {"reporting_prefixes": [2, 4]}}
    (paper / "00_preregistration.json").write_text(json.dumps(body))
    for args in (["init", "-q"], ["add", "figures/paper/00_preregistration.json"],
                 ["-c", "user.name=k", "-c", "user.email=k@k", "-c", "commit.gpgsign=false", "commit", "-qm", "plan"]):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)
    ids = registered_config_ids(paper / "00_preregistration.json", body)
    for name in ("00_study.json", "00_calibration.json", "00_pairs.npz", "00_tiny_validation.jsonl.gz"):
        (paper / name).write_bytes(b"")  # the study's other committed files: only the test records fall short

    def episodes(n_seeds: int, skip: tuple[str, int, str] | None = None) -> list[dict]:
        return [{"task": t, "seed": s, "method": m, "reward": 1.0, "success": True, "step_records": [],
                 "config_id": ids[(t, m)], "id_formula": 2}
                for t in tasks for s in seeds[:n_seeds] for m in methods if (t, s, m) != skip]

    spec = NotebookSpec(name="00_tiny", path=tmp_path / "never-run.ipynb",
                        parameters={"quick": {}, "paper": {"source": "committed"}}, figures=("00_fig.png",),
                        paper_cost="run its study first",
                        paper_records=reproduce.CommittedTestRecords("00", "tiny", "python -m tiny --stage test"))
    assert "completes 0 of the registered test seeds" in spec.paper_shortfall(tmp_path)
    # seed 101 lacks one (task, method): only seed 100 is complete, short of the prefix 2
    write_compact(paper / "00_tiny_test.jsonl.gz", episodes(3, skip=("b", 101, "ua")))
    assert "completes 1 of the registered test seeds" in spec.paper_shortfall(tmp_path)
    assert spec.paper_shortfall(tmp_path, {"source": "live"}) is None
    write_compact(paper / "00_tiny_test.jsonl.gz", episodes(2))
    assert spec.paper_shortfall(tmp_path) is None

    write_compact(paper / "00_tiny_test.jsonl.gz", episodes(1))
    monkeypatch.setattr(reproduce, "repo_root", lambda: tmp_path)
    code, out = _paper_run_beside_another_notebook(spec, tmp_path, capsys, monkeypatch)
    assert code == 0 and "SKIPPED: 00_tiny_test.jsonl.gz completes 1 of the registered test seeds" in out
    assert "smallest pre-registered reporting prefix, 2; continue the test stage: python -m tiny --stage test" in out
    (paper / "00_preregistration.json").unlink()
    assert "there is no pre-registration 00_preregistration.json" in spec.paper_shortfall(tmp_path)


def test_notebooks_05_and_06_report_only_once_their_test_records_reach_a_prefix() -> None:
    from uanb.studies import committed
    from uanb.studies.keyframe import peract, rvt

    for name, study, family in (("05_peract", peract, peract.PERACT), ("06_rvt", rvt, rvt.RVT)):
        spec = next(s for s in reproduce.MANIFEST if s.name == name)
        records = spec.paper_records
        assert records is not None and records.prefix == study.RECORDS_PREFIX
        assert records.family == family.name
        assert reproduce.repo_root() / records.preregistration == study.PREREGISTRATION
        assert set(records.files) == {
            f"figures/paper/{committed.file_name(records.prefix, records.family, f)}" for f in committed.FILES
        } | {f"figures/paper/{records.prefix}_preregistration.json"}


def _numbered(prefix: str, cells: str) -> str:
    """``cells`` writing files and key numbers named ``<prefix>_…`` instead of ``00_…``."""
    return cells.replace("00_", f"{prefix}_")


THREADS_OUTPUTS = WRITE_OUTPUTS.replace('headless=os.environ.get("UANB_HEADLESS")',
                                        'headless=os.environ.get("UANB_HEADLESS"), '
                                        'threads=os.environ.get("OMP_NUM_THREADS"), pid=os.getppid()')


def test_jobs_run_notebooks_at_once_each_in_its_own_process_on_one_thread(
        make_notebook, kernel_can_import_uanb, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    specs = []
    for prefix in ("00", "01"):
        notebook = make_notebook(f"{prefix}_tiny", PARAMETERS, [_numbered(prefix, THREADS_OUTPUTS)])
        specs.append(NotebookSpec(name=f"{prefix}_tiny", path=notebook, parameters={"quick": {"n_simulations": 3}},
                                  figures=(f"{prefix}_fig.png",), key_numbers=("n_simulations", "value")))
    code = reproduce.main(["--jobs", "2"], manifest=tuple(specs), figures_root=tmp_path / "figures",
                          runs_root=tmp_path / "runs", log_progress=False)
    out = capsys.readouterr().out
    assert code == 0, out
    assert "in 2 processes" in out and "00_tiny done in" in out and "01_tiny done in" in out
    published = tmp_path / "figures" / "quick"
    provenance = [json.loads((published / f"{p}_tiny.json").read_text())["provenance"] for p in ("00", "01")]
    assert [p["threads"] for p in provenance] == ["1", "1"]
    assert provenance[0]["pid"] != provenance[1]["pid"]  # each kernel's parent: its own worker process
    index = json.loads((published / "provenance.json").read_text())
    assert {"00_fig.png", "01_fig.png", "00_tiny.json", "01_tiny.json"} <= set(index)
    assert not (published / ".staging").exists()


def test_a_failure_in_one_process_keeps_the_others_results_and_exits_1(
        make_notebook, kernel_can_import_uanb, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = make_notebook("00_tiny", PARAMETERS, [WRITE_OUTPUTS])
    bad = make_notebook("01_tiny", PARAMETERS, [_numbered("01", WRITE_OUTPUTS), "raise ZeroDivisionError('no')"])
    specs = (_spec(good), NotebookSpec(name="01_tiny", path=bad, parameters={"quick": {}},
                                       figures=("01_fig.png",), key_numbers=("value",)))
    code = reproduce.main(["--jobs", "2"], manifest=specs, figures_root=tmp_path / "figures",
                          runs_root=tmp_path / "runs", log_progress=False)
    captured = capsys.readouterr()
    assert code == 1
    assert "01_tiny" in captured.err and "ZeroDivisionError: no" in captured.err
    assert "keeps its previous files" in captured.err
    published = tmp_path / "figures" / "quick"
    assert (published / "00_fig.png").is_file() and not (published / "01_fig.png").exists()


def test_notebooks_sharing_a_study_cache_run_in_one_group_in_manifest_order() -> None:
    groups = [[s.name for s in g] for g in reproduce.cache_groups(reproduce.MANIFEST)]
    assert ["04_cliport", "07_distractors"] in groups
    assert sorted(n for g in groups for n in g) == sorted(s.name for s in reproduce.MANIFEST)
    assert all(len(g) == 1 for g in groups if "04_cliport" not in g)
    assert reproduce.default_jobs(1) == 1 and reproduce.default_jobs(2) == 2 and reproduce.default_jobs(64) == 2
    # one study folder for all (``--set run_dir=…``): the notebooks that declare it run in one group
    shared = {s.name: {"run_dir": "../runs/elsewhere"}
              for s in reproduce.MANIFEST if "run_dir" in s.parameters["quick"]}
    together = [[s.name for s in g] for g in reproduce.cache_groups(reproduce.MANIFEST, "quick", shared)]
    assert ["04_cliport", "05_peract", "06_rvt", "07_distractors", "10_conformal_ask_for_help"] in together
    assert ["09_premise_dial"] in together  # its live run directory is quick_run_dir, not run_dir


def test_a_parallel_reproduction_starts_the_longest_groups_first() -> None:
    """Longest processing time first: with two processes the 04+07 group and the other long
    notebooks start at once, and the short ones fill in at the end."""
    ordered = reproduce.longest_first(reproduce.cache_groups(reproduce.MANIFEST))
    costs = [sum(s.quick_seconds for s in g) for g in ordered]
    assert costs == sorted(costs, reverse=True) and all(s.quick_seconds > 0 for s in reproduce.MANIFEST)
    assert [s.name for s in ordered[0]] == ["04_cliport", "07_distractors"]
    a, b = (NotebookSpec(name=n, parameters={"quick": {}}, quick_seconds=c) for n, c in (("a", 1), ("b", 9)))
    assert [[s.name for s in g] for g in reproduce.longest_first([[a], [b]])] == [["b"], ["a"]]


def test_jobs_below_one_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        reproduce.main(["--jobs", "0"], manifest=(_spec(tmp_path / "a.ipynb"),), figures_root=tmp_path / "f",
                       runs_root=tmp_path / "r")
    assert "--jobs must be a whole number >= 1, got 0" in capsys.readouterr().err


def test_every_failure_of_a_parallel_run_is_reported(make_notebook, kernel_can_import_uanb, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    specs = tuple(NotebookSpec(name=f"{p}_tiny", parameters={"quick": {}}, figures=(f"{p}_fig.png",),
                               path=make_notebook(f"{p}_tiny", PARAMETERS, [f"raise ValueError('broken {p}')"]))
                  for p in ("00", "01"))
    code = reproduce.main(["--jobs", "2"], manifest=specs, figures_root=tmp_path / "figures",
                          runs_root=tmp_path / "runs", log_progress=False)
    err = capsys.readouterr().err
    assert code == 1 and "broken 00" in err and "broken 01" in err
