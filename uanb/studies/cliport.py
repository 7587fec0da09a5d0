"""The CLIPort-style head's study: per-task calibration, τ sweeps, Table II, the mechanism.

The steps, each resumable and cached under one run directory:

1. :func:`collect` — expert demonstrations of a split (calibration for temperatures), each
   step's pick logits (320 × 160) and place logits (36 × 320 × 160, around the *expert's* pick
   pixel) with the expert's flat indices; spooled to ``.npy`` (place as float16) per task.
2. :func:`fit` — one temperature for pick and one for place per task (exact NLL fit), from
   the first ``n`` demonstrations; :func:`reliability` — (confidence, correct) pairs for the
   exact-pixel event and for the neighbourhood event (expert within r of the argmax; the
   confidence is the calibrated mass within r), at any T.
3. :func:`sweep` — the validation seeds reserved for sweeps only: every method variant gets its own τ (shared by
   the tasks, scored by the mean validation reward over them).
4. :meth:`CLIPortStudy.test` (development seeds, or test seeds after a committed
   pre-registration): the final methods, paired, seed-major, resumable.

τ is the half-width of an L∞ box in pixels, closed (|Δrow|, |Δcol| ≤ τ): τ = 5 is the
authors' 11 × 11 window (±1.6 cm); their sweep {5, 11, 15, 21} px windows is τ ∈ {2, 5, 7, 10}.
On the place head the box is per rotation (the 10° rotation spacing exceeds every τ).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..artifacts import repo_root, to_jsonable, write_atomic
from ..calibration import (apply_temperature, expected_calibration_error, fit_temperature,
                           neighbourhood_pairs, nll_profile, top_label_pairs)
from ..calibration.neighbourhood import mass_within
from ..evaluate import EpisodeStore, Method, evaluate, greedy, summarize, ua
from ..evaluate.decoding import Decoder, HeadChoice
from ..sim.camera import PICK_GRID, PIXEL_SIZE, PLACE_GRID
from ..sim.registry import PAPER_TASKS

MAIN_TASKS: tuple[str, ...] = PAPER_TASKS[:4]
DISTRACTOR_TASKS: tuple[str, ...] = PAPER_TASKS[4:]
#: each distractor task and the task it adds distractors to
DISTRACTOR_BASE: dict[str, str] = {t: t.removesuffix("-diff-sizes") for t in DISTRACTOR_TASKS}
TAUS_PX: tuple[int, ...] = (2, 5, 7, 10)  # windows of 5, 11, 15, 21 pixels
#: the four UA variants: (name, calibrated, heads)
VARIANTS: tuple[tuple[str, bool, tuple[str, ...]], ...] = (
    ("ua_pick_T1", False, ("pick",)),
    ("ua_pick_cal", True, ("pick",)),
    ("ua_both_T1", False, ("pick", "place")),
    ("ua_both_cal", True, ("pick", "place")),
)
HEADS = ("pick", "place")
ECE_BINS = 15


def default_run_dir() -> Path:
    return Path(os.environ.get("UANB_RUNS", repo_root() / "runs")) / "cliport"


def tau_metres(tau_px: float) -> float:
    return float(tau_px) * PIXEL_SIZE


def ua_method(variant: str, tau_px: float, name: str | None = None) -> Method:
    """The UA method ``variant`` (see :data:`VARIANTS`) with an L∞ box of half-width τ pixels."""
    spec = {v[0]: v for v in VARIANTS}
    if variant not in spec:
        raise ValueError(f"unknown variant {variant!r}; variants: {sorted(spec)}")
    _, calibrated, heads = spec[variant]
    return ua(tau_metres(tau_px), calibrated=calibrated, heads=heads, metric="linf", closed=True,
              name=name or variant)


def final_methods(taus: dict[str, float]) -> list[Method]:
    """Greedy and each variant at its chosen τ (pixels)."""
    return [greedy()] + [ua_method(v, taus[v]) for v, _, _ in VARIANTS]


# -- 1. calibration data ----------------------------------------------------------------------

@dataclass
class HeadData:
    """One head's spooled logits (memmap) and the expert's flat indices, with the demo of each row."""

    logits: np.ndarray
    targets: np.ndarray
    demo: np.ndarray  # index of the demonstration (0 = first seed) of each row

    def first(self, n_demos: int | None) -> "HeadData":
        if n_demos is None:
            return self
        m = self.demo < n_demos
        k = int(m.sum())  # rows are in demonstration order
        return HeadData(self.logits[:k], self.targets[:k], self.demo[:k])


def _collect_dir(run_dir: Path, checkpoint_hash: str, task: str, split: str, n: int) -> Path:
    return run_dir / "calibration" / checkpoint_hash[:16] / f"{task}--{split}-{n}"


def collect(policy: Any, task: str, n_demos: int, split: str = "calibration",
            run_dir: Path | None = None, progress: bool = True) -> dict[str, HeadData]:
    """Spool both heads' logits over the first ``n_demos`` successful expert demonstrations
    (:func:`uanb.sim.demos.expert_episodes` on consecutive seeds of ``split``; ``"holdout"``:
    the validation seeds reserved for held-out calibration metrics)."""
    from ..sim import splits
    from ..sim.demos import expert_episodes, seed_budget, tries_for

    run_dir = Path(run_dir or default_run_dir())
    out = _collect_dir(run_dir, policy.checkpoint_hash, task, split, n_demos)
    if not (out / "meta.json").is_file():
        out.mkdir(parents=True, exist_ok=True)
        pick, targets, demo, rows_place = [], {h: [] for h in HEADS}, [], []
        tries = (splits.validation_seeds("holdout", tries_for(n_demos)) if split == "holdout"
                 else seed_budget(split, n_demos))
        run = expert_episodes(task, seeds=tries, n=n_demos, record=policy.calibration_logits,
                              begin=lambda seed: policy.begin_episode(task, seed))
        for episode in run:
            for s in (step.record for step in episode.steps):
                pick.append(np.asarray(s["pick"][0], dtype=np.float32))
                rows_place.append(np.asarray(s["place"][0], dtype=np.float16))
                for h in HEADS:
                    targets[h].append(int(s[h][1]))
                demo.append(len(run.kept) - 1)
            del episode  # its full-precision place maps, before the expert plays the next seed
            if progress:
                print(f"\r{task}: {len(run.kept)}/{n_demos} calibration demonstrations", end="", flush=True)
        if progress:
            print(flush=True)
        # every file is written under a private name and renamed into place, so a killed run or
        # a second run spooling the same cache never leaves a truncated file behind
        private = f".{os.getpid()}.tmp"
        np.save(out / f"pick{private}.npy", np.stack(pick))
        os.replace(out / f"pick{private}.npy", out / "pick.npy")
        place = np.lib.format.open_memmap(out / f"place{private}.npy", mode="w+", dtype=np.float16,
                                          shape=(len(rows_place), *PLACE_GRID.shape))
        for i, r in enumerate(rows_place):
            place[i] = r
        place.flush()
        del place
        os.replace(out / f"place{private}.npy", out / "place.npy")
        np.savez(out / f"targets{private}.npz", pick=np.array(targets["pick"]),
                 place=np.array(targets["place"]), demo=np.array(demo))
        os.replace(out / f"targets{private}.npz", out / "targets.npz")
        write_atomic(out / "meta.json", json.dumps({"task": task, "split": split, "seeds": run.kept,
                                                   "discarded": run.discarded, "rows": len(demo)}) + "\n")
    t = np.load(out / "targets.npz")
    return {h: HeadData(np.load(out / f"{h}.npy", mmap_mode="r"), t[h], t["demo"]) for h in HEADS}


# -- 2. temperatures and reliability ------------------------------------------------------------

def fit(data: dict[str, HeadData], n_demos: int | None = None) -> dict[str, Any]:
    """Per head: the fitted temperature and the mean NLL (nats) at T = 1 and at the fit."""
    out = {}
    for h, d in data.items():
        d = d.first(n_demos)
        if len(d.targets) == 0:
            raise ValueError(f"head {h!r}: no calibration rows among the first {n_demos} demonstrations")
        f = fit_temperature(d.logits, d.targets)
        out[h] = {"temperature": f.temperature, "nll_before": f.nll_before, "nll_after": f.nll_after,
                  "rows": int(len(d.targets))}
    return out


def reliability(d: HeadData, head: str, temperature: float, radius_px: float = 5.0
                ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(confidence, correct) pairs at ``temperature``: exact pixel and neighbourhood (L∞ ≤ r)."""
    grid = PICK_GRID if head == "pick" else PLACE_GRID
    exact_c, exact_k, nb_c, nb_k = [], [], [], []
    for i in range(len(d.targets)):
        p = apply_temperature(np.asarray(d.logits[i], dtype=np.float32), temperature, event_ndim=grid.ndim)
        expert = np.array(np.unravel_index(int(d.targets[i]), grid.shape))[None]
        c, k = top_label_pairs(p[None], expert)
        exact_c.append(c[0]), exact_k.append(k[0])
        c, k = neighbourhood_pairs(p[None], expert, tau_metres(radius_px), spacing=grid.spacing,
                                   metric="linf", periodic=grid.periodic, closed=True)
        nb_c.append(c[0]), nb_k.append(k[0])
    return {"exact": (np.array(exact_c), np.array(exact_k)),
            "neighbourhood": (np.array(nb_c), np.array(nb_k))}


