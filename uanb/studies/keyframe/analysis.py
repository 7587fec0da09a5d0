"""The PerAct-style study's own analyses: which keyframe of a failed episode went wrong and how,
how far UA moves the translation, and the paper's claim 5 (gain against maximum entropy).

They read engine or expanded compact records: each step's ``diagnostics`` hold the chosen
keyframe's errors against the expert's next keyframe (:meth:`uanb.heads.peract.PerActPolicy.diagnose`),
``outcome`` the motion's status, and ``heads`` each head's chosen and greedy cell and entropy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...evaluate.statistics import spearman_with_interval
from ...sim.rlbench.geometry import VOXEL_SIZE

#: a keyframe's translation counts as wrong beyond this distance from the expert's (m): one
#: voxel's half-diagonal (what snapping to the 2 cm grid alone can cost) plus 1 cm
TRANSLATION_TOLERANCE = float(np.sqrt(3) * VOXEL_SIZE / 2 + 0.01)
#: and its rotation beyond this many 5° bins on some axis
ROTATION_TOLERANCE_BINS = 1
FAILURE_KINDS = ("motion", "translation", "rotation", "gripper", "collision", "no keyframe off")


def keyframe_fault(step: Mapping[str, Any]) -> str | None:
    """What is wrong with one keyframe, in :data:`FAILURE_KINDS` order of precedence: its motion
    ended early (blocked, unreachable, timeout), its translation or rotation is off the
    expert's, or its gripper or collision choice differs; None when it matches the expert's."""
    d = step.get("diagnostics") or {}
    if step.get("outcome") in ("blocked", "unreachable", "timeout"):
        return "motion"
    if "translation_error_m" not in d:
        return None
    if d["translation_error_m"] > TRANSLATION_TOLERANCE:
        return "translation"
    if d["rotation_error_bins"] > ROTATION_TOLERANCE_BINS:
        return "rotation"
    if not d["gripper_match"]:
        return "gripper"
    if not d["collision_match"]:
        return "collision"
    return None


def failed_keyframes(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per failed episode: the first keyframe that went wrong (its index and kind; kind
    ``"no keyframe off"`` when every keyframe was within tolerance of the expert's) and that
    keyframe's translation error (m)."""
    rows = []
    for r in records:
        if r["success"]:
            continue
        first, kind, err = None, "no keyframe off", None
        for k, s in enumerate(r["step_records"]):
            fault = keyframe_fault(s)
            if fault is not None:
                first, kind = k, fault
                err = (s.get("diagnostics") or {}).get("translation_error_m")
                break
        rows.append({"task": r["task"], "method": r["method"], "seed": int(r["seed"]), "keyframe": first,
                     "kind": kind, "translation_error_m": err})
    return rows


