"""The keyframe heads' background study runner (PerAct- and RVT-style), resumable.

Stages, in order (each cached or resumable in the run directory):

``validate``
    per task one shared temperature (collect + fit on ``n_calibration`` calibration
    demonstrations); greedy's success on ``n_greedy`` sweep seeds per task (is the head a real
    policy?); the τ sweep of every UA variant on ``n_validation`` sweep seeds per task; the
    held-out demonstrations and the calibration-set-size study; then the committed files
    (``figures/paper/<prefix>_*`` in paper mode).
``export``
    writes the validation stage's committed files again.
``preregister``
    writes the family's pre-registration file (commit it before the test stage).
``test``
    the test seeds in seed-major chunks, the compact records (``<prefix>_<family>_test.jsonl.gz``) after
    each chunk; ``--max-hours`` stops after the chunk that crosses it.

A family is a :class:`KeyframeStudySpec` (:func:`spec`): its study class and module constants,
its settings per mode (:data:`uanb.modes.PERACT_STUDY`, :data:`uanb.modes.RVT_STUDY`) and its
pre-registered analysis.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...artifacts import repo_root
from ..pipeline import save_json
from ..runner import StudyRun, main_of, parser, run_stages

EXPORTED_SETTINGS = ("n_calibration", "calibration_sizes", "n_holdout", "n_validation", "n_greedy", "taus_cm")


@dataclass(frozen=True)
class KeyframeStudySpec:
    """One keyframe head family's study: ``module`` (``uanb.studies.keyframe.peract`` or ``.rvt``: its
    family, tasks, primary variant, records prefix and pre-registration path), its ``study_class``,
    ``settings`` per mode, the pre-registered ``analysis`` function and its test size and caps."""

    name: str
    module: Any
    study_class: type
    settings: Mapping[str, Mapping[str, Any]]
    analysis: Callable[..., dict[str, Any]]
    n_test: int
    caps_hours: Mapping[str, float]
    run_dirs: str


def spec(name: str) -> KeyframeStudySpec:
    """The study of the keyframe head family ``name`` ("peract", "rvt", or "peract-exact": PerAct's
    exact arm, :mod:`uanb.studies.keyframe.peract_exact`)."""
    from ...modes import PERACT_EXACT_STUDY, PERACT_STUDY, RVT_STUDY

    if name == "peract":
        from . import peract
        from . import peract_preregistration as pre

        return KeyframeStudySpec("peract", peract, peract.PerActStudy, PERACT_STUDY, pre.analysis, pre.N_TEST,
                                 pre.CAPS_HOURS, "runs/peract, runs/peract-quick")
    if name == "rvt":
        from . import rvt
        from . import rvt_preregistration as pre

        return KeyframeStudySpec("rvt", rvt, rvt.RVTStudy, RVT_STUDY, pre.analysis, pre.N_TEST, pre.CAPS_HOURS,
                                 "runs/rvt, runs/rvt-quick")
    if name == "peract-exact":
        from . import peract_exact
        from . import peract_exact_preregistration as pre

        return KeyframeStudySpec("peract-exact", peract_exact, peract_exact.ExactArmStudy, PERACT_EXACT_STUDY,
                                 pre.analysis, pre.N_TEST, pre.CAPS_HOURS,
                                 "runs/peract-exact, runs/peract-exact-quick")
    raise ValueError(f"no keyframe study named {name!r}; known: peract, rvt, peract-exact")


def _collect_task(args: tuple[str, str, str, int, str, str | None, bool | str | None]) -> str:
    import torch

    torch.set_num_threads(1)
    family, run_dir, task, n, split, weights, bf16 = args
    spec(family).study_class(run_dir, weights=weights, progress=False, bf16=bf16).calibration_data(task, n, split)
    return task


class KeyframeRun(StudyRun):
    """One mode's keyframe-head study run: its settings, study object and clock."""

    def __init__(self, spec: KeyframeStudySpec, mode: str, run_dir: str | os.PathLike[str] | None, workers: int,
                 weights: str | None, records_dir: str | os.PathLike[str] | None, precision: str = "trained") -> None:
        from ...heads.pretrained import bf16_for
        from ...sim import splits

        super().__init__()
        if mode not in spec.settings:
            raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(spec.settings)}")
        self.spec, self.st = spec, spec.module
        self.records_prefix = self.st.RECORDS_PREFIX
        self.mode, self.s = mode, dict(spec.settings[mode])
        self.run_dir = Path(run_dir) if run_dir else repo_root() / self.s["run_dir"]
        self.records_dir = Path(records_dir) if records_dir else (
            repo_root() / "figures" / "paper" if mode == "paper" else self.run_dir / "records")
        self.split = splits.reported_split(mode)
        self.weights, self.workers = weights, workers
        self.bf16 = bf16_for(precision)
        self.study = spec.study_class(self.run_dir, weights=weights, workers=workers, bf16=self.bf16)
        self.tasks = list(self.s["tasks"] or self.st.TASKS)
        self.validation_tasks = list(self.tasks)  # the sweep's; the test may run a pre-registered subset
        self.paper_tasks = [t for t in self.tasks if t in self.st.PAPER_TASKS]
        self.n_test, self.test_chunk = int(self.s["n_test"]), int(self.s["test_chunk"])

    def collect_all(self, n: int, split: str) -> None:
        args = [(self.spec.name, str(self.run_dir), t, n, split, self.weights, self.bf16) for t in self.tasks]
        with ProcessPoolExecutor(self.workers) as pool:
            for task in pool.map(_collect_task, args):
                print(f"  spooled {n} {split} demonstrations of {task}", flush=True)

    def temperatures(self) -> dict[str, dict[str, float]]:
        self.collect_all(self.s["n_calibration"], "calibration")
        return self.study.temperatures(self.tasks, self.s["n_calibration"])[0]

    def staged_temperatures(self) -> dict[str, dict[str, float]]:
        """:meth:`temperatures` as a stage of the run, each task's T printed."""
        self.stage(f"shared temperature per task on {self.s['n_calibration']} calibration demonstrations")
        temps = self.temperatures()
        for t in self.tasks:
            print(f"  {t}: T = {temps[t]['translation']:.3f}", flush=True)
        return temps

    def validate(self) -> None:
        s = self.s
        temps = self.staged_temperatures()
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
                                       taus[self.st.PRIMARY_VARIANT]))
        self.export()

    def export(self) -> None:
        from ..committed import export

        self.frozen()
        self.stage("committed files")
        extras = {"expert_rows": {"arguments": {"n_seeds": self.s["n_greedy"]},
                                  "rows": self.study.expert_rows(self.tasks, self.s["n_greedy"])}}
        own = getattr(self.study, "export_extras", None)  # a family's own tables (RVT: the target comparison)
        if own is not None:
            extras |= own(self.tasks, {k: self.s[k] for k in EXPORTED_SETTINGS})
        files = export(self.study, self.records_dir, self.records_prefix, self.tasks, self.tasks,
                       {k: self.s[k] for k in EXPORTED_SETTINGS}, extras)
        self.stage(f"committed files written: {', '.join(str(f) for k, f in files.items() if k != 'test')}")

    def frozen(self) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        """τ per variant (``taus.json`` of the validation stage) and the shared temperatures."""
        import json

        taus_file = self.run_dir / "taus.json"
        if not taus_file.is_file():
            raise RuntimeError(f"no {taus_file}: run the validate stage first")
        stored = json.loads(taus_file.read_text())
        if stored["tasks"] != self.validation_tasks or stored["validation_seeds"] != self.s["n_validation"]:
            raise RuntimeError(f"{taus_file} holds a sweep of {stored['tasks']} on {stored['validation_seeds']} "
                               f"seeds, not this mode's; run the validate stage again")
        return (self.study.family.final_taus(stored["chosen"]),
                self.study.temperatures(self.tasks, self.s["n_calibration"])[0])

    def test(self, max_hours: float | None, preregistration: str | os.PathLike[str] | None = None) -> None:
        """The chunked test stage (:meth:`StudyRun.test`) on the tasks the pre-registration names
        (test seeds), first restoring what a run directory on another machine lacks from the
        committed files (:func:`uanb.studies.committed.restore_run_state`)."""
        import json

        from ..committed import restore_run_state

        path = Path(preregistration or self.st.PREREGISTRATION)
        if self.split == "test" and path.is_file():
            registered = json.loads(path.read_text(encoding="utf-8"))["plan"]["seeds"]
            self.tasks = [t for t in self.tasks if t in registered]
        for what in restore_run_state(self.study, self.records_dir, self.records_prefix,
                                      {k: self.s[k] for k in EXPORTED_SETTINGS}, self.validation_tasks):
            self.stage(f"restored from the committed files in {self.records_dir}: {what}")
        super().test(max_hours, preregistration)

    def real_policy(self, temperatures: dict[str, dict[str, float]]) -> dict:
        """Greedy's validation success against the expert's (:func:`uanb.studies.keyframe.analysis.real_policy_check`)
        and the tasks the test runs on: every task for a real policy; for a weak one, the tasks
        where greedy reached the weak bar (decided on validation seeds, before any test episode)."""
        from .analysis import REAL_POLICY, real_policy_check, study_tasks

        checkpoint = self.study.policy.checkpoint_hash
        greedy = [r for r in self.study.greedy_episodes(self.validation_tasks, self.s["n_greedy"], temperatures)
                  if r.get("checkpoint_hash") == checkpoint]
        check = real_policy_check(greedy, self.study.expert_rows(self.validation_tasks, self.s["n_greedy"]),
                                  self.st.PAPER_TASKS)
        return {**check, "bar": dict(REAL_POLICY), "test_tasks": study_tasks(check, self.validation_tasks)}

    def preregister(self, path: str | os.PathLike[str] | None = None) -> Path:
        from ...sim import splits
        from ..preregistration import write_preregistration

        taus, temps = self.frozen()
        n_test = self.spec.n_test if self.mode == "paper" else int(self.s["n_test"])
        policy_check = self.real_policy(temps)
        test_tasks = policy_check["test_tasks"]
        plan = self.study.test_plan(test_tasks, n_test, taus, temps, split="test", first_seed=self.first_seed)
        checkpoint = self.study.policy.checkpoint_hash
        records = [r for r in self.study.validation_store().records() if r.get("checkpoint_hash") == checkpoint]
        seeds = splits.validation_seeds("sweep", self.s["n_validation"])
        choices = {"temperatures": f"one per task shared by the six heads, fitted on the first "
                                   f"{self.s['n_calibration']} calibration demonstrations",
                   "tau_sweep": {"tasks": self.tasks, "seeds": self.s["n_validation"],
                                 "seed_range": "validation, reserved for sweeps", "grid_cm": list(self.s["taus_cm"]),
                                 "rule": "best mean success over the tasks, ties to the smaller τ"},
                   "weights": self.study.weights,
                   "real_policy": {k: policy_check[k] for k in ("bar", "verdict", "passing", "rows", "test_tasks")}}
        main_tasks = [t for t in test_tasks if t in self.st.PAPER_TASKS] or test_tasks
        out = write_preregistration(path or self.st.PREREGISTRATION, plan,
                                    self.spec.analysis(records, taus, choices, seeds, main_tasks))
        self.stage(f"pre-registration written: {out} (commit it before the test stage)")
        return out


