"""Run a notebook once in quick mode under nbval: one execution checks the stored outputs and
writes the figures and key numbers that the tests then inspect.

papermill injects the quick-mode parameters into a copy of the notebook without executing it
(``prepare_only``); ``pytest --nbval-lax`` then executes that copy, comparing every cell marked
``# NBVAL_CHECK_OUTPUT`` with the output stored in the tracked notebook, while the notebook
itself writes its figures and key numbers into the given output folder. Running papermill and
nbval separately executed every notebook twice.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .reproduce import NotebookSpec


@dataclass(frozen=True)
class CheckedRun:
    """What one quick-mode execution under nbval left behind."""

    spec: NotebookSpec
    output_dir: Path
    returncode: int
    report: str
    seconds: float

    @property
    def passed(self) -> bool:
        return self.returncode == 0

    def key_numbers(self) -> dict[str, Any]:
        """The ``numbers`` of the key-numbers file the run wrote."""
        path = self.output_dir / self.spec.key_numbers_file
        return json.loads(path.read_text(encoding="utf-8"))["numbers"]


def quick_parameters(spec: NotebookSpec, output_dir: Path, run_dir: Path | None = None) -> dict[str, Any]:
    """The spec's quick parameters, mode and ``output_dir``; relative paths made absolute
    (they are relative to the notebook's folder, and the copy runs elsewhere). ``run_dir``
    replaces the study cache folder of notebooks that declare one."""
    folder = spec.resolved_path().parent
    params: dict[str, Any] = {}
    for name, value in spec.parameters.get("quick", {}).items():
        if isinstance(value, str) and value.startswith(("./", "../")):
            value = str((folder / value).resolve())
        params[name] = value
    if run_dir is not None and "run_dir" in params:
        params["run_dir"] = str(run_dir)
    return {**params, "mode": "quick", "output_dir": str(output_dir)}


def run_under_nbval(spec: NotebookSpec, workdir: Path, run_dir: Path | None = None,
                    timeout_s: float = 1800) -> CheckedRun:
    """Prepare ``spec`` with its quick parameters in ``workdir`` and execute it under nbval.

    The kernel inherits this process's environment (a CPU kernel path set by
    ``make test-kernels``, for example).
    ``run_dir`` replaces the study cache folder (default: the one the spec names, under
    ``runs/``), so that a run on another kernel path recomputes instead of reading a cache.
    """
    import papermill

    workdir.mkdir(parents=True, exist_ok=True)
    output_dir = workdir / "out"
    output_dir.mkdir(exist_ok=True)
    prepared = workdir / f"{spec.name}.ipynb"
    papermill.execute_notebook(str(spec.resolved_path()), str(prepared),
                               parameters=quick_parameters(spec, output_dir, run_dir), prepare_only=True,
                               kernel_name="python3", language="python", progress_bar=False)
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--nbval-lax",
               "--nbval-current-env", f"--nbval-cell-timeout={int(timeout_s)}", prepared.name]
    run_env = {**os.environ, "UANB_HEADLESS": "1", "MPLBACKEND": "Agg"}
    start = time.perf_counter()
    proc = subprocess.run(command, cwd=workdir, env=run_env, capture_output=True, text=True,
                          timeout=timeout_s, check=False)
    return CheckedRun(spec, output_dir, proc.returncode, proc.stdout + proc.stderr,
                      time.perf_counter() - start)
