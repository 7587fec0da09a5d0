"""Conformal action sets of one head: fit q̂ on calibration demonstrations, then threshold maps.

:class:`ConformalActionSets` has the scikit-learn shape of
:class:`uanb.calibration.PolicyCalibration`: configure it (α, score, aggregation, τ, grid,
temperature), ``fit`` it on calibration demonstrations, then ``predict_set`` on fresh maps.
Fitted state ends in ``_``.

**The math.** Each calibration step t of demonstration d gives a score s_{d,t} = s(p_{d,t},
a*_{d,t}) of the expert's action a* under the head's map p (:mod:`.scores`). By default a
demonstration is one calibration point, s_d = max_t s_{d,t} (:mod:`.aggregate`). With the n
points and k = ⌈(n + 1)(1 − α)⌉, q̂ is the k-th smallest (:mod:`.quantile`), and the set of a
map is C(p) = {a : s(p, a) ≤ q̂} (:mod:`.sets`). If a fresh demonstration is exchangeable with
the n calibration demonstrations,

    P(a*_t ∈ C(p_t) for every step t of the fresh demonstration) ≥ k/(n + 1) ≥ 1 − α.

**What the guarantee is.** It is *marginal*: averaged over the draw of the calibration set and
of the fresh demonstration, not conditional on either. The coverage of one fitted q̂ is random,
Beta(k, n + 1 − k) distributed (:mod:`.law`; :meth:`ConformalActionSets.coverage_law`). It is
per demonstration (sequence level, as in KnowNo, Ren et al. 2023): every step of a demonstration
covered at once. It requires exchangeability: calibration and test demonstrations from the same
task distribution, expert and policy checkpoint, none chosen after looking at its scores. With
``aggregate="step"`` the steps are pooled as if exchangeable, which they are not, and no
finite-sample guarantee holds (per-step coverage near 1 − α at best).

**What it does not cover.** The maps are the policy's maps *on the expert's states* (the
demonstration's observations). A deployed policy visits its own states, which drift from the
expert's once it errs; coverage of the expert's action along the robot's own trajectory is not
guaranteed, nor is success of the task.

**Temperature.** With ``temperature=T`` the inputs are logits and p = softmax(logits / T) over
each map's action axes (:func:`uanb.calibration.apply_temperature`). T must have been fitted on
demonstrations disjoint from the calibration demonstrations given to ``fit`` (a T fitted on the
same demonstrations makes their scores depend on each other and on T, breaking exchangeability
with fresh ones).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._arrays import to_numpy
from .._validate import check_bool
from ..calibration import apply_temperature
from ..geometry import Grid, Metric, check_metric
from ._inputs import check_count, check_real, check_rng, flat_actions, probs_batch
from .aggregate import Aggregate, aggregate_scores, check_aggregate
from .law import coverage_law
from .quantile import check_alpha, conformal_quantile, conformal_rank
from .scores import Score, cell_scores, check_score, draw_u
from .set_stats import Connectivity, is_unambiguous, n_components, set_diameter

LAW_RANGE = (0.05, 0.95)
"""Quantiles of the Beta coverage law reported by :meth:`ConformalActionSets.diagnostics`."""


@dataclass(frozen=True)
class ConformalDiagnostics:
    """Coverage and set shape of a fitted :class:`ConformalActionSets` on held-out demonstrations.

    Coverages are fractions in [0, 1]; sizes are cells; ``mean_diameter`` is in the grid's units
    (cells without a grid), over non-empty sets only. ``law_*`` describe Beta(k, n + 1 − k), the
    law of the coverage of a fresh calibration unit (a demonstration by default) given q̂.
    """

    n_demos: int
    n_steps: int
    alpha: float
    quantile: float
    demo_coverage: float  # demonstrations with every step's expert action in its set
    step_coverage: float  # steps whose expert action is in its set
    mean_set_size: float
    median_set_size: float
    fraction_empty: float
    mean_components: float
    mean_diameter: float  # NaN if every set is empty or diameters were not asked for
    fraction_unambiguous: float  # one piece after dilating by dilate_cells
    dilate_cells: int
    law_mean: float  # k / (n + 1)
    law_low: float  # 5 % quantile of Beta(k, n + 1 − k)
    law_high: float  # 95 % quantile


@dataclass(eq=False)  # equal only to itself, as an estimator (its fitted arrays have no ==)
class ConformalActionSets:
    """Split-conformal prediction sets over one head's action grid (see the module docstring).

    ``alpha``: miscoverage level in (0, 1). ``score``: one of :data:`uanb.conformal.SCORES`.
    ``aggregate``: "demonstration" (one max score per demonstration: the valid default) or
    "step" (pooled steps; no guarantee). ``tau``, ``metric``, ``closed``: the ball of the
    "neighbourhood" score, τ in the grid's units. ``grid``: the head's Grid (None: the maps'
    own shape in cells, fixed at ``fit``). ``temperature``: if given, inputs are logits and
    p = softmax(logits / T). ``rng``: a numpy Generator, for "aps_randomised" only.
    """

    alpha: float = 0.1
    score: Score = "lac"
    aggregate: Aggregate = "demonstration"
    tau: float | None = None
    grid: Grid | None = None
    metric: Metric = "l2"
    closed: bool = False
    temperature: float | None = None
    rng: np.random.Generator | None = None
    quantile_: float = field(default=math.nan, init=False)
    n_: int = field(default=0, init=False)
    k_: int = field(default=0, init=False)
    scores_: np.ndarray | None = field(default=None, init=False, repr=False)
    grid_shape_: tuple[int, ...] | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self._check_config()

    # ------------------------------------------------------------------ configuration
    def _check_config(self) -> None:
        check_alpha(self.alpha)
        check_score(self.score)
        check_aggregate(self.aggregate)
        check_metric(self.metric)
        check_bool(self.closed, "closed")
        if self.grid is not None and not isinstance(self.grid, Grid):
            raise ValueError(f"grid must be a uanb.geometry.Grid or None, got {type(self.grid).__name__}")
        if self.score == "neighbourhood":
            if self.tau is None:
                raise ValueError("tau is required with score='neighbourhood': the radius of the ball, "
                                 "in the grid's units (cells without a grid)")
            if check_real(self.tau, "tau") <= 0:
                raise ValueError(f"tau must be > 0 (in the grid's units), got {self.tau!r}")
        elif self.tau is not None:
            raise ValueError(f"tau is used only by score='neighbourhood', got tau={self.tau!r} with "
                             f"score={self.score!r}; leave tau=None")
        if self.temperature is not None:
            t = check_real(self.temperature, "temperature")
            if t <= 0:
                raise ValueError(f"temperature must be > 0 (p = softmax(logits / T)), got {self.temperature!r}")
        if self.score == "aps_randomised":
            if self.rng is None:
                raise ValueError("rng is required with score='aps_randomised' (one U ~ Uniform(0, 1) per map), "
                                 "e.g. rng=np.random.default_rng(0)")
            check_rng(self.rng, "score='aps_randomised' draws U ~ Uniform(0, 1) per map")

    @property
    def fitted(self) -> bool:
        return self.n_ > 0

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise RuntimeError("ConformalActionSets is not fitted yet; call fit(maps_per_demo, experts_per_demo)")

    # ------------------------------------------------------------------ maps and scores
    def _probs(self, maps: Any, name: str, shape: tuple[int, ...] | None) -> np.ndarray:
        """(N, *grid) float64 probability maps from maps (or logits with a temperature)."""
        x = to_numpy(maps, name)
        if self.temperature is not None:
            if x.dtype.kind not in "fiu":
                raise ValueError(f"{name} must hold real logits, got dtype {x.dtype}")
            if x.ndim < 2:
                raise ValueError(f"{name} must have shape (N, *grid): a batch of logit maps, got shape "
                                 f"{x.shape}; for one map add a leading axis: {name}[None]")
            x = apply_temperature(np.asarray(x, dtype=np.float64), float(self.temperature), x.ndim - 1,
                                  head=name)
        return probs_batch(x, shape, name)

    def _expected_shape(self) -> tuple[int, ...] | None:
        return self.grid.shape if self.grid is not None else self.grid_shape_

    def _cells(self, p: np.ndarray) -> np.ndarray:
        """s(p_i, a) for every cell a of every map (N, *grid); fresh U per map for aps_randomised."""
        u = draw_u(self.score, self.rng, p.shape[0])
        return cell_scores(p, self.score, u=u, tau=self.tau, grid=self.grid, metric=self.metric,
                           closed=self.closed)

    def _demos(self, maps_per_demo: Any, experts_per_demo: Any, shape: tuple[int, ...] | None
               ) -> list[tuple[np.ndarray, np.ndarray]]:
        """[(cell scores (T_d, *grid), flat expert indices (T_d,))] per demonstration."""
        for name, seq in (("maps_per_demo", maps_per_demo), ("experts_per_demo", experts_per_demo)):
            if isinstance(seq, (str, bytes)) or not hasattr(seq, "__len__") or not hasattr(seq, "__getitem__"):
                raise ValueError(f"{name} must be a sequence of per-demonstration arrays, got {type(seq).__name__}")
        if len(maps_per_demo) == 0:
            raise ValueError("maps_per_demo is empty: give at least one demonstration")
        if len(maps_per_demo) != len(experts_per_demo):
            raise ValueError(f"maps_per_demo has {len(maps_per_demo)} demonstrations but experts_per_demo has "
                             f"{len(experts_per_demo)}; give one expert-index array per demonstration")
        out = []
        for d in range(len(maps_per_demo)):
            p = self._probs(maps_per_demo[d], f"maps_per_demo[{d}]", shape)
            shape = tuple(p.shape[1:])
            a = flat_actions(experts_per_demo[d], p.shape[0], shape, f"experts_per_demo[{d}]")
            out.append((self._cells(p), a))
        return out

    # ------------------------------------------------------------------ the estimator
    def fit(self, maps_per_demo: Sequence[Any], experts_per_demo: Sequence[Any]) -> "ConformalActionSets":
        """q̂ from calibration demonstrations: ``maps_per_demo[d]`` is (T_d, *grid) maps (logits
        with a temperature), ``experts_per_demo[d]`` the expert's actions, (T_d,) flat indices or
        (T_d, ndim) index tuples. Sets ``scores_`` (n calibration points), ``n_``, ``k_`` and
        ``quantile_``; a fit that raises leaves the object as it was."""
        self._check_config()
        demos = self._demos(maps_per_demo, experts_per_demo, self._expected_shape())
        steps = [cells.reshape(len(a), -1)[np.arange(len(a)), a] for cells, a in demos]
        points = aggregate_scores(steps, self.aggregate)
        n = int(points.size)
        check_alpha(self.alpha, n)
        q = conformal_quantile(points, self.alpha)
        self.scores_, self.n_, self.k_, self.quantile_ = points, n, conformal_rank(n, self.alpha), q
        self.grid_shape_ = tuple(demos[0][0].shape[1:])
        return self

    def predict_set(self, maps: Any) -> np.ndarray:
        """Boolean masks (N, *grid): cell a of map i is in the set iff s(p_i, a) ≤ q̂."""
        self._check_fitted()
        return self._cells(self._probs(maps, "maps", self.grid_shape_)) <= self.quantile_

    def coverage_law(self) -> Any:
        """Beta(k, n + 1 − k) (frozen ``scipy.stats.beta``): the coverage of a fresh calibration
        unit given this q̂, over draws of the calibration set (exact for continuous scores)."""
        self._check_fitted()
        return coverage_law(self.n_, self.alpha)

    def diagnostics(
        self,
        maps_per_demo: Sequence[Any],
        experts_per_demo: Sequence[Any],
        *,
        dilate_cells: int = 0,
        connectivity: Connectivity = "face",
        diameters: bool = True,
    ) -> ConformalDiagnostics:
        """Empirical coverage and set shape on held-out demonstrations (disjoint from the fit's).

        ``dilate_cells``: gaps forgiven by the unambiguity test (:func:`.set_stats.is_unambiguous`);
        ``diameters=False`` skips the O(m²) diameters of large sets (``mean_diameter`` NaN).
        """
        self._check_fitted()
        k = check_count(dilate_cells, "dilate_cells", low=0)
        demos = self._demos(maps_per_demo, experts_per_demo, self.grid_shape_)
        grid = self.grid if self.grid is not None else Grid.of(self.grid_shape_)
        covered, all_covered, sizes, comps, diams, unamb = [], [], [], [], [], []
        for cells, a in demos:
            masks = cells <= self.quantile_
            hit = masks.reshape(len(a), -1)[np.arange(len(a)), a]
            covered.append(hit)
            all_covered.append(bool(hit.all()))
            sizes.append(masks.reshape(len(a), -1).sum(axis=1))
            comps.append(n_components(masks, grid, connectivity=connectivity))
            unamb.append(is_unambiguous(masks, k, grid, connectivity=connectivity))
            if diameters:
                diams.append(set_diameter(masks, grid, metric=self.metric))
        size = np.concatenate(sizes).astype(np.float64)
        d = np.concatenate(diams) if diams else np.array([np.nan])
        law = self.coverage_law()
        return ConformalDiagnostics(
            n_demos=len(demos),
            n_steps=int(size.size),
            alpha=float(self.alpha),
            quantile=float(self.quantile_),
            demo_coverage=float(np.mean(all_covered)),
            step_coverage=float(np.concatenate(covered).mean()),
            mean_set_size=float(size.mean()),
            median_set_size=float(np.median(size)),
            fraction_empty=float(np.mean(size == 0)),
            mean_components=float(np.concatenate(comps).mean()),
            mean_diameter=float(np.nanmean(d)) if np.isfinite(d).any() else math.nan,
            fraction_unambiguous=float(np.concatenate(unamb).mean()),
            dilate_cells=k,
            law_mean=float(law.mean()),
            law_low=float(law.ppf(LAW_RANGE[0])),
            law_high=float(law.ppf(LAW_RANGE[1])),
        )
