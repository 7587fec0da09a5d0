"""README numbers generated from the committed tables.

A README block between ``<!-- table: figures/paper/NAME.md -->`` and ``<!-- /table -->`` holds
that committed markdown table verbatim. The tables come from the committed per-episode records
(``make reproduce MODE=paper``); :func:`refresh` copies them into the README, :func:`stale`
lists the blocks that differ, so a README number can never drift from the records behind it.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

BLOCK = re.compile(r"(<!-- table: (?P<path>[^ ]+) -->\n)(?P<body>.*?)(<!-- /table -->)", re.DOTALL)


@dataclass(frozen=True)
class Block:
    """One generated block: the table file it copies (relative to the repository root)."""

    path: str
    body: str


def blocks(readme: str) -> list[Block]:
    """The generated blocks of ``readme``, in order."""
    return [Block(m["path"], m["body"]) for m in BLOCK.finditer(readme)]


def _table(root: Path, path: str) -> str:
    source = root / path
    if not source.is_file():
        raise FileNotFoundError(f"README names the table {path!r}, which does not exist under {root}")
    text = source.read_text(encoding="utf-8")
    return text if text.endswith("\n") else text + "\n"


def rendered(readme: str, root: Path) -> str:
    """``readme`` with every block's body replaced by its table file."""
    return BLOCK.sub(lambda m: m.group(1) + _table(root, m["path"]) + m.group(4), readme)


def stale(root: Path, readme_name: str = "README.md") -> list[str]:
    """The table paths whose README block differs from the committed file."""
    text = (root / readme_name).read_text(encoding="utf-8")
    return [b.path for b in blocks(text) if b.body != _table(root, b.path)]


def refresh(root: Path, readme_name: str = "README.md") -> list[str]:
    """Rewrite the README's blocks from their tables; the paths that changed."""
    changed = stale(root, readme_name)
    if changed:
        path = root / readme_name
        path.write_text(rendered(path.read_text(encoding="utf-8"), root), encoding="utf-8")
    return changed


def main(argv: list[str] | None = None) -> int:
    """``python -m uanb.repro.readme_tables [--check]``: refresh (or only check) README's tables."""
    argv = sys.argv[1:] if argv is None else argv
    root = Path(__file__).resolve().parents[2]
    if "--check" in argv:
        out = stale(root)
        for path in out:
            print(f"README: the block of {path} differs from the committed table "
                  "(run `python -m uanb.repro.readme_tables`)", file=sys.stderr)
        return int(bool(out))
    for path in refresh(root):
        print(f"README: refreshed the block of {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
