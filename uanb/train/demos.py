"""Demonstration datasets for pre-training: expert steps as arrays, cached per (task, split, range).

A demonstration set is named by (task, split, first seed index, count) and regenerated bit for
bit from the seeds by :func:`uanb.sim.demos.expert_episodes`: only successful expert episodes
are kept (the task's ``is_success``), the discarded seeds are listed. An RLBench-style task's
set holds keyframes instead (:mod:`uanb.train.keyframes`), cached under that simulator's version.
A Ravens-style set is one ``.npz`` of

* ``color`` (N, 320, 160, 3) uint8 and ``height`` (N, 320, 160) float16 (metres; float16 is
  exact to 0.1 mm below 0.28 m), the observation *before* each expert step;
* ``pick_rc``, ``place_rc`` (N, 2) int16 pixels (row, col) of the expert's pick and place;
* ``rotation`` (N,) int16: yaw bin of place.yaw − pick.yaw (36 bins of 10°);
* ``instruction`` (N,) str, ``seed`` and ``step`` (N,) int32.

Alongside it a small JSON record (seed, step, instruction and the expert's world action per
step, plus kept/discarded counts and the simulator version): that record is what the kit
commits; the arrays are a cache under ``runs/`` and are rebuilt from it. Generation is
resumable per set (each file is written atomically) and can use several processes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from ..artifacts import repo_root, write_atomic
from .demo_set import DemoSet


def default_cache() -> Path:
    """``$UANB_DEMO_CACHE`` or ``<repo>/runs/demos``."""
    return Path(os.environ.get("UANB_DEMO_CACHE", repo_root() / "runs" / "demos"))


def is_rlbench(task: str) -> bool:
    """Whether ``task`` is an RLBench-style task (its sets are keyframes: :mod:`uanb.train.keyframes`)."""
    from ..sim.registry import is_rlbench as rlbench

    return rlbench(task)


def _sim_dir(cache: Path, task: str | None = None) -> Path:
    if task is not None and is_rlbench(task):
        from ..sim.rlbench.physics import RLBENCH_SIM_VERSION

        return cache / RLBENCH_SIM_VERSION
    from ..sim import SIM_VERSION

    return cache / SIM_VERSION


def generate(demo_set: DemoSet, max_tries: int | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Run the expert; return (arrays, record) of ``demo_set`` (see the module docstring)."""
    from ..sim import SIM_VERSION
    from ..sim.camera import action_cells
    from ..sim.demos import expert_episodes

    cols: dict[str, list] = {k: [] for k in ("color", "height", "pick_rc", "place_rc", "rotation",
                                             "instruction", "seed", "step")}
    episodes = []
    run = expert_episodes(demo_set.task, demo_set.split, demo_set.count, start=demo_set.start,
                          max_tries=max_tries)
    for episode in run:
        steps = []
        for k, s in enumerate(episode.steps):
            pick_rc, place_rc, rotation = action_cells(s.action)
            instruction = str(s.obs["instruction"])
            for key, value in (("color", s.obs["color"]), ("height", s.obs["height"].astype(np.float16)),
                               ("pick_rc", pick_rc), ("place_rc", place_rc), ("rotation", rotation),
                               ("instruction", instruction), ("seed", episode.seed), ("step", k)):
                cols[key].append(value)
            steps.append({"instruction": instruction, "action": [list(s.action.pick), list(s.action.place)]})
        episodes.append({"seed": episode.seed, "steps": steps})
    arrays = {
        "color": np.stack(cols["color"]).astype(np.uint8),
        "height": np.stack(cols["height"]).astype(np.float16),
        "pick_rc": np.asarray(cols["pick_rc"], dtype=np.int16),
        "place_rc": np.asarray(cols["place_rc"], dtype=np.int16),
        "rotation": np.asarray(cols["rotation"], dtype=np.int16),
        "instruction": np.asarray(cols["instruction"]),
        "seed": np.asarray(cols["seed"], dtype=np.int32),
        "step": np.asarray(cols["step"], dtype=np.int32),
    }
    record = {"task": demo_set.task, "split": demo_set.split, "start": demo_set.start,
              "count": demo_set.count, "sim_version": SIM_VERSION, "kept": len(episodes),
              "discarded_seeds": run.discarded, "steps": int(len(arrays["seed"])), "episodes": episodes}
    return arrays, record


def path_of(demo_set: DemoSet, cache: Path | None = None) -> Path:
    """Where the set is cached: under the simulator version of its task's family."""
    return _sim_dir(cache or default_cache(), demo_set.task) / f"{demo_set.stem}.npz"


