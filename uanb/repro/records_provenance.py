"""``python -m uanb.repro.records_provenance NAME.jsonl.gz [--preregistration FILE]``: enter a committed
records file in ``figures/paper/records_provenance.json`` from git history and the records themselves.

An entry names the code commits its episodes were made under (version-2 records keep one per
episode), the commits that added and last changed the file (its chunks), how many commits
changed it, and for a test file the commit that added its pre-registration. Run after the
records file is committed; an entry already there is left as it is.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections.abc import Sequence
from pathlib import Path

from .._cli import exit_code
from ..artifacts import repo_root, write_atomic


def _commits(path: Path) -> list[str]:
    """The commits that changed ``path``, oldest first."""
    out = subprocess.run(["git", "log", "--format=%H", "--follow", "--", str(path)], cwd=repo_root(),
                         capture_output=True, text=True, check=True).stdout.split()
    return out[::-1]


def entry_for(name: str, preregistration: str | None = None) -> dict:
    from ..evaluate.records import read_compact

    paper = repo_root() / "figures" / "paper"
    path = paper / name
    commits = _commits(path)
    if not commits:
        raise ValueError(f"{name} is not committed: commit it first")
    records = read_compact(path)
    versions = {r["record_version"] for r in records}
    entry = {"chunks": len(commits), "first_chunk_commit": commits[0], "last_chunk_commit": commits[-1],
             "code_commit": None if versions == {1} else sorted({r["code_commit"] for r in records})}
    if "_test." in name:
        if preregistration is None:
            raise ValueError(f"{name} is a test file: name its pre-registration (--preregistration)")
        prereg = _commits(paper / preregistration)
        if not prereg:
            raise ValueError(f"{preregistration} is not committed")
        entry["preregistration_commit"] = prereg[0]
    return entry


def add(names: Sequence[str], preregistration: str | None = None) -> Path:
    path = repo_root() / "figures" / "paper" / "records_provenance.json"
    body = json.loads(path.read_text())
    for name in names:
        if name not in body["files"]:
            body["files"][name] = entry_for(name, preregistration)
    body["files"] = dict(sorted(body["files"].items()))
    return write_atomic(path, json.dumps(body, indent=1, sort_keys=True) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.repro.records_provenance", description=__doc__.split("\n")[0])
    parser.add_argument("names", nargs="+", metavar="NAME.jsonl.gz")
    parser.add_argument("--preregistration", help="the pre-registration file of a test records file")
    args = parser.parse_args(argv)
    return exit_code(lambda: print(add(args.names, args.preregistration)))


if __name__ == "__main__":
    raise SystemExit(main())
