"""The engine runs no test-split seed without a pre-registration, and "read only" runs nothing."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import engine_fakes  # noqa: E402

from uanb.evaluate import EpisodeStore, evaluate, greedy, ua  # noqa: E402
from uanb.evaluate.engine import config_ids  # noqa: E402
from uanb.evaluate.registration import Registration, UnregisteredTestSeeds  # noqa: E402
from uanb.studies.pipeline import completed_seeds  # noqa: E402

TASKS = ["line-a"]
METHODS = [greedy(), ua(2.0, calibrated=False, name="ua_t1")]
TEST_SEEDS = [13100, 13101]


def run(store, seeds, **kw):
    return evaluate(engine_fakes.make_policy, TASKS, METHODS, list(seeds), store, env_factory=engine_fakes.make_env,
                    executor="inline", progress=False, **kw)


def test_evaluate_refuses_test_split_seeds_without_a_preregistration(tmp_path):
    with pytest.raises(UnregisteredTestSeeds, match="unregistered=True"):
        run(tmp_path / "s.jsonl", TEST_SEEDS)
    assert not (tmp_path / "s.jsonl").exists() or not EpisodeStore(tmp_path / "s.jsonl").records()


def test_a_registration_admits_only_the_seeds_and_configurations_it_registers(tmp_path):
    ids = config_ids(engine_fakes.make_policy(), TASKS, METHODS, {}).values()
    reg = Registration.of("plan.json", {"line-a": [13100]}, ids)
    assert len(run(tmp_path / "s.jsonl", [13100], registration=reg)) == 2
    with pytest.raises(UnregisteredTestSeeds, match="not pre-registered"):
        run(tmp_path / "s.jsonl", TEST_SEEDS, registration=reg)
    other = [greedy(), ua(3.0, calibrated=False, name="ua_t1")]  # another τ under the same name
    with pytest.raises(UnregisteredTestSeeds, match="configurations"):
        evaluate(engine_fakes.make_policy, TASKS, other, [13100], tmp_path / "t.jsonl",
                 env_factory=engine_fakes.make_env, executor="inline", progress=False, registration=reg)


def test_unregistered_records_are_marked_and_never_count_for_the_registered_configuration(tmp_path):
    store = tmp_path / "s.jsonl"
    records = run(store, TEST_SEEDS, unregistered=True)
    assert len(records) == 4 and all(r["unregistered"] is True for r in records)
    policy = engine_fakes.make_policy()
    registered_ids = config_ids(policy, TASKS, METHODS, {})
    assert not {r["config_id"] for r in records} & set(registered_ids.values())
    assert completed_seeds(EpisodeStore(store), TASKS, ["greedy", "ua_t1"], TEST_SEEDS,
                           config_ids=registered_ids) == []


def test_read_only_never_runs_an_episode(tmp_path):
    store = tmp_path / "s.jsonl"
    run(store, [12000])
    assert len(run(store, [12000], read_only=True)) == 2
    with pytest.raises(RuntimeError, match="read-only"):
        run(store, [12000, 12001], read_only=True)
    assert len(EpisodeStore(store).records()) == 2, "a read-only evaluation ran an episode"


def test_completed_seeds_counts_only_episodes_of_the_same_configuration(tmp_path):
    store = tmp_path / "s.jsonl"
    run(store, [12000, 12001])
    policy = engine_fakes.make_policy()
    ids = config_ids(policy, TASKS, METHODS, {})
    names = ["greedy", "ua_t1"]
    assert completed_seeds(EpisodeStore(store), TASKS, names, [12000, 12001], config_ids=ids) == [12000, 12001]
    other = config_ids(policy, TASKS, [greedy(), ua(3.0, calibrated=False, name="ua_t1")], {})
    assert completed_seeds(EpisodeStore(store), TASKS, names, [12000, 12001], config_ids=other) == []


@pytest.mark.parametrize("workers", [0, -1, "2", 2.5, True])
def test_a_worker_count_that_is_not_a_whole_number_of_at_least_one_is_refused(tmp_path, workers):
    with pytest.raises(ValueError, match="workers must be"):
        run(tmp_path / "s.jsonl", [12000], workers=workers)


def test_an_inline_evaluation_restores_the_thread_count_it_changed(tmp_path):
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        run(tmp_path / "s.jsonl", [12000], torch_threads=1)
        assert torch.get_num_threads() == 2, "evaluate(executor='inline') left torch at its own thread count"
    finally:
        torch.set_num_threads(before)


def test_a_test_stage_takes_an_explicit_seed_range():
    from uanb.sim import splits
    from uanb.studies.pipeline import _test_seeds

    assert _test_seeds("test", 3, 13100) == [13100, 13101, 13102]
    assert _test_seeds("test", 2, None) == [13000, 13001]
    with pytest.raises(ValueError, match="not a test seed"):
        splits.seed_range("test", 12999, 5)
    with pytest.raises(ValueError, match="has 7000 seeds"):
        splits.seed_range("test", 19999, 5)


def test_the_test_ranges_of_one_task_family_never_overlap():
    from uanb.sim.splits import SPLITS, TEST_RANGES

    spans = {name: range(first, first + count) for name, (first, count) in TEST_RANGES.items()}
    assert all(r.start in SPLITS["test"] and r[-1] in SPLITS["test"] for r in spans.values())
    rlbench_family = [n for n in spans if n != "ravens"]  # the Ravens-style range is of other tasks
    for i, a in enumerate(rlbench_family):
        for b in rlbench_family[i + 1:]:
            assert not set(spans[a]) & set(spans[b]), (a, b)
