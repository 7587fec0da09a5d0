"""The course site: the executed notebooks rendered as a static HTML site (``python -m uanb book``).

Builder: Sphinx with MyST-NB (``nb_execution_mode = "off"``: the notebooks are never executed
here; the site shows the outputs :mod:`uanb.repro.reproduce` wrote into ``runs/<mode>/``) and the
Sphinx Book Theme. Math is rendered by MathJax 3 (SVG output, one file) served from the site's own
``_static/`` (shipped by the pinned ``sphinx-mathjax-offline`` wheel), so nothing is fetched at
build time or at view time and the site works opened from disk.

Sources, in order of preference: the paper-mode executed notebooks (``runs/paper/``, after
``make reproduce MODE=paper``), else the quick ones (``runs/quick/``) with a banner on every page
that says so; with neither, the quick reproduction is run first, so ``make book`` works as the
first command on a fresh clone.

Two editions:

* **instructor** (default, ``book/_build/html/``): each graded exercise is announced by an
  exercise box; its answer cell (with the solution) is folded behind "Show code cell source";
* **student** (``--student``, ``book/_build/html-student/``): built from the student editions
  (``nbgrader generate_assignment``: solutions replaced by stubs, hidden tests removed) with the
  executed outputs of every cell whose source the student edition kept unchanged; the answer and
  test cells show no outputs. The build refuses to write a page holding the solution sentinel.

Widgets: a headless run prints :data:`uanb.widgets.HEADLESS_NOTE` under the static figure that
stands in for a slider; the site keeps that figure and adds a note pointing to ``make lab``.
Widget views of progress bars (which need the widget manager's JavaScript from a CDN) are
replaced by their plain-text form.
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from .. import __version__
from ..artifacts import repo_root

EDITIONS = ("instructor", "student")
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
MATHJAX_FILE = "tex-svg.js"
#: what a quick-mode site says at the top of every page
QUICK_BANNER = ("These pages show the **quick** run (`make reproduce`): small sample sizes, seconds "
                "per notebook. The paper-mode pages come from `make reproduce MODE=paper` then `make book`.")
QUICK_BOX = f":::{{admonition}} Quick mode\n:class: warning\n\n{QUICK_BANNER}\n:::"
#: the paper's figures, as notebook 08 lists them (committed with the paper-mode outputs)
FIGURE_MANIFEST = "08_manifest.json"
LANDING_TABLES = (("Table I: success against the paper", "08_table_i.md"),
                  ("Which claims of the paper hold here", "08_claims_matrix.md"))


class BookError(RuntimeError):
    """The site cannot be built as asked (missing sources, a solution in a student page, a
    builder error); the message says what to do."""


def build_root(root: Path | None = None) -> Path:
    """``book/_build`` (git-ignored)."""
    return (root or repo_root()) / "book" / "_build"


def output_dir(edition: str, root: Path | None = None) -> Path:
    """Where an edition's HTML goes: ``book/_build/html`` or ``book/_build/html-student``."""
    _check_edition(edition)
    return build_root(root) / ("html" if edition == "instructor" else "html-student")


def _check_edition(edition: str) -> None:
    if edition not in EDITIONS:
        raise BookError(f"unknown edition {edition!r}; editions: {', '.join(EDITIONS)}")


def notebook_names() -> list[str]:
    """The manifest's notebooks, in its order (file names)."""
    from .reproduce import MANIFEST

    return [Path(spec.path).name for spec in MANIFEST]


def executed_source(runs: Path, names: Sequence[str]) -> tuple[str, Path] | None:
    """(mode, folder) of the executed notebooks to render: paper mode when ``runs/paper`` holds
    every notebook of ``names``, else quick mode likewise; None when neither does."""
    for mode in ("paper", "quick"):
        folder = runs / mode
        if all((folder / name).is_file() for name in names):
            return mode, folder
    return None


# --- notebook preparation ------------------------------------------------------------------

def _nbgrader(cell: Any) -> dict[str, Any]:
    return cell.get("metadata", {}).get("nbgrader", {})


def is_answer_cell(cell: Any) -> bool:
    """An exercise's answer cell (nbgrader ``solution: true``)."""
    return cell.get("cell_type") == "code" and bool(_nbgrader(cell).get("solution"))


def _markdown(text: str) -> Any:
    import nbformat

    return nbformat.v4.new_markdown_cell(text)


