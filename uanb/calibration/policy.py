"""A policy's calibration on one task: per-head temperatures, fitted and persisted in one store.

:class:`PolicyCalibration` has the scikit-learn shape: configure it with what it belongs to
(policy checkpoint, task, calibration-set size), ``fit`` it on each head's calibration logits
and expert indices, then ``transform`` logits into calibrated probabilities
p̃ = softmax(logits / T_head). Fitted state ends in ``_``: ``temperatures_`` ({head: T}) and
``diagnostics_`` ({head: mean NLL in nats at T = 1 and at the fit, rows, convergence}).
``shared=True`` fits one T for all heads on the sum of their NLLs (PerAct and RVT style).

Which temperature a deployment *method* applies to a head (T = 1 or the fitted one) is the
method's rule (:meth:`uanb.evaluate.Method.temperature_for`); this object only holds the fits.

:class:`CalibrationStore` keeps every fit of a study in one JSON file, keyed by
(checkpoint, task, calibration-set size, split), with the seeds it was fitted on.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..artifacts import to_jsonable, write_atomic
from .temperature import TemperatureFit, apply_temperature, fit_temperature, nll_profile


@dataclass
class PolicyCalibration:
    """Per-head temperatures of one policy checkpoint on one task from ``n_demos`` demonstrations."""

    checkpoint_hash: str
    task: str
    n_demos: int
    split: str = "calibration"
    shared: bool = False
    heads: tuple[str, ...] | None = None  # fit only these heads (None: every head given to fit)
    seeds: list[int] = field(default_factory=list)  # the demonstrations' seeds (provenance)
    temperatures_: dict[str, float] = field(default_factory=dict, init=False)
    diagnostics_: dict[str, dict[str, Any]] = field(default_factory=dict, init=False)

    @property
    def key(self) -> str:
        """The store key: ``checkpoint|task|n_demos|split``."""
        return f"{self.checkpoint_hash}|{self.task}|{self.n_demos}|{self.split}"

    @property
    def fitted(self) -> bool:
        return bool(self.temperatures_)

    def fit(self, data: Mapping[str, Any], event_ndim: Mapping[str, int] | None = None) -> "PolicyCalibration":
        """Fit from ``{head: (logits, targets)}`` or ``{head: chunk source}`` (a re-iterable of
        (logits, targets) pairs, see :func:`uanb.calibration.fit_temperature`). ``event_ndim``:
        per head, the trailing axes of one softmax where a head holds several per sample (RVT's
        views); their cross-entropies are averaged per sample."""
        ndim = dict(event_ndim or {})
        if isinstance(self.heads, str):
            raise ValueError(f"heads must be a tuple of head names, got the string {self.heads!r}; "
                             f"write heads=({self.heads!r},)")
        missing = [h for h in (self.heads or ()) if h not in data]
        if missing:
            raise ValueError(f"task {self.task!r}: heads {missing} were asked for but have no data "
                             f"(data holds {sorted(data)})")
        names = [h for h in data if self.heads is None or h in self.heads]
        if not names:
            raise ValueError(f"task {self.task!r}: no head to calibrate among {sorted(data)} "
                             f"(asked for {self.heads})")

        def args(h: str) -> tuple[Any, Any]:
            d = data[h]
            return (d[0], d[1]) if isinstance(d, tuple) else (d, None)

        if self.shared:
            pairs = [args(h) for h in names]
        # the fitted state is set only once every head has fitted: a fit that raises part-way
        # leaves the object as it was
        temps: dict[str, float] = {}
        diags: dict[str, dict[str, Any]] = {}
        if self.shared:
            pairs = [args(h) for h in names]
            fit = fit_temperature([lg for lg, _ in pairs], [tg for _, tg in pairs],
                                  event_ndim=[ndim.get(h) for h in names])
            temps = {h: fit.temperature for h in names}
            # each head's own NLL at T = 1 and at the shared T (the fit minimised their sum)
            diags = {"shared": _diagnostics(fit)}
            for h, (lg, tg) in zip(names, pairs):
                before, after = nll_profile(lg, tg, (1.0, fit.temperature), event_ndim=ndim.get(h))
                diags[h] = {"nll_before": float(before), "nll_after": float(after),
                            "rows": int(fit.n_samples), "converged": bool(fit.converged),
                            "at_bound": bool(fit.at_bound), "shared": True}
        else:
            for h in names:
                fit = fit_temperature(*args(h), event_ndim=ndim.get(h))
                temps[h] = fit.temperature
                diags[h] = _diagnostics(fit)
        self.temperatures_, self.diagnostics_ = temps, diags
        return self

    def temperature(self, head: str) -> float:
        """The fitted T of ``head``."""
        self._check_fitted()
        if head not in self.temperatures_:
            raise KeyError(f"no temperature fitted for head {head!r} of task {self.task!r} "
                           f"(have {sorted(self.temperatures_)})")
        return self.temperatures_[head]

    def transform(self, head: str, logits: Any, event_ndim: int = 1) -> Any:
        """softmax(logits / T_head) over the trailing ``event_ndim`` axes.

        ValueError naming ``head`` for an empty batch and for NaN or ±inf logits (numpy or
        torch), as :func:`~uanb.calibration.apply_temperature` refuses them.
        """
        return apply_temperature(logits, self.temperature(head), event_ndim, head=head)

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise RuntimeError(f"the calibration of {self.task!r} is not fitted yet; call fit(data)")

    def to_dict(self) -> dict[str, Any]:
        self._check_fitted()
        return to_jsonable({"checkpoint_hash": self.checkpoint_hash, "task": self.task, "n_demos": self.n_demos,
                            "split": self.split, "shared": self.shared,
                            "heads": list(self.heads) if self.heads is not None else None,
                            "seeds": [int(s) for s in self.seeds], "temperatures": self.temperatures_,
                            "diagnostics": self.diagnostics_})

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "a calibration entry") -> "PolicyCalibration":
        """The calibration ``d`` holds (as :meth:`to_dict` wrote it); a ValueError naming ``where``
        for an entry that is not one: not a dict, ``shared`` not a JSON boolean, a temperature that
        is not a finite number > 0."""
        if not isinstance(d, Mapping):
            raise ValueError(f"{where}: expected a JSON object, got {type(d).__name__}")
        shared = d.get("shared", False)
        if not isinstance(shared, bool):
            raise ValueError(f"{where}: 'shared' must be true or false, got {shared!r}")
        temps = d.get("temperatures")
        if not isinstance(temps, Mapping) or not temps:
            raise ValueError(f"{where}: 'temperatures' must be an object of head: T, got {temps!r}")
        for k, v in temps.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{where}: temperature of head {k!r} must be a finite number > 0, got {v!r}")
        heads = d.get("heads")
        out = cls(d["checkpoint_hash"], d["task"], int(d["n_demos"]), d.get("split", "calibration"),
                  shared, tuple(heads) if heads is not None else None,
                  [int(s) for s in d.get("seeds", [])])
        out.temperatures_ = {k: float(v) for k, v in temps.items()}
        out.diagnostics_ = {k: dict(v) for k, v in d.get("diagnostics", {}).items()}
        return out


def _diagnostics(fit: TemperatureFit) -> dict[str, Any]:
    return {"nll_before": fit.nll_before, "nll_after": fit.nll_after, "rows": int(fit.n_samples),
            "converged": bool(fit.converged), "at_bound": bool(fit.at_bound)}


class CalibrationStore:
    """Every :class:`PolicyCalibration` of a study in one JSON file (atomic writes)."""

    def __init__(self, path: str | os.PathLike[str], lock_timeout: float = 60.0) -> None:
        self.path = Path(path)
        self.lock_timeout = lock_timeout

    def _read(self) -> dict[str, Any]:
        if not self.path.is_file():
            return {}
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise ValueError(f"{self.path} is not a calibration store ({exc}); move it away") from None
        if not isinstance(data, dict):
            raise ValueError(f"{self.path} is not a calibration store (it holds a JSON {type(data).__name__}, "
                             "not an object of key: calibration); move it away")
        return data

    def get(self, checkpoint_hash: str, task: str, n_demos: int, split: str = "calibration"
            ) -> PolicyCalibration | None:
        key = f"{checkpoint_hash}|{task}|{int(n_demos)}|{split}"
        entry = self._read().get(key)
        if entry is None:
            return None
        cal = PolicyCalibration.from_dict(entry, where=f"{self.path}, entry {key!r}")
        if cal.key != key:
            raise ValueError(f"{self.path}: the entry stored under {key!r} is the calibration of {cal.key!r} "
                             "(edited by hand?); move the file away and refit")
        return cal

    def put(self, calibration: PolicyCalibration) -> None:
        """Add (or replace) ``calibration``: read, modify and write under the store's lock file,
        so concurrent writers never lose each other's entries."""
        from ..lockfile import LockFile

        lock = LockFile(self.path.with_name(self.path.name + ".lock"), what=f"the calibration store {self.path}")
        lock.acquire(self.lock_timeout)
        try:
            data = self._read()
            data[calibration.key] = calibration.to_dict()
            write_atomic(self.path, json.dumps(data, indent=1, sort_keys=True) + "\n")
        finally:
            lock.release()

    def temperatures(self, checkpoint_hash: str, tasks: Sequence[str], n_demos: int,
                     split: str = "calibration") -> dict[str, dict[str, float]]:
        """{task: {head: T}}; a KeyError names a task that was never calibrated at this size."""
        out = {}
        for task in tasks:
            cal = self.get(checkpoint_hash, task, n_demos, split)
            if cal is None:
                raise KeyError(f"no calibration stored for task {task!r}, policy {checkpoint_hash!r} and "
                               f"{n_demos} {split} demonstrations in {self.path}; run the calibration step first")
            out[task] = dict(cal.temperatures_)
        return out
