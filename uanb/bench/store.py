"""Benchmark: the episode store, JSON lines (``EpisodeStore``) against SQLite in WAL mode.

Records have the shape and size of the engine's (five steps of two heads each, about 3 KB of
JSON). Measured in one run, for each store, in a temporary directory: (1) single-record
appends, each durable before the next (``fsync`` per append; SQLite: one transaction per
record with ``synchronous=FULL``), plain (JSON lines: the lock taken per append) and held
(inside ``exclusive()``, as ``evaluate`` appends); (2) building a ``--records`` store in
batches of ``--batch``; (3) single appends again onto that full store; (4) resuming it as
``evaluate`` does: a fresh store object's ``keys()`` (JSON lines: then taking the store's
lock, with its check and repair scan), then (5) reading every record back (``records()``). SQLite is a
prototype here (a table of key and JSON text), not a store the kit uses.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sqlite3
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluate.store import EpisodeStore, episode_key


def episode_records(n: int, steps: int, seed: int = 0, start: int = 0) -> list[dict[str, Any]]:
    """``n`` records shaped like the engine's (seeds ``start`` ...), values drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    method = {"closed": False, "heads": ["pick"], "metric": "l2", "name": "ua_calibrated", "radius": None,
              "selector": "ua", "sigma": None, "sparse": {}, "tau": 0.008, "temperature": "fitted"}
    out = []
    for k in range(n):
        u = rng.uniform(size=(steps, 12)).tolist()
        out.append({
            "config_id": "f0802b6b75b6695c", "task": "stack-block-pyramid-seq-seen-colors", "seed": start + k,
            "method": "ua_calibrated", "method_config": method, "temperatures": {"pick": 2.31, "place": 1.87},
            "reward": u[0][0], "success": u[0][0] > 0.5, "steps": steps, "truncated": False,
            "wall_seconds": u[0][1] * 3, "policy": "noisy expert (synthetic)",
            "checkpoint_hash": "noisy-expert-6840db88119d", "synthetic": True,
            "sim_version": "ravens-sim-1+6bee0c222e", "code_commit": "31e4cc2fdcdaf7258dbbb9233372a6282b760d99",
            "step_records": [{
                "action": {"pick": [v[0], v[1] - 0.5, 0.0], "place": [v[2], v[3] - 0.5, 0.0]},
                "heads": [{"confidence": v[4], "entropy": v[5] * 3, "greedy_index": [int(v[6] * 320), 70],
                           "head": "pick", "index": [int(v[6] * 320), 71], "neighbourhood_mass": v[7],
                           "temperature": 2.31},
                          {"confidence": v[8], "entropy": v[9] * 3, "greedy_index": [0, 6, int(v[10] * 160)],
                           "head": "place", "index": [0, 6, int(v[10] * 160)], "neighbourhood_mass": None,
                           "temperature": 1.87}],
                "outcome": "grasped target" if v[11] > 0.3 else "missed", "reward": v[11] / steps}
                for v in u],
        })
    return out


