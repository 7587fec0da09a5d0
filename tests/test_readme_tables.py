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
