"""README's result tables are copies of the committed tables, which come from the records."""

from __future__ import annotations

from pathlib import Path

import pytest

from uanb.repro import readme_tables

ROOT = Path(__file__).resolve().parents[1]


def test_readme_tables_match_the_committed_tables() -> None:
    names = [b.path for b in readme_tables.blocks((ROOT / "README.md").read_text(encoding="utf-8"))]
    assert "figures/paper/04_table_ii_top.md" in names
    assert readme_tables.stale(ROOT) == [], "run `python -m uanb.repro.readme_tables`"


def test_a_drifted_block_is_found_and_refreshed(tmp_path: Path) -> None:
    (tmp_path / "t.md").write_text("| a |\n| --- |\n| 0.5 |\n", encoding="utf-8")
    (tmp_path / "README.md").write_text("x\n<!-- table: t.md -->\n| a |\n| --- |\n| 0.4 |\n<!-- /table -->\ny\n",
                                        encoding="utf-8")
    assert readme_tables.stale(tmp_path) == ["t.md"]
    assert readme_tables.refresh(tmp_path) == ["t.md"]
    assert readme_tables.stale(tmp_path) == []
    assert "| 0.5 |" in (tmp_path / "README.md").read_text(encoding="utf-8")


def test_a_block_naming_a_missing_table_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "README.md").write_text("<!-- table: gone.md -->\n<!-- /table -->\n", encoding="utf-8")
    with pytest.raises(FileNotFoundError, match="gone.md"):
        readme_tables.stale(tmp_path)



def _t_range(fits: list[dict], head: str, tasks: set[str] | None = None) -> str:
    values = [f["temperatures"][head] for f in fits if tasks is None or f["task"] in tasks]
    return f"{min(values):.2f}–{max(values):.2f}"


def test_readme_s_cliport_temperature_ranges_are_those_of_the_committed_fits() -> None:
    """The T ranges README quotes for the CLIPort-style head are those of the committed fits on the
    study's calibration demonstrations (``04_calibration.json``)."""
    import json
    import re

    from uanb import modes
    from uanb.studies.cliport import study as st

    n = modes.CLIPORT_STUDY["paper"]["n_calibration"]
    body = json.loads((ROOT / "figures" / "paper" / "04_calibration.json").read_text(encoding="utf-8"))
    fits = [{"task": key.split("|")[1], **fit} for key, fit in body.items()
            if key.split("|")[2:] == [str(n), "calibration"]]
    assert len(fits) == 6
    readme = re.sub(r"\s+", " ", (ROOT / "README.md").read_text(encoding="utf-8"))
    quoted = (f"fitted T {_t_range(fits, 'pick', set(st.MAIN_TASKS))} for the pick head over the four main tasks, "
              f"{_t_range(fits, 'pick')} over all six, and {_t_range(fits, 'place')} for the place head")
    assert quoted in readme
