"""Benchmark: one evaluation episode of the committed CLIPort-style head, phase by phase.

Inline, one torch thread, the study's method mix (greedy and the four UA variants at τ = 5 px)
on consecutive validation seeds reserved for sweeps, every method of a seed one after the
other as the engine's workers run them. Two configurations in one run, alternating seed by
seed so machine noise hits both alike:

* ``plain``: every forward pass and every softmax computed afresh (the policy's memo off, no
  shared decoding cache);
* ``shared``: the policy's per-seed memo and one :class:`~uanb.evaluate.decoding.DecodeCache`
  per seed, so the methods of a seed share what they saw.

Per phase (physics and rendering inside ``env.step``/``reset``, pick and place forward,
decoding, diagnostics, the rest: record building and Python), seconds per step; then episodes
per second of each and their ratio, and whether the records are identical but for wall times.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from contextlib import contextmanager


class _Clock:
    """Accumulated seconds per phase; a phase nested in another is charged to it, not to its parent."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._stack: list[str] = []

    @contextmanager
    def phase(self, name: str):
        start = time.perf_counter()
        self._stack.append(name)
        try:
            yield
        finally:
            self._stack.pop()
            dt = time.perf_counter() - start
            self.seconds[name] += dt
            if self._stack:
                self.seconds[self._stack[-1]] -= dt


def _wrap(obj, name: str, clock: _Clock, phase: str) -> None:
    original = getattr(obj, name)

    def timed(*args, **kwargs):
        with clock.phase(phase):
            return original(*args, **kwargs)

    setattr(obj, name, timed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.bench episode", description=__doc__)
    parser.add_argument("--task", default="stack-block-pyramid-seq-seen-colors")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--tau-px", type=float, default=5.0)
    args = parser.parse_args(argv)

    import torch

    from .. import sim
    from ..evaluate.decoding import DecodeCache, Decoder
    from ..evaluate.policy import run_episode
    from ..heads.pretrained import cliport_policy
    from ..sim import splits
    from ..studies.cliport import SWEPT_VARIANTS, final_methods

    torch.set_num_threads(1)
    methods = final_methods({v.name: args.tau_px for v in SWEPT_VARIANTS})
    temps = {"pick": 1.3, "place": 1.1}
    seeds = splits.validation_seeds("sweep", args.seeds)
    policies = {"plain": cliport_policy(), "shared": cliport_policy()}
    policies["plain"].memo = False
    clocks = {name: _Clock() for name in policies}
    records: dict[str, list[dict]] = {name: [] for name in policies}
    wall = dict.fromkeys(policies, 0.0)
    steps = dict.fromkeys(policies, 0)
    with sim.make(args.task) as env:
        for name, policy in policies.items():  # the phases: wrap each policy's and a shared env's calls
            clock = clocks[name]
            _wrap(policy, "pick_logits", clock, "pick forward")
            _wrap(policy, "place_logits", clock, "place forward")
            _wrap(policy, "diagnose", clock, "diagnostics")
        real_choose, real_step, real_reset = Decoder.choose, env.step, env.reset
        for seed in seeds:
            for name, policy in policies.items():
                clock = clocks[name]
                Decoder.choose = lambda self, *a, _c=clock: _timed(_c, "decoding", real_choose, self, *a)
                env.step = lambda *a, _c=clock: _timed(_c, "physics and rendering", real_step, *a)
                env.reset = lambda *a, _c=clock, **k: _timed(_c, "physics and rendering", real_reset, *a, **k)
                cache = DecodeCache() if name == "shared" else None
                start = time.perf_counter()
                for method in methods:
                    rec = run_episode(env, policy, method, {**temps}, args.task, seed, cache)
                    records[name].append(rec)
                    steps[name] += rec["steps"]
                wall[name] += time.perf_counter() - start
        Decoder.choose, env.step, env.reset = real_choose, real_step, real_reset

    def untimed(rec: dict) -> str:
        return json.dumps({k: v for k, v in rec.items() if k != "wall_seconds"}, sort_keys=True)

    identical = [untimed(a) for a in records["plain"]] == [untimed(b) for b in records["shared"]]
    n_episodes = len(records["plain"])
    print(f"{args.task}: {args.seeds} seeds × {len(methods)} methods = {n_episodes} episodes per configuration, "
          f"{steps['plain']} steps; inline, one torch thread")
    phases = ["physics and rendering", "pick forward", "place forward", "decoding", "diagnostics"]
    print(f"\n{'ms per step':<24}" + "".join(f"{n:>10}" for n in policies))
    for phase in phases + ["rest (records, Python)"]:
        cells = []
        for name in policies:
            s = clocks[name].seconds
            value = wall[name] - sum(s[p] for p in phases) if phase.startswith("rest") else s[phase]
            cells.append(f"{1000 * value / steps[name]:10.1f}")
        print(f"{phase:<24}" + "".join(cells))
    print(f"{'total':<24}" + "".join(f"{1000 * wall[n] / steps[n]:10.1f}" for n in policies))
    rates = {n: n_episodes / wall[n] for n in policies}
    print(f"\nepisodes/s: plain {rates['plain']:.2f}, shared {rates['shared']:.2f}  "
          f"(shared / plain = ×{rates['shared'] / rates['plain']:.2f})")
    print(f"records identical but for wall times: {identical}")
    return 0 if identical else 1


def _timed(clock: _Clock, phase: str, fn, *args, **kwargs):
    with clock.phase(phase):
        return fn(*args, **kwargs)


if __name__ == "__main__":
    raise SystemExit(main())