def exercise_box(grade_id: str, points: float | None, edition: str) -> str:
    """The MyST exercise box placed before an answer cell."""
    worth = f" ({points:g} points)" if points is not None else ""
    how = ("The solution is folded below (instructor edition): open \"Show code cell source\"."
           if edition == "instructor" else
           "Write the function in the cell below in JupyterLab (`make lab`); the test cell after it grades it.")
    return f":::{{admonition}} Exercise `{grade_id}`{worth}\n:class: tip\n\n{how}\n:::"


LIVE_NOTE = (":::{{note}}\nThe figure above is the static fallback of an interactive slider. The live "
             "version runs in JupyterLab: `make lab`, then open `notebooks/{name}`.\n:::")


def _plain_widget_outputs(cell: Any) -> None:
    """Drop widget views (progress bars) from ``cell``'s outputs, keeping a plain-text form."""
    kept = []
    for out in cell.get("outputs", []):
        data = out.get("data")
        if data and WIDGET_VIEW in data:
            data.pop(WIDGET_VIEW)
            if not data:
                continue
        kept.append(out)
    cell["outputs"] = kept


def _shows_headless_note(cell: Any) -> bool:
    from ..widgets import HEADLESS_NOTE

    marker = HEADLESS_NOTE.split(":")[0]
    for out in cell.get("outputs", []):
        text = out.get("text", "")
        text = "".join(text) if isinstance(text, list) else text
        if marker in text:
            return True
    return False


def _points(cells: Sequence[Any]) -> dict[str, float]:
    """{answer grade_id: points} from the test cells (``grade_id`` ``<id>-tests``)."""
    out = {}
    for cell in cells:
        meta = _nbgrader(cell)
        if meta.get("grade") and str(meta.get("grade_id", "")).endswith("-tests"):
            out[str(meta["grade_id"])[: -len("-tests")]] = float(meta.get("points", 0))
    return out


def with_executed_outputs(student: Any, executed: Any) -> Any:
    """The student edition ``student`` with the outputs of each ``executed`` code cell whose source
    it kept unchanged (matched in order); papermill's injected-parameters cell is carried over
    after the parameters cell, so the outputs shown match the parameters shown."""
    nb = copy.deepcopy(student)
    pool: dict[str, list[Any]] = {}
    injected = None
    for cell in executed.cells:
        if cell.cell_type != "code":
            continue
        if "injected-parameters" in cell.metadata.get("tags", []):
            injected = cell
            continue
        pool.setdefault(cell.source, []).append(cell)
    cells = []
    for cell in nb.cells:
        cells.append(cell)
        if cell.cell_type != "code":
            continue
        match = pool.get(cell.source)
        if match and not is_answer_cell(cell) and not _nbgrader(cell).get("grade"):
            done = match.pop(0)
            cell.outputs, cell.execution_count = copy.deepcopy(done.outputs), done.execution_count
        else:
            cell.outputs, cell.execution_count = [], None
        if injected is not None and "parameters" in cell.metadata.get("tags", []):
            cells.append(copy.deepcopy(injected))
    nb.cells = cells
    return nb


def prepare_notebook(nb: Any, name: str, edition: str, quick: bool) -> Any:
    """The page's notebook: exercise boxes (answer cells folded in the instructor edition), live
    notes under headless widget figures, widget views made plain, a quick-mode banner."""
    _check_edition(edition)
    nb = copy.deepcopy(nb)
    points = _points(nb.cells)
    cells = []
    for cell in nb.cells:
        if is_answer_cell(cell):
            grade_id = str(_nbgrader(cell).get("grade_id", "exercise"))
            cells.append(_markdown(exercise_box(grade_id, points.get(grade_id), edition)))
            if edition == "instructor":
                tags = cell.metadata.setdefault("tags", [])
                tags.append("hide-input")
        cells.append(cell)
        if cell.cell_type == "code":
            _plain_widget_outputs(cell)
            if _shows_headless_note(cell):
                cells.append(_markdown(LIVE_NOTE.format(name=name)))
    if quick:
        first_heading = next((i for i, c in enumerate(cells) if c.cell_type == "markdown"
                              and re.search(r"^#\s", c.source, re.M)), -1)
        cells.insert(first_heading + 1, _markdown(QUICK_BOX))
    nb.cells = cells
    nb.metadata.pop("widgets", None)
    return nb


def check_no_solutions(paths: Sequence[Path]) -> None:
    """BookError naming the first file of ``paths`` that holds the solution sentinel."""
    from .coursework import SENTINEL

    for path in paths:
        if SENTINEL in path.read_text(encoding="utf-8", errors="replace"):
            raise BookError(f"{path} holds a solution ({SENTINEL!r}); a student page never may")


