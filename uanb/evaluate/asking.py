"""Asking for help: a step's trigger decides whether the robot acts or a helper supplies the action.

A method's ``ask`` rule (a dict, :attr:`uanb.evaluate.Method.ask`) names the deciding ``head``
and a ``trigger``; each step, on that head's map p (at the method's temperature):

- ``conformal``: the conformal set C = {a : s(p, a) ≤ q̂} (``score`` of :data:`uanb.conformal.SCORES`,
  ``quantile`` q̂ fitted beforehand on calibration demonstrations; ``tau`` / ``metric`` / ``closed``
  for the neighbourhood score) is dilated by ``dilate_cells``; one connected piece: act (with the
  method's own choice), otherwise (several pieces, or an empty set) ask;
- ``max_prob``: ask when max_a p(a) < ``threshold``;
- ``entropy``: ask when H(p) > ``threshold`` (nats);
- ``ua_mass``: ask when the τ-mass S_τ of the chosen action < ``threshold`` (``tau``, ``metric``,
  ``closed`` in the head grid's units);
- ``random``: ask with probability ``threshold``, from a generator seeded by (seed, step), so the
  same episode asks at the same steps whatever else runs.

When a step asks, the helper is the task's expert re-planned from the current state
(:func:`helper_action`); the record keeps the ask, the trigger's statistic and whether the helper's
action did what an expert's should (:func:`helper_valid`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..geometry import Grid

TRIGGERS: tuple[str, ...] = ("conformal", "max_prob", "entropy", "ua_mass", "random")
#: the keys each trigger needs (besides ``trigger`` and ``head``)
NEEDS: dict[str, tuple[str, ...]] = {"conformal": ("score", "quantile", "dilate_cells"), "max_prob": ("threshold",),
                                     "entropy": ("threshold",), "ua_mass": ("threshold", "tau"),
                                     "random": ("threshold",)}
OPTIONAL: tuple[str, ...] = ("tau", "metric", "closed")
#: the stream of the random trigger's generator, beside the episode's (seed, step)
RANDOM_STREAM = 0xA5C


def check_rule(rule: Mapping[str, Any], method: str) -> dict[str, Any]:
    """The rule as a plain dict, or ValueError naming the method, the key and what is accepted."""
    rule = dict(rule)
    if not rule:
        return rule
    trigger = rule.get("trigger")
    if trigger not in TRIGGERS:
        raise ValueError(f"method {method!r}: ask['trigger'] must be one of {TRIGGERS}, got {trigger!r}")
    if not isinstance(rule.get("head"), str) or not rule["head"]:
        raise ValueError(f"method {method!r}: ask['head'] must name the deciding head, got {rule.get('head')!r}")
    allowed = {"trigger", "head", *NEEDS[trigger], *OPTIONAL}
    extra = sorted(set(rule) - allowed)
    missing = [k for k in NEEDS[trigger] if k not in rule]
    if extra or missing:
        raise ValueError(f"method {method!r}: the {trigger!r} trigger takes {sorted(allowed)}; "
                         f"missing {missing}, unknown {extra}")
    for key in ("threshold", "quantile", "tau"):
        if key in rule:
            v = rule[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"method {method!r}: ask[{key!r}] must be a finite number, got {v!r}")
            rule[key] = float(v)
    if trigger == "random" and not 0.0 <= rule["threshold"] <= 1.0:
        raise ValueError(f"method {method!r}: the random trigger's threshold is a probability in [0, 1], "
                         f"got {rule['threshold']}")
    if "tau" in rule and rule["tau"] <= 0:
        raise ValueError(f"method {method!r}: ask['tau'] must be positive, got {rule['tau']}")
    if trigger == "conformal":
        from ..conformal.scores import check_score

        check_score(rule["score"])
        d = rule["dilate_cells"]
        if isinstance(d, bool) or not isinstance(d, int) or d < 0:
            raise ValueError(f"method {method!r}: ask['dilate_cells'] must be a whole number >= 0, got {d!r}")
        if rule["score"] == "aps_randomised":
            raise ValueError(f"method {method!r}: the conformal trigger takes a deterministic score "
                             f"(lac, aps or neighbourhood), not aps_randomised")
        if rule["score"] == "neighbourhood" and "tau" not in rule:
            raise ValueError(f"method {method!r}: the neighbourhood score needs ask['tau']")
    return rule


def decide(rule: Mapping[str, Any], probs: np.ndarray, grid: Grid, chosen: tuple[int, ...],
           entropy: float, rng: np.random.Generator | None) -> dict[str, Any]:
    """Whether this step asks, and the statistic that decided: ``{"asked", "statistic"}`` (plus,
    for the conformal trigger, the set's size and whether the method's choice lies in it)."""
    trigger = rule["trigger"]
    metric, closed = rule.get("metric", "l2"), bool(rule.get("closed", False))
    if trigger == "max_prob":
        stat = float(probs.max())
        return {"asked": stat < rule["threshold"], "statistic": stat}
    if trigger == "entropy":
        return {"asked": entropy > rule["threshold"], "statistic": float(entropy)}
    if trigger == "ua_mass":
        from ..calibration.neighbourhood import mass_within

        stat = float(min(1.0, mass_within(probs, grid, chosen, rule["tau"], metric, closed)))
        return {"asked": stat < rule["threshold"], "statistic": stat}
    if trigger == "random":
        if rng is None:
            raise ValueError("the random trigger needs the episode's generator")
        stat = float(rng.random())
        return {"asked": stat < rule["threshold"], "statistic": stat}
    from ..conformal import cell_scores, is_unambiguous

    cells = cell_scores(np.asarray(probs, dtype=np.float64)[None], rule["score"], tau=rule.get("tau"), grid=grid,
                        metric=metric, closed=closed)[0]
    members = cells <= rule["quantile"]
    one_piece = bool(is_unambiguous(members, rule["dilate_cells"], grid))
    return {"asked": not one_piece, "statistic": int(members.sum()), "choice_in_set": bool(members[chosen])}


def episode_rng(seed: int, step: int) -> np.random.Generator:
    """The random trigger's generator of one step: seeded by (seed, step, :data:`RANDOM_STREAM`)."""
    return np.random.default_rng([int(seed), int(step), RANDOM_STREAM])


def helper_action(env: Any) -> Any:
    """The task's expert action from the current state: the RLBench-style expert re-planned
    (:meth:`uanb.sim.rlbench.RLBenchEnv.replan_action`), the Ravens-style oracle as it always plans."""
    replan = getattr(env, "replan_action", None)
    return replan() if replan is not None else env.oracle_action()


def helper_valid(info: Mapping[str, Any]) -> bool:
    """Whether the helper's step did what the expert's does: the RLBench-style motion reached its
    keyframe; the Ravens-style pick grasped an object the goal wants moved."""
    if "motion" in info:
        return info["motion"] == "reached"
    outcome = info.get("outcome")
    return str(getattr(outcome, "value", outcome)) == "grasped target"  # uanb.sim.suction.Outcome
