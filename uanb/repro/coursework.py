"""Coursework: the graded exercises of the notebooks, student editions and autograding (nbgrader).

The instructor notebooks in ``notebooks/`` carry nbgrader's cell metadata (schema 3). A graded
exercise is two code cells:

* the **answer cell** (``solution: true``, ``grade: false``, ``grade_id: "<id>"``): a function the
  student writes, its body between ``### BEGIN SOLUTION`` and ``### END SOLUTION``; every
  solution region holds the sentinel comment :data:`SENTINEL`, so a test can prove that no
  solution text reached a student edition;
* the **test cell** (``grade: true``, ``locked: true``, ``points``, ``grade_id: "<id>-tests"``):
  visible asserts, then hidden ones between ``### BEGIN HIDDEN TESTS`` and ``### END HIDDEN TESTS``.

Both cells are self-contained (their own imports, no notebook variables), so an exercise can be
graded on its own (:func:`grade`) as well as inside its notebook.

``python -m uanb student`` (:func:`make_student_editions`) runs ``nbgrader generate_assignment``
in a temporary course directory and copies the student editions (solutions replaced by stubs,
hidden tests removed, outputs cleared) to a git-ignored folder; :func:`autograde` runs
``nbgrader autograde`` on a set of notebooks and returns each one's score.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..artifacts import repo_root

SENTINEL = "# uanb-solution"
"""Written inside every solution region; never in a student edition."""
ASSIGNMENT = "uanb"
COURSE = "uanb"
NBGRADER_SCHEMA = 3


@dataclass(frozen=True)
class Exercise:
    """One graded exercise of a notebook: its answer cell, its test cell and its points."""

    notebook: str
    grade_id: str
    answer: str  # the answer cell's source (instructor: with the solution)
    tests: str  # the test cell's source (with the hidden tests)
    points: float


def _meta(cell: dict) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {})


def exercises(path: str | os.PathLike[str]) -> list[Exercise]:
    """The graded exercises of the notebook at ``path``, in order; ValueError when an answer
    cell has no test cell (``<id>-tests``) or a test cell no answer cell."""
    nb = json.loads(Path(path).read_text(encoding="utf-8"))
    answers, tests, points = {}, {}, {}
    for cell in nb["cells"]:
        m = _meta(cell)
        if not m or cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        if m.get("solution") and not m.get("grade"):
            answers[m["grade_id"]] = source
        elif m.get("grade") and not m.get("solution"):
            tests[m["grade_id"]] = source
            points[m["grade_id"]] = float(m.get("points", 0))
    name = Path(path).stem
    out = []
    for grade_id, answer in answers.items():
        key = f"{grade_id}-tests"
        if key not in tests:
            raise ValueError(f"{name}: answer cell {grade_id!r} has no test cell {key!r}")
        out.append(Exercise(name, grade_id, answer, tests.pop(key), points.pop(key)))
    if tests:
        raise ValueError(f"{name}: test cells without an answer cell: {sorted(tests)}")
    return out


def _strip(source: str, begin: str, end: str, replacement: Sequence[str] = ()) -> str:
    """``source`` with every region between the marker lines ``begin`` and ``end`` replaced by
    ``replacement`` (lines, indented like the ``begin`` marker)."""
    out, inside = [], False
    for line in source.splitlines():
        stripped = line.strip()
        if stripped == begin:
            inside = True
            indent = line[: len(line) - len(line.lstrip())]
            out += [f"{indent}{r}" for r in replacement]
        elif stripped == end:
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise ValueError(f"a region is not closed with {end}")
    return "\n".join(out)


def student_source(source: str) -> str:
    """``source`` as nbgrader's student edition writes it: each solution region replaced by
    ``# YOUR CODE HERE`` / ``raise NotImplementedError()`` at its indentation."""
    return _strip(source, "### BEGIN SOLUTION", "### END SOLUTION",
                  ("# YOUR CODE HERE", "raise NotImplementedError()"))


def without_hidden_tests(source: str) -> str:
    """``source`` with the hidden tests removed (what the student sees)."""
    return _strip(source, "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS")


def grade(answer: str, tests: str) -> tuple[bool, str]:
    """Run ``answer`` then ``tests`` in one fresh namespace: (passed, the error if any); an
    error while defining the answer is reported as ``answer: ...``, one in the tests as ``tests: ...``."""
    namespace: dict = {"__name__": "__exercise__"}
    for stage, source in (("answer", answer), ("tests", tests)):
        try:
            exec(compile(source, f"<{stage}>", "exec"), namespace)
        except Exception as exc:  # a failing answer is a result here, not an error
            return False, f"{stage}: {type(exc).__name__}: {exc}"
    return True, ""


def notebooks(root: Path | None = None) -> list[Path]:
    """The instructor notebooks, in order."""
    return sorted((root or repo_root()).joinpath("notebooks").glob("*.ipynb"))


