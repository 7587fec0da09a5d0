"""Run the CLIPort-style study in the background, resumably: ``python -m uanb.studies.cliport.run``.

Three stages, run in order (each cached or resumable in the run directory, so an interrupted
run goes on where it stopped; ``--stage all`` runs them one after another, which a quick run
does):

``validate``
    per-task calibration (collect + fit) on every task; the τ sweep on the validation seeds
    reserved for sweeps, scored on the four main tasks only; the held-out demonstrations and
    the calibration-set-size study (held-out ECE, validation reward per size). Writes the
    committed files (:mod:`uanb.studies.committed`; ``--records-dir``, paper mode:
    ``figures/paper/04_*``): validation records, temperature fits, reliability pairs, tables.
``export``
    writes the validation stage's committed files again (all its stages are cached).
``preregister``
    writes the pre-registration (plan and analysis, :mod:`uanb.studies.cliport.preregistration`)
    to the family's file; commit it before the test stage.
``test``
    the test seeds in seed-major chunks of ``test_chunk`` seeds, after each chunk the compact
    test records (``04_cliport_test.jsonl.gz``); ``--max-hours`` stops after the chunk that crosses it
    (a run is resumed by starting it again).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ...artifacts import repo_root
from ...modes import CLIPORT_STUDY
from ...sim.registry import PAPER_TASKS
from ..runner import StudyRun, main_of, parser, run_stages
from . import study as st

RECORDS_PREFIX = st.RECORDS_PREFIX
#: the task whose picks :func:`uanb.studies.cliport.analysis.pick_landings` follows (the τ = 5 px collapse)
LANDING_TASK = "assembling-kits-seq-seen-colors"
#: the settings the committed study records (and checks when read back)
EXPORTED_SETTINGS = ("n_calibration", "calibration_sizes", "n_holdout", "n_validation", "taus_px")


@dataclass(frozen=True)
class Settings:
    """A mode's sizes (demonstrations and episodes per task), from :data:`uanb.modes.CLIPORT_STUDY`."""

    run_dir: str  # relative to the repository root
    n_cal: int
    n_holdout: int
    sizes: tuple[int, ...]
    n_val: int
    taus_px: tuple[float, ...]
    n_test: int
    test_chunk: int


#: Settings field → its name in :data:`uanb.modes.CLIPORT_STUDY` (shared with notebooks 04 and 07).
STUDY_NAMES = {"run_dir": "run_dir", "n_cal": "n_calibration", "n_holdout": "n_holdout",
               "sizes": "calibration_sizes", "n_val": "n_validation", "taus_px": "taus_px", "n_test": "n_test",
               "test_chunk": "test_chunk"}


def settings(mode: str) -> Settings:
    """The run's sizes for ``mode`` (quick or paper)."""
    if mode not in CLIPORT_STUDY:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(CLIPORT_STUDY)}")
    p = CLIPORT_STUDY[mode]
    return Settings(**{f: tuple(p[n]) if isinstance(p[n], list) else p[n] for f, n in STUDY_NAMES.items()})


MODES = {mode: settings(mode) for mode in CLIPORT_STUDY}


def _collect_task(args: tuple[str, str, int, str, str, bool | str | None]) -> str:
    import torch

    torch.set_num_threads(1)
    run_dir, task, n, split, weights, bf16 = args
    study = st.CLIPortStudy(run_dir, weights=weights, progress=False, bf16=bf16)
    study.calibration_data(task, n, split)
    return task


def collect_all(run_dir: Path, tasks, n: int, split: str, weights: str | None, workers: int,
                bf16: bool | str | None = None) -> None:
    """Spool calibration logits for every task, ``workers`` tasks at a time, the head in ``bf16``
    (the run's precision: :func:`uanb.heads.pretrained.inference_bf16`)."""
    args = [(str(run_dir), t, n, split, weights, bf16) for t in tasks]
    with ProcessPoolExecutor(workers) as pool:
        for task in pool.map(_collect_task, args):
            print(f"  spooled {n} {split} demonstrations of {task}", flush=True)