def run(family: str, mode: str = "paper", run_dir: str | os.PathLike[str] | None = None, workers: int = 2,
        weights: str | None = None, stage: str = "all", max_hours: float | None = None,
        records_dir: str | os.PathLike[str] | None = None,
        preregistration: str | os.PathLike[str] | None = None, precision: str = "trained") -> None:
    """Run ``stage`` of the keyframe study ``family`` in ``mode`` with the head in ``precision``."""
    s = spec(family)
    run_stages(KeyframeRun(s, mode, run_dir, workers, weights, records_dir, precision), stage, max_hours,
               s.caps_hours["chunk"], preregistration)


def main(family: str, description: str, argv: list[str] | None = None) -> int:
    s = spec(family)
    args = parser(description, s.settings, s.run_dirs).parse_args(argv)
    return main_of(lambda a: run(family, a.mode, a.run_dir, a.workers, a.weights, a.stage, a.max_hours,
                                 a.records_dir, a.preregistration, a.precision), args)


def replay_bf16(path: str | os.PathLike[str], plan: dict[str, Any]) -> bool:
    """Whether a committed study's replays run in bf16: as its pre-registration ``plan`` (of the
    file ``path``) pins (:func:`uanb.studies.preregistration.plan_inference`); on a CPU without
    native bf16 a warning says the replays will be slow and how to run them in fp32."""
    import warnings

    from ...heads.frozen import native_bf16
    from ..preregistration import plan_inference

    bf16 = plan_inference(path, plan) == "bf16"
    if bf16 and not native_bf16():
        warnings.warn(f"{Path(path).name} registers bf16 inference and this CPU has no native bf16: the "
                      "replayed pictures and cases will run 10-30 times slower than in fp32; pass "
                      "precision=\"fp32\" (reproduce --set precision=fp32) to replay them in fp32 (the "
                      "committed numbers are unchanged either way)", stacklevel=3)
    return bf16


