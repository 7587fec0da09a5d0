"""Stage 2, temperatures: one :class:`~uanb.calibration.PolicyCalibration` per (task, size) fitted
on spooled logits, and the calibration table's rows."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ...calibration import (
    PolicyCalibration,
    expected_calibration_error,
)
from .family import ECE_BINS, StudyFamily
from .heldout import reliability
from .spooling import HeadData

# -- 2. temperatures ----------------------------------------------------------------------------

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
