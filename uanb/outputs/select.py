"""``python -m uanb select-outputs``: the chosen action of each recorded keyframe of a real model,
with calibrated probabilities and the kit's selectors, and optionally its conformal set and
whether to ask for help.

Each keyframe's heads are decoded in the family's order through
:class:`~uanb.evaluate.Decoder` with the method and the temperatures of a
``calibrate-outputs`` file; the chosen cells become the model's own action
(:meth:`uanb.adapters.PerActLayout.decode`, ...). τ and σ are metres (pixels or voxels × their
size). CLIPort's recorded transport map is the one computed around the pick the model chose when
it ran; a different pick here would need the transport recomputed, so it is reported
(``pick_changed``) and the place is chosen on the recorded map.

``--conformal ALPHA``: split conformal sets of the UA head (LAC score, one score per
demonstration: the maximum over its steps; the map at the fitted T whatever the method's T)
fitted on ``--conformal-outputs`` /
``--conformal-demos``, demonstrations disjoint from those the temperatures were fitted on
(checked by their demo ids); a keyframe asks for help when its set, dilated by one cell, is not
one connected piece.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..calibration import PolicyCalibration
from ..evaluate import Decoder, Method, gaussian, greedy, sparse, ua
from .formats import FAMILY_HEADS, read_layout, read_rows

METHODS = ("greedy", "ua", "sparse", "gaussian")
#: the head UA acts on by default, and its neighbourhood (the kit's studies' conventions)
UA_HEAD = {"peract": "translation", "rvt": "translation", "cliport": "pick"}


def read_calibration(path: Path, task: str | None = None) -> PolicyCalibration:
    """The one calibration of a ``calibrate-outputs`` file (or the one of ``task``)."""
    if not Path(path).is_file():
        raise ValueError(f"{path} is missing: give the calibration.json that calibrate-outputs wrote")
    entries = json.loads(Path(path).read_text())
    fits = [PolicyCalibration.from_dict(v, where=f"{path}: {k}") for k, v in entries.items()]
    if task is not None:
        fits = [f for f in fits if f.task == task]
    if len(fits) != 1:
        raise ValueError(f"{path} holds {len(fits)} calibrations{f' of task {task!r}' if task else ''}; "
                         "name the task (--task) or give a file with one")
    return fits[0]


def make_method(family: str, method: str, tau: float | None, sigma: float | None, calibrated: bool) -> Method:
    """The deployment method: greedy, or UA / sparse UA (τ in metres) / Gaussian (σ in metres) on
    the family's UA head, at the fitted T (``calibrated``) or T = 1."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    heads = (UA_HEAD[family],)
    if method == "greedy":
        return greedy()
    if method == "gaussian":
        if sigma is None:
            raise ValueError("--sigma (metres) is required with --method gaussian")
        return gaussian(float(sigma), calibrated=calibrated, heads=heads)
    if tau is None:
        raise ValueError(f"--tau (metres) is required with --method {method}")
    if method == "sparse":
        if family == "cliport":
            raise ValueError("sparse UA (Algorithm 2) is PerAct's 3-D search; use --method ua on CLIPort's pick")
        return sparse(float(tau), calibrated=calibrated, heads=heads)
    if family == "cliport":
        return ua(float(tau), calibrated=calibrated, heads=heads, metric="linf", closed=True)
    return ua(float(tau), calibrated=calibrated, heads=heads)


def _conformal(family: str, outputs: Path, demos: Path, alpha: float, temperature: float,
               calibration_demos: set[int]) -> Any:
    from ..conformal import ConformalActionSets
    from .calibrate import joined

    recorded, j = joined(outputs, demos, family)
    overlap = calibration_demos & {int(d) for d in j["demo"]}
    if overlap:
        raise ValueError(f"the conformal demonstrations {sorted(overlap)[:5]} were used to fit the temperatures: "
                         "conformal sets need demonstrations disjoint from the temperature fit")
    head = UA_HEAD[family]
    if family == "rvt":
        raise ValueError("conformal sets over RVT's per-view maps are not offered; use PerAct or CLIPort outputs")
    z, y = j["data"][head]
    demo = j["demo"]
    maps = [z[demo == d] for d in np.unique(demo)]
    experts = [y[demo == d] for d in np.unique(demo)]
    grid = recorded.layout.grids[head] if family == "peract" else recorded.layout.pick_grid
    return ConformalActionSets(alpha=float(alpha), score="lac", grid=grid, temperature=temperature).fit(maps, experts)


