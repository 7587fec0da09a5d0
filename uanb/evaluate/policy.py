"""The policy interface the heads implement, and the episode loop that drives it.

A policy maps an observation to an environment action, decoding its heads one by one through
the :class:`~uanb.evaluate.decoding.Decoder` it is handed (so the engine controls temperature
and selection, the policy controls which heads exist and in which order they are decoded).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

from ..artifacts import to_jsonable
from . import asking
from .decoding import DecodeCache, Decoder
from .methods import Method


@runtime_checkable
class Policy(Protocol):
    """What the evaluation engine needs from a policy."""

    name: str
    checkpoint_hash: str
    synthetic: bool  # True for policies built from privileged state (never evidence)

    def begin_episode(self, task: str, seed: int) -> None:
        """Reset any per-episode state; random draws must derive from (task, seed) only."""

    def act(self, obs: Mapping[str, Any], decoder: Decoder, env: Any) -> Any:
        """Decode every head through ``decoder`` and return the environment action.

        A policy may also define ``diagnose(obs, action, env) -> dict``: called after ``act``
        and before the step, its result is stored with the step (e.g. the pick's offset from
        the target object, measured from privileged state for analysis only).
        """


def run_episode(env: Any, policy: Policy, method: Method, temperatures: Mapping[str, float],
                task: str, seed: int, cache: DecodeCache | None = None) -> dict[str, Any]:
    """One episode with ``method``: the record of what happened, step by step; ``success`` is
    the environment's ``info["success"]`` after the last step. ``cache`` is shared by the
    methods of one (task, seed) (:class:`~uanb.evaluate.decoding.DecodeCache`)."""
    start = time.perf_counter()
    policy.begin_episode(task, seed)
    obs, info = env.reset(seed=seed)
    total, steps, terminated, truncated = 0.0, [], False, False
    while not (terminated or truncated):
        rng = asking.episode_rng(seed, len(steps)) if method.ask.get("trigger") == "random" else None
        decoder = Decoder(method, temperatures, cache=cache, ask_rng=rng)
        action = policy.act(obs, decoder, env)
        if decoder.asked:  # the helper (the expert, re-planned from this state) acts instead
            action = asking.helper_action(env)
        diagnose = getattr(policy, "diagnose", None)  # optional: measured before the step
        diagnostics = to_jsonable(diagnose(obs, action, env)) if diagnose is not None else None
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps.append({
            "action": to_jsonable(action),
            "heads": [c.to_dict() for c in decoder.choices],
            "reward": float(reward),
            "outcome": to_jsonable(info.get("outcome", info.get("motion"))),  # RLBench-style: the motion's status
            **({"diagnostics": diagnostics} if diagnostics is not None else {}),
            **({"ask": {**to_jsonable(decoder.ask), **({"helper_valid": asking.helper_valid(info)}
                                                        if decoder.asked else {})}} if decoder.ask else {}),
        })
    if "success" not in info:
        raise KeyError(f"{type(env).__name__}.step did not report info['success']: the engine records "
                       "the environment's own success (its task's is_success), never a reward threshold")
    success = bool(info["success"])
    return {
        "task": task,
        "seed": int(seed),
        "method": method.name,
        "method_config": method.to_dict(),
        "temperatures": method.temperatures_used(temperatures),
        "reward": total,
        "success": success,
        "steps": len(steps),
        "truncated": bool(truncated and not terminated),
        "step_records": steps,
        "wall_seconds": time.perf_counter() - start,
    }
