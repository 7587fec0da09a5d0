"""The evaluation engine: pairing, resumption, executors, standard errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import engine_fakes  # noqa: E402

from uanb.calibration import apply_temperature  # noqa: E402
from uanb.evaluate import (  # noqa: E402
    Decoder,
    EpisodeStore,
    Method,
    evaluate,
    greedy,
    paired_difference,
    summarize,
    table_ii,
    ua,
)
from uanb.evaluate.store import StoreWarning  # noqa: E402

METHODS = [greedy(), ua(2.0, calibrated=False, name="ua_t1"), ua(2.0, calibrated=True)]
TEMPS = {"line-a": {"pick": 3.0}, "line-b": {"pick": 3.0}}
TASKS = ["line-a", "line-b"]


def strip_timing(records):
    return sorted((json.dumps({k: v for k, v in r.items() if k != "wall_seconds"}, sort_keys=True)
                   for r in records))


def run(store, executor="inline", workers=1, seeds=range(8), env=engine_fakes.make_env, **kw):
    return evaluate(engine_fakes.make_policy, TASKS, METHODS, list(seeds), store, temperatures=TEMPS,
                    env_factory=env, executor=executor, workers=workers, progress=False, **kw)


def test_every_method_runs_on_the_same_seeds_and_records_each_head(tmp_path):
    records = run(tmp_path / "s.jsonl")
    assert len(records) == len(TASKS) * len(METHODS) * 8
    by_method = {}
    for r in records:
        by_method.setdefault(r["method"], set()).add((r["task"], r["seed"]))
        assert r["synthetic"] is True and r["checkpoint_hash"] == "test-0"
        head = r["step_records"][0]["heads"][0]
        assert head["head"] == "pick" and 0 < head["confidence"] <= 1
        # H(p) lies between the min-entropy −log max p (greedy's confidence is max p) and log |A|
        assert head["entropy"] <= np.log(engine_fakes.CELLS) + 1e-9
        if r["method"] == "greedy":
            assert head["entropy"] >= -np.log(head["confidence"]) - 1e-9
    assert len({frozenset(v) for v in by_method.values()}) == 1


def test_rerun_skips_finished_episodes(tmp_path):
    store = EpisodeStore(tmp_path / "s.jsonl")
    resets = []

    def counting_env(task):  # counts the episodes that are played, not read from the store
        env = engine_fakes.make_env(task)
        reset = env.reset

        def counted(*args, **kwargs):
            resets.append(task)
            return reset(*args, **kwargs)

        env.reset = counted
        return env

    first = run(store, seeds=range(4), env=counting_env)
    played = len(resets)
    assert played == len(TASKS) * len(METHODS) * 4
    lines_before = len(store.path.read_text().splitlines())
    again = run(store, seeds=range(4), env=counting_env)
    assert len(resets) == played  # nothing played again
    assert len(store.path.read_text().splitlines()) == lines_before
    assert strip_timing(first) == strip_timing(again)
    more = run(store, seeds=range(6), env=counting_env)
    assert len(more) == len(first) // 4 * 6
    assert len(resets) == played + len(TASKS) * len(METHODS) * 2  # only the two new seeds


def _picks(records, method):
    return {(r["task"], r["seed"]): [s["heads"][0]["index"] for s in r["step_records"]]
            for r in records if r["method"] == method}


def test_temperature_changes_ua_but_never_greedy(tmp_path):
    greedy_fitted = Method("greedy_fitted", temperature="fitted")
    records = evaluate(engine_fakes.make_policy, TASKS, [*METHODS, greedy_fitted], list(range(20)),
                       tmp_path / "s.jsonl", temperatures=TEMPS, env_factory=engine_fakes.make_env,
                       executor="inline", progress=False)
    rows = {(r["task"], r["method"]): r for r in summarize(records)}
    for task in TASKS:
        assert rows[(task, "ua_calibrated")]["reward"] >= rows[(task, "greedy")]["reward"]
    assert _picks(records, "greedy_fitted") == _picks(records, "greedy")
    assert _picks(records, "ua_calibrated") != _picks(records, "ua_t1")
    used = {r["method"]: {s["heads"][0]["temperature"] for s in r["step_records"]} for r in records}
    assert used["ua_calibrated"] == used["greedy_fitted"] == {3.0} and used["ua_t1"] == {1.0}


SPIKE_AND_BUMP = np.zeros(24)
SPIKE_AND_BUMP[3] = 6.0  # one sharp cell: e^6 outweighs the bump's five cells at T = 1 ...
SPIKE_AND_BUMP[13:18] = 3.5  # ... and no longer at T = 3, where the bump's mass wins


def test_the_decoder_applies_fitted_temperatures_to_ua_and_they_never_move_greedy():
    fitted = {"pick": 3.0}
    ua_t1, ua_fit = ua(2.0, calibrated=False), ua(2.0, calibrated=True)
    choose = lambda m: Decoder(m, fitted).choose("pick", SPIKE_AND_BUMP, engine_fakes.GRID)  # noqa: E731
    assert choose(ua_t1).index == (3,) and choose(ua_fit).index in {(14,), (15,), (16,)}
    g_fit = Method("greedy_fitted", temperature="fitted")
    assert choose(greedy()).index == choose(g_fit).index == (3,)
    assert choose(ua_fit).temperature == 3.0 and choose(ua_t1).temperature == 1.0


def test_keep_carries_exactly_the_probabilities_the_selector_saw(monkeypatch):
    from uanb.evaluate import decoding

    seen = []
    real_select = decoding.select
    monkeypatch.setattr(decoding, "select", lambda m, p, g: seen.append(p) or real_select(m, p, g))
    kept = Decoder(ua(2.0), {"pick": 3.0}, keep=True).choose("pick", SPIKE_AND_BUMP, engine_fakes.GRID)
    assert kept.probs is seen[0] and kept.logits is SPIKE_AND_BUMP
    np.testing.assert_array_equal(kept.probs, apply_temperature(SPIKE_AND_BUMP, 3.0))
    plain = Decoder(ua(2.0), {"pick": 3.0}).choose("pick", SPIKE_AND_BUMP, engine_fakes.GRID)
    assert plain.probs is None and plain.logits is None
    assert plain.to_dict() == kept.to_dict() and plain == kept


def test_temperature_for_is_the_one_rule_for_every_head(monkeypatch):
    fitted = {"pick": 3.0, "place": 0.5}
    assert ua(2.0).temperature_for("place", fitted) == 0.5
    assert ua(2.0, calibrated=False).temperature_for("anything", {}) == 1.0
    with pytest.raises(ValueError, match="none is stored for head 'rotate'"):
        ua(2.0).temperature_for("rotate", fitted)
    assert ua(2.0).temperatures_used(fitted) == fitted and greedy().temperatures_used(fitted) == {}
    monkeypatch.setattr(Method, "temperature_for", lambda self, head, fitted: 7.0)
    choice = Decoder(greedy(), fitted).choose("pick", SPIKE_AND_BUMP, engine_fakes.GRID)
    assert choice.temperature == 7.0


def test_one_and_two_workers_give_identical_records(tmp_path):
    one = run(tmp_path / "one.jsonl", executor="inline")
    two = run(tmp_path / "two.jsonl", executor="local", workers=2)
    assert strip_timing(one) == strip_timing(two)


@pytest.mark.slow  # starts a Ray cluster (16 s); the local executor's test stays in the fast tier
def test_ray_executor_gives_identical_records(tmp_path, monkeypatch):
    pytest.importorskip("ray", reason="ray is not installed (cluster extra)")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(Path(__file__).parent), *sys.path]))
    one = run(tmp_path / "one.jsonl", executor="inline", seeds=range(4))
    ray_records = run(tmp_path / "ray.jsonl", executor="ray", workers=2, seeds=range(4))
    assert strip_timing(one) == strip_timing(ray_records)


KILL_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
import engine_fakes
from test_evaluate import METHODS, TASKS, TEMPS
from uanb.evaluate import evaluate
evaluate(engine_fakes.make_policy, TASKS, METHODS, list(range(30)), {store!r}, temperatures=TEMPS,
         env_factory=engine_fakes.make_slow_env, executor="local", workers=2, progress=False)
"""


