"""Asking for help (uanb.evaluate.asking): the triggers, the method field, the helper's steps."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import engine_fakes  # noqa: E402

from uanb.evaluate import (  # noqa: E402
    Method,
    asking,  # noqa: E402
    greedy,
    ua,
)
from uanb.evaluate.policy import run_episode  # noqa: E402
from uanb.evaluate.records import compact, expand  # noqa: E402
from uanb.geometry import Grid  # noqa: E402

GRID = Grid.of((12, 10))


def _two_peaks(gap: int) -> np.ndarray:
    p = np.full((12, 10), 1e-6)
    p[2, 2], p[2, 2 + gap] = 0.5, 0.4
    return p / p.sum()


def test_a_method_without_a_rule_keeps_its_description_and_id():
    assert "ask" not in greedy().to_dict() and "ask" not in ua(2.0).to_dict()
    rule = {"trigger": "max_prob", "head": "pick", "threshold": 0.3}
    asking_greedy = replace(greedy(), name="greedy_ask", ask=rule)
    assert asking_greedy.to_dict()["ask"] == rule
    assert Method.from_dict(asking_greedy.to_dict()) == asking_greedy
    assert replace(asking_greedy, ask={**rule, "threshold": 0.4}).id != asking_greedy.id


@pytest.mark.parametrize("rule, match", [
    ({"trigger": "nope", "head": "pick"}, "trigger"),
    ({"trigger": "entropy", "threshold": 1.0}, "head"),
    ({"trigger": "entropy", "head": "pick"}, "missing"),
    ({"trigger": "entropy", "head": "pick", "threshold": 1.0, "quantile": 0.5}, "unknown"),
    ({"trigger": "random", "head": "pick", "threshold": 2.0}, "probability"),
    ({"trigger": "max_prob", "head": "pick", "threshold": float("nan")}, "finite"),
    ({"trigger": "conformal", "head": "pick", "score": "lac", "quantile": 0.5, "dilate_cells": -1}, "dilate"),
    ({"trigger": "conformal", "head": "pick", "score": "aps_randomised", "quantile": 0.5, "dilate_cells": 1},
     "deterministic"),
    ({"trigger": "conformal", "head": "pick", "score": "neighbourhood", "quantile": 0.5, "dilate_cells": 1},
     "tau"),
])
def test_a_bad_rule_is_refused_naming_the_method(rule, match):
    with pytest.raises(ValueError, match=match):
        Method("m", ask=rule)


def test_the_conformal_trigger_asks_when_the_set_is_in_two_places():
    rule = asking.check_rule({"trigger": "conformal", "head": "pick", "score": "lac", "quantile": 0.7,
                              "dilate_cells": 1}, "m")
    far = asking.decide(rule, _two_peaks(6), GRID, (2, 2), 1.0, None)
    near = asking.decide(rule, _two_peaks(2), GRID, (2, 2), 1.0, None)
    assert far["asked"] and far["statistic"] == 2 and far["choice_in_set"]
    assert not near["asked"]  # one gap cell, closed by a dilation of one cell
    one = asking.decide({**rule, "quantile": 0.55}, _two_peaks(6), GRID, (2, 2), 1.0, None)
    assert not one["asked"] and one["statistic"] == 1  # only the higher peak passes 1 − p ≤ 0.55


def test_the_other_triggers_compare_their_statistic_with_the_threshold():
    p = _two_peaks(6)
    assert asking.decide({"trigger": "max_prob", "threshold": 0.6}, p, GRID, (2, 2), 1.0, None)["asked"]
    assert not asking.decide({"trigger": "max_prob", "threshold": 0.4}, p, GRID, (2, 2), 1.0, None)["asked"]
    assert asking.decide({"trigger": "entropy", "threshold": 0.5}, p, GRID, (2, 2), 0.9, None)["asked"]
    mass = asking.decide({"trigger": "ua_mass", "threshold": 0.6, "tau": 1.5}, p, GRID, (2, 2), 1.0, None)
    assert mass["asked"] and mass["statistic"] == pytest.approx(p[2, 2], abs=1e-4)  # the peak alone within τ
    draws = [asking.decide({"trigger": "random", "threshold": 0.5}, p, GRID, (0, 0), 1.0,
                           asking.episode_rng(7, s))["statistic"] for s in range(3)]
    assert draws == [asking.episode_rng(7, s).random() for s in range(3)] and len(set(draws)) == 3


def _episode(rule):
    env = engine_fakes.make_env("line-a")
    method = replace(greedy(), name="greedy_ask", ask=rule) if rule else greedy()
    return run_episode(env, engine_fakes.make_policy(), method, {"pick": 1.0}, "line-a", 3)


def test_a_step_that_asks_takes_the_helpers_action_and_records_it():
    always = _episode({"trigger": "random", "head": "pick", "threshold": 1.0})
    never = _episode({"trigger": "random", "head": "pick", "threshold": 0.0})
    plain = _episode(None)
    assert always["success"] and all(s["ask"]["asked"] for s in always["step_records"])
    assert all("helper_valid" in s["ask"] for s in always["step_records"])
    assert [s["action"] for s in never["step_records"]] == [s["action"] for s in plain["step_records"]]
    assert not any(s["ask"]["asked"] for s in never["step_records"]) and "ask" not in plain["step_records"][0]
    back = expand(compact({**always, "config_id": "x", "checkpoint_hash": "test-0"}))
    assert back["step_records"][0]["ask"]["asked"] is True
    assert "ask" not in expand(compact({**plain, "config_id": "x", "checkpoint_hash": "test-0"}))["step_records"][0]


def test_the_rlbench_style_helper_replans_from_the_current_state():
    """Re-planned at the start the expert's plan is its plan: the same first keyframe; mid-episode
    a fresh plan starts from where the robot is, and the motion status says if it reached."""
    from uanb.sim.rlbench.registry import make

    with make("stack_blocks", observe=("voxels",)) as env:
        env.reset(seed=12_000)
        planned = env.oracle_action()
        env.reset(seed=12_000)
        replanned = asking.helper_action(env)
        assert np.allclose(planned.position, replanned.position)
        _, _, terminated, _, info = env.step(replanned)
        assert not terminated and asking.helper_valid(info) == (info["motion"] == "reached")
        assert asking.helper_action(env) is not None
    assert asking.helper_valid({"motion": "reached"}) and not asking.helper_valid({"motion": "blocked"})
    assert asking.helper_valid({"outcome": "grasped target"}) and not asking.helper_valid({"outcome": "missed"})
