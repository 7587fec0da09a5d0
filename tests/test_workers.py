"""Worker processes that cannot start or die make ``evaluate`` fail fast, keeping finished episodes."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))
import engine_fakes  # noqa: E402
import worker_fakes  # noqa: E402

from uanb.evaluate import EpisodeStore, evaluate, greedy, ua  # noqa: E402
from uanb.evaluate.executors import WorkerError  # noqa: E402

TASKS = ["line-a", "line-b"]
METHODS = [greedy(), ua(2.0, calibrated=False, name="ua_t1")]
HINT = 'if __name__ == "__main__":'


@contextmanager
def hang_guard(seconds: int):
    """Turn a hang into a failure (the property here is that evaluate returns at all)."""
    def fail(*_):
        raise AssertionError(f"evaluate did not fail within {seconds} s: it hangs on a broken worker")

    old = signal.signal(signal.SIGALRM, fail)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run(store, policy=engine_fakes.make_policy, env=engine_fakes.make_env, executor="local", seeds=range(8)):
    return evaluate(policy, TASKS, METHODS, list(seeds), store, env_factory=env, executor=executor,
                    workers=2, progress=False)


def test_worker_that_cannot_build_its_policy_fails_evaluate_with_its_error_and_the_hint(tmp_path):
    with hang_guard(120), pytest.raises(WorkerError) as info:
        run(tmp_path / "s.jsonl", policy=worker_fakes.make_policy_failing_in_workers)
    message = str(info.value)
    assert "checkpoint not found in this worker (test)" in message and HINT in message
    assert "0 episodes finished before it are in" in message


def test_worker_that_dies_fails_evaluate_and_the_episodes_before_it_stay_stored(tmp_path):
    store = EpisodeStore(tmp_path / "s.jsonl")
    with hang_guard(120), pytest.raises(WorkerError, match=r"died \(exit code 3\)") as info:
        run(store, env=worker_fakes.make_dying_env)
    assert HINT in str(info.value) and str(store.path) in str(info.value)
    kept = store.records()
    assert kept and all(r["seed"] != worker_fakes.DyingEnv.die_at for r in kept)
    resumed = run(store, executor="inline")
    counts = Counter((r["task"], r["seed"], r["method"]) for r in store.records())
    assert len(resumed) == len(counts) == len(TASKS) * len(METHODS) * 8 and max(counts.values()) == 1


UNGUARDED = """
import sys
sys.path.insert(0, {tests!r})
sys.path.insert(0, {root!r})
import engine_fakes
from uanb.evaluate import evaluate, greedy
evaluate(engine_fakes.make_policy, ["line-a"], [greedy()], list(range(6)), {store!r},
         env_factory=engine_fakes.make_env, executor="local", workers=2, progress=False)
print("evaluate returned", flush=True)
"""


def test_script_without_main_guard_fails_fast_with_the_hint(tmp_path):
    script = tmp_path / "unguarded.py"
    store = tmp_path / "s.jsonl"
    script.write_text(UNGUARDED.format(tests=str(TESTS), root=str(TESTS.parent), store=str(store)))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                          start_new_session=True)
    assert proc.returncode != 0 and "evaluate returned" not in proc.stdout
    assert "WorkerError" in proc.stderr and HINT in proc.stderr
    assert "called while a worker process was starting" in proc.stderr  # the worker's own error
    assert EpisodeStore(store).records() == []  # no worker ran an episode of its own
