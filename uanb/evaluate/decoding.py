"""Head-by-head decoding: temperature, then the method's selector, with the head's geometry.

A policy calls :meth:`Decoder.choose` once per action head, in its own order, because a later
head may depend on an earlier choice (CLIPort's place map is computed around the chosen pick).
For each head the decoder computes p̃ = softmax(logits / T_head) over the head's grid (for the
authors' deployed PerAct variant, softmax(softmax(logits) / T_head)), picks an
index with the method's selector, and records the chosen cell's calibrated probability, the
mass within τ of it (for neighbourhood methods) and the entropy H(p̃) in nats. A decoder made
with ``keep=True`` also hands back, with each choice, the logits it was given and the calibrated
probabilities its selector saw (references, never copies), so figures never re-run a head.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._arrays import to_numpy
from ..calibration import apply_temperature, divide_probabilities
from ..calibration.neighbourhood import mass_within
from ..geometry import Grid, check_not_one_cell
from ..selection.multiview import MultiViewGrid
from .asking import decide
from .methods import Method

#: the committed methods that ran a one-cell neighbourhood (τ = 2 cm with d < τ on 2 cm voxels or
#: 2 cm candidate points: the argmax's own cell), by :attr:`Method.id`: the PerAct-style test arms
#: exact_T1, exact_cal and authors_division (``figures/paper/05_preregistration.json``) and the
#: τ = 2 cm methods of the committed PerAct- and RVT-style sweeps (``sparse_T1@2``,
#: ``sparse_cal@2``, ``exact_T1@2``, ``exact_cal@2``, ``authors_division@2``; RVT's ``exact_cal@2``
#: has the same description as PerAct's). The engine replays them as they ran, so a committed
#: study reruns as it was; every other one-cell method is refused (:func:`check_neighbourhood`)
COMMITTED_ONE_CELL_ARMS: frozenset[str] = frozenset({
    "fcd459f36269", "f64909c17c1d", "248bb325a7e9",  # the PerAct-style test arms
    "92f0da128edc", "9d1890eccf28", "0f5314583795", "36340f207784", "7c4533cd35f6",  # the sweeps at 2 cm
})


def check_neighbourhood(method: Method, head: str, grid: Grid | MultiViewGrid) -> None:
    """Refuse ``method`` on ``head`` when its neighbourhood on ``grid`` is the cell alone
    (:func:`uanb.geometry.check_not_one_cell`; Algorithm 2 always uses the open ball): UA would be
    greedy by construction. Gaussian kernels are checked by their selector; on a multi-view grid
    (RVT-style translation) Algorithm 1 runs over the candidate points, whose grid is checked.
    The committed methods of :data:`COMMITTED_ONE_CELL_ARMS` pass."""
    if isinstance(grid, MultiViewGrid):
        grid = grid.candidates
    if method.selector not in ("ua", "sparse") or not method.applies_to(head) or method.id in COMMITTED_ONE_CELL_ARMS:
        return
    try:
        sparse = method.selector == "sparse"
        check_not_one_cell(grid, float(method.tau), method.closed and not sparse, closable=not sparse)
    except ValueError as err:
        raise ValueError(f"method {method.name!r} on head {head!r}: {err}") from None


@dataclass(frozen=True)
class HeadChoice:
    """What one head chose and how sure it was."""

    head: str
    index: tuple[int, ...]
    greedy_index: tuple[int, ...]
    temperature: float
    confidence: float
    entropy: float
    neighbourhood_mass: float | None = None
    logits: np.ndarray | None = field(default=None, repr=False, compare=False)
    probs: np.ndarray | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        return {"head": self.head, "index": list(self.index), "greedy_index": list(self.greedy_index),
                "temperature": self.temperature, "confidence": self.confidence, "entropy": self.entropy,
                "neighbourhood_mass": self.neighbourhood_mass}


class DecodeCache:
    """What decoding computed from one logits array, for the next method that sees the same array.

    The methods of one (task, seed) often reach the same state; a policy that hands them the very
    same logits object there (the CLIPort-style policy's per-seed memo) lets them share p̃, the
    entropy, the greedy cell and each selector's choice. Entries are keyed by the array's
    identity (the entry holds the array, so the identity cannot be reused while cached) and
    the temperature; ``size`` entries are kept, least recently used dropped first.
    """

    def __init__(self, size: int = 16) -> None:
        from collections import OrderedDict

        self.size = int(size)
        self._entries: OrderedDict[tuple[int, float, bool], dict[str, Any]] = OrderedDict()

    def entry(self, logits: np.ndarray, temperature: float, on_probabilities: bool = False) -> dict[str, Any]:
        """The entry of (``logits``, T, where T applies): ``{"z": logits, ...}``, created empty when missing."""
        key = (id(logits), float(temperature), bool(on_probabilities))
        found = self._entries.get(key)
        if found is not None and found["z"] is logits:
            self._entries.move_to_end(key)
            return found
        found = self._entries[key] = {"z": logits}
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return found


class Decoder:
    """Decodes the heads of one step for one method, with per-head temperatures.

    ``keep``: attach each head's logits and calibrated probabilities to its :class:`HeadChoice`
    (off by default: records and speed are the same either way). ``cache``: a
    :class:`DecodeCache` shared with other decoders of the same (task, seed); the choices are
    the same with or without it, only faster when several methods see the same logits.
    """

    def __init__(self, method: Method, temperatures: Mapping[str, float] | None = None,
                 keep: bool = False, cache: DecodeCache | None = None,
                 ask_rng: np.random.Generator | None = None) -> None:
        self.method = method
        self.temperatures = dict(temperatures or {})
        self.keep = bool(keep)
        self.cache = cache
        self.choices: list[HeadChoice] = []
        #: the ask rule's decision on this step (:func:`uanb.evaluate.asking.decide`), once its head is decoded
        self.ask: dict[str, Any] | None = None
        self._ask_rng = ask_rng

    @property
    def asked(self) -> bool:
        """Whether this step's ask rule asked for help (False without a rule)."""
        return bool(self.ask and self.ask["asked"])

    def temperature(self, head: str) -> float:
        """T for ``head``, by the method's rule (:meth:`Method.temperature_for`)."""
        return self.method.temperature_for(head, self.temperatures)

    def probabilities(self, head: str, logits: Any, grid: Grid | MultiViewGrid) -> np.ndarray:
        """p̃ = softmax(logits / T_head) over ``grid`` (or softmax(softmax(logits) / T_head) for a
        method that divides the probabilities), what the selector sees (no choice recorded); one
        softmax per view on a :class:`~uanb.selection.multiview.MultiViewGrid`."""
        view = grid.view if isinstance(grid, MultiViewGrid) else grid
        return self._probabilities(head, _checked(head, logits, grid), self.temperature(head), view)

    def _probabilities(self, head: str, z: np.ndarray, t: float, grid: Grid) -> np.ndarray:
        """p̃ of ``head``'s logits ``z``; NaN or ±inf logits raise ValueError naming the head."""
        if self.method.divides_probabilities:
            return divide_probabilities(z, t, event_ndim=grid.ndim, head=head)
        return apply_temperature(z, t, event_ndim=grid.ndim, head=head)

    def choose(self, head: str, logits: Any, grid: Grid | MultiViewGrid) -> HeadChoice:
        """Select an index of ``grid`` for ``head`` from its logits (shape = grid.shape); for a
        :class:`~uanb.selection.multiview.MultiViewGrid`, an index of its candidate points."""
        if isinstance(grid, MultiViewGrid):
            return self._choose_multiview(head, logits, grid)
        z = _checked(head, logits, grid)
        t = self.temperature(head)
        divided = self.method.divides_probabilities
        e = self.cache.entry(z, t, divided) if self.cache is not None else {"z": z}
        if "p" not in e:
            e["p"] = p = self._probabilities(head, z, t, grid)
            e["greedy"] = tuple(int(i) for i in np.unravel_index(int(np.argmax(p)), grid.shape))
            e["entropy"] = entropy(np.log(np.maximum(p, np.finfo(p.dtype).tiny)), 1.0) if divided else entropy(z, t)
            e["selected"] = {}
        p, greedy_index = e["p"], e["greedy"]
        index, mass = greedy_index, None
        if self.method.applies_to(head):
            m = self.method
            key = (grid, m.selector, m.tau, m.metric, m.closed, m.sigma, m.radius, tuple(sorted(m.sparse.items())),
                   m.padding, m.sigma_unit)
            if key not in e["selected"]:
                index = select(m, p, grid)
                if m.tau is not None:
                    mass = min(1.0, mass_within(p, grid, index, m.tau, m.metric, m.closed))
                e["selected"][key] = (index, mass)
            index, mass = e["selected"][key]
        if self.method.ask and head == self.method.ask["head"]:
            self.ask = decide(self.method.ask, p, grid, index, e["entropy"], self._ask_rng)
        kept = {"logits": z, "probs": p} if self.keep else {}
        choice = HeadChoice(head, index, greedy_index, t, float(p[index]), e["entropy"], mass, **kept)
        self.choices.append(choice)
        return choice


    def _choose_multiview(self, head: str, logits: Any, grid: MultiViewGrid) -> HeadChoice:
        """RVT's translation: p̃_v = softmax(z_v / T) per view, the candidate points' scores
        s(x) = mean_v p̃_v(u_v(x)), greedy argmax s; the method's selector in its multi-view
        form (``gaussian``: blur each view, then recover; ``ua``: Algorithm 1 over s on the
        candidate grid, τ in its units). ``confidence`` is s at the chosen point and ``entropy``
        the largest of the views' entropies H(p̃_v) (nats)."""
        from ..selection.multiview import multiview_gaussian_select

        if self.method.ask and head == self.method.ask["head"]:
            raise ValueError(f"method {self.method.name!r}: asking for help decides on a head with one grid; "
                             f"{head!r} is decoded over several views")
        z = _checked(head, logits, grid)
        t = self.temperature(head)
        divided = self.method.divides_probabilities
        e = self.cache.entry(z, t, divided) if self.cache is not None else {"z": z}
        if "p" not in e:
            e["p"] = p = self._probabilities(head, z, t, grid.view)
            e["scores"] = scores = grid.sampler.scores(p)
            e["greedy"] = tuple(int(i) for i in np.unravel_index(int(np.argmax(scores)), scores.shape))
            logp = [np.log(np.maximum(pv, np.finfo(pv.dtype).tiny)) for pv in p]
            e["entropy"] = max(entropy(lv, 1.0) if divided else entropy(zv, t) for lv, zv in zip(logp, z))
            e["selected"] = {}
        p, scores, index = e["p"], e["scores"], e["greedy"]
        m = self.method
        if m.applies_to(head):
            key = ("multiview", m.selector, m.tau, m.metric, m.closed, m.sigma, m.radius, m.padding, m.sigma_unit)
            if key not in e["selected"]:
                if m.selector == "gaussian":
                    sigma = m.sigma if m.sigma_unit == "cells" else grid.view.cells(m.sigma, "sigma")
                    chosen = multiview_gaussian_select(p, grid.sampler, sigma, m.radius)
                elif m.selector == "ua":
                    from ..selection import ua_select

                    chosen = ua_select(scores, m.tau, metric=m.metric, closed=m.closed, grid=grid.candidates,
                                       allow_one_cell=m.id in COMMITTED_ONE_CELL_ARMS)
                else:
                    raise ValueError(f"method {m.name!r}: the {m.selector!r} selector has no multi-view form "
                                     f"(head {head!r}); use greedy, ua or gaussian")
                e["selected"][key] = tuple(int(i) for i in chosen)
            index = e["selected"][key]
        kept = {"logits": z, "probs": p} if self.keep else {}
        choice = HeadChoice(head, index, e["greedy"], t, float(scores[index]), e["entropy"], None, **kept)
        self.choices.append(choice)
        return choice


def _checked(head: str, logits: Any, grid: Grid | MultiViewGrid) -> np.ndarray:
    """``logits`` as a numpy array, refused unless its shape is the grid's."""
    z = to_numpy(logits, f"logits of head {head!r}")
    if tuple(z.shape) != grid.shape:
        raise ValueError(f"logits of head {head!r} have shape {z.shape}, its grid is {grid.shape}")
    return z


def entropy(logits: np.ndarray, temperature: float) -> float:
    """H(softmax(z / T)) in nats, as logsumexp(z/T) − E_p̃[z/T] (no log of tiny probabilities)."""
    dtype = np.float64 if logits.dtype == np.float64 else np.float32
    u = logits.reshape(-1) / dtype(temperature)
    u -= u.max()
    w = np.exp(u)
    s0 = float(w.sum())
    return float(np.log(s0) - float(np.dot(w, u)) / s0)


def select(method: Method, probs: np.ndarray, grid: Grid) -> tuple[int, ...]:
    """The method's selector on calibrated probabilities over ``grid``.

    Every selector gets the head's Grid, so τ and σ are read in its units (metres, pixels,
    degrees) and converted to cells by the grid itself. A one-cell neighbourhood is refused
    (ValueError), except for the committed arms of :data:`COMMITTED_ONE_CELL_ARMS`.
    """
    from .. import selection

    if method.padding == "zero":
        grid = dataclasses.replace(grid, periodic=(False,) * grid.ndim)
    replay = method.id in COMMITTED_ONE_CELL_ARMS
    if method.selector == "ua":
        idx = selection.ua_select(probs, method.tau, metric=method.metric, closed=method.closed, grid=grid,
                                  allow_one_cell=replay)
    elif method.selector == "sparse":
        idx = selection.ua_sparse_select(probs, method.tau, grid=grid, allow_one_cell=replay, **method.sparse)
    elif method.selector == "gaussian" and method.sigma_unit == "cells":
        idx = selection.gaussian_select(probs, method.sigma, radius=method.radius, periodic=grid.periodic)
    elif method.selector == "gaussian":
        idx = selection.gaussian_select(probs, method.sigma, radius=method.radius, grid=grid)
    else:
        idx = selection.greedy(probs)
    return tuple(int(i) for i in idx)
