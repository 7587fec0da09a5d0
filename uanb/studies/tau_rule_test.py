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
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..artifacts import code_commit, repo_root, write_atomic
from .pipeline import Study, StudyFamily, Variant

NAME = "tau-rule-cliport"
N_SEEDS = 100
RULE_ARM = "ua_pick_cal_rule"
SWEPT_ARM = "ua_pick_cal"


def paper_dir() -> Path:
    return repo_root() / "figures" / "paper"


def preregistration_path() -> Path:
    return paper_dir() / "08_tau_rule_preregistration.json"


def records_path() -> Path:
    return paper_dir() / "08_tau_rule_cliport_test.jsonl.gz"


def taus() -> dict[str, float]:
    """{arm: τ px}: the swept and the rule's τ of study 04's primary arm, from the committed comparison."""
    body = json.loads((paper_dir() / "08_tau_rule_cliport.json").read_text())
    arm = body["arms"][SWEPT_ARM]
    return {SWEPT_ARM: float(arm["swept_tau"]), RULE_ARM: float(arm["rule"]["chosen"])}


def family() -> StudyFamily:
    """The CLIPort-style family with the two fixed-τ arms (both calibrated pick UA, L∞ box)."""
    from .cliport.family import CLIPORT
    from .cliport.family import ua_method as cliport_ua

    t = taus()

    def ua_method(variant: str, tau_px: float, name: str | None = None):
        return cliport_ua(SWEPT_ARM, tau_px, name=name or variant)

    return replace(CLIPORT, name=NAME, variants=(Variant(SWEPT_ARM, True, ("pick",), fixed_tau=t[SWEPT_ARM]),
                                                  Variant(RULE_ARM, True, ("pick",), fixed_tau=t[RULE_ARM])),
                   ua_method=ua_method, primary_variant=RULE_ARM, preregistration=preregistration_path(),
                   sweep_fixed_arms=True)  # no validation stage here: both taus come from the committed comparison


def tasks() -> list[str]:
    from .cliport.family import MAIN_TASKS

    return list(MAIN_TASKS)


def temperatures() -> dict[str, dict[str, float]]:
    registered = json.loads((paper_dir() / "04_preregistration.json").read_text())["plan"]["temperatures"]
    return {t: dict(registered[t]) for t in tasks()}


def study(workers: int = 2, run_dir: Path | None = None) -> Study:
    from ..heads.pretrained import DEFAULT_CLIPORT

    return Study(family(), run_dir or repo_root() / "runs" / "tau-rule-test", weights=DEFAULT_CLIPORT,
                 workers=workers, bf16=False)


def first_seed() -> int:
    from ..sim import splits

    return splits.TEST_RANGES["tau-rule"][0]


def preregister(log: Any = print) -> Path:
    from .preregistration import write_preregistration

    s = study()
    t = taus()
    plan = s.test_plan(tasks(), N_SEEDS, {}, temperatures(), split="test", first_seed=first_seed())
    analysis = {
        "design": "08_tau_rule_design.json", "comparison": "08_tau_rule_cliport.json",
        "why": f"the rule chose {t[RULE_ARM]:g} px for study 04's primary arm (ua_pick_cal), its sweep "
               f"{t[SWEPT_ARM]:g} px",
        "arms": {"greedy": "argmax", SWEPT_ARM: f"calibrated pick UA at the swept {t[SWEPT_ARM]:g} px",
                 RULE_ARM: f"calibrated pick UA at the rule's {t[RULE_ARM]:g} px"},
        "taus_px": t, "metric": "reward",
        "temperatures": "study 04's pre-registered temperatures (one per head and task, first 100 calibration "
                        "demonstrations); the head in fp32",
        "primary": {"method": RULE_ARM, "baseline": SWEPT_ARM, "tasks": tasks(), "alpha": 0.05,
                    "statistic": "paired difference of the four-task mean reward: per seed the mean over the four "
                                 "main tasks of (rule - swept), mean +- SE over seeds, two-sided paired t-test"},
        "secondary": [{"method": RULE_ARM, "baseline": "greedy"}, {"method": SWEPT_ARM, "baseline": "greedy"}],
        "reporting_prefixes": [N_SEEDS],
        "reporting_rule": "every comparison is reported whatever its outcome; the rule is not changed after it",
        "compute_caps_hours": {"test": 1.0},
        "test_seeds": {"first": first_seed(), "count": N_SEEDS, "range": "tau-rule"},
    }
    out = write_preregistration(preregistration_path(), plan, analysis)
    log(f"pre-registration written: {out} (commit it before the test stage)")
    return out


def test(workers: int = 2, log: Any = print) -> Path:
    from ..evaluate.records import write_compact
    from .committed import record_in_manifest, unique_configurations

    s = study(workers)
    started = time.perf_counter()
    records = s.test(tasks(), N_SEEDS, {}, temperatures(), split="test", preregistration=preregistration_path(),
                     first_seed=first_seed())
    seconds = time.perf_counter() - started
    written = write_compact(records_path(), unique_configurations(records, "test"))
    record_in_manifest(written)
    log(f"{len(records)} test episodes in {seconds / 60:.1f} min ({len(records) / max(seconds, 1e-9):.2f} "
        f"episodes/s); written to {written}")
    return written


def report(log: Any = print) -> dict[str, Any]:
    from ..evaluate import summarize
    from ..evaluate.statistics import multi_task_paired
    from .committed import check_manifest, read_committed_records
    from .preregistration import check_record_ids, read_registered, registered_comparisons

    registered = read_registered(preregistration_path())
    check_manifest(records_path())
    records = read_committed_records(records_path())
    check_record_ids(records, preregistration_path(), registered)
    analysis = registered["analysis"]
    main = list(analysis["primary"]["tasks"])
    paired = []
    for entry, method, base in registered_comparisons(analysis):
        d = multi_task_paired(records, main, method, base)
        paired.append({"entry": entry, "method": method, "baseline": base, "seeds": d["n"], "diff": d["diff"],
                       "diff_se": d["diff_se"], "p": d["p_value"], "method_mean": d["method_mean"],
                       "base_mean": d["base_mean"]})
        log(f"{method} - {base}: {d['diff']:+.4f} +- {d['diff_se']:.4f} (p = {d['p_value']:.3g}, {d['n']} seeds)")
    rows = [{k: r[k] for k in ("task", "method", "n", "reward", "reward_se")}
            for r in summarize(records, bootstrap=False)]
    body = {"preregistration": preregistration_path().name, "records": records_path().name, "taus_px":
            analysis["taus_px"], "paired": paired, "per_task": rows, "code_commit": code_commit()}
    write_atomic(paper_dir() / "08_tau_rule_test.json", json.dumps(body, indent=1, sort_keys=True) + "\n")
    return body


def committed_report() -> dict[str, Any] | None:
    """The committed ``08_tau_rule_test.json`` (the report stage's output), or None before the test ran."""
    path = paper_dir() / "08_tau_rule_test.json"
    return json.loads(path.read_text()) if path.is_file() else None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uanb.studies.tau_rule_test", description=__doc__.split("\n")[0])
    parser.add_argument("--stage", choices=("preregister", "test", "report"), required=True)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        {"preregister": preregister, "test": lambda: test(args.workers), "report": report}[args.stage]()
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