def test_killed_evaluation_resumes_without_losing_or_repeating_episodes(tmp_path):
    store_path = tmp_path / "killed.jsonl"
    script = KILL_SCRIPT.format(tests=str(Path(__file__).parent), store=str(store_path))
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    deadline = time.time() + 120
    while (not store_path.exists() or store_path.stat().st_size == 0) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(np.random.default_rng(0).uniform(0.1, 0.6))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = EpisodeStore(store_path).records()
    assert 0 < len(partial) < 30 * len(TASKS) * len(METHODS), "the kill should land mid-run"
    resumed = evaluate(engine_fakes.make_policy, TASKS, METHODS, list(range(30)), store_path,
                       temperatures=TEMPS, env_factory=engine_fakes.make_env, executor="inline",
                       progress=False)
    reference = run(tmp_path / "whole.jsonl", seeds=range(30))
    keys = [(r["task"], r["seed"], r["method"]) for r in EpisodeStore(store_path).records()]
    assert len(keys) == len(set(keys)) == 30 * len(TASKS) * len(METHODS)
    assert summarize(resumed, bootstrap=False) == summarize(reference, bootstrap=False)


def test_partial_trailing_record_is_ignored_and_repaired(tmp_path):
    store = EpisodeStore(tmp_path / "s.jsonl")
    store.append([{"config_id": "c", "task": "t", "seed": 1, "method": "m", "reward": 1.0}])
    with open(store.path, "a") as fh:
        fh.write('{"config_id": "c", "task": "t", "seed": 2, "meth')
    assert [r["seed"] for r in store.records()] == [1]
    with pytest.warns(StoreWarning, match=r"s\.jsonl:2: unterminated .*moved to .*s\.jsonl\.quarantine"):
        store.append([{"config_id": "c", "task": "t", "seed": 3, "method": "m", "reward": 0.0}])
    assert [r["seed"] for r in store.records()] == [1, 3]
    assert all(json.loads(line) for line in store.path.read_text().splitlines())