def calibration_rows(task: str, data: dict[str, HeadData], fits: dict[str, Any],
                     radius_px: float = 5.0) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Rows (task, head, event, T, ECE, accuracy, mean confidence, NLL) before and after, and the pairs."""
    rows, pairs = [], {}
    for h, d in data.items():
        for label, t in (("T=1", 1.0), ("fitted", fits[h]["temperature"])):
            rel = reliability(d, h, t, radius_px)
            for event, (c, k) in rel.items():
                pairs[(h, label, event)] = (c, k)
                rows.append({"task": task, "head": h, "temperature": label, "T": float(t), "event": event,
                             "n": int(len(c)), "ece": expected_calibration_error(c, k, n_bins=ECE_BINS),
                             "accuracy": float(np.mean(k)), "confidence": float(np.mean(c)),
                             "nll": fits[h]["nll_before" if label == "T=1" else "nll_after"]})
    return rows, pairs


# -- 3./4. evaluation ---------------------------------------------------------------------------

def policy_factory(name: str | None = None, bf16: bool = True) -> Callable[[], Any]:
    """A picklable factory of the committed head's policy (for the engine's workers)."""
    from ..heads.pretrained import DEFAULT_CLIPORT, cliport_policy

    return partial(cliport_policy, name or DEFAULT_CLIPORT, bf16)


def sweep(factory: Callable[[], Any], tasks: Sequence[str], seeds: Sequence[int],
          temperatures: dict[str, dict[str, float]], store: EpisodeStore | str | os.PathLike[str],
          taus_px: Sequence[float] = TAUS_PX, workers: int | None = None, progress: bool = True,
          ) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """Validation τ sweep: {variant: chosen τ (px)} and rows (variant, τ, task, reward, SE)."""
    from ..sim import splits

    reserved = splits.VALIDATION_RANGES["sweep"]
    bad = [s for s in seeds if int(s) not in reserved]
    if bad:
        raise ValueError(f"the τ sweep runs on the validation seeds reserved for sweeps ({reserved.start}–"
                         f"{reserved.stop - 1}) only; got {bad[:5]}")
    methods = [greedy()] + [ua_method(v, t, name=f"{v}@{t:g}") for v, _, _ in VARIANTS for t in taus_px]
    records = evaluate(factory, list(tasks), methods, list(seeds), store, temperatures=temperatures,
                       workers=workers, progress=progress)
    rows = summarize(records, bootstrap=False)
    chosen = {}
    for v, _, _ in VARIANTS:
        means = {t: np.mean([r["reward"] for r in rows if r["method"] == f"{v}@{t:g}"]) for t in taus_px}
        chosen[v] = float(max(taus_px, key=lambda t: (means[t], -t)))  # ties → smaller τ
    return chosen, rows


PREREGISTRATION = Path(__file__).resolve().parents[2] / "figures" / "paper" / "04_cliport_preregistration.json"
"""The committed pre-registration of the CLIPort-style study's test-split run."""


