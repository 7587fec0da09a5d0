"""Reproduction driver: execute the notebooks with papermill, publish figures and tables.

``python -m uanb reproduce [--mode quick|paper] [--only NAME ...]`` runs every notebook of
:data:`MANIFEST` in order. Executed notebooks go to ``runs/<mode>/``. Each notebook writes its
outputs into ``figures/<mode>/.staging/<name>/``; only after it succeeded *and* delivered every
promised figure and key number are those files moved into ``figures/<mode>/``, so a failed
run never replaces the published files with partial ones.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import difflib
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uanb.artifacts import INDEX_NAME, merge_index, repo_root
from uanb.modes import MODES, NOTEBOOK_PARAMETERS
from uanb.repro import readme_tables

STAGING_NAME = ".staging"


#: where a committed study's files lie, from the repository root
PAPER_RECORDS_DIR = "figures/paper"


@dataclass(frozen=True)
class CommittedTestRecords:
    """A committed study's test records (``<PAPER_RECORDS_DIR>/<prefix>_<family>_test.jsonl.gz``,
    :func:`uanb.studies.committed.file_name`) and the command that continues its test stage."""

    prefix: str
    family: str
    resume: str

    @property
    def preregistration(self) -> str:
        """The pre-registration the records are reported under, from the repository root."""
        return f"{PAPER_RECORDS_DIR}/{self.prefix}_preregistration.json"

    @property
    def files(self) -> tuple[str, ...]:
        """Every file the committed study reads (:data:`uanb.studies.committed.FILES`, named by
        :func:`~uanb.studies.committed.file_name`) and the pre-registration, from the repository root."""
        from ..studies.committed import FILES, file_name  # numpy and scipy: only when asked

        return (self.preregistration,
                *(f"{PAPER_RECORDS_DIR}/{file_name(self.prefix, self.family, f)}" for f in FILES))


@dataclass(frozen=True)
class NotebookSpec:
    """One notebook of the reproduction and what it promises to write into ``output_dir``."""

    name: str
    parameters: Mapping[str, Mapping[str, Any]]
    figures: tuple[str, ...] = ()
    key_numbers: tuple[str, ...] = ()
    path: Path | None = None  # defaults to notebooks/<name>.ipynb
    #: why paper mode cannot run inside the test budget (None: it can)
    paper_cost: str | None = None
    #: files (from the repository root) that paper mode reads beside :attr:`paper_records`' study;
    #: while one is missing, a paper reproduction skips the notebook and says why
    paper_requires: tuple[str, ...] = ()
    #: the committed study that paper mode reports: while one of its files is missing, or its test
    #: records fall short of the smallest pre-registered reporting prefix, a paper reproduction
    #: skips the notebook and says why
    paper_records: CommittedTestRecords | None = None
    #: seconds the quick run took from a fresh clone on a 2-core machine (demonstrations not yet
    #: cached): a parallel reproduction starts the longest groups first, so that no long notebook
    #: is left to run alone at the end
    quick_seconds: float = 0.0

    def __post_init__(self) -> None:
        if self.path is None:
            object.__setattr__(self, "path", Path("notebooks") / f"{self.name}.ipynb")

    def missing_for_paper(self, root: Path | None = None, overrides: Mapping[str, Any] | None = None) -> list[str]:
        """The :attr:`paper_requires` and :attr:`paper_records` files not in the checkout at ``root``
        (default: this one); none when ``overrides`` (or the paper parameters) run the study live or read its
        committed files from another ``records_dir`` (then the notebook itself checks them)."""
        if not self._reads_committed(overrides):
            return []
        base = root or repo_root()
        study = self.paper_records.files if self.paper_records is not None else ()
        return [f for f in (*self.paper_requires, *study) if not (base / f).is_file()]

    def paper_shortfall(self, root: Path | None = None, overrides: Mapping[str, Any] | None = None) -> str | None:
        """Why the committed test records cannot be reported yet (:attr:`paper_records`,
        :func:`uanb.studies.committed.reporting_shortfall`), or None; None too under the
        overrides for which :meth:`missing_for_paper` checks nothing."""
        if self.paper_records is None or not self._reads_committed(overrides):
            return None
        from ..studies.committed import reporting_shortfall
        from ..studies.preregistration import PreregistrationError

        r, base = self.paper_records, root or repo_root()
        try:
            return reporting_shortfall(base / PAPER_RECORDS_DIR, r.prefix, r.family, base / r.preregistration,
                                       resume=f"continue the test stage: {r.resume}")
        except (ValueError, PreregistrationError) as err:  # a corrupt, changed or unregistered file: say which
            return f"its committed study cannot be read: {err}"

    def _reads_committed(self, overrides: Mapping[str, Any] | None) -> bool:
        paper, overrides = dict(self.parameters.get("paper", {})), dict(overrides or {})
        return {**paper, **overrides}.get("source", "committed") == "committed" and (
            "records_dir" not in overrides or overrides["records_dir"] == paper.get("records_dir"))

    def resolved_path(self) -> Path:
        """Absolute notebook path (relative paths are taken from the repository root)."""
        path = Path(self.path)
        return path if path.is_absolute() else repo_root() / path

    @property
    def key_numbers_file(self) -> str:
        """File name of the key-numbers JSON the notebook writes with ``save_key_numbers``."""
        return f"{self.name}.json"


#: why notebooks 04 and 07 cannot run paper mode inside the test budget
CLIPORT_STUDY_COST = ("paper mode runs the CLIPort study at full size (100 calibration demonstrations and "
                      "1000 test episodes per task and method: many CPU hours); run it with "
                      "`python -m uanb.studies.cliport.run`, then `make reproduce MODE=paper`")

#: why notebook 05 cannot run its study inside the test budget
PERACT_STUDY_COST = ("paper mode reads the PerAct-style study's committed records (figures/paper/05_*); the study "
                     "itself (25 calibration demonstrations, a τ sweep and 100 test episodes per task and method) "
                     "takes CPU hours: run it with `python -m uanb.studies.keyframe.peract_run`, then "
                     "`make reproduce MODE=paper`")

#: why notebook 06 cannot run its study inside the test budget
RVT_STUDY_COST = ("paper mode reads the RVT-style study's committed records (figures/paper/06_*); the study "
                  "itself (25 calibration demonstrations, a τ sweep and 100 test episodes per task and method) "
                  "takes CPU hours: run it with `python -m uanb.studies.keyframe.rvt_run`, then "
                  "`make reproduce MODE=paper`")

#: the notebooks in order; their quick and paper parameters are :data:`uanb.modes.NOTEBOOK_PARAMETERS`
MANIFEST: tuple[NotebookSpec, ...] = (
    NotebookSpec(
        name="01_calibration_and_ece",
        quick_seconds=16,
        parameters=NOTEBOOK_PARAMETERS["01_calibration_and_ece"],
        figures=(
            "01_reliability_classifier.png",
            "01_ece_bias.png",
            "01_nll_convexity.png",
            "01_reliability_heatmap.png",
            "01_temperature_sweep.png",
        ),
        key_numbers=(
            "classifier_temperature",
            "classifier_ece_before",
            "classifier_ece_after",
            "heatmap_temperature",
            "heatmap_ece_before",
            "heatmap_ece_after",
        ),
    ),
    NotebookSpec(
        name="02_uncertainty_aware_selection",
        quick_seconds=16,
        parameters=NOTEBOOK_PARAMETERS["02_uncertainty_aware_selection"],
        figures=(
            "02_toy_greedy_vs_ua.png",
            "02_choice_vs_temperature.png",
            "02_neighbourhoods.png",
            "02_tau_sweep.png",
            "02_tau_temperature_grid.png",
            "02_sparse_miss.png",
            "02_rvt_gaussian.png",
            "02_authors_probability_division.png",
            "02_speed.png",
        ),
        key_numbers=(
            "toy_greedy_row",
            "toy_greedy_col",
            "toy_ua_row",
            "toy_ua_col",
            "toy_greedy_limit_temperature",
            "toy_object_temperature",
            "edge_large_temperature_row",
            "sparse_misses_2d",
            "sparse_misses_3d",
            "sparse_mass_fraction_3d",
            "rotation_zero_padding_degrees",
            "rotation_wrap_degrees",
            "authors_top_k_mass",
            "authors_max_over_min",
            "authors_score_count_correlation",
            "paper_score_count_correlation",
        ),
    ),
    NotebookSpec(
        name="03_tasks",
        quick_seconds=38,
        parameters=NOTEBOOK_PARAMETERS["03_tasks"],
        figures=(
            "03_scenes.png",
            "03_rollout_strip.png",
            "03_offset_curve.png",
            "03_pick_cases.png",
        ),
        key_numbers=(
            "block_success_at_centre",
            "block_edge_mm",
            "kit_success_at_centre",
            "kit_edge_mm",
            "uncompensated_edge_mm",
            "expert_min_mean_reward",
            "n_tasks",
        ),
    ),
    NotebookSpec(
        name="03b_rlbench_tasks",
        quick_seconds=13,
        parameters=NOTEBOOK_PARAMETERS["03b_rlbench_tasks"],
        figures=("03b_scenes.png", "03b_cameras.png", "03b_cloud_voxels.png",
                 "03b_virtual_views.png", "03b_rollouts.png"),
        key_numbers=("n_tasks", "n_peract_tasks", "expert_min_success", "voxel_size_cm",
                     "view_size_px", "view_roundtrip_error_px", "rollout_keyframes_stack_blocks"),
    ),
    NotebookSpec(
        name="03c_evaluation_engine",
        quick_seconds=50,
        parameters=NOTEBOOK_PARAMETERS["03c_evaluation_engine"],
        figures=("03c_pick_outcomes.png",),
        key_numbers=(
            "pick_temperature_first_task",
            "missed_picks_greedy",
            "missed_picks_ua_t1",
            "missed_picks_ua_calibrated",
        ),
    ),
    NotebookSpec(
        name="04_cliport",
        quick_seconds=110,
        parameters=NOTEBOOK_PARAMETERS["04_cliport"],
        figures=("04_training_curve.png", "04_reliability_pick.png", "04_reliability_place.png",
                 "04_tau_sweep.png", "04_kits_landings.png", "04_calibration_size.png", "04_results.png",
                 "04_qualitative_0.png", "04_pick_offsets.png", "04_offset_success.png", "04_failures.png"),
        key_numbers=("parameters", "probe_loss", "test_episodes_per_task", "mean_T_pick", "mean_T_place",
                     "greedy_mean_reward", "ua_pick_cal_mean_reward", "tau_ua_pick_cal_px",
                     "authors_window_mean_reward"),
        paper_cost=CLIPORT_STUDY_COST,
        paper_records=CommittedTestRecords("04", "cliport", "python -m uanb.studies.cliport.run --stage test"),
    ),
    NotebookSpec(
        name="05_peract",
        quick_seconds=56,
        parameters=NOTEBOOK_PARAMETERS["05_peract"],
        figures=("05_training_curve.png", "05_reliability_translation.png", "05_reliability_heldout.png",
                 "05_outputs.png", "05_tau_sweep.png", "05_calibration_size.png", "05_results.png",
                 "05_entropy_gain.png", "05_failures.png"),
        key_numbers=("parameters", "test_episodes_per_task", "mean_T", "greedy_mean_success",
                     "sparse_cal_mean_success", "sparse_T1_mean_success", "tau_sparse_cal_cm", "real_policy_tasks"),
        paper_cost=PERACT_STUDY_COST,
        paper_records=CommittedTestRecords("05", "peract", "python -m uanb.studies.keyframe.peract_run --stage test"),
    ),
    NotebookSpec(
        name="06_rvt",
        quick_seconds=59,
        parameters=NOTEBOOK_PARAMETERS["06_rvt"],
        figures=("06_training_curve.png", "06_views.png", "06_reliability_translation.png",
                 "06_reliability_heldout.png", "06_tau_sweep.png", "06_calibration_size.png", "06_results.png",
                 "06_entropy_gain.png", "06_failures.png"),
        key_numbers=("parameters", "test_episodes_per_task", "mean_T", "greedy_mean_success",
                     "gaussian_cal_mean_success", "gaussian_T1_mean_success", "tau_exact_cal_cm", "real_policy_tasks"),
        paper_cost=RVT_STUDY_COST,
        paper_records=CommittedTestRecords("06", "rvt", "python -m uanb.studies.keyframe.rvt_run --stage test"),
    ),
    NotebookSpec(
        name="07_distractors",
        quick_seconds=13,
        parameters=NOTEBOOK_PARAMETERS["07_distractors"],
        figures=("07_distractor_case.png", "07_results.png"),
        key_numbers=("test_episodes_per_task", "greedy_distractor_grasps_replayed", "ua_avoids_distractor_cases",
                     "greedy_stack_diff_sizes", "greedy_assembling_diff_sizes",
                     "ua_pick_cal_stack_diff_sizes", "ua_pick_cal_assembling_diff_sizes"),
        paper_cost=CLIPORT_STUDY_COST,
        paper_records=CommittedTestRecords("04", "cliport", "python -m uanb.studies.cliport.run --stage test"),
    ),
    NotebookSpec(
        name="08_paper_tables_and_figures",
        quick_seconds=55,
        parameters=NOTEBOOK_PARAMETERS["08_paper_tables_and_figures"],
        figures=("08_fig1_overview.png", "08_fig2_cliport_examples.png", "08_fig3_peract_tasks.png",
                 "08_fig4_rvt_tasks.png", "08_fig5_peract_entropy.png", "08_fig6_peract_reliability.png",
                 "08_fig7_distractor.png"),
        key_numbers=("peract_greedy_success", "rvt_greedy_success", "cliport_greedy_reward", "claims_holding",
                     "claims_decided", "test_episodes_read"),
        paper_requires=tuple(f"figures/paper/{p}_preregistration.json" for p in ("04", "05", "06")),
    ),
    NotebookSpec(
        name="09_premise_dial",
        quick_seconds=45,
        parameters=NOTEBOOK_PARAMETERS["09_premise_dial"],
        figures=("09_dial_curves.png", "09_heatmaps.png"),
        key_numbers=("quick_rows", "peract_h1_rho", "peract_h1_p", "peract_top_level_step", "peract_control_median_T"),
        paper_requires=("figures/paper/09_design.json", "figures/paper/09_snapshots_peract.jsonl",
                        "figures/paper/09_snapshots_peract-control.jsonl"),
    ),
    NotebookSpec(
        name="10_conformal_ask_for_help",
        quick_seconds=50,
        parameters=NOTEBOOK_PARAMETERS["10_conformal_ask_for_help"],
        figures=("10_sets_on_one_map.png", "10_coverage.png", "10_efficiency.png"),
        key_numbers=("pool_demonstrations", "validity_rows", "validity_rows_within_law", "law_mean_alpha_0_1_n_10",
                     "shift_rows"),
        paper_requires=("figures/paper/10_conformal_pool_cliport.json", "figures/paper/10_conformal_pool_peract.json"),
    ),
)


class ReproductionError(RuntimeError):
    """A notebook failed or did not deliver what its spec promises."""


@dataclass
class NotebookRun:
    """Outcome of one successful notebook execution."""

    name: str
    seconds: float
    executed_path: Path
    output_dir: Path
    files: tuple[str, ...] = field(default_factory=tuple)


@contextlib.contextmanager
def headless_env() -> Iterator[None]:
    """Set UANB_HEADLESS=1 for kernels started inside the block; restore it afterwards."""
    previous = os.environ.get("UANB_HEADLESS")
    os.environ["UANB_HEADLESS"] = "1"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("UANB_HEADLESS", None)
        else:
            os.environ["UANB_HEADLESS"] = previous


def _is_finite_number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def check_promises(spec: NotebookSpec, output_dir: str | os.PathLike[str]) -> list[str]:
    """Problems with what ``spec`` promised in ``output_dir`` (empty list: all delivered)."""
    output_dir = Path(output_dir)
    problems = [f"missing figure {f}" for f in spec.figures if not (output_dir / f).is_file()]
    if not spec.key_numbers:
        return problems
    numbers_path = output_dir / spec.key_numbers_file
    try:
        numbers = json.loads(numbers_path.read_text(encoding="utf-8"))["numbers"]
    except FileNotFoundError:
        return problems + [f"missing key-numbers file {spec.key_numbers_file}"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return problems + [f"unreadable key-numbers file {spec.key_numbers_file}: {exc}"]
    for key in spec.key_numbers:
        if key not in numbers:
            problems.append(f"missing key number {key!r}")
        elif not _is_finite_number(numbers[key]):
            problems.append(f"key number {key!r} is not a finite number: {numbers[key]!r}")
    return problems


def _files_under(directory: Path) -> tuple[str, ...]:
    return tuple(sorted(str(p.relative_to(directory)) for p in directory.rglob("*")
                        if p.is_file()))


def _is_finite_value(value: Any) -> bool:
    """False if ``value`` holds a NaN or infinite float anywhere (lists and dicts included)."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(_is_finite_value(v) for v in value)
    if isinstance(value, dict):
        return all(_is_finite_value(v) for v in value.values())
    return True


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["name=value", ...]`` → {name: value}, each value read as JSON when it parses (numbers,
    true/false, lists), else kept as a string. NaN and infinite numbers are refused."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.isidentifier():
            raise ValueError(f"--set expects name=value, got {item!r}")
        try:
            parsed = json.loads(value)  # NaN, Infinity and 1e999 parse to non-finite floats
        except ValueError:
            parsed = value
        if not _is_finite_value(parsed):
            raise ValueError(f"--set {item}: NaN and infinite values are not valid parameters")
        out[name] = parsed
    return out