class SqliteStore:
    """A prototype episode store in SQLite (WAL): a table of (key, record JSON)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.con = sqlite3.connect(path, isolation_level=None, timeout=60)
        self.con.execute("PRAGMA journal_mode=WAL")
        self.con.execute("PRAGMA synchronous=FULL")  # the WAL is fsync-ed at every commit
        self.con.execute("CREATE TABLE IF NOT EXISTS episodes (key TEXT PRIMARY KEY, record TEXT NOT NULL)")

    def append(self, records: Iterable[Mapping[str, Any]]) -> int:
        rows = [(episode_key(r), json.dumps(r, sort_keys=True, allow_nan=False)) for r in records]
        self.con.execute("BEGIN IMMEDIATE")
        before = self.con.total_changes
        self.con.executemany("INSERT OR IGNORE INTO episodes VALUES (?, ?)", rows)
        self.con.execute("COMMIT")
        return self.con.total_changes - before

    def keys(self) -> set[str]:
        return {k for (k,) in self.con.execute("SELECT key FROM episodes")}

    def records(self) -> list[dict[str, Any]]:
        return [json.loads(r) for (r,) in self.con.execute("SELECT record FROM episodes ORDER BY rowid")]

    def close(self) -> None:
        self.con.close()


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def single_appends(store: Any, records: list[dict[str, Any]]) -> float:
    """Seconds for appending ``records`` one by one."""
    return timed(lambda: [store.append([r]) for r in records])[0]


def build(store: Any, n: int, batch: int, steps: int, start: int) -> float:
    """Seconds to append ``n`` records in batches (record generation excluded)."""
    total = 0.0
    for lo in range(0, n, batch):
        recs = episode_records(min(batch, n - lo), steps, seed=lo, start=start + lo)
        total += timed(lambda: store.append(recs))[0]
    return total


def jsonl_resume(path: Path) -> tuple[float, int]:
    """What ``evaluate`` does first: keys() of a fresh store object, then lock, check and repair."""
    def resume() -> int:
        store = EpisodeStore(path)
        n = len(store.keys())
        with store.exclusive():
            n = len(store.keys())
        return n

    return timed(resume)


def bench(directory: Path, n: int, batch: int, n_single: int, steps: int) -> list[dict[str, Any]]:
    rows = []
    singles = [episode_records(n_single, steps, seed=(k + 1) * 10**6, start=(k + 1) * 10**7) for k in range(3)]
    for name in ("JSON lines (EpisodeStore)", "SQLite WAL (prototype)"):
        jsonl = name.startswith("JSON")
        path = directory / ("s.jsonl" if jsonl else "s.sqlite")
        store = EpisodeStore(path) if jsonl else SqliteStore(path)
        held = store.exclusive if jsonl else contextlib.nullcontext  # evaluate holds the store
        t_plain = single_appends(store, singles[0])
        with held():
            t_single = single_appends(store, singles[1])
            t_build = build(store, n, batch, steps, start=0)
            t_single_full = single_appends(store, singles[2])
        if not jsonl:
            store.close()
        size = sum(p.stat().st_size for p in directory.iterdir() if p.name.startswith(path.name))
        if jsonl:
            t_resume, n_keys = jsonl_resume(path)
            t_records, recs = timed(lambda: EpisodeStore(path).records())
        else:
            fresh = SqliteStore(path)
            t_resume, keys = timed(fresh.keys)
            n_keys = len(keys)
            t_records, recs = timed(fresh.records)
            fresh.close()
        assert n_keys == len(recs) == n + 3 * n_single, (name, n_keys, len(recs))
        rows.append({"store": name, "plain 1/s": n_single / t_plain, "held 1/s": n_single / t_single,
                     "batched rec/s": n / t_build, "held 1/s @full": n_single / t_single_full,
                     "resume s": t_resume, "records() s": t_records, "MB": size / 1e6})
        for p in list(directory.iterdir()):
            p.unlink()
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench store", description=__doc__)
    parser.add_argument("--records", type=int, default=100_000, help="records in the store to resume")
    parser.add_argument("--batch", type=int, default=100, help="records per append while building it")
    parser.add_argument("--single", type=int, default=300, help="single-record appends timed")
    parser.add_argument("--steps", type=int, default=5, help="steps per episode record (its size)")
    parser.add_argument("--dir", default=None, help="directory for the stores (default: a temporary one)")
    args = parser.parse_args(argv)
    rec_bytes = len(json.dumps(episode_records(1, args.steps)[0], sort_keys=True)) + 1
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        rows = bench(Path(tmp), args.records, args.batch, args.single, args.steps)
    print(f"episode store: {args.records} records of {rec_bytes} B ({args.steps} steps), built in batches of "
          f"{args.batch}; {args.single} single appends, each durable (fsync) before the next")
    cols = [("store", 27, "{}"), ("plain 1/s", 11, "{:.0f}"), ("held 1/s", 10, "{:.0f}"),
            ("batched rec/s", 15, "{:.0f}"), ("held 1/s @full", 16, "{:.0f}"), ("resume s", 10, "{:.2f}"),
            ("records() s", 13, "{:.2f}"), ("MB", 7, "{:.0f}")]
    print("".join(f"{c:<{w}}" if i == 0 else f"{c:>{w}}" for i, (c, w, _) in enumerate(cols)))
    for r in rows:
        print("".join(f.format(r[c]).ljust(w) if i == 0 else f.format(r[c]).rjust(w)
                      for i, (c, w, f) in enumerate(cols)))
    print("1/s: single-record appends per second, each durable before the next. plain: appends that take "
          "the lock each time; held: inside store.exclusive(), as evaluate appends; @full: onto the full "
          "store. resume: a fresh store's keys() (JSON lines: then lock, check and repair, as evaluate).")
    return 0
