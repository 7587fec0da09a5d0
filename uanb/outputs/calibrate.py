"""``python -m uanb calibrate-outputs``: temperatures of a real model from its recorded outputs on
calibration demonstrations, with a reliability report.

Each recorded keyframe (:func:`uanb.outputs.formats.read_rows`) is joined with its expert step
(:func:`~uanb.outputs.formats.read_demos`) by (demo, step); each head's temperature T minimises
the mean NLL of the expert's cell under softmax(z / T) (PerAct and RVT: one T shared by all
heads, as the kit's studies fit them; CLIPort: one per head), stored as a
:class:`~uanb.calibration.PolicyCalibration` in ``calibration.json``. The report gives, per head
and at T = 1 and the fitted T, the ECE (15 equal-width bins) of the argmax's confidence, the
NLL of the expert's cell (nats), the argmax's accuracy and the mean confidence
(``reliability.csv`` / ``.md``) and the reliability diagrams of the first head (``reliability.png``).
"""

from __future__ import annotations

import csv
import hashlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..calibration import CalibrationStore, PolicyCalibration, apply_temperature, calibration_summary
from .formats import FAMILY_HEADS, expert_cells, read_demos, read_layout, read_rows

ECE_BINS = 15


def layout_hash(outputs: Path) -> str:
    """sha256 of the outputs' ``layout.json``: the calibration's checkpoint key when none is named."""
    return hashlib.sha256((Path(outputs) / "layout.json").read_bytes()).hexdigest()


def joined(outputs: Path, demos: Path, family: str | None = None) -> tuple[Any, dict[str, Any]]:
    """(the recorded layout, {"data": {head: (logits (N, …), targets (N, …))}, "demo": (N,)}) of
    the keyframes that have an expert step; ValueError listing rows without one, or rows without
    the ``demo`` and ``step`` arrays that pair them with their expert steps."""
    recorded = read_layout(outputs, family)
    entries = read_demos(demos)
    logits: dict[str, list[np.ndarray]] = {}
    targets: dict[str, list[Any]] = {}
    demo, missing = [], []
    for row in read_rows(outputs, recorded):
        if row.demo < 0:
            raise ValueError(f"{row.file}: calibration outputs need 'demo' and 'step' arrays naming each row's "
                             "demonstration and step (uanb.outputs.formats)")
        entry = entries.get((row.demo, row.step))
        if entry is None:
            missing.append(f"{row.file}[{row.row}] (demo {row.demo}, step {row.step})")
            continue
        cells = expert_cells(entry, recorded, row.cube)
        for head, m in row.heads.items():
            if head not in cells:
                continue
            logits.setdefault(head, []).append(m.logits)
            targets.setdefault(head, []).append(cells[head])
        demo.append(row.demo)
    if missing:
        raise ValueError(f"{len(missing)} recorded keyframes have no expert step in {demos}: "
                         f"{', '.join(missing[:5])}{' …' if len(missing) > 5 else ''}")
    if not demo:
        raise ValueError(f"no recorded keyframe of {outputs} matched an expert step of {demos}")
    data = {h: (np.stack(logits[h]), np.asarray(targets[h])) for h in FAMILY_HEADS[recorded.family] if h in logits}
    return recorded, {"data": data, "demo": np.asarray(demo)}


def event_ndim(recorded: Any) -> dict[str, int]:
    return {"translation": 2} if recorded.family == "rvt" else {}


def head_summary(logits: np.ndarray, targets: np.ndarray, t: float, ndim: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(confidence of the argmax, whether it is the expert's cell, mean NLL of the expert's
    cell) at T = ``t``; a head of several softmaxes (RVT's views) counts each softmax."""
    p = apply_temperature(logits, t, event_ndim=ndim)
    flat = p.reshape(-1, int(np.prod(p.shape[p.ndim - ndim:])))
    tgt = np.asarray(targets).reshape(-1)
    conf = flat.max(axis=1)
    correct = flat.argmax(axis=1) == tgt
    nll = float(-np.mean(np.log(np.maximum(flat[np.arange(len(tgt)), tgt], 1e-300))))
    return conf, correct, nll


def calibrate_outputs(outputs: Path, demos: Path, out: Path, family: str | None = None, task: str = "task",
                      checkpoint: str | None = None, log: Any = print) -> dict[str, Any]:
    """The temperatures and the report of the module docstring, written to ``out``."""
    started = time.perf_counter()
    recorded, joined_data = joined(Path(outputs), Path(demos), family)
    data, demo = joined_data["data"], joined_data["demo"]
    ndim = event_ndim(recorded)
    demos_seen = sorted({int(d) for d in demo})
    cal = PolicyCalibration(checkpoint_hash=checkpoint or layout_hash(Path(outputs)), task=task,
                            n_demos=len(demos_seen), shared=recorded.family in ("peract", "rvt"),
                            seeds=demos_seen)
    cal.fit(data, event_ndim=ndim)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = CalibrationStore(out / "calibration.json")
    store.put(cal)
    rows, panels = [], {}
    for head, (z, y) in data.items():
        for label, t in (("T = 1", 1.0), ("fitted", cal.temperature(head))):
            conf, correct, nll = head_summary(z, y, t, ndim.get(head, z.ndim - 1))
            s = calibration_summary(conf, correct, n_bins=ECE_BINS)
            rows.append({"head": head, "temperature": label, "T": round(float(t), 4), "ece": round(s["ece"], 4),
                         "nll_expert": round(nll, 4), "accuracy": round(s["accuracy"], 4),
                         "mean_confidence": round(s["mean_confidence"], 4), "steps": int(len(y))})
            if head == next(iter(data)):
                panels[f"{head}, {label} ({t:.2f})"] = (conf, correct)
    with open(out / "reliability.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    header = "| " + " | ".join(rows[0]) + " |\n|" + "---|" * len(rows[0]) + "\n"
    (out / "reliability.md").write_text(header + "".join("| " + " | ".join(str(v) for v in r.values()) + " |\n"
                                                         for r in rows))
    from ..plots.calibration import reliability_diagrams

    fig = reliability_diagrams(panels, n_bins=ECE_BINS, suptitle=f"{recorded.family} outputs, {task}")
    fig.savefig(out / "reliability.png", dpi=120)
    summary = {"family": recorded.family, "task": task, "demonstrations": len(demos_seen), "keyframes": int(len(demo)),
               "temperatures": dict(cal.temperatures_), "seconds": round(time.perf_counter() - started, 2),
               "calibration": str(out / "calibration.json")}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    log(f"{recorded.family} {task}: T {json.dumps({h: round(v, 3) for h, v in cal.temperatures_.items()})} from "
        f"{len(demos_seen)} demonstrations ({len(demo)} keyframes) in {summary['seconds']} s; written to {out}")
    return summary