UNTYPED = object()
"""The default of a parameter whose value is not a Python literal: any value is accepted."""

DRIVER_PARAMETERS = ("mode", "output_dir")
"""Parameters the driver sets itself (from --mode and the staging folder), never --set."""


def notebook_parameters(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Name → default of every assignment in the notebook's ``parameters`` cell.

    Names come from :func:`papermill.inspect_notebook` (the parser papermill injects with);
    defaults are read with :func:`ast.literal_eval`, :data:`UNTYPED` where not a literal. A
    notebook without a parameters cell declares nothing.
    """
    from papermill import inspect_notebook

    out: dict[str, Any] = {}
    for name, info in inspect_notebook(str(path)).items():
        try:
            out[name] = ast.literal_eval(str(info.get("default")))
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            out[name] = UNTYPED
    return out


def _kind(value: Any) -> str:
    """The JSON-ish kind of a value, for messages: bool, int, float, str, list, dict."""
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (list, tuple)):
        return "list"
    return type(value).__name__


def _fits(value: Any, default: Any) -> bool:
    """Whether ``value`` has the declared type of ``default`` (an int fits a float parameter).

    bool only takes JSON true/false; a list takes a list whose items fit the default's items
    when those share one kind; None and non-literal defaults take anything.
    """
    if default is None or default is UNTYPED:
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, str):
        return isinstance(value, str)
    if isinstance(default, (list, tuple)):
        if not isinstance(value, list):
            return False
        kinds = {_kind(d) for d in default}
        return len(kinds) != 1 or all(_fits(v, default[0]) for v in value)
    if isinstance(default, dict):
        return isinstance(value, dict)
    return True


def check_override(name: str, value: Any, declared: Mapping[str, Any], notebook: str) -> None:
    """ValueError unless ``name`` is a parameter of ``declared`` and ``value`` fits its default
    (and, for a parameter of :func:`parameter_choices`, is one of its choices)."""
    if name in DRIVER_PARAMETERS:
        raise ValueError(f"--set {name}: {name!r} is set by the reproduction driver (use --mode); "
                         f"it cannot be overridden")
    if name not in declared:
        raise ValueError(_unknown_message(name, {notebook: declared}))
    default = declared[name]
    if not _fits(value, default):
        hint = {"bool": "; write true or false (JSON), not a string",
                "str": "; quote it as a JSON string, e.g. --set 'name=\"...\"'"}.get(_kind(default), "")
        raise ValueError(
            f"--set {name}={json.dumps(value)}: notebook {notebook} declares {name} = {default!r} "
            f"({_kind(default)}), got a {_kind(value)}{hint}")
    from uanb.modes import parameter_problem

    problem = parameter_problem(name, value)
    if problem:
        raise ValueError(f"--set {problem} (notebook {notebook})")
    choices = parameter_choices().get(name)
    if choices is not None and value not in choices:
        raise ValueError(f"--set {name}={json.dumps(value)}: notebook {notebook} takes {name} as one of "
                         f"{', '.join(map(repr, choices))}")


def parameter_choices() -> dict[str, tuple[str, ...]]:
    """The notebooks' parameters that name one of a fixed set: the heads' inference ``precision``
    (:data:`uanb.heads.pretrained.PRECISIONS`) and the study ``source`` (:data:`uanb.modes.SOURCES`)."""
    from uanb.heads.pretrained import PRECISIONS
    from uanb.modes import SOURCES

    return {"precision": tuple(PRECISIONS), "source": tuple(SOURCES)}


def _unknown_message(name: str, declared: Mapping[str, Mapping[str, Any]]) -> str:
    valid = sorted({n for d in declared.values() for n in d if n not in DRIVER_PARAMETERS})
    close = difflib.get_close_matches(name, valid, n=3)
    guess = f"; did you mean {', '.join(close)}?" if close else ""
    return (f"--set {name}: no parameter {name!r} in the parameters cell of "
            f"{', '.join(declared)}{guess} Their parameters: {', '.join(valid) or '(none)'}")


def overrides_for(specs: Sequence[NotebookSpec], overrides: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Per notebook name, the overrides its parameters cell declares, each checked by type.

    A name must be declared by at least one of ``specs`` (a misspelling raises ValueError
    naming the parameters there); each notebook receives only the names it declares.
    """
    out: dict[str, dict[str, Any]] = {spec.name: {} for spec in specs}
    if not overrides:
        return out
    declared = {spec.name: notebook_parameters(spec.resolved_path())
                for spec in specs if spec.resolved_path().is_file()}
    missing = [spec.name for spec in specs if spec.name not in declared]  # run_notebook reports them
    for name, value in overrides.items():
        if name in DRIVER_PARAMETERS:
            check_override(name, value, {}, "")
        owners = [n for n, params in declared.items() if name in params]
        if not owners and not missing:
            raise ValueError(_unknown_message(name, declared))
        for owner in owners:
            check_override(name, value, declared[owner], owner)
            out[owner][name] = value
    return out


def run_notebook(spec: NotebookSpec, mode: str, output_dir: str | os.PathLike[str],
                 executed_path: str | os.PathLike[str], log_progress: bool = True,
                 overrides: Mapping[str, Any] | None = None) -> NotebookRun:
    """Execute ``spec`` with papermill in ``mode`` (parameters: the spec's for the mode, then
    ``overrides``), writing into ``output_dir``; verify promises.

    Every override must be a parameter of the notebook's parameters cell, of its default's type
    (:func:`check_override`); ReproductionError otherwise, before anything runs."""
    import papermill

    if mode not in MODES:
        raise ReproductionError(f"unknown mode {mode!r}; valid modes: {', '.join(MODES)}")
    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    executed_path = Path(executed_path).resolve()
    executed_path.parent.mkdir(parents=True, exist_ok=True)
    running_path = executed_path.with_name(f".{spec.name}.running.ipynb")
    failed_path = executed_path.with_name(f"{spec.name}.failed.ipynb")
    notebook = spec.resolved_path()
    if not notebook.is_file():
        raise ReproductionError(f"notebook {spec.name}: {notebook} does not exist")
    if overrides:
        declared = notebook_parameters(notebook)
        try:
            for name, value in overrides.items():
                check_override(name, value, declared, spec.name)
        except ValueError as exc:
            raise ReproductionError(str(exc)) from exc
    parameters = {**spec.parameters.get(mode, {}), **dict(overrides or {}), "mode": mode,
                  "output_dir": str(output_dir)}

    start = time.perf_counter()
    try:
        with headless_env():
            papermill.execute_notebook(
                str(notebook), str(running_path), parameters=parameters,
                cwd=str(notebook.parent), kernel_name="python3", language="python",
                progress_bar=log_progress,
            )
    except papermill.PapermillExecutionError as exc:
        where = _keep_failed(running_path, failed_path)
        raise ReproductionError(
            f"notebook {spec.name} ({mode}) failed in cell {exc.cell_index} "
            f"(execution count {exc.exec_count}): {exc.ename}: {exc.evalue}\n"
            f"The executed notebook with the traceback is {where}"
        ) from exc
    except Exception as exc:
        where = _keep_failed(running_path, failed_path)
        raise ReproductionError(
            f"notebook {spec.name} ({mode}) could not be executed: "
            f"{type(exc).__name__}: {exc}\nPartial executed notebook: {where}"
        ) from exc
    seconds = time.perf_counter() - start
    os.replace(running_path, executed_path)
    failed_path.unlink(missing_ok=True)

    problems = check_promises(spec, output_dir)
    if problems:
        raise ReproductionError(
            f"notebook {spec.name} ({mode}) ran but did not deliver what the manifest "
            f"promises in {output_dir}:\n  - " + "\n  - ".join(problems)
        )
    return NotebookRun(spec.name, seconds, executed_path, output_dir, _files_under(output_dir))


def _keep_failed(running_path: Path, failed_path: Path) -> str:
    if running_path.exists():
        os.replace(running_path, failed_path)
        return str(failed_path)
    return "(none written)"


def publish(staging_dir: Path, final_dir: Path) -> list[str]:
    """Merge the staged provenance index into ``final_dir``, then move files one by one."""
    final_dir.mkdir(parents=True, exist_ok=True)
    staged_index = staging_dir / INDEX_NAME
    if staged_index.is_file():
        merge_index(final_dir, json.loads(staged_index.read_text(encoding="utf-8")))
    moved = []
    for relative in _files_under(staging_dir):
        if relative == INDEX_NAME:
            continue
        target = final_dir / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging_dir / relative, target)
        moved.append(relative)
    shutil.rmtree(staging_dir)
    return moved


