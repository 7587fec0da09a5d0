"""Deployment methods: named, serialisable configurations of temperature and selector.

A method says, for every action head of a policy, which temperature to apply (T = 1, or the
temperature fitted for this policy and task on calibration demonstrations) and how to choose
an action from the calibrated probabilities: greedy (eq. 1 of the paper), exact
uncertainty-aware selection (Algorithm 1), the sparse variant (Algorithm 2) or a Gaussian blur
(RVT). ``heads`` restricts the selector to some heads (the authors ran CLIPort's UA on the pick
head only); the other heads are decoded greedily.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from .asking import check_rule

SELECTORS = ("greedy", "ua", "sparse", "gaussian")
#: "one": softmax(z); "fitted": softmax(z / T), the paper's calibrated model; "fitted_on_probabilities":
#: softmax(softmax(z) / T), what the authors' PerAct code deployed (:func:`uanb.calibration.divide_probabilities`)
TEMPERATURE_MODES = ("one", "fitted", "fitted_on_probabilities")
#: how a blur treats a grid's edges: "grid" wraps the axes the head's Grid calls periodic (the
#: right choice for angles) and zero-pads the others; "zero" zero-pads every axis (what RVT's
#: code did on its rotation axes)
PADDINGS = ("grid", "zero")
#: what σ is measured in: "grid", the head grid's units (metres, pixels, degrees); "cells", a
#: count of cells on every head (RVT's σ = 3 on its views and its rotation bins alike)
SIGMA_UNITS = ("grid", "cells")


@dataclass(frozen=True)
class Method:
    """One way of deploying a policy. ``tau`` and ``sigma`` are in the head's grid units
    (the ``spacing`` of its :class:`uanb.geometry.Grid`: metres, pixels or degrees), for every
    selector; ``radius`` (Gaussian) and the ``sparse`` settings (``search_size``,
    ``search_step``, ``k``) are counts of cells. ``padding`` and ``sigma_unit`` (Gaussian only):
    see :data:`PADDINGS` and :data:`SIGMA_UNITS`."""

    name: str
    selector: str = "greedy"
    temperature: str = "one"
    heads: tuple[str, ...] | None = None
    tau: float | None = None
    metric: str = "l2"
    closed: bool = False
    sigma: float | None = None
    radius: int | None = None
    sparse: dict[str, Any] = field(default_factory=dict)
    padding: str = "grid"
    sigma_unit: str = "grid"
    #: asking for help (:mod:`uanb.evaluate.asking`): the deciding head and its trigger; empty: never ask
    ask: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("a method needs a name")
        object.__setattr__(self, "ask", check_rule(self.ask, self.name))
        if self.padding not in PADDINGS:
            raise ValueError(f"method {self.name!r}: padding must be one of {PADDINGS}, got {self.padding!r}")
        if self.padding != "grid" and self.selector != "gaussian":
            raise ValueError(f"method {self.name!r}: padding {self.padding!r} applies to the gaussian selector only")
        if self.sigma_unit not in SIGMA_UNITS:
            raise ValueError(f"method {self.name!r}: sigma_unit must be one of {SIGMA_UNITS}, got {self.sigma_unit!r}")
        if self.sigma_unit != "grid" and self.selector != "gaussian":
            raise ValueError(f"method {self.name!r}: sigma_unit {self.sigma_unit!r} applies to the gaussian "
                             f"selector only")
        if self.selector not in SELECTORS:
            raise ValueError(f"method {self.name!r}: selector must be one of {SELECTORS}, got {self.selector!r}")
        if self.temperature not in TEMPERATURE_MODES:
            raise ValueError(
                f"method {self.name!r}: temperature must be one of {TEMPERATURE_MODES}, got {self.temperature!r}")
        tau_ok = self.tau is not None and math.isfinite(self.tau) and self.tau > 0
        if self.selector in ("ua", "sparse") and not tau_ok:
            raise ValueError(f"method {self.name!r}: selector {self.selector!r} needs a positive tau, got {self.tau}")
        if self.selector == "gaussian" and not (self.sigma is not None and self.sigma > 0):
            raise ValueError(f"method {self.name!r}: the gaussian selector needs a positive sigma, got {self.sigma}")
        if self.heads is not None:
            object.__setattr__(self, "heads", tuple(self.heads))
        object.__setattr__(self, "sparse", dict(self.sparse))

    def applies_to(self, head: str) -> bool:
        """Whether the selector (not greedy) decodes ``head``."""
        return self.selector != "greedy" and (self.heads is None or head in self.heads)

    @property
    def uses_fitted_temperatures(self) -> bool:
        """Whether the method applies the temperatures fitted on calibration demonstrations."""
        return self.temperature in ("fitted", "fitted_on_probabilities")

    @property
    def divides_probabilities(self) -> bool:
        """Whether T divides the probabilities (then a second softmax) instead of the logits."""
        return self.temperature == "fitted_on_probabilities"

    def temperature_for(self, head: str, fitted: Mapping[str, float]) -> float:
        """T for ``head``: its fitted temperature if the method uses them, else 1.

        The one place this rule lives; a fitted method without ``head`` in ``fitted`` raises.
        """
        if not self.uses_fitted_temperatures:
            return 1.0
        if head not in fitted:
            raise ValueError(
                f"method {self.name!r} uses fitted temperatures but none is stored for head "
                f"{head!r} (have {sorted(fitted)}); run the calibration step first")
        return float(fitted[head])

    def temperatures_used(self, fitted: Mapping[str, float]) -> dict[str, float]:
        """The fitted temperatures this method applies (every head's), or {} at T = 1."""
        return {k: float(v) for k, v in fitted.items()} if self.uses_fitted_temperatures else {}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (``from_dict`` inverts it). ``padding``, ``sigma_unit`` and ``ask``
        appear only when they are not the default, so the descriptions (and ids) of methods made
        before they existed hold."""
        d = asdict(self)
        d["heads"] = list(self.heads) if self.heads is not None else None
        for key in ("padding", "sigma_unit"):
            if d[key] == "grid":
                del d[key]
        if not d["ask"]:
            del d["ask"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Method":
        d = dict(d)
        if d.get("heads") is not None:
            d["heads"] = tuple(d["heads"])
        return cls(**d)

    @property
    def id(self) -> str:
        """A short stable hash of the whole configuration (name included)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:12]


