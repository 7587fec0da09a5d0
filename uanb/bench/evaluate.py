"""Benchmark: the evaluation engine's throughput with the (synthetic) noisy-expert policy.

Measured in one run, on one task: (1) the bare simulation — oracle actions stepped directly,
observations rendered, no policy; (2) the engine inline with the noisy expert (heatmaps for
both heads, temperature, greedy decoding, records, fsync-ed store); (3) the engine on 2 worker
processes. Printed: episodes per second, the engine's overhead per episode over the bare
simulation, and the scaling ratio of 2 workers over 1.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def bare_episodes(task: str, seeds: list[int]) -> float:
    """Seconds for expert episodes stepped directly (rendering every step)."""
    from .. import sim

    env = sim.make(task)
    start = time.perf_counter()
    for seed in seeds:
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.oracle_action())
            done = terminated or truncated
    elapsed = time.perf_counter() - start
    env.close()
    return elapsed


def engine_episodes(task: str, seeds: list[int], executor: str, workers: int) -> float:
    """Seconds for the engine to run the noisy expert (greedy) on ``seeds``."""
    from .. import sim
    from ..evaluate import evaluate, greedy
    from ..heads.noisy_expert import make_noisy_expert

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        evaluate(make_noisy_expert, [task], [greedy()], seeds, Path(tmp) / "s.jsonl",
                 env_factory=sim.make, executor=executor, workers=workers, progress=False)
        return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench evaluate", description=__doc__)
    parser.add_argument("--task", default="stack-block-pyramid-seq-seen-colors")
    parser.add_argument("--episodes", type=int, default=12)
    args = parser.parse_args(argv)
    from .. import sim

    seeds = sim.seeds("validation", args.episodes)
    bare = bare_episodes(args.task, seeds)
    inline = engine_episodes(args.task, seeds, "inline", 1)
    two = engine_episodes(args.task, seeds, "local", 2)
    n = len(seeds)
    print(f"evaluation engine, noisy expert (synthetic), {args.task}, {n} episodes")
    print(f"{'run':<34}{'episodes/s':>12}{'s/episode':>12}")
    for name, secs in (("bare simulation (oracle, render)", bare), ("engine, inline (1 process)", inline),
                       ("engine, 2 worker processes", two)):
        print(f"{name:<34}{n / secs:>12.2f}{secs / n:>12.3f}")
    print(f"engine overhead per episode over the bare simulation: {(inline - bare) / n * 1e3:.0f} ms "
          f"(x{inline / bare:.2f}); 2 workers / 1: x{inline / two:.2f} (includes spawning 2 processes)")
    return 0
