"""What a head family is to the pipeline (:class:`StudyFamily`, its UA variants) and the names the
stages give their methods."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...artifacts import repo_root, to_jsonable, write_atomic
from ...evaluate import Method, greedy, summarize
from ...geometry import Grid
from ...selection.multiview import MultiViewGrid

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
