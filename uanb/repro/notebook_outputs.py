"""Keep the stored outputs that nbval checks, and nothing else, in the tracked notebooks.

``pytest --nbval-lax`` compares only the cells marked ``# NBVAL_CHECK_OUTPUT`` against the
outputs stored in the notebook. ``python -m uanb refresh-outputs [NAME ...]`` re-executes each
notebook with its default parameters (headless), stores the new outputs of exactly those
cells, and strips every other output, so the tracked notebooks stay small and diffable.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

CHECK_MARK = "# NBVAL_CHECK_OUTPUT"


def is_checked(cell) -> bool:
    """True for a code cell whose output nbval compares in lax mode."""
    return cell.cell_type == "code" and CHECK_MARK in cell.source


def strip_unchecked(nb) -> None:
    """Remove outputs and execution counts from every cell that nbval does not check."""
    for cell in nb.cells:
        if cell.cell_type == "code" and not is_checked(cell):
            cell.outputs = []
            cell.execution_count = None


def refresh(path: Path) -> int:
    """Execute ``path`` headless with its defaults; store only the checked cells' outputs."""
    import nbformat
    import papermill

    from .reproduce import headless_env

    source = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as tmp:
        executed_path = Path(tmp) / path.name
        with headless_env():
            papermill.execute_notebook(str(path), str(executed_path), cwd=str(path.parent),
                                       kernel_name="python3", language="python", progress_bar=False)
        executed = nbformat.read(executed_path, as_version=4)
    if len(executed.cells) != len(source.cells):
        raise RuntimeError(f"{path.name}: executed notebook has a different number of cells")
    stored = 0
    for src, done in zip(source.cells, executed.cells):
        if is_checked(src):
            src.outputs = done.outputs
            src.execution_count = done.execution_count
            stored += 1
    strip_unchecked(source)
    nbformat.write(source, path)
    return stored


def main(names: Sequence[str]) -> int:
    """Refresh the named notebooks (all of notebooks/ when none are named)."""
    from ..artifacts import repo_root

    folder = repo_root() / "notebooks"
    paths = [folder / f"{n}.ipynb" for n in names] if names else sorted(folder.glob("*.ipynb"))
    for path in paths:
        if not path.is_file():
            print(f"refresh-outputs: no notebook {path}")
            return 2
        print(f"{path.name}: stored outputs of {refresh(path)} checked cell(s)", flush=True)
    return 0
