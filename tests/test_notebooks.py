"""Each notebook of the manifest runs in quick mode, matches its stored outputs, and delivers
what it promises.

One execution per notebook (:mod:`uanb.repro.notebook_check`): nbval executes a copy prepared with the
quick-mode parameters and compares the cells marked ``# NBVAL_CHECK_OUTPUT``; lax mode alone
would let a near-empty notebook pass, so the tests then check the figures and key numbers that
the same execution wrote (``tests/test_key_numbers.py`` checks their values).
"""

from __future__ import annotations

import json
import math

import nbformat
import pytest
from notebook_cases import NOTEBOOK_CASES

from uanb.repro.notebook_outputs import is_checked
from uanb.repro.reproduce import MANIFEST, check_promises, run_notebook

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("spec", MANIFEST, ids=[s.name for s in MANIFEST])
def test_notebook_has_parameters_cell_with_scratch_output_dir_and_checked_numbers(spec):
    nb = nbformat.read(spec.resolved_path(), as_version=4)
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, "exactly one cell must carry the papermill 'parameters' tag"
    source = tagged[0].source
    assert 'output_dir = "../runs/' in source, "the default output_dir must be the git-ignored runs/ folder"
    assert "mode = " in source
    checked = [c for c in nb.cells if is_checked(c)]
    assert checked and all(c.outputs for c in checked), (
        "cells marked NBVAL_CHECK_OUTPUT need stored outputs: run `python -m uanb refresh-outputs`")
    unchecked_outputs = [c for c in nb.cells if c.cell_type == "code" and not is_checked(c) and c.outputs]
    assert not unchecked_outputs, "only checked cells keep stored outputs"


@pytest.mark.parametrize("spec", NOTEBOOK_CASES)
def test_notebook_run_in_quick_mode_matches_stored_outputs_and_writes_its_promises(spec, checked_run):
    run = checked_run(spec)
    assert run.passed, f"nbval failed on {spec.name} (quick mode, {run.seconds:.0f} s):\n{run.report[-6000:]}"
    out = run.output_dir
    assert check_promises(spec, out) == []
    for name in spec.figures:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, f"{name} is not a real figure"
    numbers = json.loads((out / spec.key_numbers_file).read_text())
    assert all(math.isfinite(numbers["numbers"][k]) for k in spec.key_numbers)
    assert numbers["provenance"]["mode"] == "quick"
    for name in ("source", "precision"):  # how a study notebook ran its head
        if name in spec.parameters["quick"]:
            assert numbers["provenance"][name] == spec.parameters["quick"][name], (spec.name, name)
    index = json.loads((out / "provenance.json").read_text())
    assert set(spec.figures) <= set(index)


@pytest.mark.slow
@pytest.mark.parametrize("spec", MANIFEST, ids=[s.name for s in MANIFEST])
def test_notebook_run_in_paper_mode_delivers_its_promises(spec, tmp_path):
    if spec.paper_cost:
        pytest.skip(f"{spec.name}: {spec.paper_cost}")
    out = tmp_path / "out"
    run_notebook(spec, "paper", out, tmp_path / "executed.ipynb", log_progress=False)
    assert check_promises(spec, out) == []
    assert json.loads((out / spec.key_numbers_file).read_text())["provenance"]["mode"] == "paper"
