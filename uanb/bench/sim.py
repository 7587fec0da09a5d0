"""Benchmark: expert episodes per second per core, for every task, rendering every step.

Each task runs ``--episodes`` consecutive validation seeds with the oracle, in this one
process (one core), rendering the 320 × 160 RGB-D observation after every step (as a policy
would need it). Reported per task: episodes/s, seconds per episode, renders and milliseconds
per render, physics steps per episode and per second of physics time, the share of time spent
rendering, and the mean reward. Goal: ≥ 1 episode/s on stack-block-pyramid-seq-seen-colors
(Ravens' own code on this machine: 12–23 s per demonstration).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

GOAL_TASK = "stack-block-pyramid-seq-seen-colors"
GOAL_EPISODES_PER_S = 1.0


def _timed(obj, name: str, bucket: dict) -> None:
    inner = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            bucket[name] = bucket.get(name, 0.0) + time.perf_counter() - t0
            bucket[name + "_calls"] = bucket.get(name + "_calls", 0) + 1

    setattr(obj, name, wrapper)


def bench_task(name: str, episodes: int) -> dict:
    import uanb.sim as sim
    from uanb.sim.demos import rollout

    bucket: dict = {}
    with sim.make(name) as env:
        _timed(env.world, "render", bucket)
        _timed(env.world, "step", bucket)
        physics_steps, rewards = 0, []
        t0 = time.perf_counter()
        for seed in sim.seeds("validation", episodes):
            episode = rollout(env, seed)
            physics_steps += episode.physics_steps
            rewards.append(episode.total_reward)
        wall = time.perf_counter() - t0
    renders = bucket.get("render_calls", 0)
    return {
        "task": name, "episodes": episodes, "episodes_per_s": episodes / wall, "s_per_episode": wall / episodes,
        "renders_per_episode": renders / episodes, "ms_per_render": 1e3 * bucket.get("render", 0.0) / max(renders, 1),
        "render_share": bucket.get("render", 0.0) / wall,
        "physics_steps_per_episode": physics_steps / episodes,
        "physics_steps_per_s": physics_steps / max(bucket.get("step", 0.0), 1e-9),
        "physics_share": bucket.get("step", 0.0) / wall, "mean_reward": float(np.mean(rewards)),
    }


def main(argv: list[str] | None = None) -> int:
    import uanb.sim as sim

    parser = argparse.ArgumentParser(prog="python -m uanb.bench sim", description=__doc__)
    parser.add_argument("--episodes", type=int, default=5, help="episodes per task")
    parser.add_argument("--tasks", nargs="+", default=None, help="Ravens-style task names (default: all)")
    parser.add_argument("--family", choices=("ravens", "rlbench", "all"), default="all",
                        help="which task family to time (RLBench-style: uanb.bench.sim_rlbench)")
    args = parser.parse_args(argv)
    if args.family == "rlbench":
        from . import sim_rlbench

        return sim_rlbench.main(["--episodes", str(args.episodes)])
    names = args.tasks or sim.task_names("ravens")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"sim benchmark: {args.episodes} expert episodes per task, observation rendered every step, "
          f"one process; {os.cpu_count()} cores, load average {load:.2f}; {sim.SIM_VERSION}")
    header = (f"{'task':<48} {'ep/s':>6} {'s/ep':>6} {'renders':>7} {'ms/rnd':>6} {'render%':>7} "
              f"{'phys%':>6} {'steps/ep':>8} {'steps/s':>8} {'reward':>6}")
    print(header)
    rows = []
    for name in names:
        r = bench_task(name, args.episodes)
        rows.append(r)
        print(f"{name:<48} {r['episodes_per_s']:>6.2f} {r['s_per_episode']:>6.2f} {r['renders_per_episode']:>7.1f} "
              f"{r['ms_per_render']:>6.1f} {100 * r['render_share']:>6.0f}% {100 * r['physics_share']:>5.0f}% "
              f"{r['physics_steps_per_episode']:>8.0f} {r['physics_steps_per_s']:>8.0f} {r['mean_reward']:>6.2f}",
              flush=True)
    goal = next((r for r in rows if r["task"] == GOAL_TASK), None)
    if goal is not None:
        ok = goal["episodes_per_s"] >= GOAL_EPISODES_PER_S
        print(f"\ngoal: >= {GOAL_EPISODES_PER_S:g} episode/s on {GOAL_TASK}: "
              f"{goal['episodes_per_s']:.2f} episodes/s -> {'met' if ok else 'NOT met'}")
    if args.family == "all" and not args.tasks:
        from . import sim_rlbench

        print()
        return sim_rlbench.main(["--episodes", str(args.episodes)])
    return 0