def select(manifest: Sequence[NotebookSpec], only: Sequence[str] | None) -> list[NotebookSpec]:
    """The specs named in ``only`` (all when empty), in manifest order; ValueError if unknown."""
    if not only:
        return list(manifest)
    valid = [spec.name for spec in manifest]
    unknown = [name for name in only if name not in valid]
    if unknown:
        raise ValueError(f"unknown notebook name(s): {', '.join(unknown)}. "
                         f"Valid names: {', '.join(valid)}")
    return [spec for spec in manifest if spec.name in only]


def _display(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd())) + os.sep
    except ValueError:
        return str(path) + os.sep


def default_jobs(cpus: int | None = None) -> int:
    """Notebooks a reproduction runs at once: one per CPU, at most 2 (a study notebook's kernel
    holds a head and a simulator, about 2 GB, and a student's laptop may have 8 GB)."""
    return max(1, min(2, cpus if cpus is not None else (os.cpu_count() or 1)))


def cache_group(spec: NotebookSpec, mode: str = "quick", overrides: Mapping[str, Any] | None = None) -> str:
    """The name shared by notebooks whose runs in ``mode`` (with ``overrides``, e.g. ``--set
    run_dir=…``) share a study cache folder (04 and 07 share the CLIPort-style study's
    ``run_dir``): they run in one process, one after the other, so the second reads the first
    one's caches and no two kernels write one cache; otherwise the notebook's own name."""
    study = {**spec.parameters.get(mode, {}), **dict(overrides or {})}.get("run_dir")
    return f"study:{Path(study).name}" if study else spec.name


