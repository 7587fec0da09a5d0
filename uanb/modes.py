"""Quick and paper settings, defined once for every notebook and study.

*quick* is what ``make reproduce`` and the tests run (minutes on two cores); *paper* is the
full-size run behind ``figures/paper/``. Three readers take their numbers from here and
nowhere else:

* the reproduction driver (:mod:`uanb.repro.reproduce`) injects :func:`notebook_parameters`
  into each notebook with papermill;
* the CLIPort-style study's command line (:mod:`uanb.studies.cliport.run`) runs
  :data:`CLIPORT_STUDY` of a mode;
* a notebook opened by hand uses its own ``parameters`` cell, whose defaults are the quick
  values (a test checks that they agree).

Plain data and the standard library only, so the lowest layer of the package can hold it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

MODES: tuple[str, ...] = ("quick", "paper")

#: The CLIPort-style study's sizes per mode (demonstrations and episodes per task; τ in pixels).
#: ``run_dir`` is relative to the repository root; quick and paper never share a directory.
CLIPORT_STUDY: dict[str, dict[str, Any]] = {
    "quick": {"run_dir": "runs/cliport-quick", "n_calibration": 3, "calibration_sizes": [1, 3],
              "n_holdout": 2, "n_validation": 1, "taus_px": [5], "n_test": 2,
              "test_chunk": 2},
    "paper": {"run_dir": "runs/cliport", "n_calibration": 100, "calibration_sizes": [5, 10, 25, 50, 100],
              "n_holdout": 50, "n_validation": 50, "taus_px": [1, 2, 3, 5, 7, 10], "n_test": 1000,
              "test_chunk": 25},
}

#: The PerAct-style study's sizes per mode (demonstrations and episodes per task; τ in centimetres);
#: ``tasks`` empty means every RLBench-style task of the kit. ``n_greedy``: sweep seeds per task on
#: which greedy's validation success decides whether the head is a real policy.
PERACT_STUDY: dict[str, dict[str, Any]] = {
    "quick": {"run_dir": "runs/peract-quick", "tasks": ["reach_target"],
              "n_calibration": 2, "calibration_sizes": [1, 2], "n_holdout": 1, "n_validation": 1, "n_greedy": 1,
              "taus_cm": [5], "n_test": 2, "test_chunk": 1},
    "paper": {"run_dir": "runs/peract", "tasks": [], "n_calibration": 25, "calibration_sizes": [5, 10, 25],
              "n_holdout": 10, "n_validation": 20, "n_greedy": 50, "taus_cm": [2, 3, 4, 5, 6], "n_test": 100,
              "test_chunk": 10},
}

#: The RVT-style study: the PerAct-style study's sizes (the same tasks, demonstrations and caps).
RVT_STUDY: dict[str, dict[str, Any]] = {
    "quick": {**PERACT_STUDY["quick"], "run_dir": "runs/rvt-quick"},
    "paper": {**PERACT_STUDY["paper"], "run_dir": "runs/rvt"},
}

#: PerAct's exact arm (:mod:`uanb.studies.keyframe.peract_exact`): the PerAct-style study's calibration
#: demonstrations and sweep seeds, Algorithm 1's τ over 3-6 cm, no held-out or size study
#: (``05`` has them for the same head), 100 test seeds of its own range
PERACT_EXACT_STUDY: dict[str, dict[str, Any]] = {
    "quick": {**PERACT_STUDY["quick"], "run_dir": "runs/peract-exact-quick", "calibration_sizes": [2],
              "n_holdout": 0, "taus_cm": [3]},
    "paper": {**PERACT_STUDY["paper"], "run_dir": "runs/peract-exact", "calibration_sizes": [25], "n_holdout": 0,
              "n_greedy": 20, "taus_cm": [3, 4, 5, 6]},
}

#: Study settings that only the command-line run uses (the notebooks read what it stored).
STUDY_RUN_ONLY: tuple[str, ...] = ("test_chunk",)


def _study_for_notebook(mode: str, names: tuple[str, ...] | None = None,
                        study: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The settings of ``study`` (default: the CLIPort study) in ``mode`` as notebook parameters
    (``run_dir`` seen from notebooks/)."""
    s = {k: v for k, v in (study or CLIPORT_STUDY)[mode].items() if k not in STUDY_RUN_ONLY}
    s["run_dir"] = "../" + s["run_dir"]
    return {k: s[k] for k in (names or tuple(s))}


