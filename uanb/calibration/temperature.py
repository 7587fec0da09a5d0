"""Temperature scaling (Guo et al., 2017) fitted exactly, in one pass per Newton step.

The calibrated model is p̃ = softmax(f / T). T is chosen to minimise the mean negative
log-likelihood (cross-entropy) of the calibration targets. Written in β = 1/T, the loss of
one sample with logits z and target distribution q (one-hot for an index target) is

    ℓ(β) = (Σ_k q_k) · logsumexp(β z) − β Σ_k q_k z_k,

whose derivatives are ℓ'(β) = E_{p_β}[z] − E_q[z] and ℓ''(β) = Var_{p_β}[z] ≥ 0. So the
loss is convex in β, and a safeguarded Newton iteration on β (bisection inside a shrinking
bracket whenever a Newton step leaves it) converges in a handful of passes and keeps T > 0.
Convexity also tells when the minimum lies outside the searched bounds: ℓ' has the same sign
at the bound as inside. The search then widens ×10 on that side (up to T ∈ [1e-4, 1e4]) and
warns; a minimum beyond even that is reported as ``at_bound=True``, never as converged.

Each pass streams the logits in chunks of at most ``chunk_elements`` values, computing the
three per-row sums Σ e^{βu}, Σ u e^{βu}, Σ u² e^{βu} with u = z − max z, so a head of a few
million cells never needs an N×K float64 copy. Logits may be arrays, memory-mapped arrays,
torch tensors, or re-iterable sources of ``(logits, targets)`` chunks.

A head may hold several softmaxes per sample (RVT's five views, each its own softmax over its
pixels): with ``event_ndim`` = e the trailing e axes of a sample are one softmax and the axes
before them index G groups; the sample's loss is the mean of its groups' cross-entropies,
(1/G) Σ_g ℓ_g(β), as RVT's translation loss is, so the head weighs as one sample per sample
when it shares T with other heads.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._arrays import is_torch_tensor, to_numpy
from .._validate import check_bool


class TemperatureBoundWarning(RuntimeWarning):
    """The NLL minimum over T lay outside the bounds given to :func:`fit_temperature`."""

DEFAULT_BOUNDS = (1e-2, 1e2)
"""Temperatures searched by default: T ∈ [0.01, 100]."""

WIDEST_BOUNDS = (1e-4, 1e4)
"""How far the search widens when the minimum lies outside the given bounds: T ∈ [1e-4, 1e4]."""

WIDEN_FACTOR = 10.0
"""Each widening multiplies (or divides) the bound that the minimum lies beyond by this."""

_LOSS_RTOL = 1e-13
"""Stop when the loss is certified within this fraction (per sample) of its minimum."""

CHUNK_ELEMENTS = 1 << 20
"""Logit values processed at once (4 MiB of float32): bounds the working memory of a fit."""


# ----------------------------------------------------------------------------- data sources
@dataclass
class _Chunk:
    logits: np.ndarray  # (n, K) float32 or float64, C-contiguous
    index_targets: np.ndarray | None  # (n,) int64, or None
    dist_targets: np.ndarray | None  # (n, K), or None
    weight: float = 1.0  # 1 / G: each row is one of a sample's G softmax groups


class _HeadSource:
    """One action head's calibration data, readable any number of times in row chunks."""

    def __init__(self, logits: Any, targets: Any, head: int, chunk_elements: int,
                 event_ndim: int | None = None) -> None:
        self.head = head
        self.chunk_elements = chunk_elements
        if event_ndim is not None and (isinstance(event_ndim, bool) or int(event_ndim) != event_ndim
                                       or event_ndim < 1):
            raise ValueError(f"head {head}: event_ndim must be a positive integer or None, got {event_ndim!r}")
        self.event_ndim = None if event_ndim is None else int(event_ndim)
        self._factory: Callable[[], Iterator[tuple[Any, Any]]]
        self.event_shape: tuple[int, ...] | None = None
        if targets is None:
            self._factory = _chunk_factory(logits, head)
        else:
            arr = to_numpy(logits, "logits")
            if arr.ndim < 2:
                raise ValueError(
                    f"logits of head {head} must have shape (N, K) or (N, *grid); got shape "
                    f"{arr.shape}. For a single sample add a leading axis: logits[None]."
                )
            self.event_shape = tuple(arr.shape[1:])
            self._factory = lambda: iter(((arr, targets),))

    @property
    def softmax_shape(self) -> tuple[int, ...]:
        """The shape of one softmax: a sample's trailing ``event_ndim`` axes (all of them by default)."""
        shape = self.event_shape or ()
        return shape[len(shape) - self.event_ndim:] if self.event_ndim is not None else shape

    def chunks(self) -> Iterator[_Chunk]:
        """Row chunks of (logits as (n, K), targets), validated for shape and range."""
        for logits, targets in self._factory():
            arr = to_numpy(logits, "logits")
            if arr.ndim < 2:
                raise ValueError(
                    f"each chunk of head {self.head} must have logits of shape (n, *grid); "
                    f"got {arr.shape}"
                )
            shape = tuple(arr.shape[1:])
            if self.event_shape is None:
                self.event_shape = shape
            elif shape != self.event_shape:
                raise ValueError(
                    f"head {self.head}: chunk logits have action shape {shape}, expected "
                    f"{self.event_shape} as in earlier chunks"
                )
            if arr.dtype.kind not in "fiu":
                raise ValueError(f"logits of head {self.head} must be real numbers, got {arr.dtype}")
            n = arr.shape[0]
            event, groups = shape, 1
            if self.event_ndim is not None and self.event_ndim > len(shape):
                raise ValueError(f"head {self.head}: event_ndim {self.event_ndim} exceeds the {len(shape)} axes of "
                                 f"a sample (shape {shape})")
            if self.event_ndim is not None and self.event_ndim < len(shape):
                event = shape[len(shape) - self.event_ndim:]
                groups = int(np.prod(shape[:len(shape) - self.event_ndim]))
                targets = _grouped_targets(targets, n, shape, groups, event, self.head)
            k = int(np.prod(event))
            flat = arr.reshape(n * groups, k)
            idx, dist = _check_targets(targets, n * groups, event, self.head)
            rows = max(1, self.chunk_elements // max(k, 1))
            for start in range(0, n * groups, rows):
                stop = min(n * groups, start + rows)
                part = flat[start:stop]
                dtype = np.float64 if part.dtype == np.float64 else np.float32
                part = np.ascontiguousarray(part, dtype=dtype)
                yield _Chunk(
                    part,
                    None if idx is None else idx[start:stop],
                    None if dist is None else np.ascontiguousarray(dist[start:stop], dtype=dtype),
                    1.0 / groups,
                )


def _grouped_targets(targets: Any, n: int, shape: tuple[int, ...], groups: int, event: tuple[int, ...],
                     head: int) -> np.ndarray:
    """Targets of n samples with ``groups`` softmaxes each, as n · groups rows: flat indices
    within each group (n, *group_shape), or distributions shaped like the logits (n, *shape)."""
    t = to_numpy(targets, "targets")
    group_shape = shape[:len(shape) - len(event)]
    if t.shape == (n, *group_shape):
        return t.reshape(n * groups)
    if t.shape == (n, *shape):
        return t.reshape(n * groups, *event)
    raise ValueError(f"head {head}: with {groups} softmax groups of shape {event} per sample, targets must "
                     f"be flat indices {(n, *group_shape)} or distributions {(n, *shape)}; got {t.shape}")


def _chunk_factory(source: Any, head: int) -> Callable[[], Iterator[tuple[Any, Any]]]:
    """A zero-argument function giving a fresh iterator of (logits, targets) chunks."""
    if callable(source):
        return lambda: iter(source())
    if isinstance(source, np.ndarray) or is_torch_tensor(source):
        raise ValueError(
            f"head {head}: logits given without targets; pass targets=..., or pass an iterable "
            f"of (logits, targets) chunks"
        )
    try:
        probe = iter(source)
    except TypeError as exc:
        raise ValueError(
            f"head {head}: expected logits with targets, or an iterable of (logits, targets) "
            f"chunks; got {type(source).__name__}"
        ) from exc
    if probe is source:
        raise ValueError(
            f"head {head}: a one-shot iterator cannot be read more than once, and fitting T "
            f"needs several passes; pass a list of chunks or a zero-argument function that "
            f"returns a fresh iterator"
        )
    return lambda: iter(source)


def _check_targets(
    targets: Any, n: int, event_shape: tuple[int, ...], head: int
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Validate targets: flat indices (n,) or distributions of shape (n, *event_shape)."""
    t = to_numpy(targets, "targets")
    k = int(np.prod(event_shape))
    if t.shape == (n,):
        if t.dtype.kind not in "iu":
            if t.dtype.kind == "f" and np.all(np.isfinite(t)) and np.all(t == np.round(t)):
                t = t.astype(np.int64)
            else:
                raise ValueError(
                    f"head {head}: targets of shape ({n},) must be integer flat indices, got "
                    f"dtype {t.dtype}"
                )
        t = t.astype(np.int64, copy=False)
        if n and (t.min() < 0 or t.max() >= k):
            bad = int(t[(t < 0) | (t >= k)][0])
            raise ValueError(
                f"head {head}: target index {bad} is out of range for {k} actions "
                f"(action shape {event_shape})"
            )
        return t, None
    if t.shape == (n, *event_shape) and event_shape != ():
        if t.dtype.kind != "f":
            raise ValueError(f"head {head}: target distributions must be floats, got {t.dtype}")
        q = t.reshape(n, k)
        if not np.all(np.isfinite(q)) or (q.size and q.min() < 0):
            raise ValueError(f"head {head}: target distributions must be finite and non-negative")
        sums = q.sum(axis=1, dtype=np.float64)
        if n and np.max(np.abs(sums - 1.0)) > 1e-3:
            i = int(np.argmax(np.abs(sums - 1.0)))
            raise ValueError(
                f"head {head}: target distribution of sample {i} sums to {sums[i]:.6g}, not 1; "
                f"normalise targets before fitting"
            )
        return None, q
    raise ValueError(
        f"head {head}: targets must be flat indices of shape ({n},) or distributions of shape "
        f"{(n, *event_shape)} like the logits; got shape {t.shape}"
    )


# ----------------------------------------------------------------------------- the loss
@dataclass
class _PassResult:
    loss: float  # Σ over samples and heads of ℓ_i(β)
    grad: float
    hess: float
    n_samples: list[int] = field(default_factory=list)  # per head


def _row_constants(chunk: _Chunk) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row: max logit m, target mass Σq, and target logit Σ q z (shifted by m)."""
    z = chunk.logits
    m = z.max(axis=1).astype(np.float64)
    if chunk.index_targets is not None:
        rows = np.arange(z.shape[0])
        tz = z[rows, chunk.index_targets].astype(np.float64) - m
        mass = np.ones(z.shape[0])
    else:
        q = chunk.dist_targets
        mass = q.sum(axis=1, dtype=np.float64)
        tz = np.einsum("ij,ij->i", q, z, dtype=np.float64) - mass * m
    return m, mass, tz


def _loss_pass(sources: Sequence[_HeadSource], beta: float, validate: bool) -> _PassResult:
    """ℓ, ℓ' and ℓ'' summed over every sample of every head, at β."""
    with np.errstate(invalid="ignore", over="ignore"):
        return _loss_pass_unchecked(sources, beta, validate)


def _loss_pass_unchecked(sources: Sequence[_HeadSource], beta: float, validate: bool) -> _PassResult:
    loss = grad = hess = 0.0
    counts = []
    for src in sources:
        n_head = 0
        u = w = None
        for chunk in src.chunks():
            z = chunk.logits
            if u is None or u.shape != z.shape or u.dtype != z.dtype:
                u = np.empty_like(z)
                w = np.empty_like(z)
            m, mass, tz = _row_constants(chunk)
            np.subtract(z, m.astype(z.dtype)[:, None], out=u)
            np.multiply(u, z.dtype.type(beta), out=w)
            np.exp(w, out=w)
            # Row sums in the chunk's precision (pairwise / SIMD accumulation, relative error
            # ~1e-7 for float32), widened to float64 afterwards: 3x faster than summing in float64.
            s0 = w.sum(axis=1).astype(np.float64)
            s1 = np.einsum("ij,ij->i", w, u).astype(np.float64)
            np.multiply(w, u, out=w)
            s2 = np.einsum("ij,ij->i", w, u).astype(np.float64)
            if validate and not (
                np.all(np.isfinite(m)) and np.all(np.isfinite(s1)) and np.all(np.isfinite(s2))
            ):
                bad = int(np.flatnonzero(~(np.isfinite(m) & np.isfinite(s1) & np.isfinite(s2)))[0])
                raise ValueError(
                    f"logits of head {src.head} contain NaN or inf values "
                    f"(sample {n_head + bad} of that head)"
                )
            mean_u = s1 / s0
            # ℓ_i = Σq·(βm + log s0) − β Σqz; with z shifted by m the βm terms cancel.
            w8 = chunk.weight
            loss += w8 * float(np.sum(mass * np.log(s0) - beta * tz))
            grad += w8 * float(np.sum(mass * mean_u - tz))
            hess += w8 * float(np.sum(mass * np.maximum(s2 / s0 - mean_u**2, 0.0)))
            n_head += z.shape[0] * w8
        counts.append(int(round(n_head)))
    return _PassResult(loss, grad, hess, counts)


# ----------------------------------------------------------------------------- the result
@dataclass(frozen=True)
class TemperatureFit:
    """A fitted temperature: p̃ = softmax(logits / T).

    ``nll_before`` and ``nll_after`` are mean negative log-likelihoods per calibration sample
    (nats, summed over heads when several share T) at T = 1 and at the fitted T. ``bounds`` is
    the range of T finally searched (wider than requested when the minimum lay outside it);
    ``at_bound`` says T is an end of it with the NLL still falling beyond (no minimum found).
    """

    temperature: float
    nll_before: float
    nll_after: float
    n_samples: int
    iterations: int
    converged: bool
    at_bound: bool
    event_shapes: tuple[tuple[int, ...], ...]
    bounds: tuple[float, float] = DEFAULT_BOUNDS

    @property
    def beta(self) -> float:
        """Inverse temperature β = 1/T."""
        return 1.0 / self.temperature

    def apply(self, logits: Any, event_ndim: int | None = None) -> Any:
        """Calibrated probabilities softmax(logits / T) over the action axes.

        The action axes are the trailing ``event_ndim`` axes; by default as many as the fitted
        head whose action shape matches the trailing shape of ``logits``. Numpy in, numpy out;
        a torch tensor in gives a torch tensor out (same device and dtype).
        """
        return apply_temperature(logits, self.temperature, self._event_ndim(logits, event_ndim))

    def _event_ndim(self, logits: Any, event_ndim: int | None) -> int:
        if event_ndim is not None:
            return event_ndim
        shape = tuple(logits.shape)
        for ev in self.event_shapes:
            if len(ev) <= len(shape) and shape[len(shape) - len(ev):] == ev:
                return len(ev)
        raise ValueError(
            f"logits of shape {shape} match none of the fitted action shapes "
            f"{list(self.event_shapes)}; pass event_ndim explicitly"
        )


def apply_temperature(logits: Any, temperature: float, event_ndim: int = 1, *, head: str | None = None) -> Any:
    """softmax(logits / T) over the trailing ``event_ndim`` axes (numpy or torch).

    ValueError, naming ``head`` where the caller gives it (the decoder and
    :meth:`~uanb.calibration.PolicyCalibration.transform` do): an empty batch (a leading axis
    of 0 samples), an empty action grid, and logits holding NaN or ±inf, numpy and torch alike
    (softmax would turn them into NaN probabilities that a selector reads as some action).
    """
    if not temperature > 0 or not math.isfinite(temperature):
        raise ValueError(f"temperature must be a positive finite number, got {temperature}")
    what = "logits" if head is None else f"logits of head {head!r}"
    shape = tuple(logits.shape)
    if not 1 <= event_ndim <= len(shape):
        raise ValueError(f"event_ndim must be in 1..{len(shape)} for shape {shape}, got {event_ndim}")
    lead = shape[: len(shape) - event_ndim]
    if 0 in lead:
        raise ValueError(f"{what}: the batch is empty (shape {shape}: no sample along the leading axes "
                         f"{lead}); give at least one sample of action shape {shape[len(lead):]}")
    if 0 in shape[len(lead):]:
        raise ValueError(f"{what}: the action grid is empty (shape {shape}, action axes {shape[len(lead):]}); "
                         f"every action axis needs at least one cell")
    if is_torch_tensor(logits):
        if not bool(logits.isfinite().all()):
            _refuse_non_finite(what, int(logits.isnan().sum()), int(logits.numel()))
        flat = (logits / temperature).reshape(*lead, -1)
        return flat.softmax(dim=-1).reshape(shape)
    arr = np.asarray(logits)
    if not np.all(np.isfinite(arr)):
        _refuse_non_finite(what, int(np.isnan(arr).sum()), int(arr.size))
    dtype = np.float64 if arr.dtype == np.float64 else np.float32
    flat = arr.reshape(*lead, -1).astype(dtype) / dtype(temperature)
    flat -= flat.max(axis=-1, keepdims=True)
    np.exp(flat, out=flat)
    flat /= flat.sum(axis=-1, keepdims=True)
    return flat.reshape(shape)


def _refuse_non_finite(what: str, nans: int, size: int) -> None:
    """ValueError: ``what`` holds NaN (``nans`` of ``size`` values) or, if none, infinite values."""
    found = f"{nans} NaN of {size} values" if nans else f"±inf, no NaN, among {size} values"
    raise ValueError(f"{what} contain NaN or inf values ({found}); logits must be finite real numbers "
                     f"(check the head's forward pass and its inputs)")


def divide_probabilities(logits: Any, temperature: float, event_ndim: int = 1, *,
                         head: str | None = None) -> Any:
    """softmax(softmax(logits) / T) over the trailing ``event_ndim`` axes: what the authors'
    PerAct deployment code computed (it divides the *probabilities* by T, then applies a second
    softmax), not the paper's calibrated model softmax(logits / T) (:func:`apply_temperature`).

    The second softmax's inputs lie in [0, 1/T], so any two actions differ by at most a factor
    e^{1/T}: over 125 000 voxels the result is almost uniform, and a neighbourhood sum over it
    counts above-average voxels rather than weighing probability mass. Refuses what
    :func:`apply_temperature` refuses, naming ``head``.
    """
    return apply_temperature(apply_temperature(logits, 1.0, event_ndim, head=head), temperature, event_ndim,
                             head=head)


# ----------------------------------------------------------------------------- the fit
@dataclass
class _Newton:
    """Where a safeguarded Newton run on ℓ'(β) = 0 stopped: β, its pass, the bracket, passes."""

    beta: float
    current: _PassResult
    lo: float
    hi: float
    passes: int
    converged: bool


def _newton(sources: Sequence[_HeadSource], lo: float, hi: float, beta: float, current: _PassResult,
            n: int, rtol: float, max_iter: int) -> _Newton:
    """Safeguarded Newton on β inside [lo, hi], from β (whose pass is ``current``).

    ℓ is convex in β, so the sign of ℓ'(β) says on which side the minimum lies and shrinks
    the bracket; a Newton step that leaves the bracket goes to the end it crossed if that end
    is untested (the minimum may lie beyond it), else to the bracket's geometric midpoint.
    """
    passes = 0
    ends_open = [True, True]  # neither end of the bracket evaluated yet
    for _ in range(max_iter):
        g, h = current.grad, current.hess
        if beta in (lo, hi):
            ends_open[beta == hi] = False
        if g > 0:
            hi = beta
        elif g < 0:
            lo = beta
        else:
            return _Newton(beta, current, lo, hi, passes, True)
        if (hi - lo) <= rtol * beta:
            return _Newton(beta, current, lo, hi, passes, True)
        # Convexity certifies f(β) − min f ≤ |ℓ'(β)| · (hi − lo): stop once that is negligible.
        if abs(g) * (hi - lo) <= _LOSS_RTOL * max(n, abs(current.loss)):
            return _Newton(beta, current, lo, hi, passes, True)
        newton = beta - g / h if h > 0 else math.nan
        if lo < newton < hi:
            step = newton
        elif ends_open[0] and newton <= lo:  # predicted beyond an untested end: test that end
            step = lo
        elif ends_open[1] and newton >= hi:
            step = hi
        else:
            step = math.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)
        if abs(step - beta) <= rtol * beta:
            return _Newton(beta, current, lo, hi, passes, True)
        beta = step
        current = _loss_pass(sources, beta, validate=False)
        passes += 1
    return _Newton(beta, current, lo, hi, passes, False)


def fit_temperature(
    logits: Any,
    targets: Any = None,
    *,
    bounds: tuple[float, float] = DEFAULT_BOUNDS,
    widen: bool = True,
    rtol: float = 1e-7,
    max_iter: int = 60,
    chunk_elements: int = CHUNK_ELEMENTS,
    event_ndim: int | Sequence[int | None] | None = None,
) -> TemperatureFit:
    """Fit one temperature T minimising the calibration set's mean NLL of softmax(logits / T).

    Parameters
    ----------
    logits
        ``(N, K)`` or ``(N, *grid)`` array, memmap or tensor; or a re-iterable of
        ``(logits_chunk, targets_chunk)`` pairs (a list, or a zero-argument function returning
        a fresh iterator) with ``targets=None``; or a list of either, one per action head, to
        fit one T shared by all heads (the loss is the sum of the heads' NLLs).
    targets
        Flat action indices ``(N,)``, or target distributions shaped like the logits (e.g.
        Gaussian heatmaps); a list matching ``logits`` when several heads share T.
    bounds
        Range of temperatures searched, ``(T_min, T_max)``, both > 0.
    widen
        When the NLL still falls at a bound (the minimum lies outside ``bounds``), widen the
        search ×10 at a time on that side, up to ``WIDEST_BOUNDS`` (or ``bounds`` where wider),
        and warn (:class:`TemperatureBoundWarning`) with the T found. ``widen=False`` keeps T
        inside ``bounds``.
    rtol
        Stop when the Newton step changes β by less than ``rtol · β``.
    event_ndim
        The trailing axes of one softmax (one per head when several share T; None: all of a
        sample's axes). Fewer axes than a sample has make the leading ones softmax groups
        whose cross-entropies are averaged per sample (RVT's five views: ``event_ndim=2`` on
        logits of shape (N, 5, H, W)); index targets are then (N, 5) flat indices per view.

    If the minimum lies beyond the widest bounds searched (a perfectly separated calibration
    set: the NLL falls all the way to T → 0), T is that bound, ``at_bound=True``,
    ``converged=False``, and a :class:`TemperatureBoundWarning` names the bound and the sign
    of dNLL/dT there. ``converged=True`` means T is a minimum inside the searched range.
    """
    widen = check_bool(widen, "widen")
    sources = _make_sources(logits, targets, chunk_elements, event_ndim)
    t_min, t_max = _check_bounds(bounds)
    first = _loss_pass(sources, 1.0, validate=True)
    n = _sample_count(first.n_samples)
    if first.grad == 0 and first.hess == 0:
        raise ValueError("every calibration sample has constant logits: no temperature fits them")
    nll_before = first.loss / n

    lo, hi = 1.0 / t_max, 1.0 / t_min  # the bracket in β = 1/T
    span = [lo, hi]  # every β searched so far
    lo_limit = 1.0 / max(t_max, WIDEST_BOUNDS[1]) if widen else lo
    hi_limit = 1.0 / min(t_min, WIDEST_BOUNDS[0]) if widen else hi
    beta = min(max(1.0, lo), hi)
    current = first if beta == 1.0 else _loss_pass(sources, beta, validate=False)
    iterations = 1 if beta == 1.0 else 2
    outside: tuple[float, bool] | None = None  # (requested bound β the minimum lay beyond, low side)
    at_bound = False
    while True:
        run = _newton(sources, lo, hi, beta, current, n, rtol, max_iter)
        beta, current, converged = run.beta, run.current, run.converged
        iterations += run.passes
        g = current.grad
        low_side = g > 0 and run.lo == lo  # the minimum may lie below lo (T above T_max)
        if not (low_side or (g < 0 and run.hi == hi)):
            break
        bound, limit = (lo, lo_limit) if low_side else (hi, hi_limit)
        edge = current if beta == bound else _loss_pass(sources, bound, validate=False)
        iterations += 0 if edge is current else 1
        if edge.grad * g < 0:  # ℓ' changes sign between β and the bound: the minimum is inside
            break
        outside = (bound, low_side) if outside is None else outside
        if edge.grad == 0 and bound != limit:  # flat to the bound (e^{βu} underflows): no minimum
            edge, bound = _loss_pass(sources, limit, validate=False), limit
            iterations += 1
        span = [min(span[0], bound), max(span[1], bound)]
        if bound == limit:
            beta, current, converged, at_bound = bound, edge, False, True
            break
        lo, hi = (max(bound / WIDEN_FACTOR, lo_limit), bound) if low_side else \
            (bound, min(bound * WIDEN_FACTOR, hi_limit))
        span = [min(span[0], lo), max(span[1], hi)]
        beta, current = bound, edge
    searched = (1.0 / span[1], 1.0 / span[0])
    if outside is not None:
        _warn_about_bounds(bounds, searched, 1.0 / beta, at_bound, 1.0 / outside[0], outside[1])
    return TemperatureFit(
        temperature=1.0 / beta,
        nll_before=nll_before,
        nll_after=current.loss / n,
        n_samples=n,
        iterations=iterations,
        converged=converged,
        at_bound=at_bound,
        event_shapes=tuple(s.softmax_shape for s in sources),
        bounds=searched,
    )


def _warn_about_bounds(bounds: tuple[float, float], searched: tuple[float, float], temperature: float,
                       at_bound: bool, outside: float, rising: bool) -> None:
    """The TemperatureBoundWarning of a fit whose minimum lay beyond the bound T = ``outside``.

    ``rising``: the NLL fell towards larger T there (dNLL/dT < 0), else towards smaller T.
    """
    slope = ("dNLL/dT < 0 (the NLL still falls as T grows)" if rising else
             "dNLL/dT > 0 (the NLL still falls as T shrinks)")
    requested = f"the requested bounds T ∈ [{bounds[0]:.4g}, {bounds[1]:.4g}]"
    if at_bound:
        why = ("the logits may carry almost no information about the targets" if rising else
               "every calibration target may already be the most likely action (a perfectly "
               "separated or too small calibration set)")
        widened = "" if searched == tuple(float(b) for b in bounds) else f", widened from {requested}"
        message = (f"the fitted temperature {temperature:.4g} lies on the search bound "
                   f"(T ∈ [{searched[0]:.4g}, {searched[1]:.4g}]{widened}): there {slope}, so the "
                   f"NLL minimum lies beyond it and T is a bound, not a minimum (at_bound=True, "
                   f"converged=False); {why}")
    else:
        message = (f"the NLL minimum lies outside {requested}: at T = {outside:.4g}, {slope}; the "
                   f"search was widened to T ∈ [{searched[0]:.4g}, {searched[1]:.4g}] and found "
                   f"T = {temperature:.6g}. Pass bounds that contain it to fit without this "
                   f"warning, or widen=False to keep T inside the bounds")
    warnings.warn(message, TemperatureBoundWarning, stacklevel=3)


def nll_profile(
    logits: Any,
    targets: Any = None,
    temperatures: Sequence[float] = (1.0,),
    *,
    chunk_elements: int = CHUNK_ELEMENTS,
    event_ndim: int | Sequence[int | None] | None = None,
) -> np.ndarray:
    """Mean NLL per sample of softmax(logits / T) at each T (same inputs as fit_temperature)."""
    sources = _make_sources(logits, targets, chunk_elements, event_ndim)
    out = []
    for i, t in enumerate(temperatures):
        if not t > 0 or not math.isfinite(t):
            raise ValueError(f"temperatures must be positive and finite, got {t}")
        res = _loss_pass(sources, 1.0 / float(t), validate=i == 0)
        out.append(res.loss / _sample_count(res.n_samples))
    return np.asarray(out)


def _make_sources(logits: Any, targets: Any, chunk_elements: int,
                  event_ndim: int | Sequence[int | None] | None = None) -> list[_HeadSource]:
    if chunk_elements < 1:
        raise ValueError(f"chunk_elements must be positive, got {chunk_elements}")
    heads_given = isinstance(logits, (list, tuple)) and (
        isinstance(targets, (list, tuple)) or targets is None and _looks_like_head_list(logits)
    )
    if heads_given:
        tlist = list(targets) if targets is not None else [None] * len(logits)
        if len(tlist) != len(logits):
            raise ValueError(
                f"got {len(logits)} heads of logits but {len(tlist)} heads of targets"
            )
        if not logits:
            raise ValueError("the list of heads is empty")
        ndims = list(event_ndim) if isinstance(event_ndim, (list, tuple)) else [event_ndim] * len(logits)
        if len(ndims) != len(logits):
            raise ValueError(f"got {len(logits)} heads of logits but {len(ndims)} event_ndim values")
        return [_HeadSource(lg, tg, i, chunk_elements, e)
                for i, (lg, tg, e) in enumerate(zip(logits, tlist, ndims))]
    if isinstance(event_ndim, (list, tuple)):
        raise ValueError("event_ndim is a list, but the logits are one head")
    return [_HeadSource(logits, targets, 0, chunk_elements, event_ndim)]


def _looks_like_head_list(logits: Sequence[Any]) -> bool:
    """A list whose items are chunk sources themselves (callables or lists of pairs)."""
    return bool(logits) and all(
        callable(x) or (isinstance(x, (list, tuple)) and x and isinstance(x[0], tuple)) for x in logits
    )


def _check_bounds(bounds: tuple[float, float]) -> tuple[float, float]:
    t_min, t_max = (float(b) for b in bounds)
    if not (0 < t_min < t_max < math.inf):
        raise ValueError(f"bounds must satisfy 0 < T_min < T_max < inf, got {bounds}")
    return t_min, t_max


def _sample_count(counts: list[int]) -> int:
    if not counts or min(counts) == 0:
        raise ValueError("the calibration set is empty: at least one sample is needed")
    if len(set(counts)) > 1:
        raise ValueError(
            f"heads sharing a temperature must have the same number of samples; got {counts}"
        )
    return counts[0]


class TemperatureScaler:
    """scikit-learn style wrapper: ``TemperatureScaler().fit(logits, y).transform(logits)``.

    Fitted state carries a trailing underscore (``temperature_``, ``fit_``); using the scaler
    before ``fit`` raises.
    """

    def __init__(self, bounds: tuple[float, float] = DEFAULT_BOUNDS, widen: bool = True) -> None:
        self.bounds = bounds
        self.widen = widen

    def fit(self, logits: Any, targets: Any = None) -> "TemperatureScaler":
        self.fit_ = fit_temperature(logits, targets, bounds=self.bounds, widen=self.widen)
        self.temperature_ = self.fit_.temperature
        return self

    def transform(self, logits: Any, event_ndim: int | None = None) -> Any:
        if not hasattr(self, "fit_"):
            raise RuntimeError("this TemperatureScaler is not fitted yet; call fit(logits, targets)")
        return self.fit_.apply(logits, event_ndim)


def iter_row_chunks(logits: Any, targets: Any, rows: int) -> Callable[[], Iterable[tuple[Any, Any]]]:
    """A re-iterable chunk source over (memory-mapped) arrays, ``rows`` samples at a time."""
    if rows < 1:
        raise ValueError(f"rows must be positive, got {rows}")

    def chunks() -> Iterator[tuple[Any, Any]]:
        for start in range(0, len(logits), rows):
            yield logits[start:start + rows], targets[start:start + rows]

    return chunks
