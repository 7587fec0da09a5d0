"""Benchmark: the committed CLIPort-style head at deployment.

Measured in one run (one torch thread, as each evaluation worker uses): (1) forward time per
step of the pick and the place head, fp32 and bf16 autocast; (2) one decoding step of each
method — temperature, softmax over the grid, the selector, the recorded entropy and
neighbourhood mass — on the head's real logits; (3) evaluation episodes per second through the
engine, inline, for greedy and for calibrated UA on pick and place. Ratios are printed against
the greedy / fp32 rows of the same run.
"""

from __future__ import annotations

import argparse
import tempfile
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench cliport", description=__doc__)
    parser.add_argument("--task", default="stack-block-pyramid-seq-seen-colors")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--tau-px", type=float, default=5.0)
    args = parser.parse_args(argv)

    import torch

    from .. import sim
    from ..evaluate import Decoder, evaluate, greedy
    from ..heads.cliport import CLIPortPolicy
    from ..heads.pretrained import load_cliport
    from ..heads.timing import median_ms
    from ..sim.camera import PICK_GRID, PLACE_GRID
    from ..studies.cliport import ua_method

    torch.set_num_threads(1)
    head = load_cliport()
    with sim.make(args.task) as env:
        obs, _ = env.reset(seed=sim.seeds("validation", 1)[0])
    rows = []
    for bf16 in (False, True):
        policy = CLIPortPolicy(head, bf16=bf16)
        tag = "bf16" if bf16 else "fp32"
        rows.append((f"pick forward ({tag})", median_ms(lambda: policy.pick_logits(obs), args.repeats)))
        rows.append((f"place forward ({tag})", median_ms(lambda: policy.place_logits(obs, (160, 80)),
                                                          args.repeats)))
    policy = CLIPortPolicy(head, bf16=True)
    pick, place = policy.pick_logits(obs), policy.place_logits(obs, (160, 80))
    temps = {"pick": 1.3, "place": 1.1}
    for method in (greedy(), ua_method("ua_both_cal", args.tau_px)):
        def decode(m=method):
            d = Decoder(m, temps)
            d.choose("pick", pick, PICK_GRID)
            d.choose("place", place, PLACE_GRID)
        rows.append((f"decode pick+place ({method.name})", median_ms(decode, args.repeats)))
    print(f"{'step':<34} {'ms':>9}")
    for name, ms in rows:
        print(f"{name:<34} {ms:>9.1f}")
    print(f"bf16 / fp32 forward: pick ×{rows[0][1] / rows[2][1]:.2f} faster, place ×{rows[1][1] / rows[3][1]:.2f}")

    from functools import partial

    from ..heads.pretrained import DEFAULT_CLIPORT, cliport_policy

    seeds = sim.seeds("validation", args.episodes)
    factory = partial(cliport_policy, DEFAULT_CLIPORT, True)
    rates = {}
    for method in (greedy(), ua_method("ua_pick_cal", args.tau_px), ua_method("ua_both_cal", args.tau_px)):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            recs = evaluate(factory, [args.task], [method], seeds, f"{tmp}/store.jsonl",
                            temperatures={args.task: temps}, executor="inline", progress=False)
            seconds = time.perf_counter() - t0
        steps = sum(r["steps"] for r in recs)
        rates[method.name] = (len(recs) / seconds, steps / seconds)
    print(f"\nengine, inline, {args.episodes} episodes of {args.task} (includes loading the weights once)")
    base = rates["greedy"][0]
    for name, (eps, sps) in rates.items():
        print(f"  {name:<12} {eps:6.2f} episodes/s  {sps:6.2f} steps/s  (×{eps / base:.2f} of greedy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
