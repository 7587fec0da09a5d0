"""Benchmark: :meth:`uanb.conformal.ConformalActionSets.predict_set` per map, one thread, on a
PerAct-style 50³ translation map and a CLIPort-style 320 × 160 pick map, for the three scores
(LAC, APS, the neighbourhood score at τ = 2 cells, L2), with the temperature applied inside.

Maps are policy-like logits (a few Gaussian blobs over noise, float32, fixed seed); the fit uses
40 demonstrations of 5 steps. Every score's calls are interleaved round by round; medians over
``--repeats`` rounds, and the ratio to the LAC set of the same map.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from ..conformal import ConformalActionSets  # noqa: E402
from ..geometry import Grid  # noqa: E402


def _maps(shape: tuple[int, ...], n: int, rng: np.random.Generator) -> np.ndarray:
    z = rng.normal(size=(n, *shape)).astype(np.float32)
    axes = np.ogrid[tuple(slice(0, s) for s in shape)]
    for i in range(n):
        for _ in range(3):
            c = [rng.integers(s // 5, 4 * s // 5) for s in shape]
            z[i] += (10 * np.exp(-sum((a - ci) ** 2 for a, ci in zip(axes, c)) / 8.0)).astype(np.float32)
    return z


def case(name: str, grid: Grid, repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    maps = _maps(grid.shape, 40 * 5 + 1, rng)
    fit_maps = [maps[5 * d:5 * d + 5] for d in range(40)]
    experts = [np.array([int(np.argmax(m)) for m in demo]) for demo in fit_maps]
    fresh = maps[-1:]
    tau = 2 * max(grid.spacing)
    predictors = {score: ConformalActionSets(alpha=0.1, score=score, grid=grid, temperature=1.3,
                                             tau=tau if score == "neighbourhood" else None).fit(fit_maps, experts)
                  for score in ("lac", "aps", "neighbourhood")}
    times: dict[str, list[float]] = {k: [] for k in predictors}
    for r in range(repeats + 1):
        for score, p in predictors.items():
            t0 = time.perf_counter()
            p.predict_set(fresh)
            if r:
                times[score].append(1000 * (time.perf_counter() - t0))
    ms = {k: float(np.median(v)) for k, v in times.items()}
    print(f"\n{name}, predict_set on one map (fit on 40 demonstrations x 5 steps)")
    for score, v in ms.items():
        print(f"  {score:<14} {v:8.2f} ms   / LAC = {v / ms['lac']:.2f}")
    return ms


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench conformal", description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    case("PerAct-style 50^3 translation (2 cm voxels)", Grid.of((50, 50, 50), spacing=0.02, units="m"), args.repeats)
    case("CLIPort-style 320 x 160 pick (3.125 mm pixels)", Grid.of((320, 160), spacing=0.003125, units="m"),
         args.repeats)
    return 0