def cache_groups(specs: Sequence[NotebookSpec], mode: str = "quick",
                 overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[list[NotebookSpec]]:
    """``specs`` split by :func:`cache_group` (``overrides``: per notebook), each group in manifest
    order, groups in the order of their first notebook."""
    groups: dict[str, list[NotebookSpec]] = {}
    for spec in specs:
        groups.setdefault(cache_group(spec, mode, (overrides or {}).get(spec.name)), []).append(spec)
    return list(groups.values())


def longest_first(groups: Sequence[Sequence[NotebookSpec]]) -> list[list[NotebookSpec]]:
    """``groups`` ordered by their summed :attr:`NotebookSpec.quick_seconds`, longest first (ties
    keep their order): the longest-processing-time rule, whose makespan on ``m`` processes is at
    most 4/3 of the best possible (Graham 1969), where manifest order can leave the longest
    notebook to start last."""
    return sorted((list(g) for g in groups), key=lambda g: -sum(s.quick_seconds for s in g))


ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}


def _run_group(group: Sequence[NotebookSpec], mode: str, staging_root: Path, runs_dir: Path,
               overrides: Mapping[str, Mapping[str, Any]], log_progress: bool,
               environment: Mapping[str, str] | None = None) -> tuple[list[NotebookRun], ReproductionError | None]:
    """Run ``group`` in order into ``staging_root/<name>``; stop at the first failure, which is
    returned beside the runs that succeeded (nothing is published here)."""
    os.environ.update(environment or {})  # the kernels this process starts inherit it
    done: list[NotebookRun] = []
    for spec in group:
        staging = staging_root / spec.name
        if staging.exists():
            shutil.rmtree(staging)
        print(f"[{spec.name}] ({mode}) started", flush=True)
        try:
            done.append(run_notebook(spec, mode, staging, runs_dir / f"{spec.name}.ipynb",
                                     log_progress=log_progress, overrides=overrides[spec.name]))
        except ReproductionError as exc:
            return done, exc
        except Exception as exc:  # anything else (a full disk, a vanished file) is this notebook's failure too
            import traceback

            return done, ReproductionError(f"notebook {spec.name} ({mode}) could not be run: {type(exc).__name__}: "
                                           f"{exc}\n{traceback.format_exc()}")
    return done, None


