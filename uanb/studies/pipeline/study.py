"""A head family's study in one run directory (:class:`Study`): every stage cached or resumable
there."""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ...artifacts import write_atomic
from ...calibration import (
    CalibrationStore,
    PolicyCalibration,
    expected_calibration_error,
)
from ...evaluate import EpisodeStore, evaluate, greedy
from .family import ECE_BINS, SIZE_SUBSETS, StudyFamily, default_run_dir, gain_rows, save_json, size_gain_method
from .fitting import calibration_rows, fit, fits_view
from .heldout import heldout_metrics, heldout_nll, heldout_table, reliability
from .spooling import HeadData, collect, spooled_seeds
from .sweeps import completed_seeds, sweep

TARGET_KIND_FILE = "calibration_target.txt"
INFERENCE_FILE = "inference.txt"


def _recorded_setting(path: Path, value: str) -> str | None:
    """The setting a run directory recorded in ``path``; None when it recorded none yet, and
    then ``value`` (if any) is recorded. The guards below refuse a run directory's second
    setting: its spools, fits and held-out caches are keyed by checkpoint alone."""
    if path.is_file():
        return path.read_text().strip()
    if value:
        write_atomic(path, value + "\n")
    return None


def check_target_kind(run_dir: Path, kind: str) -> None:
    """One kind of calibration target per run directory: the first policy with a kind records
    it in :data:`TARGET_KIND_FILE`; a policy of another kind is refused (ValueError)."""
    stored = _recorded_setting(Path(run_dir) / TARGET_KIND_FILE, kind)
    if stored is not None and stored != kind:
        raise ValueError(f"{run_dir} holds a study calibrated against {stored!r} targets; this policy uses "
                         f"{kind or 'index'!r} ones: give each kind its own run directory")


def check_inference(run_dir: Path, inference: str) -> None:
    """One inference precision per run directory (episodes are keyed by it, the caches are not):
    the first policy records its ``inference`` ("fp32" or "bf16") in :data:`INFERENCE_FILE`; a
    policy of another precision is refused (ValueError). Caches from before the precision was
    recorded are reused with a warning each time (the committed CLIPort- and PerAct-style heads
    ran in bf16 then)."""
    run_dir = Path(run_dir)
    if not inference:
        return
    if not (run_dir / INFERENCE_FILE).is_file() and (
            (run_dir / "calibration.json").is_file() or (run_dir / "calibration").is_dir()):
        warnings.warn(f"{run_dir} holds calibration caches from before the head's precision was recorded "
                      f"({INFERENCE_FILE}); they are reused as they were made (bf16 for the committed CLIPort- "
                      f"and PerAct-style heads) while the head now runs in {inference}: delete "
                      f"{run_dir / 'calibration'} and calibration.json there to refit them", stacklevel=3)
        return
    stored = _recorded_setting(run_dir / INFERENCE_FILE, inference)
    if stored is not None and stored != inference:
        raise ValueError(f"{run_dir} holds a study whose head ran in {stored}; this policy runs in {inference}: "
                         "give each precision its own run directory")


