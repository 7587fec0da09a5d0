"""Compare two output folders of the reproduction (key numbers and tables), to show that a change
left the results alone, or exactly which numbers it moved.

``python -m uanb compare-outputs BEFORE AFTER [--rel-tol X]`` reads every key-numbers file
(``<notebook>.json`` with a ``numbers`` object) and every table (``.csv``) present in either
folder and prints each difference: a missing file, a missing or extra key, row or column, and
each number that differs by more than the tolerance. Figures (``.png``) and provenance are not
compared: they carry commits and timestamps. Exit code 0 when nothing differs, 1 otherwise, 2
for a user error (a wrong argument, a missing folder, an unreadable table: one line on stderr).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

SKIPPED = {"provenance.json"}


def _number(text: Any) -> float | None:
    if isinstance(text, bool):
        return None
    if isinstance(text, (int, float)):
        return float(text)
    try:
        return float(str(text))
    except ValueError:
        return None


def _same(a: Any, b: Any, rel_tol: float) -> bool:
    x, y = _number(a), _number(b)
    if x is None or y is None:
        return a == b
    if math.isnan(x) and math.isnan(y):
        return True
    return math.isclose(x, y, rel_tol=rel_tol, abs_tol=rel_tol)


def key_number_files(folder: Path) -> dict[str, Path]:
    """Name → path of every JSON file in ``folder`` that holds a ``numbers`` object."""
    out = {}
    for path in sorted(folder.glob("*.json")):
        if path.name in SKIPPED:
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and isinstance(data.get("numbers"), dict):
            out[path.name] = path
    return out


def diff_key_numbers(before: Path, after: Path, rel_tol: float = 0.0) -> list[str]:
    """Differences between two key-numbers files, one line each."""
    a = json.loads(before.read_text(encoding="utf-8"))["numbers"]
    b = json.loads(after.read_text(encoding="utf-8"))["numbers"]
    lines = [f"{after.name}: key {k!r} only before" for k in sorted(set(a) - set(b))]
    lines += [f"{after.name}: key {k!r} only after" for k in sorted(set(b) - set(a))]
    lines += [f"{after.name}: {k} {a[k]!r} -> {b[k]!r}" for k in sorted(set(a) & set(b))
              if not _same(a[k], b[k], rel_tol)]
    return lines


def _read_csv(path: Path) -> list[list[str]]:
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            return list(csv.reader(handle))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path} is not a readable CSV table (UTF-8 text): {exc}") from None
    except OSError as exc:
        raise ValueError(f"{path} cannot be read as a CSV table: {exc.strerror or exc}") from None


def diff_tables(before: Path, after: Path, rel_tol: float = 0.0) -> list[str]:
    """Differences between two CSV tables: header, row count, then cell by cell."""
    a, b = _read_csv(before), _read_csv(after)
    name = after.name
    if not a or not b:
        return [] if a == b else [f"{name}: one of the tables is empty"]
    if a[0] != b[0]:
        return [f"{name}: columns {a[0]} -> {b[0]}"]
    lines = []
    if len(a) != len(b):
        lines.append(f"{name}: {len(a) - 1} rows -> {len(b) - 1} rows")
    header = a[0]
    for i, (ra, rb) in enumerate(zip(a[1:], b[1:]), start=1):
        for col, x, y in zip(header, ra, rb):
            if not _same(x, y, rel_tol):
                lines.append(f"{name}: row {i} ({ra[0]}), {col}: {x} -> {y}")
    return lines


def compare_folders(before: str | Path, after: str | Path, rel_tol: float = 0.0) -> list[str]:
    """Every difference between the key numbers and tables of two output folders."""
    before, after = Path(before), Path(after)
    for folder in (before, after):
        if not folder.is_dir():
            what = "is a file" if folder.exists() else "does not exist"
            raise NotADirectoryError(f"{folder} {what}; give two output folders (of key-numbers .json files "
                                     f"and .csv tables, e.g. figures/quick)")
    lines: list[str] = []
    numbers_a, numbers_b = key_number_files(before), key_number_files(after)
    tables_a = {p.name: p for p in before.glob("*.csv")}
    tables_b = {p.name: p for p in after.glob("*.csv")}
    for kind, fa, fb, differ in (("key numbers", numbers_a, numbers_b, diff_key_numbers),
                                 ("table", tables_a, tables_b, diff_tables)):
        lines += [f"{n}: {kind} only in {before}" for n in sorted(set(fa) - set(fb))]
        lines += [f"{n}: {kind} only in {after}" for n in sorted(set(fb) - set(fa))]
        for n in sorted(set(fa) & set(fb)):
            lines += differ(fa[n], fb[n], rel_tol)
    return lines


PROG = "python -m uanb compare-outputs"


class _UsageError(Exception):
    """A command-line mistake, reported in one line (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, not argparse's usage block and exit
        raise _UsageError(f"{message} (usage: {PROG} BEFORE AFTER [--rel-tol X])")


def main(argv: Sequence[str] | None = None) -> int:
    """Print the differences between two output folders; 1 if there are any, 2 (one line on
    stderr) for a user error: a wrong argument, a missing folder, a table that cannot be read."""
    parser = _Parser(prog=PROG, description=__doc__.split("\n")[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--rel-tol", type=float, default=0.0,
                        help="relative (and absolute) tolerance for numbers (default 0: exact)")
    try:
        args = parser.parse_args(argv)
        if not args.rel_tol >= 0.0:
            raise _UsageError(f"--rel-tol must be a number >= 0 (0: exact), got {args.rel_tol!r}")
        lines = compare_folders(args.before, args.after, args.rel_tol)
    except (_UsageError, OSError, ValueError) as exc:
        print(f"{PROG}: error: {exc}".replace("\n", " "), file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    print(f"compare-outputs: {len(lines)} difference(s) between {args.before} and {args.after}")
    return 1 if lines else 0
