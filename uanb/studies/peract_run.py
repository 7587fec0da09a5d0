"""Run the PerAct-style study in the background, resumably: ``python -m uanb.studies.peract_run``.

Stages, in order (each cached or resumable in the run directory):

``validate``
    per task one shared temperature (collect + fit on ``n_calibration`` calibration
    demonstrations); greedy's success on ``n_greedy`` sweep seeds per task (is the head a real
    policy?); the τ sweep of every UA variant on ``n_validation`` sweep seeds per task; the
    held-out demonstrations and the calibration-set-size study; then the committed files
    (``figures/paper/05_*`` in paper mode).
``export``
    writes the validation stage's committed files again.
``preregister``
    writes ``figures/paper/05_preregistration.json`` (commit it before the test stage).
``test``
    the test seeds in seed-major chunks, the compact records (``05_test.jsonl.gz``) after each
    chunk; ``--max-hours`` stops after the chunk that crosses it.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..artifacts import repo_root
from ..modes import PERACT_STUDY
from . import peract as st
from .pipeline import save_json
from .runner import StudyRun, parser, run_stages

EXPORTED_SETTINGS = ("n_calibration", "calibration_sizes", "n_holdout", "n_validation", "n_greedy", "taus_cm")


def _collect_task(args: tuple[str, str, int, str, str | None]) -> str:
    import torch

    torch.set_num_threads(1)
    run_dir, task, n, split, weights = args
    st.PerActStudy(run_dir, weights=weights, progress=False).calibration_data(task, n, split)
    return task


class Run(StudyRun):
    """One mode's PerAct-style study run: its settings, study object and clock."""

    records_prefix = st.RECORDS_PREFIX

    def __init__(self, mode: str, run_dir: str | os.PathLike[str] | None, workers: int, weights: str | None,
                 records_dir: str | os.PathLike[str] | None) -> None:
        from ..sim import splits

        super().__init__()
        if mode not in PERACT_STUDY:
            raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(PERACT_STUDY)}")
        self.mode, self.s = mode, dict(PERACT_STUDY[mode])
        self.run_dir = Path(run_dir) if run_dir else repo_root() / self.s["run_dir"]
        self.records_dir = Path(records_dir) if records_dir else (
            repo_root() / "figures" / "paper" if mode == "paper" else self.run_dir / "records")
        self.split = splits.reported_split(mode)
        self.weights, self.workers = weights, workers
        self.study = st.PerActStudy(self.run_dir, weights=weights, workers=workers)
        self.tasks = list(self.s["tasks"] or st.TASKS)
        self.paper_tasks = [t for t in self.tasks if t in st.PAPER_TASKS]
        self.n_test, self.test_chunk = int(self.s["n_test"]), int(self.s["test_chunk"])

    def collect_all(self, n: int, split: str) -> None:
        args = [(str(self.run_dir), t, n, split, self.weights) for t in self.tasks]
        with ProcessPoolExecutor(self.workers) as pool:
            for task in pool.map(_collect_task, args):
                print(f"  spooled {n} {split} demonstrations of {task}", flush=True)

    def temperatures(self) -> dict[str, dict[str, float]]:
        self.collect_all(self.s["n_calibration"], "calibration")
        return self.study.temperatures(self.tasks, self.s["n_calibration"])[0]

    def validate(self) -> None:
        s = self.s
        self.stage(f"shared temperature per task on {s['n_calibration']} calibration demonstrations")
        temps = self.temperatures()
        for t in self.tasks:
            print(f"  {t}: T = {temps[t]['translation']:.3f}", flush=True)
        self.stage(f"greedy and the expert on {s['n_greedy']} sweep seeds per task (is the head a real policy?)")
        self.study.greedy_episodes(self.tasks, s["n_greedy"], temps)
        self.study.expert_rows(self.tasks, s["n_greedy"])
        self.stage(f"τ sweep on {s['n_validation']} sweep seeds per task, τ ∈ {s['taus_cm']} cm")
        taus, _ = self.study.sweep(self.tasks, s["n_validation"], temps, s["taus_cm"])
        print(f"  τ (cm): {taus}", flush=True)
        self.stage(f"calibration-set size: {s['n_holdout']} held-out demonstrations per task")
        self.collect_all(s["n_holdout"], "holdout")
        self.study.size_study(self.tasks, s["calibration_sizes"], s["n_holdout"])
        self.stage("calibration-set size: validation success")
        save_json(self.run_dir / "size_study_gain.json",
                     self.study.size_gain(self.tasks, s["calibration_sizes"], s["n_validation"],
                                          taus[st.PRIMARY_VARIANT]))
        self.export()

    def export(self) -> None:
        from .committed import export

        self.frozen()
        self.stage("committed files")
        extras = {"expert_rows": {"arguments": {"n_seeds": self.s["n_greedy"]},
                                  "rows": self.study.expert_rows(self.tasks, self.s["n_greedy"])}}
        files = export(self.study, self.records_dir, st.RECORDS_PREFIX, self.tasks, self.tasks,
                       {k: self.s[k] for k in EXPORTED_SETTINGS}, extras)
        self.stage(f"committed files written: {', '.join(str(f) for k, f in files.items() if k != 'test')}")

    def frozen(self) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        """τ per variant (``taus.json`` of the validation stage) and the shared temperatures."""
        import json

        taus_file = self.run_dir / "taus.json"
        if not taus_file.is_file():
            raise RuntimeError(f"no {taus_file}: run the validate stage first")
        stored = json.loads(taus_file.read_text())
        if stored["tasks"] != self.tasks or stored["validation_seeds"] != self.s["n_validation"]:
            raise RuntimeError(f"{taus_file} holds a sweep of {stored['tasks']} on {stored['validation_seeds']} "
                               f"seeds, not this mode's; run the validate stage again")
        return st.PERACT.final_taus(stored["chosen"]), self.study.temperatures(self.tasks, self.s["n_calibration"])[0]

    def preregister(self, path: str | os.PathLike[str] | None = None) -> Path:
        from ..sim import splits
        from .peract_preregistration import N_TEST, analysis
        from .preregistration import write_preregistration

        taus, temps = self.frozen()
        n_test = N_TEST if self.mode == "paper" else int(self.s["n_test"])
        plan = self.study.test_plan(self.tasks, n_test, taus, temps, split="test")
        checkpoint = self.study.policy.checkpoint_hash
        records = [r for r in self.study.validation_store().records() if r.get("checkpoint_hash") == checkpoint]
        seeds = splits.validation_seeds("sweep", self.s["n_validation"])
        choices = {"temperatures": f"one per task shared by the six heads, fitted on the first "
                                   f"{self.s['n_calibration']} calibration demonstrations",
                   "tau_sweep": {"tasks": self.tasks, "seeds": self.s["n_validation"],
                                 "seed_range": "validation, reserved for sweeps", "grid_cm": list(self.s["taus_cm"]),
                                 "rule": "best mean success over the tasks, ties to the smaller τ"},
                   "weights": self.study.weights}
        out = write_preregistration(path or st.PREREGISTRATION, plan,
                                    analysis(records, taus, choices, seeds, self.paper_tasks or self.tasks))
        self.stage(f"pre-registration written: {out} (commit it before the test stage)")
        return out


def run(mode: str = "paper", run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
        weights: str | None = None, stage: str = "all", max_hours: float | None = None,
        records_dir: str | os.PathLike[str] | None = None,
        preregistration: str | os.PathLike[str] | None = None) -> None:
    from .peract_preregistration import CAPS_HOURS

    run_stages(Run(mode, run_dir, workers, weights, records_dir), stage, max_hours, CAPS_HOURS["chunk"],
               preregistration)


def main(argv: list[str] | None = None) -> int:
    args = parser(__doc__.splitlines()[0], PERACT_STUDY, "runs/peract, runs/peract-quick").parse_args(argv)
    run(args.mode, args.run_dir, args.workers, args.weights, args.stage, args.max_hours, args.records_dir,
        args.preregistration)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
