"""Compact episode records: what a committed table is computed from, small enough to commit.

A full engine record (:func:`uanb.evaluate.policy.run_episode`) holds each step's world action
and every head's choice; a study of 36 000 episodes is hundreds of MB of it. The compact record
keeps what the kit's tables and figures read, and nothing that can be recomputed:

* the episode: task, seed, method, config id, checkpoint (first 16 hex digits), reward and
  success (exact), steps, truncated;
* per step: outcome, reward (exact), the pick's offset from the nearest goal object's centre
  (millimetres, 0.01 mm), any other diagnostics of the policy (``diag``; floats to 6
  significant digits: e.g. the PerAct-style head's errors against the expert's keyframe), and
  per head its chosen and greedy cell, confidence, entropy and neighbourhood mass (6
  significant digits);
* ``distractors``: whether the task has distractor objects;
* what made it (version 2): the code commit, the id formula and, for episodes run since the kit
  had a version, ``uanb_version``.

:func:`expand` turns a compact record back into the shape :func:`~uanb.evaluate.summarize` and
the analyses read (``step_records`` with ``outcome``, ``reward``, ``diagnostics`` and
``heads``), so a table computed from the committed file equals the one computed from the run.
Files are gzip-compressed JSON Lines written byte-for-byte reproducibly (sorted, no timestamp).
"""

from __future__ import annotations

import gzip
import io
import json
import os
import zlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..artifacts import write_atomic

#: the compact record version written for episodes of today's configuration-id formula (2: the
#: task family's own simulator version in the id, and the episode's ``code_commit``); version 1
#: records (the engine's old formula, no code commit) are read and rewritten as they are
COMPACT_VERSION = 2
READ_VERSIONS = (1, 2)
_DIGITS = 6


def _check_outcome(row: Mapping[str, Any]) -> None:
    """Refuse a record whose reward is not a finite number in [0, 1] or whose success is not a
    JSON boolean (a string "1" or a reward of 1e9 is not an outcome)."""
    reward, success = row.get("reward"), row.get("success")
    # rewards are float sums of partial rewards: 1/6 six times may sum to 1 ± 2e-16
    if isinstance(reward, bool) or not isinstance(reward, (int, float)) or not (-1e-9 <= float(reward) <= 1 + 1e-9):
        raise ValueError(f"reward must be a number in [0, 1], got {reward!r}")
    if not isinstance(success, bool):
        raise ValueError(f"success must be true or false, got {success!r}")


def _round(value: float | None, digits: int = _DIGITS) -> float | None:
    return None if value is None else float(f"{float(value):.{digits}g}")


def compact(record: Mapping[str, Any], distractors: bool | None = None) -> dict[str, Any]:
    """The compact form of one engine record (see the module docstring)."""
    steps = []
    for s in record["step_records"]:
        diagnostics = s.get("diagnostics") or {}
        offset = diagnostics.get("pick_offset_m")
        extra = {k: (_round(v) if isinstance(v, float) else v) for k, v in sorted(diagnostics.items())
                 if k not in ("pick_offset_m", "target")}
        steps.append({
            "outcome": s.get("outcome"),
            "reward": float(s.get("reward", 0.0)),
            "offset_mm": None if offset is None else round(1000.0 * float(offset), 2),
            "heads": [{"head": h["head"], "index": list(h["index"]), "greedy": list(h["greedy_index"]),
                       "confidence": _round(h["confidence"]), "entropy": _round(h["entropy"]),
                       "mass": _round(h.get("neighbourhood_mass"))} for h in s.get("heads", [])],
            **({"diag": extra} if extra else {}),
            **({"ask": {k: (_round(v) if isinstance(v, float) else v) for k, v in sorted(s["ask"].items())}}
               if s.get("ask") else {}),  # asking for help (uanb.evaluate.asking); absent otherwise
        })
    task = record["task"]
    # an episode keyed by the engine's old id formula stays a version-1 record, byte for byte
    formula = int(record.get("id_formula", 1))
    version = COMPACT_VERSION if formula >= 2 else 1
    kept = {"code_commit": record.get("code_commit"), "id_formula": formula,
            **({"uanb_version": record["uanb_version"]} if record.get("uanb_version") else {}),
            **({"unregistered": True} if record.get("unregistered") else {})} if version >= 2 else {}
    return {"v": version, **kept,
            "task": task, "seed": int(record["seed"]), "method": record["method"],
            "config_id": record.get("config_id"), "checkpoint": str(record.get("checkpoint_hash", ""))[:16],
            "reward": float(record["reward"]), "success": bool(record["success"]),
            "steps": int(record.get("steps", len(steps))), "truncated": bool(record.get("truncated", False)),
            "distractors": bool(task.endswith("-diff-sizes") if distractors is None else distractors),
            "step_records": steps}


