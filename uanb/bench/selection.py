"""Benchmark: uncertainty-aware selection on PerAct-, CLIPort- and RVT-sized heads, one thread.

Grids are policy-like: softmax of three Gaussian blobs (σ 1.5–4 cells, heights 8–16) over
unit-variance-×2 noise, float32, fixed seed. Every case times its methods in the same process,
interleaved round by round (median over ``--repeats`` rounds, min also shown), and reports
each as a ratio to the case's exact method and to the memory floor (one read + write of the
grid, ``np.copyto`` into a preallocated array). Slow references (the shifted-add sum, the
O(|A|²) brute force) run ``--slow-repeats`` times. Threads: OMP/MKL/OpenBLAS set to 1 before
numpy is imported, ``scipy.fft`` called with ``workers=1``.

Goals checked: exact L2 ``ua_select`` on 100³ with τ = 5 in ≤ 10 ms; and no slower than the
vectorised dense-matrix reference of the paper's Algorithm 2 (1331 candidates × 4000 kept).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from ..selection import (  # noqa: E402
    gaussian_blur,
    greedy,
    neighbourhood_sum,
    ua_select,
    ua_sparse_select,
)
from ..selection.reference import brute_force_sum, shifted_add_sum, sparse_select_dense  # noqa: E402

GOAL_EXACT_MS = 10.0


def peaked_grid(shape: tuple[int, ...], rng: np.random.Generator, blobs: int = 3,
                channel_axis: bool = False) -> np.ndarray:
    """Softmax (over the whole array) of Gaussian blobs on noise, float32."""
    z = 2.0 * rng.standard_normal(shape).astype(np.float32)
    summed = shape[1:] if channel_axis else shape
    axes = [np.arange(n, dtype=np.float32) for n in summed]
    for _ in range(blobs):
        c = [rng.uniform(0.1 * n, 0.9 * n) for n in summed]
        sigma = rng.uniform(1.5, 4.0)
        bump = np.float32(rng.uniform(8, 16))
        for axis, (a, ck) in enumerate(zip(axes, c)):
            g = np.exp(-((a - ck) ** 2) / (2 * sigma**2)).reshape([-1 if k == axis else 1 for k in range(len(summed))])
            bump = bump * g
        if channel_axis:
            z[int(rng.integers(shape[0]))] += bump
        else:
            z += bump
    z -= z.max()
    p = np.exp(z)
    p /= p.sum(dtype=np.float64)
    return p.astype(np.float32)


@dataclass
class Method:
    name: str
    run: Callable[[], object]
    slow: bool = False
    exact: bool = False
    times: list[float] = field(default_factory=list)
    result: object = None


def floor_method(p: np.ndarray) -> Method:
    out = np.empty_like(p)
    return Method("memory floor (np.copyto, read+write once)", lambda: np.copyto(out, p))


def time_case(methods: list[Method], repeats: int, slow_repeats: int) -> None:
    """Interleave the methods round by round so that load changes hit them alike."""
    for m in methods:  # warm-up: caches (kernels, FFT plans), page faults
        if not m.slow:
            m.result = m.run()
    for r in range(repeats):
        for m in methods:
            if m.slow and r >= slow_repeats:
                continue
            t0 = time.perf_counter()
            res = m.run()
            m.times.append(time.perf_counter() - t0)
            m.result = res


def report(case: str, methods: list[Method], rows: list[tuple]) -> None:
    exact = next(m for m in methods if m.exact)
    floor = next(m for m in methods if m.name.startswith("memory floor"))
    t_exact = float(np.median(exact.times))
    t_floor = float(np.median(floor.times))
    for m in methods:
        med = float(np.median(m.times))
        same = ""
        if isinstance(m.result, tuple) and isinstance(exact.result, tuple) and m is not exact:
            same = "yes" if m.result == exact.result else "no"
        rows.append((case, m.name, med * 1e3, min(m.times) * 1e3, len(m.times), med / t_exact,
                     med / t_floor, same))


def argmax_of(f: Callable[[], np.ndarray]) -> Callable[[], tuple]:
    def run():
        s = f()
        return tuple(int(i) for i in np.unravel_index(int(np.argmax(s)), s.shape))
    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench selection", description=__doc__)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--slow-repeats", type=int, default=3, help="repeats of the slow references")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-brute", action="store_true", help="skip the O(|A|^2) brute force on 32^3")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    rows: list[tuple] = []
    goals: list[str] = []
    print(f"selection benchmark: numpy {np.__version__}, scipy {scipy.__version__}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}, scipy.fft workers=1, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")

    # ---- PerAct: 100³ translation head, L2, τ = 5 voxels
    p = peaked_grid((100, 100, 100), rng)
    case = "PerAct 100^3 L2 tau=5"
    methods = [
        Method("ua_select (exact Algorithm 1)", lambda: ua_select(p, 5.0), exact=True),
        Method("neighbourhood_sum fft + argmax (exact, full grid)",
               argmax_of(lambda: neighbourhood_sum(p, 5.0, method="fft"))),
        Method("ua_sparse_select (Algorithm 2, k-d tree)", lambda: ua_sparse_select(p, 5.0)),
        Method("Algorithm 2 dense reference (1331 x 4000 matrix)", lambda: sparse_select_dense(p, 5.0)),
        Method("greedy (argmax)", lambda: greedy(p)),
        Method("shifted-add reference (485 shifted copies)", argmax_of(lambda: shifted_add_sum(p, 5.0)),
               slow=True),
        floor_method(p),
    ]
    time_case(methods, args.repeats, args.slow_repeats)
    report(case, methods, rows)
    t_exact = float(np.median(methods[0].times)) * 1e3
    t_dense = float(np.median(methods[3].times)) * 1e3
    goals.append(f"exact L2 ua_select on 100^3, tau=5: {t_exact:.2f} ms (goal <= {GOAL_EXACT_MS:.0f} ms) -> "
                 f"{'MET' if t_exact <= GOAL_EXACT_MS else 'NOT MET'}")
    goals.append(f"exact ua_select vs dense Algorithm 2 reference: {t_exact:.2f} ms vs {t_dense:.2f} ms "
                 f"(x{t_dense / t_exact:.1f}) -> {'MET' if t_exact <= t_dense else 'NOT MET'}")
    checks = [m.result == methods[0].result for m in methods[1:2] + methods[5:6]]
    goals.append(f"exact ua_select agrees with the full FFT sum and the shifted-add reference: "
                 f"{'yes' if all(checks) else 'NO'}")

    # ---- the same head after temperature scaling with T = 7 (flat: the search falls back)
    flat = np.exp(np.log(np.maximum(p.astype(np.float64), 1e-300)) / 7.0)
    flat = (flat / flat.sum()).astype(np.float32)
    case = "PerAct 100^3 L2 tau=5, T=7"
    methods = [
        Method("ua_select (exact Algorithm 1)", lambda: ua_select(flat, 5.0), exact=True),
        Method("neighbourhood_sum fft + argmax", argmax_of(lambda: neighbourhood_sum(flat, 5.0, method="fft"))),
        Method("Algorithm 2 dense reference", lambda: sparse_select_dense(flat, 5.0)),
        floor_method(flat),
    ]
    time_case(methods, args.repeats, args.slow_repeats)
    report(case, methods, rows)

    case = "PerAct 100^3 Linf tau=5 closed"
    methods = [
        Method("ua_select (exact Algorithm 1)", lambda: ua_select(p, 5.0, "linf", closed=True), exact=True),
        Method("neighbourhood_sum box + argmax",
               argmax_of(lambda: neighbourhood_sum(p, 5.0, "linf", closed=True, method="box"))),
        floor_method(p),
    ]
    time_case(methods, args.repeats, args.slow_repeats)
    report(case, methods, rows)

    # ---- brute force on 32³
    q = peaked_grid((32, 32, 32), rng)
    case = "32^3 L2 tau=5"
    methods = [
        Method("ua_select (exact Algorithm 1)", lambda: ua_select(q, 5.0), exact=True),
        Method("neighbourhood_sum auto + argmax", argmax_of(lambda: neighbourhood_sum(q, 5.0))),
        Method("shifted-add reference", argmax_of(lambda: shifted_add_sum(q, 5.0)), slow=True),
        floor_method(q),
    ]
    if not args.no_brute:
        methods.insert(3, Method("O(|A|^2) brute force (distance matrix in row chunks)",
                                 argmax_of(lambda: brute_force_sum(q, 5.0)), slow=True))
    time_case(methods, args.repeats, 1 if not args.no_brute else args.slow_repeats)
    report(case, methods, rows)

    # ---- CLIPort pick 320×160 and place 36×320×160; RVT views 5×220×220
    pick = peaked_grid((320, 160), rng)
    case = "CLIPort pick 320x160 Linf tau=5 closed"
    methods = [
        Method("ua_select (exact, 11x11 box)", lambda: ua_select(pick, 5.0, "linf", closed=True), exact=True),
        Method("neighbourhood_sum box + argmax",
               argmax_of(lambda: neighbourhood_sum(pick, 5.0, "linf", closed=True))),
        Method("ua_select L2 tau=5", lambda: ua_select(pick, 5.0)),
        Method("greedy (argmax)", lambda: greedy(pick)),
        floor_method(pick),
    ]
    time_case(methods, args.repeats, args.slow_repeats)
    report(case, methods, rows)

    place = peaked_grid((36, 320, 160), rng, channel_axis=True)
    case = "CLIPort place 36x320x160 Linf tau=5 per rotation"
    methods = [
        Method("ua_select (exact, channel axis)",
               lambda: ua_select(place, 5.0, "linf", closed=True, channel_axis=True), exact=True),
        Method("neighbourhood_sum box + argmax",
               argmax_of(lambda: neighbourhood_sum(place, 5.0, "linf", closed=True, channel_axis=True))),
        Method("ua_select, rotation summed too (periodic, 10 deg/bin, tau=5)",
               lambda: ua_select(place, 5.0, "linf", spacing=(10.0, 1.0, 1.0),
                                 periodic=(True, False, False), closed=True)),
        Method("greedy (argmax)", lambda: greedy(place)),
        floor_method(place),
    ]
    time_case(methods, args.repeats, args.slow_repeats)
    report(case, methods, rows)

    views = peaked_grid((5, 220, 220), rng, channel_axis=True)
    case = "RVT views 5x220x220"
    methods = [
        Method("ua_select L2 tau=3 per view (exact)",
               lambda: ua_select(views, 3.0, channel_axis=True), exact=True),
        Method("gaussian_blur 3x3 sigma=3 + argmax (RVT)",
               argmax_of(lambda: gaussian_blur(views, 3.0, radius=1, channel_axis=True))),
        Method("greedy (argmax)", lambda: greedy(views)),
        floor_method(views),
    ]
    time_case(methods, args.repeats, args.slow_repeats)
    report(case, methods, rows)

    width = max(len(r[1]) for r in rows)
    cw = max(len(r[0]) for r in rows)
    print(f"\n{'case':<{cw}}  {'method':<{width}}  {'median ms':>10}  {'min ms':>9}  {'runs':>4}  "
          f"{'x exact':>8}  {'x floor':>9}  same choice")
    for case, name, med, low, n, rel, fl, same in rows:
        print(f"{case:<{cw}}  {name:<{width}}  {med:>10.2f}  {low:>9.2f}  {n:>4}  {rel:>8.2f}  {fl:>9.1f}  {same}")
    print()
    for g in goals:
        print("  " + g)
    return 0
