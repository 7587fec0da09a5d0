"""The one pre-training loop of every head family: Adam, a fixed budget, validation-loss selection, resumable.

A family gives the loop three functions: ``sample(rng)`` draws a training batch (with its
augmentation) from the generator seeded by (``config.seed``, step), so a resumed run draws the
same batches as an uninterrupted one; ``loss_terms(head, batch)`` returns the named mean
cross-entropies (nats) whose sum is minimised; ``validate(head)`` returns the validation
losses (the same names and ``"total"``) on the demonstrations reserved for checkpoint
selection, without augmentation.

Learning rate: a linear warm-up over ``warmup`` steps, then ``cosine`` decay to ``lr_final``
over ``steps``, ``constant`` (``lr`` throughout), or ``plateau``: ``lr`` is kept until
``patience`` evaluations in a row bring no new best validation loss, then multiplied by
``lr_decay``; training stops once it would fall below ``lr_final`` (validation loss has stopped
improving) or at ``steps``. The weights of the evaluation with the lowest validation total are
the result. A checkpoint (weights, optimiser, curve, best weights, schedule state) is written
atomically every ``checkpoint_seconds`` and at every evaluation; calling the loop again with the
same configuration resumes from it. Every file the loop reads back is loaded with
``torch.load(weights_only=True)``: a resume state holds tensors, dicts, lists and numbers only,
so a crafted file is refused instead of running code.

A continuation (``config.parent``, a committed weights name, with ``config.parent_sha256``, the
file sha256 its provenance records) starts from those weights instead of a fresh head: the family
builds the head with :func:`load_parent`, which refuses weights whose provenance names another
file. ``config.snapshot_every`` = N > 0 keeps the weights of every N-th step as
``<run_dir>/snapshots/step-<step>.pt`` beside the best ones (:func:`snapshot_path`).
"""

from __future__ import annotations

import math
import os
import pickle
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

#: the learning-rate schedules :func:`learning_rate` knows
LR_SCHEDULES = ("cosine", "plateau", "constant")


def learning_rate(config: Any, step: int, decays: int = 0) -> float:
    """Linear warm-up to ``lr`` over ``warmup`` steps, then cosine decay to ``lr_final`` over
    ``steps``, ``lr`` itself (constant schedule), or (plateau schedule) ``lr · lr_decay^decays``."""
    if step < config.warmup:
        return config.lr * (step + 1) / config.warmup
    if config.lr_schedule == "constant":
        return config.lr
    if config.lr_schedule == "plateau":
        return config.lr * config.lr_decay ** decays
    frac = (step - config.warmup) / max(1, config.steps - config.warmup)
    return config.lr_final + 0.5 * (config.lr - config.lr_final) * (1 + math.cos(math.pi * min(1.0, frac)))


def check_config(config: Any) -> None:
    """Refuse a training configuration the loop cannot run: a ``bf16`` or ``augment`` that is
    not a bool, an unknown schedule, a plateau schedule without patience or decay, or more
    validation demonstrations than the seeds reserved for checkpoint selection can hold."""
    from ..sim.demos import tries_for
    from ..sim.splits import VALIDATION_RANGES

    for flag in ("bf16", "augment"):
        if hasattr(config, flag) and not isinstance(getattr(config, flag), bool):
            raise ValueError(f"{flag} must be True or False (a bool), got {getattr(config, flag)!r}; "
                             f"a string such as 'false' or a number would read as a truth value")
    if config.lr_schedule not in LR_SCHEDULES:
        raise ValueError(f"lr_schedule must be one of {', '.join(map(repr, LR_SCHEDULES))}, "
                         f"got {config.lr_schedule!r}")
    snapshot_every = getattr(config, "snapshot_every", 0)
    if isinstance(snapshot_every, bool) or not isinstance(snapshot_every, int) or snapshot_every < 0:
        raise ValueError(f"snapshot_every must be a whole number of steps >= 0 (0: no snapshots), "
                         f"got {snapshot_every!r}")
    parent, parent_sha = getattr(config, "parent", ""), getattr(config, "parent_sha256", "")
    if bool(parent) != bool(parent_sha):
        raise ValueError("a continuation names both parent (the committed weights it starts from) and "
                         f"parent_sha256 (their file sha256); got parent={parent!r}, parent_sha256={parent_sha!r}")
    smoothing = getattr(config, "label_smoothing", 0.0)
    if not (isinstance(smoothing, (int, float)) and 0.0 <= smoothing < 1.0):
        raise ValueError(f"label_smoothing must be a number in [0, 1), got {smoothing!r}")
    if config.lr_schedule == "plateau" and not (config.patience >= 1 and 0 < config.lr_decay < 1):
        raise ValueError("the plateau schedule needs patience >= 1 and 0 < lr_decay < 1")
    reserved = VALIDATION_RANGES["checkpoint"]
    if tries_for(config.val_demos_per_task) > len(reserved):
        raise ValueError(f"{config.val_demos_per_task} validation demonstrations per task may need more seeds "
                         f"than the {len(reserved)} reserved for checkpoint selection ({reserved.start}–"
                         f"{reserved.stop - 1})")


