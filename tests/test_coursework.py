"""The graded exercises: the instructor's solutions pass, the student editions as released and
plausible wrong answers fail, no solution text reaches a student edition; nbgrader makes the
student editions and (slow tier) gives the instructor's solutions full marks."""

from __future__ import annotations

import json

import pytest
import wrong_answers

from uanb.repro import coursework as cw

NOTEBOOKS = cw.notebooks()
EXERCISES = [e for path in NOTEBOOKS for e in cw.exercises(path)]
BY_ID = {e.grade_id: e for e in EXERCISES}

#: plausible wrong answers, per exercise (tests/wrong_answers/nbNN.py, one file per notebook)
WRONG = wrong_answers.load()


def test_every_notebook_has_at_least_two_graded_exercises():
    counts = {p.stem: len(cw.exercises(p)) for p in NOTEBOOKS}
    missing = {name: n for name, n in counts.items() if n < 2}
    assert not missing, f"notebooks with fewer than two graded exercises: {missing}"


@pytest.mark.parametrize("exercise", EXERCISES, ids=lambda e: e.grade_id)
def test_the_instructor_solution_passes(exercise):
    passed, error = cw.grade(exercise.answer, exercise.tests)
    assert passed, f"{exercise.grade_id}: {error}"
    assert exercise.points > 0


@pytest.mark.parametrize("exercise", EXERCISES, ids=lambda e: e.grade_id)
def test_the_student_edition_as_released_fails_and_hides_its_solution(exercise):
    stub = cw.student_source(exercise.answer)
    assert cw.SENTINEL not in stub and "### BEGIN SOLUTION" not in stub
    assert cw.SENTINEL in exercise.answer
    assert exercise.answer.count("### BEGIN SOLUTION") == exercise.answer.count(cw.SENTINEL)
    passed, error = cw.grade(stub, exercise.tests)
    assert not passed and error.startswith("tests: NotImplementedError"), error
    assert "### BEGIN HIDDEN TESTS" in exercise.tests, "every exercise keeps some tests for grading"


@pytest.mark.parametrize("grade_id,index", [(g, i) for g, answers in WRONG.items() for i in range(len(answers))])
def test_a_plausible_wrong_answer_fails(grade_id, index):
    exercise = BY_ID[grade_id]
    passed, error = cw.grade(WRONG[grade_id][index], exercise.tests)
    assert not passed, f"{grade_id}: wrong answer {index} passes the tests"
    # the wrong answer itself is valid code: the exercise's tests are what catch it
    assert error.startswith("tests: "), f"{grade_id}: wrong answer {index} is broken itself: {error}"


def test_every_exercise_has_a_wrong_answer_checked():
    assert set(WRONG) == set(BY_ID), f"exercises without a wrong answer: {sorted(set(BY_ID) - set(WRONG))}"


def test_answer_and_test_cells_are_nbgrader_cells():
    for path in NOTEBOOKS:
        nb = json.loads(path.read_text(encoding="utf-8"))
        ids = [c["metadata"]["nbgrader"]["grade_id"] for c in nb["cells"] if "nbgrader" in c.get("metadata", {})]
        assert len(ids) == len(set(ids)), f"{path.name}: repeated grade ids"
        for c in nb["cells"]:
            m = c.get("metadata", {}).get("nbgrader")
            if m:
                assert m["schema_version"] == cw.NBGRADER_SCHEMA and c["cell_type"] == "code"
                assert m["grade_id"].startswith(path.stem.split("_")[0] + "-"), m["grade_id"]
                if m["grade"]:
                    assert m["locked"] and m["points"] > 0


def test_nbgrader_writes_student_editions_without_solutions(tmp_path):
    paths = cw.make_student_editions(tmp_path, NOTEBOOKS)
    assert [p.name for p in paths] == [p.name for p in NOTEBOOKS]
    for path in paths:
        text = path.read_text(encoding="utf-8")
        assert cw.SENTINEL not in text, f"{path.name} holds solution text"
        assert "BEGIN HIDDEN TESTS" not in text, f"{path.name} holds hidden tests"
        nb = json.loads(text)
        assert all(not c.get("outputs") for c in nb["cells"] if c["cell_type"] == "code")
        student = {e.grade_id: e for e in cw.exercises(path)}
        for exercise in cw.exercises(cw.repo_root() / "notebooks" / path.name):
            released = student[exercise.grade_id]
            assert "raise NotImplementedError()" in released.answer
            assert not cw.grade(released.answer, exercise.tests)[0]
            assert released.tests == cw.without_hidden_tests(exercise.tests).rstrip("\n") or \
                released.tests.strip() == cw.without_hidden_tests(exercise.tests).strip()


@pytest.mark.slow
def test_nbgrader_autograde_gives_the_instructor_solutions_full_marks():
    scores = cw.autograde(NOTEBOOKS)
    assert set(scores) == {p.stem for p in NOTEBOOKS}
    for name, (score, total) in scores.items():
        expected = sum(e.points for e in cw.exercises(cw.repo_root() / "notebooks" / f"{name}.ipynb"))
        assert total == expected and score == total, (name, score, total)


def test_the_readme_lists_every_notebook_s_exercises_with_their_points() -> None:
    import re

    readme = (cw.repo_root() / "README.md").read_text(encoding="utf-8")
    header = "| notebook | exercises (points) | what they teach | time |"
    assert header in readme, "README's instructors' table is missing"
    rows = {}
    for line in readme.split(header, 1)[1].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = [float(p) for p in re.findall(r"\((\d+(?:\.\d+)?)\)", cells[1])]
    for path in NOTEBOOKS:
        label = path.stem.split("_", 1)[0]
        points = [e.points for e in cw.exercises(path)]
        assert label in rows, f"README's instructors' table has no row for notebook {path.name}"
        assert rows[label] == points, (f"README's row for {path.name} lists points {rows[label]}, "
                                       f"the notebook's exercises have {points}")
    labels = {path.stem.split("_", 1)[0] for path in NOTEBOOKS}
    assert set(rows) == labels, f"README's instructors' table has rows for notebooks without exercises: " \
                                f"{set(rows) - labels}"
