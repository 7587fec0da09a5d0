"""Shared test setup: headless kernels and tiny throwaway notebooks."""

from __future__ import annotations

import os

os.environ["UANB_HEADLESS"] = "1"  # inherited by nbval and papermill kernels

from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def kernel_can_import_uanb(monkeypatch: pytest.MonkeyPatch) -> None:
    """Let kernels started by the test import this checkout of uanb, installed or not."""
    existing = os.environ.get("PYTHONPATH")
    value = str(REPO_ROOT) + (os.pathsep + existing if existing else "")
    monkeypatch.setenv("PYTHONPATH", value)
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.fixture
def make_notebook(tmp_path: Path) -> Callable[..., Path]:
    """Factory: ``make_notebook(name, parameters_source, *cell_sources) -> path``.

    The first code cell is tagged ``parameters`` (papermill injects after it).
    """
    import nbformat

    def _make(name: str, parameters: str, cells: Sequence[str]) -> Path:
        nb = nbformat.v4.new_notebook()
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                     "language": "python"}
        params = nbformat.v4.new_code_cell(parameters)
        params.metadata["tags"] = ["parameters"]
        nb.cells = [params, *(nbformat.v4.new_code_cell(src) for src in cells)]
        path = tmp_path / "notebooks" / f"{name}.ipynb"
        path.parent.mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, path)
        return path

    return _make