def ensure(demo_set: DemoSet, cache: Path | None = None) -> Path:
    """The cached ``.npz`` of ``demo_set``, generated first when missing (atomic write)."""
    path = path_of(demo_set, cache)
    if path.is_file():
        return path
    if is_rlbench(demo_set.task):
        from .keyframes import generate as generate_keyframes

        arrays, record = generate_keyframes(demo_set)
    else:
        arrays, record = generate(demo_set)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    # the record first: a cached .npz (what ``ensure`` checks for) always has its .json
    write_atomic(path.with_suffix(".json"), json.dumps(record, indent=1) + "\n")
    os.replace(tmp, path)
    return path


def _ensure_str(args: tuple[DemoSet, str | None]) -> str:
    demo_set, cache = args
    return str(ensure(demo_set, Path(cache) if cache else None))


def ensure_all(demo_sets: Sequence[DemoSet], cache: Path | None = None, workers: int = 1,
               progress: bool = True) -> list[Path]:
    """Every set of ``demo_sets``, generating the missing ones on ``workers`` processes."""
    todo = [d for d in demo_sets if not path_of(d, cache).is_file()]
    if todo and progress:
        print(f"generating {len(todo)} of {len(demo_sets)} demonstration sets "
              f"({sum(d.count for d in todo)} episodes) on {workers} process(es)", flush=True)
    args = [(d, str(cache) if cache else None) for d in todo]
    if workers > 1 and len(todo) > 1:
        with ProcessPoolExecutor(workers) as pool:
            for d, p in zip(todo, pool.map(_ensure_str, args)):
                if progress:
                    print(f"  {d.stem}: {p}", flush=True)
    else:
        for a in args:
            p = _ensure_str(a)
            if progress:
                print(f"  {a[0].stem}: {p}", flush=True)
    return [path_of(d, cache) for d in demo_sets]


def load(paths: Iterable[Path]) -> dict[str, np.ndarray]:
    """Concatenate cached sets into one dict of arrays (plus ``task`` per row).

    The result is allocated once and filled set by set, so loading never holds two copies of
    the images (6000 demonstrations are about 8 GB of colour and height)."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no demonstration sets given")
    rows, texts = [], []
    for p in paths:  # first pass: row counts and instruction widths, from the small members only
        with np.load(p) as z:
            rows.append(len(z["seed"]))
            texts.append(z["instruction"].dtype)
    total = int(sum(rows))
    with np.load(paths[0]) as z:
        keys = list(z.files)
        first = {k: z[k] for k in keys}
    out = {}
    for k in keys:
        dtype = max(texts, key=lambda d: d.itemsize) if k == "instruction" else first[k].dtype
        out[k] = np.empty((total, *first[k].shape[1:]), dtype=dtype)
    task_width = max(len(p.name.split("--")[0]) for p in paths)
    out["task"] = np.empty(total, dtype=f"<U{task_width}")
    start = 0
    for p, n in zip(paths, rows):
        with np.load(p) as z:
            for k in keys:
                out[k][start:start + n] = z[k]
        out["task"][start:start + n] = p.name.split("--")[0]
        start += n
    return out


def chunked(demo_set: DemoSet, size: int) -> list[DemoSet]:
    """Split a set into consecutive pieces of at most ``size`` demonstrations (parallel, resumable).

    Pieces are by seed *index* range; a piece keeps trying consecutive seeds past its range
    only if some of its own fail (rare: one of 6000 training seeds of the six tasks), and the
    next piece then holds that episode too; :func:`drop_repeated` keeps it once.
    """
    out, start = [], demo_set.start
    while start < demo_set.start + demo_set.count:
        n = min(size, demo_set.start + demo_set.count - start)
        out.append(DemoSet(demo_set.task, demo_set.split, n, start))
        start += n
    return out


def drop_repeated(arrays: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], list[tuple[str, int]]]:
    """``arrays`` without the rows of an episode an earlier piece already holds, and those
    episodes' (task, seed).

    Pieces are disjoint by seed index, but a piece whose own seeds fail keeps trying the
    seeds after its range (:func:`chunked`), which the next piece starts from: that episode
    is then kept in both. It is the same episode (the same seed plays the same way), so it is
    kept once, from the first piece that holds it; the task has one demonstration fewer than
    asked, and the training provenance says so.
    """
    keys = np.rec.fromarrays([arrays["task"], arrays["seed"], arrays["step"]])
    _, first = np.unique(keys, return_index=True)
    keep = np.zeros(len(keys), dtype=bool)
    keep[first] = True
    if keep.all():
        return arrays, []
    repeated = sorted({(str(t), int(s)) for t, s in zip(arrays["task"][~keep], arrays["seed"][~keep])})
    return {k: v[keep] for k, v in arrays.items()}, repeated
