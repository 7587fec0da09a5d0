"""Stages 3-5, evaluation: the τ sweep on the validation seeds reserved for sweeps, the choice of
τ, and which seeds a store completes."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ...evaluate import EpisodeStore, evaluate, greedy, summarize
from ...evaluate.decoding import check_neighbourhood
from .family import StudyFamily, sweep_method

# -- 3.-5. evaluation -------------------------------------------------------------------------

def sweep(family: StudyFamily, factory: Callable[[], Any], tasks: Sequence[str], seeds: Sequence[int],
          temperatures: dict[str, dict[str, float]], store: EpisodeStore | str | os.PathLike[str],
          taus: Sequence[float] | None = None, workers: int | None = None, progress: bool = True,
          ) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """Validation τ sweep: {variant: chosen τ} (the best mean of the family's metric over
    ``tasks``; fixed arms keep their τ and are not run) and rows (variant, τ, task, reward,
    success, SE)."""
    from ...sim import splits

    taus = family.taus if taus is None else tuple(taus)
    reserved = splits.VALIDATION_RANGES["sweep"]
    bad = [s for s in seeds if int(s) not in reserved]
    if bad:
        raise ValueError(f"the τ sweep runs on the validation seeds reserved for sweeps ({reserved.start}–"
                         f"{reserved.stop - 1}) only; got {bad[:5]}")
    methods = [greedy()] + [replace(family.ua_method(v.name, t), name=sweep_method(v.name, t))
                            for v in family.swept_variants for t in taus]
    if family.sweep_fixed_arms:
        methods += [replace(family.ua_method(v.name, v.fixed_tau), name=sweep_method(v.name, v.fixed_tau))
                    for v in family.variants if not v.swept]
    for method in methods:  # before any episode: a one-cell τ would sweep greedy under another name
        for head, grid in family.grids.items():
            check_neighbourhood(method, head, grid)
    records = evaluate(factory, list(tasks), methods, list(seeds), store, temperatures=temperatures,
                       workers=workers, progress=progress, **family.engine_options)
    rows = summarize(records, bootstrap=False)
    return choose_taus(family, rows, taus), rows


def sweep_method_names(family: StudyFamily, taus: Sequence[float]) -> list[str]:
    """The method names of a τ sweep: greedy and ``variant@τ`` of each swept variant (and of
    each fixed arm at its τ when the family sweeps them too)."""
    fixed = [sweep_method(v.name, v.fixed_tau) for v in family.variants if not v.swept] \
        if family.sweep_fixed_arms else []
    return ["greedy"] + [sweep_method(v.name, t) for v in family.swept_variants for t in taus] + fixed


def choose_taus(family: StudyFamily, rows: Sequence[Mapping[str, Any]], taus: Sequence[float]) -> dict[str, float]:
    """τ of every variant from a sweep's summary ``rows``: for each swept variant the τ with the
    best mean of the family's metric over the rows' tasks (ties → the smaller τ), the fixed arms
    at their own τ."""
    chosen = {}
    for v in family.swept_variants:
        means = {t: np.mean([r[family.metric] for r in rows if r["method"] == sweep_method(v.name, t)]) for t in taus}
        chosen[v.name] = float(max(taus, key=lambda t: (means[t], -t)))  # ties → smaller τ
    return family.final_taus(chosen)


def completed_seeds(store: EpisodeStore, tasks: Sequence[str], method_names: Sequence[str],
                    seeds: Sequence[int], checkpoint_hash: str | None = None,
                    config_ids: Mapping[tuple[str, str], str] | None = None) -> list[int]:
    """The longest prefix of ``seeds`` for which every (task, method) episode is stored (of the
    head with ``checkpoint_hash`` when given: a store may hold episodes of several heads; of the
    configuration ``config_ids[(task, method)]`` when given: an episode stored under another
    configuration — other temperatures, τ, precision or simulator — does not count)."""
    have = {(r["task"], int(r["seed"]), r["method"]) for r in store.records()
            if (checkpoint_hash is None or r.get("checkpoint_hash") == checkpoint_hash)
            and (config_ids is None or config_ids.get((r["task"], r["method"])) == r.get("config_id"))}
    out = []
    for s in seeds:
        if not all((t, int(s), m) in have for t in tasks for m in method_names):
            break
        out.append(int(s))
    return out


def sweep_paired_sd(validation_records: Sequence[Mapping[str, Any]], taus: Mapping[str, float],
                    seeds: Sequence[int] | None, variant: str, tasks: Sequence[str]) -> dict[str, Any]:
    """Standard deviation of the paired reward difference (``variant`` at its chosen τ − greedy)
    per task and of the per-seed mean over ``tasks`` (``four_task_sd``: the name the
    first, four-task study gave it), on the sweep's validation ``seeds`` (default:
    every seed the records hold)."""
    name = sweep_method(variant, taus[variant])
    keep = None if seeds is None else {int(s) for s in seeds}
    by = {(r["task"], r["method"], int(r["seed"])): float(r["reward"]) for r in validation_records
          if keep is None or int(r["seed"]) in keep}
    diffs: dict[str, dict[int, float]] = {}
    for t in tasks:
        seeds = sorted(s for (task, m, s) in by if task == t and m == "greedy" and (t, name, s) in by)
        diffs[t] = {s: by[(t, name, s)] - by[(t, "greedy", s)] for s in seeds}
    common = sorted(set.intersection(*(set(d) for d in diffs.values())))
    if len(common) < 2:
        raise ValueError(f"the sweep records hold fewer than two seeds of {name} and greedy on every main task")
    mean_diff = np.array([np.mean([diffs[t][s] for t in tasks]) for s in common])
    return {"method": name, "n_seeds": len(common),
            "per_task_sd": {t: float(np.std(list(d.values()), ddof=1)) for t, d in diffs.items()},
            "four_task_sd": float(np.std(mean_diff, ddof=1))}