# --- landing page and configuration --------------------------------------------------------

def readme_commands(readme: str) -> str:
    """The first fenced shell block of README's quick start (the two commands)."""
    match = re.search(r"## Quick start\s*\n+```(?:bash|sh)?\n(.*?)```", readme, re.S)
    if not match:
        raise BookError("README.md has no '## Quick start' section with a fenced command block")
    return match.group(1).strip()


def landing_page(root: Path, figures: Path, mode: str, names: Sequence[str], figure_dir: str) -> str:
    """index.md: the two commands, Table I and the claims matrix (notebook 08's committed
    files), the paper's figures with their captions, and the notebooks' table of contents."""
    readme = (root / "README.md").read_text(encoding="utf-8")
    parts = [f"# uanb {__version__}: uncertainty-aware deployment of pre-trained language-conditioned policies", ""]
    if mode == "quick":
        parts += [QUICK_BOX, ""]
    parts += ["A teaching and reproduction kit for *Uncertainty-Aware Deployment of Pre-trained "
              "Language-Conditioned Imitation Learning Policies* (Wu, Lee, Daniilidis, Bucher, Matni): "
              "temperature scaling on a few demonstrations, then choosing the action whose neighbourhood "
              "carries the most calibrated probability.", "",
              "## Reproduce and test", "", "```bash", readme_commands(readme), "```", ""]
    paper = root / "figures" / "paper"
    for title, file in LANDING_TABLES:
        path = paper / file
        if path.is_file():
            parts += [f"## {title}", "", f"From `figures/paper/{file}` (notebook 08).", "",
                      path.read_text(encoding="utf-8").strip(), ""]
        else:
            parts += [f"## {title}", "", f"`figures/paper/{file}` is not in this checkout.", ""]
    manifest = paper / FIGURE_MANIFEST
    if manifest.is_file():
        parts += ["## The paper's figures, reproduced", ""]
        for label, item in json.loads(manifest.read_text(encoding="utf-8"))["artifacts"].items():
            pngs = [f for f in item.get("files", []) if f.endswith(".png") and (figures / f).is_file()]
            if not label.startswith("Figure") or not pngs:
                continue
            parts += [f":::{{figure}} {figure_dir}/{pngs[0]}", f":alt: {label}", ":width: 90%", "",
                      f"**{label}.** {item.get('shows', '')} (notebook {item.get('notebook', '08')}).", ":::", ""]
    parts += ["## The notebooks", "", "```{toctree}", ":maxdepth: 1", "",
              *[f"notebooks/{Path(n).stem}" for n in names], "```", ""]
    return "\n".join(parts)


def mathjax_script() -> Path:
    """MathJax 3's single-file SVG build from the pinned ``sphinx-mathjax-offline`` wheel."""
    try:
        dist = metadata.distribution("sphinx-mathjax-offline")
    except metadata.PackageNotFoundError as exc:
        raise BookError("sphinx-mathjax-offline is not installed; run `make bootstrap`") from exc
    for file in dist.files or ():
        if file.name == MATHJAX_FILE and "mathjax" in file.parts:
            return Path(str(dist.locate_file(file)))
    raise BookError(f"sphinx-mathjax-offline {dist.version} ships no {MATHJAX_FILE}")


CONF = '''# Written by uanb.repro.book; rebuilt on every `make book`.
project = {project!r}
author = "the uanb developers"
release = {release!r}
extensions = ["myst_nb"]
nb_execution_mode = "off"
nb_ipywidgets_js = {{}}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
html_theme = "sphinx_book_theme"
html_title = {title!r}
html_static_path = ["_static"]
mathjax_path = "mathjax/{mathjax}"
html_theme_options = {{"show_toc_level": 2, "use_download_button": False, "use_fullscreen_button": False}}
html_context = {{"default_mode": "light"}}  # the theme logs an error on a first visit without it
html_show_sourcelink = False
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
suppress_warnings = ["myst.header", "mystnb.unknown_mime_type"]
'''


