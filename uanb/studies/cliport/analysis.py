"""The CLIPort-style study's own analyses: failure types, pick offsets, qualitative steps, distractor
cases, and where a window's picks land.

They read the records the pipeline stored (:mod:`uanb.studies.pipeline`) or replay a stored
episode in the deterministic simulator; the decoder keeps each head's calibrated map
(``Decoder(keep=True)``), so no analysis runs a head twice.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...calibration.neighbourhood import mass_within
from ...evaluate import Method, greedy
from ...evaluate.decoding import Decoder, HeadChoice
from ...sim.camera import PICK_GRID, PLACE_GRID
from .family import DISTRACTOR_BASE, tau_metres, ua_method

# -- failures and offsets ------------------------------------------------------------------------------

FAILURES = ("missed", "wrong object", "distractor", "tilted", "misplaced")


def failure_counts(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (task, method): counts of each failure type over all steps, and of steps.

    missed: nothing held; wrong object: a task object outside the current goal; distractor: a
    distractor held; tilted: the goal object held tilted; misplaced: the goal object held
    upright but the step earned no reward.
    """
    out: dict[tuple[str, str], dict[str, Any]] = {}
    kind = {"missed": "missed", "grasped other": "wrong object", "grasped distractor": "distractor",
            "tilted": "tilted"}
    for r in records:
        row = out.setdefault((r["task"], r["method"]), {"task": r["task"], "method": r["method"], "steps": 0,
                                                          **{f: 0 for f in FAILURES}})
        for s in r["step_records"]:
            row["steps"] += 1
            o = s.get("outcome")
            if o in kind:
                row[kind[o]] += 1
            elif o == "grasped target" and s.get("reward", 0.0) <= 1e-9:
                row["misplaced"] += 1
    return list(out.values())


def pick_offsets(records: Sequence[dict[str, Any]]) -> dict[tuple[str, str], np.ndarray]:
    """{(task, method): pick offsets (m) from the nearest current-goal object centre, every step}."""
    out: dict[tuple[str, str], list[float]] = {}
    for r in records:
        for s in r["step_records"]:
            d = (s.get("diagnostics") or {}).get("pick_offset_m")
            if d is not None:
                out.setdefault((r["task"], r["method"]), []).append(float(d))
    return {k: np.array(v) for k, v in out.items()}


