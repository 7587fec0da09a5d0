"""The episode store: no complete record lost or duplicated, bad lines reported and kept aside.

Fault injection with real processes: writers SIGKILLed at random moments (seeded), a corrupt
middle line, a tail truncated mid-record, two writers at once, two evaluations at once.
"""

from __future__ import annotations

import base64
import json
import signal
import subprocess
import sys
import time
from collections import Counter
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))
import engine_fakes  # noqa: E402

from uanb.evaluate import EpisodeStore, evaluate, greedy  # noqa: E402
from uanb.evaluate.store import StoreBusyError, StoreWarning, episode_key, parse_line  # noqa: E402

WRITER = TESTS / "store_writer.py"
KILLS = 10
N_KILLED = 20_000  # records the killed writers try to write (more than they can in one round)


def rec(seed: int, **extra) -> dict:
    return {"config_id": "c", "task": "t", "seed": seed, "method": "m", **extra}


def line(seed: int) -> bytes:
    return json.dumps(rec(seed), sort_keys=True).encode() + b"\n"


def complete_keys(data: bytes) -> list[str]:
    """Keys of the complete records in raw store bytes (a last line counts if it parses)."""
    out = []
    for raw in data.split(b"\n"):
        r, _ = parse_line(raw)
        if r is not None:
            out.append(episode_key(r))
    return out


def assert_every_line_is_a_distinct_record(path: Path) -> Counter:
    data = path.read_bytes()
    assert data.endswith(b"\n")
    lines = data[:-1].split(b"\n")
    records = [parse_line(raw)[0] for raw in lines]
    assert all(r is not None for r in records), "a line of the repaired store is not a record"
    counts = Counter(episode_key(r) for r in records)
    assert max(counts.values()) == 1, f"duplicated: {[k for k, c in counts.items() if c > 1][:5]}"
    return counts


def start_writer(path: Path, n: int, batch: int, pad: int, who: str, chunk: int = 0) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, str(WRITER), str(path), str(n), str(batch), str(pad), who,
                             str(chunk)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def quarantined(store: EpisodeStore) -> list[dict]:
    return [json.loads(x) for x in store.quarantine_path.read_text().splitlines()]


# -- the reproducers ---------------------------------------------------------------------

