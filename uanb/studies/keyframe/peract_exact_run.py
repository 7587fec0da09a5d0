"""Run PerAct's exact arm in the background, resumably: ``python -m uanb.studies.keyframe.peract_exact_run``.

Stages (:mod:`uanb.studies.runner`), each cached or resumable in the run directory:

``validate``
    the shared temperature per task on the first 25 calibration demonstrations (the head in this
    run's precision); exact Algorithm 1's τ sweep over 3-6 cm with greedy on the sweep seeds;
    then the committed files ``figures/paper/05b_*`` (in paper mode).
``export``
    writes the validation stage's committed files again.
``preregister``
    writes ``figures/paper/05b_preregistration.json``: greedy, ``exact_cal`` at the chosen τ and
    ``sparse_cal`` at 5 cm on the eleven tasks, test seeds 13100-13199 (commit it first).
``test``
    the test seeds in seed-major chunks; ``05b_peract-exact_test.jsonl.gz`` after each chunk.

The head runs in the precision ``--precision`` names (fp32 on a CPU without native bf16).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ...artifacts import to_jsonable, write_atomic
from ..runner import main_of, parser, run_stages
from .run import EXPORTED_SETTINGS, KeyframeRun, spec

NAME = "peract-exact"


class ExactArmRun(KeyframeRun):
    """The exact arm's run: :class:`~uanb.studies.keyframe.run.KeyframeRun` with its own
    validation stage (temperatures and the sweep only), files and test seeds."""

    def __init__(self, mode: str, run_dir: str | os.PathLike[str] | None, workers: int, weights: str | None,
                 records_dir: str | os.PathLike[str] | None, precision: str = "trained") -> None:
        from ...sim import splits

        super().__init__(spec(NAME), mode, run_dir, workers, weights, records_dir, precision)
        if self.split == "test":
            self.first_seed = splits.TEST_RANGES[NAME][0]

    def validate(self) -> None:
        s = self.s
        temps = self.staged_temperatures()
        self.stage(f"exact Algorithm 1's τ sweep and greedy on {s['n_validation']} sweep seeds per task, "
                   f"τ ∈ {s['taus_cm']} cm")
        taus, _ = self.study.sweep(self.tasks, s["n_validation"], temps, s["taus_cm"])
        print(f"  τ (cm): {taus}", flush=True)
        self.export()

    def export(self) -> None:
        from ...evaluate.records import write_compact
        from ..committed import paths, record_in_manifest, unique_configurations

        taus, temps = self.frozen()
        self.stage("committed files")
        p = paths(self.records_dir, self.records_prefix, NAME)
        self.records_dir.mkdir(parents=True, exist_ok=True)
        checkpoint = self.study.policy.checkpoint_hash
        fits = {k: v for k, v in json.loads(self.study.calibration_store.path.read_text()).items()
                if v["checkpoint_hash"] == checkpoint}
        write_atomic(p["calibration"], json.dumps(fits, indent=1, sort_keys=True) + "\n")
        stored = json.loads((self.run_dir / "taus.json").read_text())
        body = {"weights": self.study.weights, "checkpoint_hash": checkpoint, "tasks": list(self.tasks),
                "main_tasks": list(self.paper_tasks), "settings": {k: self.s[k] for k in EXPORTED_SETTINGS},
                "inference": str(self.study.policy.inference), "temperatures": temps,
                "taus": {k: stored[k] for k in ("chosen", "tasks", "validation_seeds")},
                "sweep_rows": stored["rows"]}
        write_atomic(p["study"], json.dumps(to_jsonable(body), indent=1, sort_keys=True) + "\n")
        write_compact(p["validation"], unique_configurations(
            [r for r in self.study.validation_store().records() if r.get("checkpoint_hash") == checkpoint],
            "validation"))
        record_in_manifest(p["validation"])
        self.stage(f"committed files written: {p['calibration']}, {p['study']}, {p['validation']} (τ {taus})")

    def preregister(self, path: str | os.PathLike[str] | None = None) -> Path:
        from ...sim import splits
        from ..preregistration import write_preregistration

        taus, temps = self.frozen()
        n_test = self.spec.n_test if self.mode == "paper" else int(self.s["n_test"])
        test_tasks = list(self.tasks)
        plan = self.study.test_plan(test_tasks, n_test, taus, temps, split="test", first_seed=self.first_seed)
        checkpoint = self.study.policy.checkpoint_hash
        records = [r for r in self.study.validation_store().records() if r.get("checkpoint_hash") == checkpoint]
        seeds = splits.validation_seeds("sweep", self.s["n_validation"])
        choices = {"temperatures": f"one per task shared by the six heads, fitted on the first "
                                   f"{self.s['n_calibration']} calibration demonstrations (the 05 study's), the "
                                   f"head in {self.study.policy.inference}",
                   "tau_sweep": {"tasks": self.tasks, "seeds": self.s["n_validation"], "variant": "exact_cal",
                                 "seed_range": "validation, reserved for sweeps", "grid_cm": list(self.s["taus_cm"]),
                                 "rule": "best mean success over the tasks, ties to the smaller τ"},
                   "weights": self.study.weights,
                   "test_tasks": "every task, as the 05 study tested every task (its real-policy check passed)",
                   "test_seeds": {"first": self.first_seed, "count": n_test, "range": "peract-exact"}}
        main_tasks = [t for t in test_tasks if t in self.st.PAPER_TASKS]
        out = write_preregistration(path or self.st.PREREGISTRATION, plan,
                                    self.spec.analysis(records, taus, choices, seeds, main_tasks))
        self.stage(f"pre-registration written: {out} (commit it before the test stage)")
        return out


def run(mode: str = "paper", run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
        weights: str | None = None, stage: str = "all", max_hours: float | None = None,
        records_dir: str | os.PathLike[str] | None = None,
        preregistration: str | os.PathLike[str] | None = None, precision: str = "trained") -> None:
    """Run ``stage`` of the exact arm in ``mode`` with the head in ``precision``."""
    s = spec(NAME)
    run_stages(ExactArmRun(mode, run_dir, workers, weights, records_dir, precision), stage, max_hours,
               s.caps_hours["chunk"], preregistration)


def main(argv: list[str] | None = None) -> int:
    s = spec(NAME)
    args = parser(__doc__.splitlines()[0], s.settings, s.run_dirs).parse_args(argv)
    return main_of(lambda a: run(a.mode, a.run_dir, a.workers, a.weights, a.stage, a.max_hours, a.records_dir,
                                 a.preregistration, a.precision), args)


if __name__ == "__main__":
    raise SystemExit(main())