class Run(StudyRun):
    """One mode's study run: its settings, study object and clock."""

    records_prefix = RECORDS_PREFIX

    def __init__(self, mode: str, run_dir: str | os.PathLike[str] | None, workers: int, weights: str | None,
                 records_dir: str | os.PathLike[str] | None, precision: str = "trained") -> None:
        from ...heads.pretrained import bf16_for
        from ...sim import splits

        super().__init__()
        self.mode, self.s = mode, MODES[mode]
        self.n_test, self.test_chunk = self.s.n_test, self.s.test_chunk
        self.run_dir = Path(run_dir) if run_dir else repo_root() / self.s.run_dir
        self.records_dir = Path(records_dir) if records_dir else (
            repo_root() / "figures" / "paper" if mode == "paper" else self.run_dir / "records")
        self.split = splits.reported_split(mode)
        self.weights, self.workers = weights, workers
        self.bf16 = bf16_for(precision)
        self.study = st.CLIPortStudy(self.run_dir, weights=weights, workers=workers, bf16=self.bf16)
        self.tasks = list(PAPER_TASKS)

    def temperatures(self) -> dict[str, dict[str, float]]:
        collect_all(self.run_dir, self.tasks, self.s.n_cal, "calibration", self.weights, self.workers, self.bf16)
        return self.study.temperatures(self.tasks, self.s.n_cal)[0]

    def validate(self) -> None:
        s = self.s
        self.stage(f"calibration: {s.n_cal} demonstrations per task")
        temps = self.temperatures()
        self.stage(f"τ sweep on {s.n_val} validation seeds per main task, τ ∈ {list(s.taus_px)} px")
        taus, _ = self.study.sweep(st.MAIN_TASKS, s.n_val, temps, s.taus_px)
        print(f"  τ (px): {taus}", flush=True)
        self.stage(f"calibration-set size: {s.n_holdout} held-out demonstrations per task")
        collect_all(self.run_dir, self.tasks, s.n_holdout, "holdout", self.weights, self.workers, self.bf16)
        self.study.size_study(st.MAIN_TASKS, s.sizes, s.n_holdout)
        self.stage(f"greedy on the distractor tasks' {s.n_val} sweep seeds (cases for notebook 07, no choice)")
        self.study.greedy_episodes(st.DISTRACTOR_TASKS, s.n_val, temps)
        self.stage("calibration-set size: validation rewards")
        st.save_json(self.run_dir / "size_study_gain.json",
                     self.study.size_gain(st.MAIN_TASKS, s.sizes, s.n_val, taus["ua_pick_cal"]))
        landing_taus = sorted({taus["ua_pick_cal"], float(st.AUTHORS_TAU_PX)})
        self.stage(f"the expert on the sweep seeds; where picks land on the kits at τ ∈ {landing_taus} px")
        extras = st.committed_extras(self.study, self.tasks, s.n_val, temps, LANDING_TASK, landing_taus)
        self.export(extras)

    def export(self, extras: dict | None = None) -> None:
        """Write the committed files of the validation stage (its stages are all cached)."""
        from ..committed import export

        s = self.s
        taus, temps = self.frozen()
        if extras is None:
            landing_taus = sorted({taus["ua_pick_cal"], float(st.AUTHORS_TAU_PX)})
            extras = st.committed_extras(self.study, self.tasks, s.n_val, temps, LANDING_TASK, landing_taus)
        self.stage("committed files")
        files = export(self.study, self.records_dir, RECORDS_PREFIX, self.tasks, st.MAIN_TASKS,
                       {k: CLIPORT_STUDY[self.mode][k] for k in EXPORTED_SETTINGS}, extras)
        self.stage(f"committed files written: {', '.join(str(f) for k, f in files.items() if k != 'test')}")

    def _own(self, store) -> list[dict]:
        """The store's records of this head (a run directory may hold older heads' episodes)."""
        return [r for r in store.records() if r.get("checkpoint_hash") == self.study.policy.checkpoint_hash]

    def frozen(self) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        """τ per variant (``taus.json`` of the validation stage) and the temperatures."""
        import json

        taus_file = self.run_dir / "taus.json"
        if not taus_file.is_file():
            raise RuntimeError(f"no {taus_file}: run the validate stage first")
        stored = json.loads(taus_file.read_text())
        if stored["tasks"] != list(st.MAIN_TASKS) or stored["validation_seeds"] != self.s.n_val:
            raise RuntimeError(f"{taus_file} holds a sweep of {stored['tasks']} on {stored['validation_seeds']} seeds, "
                               f"not this mode's ({list(st.MAIN_TASKS)}, {self.s.n_val}); run the validate stage again")
        return st.CLIPORT.final_taus(stored["chosen"]), self.study.temperatures(self.tasks, self.s.n_cal)[0]

    def preregister(self, path: str | os.PathLike[str] | None = None) -> Path:
        from ...sim import splits
        from ..preregistration import write_preregistration
        from .preregistration import N_TEST, analysis

        taus, temps = self.frozen()
        plan = self.study.test_plan(self.tasks, N_TEST, taus, temps, split="test", first_seed=self.first_seed)
        records = self._own(self.study.validation_store())
        seeds = splits.validation_seeds("sweep", self.s.n_val)
        choices = {"temperatures": f"one per head and task, fitted on the first {self.s.n_cal} calibration "
                                   f"demonstrations (seeds {splits.SPLITS['calibration'].start}+)",
                   "tau_sweep": {"tasks": list(st.MAIN_TASKS), "seeds": self.s.n_val,
                                 "seed_range": "validation, reserved for sweeps",
                                 "grid_px": list(self.s.taus_px), "rule": "best mean reward over the four "
                                 "main tasks, ties to the smaller τ"},
                   "taus_px": taus, "weights": self.study.weights}
        out = write_preregistration(path or st.PREREGISTRATION, plan, analysis(records, taus, choices, seeds))
        self.stage(f"pre-registration written: {out} (commit it before the test stage)")
        return out


def run(mode: str = "paper", run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
        weights: str | None = None, stage: str = "all", max_hours: float | None = None,
        records_dir: str | os.PathLike[str] | None = None,
        preregistration: str | os.PathLike[str] | None = None, precision: str = "trained") -> None:
    from .preregistration import CAPS_HOURS

    run_stages(Run(mode, run_dir, workers, weights, records_dir, precision), stage, max_hours, CAPS_HOURS["chunk"],
               preregistration)


def main(argv: list[str] | None = None) -> int:
    args = parser(__doc__.splitlines()[0], MODES, "runs/cliport, runs/cliport-quick").parse_args(argv)
    return main_of(lambda a: run(a.mode, a.run_dir, a.workers, a.weights, a.stage, a.max_hours, a.records_dir,
                                 a.preregistration, a.precision), args)


if __name__ == "__main__":
    raise SystemExit(main())