# -- the mechanism ------------------------------------------------------------------------------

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


def save_json(path: Path, payload: Any) -> Path:
    return write_atomic(path, json.dumps(to_jsonable(payload), indent=1, sort_keys=True) + "\n")


# -- the whole study, step by step (what the notebooks and the background driver call) ----------

def completed_seeds(store: EpisodeStore, tasks: Sequence[str], method_names: Sequence[str],
                    seeds: Sequence[int], checkpoint_hash: str | None = None) -> list[int]:
    """The longest prefix of ``seeds`` for which every (task, method) episode is stored (of the
    head with ``checkpoint_hash`` when given: a store may hold episodes of several heads)."""
    have = {(r["task"], int(r["seed"]), r["method"]) for r in store.records()
            if checkpoint_hash is None or r.get("checkpoint_hash") == checkpoint_hash}
    out = []
    for s in seeds:
        if not all((t, int(s), m) in have for t in tasks for m in method_names):
            break
        out.append(int(s))
    return out


class CLIPortStudy:
    """The CLIPort-style head's study in one run directory; every step is cached or resumable.

    ``run_dir`` holds the spooled calibration logits, ``temperatures.json``, the validation
    store (τ sweeps, calibration-set-size study) and the test store; quick and paper modes use
    different run directories.
    """

    def __init__(self, run_dir: str | os.PathLike[str] | None = None, weights: str | None = None,
                 workers: int | None = None, bf16: bool = True, progress: bool = True) -> None:
        from ..heads.pretrained import DEFAULT_CLIPORT

        self.run_dir = Path(run_dir or default_run_dir())
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.weights = weights or DEFAULT_CLIPORT
        self.workers, self.bf16, self.progress = workers, bf16, progress
        self._policy = None

    @property
    def policy(self):
        if self._policy is None:
            self._policy = policy_factory(self.weights, self.bf16)()
        return self._policy

    @property
    def factory(self) -> Callable[[], Any]:
        return policy_factory(self.weights, self.bf16)

    def calibration_data(self, task: str, n_demos: int, split: str = "calibration") -> dict[str, HeadData]:
        return collect(self.policy, task, n_demos, split, self.run_dir, self.progress)

    def temperatures(self, tasks: Sequence[str], n_demos: int) -> tuple[dict[str, dict[str, float]],
                                                                         dict[str, dict[str, Any]]]:
        """{task: {head: T}} fitted on the first ``n_demos`` calibration demonstrations, and the fits."""
        return self.temperatures_from(tasks, n_demos, n_demos)

    def temperatures_from(self, tasks: Sequence[str], pool: int, n_demos: int
                          ) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, Any]]]:
        """Temperatures fitted on the first ``n_demos`` of the ``pool`` spooled calibration demos
        (fits cached per task in ``fits-<checkpoint>.json`` of the run directory)."""
        import json

        path = self.run_dir / f"fits-{self.policy.checkpoint_hash[:16]}.json"
        cache = json.loads(path.read_text()) if path.is_file() else {}
        temps, fits = {}, {}
        for task in tasks:
            key = f"{task}|{pool}|{n_demos}"
            if key not in cache:
                cache[key] = fit(self.calibration_data(task, pool), None if n_demos >= pool else n_demos)
                save_json(path, cache)
            fits[task] = cache[key]
            temps[task] = {h: fits[task][h]["temperature"] for h in HEADS}
        if n_demos == pool:
            save_json(self.run_dir / f"temperatures-{n_demos}.json", {"temperatures": temps, "fits": fits})
        return temps, fits

    def calibration_table(self, tasks: Sequence[str], n_demos: int, radius_px: float = 5.0
                          ) -> tuple[list[dict[str, Any]], dict[tuple[str, str, str, str], Any]]:
        """Per task, head, event and T: ECE (15 equal-width bins), accuracy, confidence, NLL."""
        _, fits = self.temperatures(tasks, n_demos)
        rows, pairs = [], {}
        for task in tasks:
            r, p = calibration_rows(task, self.calibration_data(task, n_demos), fits[task], radius_px)
            rows += r
            pairs.update({(task, *k): v for k, v in p.items()})
        return rows, pairs

    def size_study(self, tasks: Sequence[str], sizes: Sequence[int], n_holdout: int,
                   radius_px: float = 5.0) -> list[dict[str, Any]]:
        """ECE and NLL on held-out validation demonstrations with T fitted on the first n calibration
        demos (cached in the run directory under its arguments)."""
        import json

        cache = self.run_dir / (f"size_study-{self.policy.checkpoint_hash[:16]}-{'-'.join(map(str, sizes))}"
                                f"-holdout{n_holdout}-{radius_px:g}.json")
        if cache.is_file():
            cached = json.loads(cache.read_text())
            if cached["tasks"] == list(tasks):
                return cached["rows"]
        rows = []
        n_max = max(sizes)
        for task in tasks:
            cal = self.calibration_data(task, n_max)
            held = self.calibration_data(task, n_holdout, split="holdout")
            for n in sizes:
                fits = fit(cal, n)
                for h in HEADS:
                    t = fits[h]["temperature"]
                    nll = _nll(held[h], t)
                    rel = reliability(held[h], h, t, radius_px)
                    for event, (c, k) in rel.items():
                        rows.append({"task": task, "head": h, "n_demos": int(n), "T": t, "event": event,
                                     "ece": expected_calibration_error(c, k, n_bins=ECE_BINS),
                                     "heldout_nll": nll, "heldout_rows": int(len(held[h].targets))})
        save_json(cache, {"tasks": list(tasks), "rows": rows})
        return rows

    def validation_store(self) -> EpisodeStore:
        return EpisodeStore(self.run_dir / "validation.jsonl")

    def test_store(self) -> EpisodeStore:
        return EpisodeStore(self.run_dir / "test.jsonl")

    def sweep(self, tasks: Sequence[str], n_seeds: int, temperatures: dict[str, dict[str, float]],
              taus_px: Sequence[float] = TAUS_PX) -> tuple[dict[str, float], list[dict[str, Any]]]:
        from ..sim import splits

        chosen, rows = sweep(self.factory, tasks, splits.validation_seeds("sweep", n_seeds), temperatures,
                             self.validation_store(), taus_px, self.workers, self.progress)
        save_json(self.run_dir / "taus.json", {"chosen": chosen, "rows": rows, "tasks": list(tasks),
                                               "validation_seeds": n_seeds})
        return chosen, rows

    def size_gain(self, tasks: Sequence[str], sizes: Sequence[int], n_seeds: int, tau_px: float,
                  variant: str = "ua_pick_cal") -> list[dict[str, Any]]:
        """Validation reward of ``variant`` with T fitted on n demos, for each n, and greedy's."""
        from ..sim import splits

        seeds = splits.validation_seeds("sweep", n_seeds)
        rows = []
        for n in sizes:
            temps, _ = self.temperatures_from(tasks, max(sizes), n)
            records = evaluate(self.factory, list(tasks), [greedy(), ua_method(variant, tau_px)], seeds,
                               self.validation_store(), temperatures=temps, workers=self.workers,
                               progress=self.progress)
            for r in summarize(records, bootstrap=False):
                rows.append({"n_demos": int(n), **{k: r[k] for k in ("task", "method", "n", "reward", "reward_se")},
                             "gain": r.get("vs_greedy_diff"), "gain_se": r.get("vs_greedy_diff_se")})
        return rows

    def test(self, tasks: Sequence[str], n_episodes: int, taus: dict[str, float],
             temperatures: dict[str, dict[str, float]], run_missing: bool = True,
             split: str = "development", preregistration: str | os.PathLike[str] | None = None,
             ) -> list[dict[str, Any]]:
        """Records of the final methods on the first ``n_episodes`` seeds of ``split``
        (``splits.reported_split(mode)``: development for quick runs, test for paper mode);
        ``run_missing=False`` only reads the store (the longest complete seed-major prefix).

        Before a test-split episode runs, the committed ``preregistration`` file (default
        :data:`PREREGISTRATION`) must match the checkpoint, simulator, temperatures, methods with
        τ and seeds (:func:`uanb.studies.preregistration.require_preregistered`)."""
        from ..sim import SIM_VERSION, splits
        from .preregistration import make_plan, require_preregistered

        if split not in ("development", "test"):
            raise ValueError(f"the test stage runs on development or test seeds, not {split!r}")
        seeds = splits.seeds(split, n_episodes)
        methods = final_methods(taus)
        if split == "test" and run_missing:
            plan = make_plan(self.policy.checkpoint_hash, SIM_VERSION,
                             {t: temperatures.get(t, {}) for t in tasks}, [m.to_dict() for m in methods],
                             {t: seeds for t in tasks})
            require_preregistered(preregistration or PREREGISTRATION, plan)
        if not run_missing:
            seeds = completed_seeds(self.test_store(), tasks, [m.name for m in methods], seeds,
                                    self.policy.checkpoint_hash)
            if not seeds:
                raise RuntimeError(f"no complete test seed in {self.test_store().path}; run the test step first")
        return evaluate(self.factory, list(tasks), methods, seeds, self.test_store(),
                        temperatures=temperatures, workers=self.workers, progress=self.progress)


