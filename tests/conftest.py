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


@pytest.fixture(scope="session")
def checked_run(tmp_path_factory: pytest.TempPathFactory):
    """``checked_run(spec)``: the notebook's one quick-mode execution under nbval, run on first
    use and shared by every test of the session (see :mod:`uanb.repro.notebook_check`). Each
    study's caches go to one fresh folder per session, named as the study's own run folder
    (notebooks 04 and 07 share the CLIPort study's), never runs/."""
    from pathlib import Path

    from uanb.repro.notebook_check import run_under_nbval

    cache: dict[str, object] = {}
    study_root = tmp_path_factory.mktemp("study-runs")

    def _get(spec):
        if spec.name not in cache:
            study = spec.parameters["quick"].get("run_dir")
            cache[spec.name] = run_under_nbval(spec, tmp_path_factory.mktemp(spec.name),
                                               run_dir=study_root / Path(study).name if study else None)
        return cache[spec.name]

    return _get


@pytest.fixture(scope="module")
def one_thread_and_tmp_demo_cache(tmp_path_factory: pytest.TempPathFactory):
    """One torch thread (a shared 2-core machine) and a throwaway demonstration cache, for a
    whole test module (``pytestmark = pytest.mark.usefixtures("one_thread_and_tmp_demo_cache")``)."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("UANB_DEMO_CACHE", str(tmp_path_factory.mktemp("demo-cache")))
        yield
    torch.set_num_threads(previous)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``) every test module without a group of its own runs
    in one process, so a module-scoped fixture (a mini head trained once, a head loaded once) is
    built once, not once per process; notebooks keep their study-cache groups."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(Path(str(item.fspath)).stem))
    items[:] = notebook_groups_first(items)


def notebook_groups_first(items: list[pytest.Item]) -> list[pytest.Item]:
    """The items of each notebook's group (the longest first, by the notebooks' measured quick
    seconds, :attr:`uanb.repro.reproduce.NotebookSpec.quick_seconds`), then every other item in
    collection order. xdist hands groups to its processes in this order, so the long notebook
    executions start at once instead of running alone at the end (longest processing time first)."""
    from uanb.repro.reproduce import MANIFEST, cache_group

    seconds: dict[str, float] = {}
    for spec in MANIFEST:
        seconds[cache_group(spec)] = seconds.get(cache_group(spec), 0.0) + spec.quick_seconds

    def group(item: pytest.Item) -> str:
        return str(item.get_closest_marker("xdist_group").args[0])

    timed = [i for i in items if group(i) in seconds]
    timed.sort(key=lambda i: -seconds[group(i)])  # stable: a group's items keep their order
    return timed + [i for i in items if group(i) not in seconds]


def chromium_path() -> str:
    """Debian's chromium for the browser tier (never a downloaded build); a failure, not a skip,
    when it is missing."""
    import shutil

    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("Chromium is not installed: `make test-browser` installs Debian's chromium with apt")


@pytest.fixture(scope="module")
def browser():
    """One Playwright Chromium per browser-tier test module (``tests/test_browser.py``,
    ``tests/test_book_browser.py``)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
        yield b
        b.close()
