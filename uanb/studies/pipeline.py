"""The study pipeline of every head family: calibrate → τ sweep → calibration-set size → test.

A :class:`StudyFamily` says what differs between head families (which heads and grids, how
their logits are spooled, the UA variants and τ grid, the policy, the committed
pre-registration); :class:`Study` runs the stages for one family in one run directory, each
stage cached or resumable there:

1. calibration data: :func:`collect` spools each head's logits at the expert's state and the
   expert's flat index, over the first ``n`` successful demonstrations of a split
   (:func:`uanb.sim.demos.expert_episodes`);
2. temperatures: one :class:`~uanb.calibration.PolicyCalibration` per (task, size), kept in the
   run directory's ``calibration.json`` (:class:`~uanb.calibration.CalibrationStore`);
3. the τ sweep on the validation seeds reserved for sweeps: each UA variant gets the τ with
   the best mean validation reward over the tasks it is given (ties → the smaller τ);
4. the calibration-set-size study: held-out ECE and NLL with T fitted on the first n demos;
5. the test stage, seed-major and paired, on development seeds, or on test seeds only after
   a committed pre-registration matches what is about to run.

The family-specific analyses (for CLIPort: pick offsets, failure types, distractor cases) live
beside their family's configuration, not here.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..artifacts import repo_root, to_jsonable, write_atomic
from ..calibration import (
    CalibrationStore,
    PolicyCalibration,
    apply_temperature,
    expected_calibration_error,
    neighbourhood_pairs,
    nll_profile,
    top_label_pairs,
)
from ..evaluate import EpisodeStore, Method, evaluate, greedy, summarize
from ..evaluate.decoding import check_neighbourhood
from ..geometry import Grid
from ..selection.multiview import MultiViewGrid
from ..threads import torch_threads

ECE_BINS = 15
#: disjoint calibration subsets per size in the calibration-set-size study (as many as the pool holds, at most this)
SIZE_SUBSETS = 3


@dataclass(frozen=True)
class Variant:
    """A UA variant of a study: its name, whether it applies the fitted temperatures, its heads,
    and ``fixed_tau`` (in the study's τ unit) for an arm whose τ is given, not swept (for example
    the authors' own window)."""

    name: str
    calibrated: bool
    heads: tuple[str, ...]
    fixed_tau: float | None = None

    @property
    def swept(self) -> bool:
        return self.fixed_tau is None


@dataclass(frozen=True)
class StudyFamily:
    """What the pipeline needs to know about one head family.

    ``ua_method(variant, tau)`` builds the UA method of a variant at τ given in ``tau_unit``
    (the study's unit, e.g. pixels; the method itself holds τ in the head grid's units);
    ``policy_factory(weights, bf16)`` returns a picklable zero-argument factory of the policy;
    ``reliability_radius`` is the neighbourhood event's radius in ``tau_unit``; ``metric`` is the
    summary column the τ sweep maximises (``"reward"``, or ``"success"`` for tasks scored by
    success alone); ``tasks`` are the family's evaluation tasks; ``shared_temperature`` fits one
    T for all heads of a task on the sum of their NLLs.
    """

    name: str
    heads: tuple[str, ...]
    grids: Mapping[str, Grid]
    spool_dtypes: Mapping[str, str]
    variants: tuple[Variant, ...]
    taus: tuple[float, ...]
    tau_unit: str
    ua_method: Callable[[str, float], Method]
    policy_factory: Callable[[str | None, bool], Callable[[], Any]]
    default_weights: str
    preregistration: Path
    reliability_radius: float
    tau_to_grid: Callable[[float], float]
    primary_variant: str  # the variant of the primary comparison (against greedy)
    tasks: tuple[str, ...] = ()
    metric: str = "reward"
    #: one temperature for all heads per task (PerAct and RVT style), else one per head
    shared_temperature: bool = False
    #: the simulator version the family's tasks run on ("" → the Ravens-style simulator's)
    sim_version: str = ""
    #: a picklable ``env_factory(task)`` making environments that observe only what the policy
    #: reads (None: ``uanb.sim.make``, every observation); it changes no record, only the cost
    env_factory: Callable[[str], Any] | None = None
    #: run the fixed arms in the τ sweep too (at their own τ; nothing is chosen from them), so
    #: a fixed primary arm's paired differences on validation seeds size the test (RVT)
    sweep_fixed_arms: bool = False

    @property
    def event_ndim(self) -> dict[str, int]:
        """Per head holding one softmax per view (a :class:`MultiViewGrid`): its softmax axes (2)."""
        return {h: 2 for h, g in self.grids.items() if isinstance(g, MultiViewGrid)}

    @property
    def engine_options(self) -> dict[str, Any]:
        """The keyword arguments :func:`uanb.evaluate.evaluate` gets from the family."""
        return {"env_factory": self.env_factory} if self.env_factory is not None else {}

    def __post_init__(self) -> None:
        if self.metric not in ("reward", "success"):
            raise ValueError(f"family {self.name!r}: metric must be 'reward' or 'success', got {self.metric!r}")
        missing = [h for h in self.heads if h not in self.grids or h not in self.spool_dtypes]
        if missing:
            raise ValueError(f"family {self.name!r}: heads {missing} need a grid and a spool dtype")
        if not self.variant(self.primary_variant).swept and not self.sweep_fixed_arms:
            raise ValueError(f"family {self.name!r}: the primary variant {self.primary_variant!r} is a fixed arm; "
                             f"set sweep_fixed_arms=True so its validation differences size the test")
        names = [v.name for v in self.variants]
        if len(set(names)) != len(names):
            raise ValueError(f"family {self.name!r}: variant names repeat: {names}")

    @property
    def swept_variants(self) -> tuple[Variant, ...]:
        return tuple(v for v in self.variants if v.swept)

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise ValueError(f"unknown variant {name!r}; variants: {sorted(v.name for v in self.variants)}")

    def final_taus(self, chosen: Mapping[str, float]) -> dict[str, float]:
        """τ of every variant: the ``chosen`` one of each swept variant, the fixed one of the others
        (a ``chosen`` τ for a fixed arm is refused, so a sweep can never move it)."""
        out = {}
        for v in self.variants:
            if v.swept:
                if v.name not in chosen:
                    raise ValueError(f"no τ chosen for variant {v.name!r}; chosen: {sorted(chosen)}")
                out[v.name] = float(chosen[v.name])
            else:
                if v.name in chosen and float(chosen[v.name]) != float(v.fixed_tau):
                    raise ValueError(f"variant {v.name!r} has the fixed τ {v.fixed_tau:g}, not {chosen[v.name]:g}")
                out[v.name] = float(v.fixed_tau)
        return out

    def final_methods(self, taus: Mapping[str, float]) -> list[Method]:
        """Greedy and each variant at its τ (:meth:`final_taus`)."""
        taus = self.final_taus(taus)
        return [greedy()] + [self.ua_method(v.name, taus[v.name]) for v in self.variants]


def sweep_method(variant: str, tau: float) -> str:
    """The method name of ``variant`` at τ in a τ sweep."""
    return f"{variant}@{tau:g}"


def gain_rows(n_demos: int, records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows (n_demos, task, method, n, reward ± SE, gain over greedy ± SE) of the size study's
    records of one calibration-set size."""
    return [{"n_demos": int(n_demos), **{k: r[k] for k in ("task", "method", "n", "reward", "reward_se")},
             "gain": r.get("vs_greedy_diff"), "gain_se": r.get("vs_greedy_diff_se")}
            for r in summarize(records, bootstrap=False)]


def size_gain_method(variant: str, tau: float, n_demos: int) -> str:
    """The method name of ``variant`` at τ with T fitted on ``n_demos`` (calibration-set-size study)."""
    return f"{variant}@{tau:g}|n={int(n_demos)}"


def default_run_dir(family: str) -> Path:
    """``$UANB_RUNS/<family>`` (default ``<repo>/runs/<family>``)."""
    return Path(os.environ.get("UANB_RUNS", repo_root() / "runs")) / family


def save_json(path: Path, payload: Any) -> Path:
    return write_atomic(path, json.dumps(to_jsonable(payload), indent=1, sort_keys=True) + "\n")


# -- 1. calibration data ----------------------------------------------------------------------

@dataclass
class HeadData:
    """One head's spooled logits (memmap) and its targets, with the demo of each row: the expert's
    flat indices (N,), or target distributions shaped like the logits (a memmap of float16, e.g.
    RVT's per-view Gaussian heatmaps)."""

    logits: np.ndarray
    targets: np.ndarray
    demo: np.ndarray  # index of the demonstration (0 = first seed) of each row

    def first(self, n_demos: int | None) -> "HeadData":
        if n_demos is None:
            return self
        return self.demos(0, n_demos)

    def demos(self, start: int, n_demos: int) -> "HeadData":
        """The rows of demonstrations start, …, start + n_demos − 1 (rows are in demonstration order)."""
        lo, hi = np.searchsorted(self.demo, [start, start + n_demos], side="left")
        return HeadData(self.logits[lo:hi], self.targets[lo:hi], self.demo[lo:hi])


def _collect_dir(run_dir: Path, checkpoint_hash: str, task: str, split: str, n: int) -> Path:
    return run_dir / "calibration" / checkpoint_hash[:16] / f"{task}--{split}-{n}"


def collect(policy: Any, family: StudyFamily, task: str, n_demos: int, split: str, run_dir: Path,
            progress: bool = True) -> dict[str, HeadData]:
    """Spool every head's logits over the first ``n_demos`` successful expert demonstrations
    (consecutive seeds of ``split``; ``"holdout"``: the validation seeds reserved for held-out
    calibration metrics), each head in its family's spool dtype."""
    from ..sim import splits
    from ..sim.demos import expert_episodes, seed_budget, tries_for

    out = _collect_dir(run_dir, policy.checkpoint_hash, task, split, n_demos)
    heads = family.heads
    target_kind = str(getattr(policy, "calibration_target", ""))  # RVT's: "gaussian" or "one_hot"
    if not (out / "meta.json").is_file():
        out.mkdir(parents=True, exist_ok=True)
        rows: dict[str, list[np.ndarray]] = {h: [] for h in heads}
        targets: dict[str, list[int]] = {h: [] for h in heads}
        demo: list[int] = []
        tries = (splits.validation_seeds("holdout", tries_for(n_demos)) if split == "holdout"
                 else seed_budget(split, n_demos))
        env = family.env_factory(task) if family.env_factory is not None else None
        run = expert_episodes(task, seeds=tries, n=n_demos, record=policy.calibration_logits,
                              begin=lambda seed: policy.begin_episode(task, seed), env=env)
        # the head runs serially here: one torch thread, the caller's count restored afterwards
        with torch_threads(1):
            try:
                for episode in run:
                    for s in (step.record for step in episode.steps):
                        for h in heads:
                            rows[h].append(np.asarray(s[h][0], dtype=family.spool_dtypes[h]))
                            target = s[h][1]
                            if isinstance(target, np.ndarray):  # a distribution, or one index per view
                                target = target.astype(np.float16 if target.dtype.kind == "f" else np.int64)
                            else:
                                target = int(target)
                            targets[h].append(target)
                        demo.append(len(run.kept) - 1)
                    del episode  # its full-precision maps, before the expert plays the next seed
                    if progress:
                        print(f"\r{task}: {len(run.kept)}/{n_demos} calibration demonstrations", end="", flush=True)
            finally:
                if env is not None:
                    env.close()
        if progress:
            print(flush=True)
        # every file is written under a private name and renamed into place, so a killed run or
        # a second run spooling the same cache never leaves a truncated file behind
        private = f".{os.getpid()}.tmp"
        for h in heads:
            spool = np.lib.format.open_memmap(out / f"{h}{private}.npy", mode="w+", dtype=family.spool_dtypes[h],
                                              shape=(len(rows[h]), *family.grids[h].shape))
            for i, r in enumerate(rows[h]):
                spool[i] = r
            spool.flush()
            del spool
            os.replace(out / f"{h}{private}.npy", out / f"{h}.npy")
        index_targets = {}
        for h in heads:
            if targets[h] and isinstance(targets[h][0], np.ndarray) and targets[h][0].dtype == np.float16:
                # distributions: a memmap beside the logits
                spool = np.lib.format.open_memmap(out / f"{h}-targets{private}.npy", mode="w+", dtype=np.float16,
                                                  shape=(len(targets[h]), *targets[h][0].shape))
                for i, q in enumerate(targets[h]):
                    spool[i] = q
                spool.flush()
                del spool
                os.replace(out / f"{h}-targets{private}.npy", out / f"{h}-targets.npy")
            else:
                index_targets[h] = np.array(targets[h])
        np.savez(out / f"targets{private}.npz", **index_targets, demo=np.array(demo))
        os.replace(out / f"targets{private}.npz", out / "targets.npz")
        meta = {"task": task, "split": split, "seeds": run.kept, "discarded": run.discarded, "rows": len(demo)}
        if target_kind:
            meta["calibration_target"] = target_kind
        write_atomic(out / "meta.json", json.dumps(meta) + "\n")
    stored = json.loads((out / "meta.json").read_text()).get("calibration_target", "")
    if stored != target_kind:
        raise ValueError(f"{out} holds calibration targets of kind {stored or 'index'!r}, this policy makes "
                         f"{target_kind or 'index'!r} ones; give each kind its own run directory")
    t = np.load(out / "targets.npz")
    return {h: HeadData(np.load(out / f"{h}.npy", mmap_mode="r"),
                        t[h] if h in t.files else np.load(out / f"{h}-targets.npy", mmap_mode="r"), t["demo"])
            for h in heads}


def spooled_seeds(policy: Any, task: str, split: str, n_demos: int, run_dir: Path) -> list[int]:
    """The seeds of the demonstrations :func:`collect` spooled (in order)."""
    meta = _collect_dir(run_dir, policy.checkpoint_hash, task, split, n_demos) / "meta.json"
    return [int(s) for s in json.loads(meta.read_text())["seeds"]]


# -- 2. temperatures and reliability ----------------------------------------------------------

def fit(data: Mapping[str, HeadData], first: int | None = None, shared: bool = False,
        event_ndim: Mapping[str, int] | None = None, **identity: Any) -> PolicyCalibration:
    """A :class:`~uanb.calibration.PolicyCalibration` (one T per head, or one ``shared`` by all
    heads) on the ``first`` demonstrations of ``data`` (all when None); ``event_ndim``: the
    softmax axes of heads with one softmax per view (:attr:`StudyFamily.event_ndim`);
    ``identity``: its checkpoint_hash, task, n_demos and seeds (blank when not given)."""
    sliced = {}
    for h, d in data.items():
        d = d.first(first)
        if len(d.targets) == 0:
            raise ValueError(f"head {h!r}: no calibration rows among the first {first} demonstrations")
        sliced[h] = (d.logits, _fit_targets(d.targets))
    defaults = {"checkpoint_hash": "", "task": "", "n_demos": -1 if first is None else int(first)}
    return PolicyCalibration(**{**defaults, **identity}, shared=bool(shared)).fit(sliced, event_ndim=event_ndim)


def _fit_targets(targets: np.ndarray) -> Any:
    """Index targets as they are; spooled float16 distributions as a chunk-ready float32 copy,
    renormalised per softmax (float16 rounding moves a sum by up to ≈ 1e-3)."""
    if targets.dtype.kind in "iu":
        return targets
    q = np.asarray(targets, dtype=np.float32)
    return q / q.sum(axis=(-2, -1), keepdims=True)


def _softmax_rows(d: HeadData, grid: Grid | MultiViewGrid
                  ) -> Iterator[tuple[int, np.ndarray, int, np.ndarray | None, Grid]]:
    """Each softmax of each row of ``d``: (row, its logits, the expert's flat index on its grid,
    its target distribution or None, its grid). One per row for a plain head; one per view for
    a :class:`MultiViewGrid` head, whose expert cell per view is the mode of its target."""
    for i in range(len(d.targets)):
        if not isinstance(grid, MultiViewGrid):
            yield i, np.asarray(d.logits[i]), int(d.targets[i]), None, grid
            continue
        z = np.asarray(d.logits[i])
        t = np.asarray(d.targets[i])
        for v in range(z.shape[0]):
            if t.dtype.kind in "iu":
                yield i, z[v], int(t[v]), None, grid.view
            else:
                q = t[v].astype(np.float64)
                yield i, z[v], int(np.argmax(q)), q / q.sum(), grid.view


def reliability(d: HeadData, grid: Grid | MultiViewGrid, temperature: float, radius: float
                ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(confidence, correct) pairs at ``temperature``: the exact cell, and the neighbourhood event
    (the expert within the closed L∞ box of half-width ``radius``, grid units, of the argmax; its
    confidence is the calibrated mass in that box). A multi-view head gives one pair per view."""
    exact_c, exact_k, nb_c, nb_k = [], [], [], []
    for _, logits, target, _, g in _softmax_rows(d, grid):
        p = apply_temperature(np.asarray(logits, dtype=np.float32), temperature, event_ndim=g.ndim)
        expert = np.array(np.unravel_index(target, g.shape))[None]
        c, k = top_label_pairs(p[None], expert)
        exact_c.append(c[0]), exact_k.append(k[0])
        c, k = neighbourhood_pairs(p[None], expert, radius, spacing=g.spacing,
                                   metric="linf", periodic=g.periodic, closed=True)
        nb_c.append(c[0]), nb_k.append(k[0])
    return {"exact": (np.array(exact_c), np.array(exact_k)),
            "neighbourhood": (np.array(nb_c), np.array(nb_k))}


def heldout_nll(d: HeadData, temperature: float, grid: Grid | MultiViewGrid | None = None) -> float:
    """Mean NLL (nats) of the expert's index under softmax(logits / T), over every row of ``d``
    (:func:`~uanb.calibration.nll_profile`, fed one row at a time in float64: the spool is float16 /
    float32 and the core sums in its chunks' precision, so widening keeps the held-out NLL exact).
    For a multi-view ``grid``: the mean over rows of the mean over views of each view's
    cross-entropy against its target (what the shared T minimised)."""
    if isinstance(grid, MultiViewGrid):
        return float(np.mean(heldout_table(d, grid, temperature, None)["nll"]))

    def rows():
        for i in range(len(d.targets)):
            yield np.asarray(d.logits[i:i + 1], dtype=np.float64), d.targets[i:i + 1]

    return float(nll_profile(rows, None, [temperature])[0])


def heldout_table(d: HeadData, grid: Grid | MultiViewGrid, temperature: float, radius: float | None
                  ) -> dict[str, np.ndarray]:
    """Per softmax of held-out data at ``temperature`` (one per row; one per view of a row for a
    multi-view head): the demonstration, the full-grid NLL −log p̃(expert) (nats; −Σ q log p̃
    against a target distribution q), the full-grid Brier score Σ_a (p̃(a) − 1[a = expert])² =
    Σ p̃² − 2 p̃(expert) + 1, and the (confidence, correct) pairs of the exact cell and of the
    neighbourhood event (as :func:`reliability`, ``radius`` in grid units; skipped when None);
    one float64 softmax per row. Small enough to commit."""
    demo, nll, brier, exact_c, exact_k, nb_c, nb_k = [], [], [], [], [], [], []
    for i, logits, t, q, g in _softmax_rows(d, grid):
        z = np.asarray(logits, dtype=np.float64) / float(temperature)
        z -= z.max()
        log_p = z - np.log(np.exp(z).sum())
        p = np.exp(log_p)
        demo.append(d.demo[i])
        nll.append(-log_p.reshape(-1)[t] if q is None else -float(np.dot(q.reshape(-1), log_p.reshape(-1))))
        brier.append(float(np.dot(p.reshape(-1), p.reshape(-1))) - 2.0 * p.reshape(-1)[t] + 1.0)
        if radius is None:
            continue
        expert = np.array(np.unravel_index(t, g.shape))[None]
        c, k = top_label_pairs(p[None], expert)
        exact_c.append(c[0]), exact_k.append(k[0])
        c, k = neighbourhood_pairs(p[None], expert, radius, spacing=g.spacing, metric="linf",
                                   periodic=g.periodic, closed=True)
        nb_c.append(c[0]), nb_k.append(k[0])
    return {"demo": np.asarray(demo, dtype=np.int32), "nll": np.asarray(nll, dtype=np.float64),
            "brier": np.asarray(brier, dtype=np.float64),
            "exact_confidence": np.asarray(exact_c, dtype=np.float64), "exact_correct": np.asarray(exact_k, dtype=bool),
            "neighbourhood_confidence": np.asarray(nb_c, dtype=np.float64),
            "neighbourhood_correct": np.asarray(nb_k, dtype=bool)}


def heldout_metrics(table: Mapping[str, np.ndarray], n_resamples: int = 2000, seed: int = 0
                    ) -> dict[str, float]:
    """Mean NLL, mean Brier and the ECE (15 equal-width bins) of both events of a
    :func:`heldout_table`, each with a 95 % bootstrap interval over demonstrations (their steps
    resampled together; None with fewer than two demonstrations): percentile for NLL and Brier,
    bias-corrected (BCa, floored at 0) for the ECE, whose plug-in estimate is biased upward
    at these sizes (a percentile interval could lie wholly above it)."""
    from ..calibration import grouped_bootstrap_interval

    out: dict[str, Any] = {"rows": int(len(table["demo"])), "demos": int(len(np.unique(table["demo"])))}

    def interval(metric: Callable[..., float], *arrays: np.ndarray, method: str = "percentile"
                 ) -> tuple[float, float] | None:
        if out["demos"] < 2:
            return None  # one demonstration: no interval
        return grouped_bootstrap_interval(metric, table["demo"], *arrays, n_resamples=n_resamples, seed=seed,
                                          method=method)

    for name in ("nll", "brier"):
        out[name] = float(np.mean(table[name]))
        out[f"{name}_ci"] = interval(np.mean, table[name])
    for event in ("exact", "neighbourhood"):
        c, k = table[f"{event}_confidence"], table[f"{event}_correct"]

        def ece(cc: np.ndarray, kk: np.ndarray) -> float:
            return expected_calibration_error(cc, kk, n_bins=ECE_BINS)

        out[f"ece_{event}"] = ece(c, k)
        ci = interval(ece, c, k, method="bca")
        out[f"ece_{event}_ci"] = None if ci is None else (max(0.0, ci[0]), max(0.0, ci[1]))
    return out


def calibration_rows(task: str, data: Mapping[str, HeadData], calibration: PolicyCalibration,
                     family: StudyFamily) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Rows (task, head, event, T, ECE, accuracy, mean confidence, NLL) before and after, and the pairs."""
    rows, pairs = [], {}
    radius = family.tau_to_grid(family.reliability_radius)
    for h, d in data.items():
        diag = calibration.diagnostics_[h]
        for label, t in (("T=1", 1.0), ("fitted", calibration.temperature(h))):
            rel = reliability(d, family.grids[h], t, radius)
            for event, (c, k) in rel.items():
                pairs[(h, label, event)] = (c, k)
                rows.append({"task": task, "head": h, "temperature": label, "T": float(t), "event": event,
                             "n": int(len(c)), "ece": expected_calibration_error(c, k, n_bins=ECE_BINS),
                             "accuracy": float(np.mean(k)), "confidence": float(np.mean(c)),
                             "nll": diag["nll_before" if label == "T=1" else "nll_after"]})
    return rows, pairs


def fits_view(calibration: PolicyCalibration) -> dict[str, dict[str, Any]]:
    """{head: {temperature, nll_before, nll_after, rows}} of one calibration (for tables)."""
    return {h: {"temperature": calibration.temperature(h),
                **{k: calibration.diagnostics_[h][k] for k in ("nll_before", "nll_after", "rows")}}
            for h in calibration.temperatures_}


# -- 3.-5. evaluation -------------------------------------------------------------------------

def sweep(family: StudyFamily, factory: Callable[[], Any], tasks: Sequence[str], seeds: Sequence[int],
          temperatures: dict[str, dict[str, float]], store: EpisodeStore | str | os.PathLike[str],
          taus: Sequence[float] | None = None, workers: int | None = None, progress: bool = True,
          ) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """Validation τ sweep: {variant: chosen τ} (the best mean of the family's metric over
    ``tasks``; fixed arms keep their τ and are not run) and rows (variant, τ, task, reward,
    success, SE)."""
    from ..sim import splits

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

    def calibration_data(self, task: str, n_demos: int, split: str = "calibration") -> dict[str, HeadData]:
        return collect(self.policy, self.family, task, n_demos, split, self.run_dir, self.progress)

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
        from ..sim import demos, registry
        from ..sim.rlbench import demos as rlbench_demos
        from ..sim.splits import SPLITS, VALIDATION_RANGES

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
        from ..sim import splits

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
        from ..sim import splits

        return evaluate(self.factory, list(tasks), [greedy()], splits.validation_seeds("sweep", n_seeds),
                        self.validation_store(), temperatures=temperatures, workers=self.workers,
                        progress=self.progress, **self.family.engine_options)

    def size_gain(self, tasks: Sequence[str], sizes: Sequence[int], n_seeds: int, tau: float,
                  variant: str | None = None) -> list[dict[str, Any]]:
        """Validation reward of ``variant`` (default: the family's primary one) with T fitted on n
        demos, for each n (methods named :func:`size_gain_method`), and greedy's."""
        from ..sim import splits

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
        from ..sim import SIM_VERSION
        from .preregistration import make_plan

        seeds = _test_seeds(split, n_episodes, first_seed)
        return make_plan(self.policy.checkpoint_hash, self.family.sim_version or SIM_VERSION,
                         {t: temperatures.get(t, {}) for t in tasks},
                         [m.to_dict() for m in self.family.final_methods(taus)], {t: seeds for t in tasks},
                         inference=str(getattr(self.policy, "inference", "")))

    def test(self, tasks: Sequence[str], n_episodes: int, taus: dict[str, float],
             temperatures: dict[str, dict[str, float]], run_missing: bool = True,
             split: str = "development", preregistration: str | os.PathLike[str] | None = None,
             first_seed: int | None = None) -> list[dict[str, Any]]:
        """Records of the final methods on the first ``n_episodes`` seeds of ``split``
        (``splits.reported_split(mode)``: development for quick runs, test for paper mode);
        ``run_missing=False`` only reads the store (the longest complete seed-major prefix).

        Before a test-split episode runs, the committed ``preregistration`` file (default: the
        family's) must match the checkpoint, simulator, temperatures, methods with τ and seeds
        (:func:`uanb.studies.preregistration.require_preregistered`)."""
        from .preregistration import require_preregistered

        if split not in ("development", "test"):
            raise ValueError(f"the test stage runs on development or test seeds, not {split!r}")
        seeds = _test_seeds(split, n_episodes, first_seed)
        methods = self.family.final_methods(taus)
        registration = None
        if split == "test":  # reading test records needs the committed plan as much as running them
            registration = require_preregistered(preregistration or self.family.preregistration,
                                                 self.test_plan(tasks, n_episodes, taus, temperatures, split,
                                                                first_seed))
        if not run_missing:
            from ..evaluate.engine import config_ids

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
    from ..sim import splits

    return splits.seeds(split, n_episodes) if first_seed is None else splits.seed_range(split, first_seed, n_episodes)