def _nll(d: HeadData, temperature: float) -> float:
    """Mean NLL (nats) of the expert's index under softmax(logits / T), over every row of ``d``
    (:func:`~uanb.calibration.nll_profile`, fed one row at a time in float64: the spool is float16 /
    float32 and the core sums in its chunks' precision, so widening keeps the held-out NLL exact)."""
    def rows():
        for i in range(len(d.targets)):
            yield np.asarray(d.logits[i:i + 1], dtype=np.float64), d.targets[i:i + 1]

    return float(nll_profile(rows, None, [temperature])[0])


# -- qualitative cases --------------------------------------------------------------------------

def replay(env: Any, seed: int, steps: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Reset ``env`` to ``seed`` and execute the recorded ``steps`` (step records of a stored
    episode, in order); returns the observation after them. The simulator is deterministic, so
    each replayed step must reproduce its recorded outcome; a ValueError says where it did not."""
    obs, _ = env.reset(seed=seed)
    for k, rec in enumerate(steps):
        obs, _, _, _, info = env.step(rec["action"])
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
    from ..sim import make

    method = ua_method(variant, tau_px)
    with make(task) as env:
        policy.begin_episode(task, seed)
        obs = replay(env, seed, prefix)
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
            "pick_mass_ua": float(_box_mass(pick_probs, ua_pick, tau_px))}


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
    from ..sim import make
    from ..sim.camera import pixel_to_world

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
                obs = replay(env, seed, rec["step_records"][:k])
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
                   "ua_box_mass": _box_mass(p, pick.index, tau_px)}
            for name, rc in (("greedy", pick.greedy_index), ("ua", pick.index)):
                xy = np.array(pixel_to_world(*rc))
                row[f"{name}_distractor_m"] = float(np.min(np.hypot(*(centres - xy).T)))
            out.append(row)
    return out