#: Where notebooks 04 to 07 take the study from: ``live`` runs it (resumably, in ``run_dir``),
#: ``committed`` reads the committed records and fits in ``records_dir``
#: (:mod:`uanb.studies.committed`); ``reproduce --rerun`` turns paper mode live.
STUDY_SOURCE: dict[str, dict[str, str]] = {
    "quick": {"source": "live", "records_dir": "../figures/paper"},
    "paper": {"source": "committed", "records_dir": "../figures/paper"},
}
SOURCES: tuple[str, ...] = ("live", "committed")

#: How notebooks 04 to 07 run a committed head live (``uanb.heads.pretrained.PRECISIONS``): quick
#: mode in fp32 on every CPU (where the CPU has no native bf16 kernels, bf16 autocast runs on
#: reference kernels: 10 to 27 times slower forward passes, measured by
#: ``python -m uanb.bench keyframe``); paper mode in the precision the weights were
#: trained in, as the committed records were made.
STUDY_INFERENCE: dict[str, dict[str, str]] = {"quick": {"precision": "fp32"}, "paper": {"precision": "trained"}}

#: Notebook name → mode → the parameters papermill injects (besides ``mode`` and ``output_dir``).
NOTEBOOK_PARAMETERS: dict[str, dict[str, dict[str, Any]]] = {
    "01_calibration_and_ece": {"quick": {"n_simulations": 200}, "paper": {"n_simulations": 2000}},
    "02_uncertainty_aware_selection": {
        "quick": {"speed_sides": [8, 12, 16, 24, 32, 48, 64, 100], "speed_repeats": 3,
                  "brute_force_max_cells": 4096},
        "paper": {"speed_sides": [8, 12, 16, 20, 24, 32, 48, 64, 80, 100], "speed_repeats": 9,
                  "brute_force_max_cells": 13824},
    },
    "03_tasks": {"quick": {"n_directions": 4, "n_kit_shapes": 6, "n_expert_seeds": 2},
                 "paper": {"n_directions": 16, "n_kit_shapes": 20, "n_expert_seeds": 20}},
    "03b_rlbench_tasks": {"quick": {"n_expert_seeds": 2, "max_frames": 7},
                          "paper": {"n_expert_seeds": 50, "max_frames": 8}},
    "03c_evaluation_engine": {"quick": {"n_calibration": 5, "n_episodes": 4},
                              "paper": {"n_calibration": 25, "n_episodes": 50}},
    "04_cliport": {mode: {**_study_for_notebook(mode), "n_cases": n_cases, **STUDY_SOURCE[mode],
                          **STUDY_INFERENCE[mode]}
                   for mode, n_cases in (("quick", 2), ("paper", 3))},
    "07_distractors": {
        mode: {**_study_for_notebook(mode, ("run_dir", "n_calibration", "n_validation", "taus_px", "n_test")),
               "n_cases": n_cases, **STUDY_SOURCE[mode], **STUDY_INFERENCE[mode]}
        for mode, n_cases in (("quick", 10), ("paper", 40))
    },
    "05_peract": {mode: {**_study_for_notebook(mode, study=PERACT_STUDY), **STUDY_SOURCE[mode],
                         **STUDY_INFERENCE[mode]}
                  for mode in ("quick", "paper")},
    "06_rvt": {mode: {**_study_for_notebook(mode, study=RVT_STUDY), **STUDY_SOURCE[mode], **STUDY_INFERENCE[mode]}
               for mode in ("quick", "paper")},
    # reads the committed files of 04-07 in both modes; paper mode adds the PDF exports
    "08_paper_tables_and_figures": {
        mode: {"records_dir": "../figures/paper", "formats": formats, "distractor_search": 40, "byo_demos": 3}
        for mode, formats in (("quick", ["png"]), ("paper", ["png", "pdf"]))
    },
    # quick: a 20-step CLIPort-style continuation on two demonstrations; both modes read the committed
    # snapshot rows, levels and validation files of the premise dial (figures/paper/09_*)
    "09_premise_dial": {
        mode: {"quick_run_dir": run_dir, "quick_steps": 20, "task": "stack-block-pyramid-seq-seen-colors",
               "formats": formats}
        for mode, run_dir, formats in (("quick", "../runs/dial-quick", ["png"]), ("paper", "", ["png", "pdf"]))
    },
    # quick: a 20-demonstration CLIPort-style pool scored live; paper: the committed pools of both
    # families (figures/paper/10_conformal_pool_*.json), one demonstration spooled for the heatmap
    "10_conformal_ask_for_help": {
        "quick": {"pools_dir": "", "run_dir": "../runs/conformal-quick", "task": "stack-block-pyramid-seq-seen-colors",
                  "n_pool": 20, "alphas": [0.1, 0.2], "n_splits": 200, "formats": ["png"]},
        "paper": {"pools_dir": "../figures/paper", "run_dir": "../runs/conformal-map",
                  "task": "stack-block-pyramid-seq-seen-colors", "n_pool": 20, "alphas": [0.05, 0.1, 0.2],
                  "n_splits": 500, "formats": ["png", "pdf"]},
    },
}


