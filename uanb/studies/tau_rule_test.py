"""The τ rule's test on fresh seeds, triggered where the rule and the sweep disagree on a
committed study's primary arm: ``python -m uanb.studies.tau_rule_test --stage STAGE``.

The rule (``figures/paper/08_tau_rule_design.json``) chose 7 px for the CLIPort-style study's
primary arm, calibrated pick UA, where the validation sweep of study 04 chose 2 px
(``figures/paper/08_tau_rule_cliport.json``). As the design file registers, three arms run
paired on the fresh test seeds 16000-16099 (:data:`uanb.sim.splits.TEST_RANGES` ``"tau-rule"``)
of the study's four main tasks: greedy, ``ua_pick_cal`` at the swept τ and
``ua_pick_cal_rule`` at the rule's τ, with the committed head (fp32 on this machine) and the
temperatures study 04 registered. Stages:

``preregister``
    writes ``figures/paper/08_tau_rule_preregistration.json`` (commit it before the test);
``test``
    the 1200 episodes, resumable (``runs/tau-rule-test/``), refused unless the committed
    pre-registration matches; then the records ``figures/paper/08_tau_rule_cliport_test.jsonl.gz``;
``report``
    the registered comparisons from the committed records: ``figures/paper/08_tau_rule_test.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .._cli import exit_code
from ..artifacts import code_commit, repo_root, write_atomic
from .pipeline import Study, StudyFamily, Variant

N_SEEDS = 100


@dataclass(frozen=True)
class RuleTest:
    """One triggered test: the committed study (records prefix), its primary arm and τ unit, the
    files it writes, the metric of its comparison and the committed head."""

    name: str
    prefix: str
    swept_arm: str
    unit: str
    preregistration: str
    records: str
    report: str
    weights: str

    @property
    def rule_arm(self) -> str:
        return f"{self.swept_arm}_rule"


TESTS: dict[str, RuleTest] = {
    "cliport": RuleTest("cliport", "04", "ua_pick_cal", "px", "08_tau_rule_preregistration.json",
                        "08_tau_rule_cliport_test.jsonl.gz", "08_tau_rule_test.json", "cliport-ravens6-1000"),
    "peract": RuleTest("peract", "05", "sparse_cal", "cm", "08_tau_rule_peract_preregistration.json",
                       "08_tau_rule_peract_test.jsonl.gz", "08_tau_rule_peract_test.json", "peract-rlbench11"),
}
#: the CLIPort-style test's arm names (its pre-registration was the first)
RULE_ARM, SWEPT_ARM = TESTS["cliport"].rule_arm, TESTS["cliport"].swept_arm


def spec(name: str = "cliport") -> RuleTest:
    if name not in TESTS:
        raise ValueError(f"study must be one of {sorted(TESTS)}, got {name!r}")
    return TESTS[name]


def paper_dir() -> Path:
    return repo_root() / "figures" / "paper"


def preregistration_path(name: str = "cliport") -> Path:
    return paper_dir() / spec(name).preregistration


def records_path(name: str = "cliport") -> Path:
    return paper_dir() / spec(name).records


def taus(name: str = "cliport") -> dict[str, float]:
    """{arm: τ (the study's unit)}: the swept and the rule's τ of the study's primary arm, from
    the committed comparison ``08_tau_rule_<name>.json``."""
    t = spec(name)
    body = json.loads((paper_dir() / f"08_tau_rule_{name}.json").read_text())
    arm = body["arms"][t.swept_arm]
    return {t.swept_arm: float(arm["swept_tau"]), t.rule_arm: float(arm["rule"]["chosen"])}


def _base(name: str) -> tuple[StudyFamily, Any]:
    if name == "cliport":
        from .cliport.family import CLIPORT, ua_method

        return CLIPORT, ua_method
    from .keyframe.peract import PERACT, ua_method

    return PERACT, ua_method


def family(name: str = "cliport") -> StudyFamily:
    """The study's family with the two fixed-τ arms: its primary arm at the swept τ and the same
    arm at the rule's τ (the same method, under its own name)."""
    t, base = spec(name), _base(name)
    arm_taus = taus(name)
    heads = base[0].variant(t.swept_arm).heads

    def ua_method(variant: str, tau: float, label: str | None = None):
        return base[1](t.swept_arm, tau, name=label or variant)

    return replace(base[0], name=f"tau-rule-{name}",
                   variants=(Variant(t.swept_arm, True, heads, fixed_tau=arm_taus[t.swept_arm]),
                             Variant(t.rule_arm, True, heads, fixed_tau=arm_taus[t.rule_arm])),
                   ua_method=ua_method, primary_variant=t.rule_arm, preregistration=preregistration_path(name),
                   sweep_fixed_arms=True)  # no validation stage here: both taus come from the committed comparison


def tasks(name: str = "cliport") -> list[str]:
    """The test's tasks: CLIPort-style, the four main tasks of study 04's primary comparison;
    PerAct-style, every task study 05 tested."""
    if name == "cliport":
        from .cliport.family import MAIN_TASKS

        return list(MAIN_TASKS)
    return list(json.loads((paper_dir() / f"{spec(name).prefix}_study.json").read_text())["taus"]["tasks"])


def primary_tasks(name: str = "cliport") -> list[str]:
    """The tasks of the primary statistic: those of the study's own primary comparison."""
    if name == "cliport":
        return tasks(name)
    registered = json.loads((paper_dir() / f"{spec(name).prefix}_preregistration.json").read_text())
    return list(registered["analysis"]["primary"]["tasks"])


def temperatures(name: str = "cliport") -> dict[str, dict[str, float]]:
    registered = json.loads((paper_dir() / f"{spec(name).prefix}_preregistration.json").read_text())
    return {t: dict(registered["plan"]["temperatures"][t]) for t in tasks(name)}


def study(workers: int = 2, run_dir: Path | None = None, name: str = "cliport") -> Study:
    default = "tau-rule-test" if name == "cliport" else f"tau-rule-test-{name}"
    return Study(family(name), run_dir or repo_root() / "runs" / default, weights=spec(name).weights,
                 workers=workers, bf16=False)


def first_seed() -> int:
    from ..sim import splits

    return splits.TEST_RANGES["tau-rule"][0]


def _analysis(name: str) -> dict[str, Any]:
    t = spec(name)
    arm_taus = taus(name)
    rule, swept, unit = arm_taus[t.rule_arm], arm_taus[t.swept_arm], t.unit
    shared = {  # every triggered test registers these the same way
        "design": "08_tau_rule_design.json", "comparison": f"08_tau_rule_{name}.json",
        "secondary": [{"method": t.rule_arm, "baseline": "greedy"}, {"method": t.swept_arm, "baseline": "greedy"}],
        "reporting_prefixes": [N_SEEDS],
        "reporting_rule": "every comparison is reported whatever its outcome; the rule is not changed after it",
        "test_seeds": {"first": first_seed(), "count": N_SEEDS, "range": "tau-rule"},
        f"taus_{unit}": arm_taus,
    }
    primary = {"method": t.rule_arm, "baseline": t.swept_arm, "tasks": primary_tasks(name), "alpha": 0.05}
    if name == "cliport":
        return {**shared,
                "why": f"the rule chose {rule:g} px for study 04's primary arm (ua_pick_cal), its sweep {swept:g} px",
                "arms": {"greedy": "argmax", t.swept_arm: f"calibrated pick UA at the swept {swept:g} px",
                         t.rule_arm: f"calibrated pick UA at the rule's {rule:g} px"},
                "metric": "reward",
                "temperatures": "study 04's pre-registered temperatures (one per head and task, first 100 "
                                "calibration demonstrations); the head in fp32",
                "primary": {**primary, "statistic": "paired difference of the four-task mean reward: per seed the "
                                                    "mean over the four main tasks of (rule - swept), mean +- SE over "
                                                    "seeds, two-sided paired t-test"},
                "compute_caps_hours": {"test": 1.0}}
    return {**shared,
            "why": f"the rule chose {rule:g} {unit} for study {t.prefix}'s primary arm ({t.swept_arm}), its sweep "
                   f"{swept:g} {unit}",
            "arms": {"greedy": "argmax",
                     t.swept_arm: f"the paper's sparse Algorithm 2, calibrated, at the swept {swept:g} cm",
                     t.rule_arm: f"the same at the rule's {rule:g} cm"},
            "metric": "success",
            "temperatures": f"study {t.prefix}'s pre-registered temperatures (one per task shared by the six heads, "
                            "first 25 calibration demonstrations); the head in fp32",
            "test_tasks": "every task study 05 tested",
            "primary": {**primary, "statistic": "paired difference of the mean success over study 05's primary tasks: "
                                                "per seed the mean over the tasks of (rule - swept), mean +- SE over "
                                                "seeds, two-sided paired t-test"},
            "compute_caps_hours": {"test": 1.5}}


def preregister(name: str = "cliport", log: Any = print) -> Path:
    from .preregistration import write_preregistration

    comparison = json.loads((paper_dir() / f"08_tau_rule_{name}.json").read_text())["arms"][spec(name).swept_arm]
    if comparison["agree"]:
        raise ValueError(f"the rule agrees with study {spec(name).prefix}'s sweep ({comparison['swept_tau']:g}): the "
                         "design's trigger does not fire, there is nothing to test")
    s = study(name=name)
    plan = s.test_plan(tasks(name), N_SEEDS, {}, temperatures(name), split="test", first_seed=first_seed())
    out = write_preregistration(preregistration_path(name), plan, _analysis(name))
    log(f"pre-registration written: {out} (commit it before the test stage)")
    return out


def test(workers: int = 2, name: str = "cliport", log: Any = print) -> Path:
    from ..evaluate.records import write_compact
    from .committed import record_in_manifest, unique_configurations

    s = study(workers, name=name)
    started = time.perf_counter()
    records = s.test(tasks(name), N_SEEDS, {}, temperatures(name), split="test",
                     preregistration=preregistration_path(name), first_seed=first_seed())
    seconds = time.perf_counter() - started
    written = write_compact(records_path(name), unique_configurations(records, "test"))
    record_in_manifest(written)
    log(f"{len(records)} test episodes in {seconds / 60:.1f} min ({len(records) / max(seconds, 1e-9):.2f} "
        f"episodes/s); written to {written}")
    return written


def report(name: str = "cliport", log: Any = print) -> dict[str, Any]:
    from ..evaluate import summarize
    from ..evaluate.statistics import multi_task_paired
    from .committed import check_manifest, read_committed_records
    from .preregistration import check_record_ids, read_registered, registered_comparisons

    t = spec(name)
    registered = read_registered(preregistration_path(name))
    check_manifest(records_path(name))
    records = read_committed_records(records_path(name))
    check_record_ids(records, preregistration_path(name), registered)
    analysis = registered["analysis"]
    main = list(analysis["primary"]["tasks"])
    paired = []
    for entry, method, base in registered_comparisons(analysis):
        d = multi_task_paired(records, main, method, base)  # the records' reward: success as 0/1 for PerAct-style
        paired.append({"entry": entry, "method": method, "baseline": base, "seeds": d["n"], "diff": d["diff"],
                       "diff_se": d["diff_se"], "p": d["p_value"], "method_mean": d["method_mean"],
                       "base_mean": d["base_mean"]})
        log(f"{method} - {base}: {d['diff']:+.4f} +- {d['diff_se']:.4f} (p = {d['p_value']:.3g}, {d['n']} seeds)")
    rows = [{k: r[k] for k in ("task", "method", "n", "reward", "reward_se")}
            for r in summarize(records, bootstrap=False)]
    body = {"preregistration": preregistration_path(name).name, "records": records_path(name).name,
            f"taus_{t.unit}": analysis[f"taus_{t.unit}"], "paired": paired, "per_task": rows,
            "code_commit": code_commit()}
    if name != "cliport":
        body.update({"study": t.prefix, "family": name})
    write_atomic(paper_dir() / t.report, json.dumps(body, indent=1, sort_keys=True) + "\n")
    return body


def committed_report(name: str = "cliport") -> dict[str, Any] | None:
    """The committed report of ``name``'s test (the report stage's output), or None before it ran."""
    path = paper_dir() / spec(name).report
    return json.loads(path.read_text()) if path.is_file() else None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.tau_rule_test", description=__doc__.split("\n")[0])
    parser.add_argument("--stage", choices=("preregister", "test", "report"), required=True)
    parser.add_argument("--study", choices=sorted(TESTS), default="cliport")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    stages = {"preregister": lambda: preregister(args.study), "test": lambda: test(args.workers, args.study),
              "report": lambda: report(args.study)}
    return exit_code(stages[args.stage], (ValueError, RuntimeError))


if __name__ == "__main__":
    raise SystemExit(main())
