"""What every study's background runner shares: the clock, the chunked test stage, the stage order
and the command line (``uanb.studies.cliport.run``, ``uanb.studies.keyframe.peract_run``).

A runner subclass sets ``study`` (a :class:`~uanb.studies.pipeline.Study`), ``tasks``, ``split``,
``records_dir``, ``records_prefix``, ``n_test`` and ``test_chunk``, and writes ``frozen()`` (τ per
variant and the temperatures, from its validation stage), ``validate``, ``export`` and
``preregister``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

STAGES = ("validate", "export", "preregister", "test", "all")


class StudyRun:
    """A mode's study run: its stages, resumable; see the module docstring."""

    study: object
    tasks: list[str]
    split: str
    records_dir: Path
    records_prefix: str
    n_test: int
    test_chunk: int
    #: the first seed of the study's test range (:data:`uanb.sim.splits.TEST_RANGES`); None: the split's first
    first_seed: int | None = None

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def stage(self, name: str) -> None:
        print(f"[{(time.perf_counter() - self.t0) / 60:6.1f} min] {name}", flush=True)

    def frozen(self) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        raise NotImplementedError

    def validate(self) -> None:
        raise NotImplementedError

    def export(self) -> None:
        raise NotImplementedError

    def preregister(self, path: str | os.PathLike[str] | None = None) -> Path:
        raise NotImplementedError

    def test(self, max_hours: float | None, preregistration: str | os.PathLike[str] | None = None) -> None:
        """The test seeds in seed-major chunks of ``test_chunk``, resumed at the first chunk not
        complete; the compact records rewritten after each chunk; stop after the chunk that
        crosses ``max_hours``."""
        from ..evaluate.engine import config_ids
        from ..evaluate.records import write_compact
        from ..sim import splits
        from .committed import paths, record_in_manifest
        from .pipeline import completed_seeds

        taus, temps = self.frozen()
        n_total, chunk = int(self.n_test), int(self.test_chunk)
        start = time.perf_counter()
        methods = self.study.family.final_methods(taus)
        names = [m.name for m in methods]
        store = self.study.test_store()
        ids = config_ids(self.study.policy, self.tasks, methods, temps)
        seeds = (splits.seeds(self.split, n_total) if self.first_seed is None
                 else splits.seed_range(self.split, self.first_seed, n_total))
        done = len(completed_seeds(store, self.tasks, names, seeds,
                                   self.study.policy.checkpoint_hash, ids)) if store.path.exists() else 0
        n = done // chunk * chunk  # resume at the first chunk not complete
        if n:
            self.stage(f"test: {done} seeds per task already complete, resuming at seed {n}")
        while n < n_total:
            n = min(n_total, n + chunk)
            records = self.study.test(self.tasks, n, taus, temps, split=self.split, preregistration=preregistration,
                                      first_seed=self.first_seed)
            path = write_compact(paths(self.records_dir, self.records_prefix, self.study.family.name)["test"],
                                 records)
            record_in_manifest(path)  # the chunk's records, as this step wrote them, for every reader to check
            self.stage(f"test: {n} seeds per task stored, {len(records)} records in {path}")
            hours = (time.perf_counter() - start) / 3600
            if max_hours is not None and hours >= max_hours and n < n_total:
                self.stage(f"stopping after {hours:.2f} h (cap {max_hours:g} h); start again to resume")
                return
        self.stage("test: done")


def run_stages(r: StudyRun, stage: str, max_hours: float | None, chunk_hours: float,
               preregistration: str | os.PathLike[str] | None = None) -> None:
    """Run ``stage`` of ``r`` (``all``: validate, then preregister and stop on test seeds, else
    test); a test-split run stops after ``chunk_hours`` unless ``max_hours`` says otherwise."""
    from ..heads.frozen import require_native_bf16

    if stage not in STAGES:
        raise ValueError(f"unknown stage {stage!r}; stages: {', '.join(STAGES)}")
    require_native_bf16(bool(getattr(r.study.policy, "bf16", False)),
                        f"the {r.study.family.name}-style study's {stage} stage")
    if max_hours is None and r.split == "test":
        max_hours = chunk_hours  # a chunk of at most the pre-registered hours, then commit and start again
    if stage == "export":
        r.export()
        return
    if stage in ("validate", "all"):
        r.validate()
    if stage == "preregister" or (stage == "all" and r.split == "test"):
        r.preregister(preregistration)
        if stage == "all":
            r.stage("stopping: commit the pre-registration, then run --stage test")
            return
    if stage in ("test", "all"):
        r.test(max_hours, preregistration)


def parser(description: str, modes: Sequence[str], run_dirs: str) -> argparse.ArgumentParser:
    """The runners' command line (``run_dirs``: the modes' default run directories, for the help)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--mode", choices=sorted(modes), default="paper")
    p.add_argument("--stage", choices=STAGES, default="all")
    p.add_argument("--run-dir", default=None, help=f"default: the mode's directory ({run_dirs})")
    p.add_argument("--records-dir", default=None,
                   help="where the compact records go (default: figures/paper in paper mode, "
                        "<run-dir>/records otherwise)")
    p.add_argument("--preregistration", default=None, help="default: the family's committed file")
    p.add_argument("--workers", type=_at_least_one, default=2, help="worker processes (>= 1)")
    p.add_argument("--weights", default=None)
    p.add_argument("--precision", choices=("trained", "fp32", "bf16"), default="trained",
                   help="the head's inference precision (default: as the weights were trained; bf16 is "
                        "refused on a CPU without native bf16, where it runs 10-30 times slower)")
    p.add_argument("--max-hours", type=_positive_hours, default=None,
                   help="stop the test stage after the chunk that crosses this many hours (> 0; paper mode's "
                        "default: 2, the pre-registered chunk cap)")
    return p


def _number(text: str, cast: Callable[[str], float], ok: Callable[[float], bool], what: str) -> float:
    """``cast(text)`` when ``ok`` accepts it, else an argparse usage error saying ``what`` is expected."""
    try:
        value = cast(text)
    except ValueError:
        value = None
    if value is None or not ok(value):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


def _at_least_one(text: str) -> int:
    return int(_number(text, int, lambda v: v >= 1, "a whole number >= 1"))


def _positive_hours(text: str) -> float:
    import math

    return _number(text, float, lambda v: math.isfinite(v) and v > 0, "a number of hours > 0")


def main_of(run: Callable[[argparse.Namespace], None], args: argparse.Namespace) -> int:
    """Run a runner's ``run(args)``; a user error (bad setting, missing or mismatched file, a
    refused pre-registration or precision) ends in one line on stderr and exit code 2."""
    import sys

    from ..evaluate.registration import UnregisteredTestSeeds
    from .preregistration import PreregistrationError

    try:
        run(args)
    except (ValueError, FileNotFoundError, PreregistrationError, UnregisteredTestSeeds) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