def test_standard_errors_match_hand_computation():
    recs = []
    for seed, (rg, ru) in enumerate([(1.0, 1.0), (0.0, 1.0), (0.5, 0.5), (0.0, 0.0)]):
        recs += [{"task": "t", "seed": seed, "method": "greedy", "reward": rg, "success": rg == 1.0},
                 {"task": "t", "seed": seed, "method": "ua", "reward": ru, "success": ru == 1.0}]
    rows = {r["method"]: r for r in summarize(recs, bootstrap=False)}
    g = np.array([1.0, 0.0, 0.5, 0.0])
    assert rows["greedy"]["reward"] == pytest.approx(0.375)
    assert rows["greedy"]["reward_se"] == pytest.approx(g.std(ddof=1) / 2)
    assert rows["greedy"]["success_se"] == pytest.approx(np.sqrt(0.25 * 0.75 / 4))
    d = np.array([0.0, 1.0, 0.0, 0.0])
    assert rows["ua"]["vs_greedy_diff"] == pytest.approx(0.25)
    assert rows["ua"]["vs_greedy_diff_se"] == pytest.approx(d.std(ddof=1) / 2)


def test_paired_difference_of_identical_methods_is_exactly_zero():
    a = {s: float(v) for s, v in enumerate(np.random.default_rng(0).uniform(size=50))}
    d = paired_difference(a, dict(a))
    assert d["diff"] == 0.0 and d["diff_se"] == 0.0 and d["p_value"] == 1.0