def failure_table(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (task, method): episodes, failures, and failures by the kind of their first wrong keyframe."""
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for r in records:
        row = out.setdefault((r["task"], r["method"]), {"task": r["task"], "method": r["method"], "episodes": 0,
                                                          "failures": 0, **{k: 0 for k in FAILURE_KINDS}})
        row["episodes"] += 1
    for f in failed_keyframes(records):
        row = out[(f["task"], f["method"])]
        row["failures"] += 1
        row[f["kind"]] += 1
    return [out[k] for k in sorted(out)]


def translation_shift(records: Sequence[Mapping[str, Any]], head: str = "translation"
                      ) -> dict[tuple[str, str], np.ndarray]:
    """{(task, method): per keyframe, how far the chosen voxel lies from the greedy argmax (m)}."""
    out: dict[tuple[str, str], list[float]] = {}
    for r in records:
        for s in r["step_records"]:
            for h in s.get("heads", []):
                if h["head"] == head:
                    d = np.subtract(h["index"], h.get("greedy_index", h.get("greedy")))
                    out.setdefault((r["task"], r["method"]), []).append(float(np.linalg.norm(d) * VOXEL_SIZE))
    return {k: np.array(v) for k, v in out.items()}


def max_entropy(records: Sequence[Mapping[str, Any]], method: str = "greedy", head: str = "translation"
                ) -> dict[str, float]:
    """{task: the largest entropy (nats) of ``head`` over every keyframe of ``method``'s episodes}
    (the paper's per-task maximum translation entropy; at T = 1 for greedy)."""
    out: dict[str, float] = {}
    for r in records:
        if r["method"] != method:
            continue
        for s in r["step_records"]:
            for h in s.get("heads", []):
                if h["head"] == head:
                    out[r["task"]] = max(out.get(r["task"], -np.inf), float(h["entropy"]))
    return out


def entropy_against_gain(records: Sequence[Mapping[str, Any]], tasks: Sequence[str], method: str,
                         base: str = "greedy", n_resamples: int = 2000, seed: int = 0, head: str = "translation",
                         value: str = "success") -> dict[str, Any]:
    """Claim 5: per task the maximum entropy of ``head`` (nats, over ``base``'s episodes) and the
    gain of ``method`` over ``base`` (the difference of the mean ``value``: success for the
    keyframe heads, reward for CLIPort's pick head), and Spearman's ρ between them with a
    percentile bootstrap interval over tasks."""
    entropy = max_entropy(records, base, head)
    success: dict[tuple[str, str], list[float]] = {}
    for r in records:
        success.setdefault((r["task"], r["method"]), []).append(float(r[value]))
    rows = [{"task": t, "max_entropy": entropy[t],
             "gain": float(np.mean(success[(t, method)]) - np.mean(success[(t, base)]))}
            for t in tasks if t in entropy and (t, method) in success and (t, base) in success]
    rho = spearman_with_interval([r["max_entropy"] for r in rows], [r["gain"] for r in rows],
                                 n_resamples=n_resamples, seed=seed) if len(rows) >= 3 else None
    return {"rows": rows, "spearman": rho}


#: the issue's bar for a real policy: greedy validation success ≥ 0.2 on at least six of PerAct's
#: tasks (≥ 50 episodes each), each below the expert's; below it, the study runs on the tasks at ≥ 0.1
REAL_POLICY = {"success": 0.2, "tasks": 6, "episodes": 50, "weak_success": 0.1}


def real_policy_check(greedy_records: Sequence[Mapping[str, Any]], expert_rows: Sequence[Mapping[str, Any]],
                      paper_tasks: Sequence[str]) -> dict[str, Any]:
    """Greedy's validation success per task (± binomial SE) beside the expert's on the same seeds,
    and the verdict: ``real`` when at least :data:`REAL_POLICY` ["tasks"] of ``paper_tasks`` reach
    the success bar on enough episodes, else ``weak``, with ``paper_tasks`` at the weak bar
    (``weak_tasks``; :func:`study_tasks` adds the tasks reported apart that reach it)."""
    from ...evaluate.summary import binomial_se

    expert = {r["task"]: r for r in expert_rows}
    by: dict[str, list[float]] = {}
    for r in greedy_records:
        if r["method"] == "greedy":
            by.setdefault(r["task"], []).append(float(r["success"]))
    rows = []
    for task in sorted(by):
        s = np.array(by[task])
        e = expert.get(task, {})
        expert_success = None if not e else float(e["success"] if "success" in e
                                                  else 1.0 - e["discarded"] / e["episodes"])
        rows.append({"task": task, "episodes": int(len(s)), "success": float(s.mean()), "success_se": binomial_se(s),
                     "expert_success": expert_success, "paper_task": task in paper_tasks})
    bar = REAL_POLICY
    passing = [r["task"] for r in rows if r["paper_task"] and r["episodes"] >= bar["episodes"]
               and r["success"] >= bar["success"]
               and (r["expert_success"] is None or r["success"] < r["expert_success"])]
    weak = [r["task"] for r in rows if r["paper_task"] and r["success"] >= bar["weak_success"]]
    return {"rows": rows, "passing": passing, "verdict": "real" if len(passing) >= bar["tasks"] else "weak",
            "weak_tasks": weak}


def study_tasks(check: Mapping[str, Any], tasks: Sequence[str]) -> list[str]:
    """The tasks a keyframe head's test runs on, by its :func:`real_policy_check`: all of
    ``tasks`` for a real policy; for a weak one those where greedy's validation success reached
    the weak bar (:data:`REAL_POLICY`); ValueError when none does (the head is no policy)."""
    if check["verdict"] == "real":
        return list(tasks)
    success = {r["task"]: r["success"] for r in check["rows"]}
    kept = [t for t in tasks if success.get(t, 0.0) >= REAL_POLICY["weak_success"]]
    if not kept:
        raise ValueError(f"greedy's validation success is below {REAL_POLICY['weak_success']} on every task: "
                         "the head is no policy, and there is nothing to test")
    return kept


def claim_verdicts(paired: Sequence[Mapping[str, Any]], temperatures: Mapping[str, Mapping[str, float]],
                   held_rows: Sequence[Mapping[str, Any]], claim5: Mapping[str, Any], tasks: Sequence[str],
                   primary: str = "sparse_cal", uncalibrated: str = "sparse_T1", head: str = "translation",
                   alpha: float = 0.05, family: str = "peract") -> list[Any]:
    """The paper's claims 1, 2, 4 and 5 for a keyframe head as :class:`uanb.studies.claims.Verdict`
    objects, from the notebook's tables: ``paired`` (multi-task paired rows with method, baseline,
    paired Δ as numbers ``diff``, ``diff_se``, ``p``), the fitted temperatures, the held-out rows
    (:meth:`~uanb.studies.pipeline.Study.heldout_rows`) and :func:`entropy_against_gain`.

    1 holds when ``primary`` beats greedy over ``tasks`` at level ``alpha``; 2 (over-confident,
    calibration needed) when T > 1 on most tasks and ``primary`` beats ``uncalibrated``; 4 when
    the held-out neighbourhood ECE of ``head`` falls on most tasks with disjoint intervals; 5 when
    Spearman's ρ of maximum entropy against gain has an interval above 0. ``family``: "peract" or
    "rvt" (the two share their rules and their origin)."""
    from .. import claims as rules

    by = {(r["method"], r["baseline"]): r for r in paired}
    needed = [(primary, "greedy"), (uncalibrated, "greedy"), (primary, uncalibrated)]
    missing = [f"{m} vs {b}" for m, b in needed if (m, b) not in by]
    missing += [f"the temperature of {t}" for t in tasks if head not in temperatures.get(t, {})]
    if not tasks or missing:
        raise ValueError(f"the claims need tasks and every comparison and temperature; missing: {missing or 'tasks'}")

    def pair(method: str, base: str) -> rules.Paired:
        r = by[(method, base)]
        # three decimals, as this function printed before its rules moved to uanb.studies.claims
        return rules.Paired(float(r["diff"]), float(r["diff_se"]), float(r["p"]), r["seeds"], digits=3)

    verdicts = [
        rules.claim_1(family, pair(primary, "greedy"), primary, len(tasks), alpha),
        rules.claim_2_overconfident(family, {t: temperatures[t][head] for t in tasks}, pair(uncalibrated, "greedy"),
                                    pair(primary, uncalibrated), primary, uncalibrated, alpha),
    ]
    held = {(r["task"], r["temperature"]): r for r in held_rows if r["head"] == head and r["task"] in tasks}
    both = [t for t in tasks if (t, "T=1") in held and (t, "fitted") in held]  # both T or neither
    verdicts.append(rules.claim_4(
        family, head, tasks,
        {t: (held[(t, "T=1")]["ece_neighbourhood"], held[(t, "T=1")]["ece_neighbourhood_ci"]) for t in both},
        {t: (held[(t, "fitted")]["ece_neighbourhood"], held[(t, "fitted")]["ece_neighbourhood_ci"]) for t in both}))
    rho = claim5.get("spearman")
    interval = None if rho is None else (rho["ci_low"], rho["ci_high"])
    verdicts.append(rules.claim_5(family, None if rho is None else rho["rho"], interval, len(claim5.get("rows", ()))))
    return verdicts


def claims(paired: Sequence[Mapping[str, Any]], temperatures: Mapping[str, Mapping[str, float]],
           held_rows: Sequence[Mapping[str, Any]], claim5: Mapping[str, Any], tasks: Sequence[str],
           primary: str = "sparse_cal", uncalibrated: str = "sparse_T1", head: str = "translation",
           alpha: float = 0.05) -> dict[str, dict[str, str]]:
    """The paper's claims 1, 2, 4 and 5 for a keyframe head, each {"verdict", "evidence"}
    (:func:`claim_verdicts`, as the notebooks print them)."""
    verdicts = claim_verdicts(paired, temperatures, held_rows, claim5, tasks, primary, uncalibrated, head, alpha)
    return {v.claim: {"verdict": v.verdict, "evidence": v.evidence} for v in verdicts}


ONE_VOXEL = "one-voxel neighbourhood"


def arm_labels(family: Any, taus: Mapping[str, float], head: str = "translation") -> dict[str, str]:
    """{method: how tables name it}: a UA arm whose τ makes its ``head`` neighbourhood the voxel
    alone (:func:`uanb.geometry.check_not_one_cell`: greedy by construction) is named
    "<method> (one-voxel neighbourhood)", every other method by its name."""
    from ...geometry import OneCellNeighbourhoodError, check_not_one_cell

    grid = family.grids[head]
    grid = getattr(grid, "candidates", grid)  # a multi-view head's 3-D candidates
    out = {"greedy": "greedy"}
    for m in family.final_methods(taus)[1:]:
        label = m.name
        if m.selector in ("ua", "sparse") and m.tau:
            try:
                check_not_one_cell(grid, float(m.tau), bool(m.closed) and m.selector == "ua")
            except OneCellNeighbourhoodError:
                label = f"{m.name} ({ONE_VOXEL})"
        out[m.name] = label
    return out
