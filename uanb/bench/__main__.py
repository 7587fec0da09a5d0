"""``python -m uanb.bench NAME [options]``: run one of the kit's benchmarks."""

from __future__ import annotations

import importlib
import sys

BENCHMARKS = {"calibration": "uanb.bench.calibration", "selection": "uanb.bench.selection",
              "sim": "uanb.bench.sim", "sim-rlbench": "uanb.bench.sim_rlbench",
              "evaluate": "uanb.bench.evaluate", "cliport": "uanb.bench.cliport",
              "store": "uanb.bench.store", "adapters": "uanb.bench.adapters",
              "conformal": "uanb.bench.conformal", "episode": "uanb.bench.episode", "keyframe": "uanb.bench.keyframe"}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in BENCHMARKS:
        known = ", ".join(sorted(BENCHMARKS))
        if argv and argv[0] not in ("-h", "--help"):
            print(f"unknown benchmark {argv[0]!r}; known: {known}", file=sys.stderr)
            return 2
        print(f"usage: python -m uanb.bench NAME [options]   (NAME: {known})")
        return 0
    module = importlib.import_module(BENCHMARKS[argv[0]])
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