def test_table_ii_puts_the_papers_numbers_beside_ours():
    recs = [{"task": "stack-block-pyramid-seq-seen-colors", "seed": s, "method": m, "reward": r,
             "success": r == 1.0} for s in range(3) for m, r in (("greedy", 0.5), ("ua_calibrated", 1.0))]
    (row,) = table_ii(summarize(recs, bootstrap=False))
    assert row["paper greedy"].startswith("0.9475") and row["paper UA"].startswith("0.9815")
    assert row["ours Δ (paired)"].startswith("0.500")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"selector": "argmax"}, "selector"), ({"selector": "ua"}, "tau"),
     ({"selector": "gaussian"}, "sigma"), ({"temperature": "hot"}, "temperature")],
)
def test_bad_methods_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Method("m", **kwargs)


def test_fitted_methods_need_stored_temperatures_and_names_must_be_unique(tmp_path):
    with pytest.raises(ValueError, match="fitted temperatures"):
        evaluate(engine_fakes.make_policy, TASKS, [ua(2.0)], [0], tmp_path / "s.jsonl",
                 env_factory=engine_fakes.make_env, executor="inline", progress=False)
    with pytest.raises(ValueError, match="unique"):
        evaluate(engine_fakes.make_policy, TASKS, [greedy(), greedy()], [0], tmp_path / "s.jsonl",
                 env_factory=engine_fakes.make_env, executor="inline", progress=False)


def test_calibration_step_fits_and_stores_a_temperature_per_task(tmp_path):
    from uanb.calibration import CalibrationStore
    from uanb.evaluate.calibrate import calibrate

    store = CalibrationStore(tmp_path / "calibration.json")
    temps = calibrate(engine_fakes.make_policy, TASKS, list(range(20)), store, engine_fakes.make_env)
    assert set(temps) == set(TASKS) and all(t["pick"] > 0 for t in temps.values())
    assert store.temperatures("test-0", TASKS, 20) == temps
    cal = store.get("test-0", "line-a", 20)
    assert cal.seeds == list(range(20)) and cal.temperatures_ == temps["line-a"]
    counts = cal.diagnostics_["demonstrations"]
    assert counts["kept"] <= counts["demos"] == 20
    assert cal.diagnostics_["pick"]["nll_after"] <= cal.diagnostics_["pick"]["nll_before"]
    assert cal.diagnostics_["pick"]["rows"] == counts["steps"]
    with pytest.raises(KeyError, match="no calibration stored"):
        store.temperatures("test-0", ["other-task"], 20)
    with pytest.raises(KeyError, match="no calibration stored"):
        store.temperatures("test-0", TASKS, 10)  # another calibration-set size is another fit


def test_table_i_averages_tasks_and_combines_their_standard_errors():
    from uanb.evaluate import table_i

    rows = [{"task": "a", "method": "greedy", "reward": 0.5, "reward_se": 0.03},
            {"task": "b", "method": "greedy", "reward": 0.7, "reward_se": 0.04}]
    (line,) = table_i(rows, "CLIPort")
    assert line["ours greedy"].startswith("0.600 ± 0.025")
    assert line["paper greedy"].startswith("0.803") and line["ours ua_calibrated"] == "—"


def test_the_configuration_id_tells_bf16_from_fp32_inference_of_the_same_weights():
    from uanb.evaluate.engine import config_id

    m = greedy()
    fp32, bf16 = (config_id("w", "sim", m, {}, inference) for inference in ("fp32", "bf16"))
    assert fp32 != bf16
    assert config_id("w", "sim", m, {}) == config_id("w", "sim", m, {}, "")  # policies without the setting


def test_the_cliport_policy_states_its_inference_setting():
    pytest.importorskip("torch", reason="the heads extra (torch) is not installed")
    from uanb.heads.cliport import CLIPortHead, CLIPortPolicy

    head = CLIPortHead(seed=0)
    assert CLIPortPolicy(head).inference == "fp32"
    assert CLIPortPolicy(head, bf16=True).inference == "bf16"
