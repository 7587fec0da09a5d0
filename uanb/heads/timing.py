"""Timing of the kit's heads: the median wall time of a call, and a keyframe head's forward pass
and training step (fp32 and bf16 autocast), for the benchmarks and the notebooks' cost notes."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from torch import nn


def median_ms(fn, repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in milliseconds over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * float(np.median(times))


def measure_keyframe_head(head: nn.Module, inputs: torch.Tensor, proprio: int, loss: Any, repeats: int = 5,
                          warmup: int = 2, threads: int = 1) -> dict[str, float]:
    """Median milliseconds of one forward pass of a keyframe head (one keyframe: the first row of
    ``inputs``, zero proprioception of width ``proprio``; fp32 and bf16 autocast) and of one
    training step (forward, backward, Adam) on the whole batch with ``loss(outputs)`` as its
    objective, and the parameter count, with ``threads`` torch threads (restored afterwards)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        batch = inputs.shape[0]
        p = torch.zeros(batch, proprio)
        texts = ["stack the red blocks"] * batch
        out: dict[str, float] = {"parameters": float(sum(q.numel() for q in head.parameters()))}
        opt = torch.optim.Adam(head.parameters(), lr=1e-4)
        for bf16 in (False, True):
            tag = "bf16" if bf16 else "fp32"
            head.eval()

            def forward() -> None:
                with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    head(inputs[:1], p[:1], texts[:1])

            out[f"forward_ms_{tag}"] = median_ms(forward, repeats, warmup)
            head.train()

            def step() -> None:
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    o = head(inputs, p, texts)
                value = loss(o)
                opt.zero_grad(set_to_none=True)
                value.backward()
                opt.step()

            out[f"train_step_ms_{tag}_batch{batch}"] = median_ms(step, max(2, repeats // 2), 1)
        return out
    finally:
        torch.set_num_threads(previous)