@dataclass
class LoopResult:
    """What one call of :func:`train_loop` leaves: the best weights are loaded into ``head``."""

    head: torch.nn.Module
    best_step: int
    best_val: dict[str, float]
    curve: list[dict[str, float]]
    wall_seconds: float
    #: "budget" (ran ``steps``), "plateau" (validation loss stopped improving) or "interrupted"
    #: (``stop_after_seconds``: resume to go on)
    stop_reason: str = "budget"
    cpu_seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def finished(self) -> bool:
        return self.stop_reason != "interrupted"


#: the files a resume state is split into, each well under the repository's 10 MB per file
RESUME_PARTS = ("model", "best", "exp_avg", "exp_avg_sq", "state")


def write_resume_parts(state: Mapping[str, Any], dest: str | os.PathLike[str]) -> Path:
    """Write a checkpoint ``state`` as :data:`RESUME_PARTS` files in ``dest`` (weights, best
    weights, the two Adam moments, and the rest), each atomically; :func:`read_resume_parts`
    puts them back together bit for bit."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    opt = state["optimizer"]
    rest = {k: v for k, v in state.items() if k not in ("model", "optimizer", "best")}
    rest["best"] = None if state["best"] is None else {k: v for k, v in state["best"].items() if k != "model"}
    rest["optimizer"] = {"param_groups": opt["param_groups"],
                         "state": {k: {n: t for n, t in v.items() if n not in ("exp_avg", "exp_avg_sq")}
                                   for k, v in opt["state"].items()}}
    parts = {"model": state["model"], "best": None if state["best"] is None else state["best"]["model"],
             "exp_avg": {k: v["exp_avg"] for k, v in opt["state"].items()},
             "exp_avg_sq": {k: v["exp_avg_sq"] for k, v in opt["state"].items()}, "state": rest}
    for name, value in parts.items():
        tmp = dest / f".{name}.pt.tmp"
        torch.save(value, tmp)
        os.replace(tmp, dest / f"{name}.pt")
    return dest


def load_state_file(path: str | os.PathLike[str]) -> Any:
    """``torch.load(path, weights_only=True)``: tensors, dicts, lists, tuples, strings and numbers
    only. A file holding anything else (a pickled object, code) is refused with a ValueError
    naming it; nothing in it runs."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        raise ValueError(f"{path}: refused, it holds more than tensors, dicts, lists and numbers (the only "
                         f"contents of a training state); delete it and resume from another copy "
                         f"({str(err).splitlines()[0]})") from None


def read_resume_parts(src: str | os.PathLike[str]) -> dict[str, Any]:
    """The checkpoint state that :func:`write_resume_parts` split into ``src`` (each part loaded
    by :func:`load_state_file`)."""
    src = Path(src)
    load = {n: load_state_file(src / f"{n}.pt") for n in RESUME_PARTS}
    state = dict(load["state"])
    opt = state.pop("optimizer")
    state["optimizer"] = {"param_groups": opt["param_groups"],
                          "state": {k: {**v, "exp_avg": load["exp_avg"][k], "exp_avg_sq": load["exp_avg_sq"][k]}
                                    for k, v in opt["state"].items()}}
    state["model"] = load["model"]
    if state["best"] is not None:
        state["best"] = {**state["best"], "model": load["best"]}
    return state


def load_parent(config: Any, load: Callable[[str, Path | None], torch.nn.Module],
                provenance: Callable[[str, Path | None], Mapping[str, Any]]) -> torch.nn.Module:
    """The head a continuation starts from: the weights ``config.parent`` (a committed name, or
    ``folder/name``), loaded by ``load(name, folder)`` (which checks the file against its
    provenance), after checking that their provenance ``provenance(name, folder)`` records the
    file sha256 ``config.parent_sha256``."""
    from ..heads.pretrained import split_weights_name

    name, folder = split_weights_name(config.parent)
    recorded = provenance(name, folder).get("file_sha256")
    if recorded != config.parent_sha256:
        raise ValueError(f"parent {config.parent!r}: its provenance records file sha256 {recorded}, the "
                         f"configuration names {config.parent_sha256}; the continuation starts only from "
                         f"the weights its configuration names")
    return load(name, folder)