def expand(row: Mapping[str, Any]) -> dict[str, Any]:
    """A compact record in the shape of an engine record (the fields the summaries read)."""
    if row.get("v") not in READ_VERSIONS:
        raise ValueError(f"compact record of version {row.get('v')!r}; this kit reads versions {READ_VERSIONS}")
    _check_outcome(row)
    steps = []
    for s in row["step_records"]:
        offset = s.get("offset_mm")
        steps.append({"outcome": s["outcome"], "reward": s["reward"],
                      "diagnostics": {"pick_offset_m": None if offset is None else offset / 1000.0,
                                      **s.get("diag", {})},
                      "heads": [{"head": h["head"], "index": h["index"], "greedy_index": h["greedy"],
                                 "confidence": h["confidence"], "entropy": h["entropy"],
                                 "neighbourhood_mass": h["mass"]} for h in s["heads"]],
                      **({"ask": s["ask"]} if "ask" in s else {})})
    return {"task": row["task"], "seed": row["seed"], "method": row["method"], "config_id": row["config_id"],
            "checkpoint_hash": row["checkpoint"], "reward": row["reward"], "success": row["success"],
            "steps": row["steps"], "truncated": row["truncated"], "distractors": row["distractors"],
            "step_records": steps, "record_version": row["v"], "id_formula": int(row.get("id_formula", 1)),
            "code_commit": row.get("code_commit"),
            **({"uanb_version": row["uanb_version"]} if row.get("uanb_version") else {}),
            **({"unregistered": True} if row.get("unregistered") else {})}


def write_compact(path: str | os.PathLike[str], records: Iterable[Mapping[str, Any]]) -> Path:
    """Write the compact form of ``records`` as gzip JSON Lines (sorted by task, seed, method;
    no file name or time in the gzip header, so the same records give the same bytes)."""
    rows = sorted((compact(r) for r in records), key=lambda r: (r["task"], r["seed"], r["method"]))
    text = "".join(json.dumps(r, sort_keys=True, separators=(",", ":")) + "\n" for r in rows)
    buffer = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buffer, mtime=0, compresslevel=9) as fh:
        fh.write(text.encode("utf-8"))
    return write_atomic(Path(path), buffer.getvalue())


def read_compact(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The records of a compact file, expanded (:func:`expand`); ValueError naming the file when
    it is truncated or corrupt (not gzip, cut short, bad bytes, a line that is not a record)."""
    try:
        with gzip.open(path, "rt", encoding="utf-8") as fh:
            text = fh.read()
    except (EOFError, gzip.BadGzipFile, zlib.error, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is truncated or corrupt ({type(exc).__name__}: {exc}); "
                         f"{_RECOVER.format(path=path)}") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is truncated or corrupt: line {number} is not JSON ({exc}); "
                             f"{_RECOVER.format(path=path)}") from None
        if not isinstance(row, dict):
            raise ValueError(f"{path} is corrupt: line {number} is not a compact record (a JSON object); "
                             f"{_RECOVER.format(path=path)}")
        try:
            rows.append(expand(row))
        except (KeyError, TypeError, ValueError) as exc:
            detail = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
            raise ValueError(f"{path}: line {number} is not a compact record this kit reads ({detail}); "
                             f"{_RECOVER.format(path=path)}") from None
    return rows


#: how to get a good records file back, after a truncated or corrupt one
_RECOVER = ("restore a committed records file with `git checkout -- {path}`; a run's own records are "
            "rewritten by running the step that wrote them again")

