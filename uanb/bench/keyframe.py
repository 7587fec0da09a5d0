"""Benchmark: the keyframe heads (PerAct- and RVT-style) at training and at deployment.

Measured in one run, one torch thread (as each evaluation worker and the pre-training use):
(1) per family, the forward pass of one keyframe and one training step of batch 4 (forward,
backward, Adam), fp32 and bf16 autocast, with the bf16 / fp32 ratio, each head's architecture
at random weights and a four-word vocabulary (the committed heads' larger vocabularies add
embedding rows, not compute); (2) per family, one decoding step of every method of its study
(the six heads: softmax at the method's T, the selector — for the RVT-style head on the five
views with RVT's 3-D recovery — the recorded entropy and neighbourhood mass) on the committed
head's logits for a real first observation, as a ratio to greedy.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from functools import partial
from typing import Any


def _decode(method: Any, temperatures: Mapping[str, float], heads: Mapping[str, Any], grids: Mapping[str, Any]) -> None:
    """One keyframe's decoding by ``method``: every head in order, as the policy does."""
    from ..evaluate import Decoder

    d = Decoder(method, temperatures)
    for h, z in heads.items():
        d.choose(h, z, grids[h])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench keyframe", description=__doc__)
    parser.add_argument("--task", default="close_jar")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--tau-cm", type=float, default=5.0)
    parser.add_argument("--temperature", type=float, default=1.5, help="T of the calibrated methods")
    parser.add_argument("--rvt-weights", default=None, help="RVT-style weights NAME or DIR/NAME (default: committed)")
    args = parser.parse_args(argv)

    import torch

    from ..evaluate import greedy
    from ..heads import peract, rvt
    from ..heads.pretrained import (
        DEFAULT_PERACT,
        DEFAULT_RVT,
        inference_bf16,
        load_peract,
        load_rvt,
        split_weights_name,
    )
    from ..heads.timing import median_ms
    from ..sim import splits
    from ..sim.rlbench.registry import make
    from ..studies.keyframe import peract as peract_study
    from ..studies.keyframe import rvt as rvt_study

    torch.set_num_threads(1)
    rows: list[tuple[str, float, str]] = []
    for family, measured in (("PerAct-style", peract.measure(args.repeats, threads=1)),
                             ("RVT-style", rvt.measure(args.repeats, threads=1))):
        print(f"{family}: {measured['parameters']:,.0f} parameters")
        for what in ("forward_ms", "train_step_ms"):
            keys = sorted((k for k in measured if k.startswith(what)), key=lambda k: "bf16" in k)
            fp32 = next(k for k in keys if "fp32" in k)
            for k in keys:
                rows.append((f"{family} {k}", measured[k], f"× {measured[k] / measured[fp32]:.2f} of fp32"))
    rvt_name, rvt_dir = split_weights_name(args.rvt_weights or DEFAULT_RVT)
    families = (("PerAct-style", peract.PerActPolicy, load_peract, DEFAULT_PERACT, None, peract_study, "voxels"),
                ("RVT-style", rvt.RVTPolicy, load_rvt, rvt_name, rvt_dir, rvt_study, "cloud"))
    for family, policy_class, load, weights, directory, study, observe in families:
        try:
            head = load(weights, directory)
        except FileNotFoundError as exc:  # a head not trained yet: its forward and step rows above still stand
            print(f"{family} decoding not measured: {exc}")
            continue
        policy = policy_class(head, bf16=inference_bf16(None, weights, directory), memo=False)
        with make(args.task, observe=(observe,)) as env:
            obs, _ = env.reset(seed=splits.validation_seeds("sweep", 1)[0])
        heads = policy.logits(obs, 0)
        temps = {h: args.temperature for h in peract.HEADS}
        methods = [greedy()] + [study.ua_method(v.name, args.tau_cm) for v in study.VARIANTS]
        decode_ms = {m.name: median_ms(partial(_decode, m, temps, heads, policy.grids), args.repeats)
                     for m in methods}
        for name, ms in decode_ms.items():
            rows.append((f"{family} decode ({name}, τ {args.tau_cm:g} cm)", ms,
                         f"× {ms / decode_ms['greedy']:.2f} of greedy"))
    width = max(len(r[0]) for r in rows)
    for label, ms, ratio in rows:
        print(f"{label:<{width}} {ms:9.2f} ms   {ratio}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
