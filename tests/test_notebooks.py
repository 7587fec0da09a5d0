"""Each notebook of the manifest runs in quick mode and delivers what it promises.

nbval (``pytest --nbval-lax notebooks/``) checks the marked cells' printed numbers; lax mode
alone would let a near-empty notebook pass, so these tests also run every notebook through
the reproduction driver into a temporary folder and check its figures and key numbers.
"""

from __future__ import annotations

import json
import math

import nbformat
import pytest

from uanb.notebook_outputs import is_checked
from uanb.reproduce import MANIFEST, check_promises, run_notebook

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


@pytest.mark.parametrize("spec", MANIFEST, ids=[s.name for s in MANIFEST])
def test_notebook_run_in_quick_mode_writes_promised_figures_and_key_numbers(spec, tmp_path):
    out = tmp_path / "out"
    run = run_notebook(spec, "quick", out, tmp_path / "executed.ipynb", log_progress=False)
    assert check_promises(spec, out) == []
    for name in spec.figures:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, f"{name} is not a real figure"
    numbers = json.loads((out / spec.key_numbers_file).read_text())
    assert all(math.isfinite(numbers["numbers"][k]) for k in spec.key_numbers)
    assert numbers["provenance"]["mode"] == "quick"
    index = json.loads((out / "provenance.json").read_text())
    assert set(spec.figures) <= set(index)
    executed = nbformat.read(run.executed_path, as_version=4)
    errors = [o for c in executed.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors


@pytest.mark.slow
@pytest.mark.parametrize("spec", MANIFEST, ids=[s.name for s in MANIFEST])
def test_notebook_run_in_paper_mode_delivers_its_promises(spec, tmp_path):
    if spec.paper_cost:
        pytest.skip(f"{spec.name}: {spec.paper_cost}")
    out = tmp_path / "out"
    run_notebook(spec, "paper", out, tmp_path / "executed.ipynb", log_progress=False)
    assert check_promises(spec, out) == []
    assert json.loads((out / spec.key_numbers_file).read_text())["provenance"]["mode"] == "paper"