def study_for(family: str, source: str, run_dir: str | os.PathLike[str] | None, records_dir: str | os.PathLike[str],
              weights: str | None = None, workers: int | None = None, precision: str = "trained"):
    """The study a keyframe notebook reads: ``live`` runs it in ``run_dir`` with the head in
    ``precision`` (:data:`uanb.heads.pretrained.PRECISIONS`); ``committed`` reads the committed files
    in ``records_dir`` (:class:`uanb.studies.committed.CommittedStudy`; what it computes live, the
    pictures and step-by-step cases, runs the head in ``precision`` too, and ``"trained"`` there means
    the precision the committed pre-registration pins, the one the records were made in: fp32 for
    the RVT-style study although its weights were trained in bf16), reporting only at the prefixes
    the family's committed pre-registration names."""
    from ...heads.pretrained import bf16_for
    from ...modes import SOURCES
    from ..committed import CommittedStudy

    s, bf16 = spec(family), bf16_for(precision)
    if source == "live":
        return s.study_class(run_dir, weights=weights, workers=workers, bf16=bf16)
    if source == "committed":
        from ..preregistration import read_registered

        path = Path(s.module.PREREGISTRATION)
        registered = read_registered(path) if path.is_file() else None
        prefixes = registered["analysis"]["reporting_prefixes"] if registered else ()
        if registered and precision == "trained":
            bf16 = replay_bf16(path, registered["plan"])
        return CommittedStudy(s.module.__dict__[family.upper()], records_dir, s.module.RECORDS_PREFIX,
                              prefixes=prefixes, weights=weights, bf16=bf16)
    raise ValueError(f"unknown study source {source!r}; sources: {', '.join(SOURCES)}")
