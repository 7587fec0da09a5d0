"""The course site's builder (``python -m uanb book``): notebook preparation, the student
edition's outputs and its refusal of solutions, the landing page; and the release files
(version, citation, changelog). The site itself is opened in Chromium by
``tests/test_book_browser.py`` (``make test-browser``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
import yaml

import uanb
from uanb.repro import book
from uanb.repro.coursework import SENTINEL
from uanb.widgets import HEADLESS_NOTE

REPO = Path(__file__).resolve().parents[1]


def _notebook() -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell("mode = 'quick'", metadata={"tags": ["parameters"]})
    injected = nbformat.v4.new_code_cell("mode = 'paper'", metadata={"tags": ["injected-parameters"]})
    plot = nbformat.v4.new_code_cell("plot()", outputs=[nbformat.v4.new_output("display_data", {"image/png": "AAAA"})])
    note = nbformat.v4.new_output("stream", text=HEADLESS_NOTE + "\n")
    slider = nbformat.v4.new_code_cell("explore()", outputs=[note])
    bar = nbformat.v4.new_code_cell("run()", outputs=[nbformat.v4.new_output(
        "display_data", {book.WIDGET_VIEW: {"model_id": "x"}, "text/plain": "100%|###| 3/3"}),
        nbformat.v4.new_output("display_data", {book.WIDGET_VIEW: {"model_id": "y"}})])
    answer = nbformat.v4.new_code_cell(
        f"def f(x):\n    ### BEGIN SOLUTION\n    {SENTINEL}\n    return x\n    ### END SOLUTION",
        metadata={"nbgrader": {"solution": True, "grade": False, "grade_id": "ex-one"}},
        outputs=[nbformat.v4.new_output("stream", text="solved\n")])
    tests = nbformat.v4.new_code_cell("assert f(1) == 1", metadata={
        "nbgrader": {"grade": True, "grade_id": "ex-one-tests", "points": 2, "locked": True}},
        outputs=[nbformat.v4.new_output("stream", text="passed\n")])
    nb.cells = [nbformat.v4.new_markdown_cell("# 01 · A title\n\nText $x^2$."), params, injected, plot, slider,
                bar, answer, tests]
    nb.metadata["widgets"] = {"state": {}}
    return nb


def test_the_instructor_page_folds_the_answer_and_announces_the_exercise():
    page = book.prepare_notebook(_notebook(), "01_x.ipynb", "instructor", quick=False)
    answer = next(c for c in page.cells if book.is_answer_cell(c))
    assert "hide-input" in answer.metadata["tags"]
    before = page.cells[page.cells.index(answer) - 1]
    assert before.cell_type == "markdown" and "Exercise `ex-one` (2 points)" in before.source
    assert "widgets" not in page.metadata
    assert not any("Quick mode" in c.source for c in page.cells)


def test_a_headless_slider_figure_points_to_the_live_version_and_progress_bars_become_text():
    page = book.prepare_notebook(_notebook(), "01_x.ipynb", "instructor", quick=True)
    sources = [c.source for c in page.cells]
    slider = next(i for i, c in enumerate(page.cells) if c.source == "explore()")
    assert "make lab" in sources[slider + 1] and "notebooks/01_x.ipynb" in sources[slider + 1]
    bar = next(c for c in page.cells if c.source == "run()")
    assert [o["data"] for o in bar.outputs] == [{"text/plain": "100%|###| 3/3"}]
    assert "Quick mode" in sources[1] and sources[0].startswith("# 01")  # the banner under the title


def test_the_student_page_takes_outputs_only_from_cells_it_kept_unchanged():
    executed = _notebook()
    student = _notebook()
    student.cells = [c for c in student.cells if "injected-parameters" not in c.metadata.get("tags", [])]
    for cell in student.cells:
        cell.outputs = []
        if book.is_answer_cell(cell):
            cell.source = "def f(x):\n    # YOUR CODE HERE\n    raise NotImplementedError()"
    merged = book.with_executed_outputs(student, executed)
    by_source = {c.source: c for c in merged.cells}
    assert by_source["plot()"].outputs == executed.cells[3].outputs
    assert by_source["mode = 'paper'"].metadata["tags"] == ["injected-parameters"]
    assert [c.source for c in merged.cells].index("mode = 'paper'") == 2  # right after the parameters
    assert by_source["def f(x):\n    # YOUR CODE HERE\n    raise NotImplementedError()"].outputs == []
    assert by_source["assert f(1) == 1"].outputs == []  # a test cell's output would give the answer away
    page = book.prepare_notebook(merged, "01_x.ipynb", "student", quick=False)
    answer = next(c for c in page.cells if book.is_answer_cell(c))
    assert "hide-input" not in answer.metadata.get("tags", [])
    assert SENTINEL not in nbformat.writes(page)


def test_a_page_holding_a_solution_is_refused(tmp_path):
    clean, leaked = tmp_path / "a.html", tmp_path / "b.html"
    clean.write_text("<p>stub</p>")
    leaked.write_text(f"<pre>{SENTINEL}</pre>")
    book.check_no_solutions([clean])
    with pytest.raises(book.BookError, match="b.html holds a solution"):
        book.check_no_solutions([clean, leaked])


def test_an_unknown_edition_is_refused():
    with pytest.raises(book.BookError, match="unknown edition 'teacher'; editions: instructor, student"):
        book.output_dir("teacher")


def test_paper_notebooks_are_preferred_then_quick_then_none(tmp_path):
    names = ["01_a.ipynb", "02_b.ipynb"]
    assert book.executed_source(tmp_path, names) is None
    (tmp_path / "quick").mkdir()
    (tmp_path / "paper").mkdir()
    for name in names:
        (tmp_path / "quick" / name).write_text("{}")
    (tmp_path / "paper" / names[0]).write_text("{}")  # an incomplete paper run is not used
    assert book.executed_source(tmp_path, names) == ("quick", tmp_path / "quick")
    (tmp_path / "paper" / names[1]).write_text("{}")
    assert book.executed_source(tmp_path, names) == ("paper", tmp_path / "paper")


def test_the_landing_page_has_the_two_commands_table_one_the_claims_and_captioned_figures(tmp_path):
    assert book.readme_commands((REPO / "README.md").read_text()) == "make reproduce\nmake test"
    text = book.landing_page(REPO, REPO / "figures" / "paper", "paper", ["01_calibration_and_ece.ipynb"], "_figures")
    table_one = (REPO / "figures" / "paper" / "08_table_i.md").read_text().strip()
    assert table_one in text and (REPO / "figures" / "paper" / "08_claims_matrix.md").read_text().strip() in text
    assert ":::{figure} _figures/08_fig1_overview.png" in text and "**Figure 7.**" in text
    assert "notebooks/01_calibration_and_ece" in text and "Quick mode" not in text
    with pytest.raises(book.BookError, match="no '## Quick start' section"):
        book.readme_commands("# nothing here")


def test_the_offline_mathjax_is_the_single_file_svg_build():
    script = book.mathjax_script()
    assert script.name == "tex-svg.js" and script.stat().st_size > 1_000_000


# --- the release --------------------------------------------------------------------------

def test_the_version_has_one_source_and_the_command_line_prints_it():
    out = subprocess.run([sys.executable, "-m", "uanb", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"uanb {uanb.__version__}"
    assert 'dynamic = ["version"]' in (REPO / "pyproject.toml").read_text()


def test_citation_file_cites_the_kit_at_its_version_and_the_paper_it_reproduces():
    cff = yaml.safe_load((REPO / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["version"] == uanb.__version__
    assert cff["type"] == "software" and cff["license"] == "MIT"
    paper = cff["references"][0]
    assert paper["title"] == ("Uncertainty-Aware Deployment of Pre-trained Language-Conditioned "
                              "Imitation Learning Policies")
    assert [a["family-names"] for a in paper["authors"]] == ["Wu", "Lee", "Daniilidis", "Bucher", "Matni"]


def test_the_changelog_starts_with_this_version():
    lines = (REPO / "CHANGELOG.md").read_text().splitlines()
    headings = [ln for ln in lines if ln.startswith("## ")]
    if headings and headings[0] == "## Unreleased":  # what came since the version, above it
        headings = headings[1:]
    assert headings and headings[0].startswith(f"## {uanb.__version__} ")


def test_provenance_names_the_version_beside_the_commit():
    from uanb.artifacts import provenance

    record = provenance("quick", "01_x")
    assert record["uanb_version"] == uanb.__version__ and "commit" in record


def test_episode_records_keep_the_version_that_ran_them():
    from uanb.evaluate.records import compact, expand

    record = {"task": "reach_target", "seed": 1, "method": "greedy", "config_id": "c", "checkpoint_hash": "ab" * 8,
              "reward": 1.0, "success": True, "steps": 0, "step_records": [], "id_formula": 2,
              "code_commit": "0123abc", "uanb_version": uanb.__version__}
    row = compact(record)
    assert row["uanb_version"] == uanb.__version__ and expand(row)["uanb_version"] == uanb.__version__
    del record["uanb_version"]  # records made before the kit had a version stay as they were
    assert "uanb_version" not in compact(record) and "uanb_version" not in expand(compact(record))
