"""Benchmark: RLBench-style expert episodes per second, with full observations at every keyframe.

For each task, ``--episodes`` consecutive validation seeds are run with the keyframe expert in
this one process (one core). After the reset and after every keyframe the environment builds
the whole observation a PerAct- or RVT-style head would read: four 128² RGB-D renders, the
fused point cloud, the voxel grid and the five virtual views. Reported per task: episodes/s,
seconds and keyframes per episode, milliseconds per observation, and the share of the wall
time in each stage (physics — the keyframe motions and resets —, the four renders, fusion,
voxelisation, virtual views), plus the expert's success rate.

``--grids`` instead measures what chose the kit's grids (:mod:`uanb.sim.rlbench.geometry`):
voxelisation and dense-feature cost at 50³ and 100³, virtual-view cost and empty table pixels at
128² and 220², the expert's success with every keyframe snapped to a voxel centre at both
voxel sizes, and (when torch is installed) a small 3-D encoder–decoder's forward and training
step at both sizes.

    python -m uanb.bench.sim_rlbench [--episodes 5] [--tasks stack_blocks ...]
    python -m uanb.bench.sim_rlbench --grids [--snap-seeds 20]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

STAGES = ("physics", "render", "fusion", "voxels", "views")


def bench_task(name: str, episodes: int) -> dict:
    import uanb.sim.rlbench as rlb

    keyframes, successes = 0, 0
    with rlb.make(name) as env:
        t0 = time.perf_counter()
        for seed in rlb.seeds("validation", episodes):
            env.reset(seed=seed)
            for _ in range(env.max_steps):
                _, reward, terminated, truncated, _ = env.step(env.oracle_action())
                keyframes += 1
                if terminated or truncated:
                    break
            successes += reward > 0
        wall = time.perf_counter() - t0
        timings = dict(env.timings)
    observations = keyframes + episodes
    row = {"task": name, "episodes": episodes, "episodes_per_s": episodes / wall, "s_per_episode": wall / episodes,
           "keyframes_per_episode": keyframes / episodes, "success": successes / episodes,
           "ms_per_observation": 1e3 * sum(timings[s] for s in STAGES[1:]) / observations}
    for stage in STAGES:
        row[f"{stage}_share"] = timings[stage] / wall
        row[f"{stage}_ms"] = 1e3 * timings[stage] / (observations if stage != "physics" else keyframes)
    return row


def _timed(fn, repeats: int = 10):
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        out = fn()
    return 1e3 * (time.perf_counter() - t0) / repeats, out


def _scene():
    """Six 5 cm blocks on the table, seen by the four cameras: (cloud, workspace points grid)."""
    from uanb.sim.objects import block
    from uanb.sim.rlbench.cameras import fuse, make_cameras
    from uanb.sim.world import World

    with World() as world:
        world.reset()
        for k in range(6):
            world.add(block("red", 0.05), (0.35 + 0.06 * k, -0.2 + 0.07 * k), 0.3 * k)
        cams = make_cameras()
        images = {n: c.render(world.client) for n, c in cams.items()}
        return fuse(cams, images)


def _snapped_success(names, voxels: int, n: int) -> dict[str, float]:
    import uanb.sim.rlbench as rlb
    from uanb.sim.rlbench.geometry import snap_to_voxel

    out = {}
    for name in names:
        wins = 0
        with rlb.make(name, observe=False) as env:
            for seed in rlb.seeds("validation", n):
                env.reset(seed=seed)
                for _ in range(env.max_steps):
                    a = env.oracle_action()
                    a = replace(a, position=tuple(snap_to_voxel(a.position, voxels)))
                    _, reward, terminated, truncated, _ = env.step(a)
                    if terminated or truncated:
                        break
                wins += reward > 0
        out[name] = wins / n
    return out


def _head_cost(voxels: int) -> tuple[float, float] | None:
    try:
        import torch
        from torch import nn
    except ImportError:
        return None
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv3d(10, 16, 3, stride=2, padding=1), nn.ReLU(),
                        nn.Conv3d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
                        nn.Conv3d(32, 32, 3, padding=1), nn.ReLU(),
                        nn.ConvTranspose3d(32, 16, 4, stride=2, padding=1), nn.ReLU(),
                        nn.ConvTranspose3d(16, 1, 4, stride=2, padding=1))
    x = torch.randn(1, 10, voxels, voxels, voxels)
    with torch.no_grad():
        forward, _ = _timed(lambda: net(x), 3)
    batch = torch.randn(4, 10, voxels, voxels, voxels)
    opt = torch.optim.Adam(net.parameters())

    def step():
        loss = net(batch).flatten(1).logsumexp(1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    train, _ = _timed(step, 2)
    return forward, train / 1e3


def grids(snap_seeds: int) -> None:
    import uanb.sim.rlbench as rlb
    from uanb.sim.rlbench import views as vw
    from uanb.sim.rlbench.voxels import voxelise

    cloud = _scene()
    print(f"scene: six 5 cm blocks, {len(cloud)} points in the cube")
    for v in (50, 100):
        ms, grid = _timed(lambda: voxelise(cloud, v))
        ms_f, feats = _timed(lambda: grid.features(), 3)
        print(f"voxels {v:>3}³: voxelise {ms:5.1f} ms ({len(grid)} occupied); dense features "
              f"{ms_f:5.1f} ms, {feats.nbytes / 1e6:.0f} MB")
    table = np.stack(np.meshgrid(np.linspace(0.2, 0.8, 60), np.linspace(-0.4, 0.4, 80), [0.0], indexing="ij"),
                     -1).reshape(-1, 3)
    for size in (128, 220):
        for fill in (0, 1):
            ms, views = _timed(lambda: vw.render_views(cloud, size, fill), 5)
            pix = np.floor(vw.project(table, size)[0][0]).astype(int)
            empty = 1 - views.filled[0][pix[:, 0], pix[:, 1]].mean()
            print(f"views {size}² fill {fill}: {ms:5.1f} ms for five views; top-view table pixels empty "
                  f"{100 * empty:4.1f} %")
    for v in (50, 100):
        rates = _snapped_success(rlb.task_names(), v, snap_seeds)
        print(f"expert snapped to {v}³ voxel centres ({snap_seeds} validation seeds): "
              + ", ".join(f"{k} {r:.2f}" for k, r in rates.items()), flush=True)
    for v in (50, 100):
        cost = _head_cost(v)
        if cost is not None:
            print(f"3-D encoder-decoder at {v}³: forward {cost[0]:.0f} ms, training step (batch 4) {cost[1]:.2f} s")


def main(argv: list[str] | None = None) -> int:
    import uanb.sim.rlbench as rlb

    parser = argparse.ArgumentParser(prog="python -m uanb.bench sim_rlbench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=5, help="episodes per task")
    parser.add_argument("--tasks", nargs="+", default=None, help="task names (default: all)")
    parser.add_argument("--grids", action="store_true", help="measure the voxel and view grid choices instead")
    parser.add_argument("--snap-seeds", type=int, default=20, help="seeds per task for the snapped experts")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{os.cpu_count()} cores, load average {load:.2f}; {rlb.RLBENCH_SIM_VERSION}")
    if args.grids:
        grids(args.snap_seeds)
        return 0
    names = args.tasks or rlb.task_names()
    print(f"RLBench-style benchmark: {args.episodes} expert episodes per task, full observation (4 renders, "
          f"fusion, {rlb.VOXELS}³ voxels, 5 × {rlb.VIEW_SIZE}² views) after every keyframe, one process")
    header = (f"{'task':<30} {'ep/s':>5} {'s/ep':>5} {'kf/ep':>5} {'obs ms':>6} {'succ':>4} | "
              + " ".join(f"{s + '%':>8}" for s in STAGES) + " | " + " ".join(f"{s[:6] + ' ms':>9}" for s in STAGES))
    print(header)
    for name in names:
        r = bench_task(name, args.episodes)
        shares = " ".join(f"{100 * r[f'{s}_share']:>7.0f}%" for s in STAGES)
        ms = " ".join(f"{r[f'{s}_ms']:>9.1f}" for s in STAGES)
        print(f"{name:<30} {r['episodes_per_s']:>5.2f} {r['s_per_episode']:>5.2f} {r['keyframes_per_episode']:>5.1f} "
              f"{r['ms_per_observation']:>6.1f} {r['success']:>4.2f} | {shares} | {ms}", flush=True)
    print("(physics ms is per keyframe; the other stages per observation)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