def offset_success(records: Sequence[dict[str, Any]], edges_mm: Sequence[float] = (0, 5, 10, 15, 20, 30, 1e9),
                   tasks: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per method and offset bin [low, high) mm: the steps whose pick landed that far from the
    nearest goal object's centre, and the fraction of them that earned reward (± binomial SE):
    how well the learned place head makes up for an off-centre grasp."""
    edges = np.asarray(edges_mm, dtype=float)
    acc: dict[tuple[str, int], list[float]] = {}
    for r in records:
        if tasks is not None and r["task"] not in tasks:
            continue
        for s in r["step_records"]:
            d = (s.get("diagnostics") or {}).get("pick_offset_m")
            if d is None:
                continue
            k = int(np.searchsorted(edges, 1000.0 * float(d), side="right")) - 1
            if 0 <= k < len(edges) - 1:
                acc.setdefault((r["method"], k), []).append(float(s.get("reward", 0.0) > 1e-9))
    rows = []
    for (method, k), hits in sorted(acc.items()):
        p, n = float(np.mean(hits)), len(hits)
        rows.append({"method": method, "low_mm": float(edges[k]), "high_mm": float(edges[k + 1]), "steps": n,
                     "success": p, "success_se": float(np.sqrt(p * (1 - p) / n))})
    return rows


# -- qualitative cases --------------------------------------------------------------------------

class RecordedChoices:
    """A decoder that hands back a stored step's chosen cells, head by head, so that the policy
    rebuilds that step's world action from them (a compact record keeps the cells, not the action)."""

    def __init__(self, heads: Sequence[Mapping[str, Any]]) -> None:
        self.by_head = {h["head"]: tuple(int(i) for i in h["index"]) for h in heads}
        self.choices: list[Any] = []

    def choose(self, head: str, logits: Any, grid: Any) -> Any:
        if head not in self.by_head:
            raise ValueError(f"the stored step holds no choice of head {head!r} (has {sorted(self.by_head)})")
        index = self.by_head[head]
        choice = HeadChoice(head, index, index, 1.0, float("nan"), float("nan"))
        self.choices.append(choice)
        return choice


def replay(env: Any, seed: int, steps: Sequence[dict[str, Any]], policy: Any = None) -> dict[str, Any]:
    """Reset ``env`` to ``seed`` and execute the recorded ``steps`` (step records of a stored
    episode, in order); returns the observation after them. A step without its world action (a
    compact record) is rebuilt by ``policy`` from the step's recorded cells
    (:class:`RecordedChoices`). The simulator is deterministic, so each replayed step must
    reproduce its recorded outcome; a ValueError says where it did not."""
    obs, _ = env.reset(seed=seed)
    for k, rec in enumerate(steps):
        if "action" in rec:
            action = rec["action"]
        elif policy is None:
            raise ValueError("the stored steps hold no world actions (compact records): pass the policy that "
                             "ran them, which rebuilds each action from the step's recorded cells")
        else:
            action = policy.act(obs, RecordedChoices(rec["heads"]), env)
        obs, _, _, _, info = env.step(action)
        if str(info["outcome"].value) != rec["outcome"]:
            raise ValueError(f"replay of seed {seed} diverged at step {k}: {info['outcome'].value!r}, "
                             f"recorded {rec['outcome']!r}")
    return obs


def qualitative_step(policy: Any, task: str, seed: int, temperatures: dict[str, float], tau_px: float,
                     variant: str = "ua_pick_cal", execute: str = "ua",
                     prefix: Sequence[dict[str, Any]] = ()) -> dict[str, Any]:
    """One step of episode ``seed`` (the first, or the one after replaying the recorded steps
    ``prefix``): calibrated pick map with the greedy and UA picks, the place map (best rotation)
    around the executed pick, and the scene after executing it.

    ``execute``: "ua" or "greedy", which of the two actions is stepped.
    """
    from ...sim import make

    method = ua_method(variant, tau_px)
    with make(task) as env:
        policy.begin_episode(task, seed)
        obs = replay(env, seed, prefix, policy)
        decoder = Decoder(method if execute == "ua" else greedy(), temperatures, keep=True)
        action = policy.act(obs, decoder, env)
        pick_choice, place_choice = decoder.choices
        ua_choice, place_probs = _method_view(method, temperatures, pick_choice, place_choice,
                                              decoded_by_method=execute == "ua")
        pick_probs, ua_pick = ua_choice.probs, ua_choice.index
        k = place_choice.index[0]
        diag = policy.diagnose(obs, action, env)
        after, reward, _, _, info = env.step(action)
    return {"task": task, "seed": int(seed), "step": len(prefix), "instruction": obs["instruction"],
            "color": obs["color"],
            "pick_probs": pick_probs, "greedy_pick": pick_choice.greedy_index, "ua_pick": tuple(ua_pick),
            "place_probs": place_probs[k], "place": place_choice.index[1:], "rotation_deg": 10.0 * k,
            "color_after": after["color"], "reward": float(reward), "outcome": str(info["outcome"].value),
            "grasped": info.get("grasped"), "pick_offset_m": diag["pick_offset_m"],
            "pick_mass_greedy": float(_box_mass(pick_probs, pick_choice.greedy_index, tau_px)),
            "pick_mass_ua": float(ua_choice.neighbourhood_mass)}  # the selector's own S(a)


def _method_view(method: Method, temperatures: dict[str, float], pick: HeadChoice, place: HeadChoice,
                 decoded_by_method: bool) -> tuple[HeadChoice, np.ndarray]:
    """``method``'s pick choice and calibrated place map (every rotation) for a step whose
    choices were kept: those choices themselves when ``method`` decoded the step, else the
    method applied to the logits they kept (the head is not run again)."""
    if decoded_by_method:
        return pick, place.probs
    decoder = Decoder(method, temperatures, keep=True)
    return (decoder.choose("pick", pick.logits, PICK_GRID),
            decoder.probabilities("place", place.logits, PLACE_GRID))


def _box_mass(p: np.ndarray, rc: Sequence[int], tau_px: float) -> float:
    """Pick-map mass within the closed L∞ τ-box around pixel ``rc`` (the UA selector's event)."""
    return mass_within(p, PICK_GRID, rc, tau_metres(tau_px), metric="linf", closed=True)


def distractor_step_cases(policy: Any, records: Sequence[dict[str, Any]],
                          temperatures: dict[str, dict[str, float]], tau_px: float,
                          variant: str = "ua_pick_cal", limit: int | None = None) -> list[dict[str, Any]]:
    """Steps where the greedy selector grasped a distractor, and what UA does in the same state.

    For every stored greedy episode of a distractor task and every step whose outcome was
    "grasped distractor", the episode is replayed to that step (:func:`replay`), UA selects
    from the same observation, and its action is executed. Rows: task, seed, step, the UA
    outcome, the greedy pixel's calibrated peak probability and each pick's τ-box mass, each
    pick's distance from the nearest distractor's centre (m, privileged state, analysis only).
    ``limit`` stops after that many cases.
    """
    from ...sim import make
    from ...sim.camera import pixel_to_world

    method = ua_method(variant, tau_px)
    out: list[dict[str, Any]] = []
    for rec in records:
        if rec["method"] != "greedy" or rec["task"] not in DISTRACTOR_BASE:
            continue
        hits = [k for k, s in enumerate(rec["step_records"]) if s["outcome"] == "grasped distractor"]
        for k in hits:
            if limit is not None and len(out) >= limit:
                return out
            task, seed, temps = rec["task"], int(rec["seed"]), temperatures[rec["task"]]
            with make(task) as env:
                policy.begin_episode(task, seed)
                obs = replay(env, seed, rec["step_records"][:k], policy)
                decoder = Decoder(method, temps, keep=True)
                action = policy.act(obs, decoder, env)
                pick = decoder.choices[0]
                p = pick.probs  # the calibrated map the choice was made on, for its masses
                centres = np.array([env.world.xy_yaw(b)[:2] for b in env.world.bodies.values()
                                    if b.role == "distractor"])
                _, _, _, _, info = env.step(action)
            row = {"task": task, "seed": seed, "step": k, "greedy": tuple(pick.greedy_index),
                   "ua": tuple(pick.index), "ua_outcome": str(info["outcome"].value),
                   "greedy_peak": float(p[tuple(pick.greedy_index)]),
                   "greedy_box_mass": _box_mass(p, pick.greedy_index, tau_px),
                   "ua_box_mass": pick.neighbourhood_mass}  # the selector's own S(a)
            for name, rc in (("greedy", pick.greedy_index), ("ua", pick.index)):
                xy = np.array(pixel_to_world(*rc))
                row[f"{name}_distractor_m"] = float(np.min(np.hypot(*(centres - xy).T)))
            out.append(row)
    return out


# -- where the picks land -----------------------------------------------------------------------

#: what a pick pixel can lie on
LANDINGS = ("goal object", "other object", "distractor", "fixture", "table", "nothing")


def _landing(body_id: int, goal_ids: set[int], bodies: dict[int, Any]) -> str:
    if body_id in goal_ids:
        return "goal object"
    body = bodies.get(int(body_id))
    if body is None:
        return "nothing"
    return {"object": "other object", "distractor": "distractor", "fixture": "fixture",
            "table": "table"}.get(body.role, "other object")


def pick_landings(policy: Any, task: str, seeds: Sequence[int], temperatures: dict[str, float],
                  tau_px: float, variant: str = "ua_pick_cal") -> list[dict[str, Any]]:
    """Where greedy's and UA's picks land at the first state of each seed (privileged state,
    analysis only).

    For each seed and selector (``greedy``; ``ua``: ``variant`` at ``tau_px``) a row: the pick
    pixel; what lies under it (:data:`LANDINGS`, from a segmentation render); the nearest goal
    object (``target``, e.g. "green ring") and the pick's distance (mm) from its centre; within
    the closed L∞ τ-box around the pick, the share of pixels on a goal object and the share of
    the box's calibrated pick mass on a goal object;
    the box mass; the calibrated mass on goal-object pixels over the whole map; and the outcome
    and reward of executing that selector's action.
    """
    from ...sim import make
    from ...sim.camera import pixel_to_world

    methods = {"greedy": greedy(), "ua": ua_method(variant, tau_px)}
    r_px = int(round(tau_px))
    rows: list[dict[str, Any]] = []
    with make(task) as env:
        for seed in seeds:
            for name, method in methods.items():
                policy.begin_episode(task, int(seed))
                obs, _ = env.reset(seed=int(seed))
                seg = env.world.segmentation()
                goal = env.task.goal_objects()
                goal_ids = {b.id for b in goal}
                centres = np.array([env.world.xy_yaw(b)[:2] for b in goal])
                decoder = Decoder(method, temperatures, keep=True)
                action = policy.act(obs, decoder, env)
                pick = decoder.choices[0]
                # the masses on the calibrated map for both selectors (greedy's own map is at T = 1)
                p = pick.probs if name == "ua" else Decoder(methods["ua"], temperatures, keep=True).probabilities(
                    "pick", pick.logits, PICK_GRID)
                on_goal = np.isin(seg, list(goal_ids))
                r, c = (int(v) for v in pick.index)
                box = (slice(max(0, r - r_px), r + r_px + 1), slice(max(0, c - r_px), c + r_px + 1))
                box_mass = float(p[box].sum())
                xy = np.array(pixel_to_world(r, c))
                dist = np.hypot(*(centres - xy).T) if len(centres) else np.array([])
                target = goal[int(np.argmin(dist))].name if len(dist) else None
                _, reward, _, _, info = env.step(action)
                rows.append({
                    "task": task, "seed": int(seed), "selector": name, "tau_px": float(tau_px), "pixel": (r, c),
                    "on": _landing(int(seg[r, c]), goal_ids, env.world.bodies),
                    "target": target, "offset_mm": float(1000 * dist.min()) if len(dist) else None,
                    "box_goal_pixels": float(on_goal[box].mean()),
                    "box_goal_mass": float((p[box] * on_goal[box]).sum() / box_mass) if box_mass > 0 else 0.0,
                    "box_mass": box_mass, "goal_mass": float(p[on_goal].sum()),
                    "outcome": str(info["outcome"].value), "reward": float(reward)})
    return rows