def greedy() -> Method:
    """The baseline: argmax of every head (temperature is irrelevant to it)."""
    return Method("greedy")


def ua(tau: float, calibrated: bool = True, heads: tuple[str, ...] | None = None,
       metric: str = "l2", closed: bool = False, name: str | None = None) -> Method:
    """Exact uncertainty-aware selection (Algorithm 1) with fitted temperatures or T = 1."""
    label = name or f"ua_{'calibrated' if calibrated else 'uncalibrated'}"
    return Method(label, "ua", "fitted" if calibrated else "one", heads, float(tau), metric, closed)


def sparse(tau: float, calibrated: bool = True, heads: tuple[str, ...] | None = None,
           name: str | None = None, divide_probabilities: bool = False, **settings: Any) -> Method:
    """The paper's Algorithm 2 (PerAct's sparse search) with its settings (alpha, k, ...);
    ``divide_probabilities``: the authors' deployed variant, softmax(softmax(z) / T)."""
    label = name or f"sparse_{'calibrated' if calibrated else 'uncalibrated'}"
    if divide_probabilities and not calibrated:
        raise ValueError("dividing the probabilities by T needs the fitted temperatures (calibrated=True)")
    mode = "fitted_on_probabilities" if divide_probabilities else ("fitted" if calibrated else "one")
    return Method(label, "sparse", mode, heads, float(tau), sparse=settings)


def gaussian(sigma: float, radius: int | None = None, calibrated: bool = True,
             heads: tuple[str, ...] | None = None, name: str | None = None, padding: str = "grid",
             sigma_unit: str = "grid") -> Method:
    """RVT's variant: blur each view / rotation axis with a Gaussian, then argmax
    (``padding="zero"``: zero padding on periodic axes too, as RVT's code had it;
    ``sigma_unit="cells"``: σ counts cells on every head, as RVT's σ = 3 did)."""
    label = name or f"gaussian_{'calibrated' if calibrated else 'uncalibrated'}"
    return Method(label, "gaussian", "fitted" if calibrated else "one", heads, sigma=float(sigma), radius=radius,
                  padding=padding, sigma_unit=sigma_unit)


def check_unique(methods: list[Method]) -> None:
    """Refuse two methods with the same name: records are keyed by it."""
    names = [m.name for m in methods]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"method names must be unique; repeated: {dupes}")