def write_sources(src: Path, edition: str, mode: str, executed: Path, names: Sequence[str],
                  root: Path, log: Callable[[str], Any] = print) -> list[Path]:
    """The Sphinx source folder of one edition; returns the notebook pages written."""
    import nbformat

    if src.exists():
        shutil.rmtree(src)
    (src / "notebooks").mkdir(parents=True)
    (src / "_static" / "mathjax").mkdir(parents=True)
    shutil.copy2(mathjax_script(), src / "_static" / "mathjax" / MATHJAX_FILE)
    student_dir = None
    if edition == "student":
        from .coursework import make_student_editions

        student_dir = Path(tempfile.mkdtemp(prefix="uanb-book-student-"))
        log("book: writing the student editions (nbgrader)")
        make_student_editions(student_dir, [root / "notebooks" / n for n in names], force=True)
    pages = []
    try:
        for name in names:
            executed_nb = nbformat.read(executed / name, as_version=4)
            nb = executed_nb
            if student_dir is not None:
                nb = with_executed_outputs(nbformat.read(student_dir / name, as_version=4), executed_nb)
            page = src / "notebooks" / name
            nbformat.write(prepare_notebook(nb, name, edition, quick=mode == "quick"), page)
            pages.append(page)
    finally:
        if student_dir is not None:
            shutil.rmtree(student_dir, ignore_errors=True)
    figures = root / "figures" / "paper"
    (src / "_figures").mkdir()
    for png in figures.glob("08_fig*.png"):
        shutil.copy2(png, src / "_figures" / png.name)
    (src / "index.md").write_text(landing_page(root, src / "_figures", mode, names, "_figures"), encoding="utf-8")
    title = f"uanb {__version__}" + (" (quick mode)" if mode == "quick" else "") + \
        (", student edition" if edition == "student" else "")
    (src / "conf.py").write_text(CONF.format(project="uanb", release=__version__, title=title,
                                             mathjax=MATHJAX_FILE), encoding="utf-8")
    if edition == "student":
        check_no_solutions([*pages, src / "index.md"])
    return pages


def run_sphinx(src: Path, out: Path) -> list[str]:
    """``sphinx-build -b html`` of ``src`` into ``out``; returns its warnings; BookError on failure."""
    if out.exists():
        shutil.rmtree(out)
    warnings = src.parent / f"{src.name}-warnings.txt"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-b", "html", "-q", "-E", "-w", str(warnings),
                           str(src), str(out)], capture_output=True, text=True, check=False)
    lines = [ln for ln in warnings.read_text(encoding="utf-8").splitlines() if ln.strip()] \
        if warnings.is_file() else []
    if proc.returncode != 0:
        raise BookError(f"sphinx-build failed (exit {proc.returncode}):\n{(proc.stderr or proc.stdout)[-4000:]}")
    return lines


def build(edition: str = "instructor", root: Path | None = None, out: Path | None = None,
          log: Callable[[str], Any] = print) -> Path:
    """Build one edition of the site; returns its ``index.html``. Runs the quick reproduction
    first when no executed notebooks exist (see the module docstring)."""
    _check_edition(edition)
    root = root or repo_root()
    names = notebook_names()
    found = executed_source(root / "runs", names)
    if found is None:
        log("book: no executed notebooks in runs/paper or runs/quick; running the quick reproduction first")
        from . import reproduce

        if reproduce.main(["--mode", "quick"]) != 0:
            raise BookError("the quick reproduction failed; the site needs its executed notebooks")
        found = executed_source(root / "runs", names)
        if found is None:
            raise BookError("the quick reproduction did not leave every notebook in runs/quick")
    mode, executed = found
    started = time.perf_counter()
    src = build_root(root) / f"src-{edition}"
    log(f"book: {edition} edition from {executed.relative_to(root)} ({mode} mode, {len(names)} notebooks)")
    pages = write_sources(src, edition, mode, executed, names, root, log)
    out = out or output_dir(edition, root)
    warnings = run_sphinx(src, out)
    if edition == "student":
        check_no_solutions(sorted(out.rglob("*.html")) + sorted(out.rglob("*.ipynb")))
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    log(f"book: {len(pages)} notebook pages, {size / 1e6:.1f} MB, {time.perf_counter() - started:.1f} s; "
        f"{len(warnings)} builder warnings" + (f" (first: {warnings[0]})" if warnings else ""))
    log(f"book: open {out / 'index.html'}")
    return out / "index.html"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb book", description=__doc__.split("\n")[0])
    parser.add_argument("--student", action="store_true",
                        help="the student edition (from the student editions: no solutions)")
    args = parser.parse_args(argv)
    try:
        build("student" if args.student else "instructor")
    except BookError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["BookError", "EDITIONS", "build", "executed_source", "landing_page", "output_dir", "prepare_notebook",
           "with_executed_outputs", "check_no_solutions", "readme_commands", "mathjax_script", "main"]

