"""The one pre-training loop of every head family: Adam, a fixed budget, validation-loss selection, resumable.

A family gives the loop three functions: ``sample(rng)`` draws a training batch (with its
augmentation) from the generator seeded by (``config.seed``, step), so a resumed run draws the
same batches as an uninterrupted one; ``loss_terms(head, batch)`` returns the named mean
cross-entropies (nats) whose sum is minimised; ``validate(head)`` returns the validation
losses (the same names and ``"total"``) on the demonstrations reserved for checkpoint
selection, without augmentation.

Learning rate: a linear warm-up over ``warmup`` steps, then ``cosine`` decay to ``lr_final``
over ``steps``, or ``plateau``: ``lr`` is kept until ``patience`` evaluations in a row bring no
new best validation loss, then multiplied by ``lr_decay``; training stops once it would fall
below ``lr_final`` (validation loss has stopped improving) or at ``steps``. The weights of the
evaluation with the lowest validation total are the result. A checkpoint (weights, optimiser,
curve, best weights, schedule state) is written atomically every ``checkpoint_seconds`` and at
every evaluation; calling the loop again with the same configuration resumes from it.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch


def learning_rate(config: Any, step: int, decays: int = 0) -> float:
    """Linear warm-up to ``lr`` over ``warmup`` steps, then cosine decay to ``lr_final`` over
    ``steps``, or (plateau schedule) ``lr · lr_decay^decays``."""
    if step < config.warmup:
        return config.lr * (step + 1) / config.warmup
    if config.lr_schedule == "plateau":
        return config.lr * config.lr_decay ** decays
    frac = (step - config.warmup) / max(1, config.steps - config.warmup)
    return config.lr_final + 0.5 * (config.lr - config.lr_final) * (1 + math.cos(math.pi * min(1.0, frac)))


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


def train_loop(config: Any, head: torch.nn.Module, run_dir: str | os.PathLike[str],
               sample: Callable[[np.random.Generator], Any],
               loss_terms: Callable[[torch.nn.Module, Any], Mapping[str, torch.Tensor]],
               validate: Callable[[torch.nn.Module], Mapping[str, float]],
               log: Callable[[str], None] = print, stop_after_seconds: float | None = None) -> LoopResult:
    """Train (or resume) ``head`` under ``config`` in ``run_dir`` (see the module docstring).

    ``config`` is a frozen dataclass with ``to_dict``/``from_dict`` and the fields steps, lr,
    lr_final, warmup, weight_decay, eval_every, bf16, seed, checkpoint_seconds, lr_schedule,
    patience, lr_decay. ``stop_after_seconds`` ends this call early (the checkpoint keeps the
    state): the budget itself is ``config.steps`` and does not depend on it.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = run_dir / "checkpoint.pt"
    head.train()
    opt = torch.optim.Adam(head.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    step, curve, best, elapsed = 0, [], None, 0.0
    plateau = {"decays": 0, "bad": 0, "stopped": False, "cpu": 0.0}
    window: list[tuple[float, ...]] = []
    if ckpt_path.is_file():
        state = torch.load(ckpt_path, map_location="cpu", weights_only=False)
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
        log(f"resumed at step {step} ({elapsed / 60:.1f} min trained so far)")

    def save() -> None:
        tmp = ckpt_path.with_suffix(".tmp")
        torch.save({"config": config.to_dict(), "model": head.state_dict(), "optimizer": opt.state_dict(),
                    "step": step, "curve": curve, "best": best, "elapsed": elapsed, "window": window,
                    "plateau": plateau}, tmp)
        os.replace(tmp, ckpt_path)

    start = time.perf_counter()
    session_start, last_save = start, start
    cpu_start = time.process_time()
    interrupted = False
    names: list[str] | None = None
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
        now = time.perf_counter()
        if step % config.eval_every == 0 or step == config.steps:
            elapsed += now - start
            start = now
            head.eval()
            with torch.no_grad():
                val = dict(validate(head))
            head.train()
            w = np.mean(window, axis=0)
            window = []
            plateau["cpu"] += time.process_time() - cpu_start
            cpu_start = time.process_time()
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
            save()
            last_save = start
        elif now - last_save > config.checkpoint_seconds:
            elapsed += now - start
            start = now
            save()
            last_save = now
        if stop_after_seconds is not None and time.perf_counter() - session_start > stop_after_seconds:
            elapsed += time.perf_counter() - start
            plateau["cpu"] += time.process_time() - cpu_start
            save()
            log(f"stopped after {stop_after_seconds:.0f} s at step {step}; run again to resume")
            interrupted = True
            break
    if best is not None:
        head.load_state_dict(best["model"])
    head.eval()
    reason = "interrupted" if interrupted else ("plateau" if plateau["stopped"] else "budget")
    return LoopResult(head, best["step"] if best else 0, best["val"] if best else {}, curve, elapsed, reason,
                      plateau["cpu"])
