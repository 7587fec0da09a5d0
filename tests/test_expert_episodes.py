"""The one demonstration pipeline and the one success rule.

* :func:`uanb.sim.demos.expert_episodes` yields only successful episodes, records the discarded
  seeds, stops at n, tries only the seeds of :func:`~uanb.sim.demos.seed_budget`, and is
  deterministic for a seed (a scripted stand-in environment for the bookkeeping; the real
  simulator for determinism and for the committed checkpoint's demonstration provenance);
* both environment families report ``info["success"]``, their task's ``is_success``, and on the
  Ravens-style tasks it agrees with the reward bookkeeping (success ⟺ total reward > 0.99).
"""

from __future__ import annotations

import json

import pytest

sim = pytest.importorskip("uanb.sim", reason="the simulator extra (pybullet) is not installed")

from uanb.sim import splits  # noqa: E402
from uanb.sim.demos import expert_episodes, play, seed_budget  # noqa: E402
from uanb.sim.suction import Outcome  # noqa: E402


def _provenance_path() -> str:
    from uanb.heads.pretrained import DEFAULT_CLIPORT

    return f"uanb/heads/weights/{DEFAULT_CLIPORT}.json"


PROVENANCE = _provenance_path()


class ScriptedEnv:
    """Two steps per episode; the episode fails when ``seed % 3 == 1``."""

    name = "scripted"
    max_steps = 2

    def __init__(self) -> None:
        self.resets: list[int] = []
        self.closed = False

    def reset(self, seed):
        self.seed, self.t = int(seed), 0
        self.resets.append(self.seed)
        return {"t": 0}, {"seed": self.seed}

    def oracle_action(self):
        return 10 * self.seed + self.t

    def step(self, action):
        self.t += 1
        done = self.t == self.max_steps
        ok = done and self.seed % 3 != 1
        return {"t": self.t}, float(ok), ok, done and not ok, {"success": ok}

    def close(self) -> None:
        self.closed = True


def test_the_seed_budget_is_2n_plus_10_consecutive_seeds_capped_at_the_end_of_the_split():
    assert seed_budget("calibration", 5) == splits.seeds("calibration", 20)
    assert seed_budget("validation", 3, start=7) == splits.seeds("validation", 16, 7)
    assert seed_budget("calibration", 600) == splits.seeds("calibration")  # 1210 > 1000 seeds
    assert seed_budget("train", 4, max_tries=6) == splits.seeds("train", 6)
    with pytest.raises(ValueError, match="unknown split"):
        seed_budget("dev", 3)


def test_pipeline_yields_only_successful_episodes_records_discarded_seeds_and_stops_at_n():
    env = ScriptedEnv()
    run = expert_episodes("scripted", "train", 4, env=env)
    episodes = list(run)
    assert [e.seed for e in episodes] == run.kept == [0, 2, 3, 5]
    assert all(e.success and e.terminated for e in episodes)
    assert run.discarded == [1, 4] and run.tried == 6
    assert env.resets == [0, 1, 2, 3, 4, 5]  # stopped at n: seed 6 was never played
    assert not env.closed  # an environment handed in stays open
    assert [s.action for s in episodes[1].steps] == [20, 21]


def test_pipeline_tries_only_the_seed_budget_and_says_how_many_succeeded():
    class Failing(ScriptedEnv):
        def step(self, action):
            obs, _, _, _, _ = super().step(action)
            return obs, 0.0, False, self.t == self.max_steps, {"success": False}

    env = Failing()
    run = expert_episodes("scripted", "calibration", 3, start=2, env=env)
    with pytest.raises(RuntimeError, match="only 0 of 3 expert demonstrations succeeded in 16 seeds"):
        list(run)
    assert env.resets == seed_budget("calibration", 3, start=2) and run.discarded == env.resets


def test_pipeline_calls_begin_before_each_reset_and_keeps_each_steps_record():
    env, calls = ScriptedEnv(), []
    run = expert_episodes("scripted", seeds=[3, 4, 5], env=env, begin=lambda s: calls.append(("begin", s)),
                          record=lambda obs, action, e: (obs["t"], action, e is env))
    episodes = list(run)  # explicit seeds, no n: every seed is tried
    assert calls == [("begin", 3), ("begin", 4), ("begin", 5)] and run.discarded == [4]
    assert [s.record for s in episodes[0].steps] == [(0, 30, True), (1, 31, True)]
    with pytest.raises(ValueError, match="either split"):
        expert_episodes("scripted", "train", 2, seeds=[0], env=env)


def test_an_environment_without_info_success_is_a_clear_error():
    class Silent(ScriptedEnv):
        def step(self, action):
            obs, r, te, tr, _ = super().step(action)
            return obs, r, te, tr, {}

    with pytest.raises(KeyError, match="info\\['success'\\]"):
        list(expert_episodes("scripted", seeds=[0], env=Silent()))


def test_pipeline_closes_the_environment_it_made_at_the_end_or_when_stopped_early(monkeypatch):
    import uanb.sim.demos as demos

    made: list[ScriptedEnv] = []
    monkeypatch.setattr(demos, "make", lambda task, render=True: made.append(ScriptedEnv()) or made[-1])
    assert len(list(expert_episodes("scripted", "train", 2))) == 2 and made[-1].closed
    with expert_episodes("scripted", "train", 3) as run:
        next(run)
        assert not made[-1].closed
    assert made[-1].closed