def _run_groups(groups: Sequence[Sequence[NotebookSpec]], jobs: int, mode: str, staging_root: Path,
                runs_dir: Path, overrides: Mapping[str, Mapping[str, Any]],
                log_progress: bool) -> Iterator[tuple[list[NotebookRun], ReproductionError | None]]:
    """Each group's outcome as it finishes: in this process, in order (``jobs == 1``), or in
    ``jobs`` fresh processes, each computing on one thread (:data:`ONE_THREAD`). After a
    failure no further group starts; the ones running finish and are reported."""
    if jobs == 1:
        for group in groups:
            outcome = _run_group(group, mode, staging_root, runs_dir, overrides, log_progress)
            yield outcome
            if outcome[1] is not None:
                return
        return
    import concurrent.futures
    import multiprocessing

    queue = list(groups)
    pool = concurrent.futures.ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"))
    running: dict[concurrent.futures.Future, list[str]] = {}
    try:
        def submit_next() -> None:  # at most ``jobs`` groups are ever handed to the pool
            group = queue.pop(0)
            future = pool.submit(_run_group, group, mode, staging_root, runs_dir, overrides, False, ONE_THREAD)
            running[future] = [s.name for s in group]

        while queue and len(running) < jobs:
            submit_next()
        while running:
            done, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in done:
                names = running.pop(future)
                try:
                    outcome = future.result()
                except Exception as exc:  # the process itself failed (killed, out of memory): say which notebooks
                    outcome = ([], ReproductionError(f"notebook(s) {', '.join(names)} ({mode}) could not run in "
                                                     f"their process: {type(exc).__name__}: {exc}"))
                if outcome[1] is not None:
                    queue.clear()  # no further group starts; the running ones finish
                yield outcome
            while queue and len(running) < jobs:
                submit_next()
    finally:  # also when the caller stops early or publishing failed: nothing queued is left to start
        pool.shutdown(wait=True, cancel_futures=True)