class Study:
    """One head family's study in one run directory; every stage is cached or resumable.

    ``run_dir`` holds the spooled calibration logits, ``calibration.json``, the validation store
    (τ sweeps, calibration-set-size study) and the test store; quick and paper modes use
    different run directories.
    """

    def __init__(self, family: StudyFamily, run_dir: str | os.PathLike[str] | None = None,
                 weights: str | None = None, workers: int | None = None, bf16: bool | None = None,
                 progress: bool = True) -> None:
        self.family = family
        self.run_dir = Path(run_dir or default_run_dir(family.name))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.weights = weights or family.default_weights
        self.workers, self.bf16, self.progress = workers, bf16, progress
        self._policy = None

    @property
    def policy(self):
        if self._policy is None:
            self._policy = self.factory()
            check_target_kind(self.run_dir, str(getattr(self._policy, "calibration_target", "")))
            check_inference(self.run_dir, str(getattr(self._policy, "inference", "")))
        return self._policy

    @property
    def factory(self) -> Callable[[], Any]:
        return self.family.policy_factory(self.weights, self.bf16)

    @property
    def calibration_store(self) -> CalibrationStore:
        return CalibrationStore(self.run_dir / "calibration.json")

    def calibration_data(self, task: str, n_demos: int, split: str = "calibration", start: int = 0
                         ) -> dict[str, HeadData]:
        """Every head's spooled logits over ``n_demos`` demonstrations of ``split`` from its
        ``start``-th seed (:func:`~uanb.studies.pipeline.spooling.collect`)."""
        return collect(self.policy, self.family, task, n_demos, split, self.run_dir, self.progress, start)

    def calibrations(self, tasks: Sequence[str], pool: int, n_demos: int) -> dict[str, PolicyCalibration]:
        """{task: calibration} fitted on the first ``n_demos`` of the ``pool`` spooled calibration
        demonstrations (see :meth:`calibrations_of`)."""
        return {task: self.calibrations_of(task, pool, (n_demos,))[n_demos] for task in tasks}

    def calibrations_of(self, task: str, pool: int, sizes: Sequence[int],
                        data: Mapping[str, HeadData] | None = None) -> dict[int, PolicyCalibration]:
        """{n: calibration of ``task`` on the first n of ``pool`` demonstrations} for each n of
        ``sizes``, read from ``calibration.json`` or fitted and stored there (the first n of a
        larger pool are the same demonstrations, so a fit is keyed by its size alone); ``data``:
        the pool's spooled logits when the caller holds them already."""
        store, checkpoint = self.calibration_store, self.policy.checkpoint_hash
        out: dict[int, PolicyCalibration] = {}
        seeds: list[int] = []
        for n in sizes:
            if n > pool:
                raise ValueError(f"cannot fit on {n} demonstrations of a pool of {pool}")
            cal = store.get(checkpoint, task, n)
            if cal is None:
                if data is None:
                    data = self.calibration_data(task, pool)
                if not seeds:
                    seeds = spooled_seeds(self.policy, task, "calibration", pool, self.run_dir)
                cal = fit(data, None if n >= pool else n, shared=self.family.shared_temperature,
                          event_ndim=self.family.event_ndim, checkpoint_hash=checkpoint, task=task, n_demos=n,
                          seeds=seeds[:n])
                store.put(cal)
            out[n] = cal
        return out

    def temperatures(self, tasks: Sequence[str], n_demos: int) -> tuple[dict[str, dict[str, float]],
                                                                         dict[str, dict[str, Any]]]:
        """{task: {head: T}} fitted on the first ``n_demos`` calibration demonstrations, and the fits."""
        return self.temperatures_from(tasks, n_demos, n_demos)

    def temperatures_from(self, tasks: Sequence[str], pool: int, n_demos: int
                          ) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, Any]]]:
        """{task: {head: T}} and {task: fits_view} on the first ``n_demos`` of ``pool`` demonstrations."""
        cals = self.calibrations(tasks, pool, n_demos)
        return ({t: dict(c.temperatures_) for t, c in cals.items()},
                {t: fits_view(c) for t, c in cals.items()})

    def calibration_table(self, tasks: Sequence[str], n_demos: int
                          ) -> tuple[list[dict[str, Any]], dict[tuple[str, str, str, str], Any]]:
        """Per task, head, event and T: ECE (15 equal-width bins), accuracy, confidence, NLL."""
        cals = self.calibrations(tasks, n_demos, n_demos)
        rows, pairs = [], {}
        for task in tasks:
            r, p = calibration_rows(task, self.calibration_data(task, n_demos), cals[task], self.family)
            rows += r
            pairs.update({(task, *k): v for k, v in p.items()})
        return rows, pairs

    def size_study(self, tasks: Sequence[str], sizes: Sequence[int], n_holdout: int,
                   subsets: int = SIZE_SUBSETS) -> list[dict[str, Any]]:
        """ECE and NLL on held-out validation demonstrations with T fitted on n calibration demos,
        for each n on up to ``subsets`` disjoint subsets of the pool of max(sizes) demonstrations
        (demos k·n … (k+1)·n − 1, subset k = 0 being the first n), so the spread of a size is
        seen; cached in the run directory under its arguments."""
        radius = self.family.reliability_radius
        cache = self.run_dir / (f"size_study-{self.policy.checkpoint_hash[:16]}-{'-'.join(map(str, sizes))}"
                                f"-holdout{n_holdout}-{radius:g}-subsets{subsets}.json")
        if cache.is_file():
            cached = json.loads(cache.read_text())
            if cached["tasks"] == list(tasks):
                return cached["rows"]
        rows = []
        n_max = max(sizes)
        for task in tasks:
            data = self.calibration_data(task, n_max)  # the pool, read once for every size and subset
            cals = self.calibrations_of(task, n_max, sizes, data)
            held = self.calibration_data(task, n_holdout, split="holdout")
            for n in sizes:
                for k in range(max(1, min(subsets, n_max // n))):
                    if k == 0:
                        cal = cals[n]
                    else:
                        cal = fit({h: d.demos(k * n, n) for h, d in data.items()},
                                  shared=self.family.shared_temperature, event_ndim=self.family.event_ndim)
                    for h in self.family.heads:
                        t = cal.temperature(h)
                        nll = heldout_nll(held[h], t, self.family.grids[h])
                        rel = reliability(held[h], self.family.grids[h], t, self.family.tau_to_grid(radius))
                        for event, (c, kk) in rel.items():
                            rows.append({"task": task, "head": h, "n_demos": int(n), "subset": k, "T": t,
                                         "event": event, "ece": expected_calibration_error(c, kk, n_bins=ECE_BINS),
                                         "heldout_nll": nll, "heldout_rows": int(len(held[h].targets))})
        save_json(cache, {"tasks": list(tasks), "rows": rows})
        return rows

    def heldout_tables(self, tasks: Sequence[str], n_calibration: int, n_holdout: int
                       ) -> dict[tuple[str, str, str], dict[str, np.ndarray]]:
        """{(task, head, "T=1" | "fitted"): :func:`heldout_table`} on the first ``n_holdout``
        held-out demonstrations, T fitted on the first ``n_calibration`` calibration ones
        (cached per task in the run directory)."""
        radius = self.family.tau_to_grid(self.family.reliability_radius)
        out = {}
        for task in tasks:
            cache = self.run_dir / (f"heldout-{self.policy.checkpoint_hash[:16]}-{task}-cal{n_calibration}-"
                                    f"holdout{n_holdout}-{self.family.reliability_radius:g}.npz")
            if not cache.is_file():
                cal = self.calibrations(tasks=[task], pool=n_calibration, n_demos=n_calibration)[task]
                held = self.calibration_data(task, n_holdout, split="holdout")
                arrays = {}
                for h in self.family.heads:
                    for label, t in (("T=1", 1.0), ("fitted", cal.temperature(h))):
                        for name, v in heldout_table(held[h], self.family.grids[h], t, radius).items():
                            arrays[f"{h}|{label}|{name}"] = v
                private = cache.with_name(f".{os.getpid()}.{cache.name}")
                np.savez(private, **arrays)
                os.replace(private, cache)
            with np.load(cache) as z:
                for key in z.files:
                    h, label, name = key.split("|")
                    out.setdefault((task, h, label), {})[name] = z[key]
        return out

    def heldout_rows(self, tasks: Sequence[str], n_calibration: int, n_holdout: int) -> list[dict[str, Any]]:
        """Held-out NLL, Brier and ECE of both events with bootstrap intervals
        (:func:`heldout_metrics`) per task, head and T (1 or fitted)."""
        return [{"task": t, "head": h, "temperature": label, **heldout_metrics(table)}
                for (t, h, label), table in self.heldout_tables(tasks, n_calibration, n_holdout).items()]

    def expert_rows(self, tasks: Sequence[str], n_seeds: int) -> list[dict[str, Any]]:
        """The scripted expert's mean reward and success on the first ``n_seeds`` sweep seeds of
        each task (the seeds greedy's validation score is measured on; cached in the run directory)."""
        from ...sim import demos, registry
        from ...sim.rlbench import demos as rlbench_demos
        from ...sim.splits import SPLITS, VALIDATION_RANGES

        cache = self.run_dir / f"expert-{n_seeds}.json"
        done = {r["task"]: r for r in (json.loads(cache.read_text()) if cache.is_file() else [])}
        missing = [t for t in tasks if t not in done]
        if missing:
            start = VALIDATION_RANGES["sweep"].start - SPLITS["validation"].start  # the sweep's seeds
            for family, run in ((False, demos.expert_success), (True, rlbench_demos.expert_success)):
                names = [t for t in missing if registry.is_rlbench(t) == family]
                if names:
                    done.update({r["task"]: r for r in run(names, "validation", n_seeds, start=start)})
            save_json(cache, list(done.values()))
        return [done[t] for t in tasks]

    def validation_store(self) -> EpisodeStore:
        return EpisodeStore(self.run_dir / "validation.jsonl")

    def test_store(self) -> EpisodeStore:
        return EpisodeStore(self.run_dir / "test.jsonl")

    def sweep(self, tasks: Sequence[str], n_seeds: int, temperatures: dict[str, dict[str, float]],
              taus: Sequence[float] | None = None) -> tuple[dict[str, float], list[dict[str, Any]]]:
        """The τ sweep on the first ``n_seeds`` sweep seeds (chosen τ saved in ``taus.json``)."""
        from ...sim import splits

        chosen, rows = sweep(self.family, self.factory, tasks, splits.validation_seeds("sweep", n_seeds),
                             temperatures, self.validation_store(), taus, self.workers, self.progress)
        save_json(self.run_dir / "taus.json", {"chosen": chosen, "rows": rows, "tasks": list(tasks),
                                               "validation_seeds": n_seeds})
        return chosen, rows

    def greedy_episodes(self, tasks: Sequence[str], n_seeds: int, temperatures: dict[str, dict[str, float]]
                        ) -> list[dict[str, Any]]:
        """Greedy's episodes on the first ``n_seeds`` sweep seeds of ``tasks`` (validation store):
        qualitative cases, and the keyframe heads' real-policy check (which decides the test's
        tasks only for a weak head); greedy has no τ, so no τ choice reads them."""
        from ...sim import splits

        return evaluate(self.factory, list(tasks), [greedy()], splits.validation_seeds("sweep", n_seeds),
                        self.validation_store(), temperatures=temperatures, workers=self.workers,
                        progress=self.progress, **self.family.engine_options)

    def size_gain(self, tasks: Sequence[str], sizes: Sequence[int], n_seeds: int, tau: float,
                  variant: str | None = None) -> list[dict[str, Any]]:
        """Validation reward of ``variant`` (default: the family's primary one) with T fitted on n
        demos, for each n (methods named :func:`size_gain_method`), and greedy's."""
        from ...sim import splits

        variant = variant or self.family.primary_variant
        seeds = splits.validation_seeds("sweep", n_seeds)
        rows = []
        for n in sizes:
            temps, _ = self.temperatures_from(tasks, max(sizes), n)
            method = replace(self.family.ua_method(variant, tau), name=size_gain_method(variant, tau, n))
            records = evaluate(self.factory, list(tasks), [greedy(), method], seeds,
                               self.validation_store(), temperatures=temps, workers=self.workers,
                               progress=self.progress, **self.family.engine_options)
            rows += gain_rows(n, records)
        return rows

    def test_plan(self, tasks: Sequence[str], n_episodes: int, taus: Mapping[str, float],
                  temperatures: Mapping[str, Mapping[str, float]], split: str = "test",
                  first_seed: int | None = None) -> dict[str, Any]:
        """The plan of a test run (:func:`uanb.studies.preregistration.make_plan`): this head's
        checkpoint, the simulator version, ``temperatures`` of ``tasks``, the final methods with
        their τ, and ``n_episodes`` seeds of ``split`` for every task: from ``first_seed`` (the
        study's own range, :data:`uanb.sim.splits.TEST_RANGES`), or the split's first when None."""
        from ...sim import SIM_VERSION
        from ..preregistration import make_plan

        seeds = _test_seeds(split, n_episodes, first_seed)
        return make_plan(self.policy.checkpoint_hash, self.family.sim_version or SIM_VERSION,
                         {t: temperatures.get(t, {}) for t in tasks},
                         [m.to_dict() for m in self.family.final_methods(taus)], {t: seeds for t in tasks},
                         inference=str(getattr(self.policy, "inference", "")))

    def test(self, tasks: Sequence[str], n_episodes: int, taus: dict[str, float],
             temperatures: dict[str, dict[str, float]], run_missing: bool = True,
             split: str = "development", preregistration: str | os.PathLike[str] | None = None,
             first_seed: int | None = None, preregistration_part: str | None = None) -> list[dict[str, Any]]:
        """Records of the final methods on the first ``n_episodes`` seeds of ``split``
        (``splits.reported_split(mode)``: development for quick runs, test for paper mode);
        ``run_missing=False`` only reads the store (the longest complete seed-major prefix).

        Before a test-split episode runs, the committed ``preregistration`` file (default: the
        family's) must match the checkpoint, simulator, temperatures, methods with τ and seeds
        (:func:`uanb.studies.preregistration.require_preregistered`; ``preregistration_part``: this
        run's part of a multi-part file)."""
        from ..preregistration import require_preregistered

        if split not in ("development", "test"):
            raise ValueError(f"the test stage runs on development or test seeds, not {split!r}")
        seeds = _test_seeds(split, n_episodes, first_seed)
        methods = self.family.final_methods(taus)
        registration = None
        if split == "test":  # reading test records needs the committed plan as much as running them
            registration = require_preregistered(preregistration or self.family.preregistration,
                                                 self.test_plan(tasks, n_episodes, taus, temperatures, split,
                                                                first_seed), preregistration_part)
        if not run_missing:
            from ...evaluate.engine import config_ids

            ids = config_ids(self.policy, tasks, methods, temperatures)
            seeds = completed_seeds(self.test_store(), tasks, [m.name for m in methods], seeds,
                                    self.policy.checkpoint_hash, ids)
            if not seeds:
                raise RuntimeError(f"no complete test seed in {self.test_store().path}; run the test step first")
        return evaluate(self.factory, list(tasks), methods, seeds, self.test_store(),
                        temperatures=temperatures, workers=self.workers, progress=self.progress,
                        registration=registration, read_only=not run_missing, **self.family.engine_options)


def _test_seeds(split: str, n_episodes: int, first_seed: int | None) -> list[int]:
    """``n_episodes`` seeds of ``split`` from ``first_seed`` (its first seed when None)."""
    from ...sim import splits

    return splits.seeds(split, n_episodes) if first_seed is None else splits.seed_range(split, first_seed, n_episodes)