def _nbgrader(args: Sequence[str], course: Path) -> subprocess.CompletedProcess:
    """Run nbgrader in ``course`` with this environment's executables first on PATH
    (nbgrader calls ``alembic`` to create its gradebook)."""
    exe = Path(sys.executable).parent
    nbgrader = exe / "nbgrader"
    if not nbgrader.is_file():
        raise RuntimeError(f"nbgrader is not installed beside {sys.executable}; run `make bootstrap`")
    env = dict(os.environ, PATH=f"{exe}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run([str(nbgrader), *args], cwd=course, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0 or "ERROR" in proc.stderr:
        raise RuntimeError(f"nbgrader {' '.join(args)} failed:\n{proc.stderr[-4000:]}")
    return proc


def _course(root: Path, sources: Iterable[Path]) -> Path:
    (root / "source" / ASSIGNMENT).mkdir(parents=True)
    for path in sources:
        shutil.copy2(path, root / "source" / ASSIGNMENT / path.name)
    (root / "nbgrader_config.py").write_text(
        "c = get_config()\n"
        f"c.CourseDirectory.course_id = {COURSE!r}\n"
        f"c.CourseDirectory.root = {str(root)!r}\n"
        "c.ExecutePreprocessor.timeout = 1800\n", encoding="utf-8")
    return root


def check_destination(dest: Path, names: Sequence[str], force: bool = False) -> None:
    """Refuse a destination inside the instructor notebooks' folder, and, without ``force``, one
    that already holds a file of ``names`` (ValueError naming the folder and what is accepted)."""
    instructor = (repo_root() / "notebooks").resolve()
    where = dest.resolve()
    if where == instructor or instructor in where.parents:
        raise ValueError(f"--dest {dest}: inside the instructor notebooks ({instructor}); the student editions "
                         f"would overwrite them. Give a folder outside it (default: {repo_root() / 'student'})")
    existing = [n for n in names if (dest / n).exists()]
    if existing and not force:
        raise ValueError(f"--dest {dest} already holds {len(existing)} of the student editions "
                         f"({', '.join(existing[:3])}{'…' if len(existing) > 3 else ''}); "
                         f"pass --force to overwrite them, or give an empty folder")


def make_student_editions(dest: str | os.PathLike[str] | None = None,
                          sources: Sequence[Path] | None = None, force: bool = False) -> list[Path]:
    """Write the student editions of ``sources`` (default: every notebook) to ``dest``
    (default ``<repo>/student``) with ``nbgrader generate_assignment``; returns their paths.
    ``dest`` may not lie inside ``notebooks/``; existing files are overwritten only with ``force``."""
    dest = Path(dest or repo_root() / "student")
    sources = list(sources or notebooks())
    check_destination(dest, [p.name for p in sources], force)
    with tempfile.TemporaryDirectory(prefix="uanb-course-") as tmp:
        course = _course(Path(tmp), sources)
        _nbgrader(["generate_assignment", ASSIGNMENT, "--force"], course)
        release = course / "release" / ASSIGNMENT
        dest.mkdir(parents=True, exist_ok=True)
        out = []
        for path in sources:
            target = dest / path.name
            shutil.copy2(release / path.name, target)
            out.append(target)
    return out


def autograde(sources: Sequence[Path], student: str = "instructor",
              links: Sequence[str] = ("figures", "runs")) -> dict[str, tuple[float, float]]:
    """``nbgrader autograde`` of ``sources`` handed in as one student's submission: {notebook:
    (score, max score)}. The notebooks run where their relative paths (``../figures``, ``../runs``)
    reach the repository's folders (``links`` are symlinked beside the submission)."""
    from nbgrader.api import Gradebook

    sources = [Path(p) for p in sources]
    with tempfile.TemporaryDirectory(prefix="uanb-course-") as tmp:
        course = _course(Path(tmp), [repo_root() / "notebooks" / p.name for p in sources])
        _nbgrader(["generate_assignment", ASSIGNMENT, "--force"], course)
        for stage in ("submitted", "autograded"):
            base = course / stage / student
            (base / ASSIGNMENT).mkdir(parents=True, exist_ok=True)
            for link in links:
                (base / link).symlink_to(repo_root() / link, target_is_directory=True)
        for path in sources:
            shutil.copy2(path, course / "submitted" / student / ASSIGNMENT / path.name)
        _nbgrader(["autograde", ASSIGNMENT, "--student", student, "--force"], course)
        out = {}
        with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
            for path in sources:
                nb = gb.find_submission_notebook(path.stem, ASSIGNMENT, student)
                out[path.stem] = (float(nb.score), float(nb.max_score))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb student",
                                     description="write the student editions of the notebooks (nbgrader)")
    parser.add_argument("--dest", default=None, help="default: <repo>/student (git-ignored); never inside notebooks/")
    parser.add_argument("--force", action="store_true", help="overwrite student editions already in --dest")
    args = parser.parse_args(argv)
    try:
        paths = make_student_editions(args.dest, force=args.force)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    total = 0.0
    for path in paths:
        points = sum(e.points for e in exercises(repo_root() / "notebooks" / path.name))
        total += points
        print(f"  {path}  ({points:g} points)")
    print(f"{len(paths)} student editions, {total:g} points in all")
    return 0
