"""A writer process for the store's fault-injection tests: resume, then append in batches.

``python store_writer.py STORE N BATCH PAD WHO [CHUNK]``: appends the records of seeds 0..N-1
(config "c", task "t", method "m") that the store does not hold yet, BATCH per append, each
padded with PAD bytes; prints "ready" when it starts appending, so a test can time its kill.
With CHUNK > 0, every ``os.write`` writes at most CHUNK bytes and then pauses (the short writes
a kernel may return), so a kill is likely to land in the middle of an append.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uanb.evaluate.store import EpisodeStore, episode_key  # noqa: E402


def record(seed: int, pad: int, who: str) -> dict:
    return {"config_id": "c", "task": "t", "seed": seed, "method": "m", "writer": who, "pad": "x" * pad}


def short_writes(chunk: int) -> None:
    real = os.write

    def write(fd: int, data) -> int:
        written = real(fd, bytes(data[:chunk]))
        time.sleep(0.0005)
        return written

    os.write = write


def main(path: str, n: int, batch: int, pad: int, who: str, chunk: int = 0) -> None:
    if chunk > 0:
        short_writes(chunk)
    store = EpisodeStore(path)
    done = store.keys()
    todo = [s for s in range(n) if episode_key(record(s, 0, who)) not in done]
    print("ready", flush=True)
    for i in range(0, len(todo), batch):
        store.append([record(s, pad, who) for s in todo[i:i + batch]])


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5],
         int(sys.argv[6]) if len(sys.argv) > 6 else 0)