def notebook_parameters(name: str, mode: str) -> dict[str, Any]:
    """A copy of the parameters notebook ``name`` runs with in ``mode`` (quick or paper)."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(MODES)}")
    try:
        by_mode = NOTEBOOK_PARAMETERS[name]
    except KeyError:
        raise ValueError(f"no settings for notebook {name!r}; known: {', '.join(NOTEBOOK_PARAMETERS)}") from None
    return {k: list(v) if isinstance(v, list) else v for k, v in by_mode[mode].items()}


#: The range (inclusive) of every numeric notebook parameter, beside the type its default
#: declares; a list parameter's range holds for each of its items. The reproduction driver checks
#: ``--set`` values against it before a notebook runs, and each notebook checks its parameters
#: again (:func:`check_parameters`) for papermill users.
PARAMETER_RANGES: dict[str, tuple[float, float]] = {
    "alphas": (1e-3, 0.999), "brute_force_max_cells": (1, 10**7), "byo_demos": (1, 100), "calibration_sizes": (1, 1000),
    "distractor_search": (1, 1000), "frame_every": (1, 10**4),
    "max_frames": (1, 100), "n_calibration": (1, 1000), "n_cases": (1, 100), "n_directions": (1, 360),
    "n_episodes": (1, 1000), "n_expert_seeds": (1, 1000), "n_greedy": (1, 1000), "n_heatmaps": (1, 10**5),
    "n_holdout": (1, 1000), "n_kit_shapes": (1, 100), "n_pool": (4, 1000), "n_splits": (1, 10**5),
    "n_simulations": (1, 10**6), "n_test": (1, 1000), "quick_steps": (2, 10**4),
    "n_validation": (1, 1000), "seed": (0, 2**32 - 1), "speed_repeats": (1, 100), "speed_sides": (2, 1000),
    "taus_cm": (1e-3, 100), "taus_px": (1e-3, 1000), "workers": (1, 64),
}


#: the figure formats a notebook's ``formats`` parameter may list (matplotlib writes each)
FIGURE_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")


def parameter_problem(name: str, value: Any) -> str | None:
    """Why ``value`` is outside the range of parameter ``name`` (:data:`PARAMETER_RANGES`; for
    ``formats`` a non-empty list of :data:`FIGURE_FORMATS`), or None."""
    import math

    if name == "formats":
        if not isinstance(value, (list, tuple)) or not value or any(f not in FIGURE_FORMATS for f in value):
            return f"formats={value!r}: formats must be a non-empty list of {', '.join(FIGURE_FORMATS)}"
        return None
    if name not in PARAMETER_RANGES:
        return None
    lo, hi = PARAMETER_RANGES[name]
    items = value if isinstance(value, (list, tuple)) else [value]
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item) \
                or not lo <= item <= hi:
            what = "each item of " if isinstance(value, (list, tuple)) else ""
            return f"{name}={value!r}: {what}{name} must be a number in [{lo:g}, {hi:g}], got {item!r}"
    return None


def check_parameters(values: Mapping[str, Any]) -> None:
    """Refuse (ValueError) any notebook parameter of ``values`` (a notebook's ``globals()``)
    outside its range, before the notebook computes anything with it."""
    problems = [p for p in (parameter_problem(k, v) for k, v in values.items()
                            if k in PARAMETER_RANGES or k == "formats") if p]
    if problems:
        raise ValueError("; ".join(problems))