def _print_summary(runs: list[NotebookRun]) -> None:
    if not runs:
        return
    width = max(len("notebook"), *(len(run.name) for run in runs))
    print(f"\n{'notebook':<{width}}  {'seconds':>8}  files")
    for run in runs:
        print(f"{run.name:<{width}}  {run.seconds:>8.1f}  {len(run.files)}")
    print(f"{'total':<{width}}  {sum(run.seconds for run in runs):>8.1f}")


def main(argv: Sequence[str] | None = None, *, manifest: Sequence[NotebookSpec] = MANIFEST,
         figures_root: str | os.PathLike[str] | None = None,
         runs_root: str | os.PathLike[str] | None = None, log_progress: bool = True) -> int:
    """Run the reproduction; returns 0 on success and 1 when a notebook fails."""
    parser = argparse.ArgumentParser(prog="python -m uanb reproduce", description=__doc__)
    parser.add_argument("--mode", choices=MODES, default="quick")
    parser.add_argument("--only", action="extend", nargs="+", metavar="NAME", default=[],
                        help="run only this notebook (repeatable)")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                        help="override a parameter of the notebooks' parameters cells (a JSON value "
                             "of the default's type; names and types are checked), recorded in the "
                             "provenance of what it writes; e.g. --set run_missing=false")
    parser.add_argument("--jobs", type=int, default=default_jobs(), metavar="N",
                        help=f"notebooks run at once, each in its own process on one thread (default "
                             f"{default_jobs()}: one per CPU, at most 2; 1 runs them in order with progress bars)")
    parser.add_argument("--rerun", action="store_true",
                        help="paper mode: run the CLIPort-style study live (resumably, in its run "
                             "directory) instead of reading its committed records (same as --set source=live)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be a whole number >= 1, got {args.jobs}")
    try:
        specs = select(manifest, args.only)
        overrides = overrides_for(specs, {**parse_overrides(args.set), **({"source": "live"} if args.rerun else {})})
    except ValueError as exc:
        parser.error(str(exc))

    figures_dir = Path(figures_root or repo_root() / "figures").resolve() / args.mode
    runs_dir = Path(runs_root or repo_root() / "runs").resolve() / args.mode
    staging_root = figures_dir / STAGING_NAME
    runs: list[NotebookRun] = []
    skipped: list[str] = []
    runnable: list[NotebookSpec] = []
    for spec in specs:
        missing = spec.missing_for_paper(overrides=overrides[spec.name]) if args.mode == "paper" else []
        shortfall = None if missing or args.mode != "paper" else spec.paper_shortfall(overrides=overrides[spec.name])
        if missing or shortfall:
            skipped.append(spec.name)
            why = (f"its study's committed files are not in this checkout yet ({', '.join(missing)}); "
                   f"{spec.paper_cost or 'run its study first'}") if missing else shortfall
            print(f"[{spec.name}] ({args.mode}) SKIPPED: {why}", flush=True)
            continue
        runnable.append(spec)
    groups = cache_groups(runnable, args.mode, overrides)
    jobs = min(args.jobs, len(groups)) if groups else 1
    if jobs > 1:
        groups = longest_first(groups)
    if jobs > 1:
        print(f"running {len(runnable)} notebooks in {jobs} processes (one thread each); notebooks that share "
              "a study's cache folder run one after another", flush=True)
    failure = None
    for group_runs, error in _run_groups(groups, jobs, args.mode, staging_root, runs_dir,
                                         {s.name: overrides[s.name] for s in runnable}, log_progress):
        for run in group_runs:
            moved = publish(staging_root / run.name, figures_dir)
            run.output_dir, run.files = figures_dir, tuple(moved)
            runs.append(run)
            print(f"    {run.name} done in {run.seconds:.1f} s, {len(moved)} files", flush=True)
        if error is not None:  # every failure is shown; the first decides nothing more than the others
            failure = failure or error
            print(f"\nFAILED: {error}", file=sys.stderr)
    if failure is not None:
        print(f"{_display(figures_dir)} keeps its previous files for the notebooks that failed or did not run; "
              f"partial outputs are in {_display(staging_root)}", file=sys.stderr)
        _print_summary(runs)
        return 1
    with contextlib.suppress(OSError):
        staging_root.rmdir()
    _print_summary(runs)
    if skipped:
        print(f"skipped (their studies' committed files are missing or fall short): {', '.join(skipped)}")
        if not runs:
            print("nothing was run", file=sys.stderr)
            return 1
    print(f"\nFigures and tables: {_display(figures_dir)}  executed notebooks: "
          f"{_display(runs_dir)}")
    if args.mode == "paper" and figures_root is None:  # the committed tables: README quotes them
        for path in readme_tables.refresh(repo_root()):
            print(f"README: refreshed the block of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
