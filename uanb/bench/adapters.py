"""Benchmark: what reading a real model's native outputs costs (:mod:`uanb.adapters`) against the
selection it feeds, per keyframe, one thread.

Cases, float32 torch tensors of the models' own shapes (random logits with one planted blob):

* PerAct 100³: ``PerActLayout.heads(q_trans, rot_grip_q, collision_q)`` against greedy, exact
  UA (τ = 5 cm) and the paper's sparse Algorithm 2 (τ = 5 cm) on the translation head;
* RVT 5 × 224²: ``RVTLayout.heads(trans, feat)`` against RVT's 3-D recovery (greedy) and exact
  UA (τ = 3 cm) over ``--rvt-candidates``³ points (RVT's own is 224³; the sampler is built once
  per layout, timed apart);
* CLIPort 320 × 160 (× 36): ``CLIPortLayout.pick`` + ``place`` (logits; and the softmax=True
  probabilities with their check) against pick UA (τ = 3 px, L∞ box) and greedy place.

Every case times its calls interleaved round by round; medians over ``--repeats`` rounds.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402


def _timed(calls: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median milliseconds of each call, interleaved round by round (one warm-up round)."""
    times: dict[str, list[float]] = {k: [] for k in calls}
    for r in range(repeats + 1):
        for name, fn in calls.items():
            t0 = time.perf_counter()
            fn()
            if r:
                times[name].append(1000 * (time.perf_counter() - t0))
    return {k: float(np.median(v)) for k, v in times.items()}


def _blob(shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    z = rng.normal(size=shape).astype(np.float32)
    centre = [rng.integers(n // 4, 3 * n // 4) for n in shape[-3:]] if len(shape) >= 3 else None
    if centre is not None:
        grids = np.ogrid[tuple(slice(0, n) for n in shape[-3:])]
        d2 = sum((g - c) ** 2 for g, c in zip(grids, centre))
        z += (12 * np.exp(-d2 / 8.0)).astype(np.float32)
    return z


def _report(title: str, ms: dict[str, float], adapter: str) -> None:
    print(f"\n{title}")
    for name, v in ms.items():
        ratio = "" if name == adapter else f"   adapter / this = {ms[adapter] / v:.3f}"
        print(f"  {name:<42} {v:9.2f} ms{ratio}")


def peract_case(repeats: int) -> dict[str, float]:
    import torch

    from ..adapters import PerActLayout
    from ..evaluate import Decoder, greedy, sparse, ua

    rng = np.random.default_rng(0)
    layout = PerActLayout()
    q = torch.from_numpy(_blob((1, 1, 100, 100, 100), rng))
    rot = torch.from_numpy(rng.normal(size=(1, 218)).astype(np.float32))
    col = torch.tensor([[0.0, 1.0]])
    heads = layout.heads(q, rot, col)[0]
    t = heads["translation"]
    calls = {"adapter: heads(q_trans, rot_grip_q, collision_q)": lambda: layout.heads(q, rot, col),
             "greedy translation": lambda: Decoder(greedy(), {"translation": 1.5}).choose("translation", *t),
             "exact UA, tau 5 cm": lambda: Decoder(ua(0.05), {"translation": 1.5}).choose("translation", *t),
             "sparse Algorithm 2, tau 5 cm": lambda: Decoder(sparse(0.05), {"translation": 1.5}).choose(
                 "translation", *t)}
    ms = _timed(calls, repeats)
    _report("PerAct, q_trans (1, 1, 100, 100, 100) float32", ms, next(iter(calls)))
    return ms


def rvt_case(repeats: int, candidates: int, size: int = 224) -> dict[str, float]:
    import torch

    from ..adapters import RVTLayout
    from ..evaluate import Decoder, greedy, ua

    half = size / 2
    rows = [((1, 1), (0, 1)), ((2, -1), (1, 1)), ((2, -1), (1, -1)), ((2, -1), (0, 1)), ((2, -1), (0, -1))]

    def row(axis: int, sign: int) -> np.ndarray:
        r = np.zeros(4)
        r[axis], r[3] = sign * half, half - 0.5
        return r

    projection = np.stack([np.stack([row(*a), row(*b)]) for a, b in rows])  # five orthographic views of [-1, 1]³
    layout = RVTLayout(projection, image_size=size, candidates=candidates)
    t0 = time.perf_counter()
    layout.sampler  # noqa: B018 (built once per layout)
    build_ms = 1000 * (time.perf_counter() - t0)
    rng = np.random.default_rng(1)
    trans = torch.from_numpy(rng.normal(size=(1, 5, size, size)).astype(np.float32))
    feat = torch.from_numpy(rng.normal(size=(1, 220)).astype(np.float32))
    t = layout.heads(trans, feat)[0]["translation"]
    tau = 3 * 2.0 / candidates  # three candidate steps, in the cube frame's units (scale 1)
    calls = {"adapter: heads(trans, feat)": lambda: layout.heads(trans, feat),
             "greedy 3-D recovery": lambda: Decoder(greedy(), {"translation": 1.5}).choose("translation", *t),
             "exact UA, tau = 3 candidate steps": lambda: Decoder(ua(tau), {"translation": 1.5}).choose(
                 "translation", *t)}
    ms = _timed(calls, repeats)
    _report(f"RVT, trans (1, 5, {size}, {size}) float32, {candidates}^3 candidates (sampler built once: "
            f"{build_ms:.0f} ms)", ms, next(iter(calls)))
    return ms | {"sampler build": build_ms}


def cliport_case(repeats: int) -> dict[str, float]:
    import torch

    from ..adapters import CLIPortLayout
    from ..evaluate import Decoder, greedy, ua

    rng = np.random.default_rng(2)
    layout = CLIPortLayout()
    attention = torch.from_numpy(rng.normal(size=(1, 320 * 160)).astype(np.float32))
    transport = torch.from_numpy(rng.normal(size=(1, 36, 320, 160)).astype(np.float32))
    probs = torch.softmax(transport.reshape(1, -1), -1).reshape(36, 320, 160).permute(1, 2, 0)
    pick, place = layout.pick(attention), layout.place(transport)
    method = ua(3 * 0.003125, heads=("pick",), metric="linf", closed=True)
    calls = {"adapter: pick(attention) + place(transport)": lambda: (layout.pick(attention), layout.place(transport)),
             "adapter: place(softmax=True (H, W, R) probabilities)": lambda: layout.place(probs, True),
             "pick UA tau 3 px + greedy place": lambda: (
                 Decoder(method, {"pick": 1.2, "place": 0.9}).choose("pick", *pick),
                 Decoder(greedy(), {"place": 0.9}).choose("place", *place))}
    ms = _timed(calls, repeats)
    _report("CLIPort, attention (1, 51200) and transport (1, 36, 320, 160) float32", ms, next(iter(calls)))
    print(f"  ratio adapter / selection = {ms[next(iter(calls))] / ms['pick UA tau 3 px + greedy place']:.3f}")
    return ms


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench adapters", description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--rvt-candidates", type=int, default=100, help="candidate points per axis (RVT: 224)")
    parser.add_argument("--only", choices=("peract", "rvt", "cliport"))
    args = parser.parse_args(argv)
    for name, case in (("peract", lambda: peract_case(args.repeats)),
                       ("rvt", lambda: rvt_case(args.repeats, args.rvt_candidates)),
                       ("cliport", lambda: cliport_case(args.repeats))):
        if args.only in (None, name):
            case()
    return 0