def test_corrupt_line_is_reported_with_path_and_line_and_the_rest_stays_readable(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_bytes(b'{"config_id":"c","task":"t","seed":1,"method":"m"}\nX\n')
    store = EpisodeStore(path)
    with pytest.warns(StoreWarning, match=rf"{path}:2: not JSON"):
        assert [r["seed"] for r in store.records()] == [1]
    with pytest.warns(StoreWarning, match=rf"{path}:2:"):
        assert store.keys() == {"c|t|1|m"}


def test_complete_last_record_without_newline_is_kept_by_readers_and_writers(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_bytes(b'{"config_id":"c","task":"t","seed":1,"method":"m"}')
    store = EpisodeStore(path)
    assert [r["seed"] for r in store.records()] == [1]
    assert store.keys() == {"c|t|1|m"}
    store.append([rec(2)])
    assert [r["seed"] for r in EpisodeStore(path).records()] == [1, 2]
    assert_every_line_is_a_distinct_record(path)
    assert not store.quarantine_path.exists()


@pytest.mark.parametrize("bad", [{"config_id": "c", "task": "t", "seed": 1, "method": "m"}, "abc", b"ab", 3])
def test_append_refuses_a_bare_record_or_string_instead_of_a_list(tmp_path, bad):
    store = EpisodeStore(tmp_path / "s.jsonl")
    with pytest.raises(TypeError, match="iterable of records"):
        store.append(bad)
    assert not store.path.exists() or store.path.read_bytes() == b""


@pytest.mark.parametrize(("bad", "error", "message"), [
    ("not a record", TypeError, "record 1: a str, not a mapping"),
    ({"task": "t", "seed": 1, "method": "m"}, ValueError, "missing key field.*config_id"),
    (rec(True), ValueError, "seed is True, not an integer"),
    (rec(1.0), ValueError, "seed is 1.0, not an integer"),
    ({**rec(1), "task": 7}, ValueError, "task is 7, not a string"),
    (rec(1, reward=float("nan")), ValueError, "finite"),
    (rec(1, reward=float("inf")), ValueError, "finite"),
    (rec(1, blob=object()), TypeError, "not JSON-serialisable"),
])
def test_append_validates_every_record_and_writes_nothing_when_one_is_bad(tmp_path, bad, error, message):
    store = EpisodeStore(tmp_path / "s.jsonl")
    store.append([rec(0)])
    before = store.path.read_bytes()
    with pytest.raises(error, match=message):
        store.append([rec(5), bad, rec(6)])
    assert store.path.read_bytes() == before


def test_append_skips_records_already_stored(tmp_path):
    store = EpisodeStore(tmp_path / "s.jsonl")
    assert store.append([rec(1), rec(2), rec(1)]) == 2
    assert EpisodeStore(store.path).append([rec(2), rec(3)]) == 1
    assert sorted(assert_every_line_is_a_distinct_record(store.path)) == ["c|t|1|m", "c|t|2|m", "c|t|3|m"]


def test_a_directory_or_read_only_file_is_refused_before_any_episode_runs(tmp_path):
    ran = []

    def env_factory(task):
        ran.append(task)
        return engine_fakes.make_env(task)

    (tmp_path / "adir").mkdir()
    ro = tmp_path / "ro.jsonl"
    ro.write_bytes(line(0))
    ro.chmod(0o444)
    for path, error in ((tmp_path / "adir", IsADirectoryError), (ro, PermissionError)):
        with pytest.raises(error, match=str(path)):
            EpisodeStore(path).check_writable()
        with pytest.raises(error, match=str(path)):
            evaluate(engine_fakes.make_policy, ["line-a"], [greedy()], [0, 1], path, env_factory=env_factory,
                     executor="inline", progress=False)
    assert ran == [], "an episode ran before the store was found unwritable"
    assert ro.read_bytes() == line(0)


# -- fault injection -----------------------------------------------------------------------------

@pytest.mark.parametrize("garbage", [b"X", b"[1, 2]", b'{"task": "t"}', b"\xff\xfe garbage",
                                     b'{"config_id": "c", "task": "t", "seed": "5", "method": "m"}',
                                     b"\x00" * 40])
def test_corrupt_middle_line_is_quarantined_with_its_line_number_and_nothing_else_is_lost(tmp_path, garbage):
    path = tmp_path / "s.jsonl"
    lines = [line(s) for s in range(10)]
    lines[4] = garbage + b"\n"  # line 5: seed 4's record is what the corruption destroyed
    path.write_bytes(b"".join(lines))
    store = EpisodeStore(path)
    with pytest.warns(StoreWarning, match=rf"{path}:5: not "):
        assert len(store.records()) == 9
    with pytest.warns(StoreWarning, match=rf"{path}:5: not .*moved to {store.quarantine_path}"):
        store.append([rec(4)])  # the resume re-runs the destroyed episode
    (entry,) = quarantined(store)
    assert entry["line"] == 5 and base64.b64decode(entry["bytes_b64"]) == garbage
    assert sorted(assert_every_line_is_a_distinct_record(path)) == sorted(f"c|t|{s}|m" for s in range(10))


def test_tail_truncated_mid_record_loses_only_that_record_and_is_quarantined(tmp_path):
    rng = np.random.default_rng(3)
    full = b"".join(line(s) for s in range(6))
    last = len(line(5))
    for cut in sorted(set(rng.integers(1, last - 1, size=8).tolist())):
        path = tmp_path / f"s{cut}.jsonl"
        path.write_bytes(full[: len(full) - last + cut])
        store = EpisodeStore(path)
        assert [r["seed"] for r in store.records()] == [0, 1, 2, 3, 4]  # a killed write: no warning
        with pytest.warns(StoreWarning, match=rf"{path}:6: unterminated"):
            store.append([rec(5)])
        assert sorted(assert_every_line_is_a_distinct_record(path)) == sorted(f"c|t|{s}|m" for s in range(6))
        (entry,) = quarantined(store)
        assert entry["line"] == 6 and base64.b64decode(entry["bytes_b64"]) == line(5)[:cut]


def test_killed_writer_loses_no_complete_record(tmp_path):
    """Writers SIGKILLed at random moments, with a corrupt middle line injected between kills;
    after each kill every complete record survives the next writer's repair and resume."""
    rng = np.random.default_rng(11)
    path, n = tmp_path / "s.jsonl", N_KILLED
    store = EpisodeStore(path)
    mid_write, corrupted = 0, False
    for round_ in range(KILLS):
        chunk = 0 if round_ % 3 == 2 else 1024  # most writers' appends are slow short writes
        proc = start_writer(path, n, batch=40, pad=600, who=f"w{round_}", chunk=chunk)
        time.sleep(rng.uniform(0.02, 0.4))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        snapshot = path.read_bytes() if path.exists() else b""
        mid_write += bool(snapshot) and not snapshot.endswith(b"\n")
        survived = complete_keys(snapshot)
        inject = not corrupted and snapshot.count(b"\n") > 10
        if inject:  # corrupt a middle line too: the next writer must quarantine it
            lines = snapshot.split(b"\n")
            lines[5] = b"#" * len(lines[5])
            path.write_bytes(b"\n".join(lines))
            survived, corrupted = complete_keys(path.read_bytes()), True
        with pytest.warns(StoreWarning, match=rf"{path}:6: not JSON") if inject else nullcontext():
            assert set(survived) <= EpisodeStore(path).keys(), "a complete record is not read back"
        assert len(survived) == len(set(survived)), "a record was written twice"
    start_writer(path, n, batch=40, pad=600, who="final").wait()
    counts = assert_every_line_is_a_distinct_record(path)
    assert len(counts) == n
    assert corrupted and any(e["line"] == 6 for e in quarantined(store))
    assert mid_write > 0, "no kill landed in the middle of an append"
    print(f"{KILLS} kills, {mid_write} mid-append; {n} records, 0 lost, 0 duplicated")


def test_two_writers_at_once_lose_and_duplicate_nothing(tmp_path):
    path, n = tmp_path / "s.jsonl", 600
    a = start_writer(path, n, batch=7, pad=300, who="a")
    b = start_writer(path, n, batch=11, pad=300, who="b")
    assert a.wait() == 0 and b.wait() == 0
    counts = assert_every_line_is_a_distinct_record(path)
    assert len(counts) == n


HOLDER = """
import sys, time
sys.path.insert(0, {root!r})
from uanb.evaluate.store import EpisodeStore
with EpisodeStore({path!r}).exclusive():
    print("held", flush=True)
    time.sleep(60)
"""


def test_a_held_store_refuses_other_writers_naming_the_holder_but_stays_readable(tmp_path):
    path = tmp_path / "s.jsonl"
    store = EpisodeStore(path, lock_timeout=0.2)
    records = evaluate(engine_fakes.make_policy, ["line-a"], [greedy()], [0, 1], path,
                       env_factory=engine_fakes.make_env, executor="inline", progress=False)
    holder = subprocess.Popen([sys.executable, "-c", HOLDER.format(root=str(TESTS.parent), path=str(path))],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(StoreBusyError, match=f"pid {holder.pid}"):
            store.append([rec(1)])
        with pytest.raises(StoreBusyError, match=f"in use by pid {holder.pid}"):
            evaluate(engine_fakes.make_policy, ["line-a"], [greedy()], [0, 1, 2], path,
                     env_factory=engine_fakes.make_env, executor="inline", progress=False)
        again = evaluate(engine_fakes.make_policy, ["line-a"], [greedy()], [0, 1], path,
                         env_factory=engine_fakes.make_env, executor="inline", progress=False)
        assert [r["seed"] for r in again] == [r["seed"] for r in records]  # nothing to run: a read
    finally:
        holder.kill()
        holder.wait()
    assert store.append([rec(1)]) == 1  # the kernel released the killed holder's lock


EVALUATION = """
import sys
sys.path.insert(0, {tests!r})
sys.path.insert(0, {root!r})
import engine_fakes
from uanb.evaluate import evaluate, greedy
print("started", flush=True)
evaluate(engine_fakes.make_policy, ["line-a", "line-b"], [greedy()], list(range(200)), {path!r},
         env_factory=engine_fakes.make_slow_env, executor="inline", progress=False)
"""


def test_second_evaluation_on_a_busy_store_fails_fast_and_the_first_resumes_exactly_once(tmp_path):
    path = tmp_path / "s.jsonl"
    script = EVALUATION.format(tests=str(TESTS), root=str(TESTS.parent), path=str(path))
    first = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert first.stdout.readline().strip() == "started"
        deadline = time.monotonic() + 60
        while (not path.exists() or path.stat().st_size == 0) and time.monotonic() < deadline:
            time.sleep(0.02)
        with pytest.raises(StoreBusyError, match=f"pid {first.pid}"):
            evaluate(engine_fakes.make_policy, ["line-a", "line-b"], [greedy()], list(range(200)), path,
                     env_factory=engine_fakes.make_env, executor="inline", progress=False)
    finally:
        first.kill()
        first.wait()
    records = evaluate(engine_fakes.make_policy, ["line-a", "line-b"], [greedy()], list(range(200)), path,
                       env_factory=engine_fakes.make_env, executor="inline", progress=False)
    assert len(records) == 400
    assert len(assert_every_line_is_a_distinct_record(path)) == 400
