"""How many threads torch uses while the kit runs a head serially, restored afterwards.

On a 2-core machine a head's two-thread forward passes contend with any other process and
run slower under load; where the kit runs a head step after step in one process (spooling
calibration logits, a training run), it pins torch to one thread and gives the caller's setting
back however the block ends.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def torch_threads(n: int = 1) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(n)``; the previous count is restored after it
    (nothing is done where torch is not installed)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"torch threads must be a whole number >= 1, got {n!r}")
    try:
        import torch
    except ImportError:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
