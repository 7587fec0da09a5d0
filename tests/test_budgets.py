"""The time budgets README states are the ones `.ci/run` times each tier against."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def ci_budgets(text: str) -> dict[str, int]:
    """``part "NAME" MINUTES command…`` lines of `.ci/run`: tier → minutes."""
    return {name: int(minutes) for name, minutes in re.findall(r'^part "([^"]+)" (\d+) ', text, re.M)}


def readme_budgets(text: str) -> dict[str, int]:
    """Rows ``| `make X` | … | N min |`` of README's tests table: tier → minutes."""
    rows = re.findall(r"^\| `make ([\w-]+)` \|.*\| (\d+) min \|$", text, re.M)
    return {("make " + name if name in ("test", "reproduce") else name): int(m) for name, m in rows}


def test_readme_and_ci_state_the_same_budget_for_every_tier():
    ci = ci_budgets((ROOT / ".ci" / "run").read_text(encoding="utf-8"))
    readme = readme_budgets((ROOT / "README.md").read_text(encoding="utf-8"))
    assert {"make test", "make reproduce", "test-kernels"} <= set(ci)
    assert readme == ci


def test_ci_runs_the_test_command_readme_gives():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "```bash\nmake reproduce\nmake test\n```" in readme
    assert re.search(r'^part "make test" \d+ make test$', (ROOT / ".ci" / "run").read_text(encoding="utf-8"), re.M)


def test_the_parsers_see_a_changed_budget():
    assert ci_budgets('part "make test" 11 make test\npart "x" 3 y\n') == {"make test": 11, "x": 3}
    assert readme_budgets("| `make test` | a | 12 min |\n| `make lab` | b | — |\n") == {"make test": 12}