def select_outputs(outputs: Path, calibration: Path, out: Path, method: str = "greedy", tau: float | None = None,
                   sigma: float | None = None, calibrated: bool = True, family: str | None = None,
                   task: str | None = None, conformal: float | None = None, conformal_outputs: Path | None = None,
                   conformal_demos: Path | None = None, checkpoint: str | None = None, log: Any = print) -> Path:
    """Write ``out/selections.jsonl`` (one line per recorded keyframe) and return its path."""
    from ..conformal import is_unambiguous

    started = time.perf_counter()
    recorded = read_layout(Path(outputs), family)
    cal = read_calibration(Path(calibration), task)
    from .calibrate import layout_hash

    expected = checkpoint or layout_hash(Path(outputs))
    if cal.checkpoint_hash != expected:
        raise ValueError(f"{calibration} was fitted for checkpoint {cal.checkpoint_hash[:16]}…, these outputs are "
                         f"{expected[:16]}… ({'--checkpoint' if checkpoint else 'the sha256 of their layout.json'}): "
                         "calibrate the same model's outputs, or name its checkpoint with --checkpoint")
    absent = [h for h in FAMILY_HEADS[recorded.family] if h not in cal.temperatures_ and h != "place"]
    if absent:
        raise ValueError(f"{calibration} holds no temperature for {absent}")
    m = make_method(recorded.family, method, tau, sigma, calibrated)
    sets = None
    if conformal is not None:
        if conformal_outputs is None or conformal_demos is None:
            raise ValueError("--conformal needs --conformal-outputs and --conformal-demos (demonstrations disjoint "
                             "from the temperature fit)")
        sets = _conformal(recorded.family, Path(conformal_outputs), Path(conformal_demos), conformal,
                          cal.temperature(UA_HEAD[recorded.family]), set(cal.seeds))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "selections.jsonl"
    n = 0
    with open(path, "w") as f:
        for row in read_rows(Path(outputs), recorded):
            decoder = Decoder(m, dict(cal.temperatures_))
            cells = {h: decoder.choose(h, *row.heads[h]).index for h in FAMILY_HEADS[recorded.family] if h in row.heads}
            line: dict[str, Any] = {"file": row.file, "row": row.row, "demo": row.demo, "step": row.step,
                                    "method": m.name, "cells": {h: list(c) for h, c in cells.items()}}
            if recorded.family == "cliport":
                line["action"] = recorded.layout.decode(cells["pick"], cells["place"]) if "place" in cells else \
                    {"pick_xy": recorded.layout.xy(cells["pick"])}
                line["action"].pop("cells", None)
                greedy_pick = decoder.choices[0].greedy_index
                line["pick_changed"] = bool(tuple(cells["pick"]) != tuple(greedy_pick))
            else:
                action = recorded.layout.decode(cells, row.cube) if recorded.family == "rvt" else \
                    recorded.layout.decode(cells)
                line["action"] = {"position": list(action.position), "euler_deg": list(action.euler_deg),
                                  "gripper_open": action.gripper_open, "ignore_collisions": action.ignore_collisions}
            if sets is not None:
                head = UA_HEAD[recorded.family]
                mask = sets.predict_set(row.heads[head].logits[None])[0]
                line["conformal"] = {"alpha": float(conformal), "set_size": int(mask.sum()),
                                     "ask": not bool(is_unambiguous(mask, 1, sets.grid))}
            f.write(json.dumps(line) + "\n")
            n += 1
    seconds = time.perf_counter() - started
    log(f"{n} keyframes selected with {m.name} in {seconds:.2f} s ({1000 * seconds / max(n, 1):.1f} ms each); "
        f"written to {path}")
    return path