def test_pipeline_is_deterministic_for_a_seed():
    def actions():
        run = expert_episodes("put-block-in-bowl-seen-colors", "validation", 2, render=False)
        return [(e.seed, [(s.action.pick, s.action.place, s.reward) for s in e.steps]) for e in run]

    first = actions()
    assert [seed for seed, _ in first] == splits.seeds("validation", 2)
    assert first == actions()


@pytest.mark.parametrize("task, seed", [
    ("stack-block-pyramid-seq-seen-colors", 11000), ("assembling-kits-seq-seen-colors", 11001),
    ("packing-seen-objects-group", 11002), ("towers-of-hanoi-seq-seen-colors", 11000),
    # the expert banks every goal with a total of 0.9921875 (an object 99.2 % inside the box):
    # a success by the > 0.99 rule and by is_success, a failure by the old ≥ 1 − 1e-6 rule
    ("packing-seen-objects-seq", 11067),
])
def test_ravens_success_is_every_goal_banked_and_agrees_with_the_reward_bookkeeping(task, seed):
    with sim.make(task, render=False) as env:
        episode = play(env, seed)
        for s in episode.steps:
            assert s.info["success"] == (s.info["goals_left"] == 0)
        assert episode.success == env.task.is_success() == env.task.done() == episode.terminated
        assert episode.success == (episode.total_reward > 0.99)  # the old demonstration threshold
        assert episode.total_reward == env.total_reward
    if (task, seed) == ("packing-seen-objects-seq", 11067):
        assert 0.99 < episode.total_reward < 1.0 - 1e-6 and episode.success


def test_ravens_episode_that_banks_nothing_is_not_a_success():
    with sim.make("towers-of-hanoi-seq-seen-colors", render=False) as env:
        env.reset(seed=splits.seeds("validation", 1)[0])
        miss = {"pick": (0.26, -0.49, 0.0), "place": (0.26, -0.45, 0.0)}  # an empty corner
        for _ in range(env.max_steps):
            _, _, terminated, truncated, info = env.step(miss)
            assert info["outcome"] is Outcome.MISSED and info["success"] is False
        assert truncated and not terminated and not env.task.is_success()


def test_rlbench_env_reports_its_tasks_is_success_as_info_success():
    import uanb.sim.rlbench as rlb

    with rlb.make("open_drawer", observe=False) as env:
        episode = play(env, rlb.seeds("validation", 1)[0])
        for s in episode.steps:
            assert s.info["success"] == (s.reward > 0)
        assert episode.success and episode.terminated
        assert env.task.is_success(env.world, env.gripper) is env.task.success(env.world, env.gripper) is True


def _provenance_sets(split: str) -> list[dict]:
    from uanb.artifacts import repo_root

    records = json.loads((repo_root() / PROVENANCE).read_text())["demonstrations"]
    return [r for r in records if r["split"] == split]


def _check_against_provenance(record: dict) -> None:
    """The set's kept seeds, discarded seeds and step count, regenerated (rendering off)."""
    run = expert_episodes(record["task"], record["split"], record["count"], start=record["start"],
                          render=False)
    steps = sum(len(e.steps) for e in run)
    expected = (record["seeds"], record["discarded_seeds"], record["steps"])
    assert (run.kept, run.discarded, steps) == expected, record["task"]


#: tasks whose validation set takes more than 5 s to regenerate on 2 cores: under ``make test-slow``
SLOW_TO_REGENERATE = ("towers-of-hanoi-seq-seen-colors", "assembling-kits-seq-seen-colors",
                      "stack-block-pyramid-seq-seen-colors")


def _slow_tasks_marked(records: list[dict]) -> list:
    return [pytest.param(r, marks=pytest.mark.slow) if r["task"] in SLOW_TO_REGENERATE else r for r in records]


@pytest.mark.parametrize("record", _slow_tasks_marked(_provenance_sets("validation")), ids=lambda r: r["task"])
def test_pipeline_reproduces_the_committed_checkpoints_validation_demonstrations(record):
    _check_against_provenance(record)


def _first_pieces(records: list[dict]) -> list[dict]:
    """The first piece (lowest start) of each task: regenerating all 6000 training demonstrations
    would take an hour; a piece is generated by the same code from its start seed either way."""
    first: dict[str, dict] = {}
    for r in records:
        if r["task"] not in first or r["start"] < first[r["task"]]["start"]:
            first[r["task"]] = r
    return list(first.values())


@pytest.mark.slow
@pytest.mark.parametrize("record", _first_pieces(_provenance_sets("train")), ids=lambda r: f"{r['task']}-{r['start']}")
def test_pipeline_reproduces_the_committed_checkpoints_training_demonstrations(record):
    _check_against_provenance(record)


def test_no_caller_keeps_its_own_expert_loop_seed_budget_or_success_threshold():
    """Training, calibration, the study and the engine take demonstrations and success from the
    pipeline and the environment: no copy of the loop, the budget or a reward threshold is left."""
    import inspect

    import uanb.evaluate.calibrate as calibrate
    import uanb.evaluate.policy as policy
    import uanb.studies.pipeline as study
    import uanb.train.demos as train_demos

    for module in (calibrate, policy, study, train_demos):
        source = inspect.getsource(module)
        assert "2 * " not in source and "1e-6" not in source and "0.99" not in source, module.__name__
        assert "oracle_action" not in source, module.__name__