def snapshot_path(run_dir: str | os.PathLike[str], step: int) -> Path:
    """Where :func:`train_loop` keeps the weights (a plain state dict) after ``step`` steps."""
    return Path(run_dir) / "snapshots" / f"step-{step:06d}.pt"


def snapshots(run_dir: str | os.PathLike[str]) -> list[tuple[int, Path]]:
    """(step, path) of every snapshot in ``run_dir``, in step order."""
    found = sorted(Path(run_dir).glob("snapshots/step-*.pt"))
    return [(int(p.stem.split("-")[1]), p) for p in found]


def train_loop(config: Any, head: torch.nn.Module, run_dir: str | os.PathLike[str],
               sample: Callable[[np.random.Generator], Any],
               loss_terms: Callable[[torch.nn.Module, Any], Mapping[str, torch.Tensor]],
               validate: Callable[[torch.nn.Module], Mapping[str, float]],
               log: Callable[[str], None] = print, stop_after_seconds: float | None = None,
               resume_dir: str | os.PathLike[str] | None = None,
               on_snapshot: Callable[[int, Path], None] | None = None) -> LoopResult:
    """Train (or resume) ``head`` under ``config`` in ``run_dir`` (see the module docstring).

    ``config`` is a frozen dataclass with ``to_dict``/``from_dict`` and the fields steps, lr,
    lr_final, warmup, weight_decay, eval_every, bf16, seed, checkpoint_seconds, lr_schedule,
    patience, lr_decay. ``stop_after_seconds`` ends this call early (the checkpoint keeps the
    state): the budget itself is ``config.steps`` and does not depend on it. ``resume_dir``: the
    state is also written there in parts at every evaluation and interruption
    (:func:`write_resume_parts`, small enough to commit), and read from there when ``run_dir``
    holds no checkpoint; the parts are deleted when training ends. ``config.snapshot_every`` = N:
    the weights after every N-th step go to :func:`snapshot_path` (written before the checkpoint
    that passes that step, so a resumed run never skips one), and ``on_snapshot(step, path)`` is
    called for each once the checkpoint has passed it; a call that did not return (the run was
    killed) is made again when the run resumes. Time spent in the calls is not training time.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = run_dir / "checkpoint.pt"
    resume = Path(resume_dir) if resume_dir is not None else None
    head.train()
    opt = torch.optim.Adam(head.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    step, curve, best, elapsed = 0, [], None, 0.0
    plateau = {"decays": 0, "bad": 0, "stopped": False, "cpu": 0.0}
    window: list[tuple[float, ...]] = []
    reported: list[int] = []  # the snapshots whose on_snapshot call has returned
    state = None
    if ckpt_path.is_file():
        state = load_state_file(ckpt_path)
    elif resume is not None and all((resume / f"{n}.pt").is_file() for n in RESUME_PARTS):
        state = read_resume_parts(resume)
        log(f"reading the resume state in {resume}")
    if state is not None:
        if type(config).from_dict(state["config"]) != config:
            new = config.to_dict()
            diff = ", ".join(f"{k}: {state['config'].get(k)!r} there, {new.get(k)!r} here"
                             for k in sorted(set(state["config"]) | set(new))
                             if state["config"].get(k) != new.get(k))
            raise ValueError(f"{ckpt_path} was written by a different configuration ({diff}); "
                             f"use another run directory or delete it")
        head.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        step, curve, best, elapsed = state["step"], state["curve"], state["best"], state["elapsed"]
        window = [tuple(w) for w in state.get("window", [])]  # train losses since the last evaluation
        plateau = dict(state.get("plateau", plateau))
        reported = [int(s) for s in state.get("reported", [])]
        log(f"resumed at step {step} ({elapsed / 60:.1f} min trained so far)")

    def save(parts: bool = False) -> None:
        # the CPU time so far goes into the state, so a process killed between evaluations loses
        # at most the CPU time since its last save (the work it redoes after resuming)
        nonlocal cpu_start
        now_cpu = time.process_time()
        plateau["cpu"] += now_cpu - cpu_start
        cpu_start = now_cpu
        tmp = ckpt_path.with_suffix(".tmp")
        state = {"config": config.to_dict(), "model": head.state_dict(), "optimizer": opt.state_dict(),
                 "step": step, "curve": curve, "best": best, "elapsed": elapsed, "window": window,
                 "plateau": plateau, "reported": reported}
        torch.save(state, tmp)
        os.replace(tmp, ckpt_path)
        if parts and resume is not None:
            write_resume_parts(state, resume)

    start = time.perf_counter()
    session_start, last_save = start, start
    cpu_start = time.process_time()
    interrupted = False
    names: list[str] | None = None
    snapshot_every = getattr(config, "snapshot_every", 0)

    def report() -> None:
        # on_snapshot for every snapshot the checkpoint has passed whose call has not returned yet
        # (a run killed during a call makes it again when it resumes); the calls' time is not
        # training time
        nonlocal start, cpu_start, last_save
        if on_snapshot is None:
            return
        new = [(s, p) for s, p in snapshots(run_dir) if s <= step and s not in reported]
        for s, p in new:
            on_snapshot(s, p)
            reported.append(s)
        if new:
            start, cpu_start = time.perf_counter(), time.process_time()
            save()
            last_save = start

    report()
    while step < config.steps and not plateau["stopped"]:
        batch = sample(np.random.default_rng([config.seed, step]))
        for g in opt.param_groups:
            g["lr"] = learning_rate(config, step, plateau["decays"])
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.bf16):
            terms = dict(loss_terms(head, batch))
        names = list(terms)
        loss = sum(terms.values())
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        window.append(tuple(float(t.detach()) for t in terms.values()))
        evaluating = step % config.eval_every == 0 or step == config.steps
        if snapshot_every and step % snapshot_every == 0:
            snap = snapshot_path(run_dir, step)
            snap.parent.mkdir(parents=True, exist_ok=True)
            tmp = snap.with_suffix(".tmp")
            torch.save(head.state_dict(), tmp)
            os.replace(tmp, snap)
            if not evaluating:  # the evaluation below saves (and reports) at this step itself
                now = time.perf_counter()
                elapsed += now - start
                start = now
                save()  # the checkpoint now passes this step: a resumed run does not write it again
                last_save = now
                report()
        now = time.perf_counter()
        if evaluating:
            elapsed += now - start
            start = now
            head.eval()
            with torch.no_grad():
                val = dict(validate(head))
            head.train()
            w = np.mean(window, axis=0)
            window = []
            save_cpu = time.process_time()
            plateau["cpu"] += save_cpu - cpu_start
            cpu_start = save_cpu
            point = {"step": step, **{f"train_{n}": float(v) for n, v in zip(names, w)},
                     **{f"val_{n}": float(val[n]) for n in names if n in val}, "val_total": val["total"],
                     "lr": learning_rate(config, step - 1, plateau["decays"]), "minutes": elapsed / 60,
                     "cpu_minutes": plateau["cpu"] / 60}
            curve.append(point)
            if best is None or val["total"] < best["val"]["total"]:
                best = {"step": step, "val": val, "model": {k: v.clone() for k, v in head.state_dict().items()}}
                plateau["bad"] = 0
            else:
                plateau["bad"] += 1
            if config.patience and plateau["bad"] >= config.patience:
                if config.lr_schedule == "plateau" and (
                        learning_rate(config, step, plateau["decays"] + 1) >= config.lr_final * (1 - 1e-9)):
                    plateau["decays"] += 1
                    plateau["bad"] = 0
                    log(f"validation loss has not improved for {config.patience} evaluations: lr → "
                        f"{learning_rate(config, step, plateau['decays']):.2e}")
                else:
                    plateau["stopped"] = True
                    log(f"validation loss has stopped improving: stop at step {step}, best@{best['step']}")
            parts = ", ".join(f"{n} {v:.3f}" for n, v in zip(names, w))
            log(f"step {step}/{config.steps}  train {w.sum():.3f} ({parts})  "
                f"val {val['total']:.3f}  best@{best['step']}  {elapsed / 60:.1f} min")
            start = time.perf_counter()
            save(parts=True)
            last_save = start
            report()
        elif now - last_save > config.checkpoint_seconds:
            elapsed += now - start
            start = now
            save()
            last_save = now
        if stop_after_seconds is not None and time.perf_counter() - session_start > stop_after_seconds:
            elapsed += time.perf_counter() - start
            save(parts=True)
            log(f"stopped after {stop_after_seconds:.0f} s at step {step}; run again to resume")
            interrupted = True
            break
    if best is not None:
        head.load_state_dict(best["model"])
    head.eval()
    reason = "interrupted" if interrupted else ("plateau" if plateau["stopped"] else "budget")
    if reason != "interrupted" and resume is not None and resume.is_dir():
        for n in RESUME_PARTS:  # training has ended: the weights are exported, the resume state goes
            (resume / f"{n}.pt").unlink(missing_ok=True)
    return LoopResult(head, best["step"] if best else 0, best["val"] if best else {}, curve, elapsed, reason,
                      plateau["cpu"])
