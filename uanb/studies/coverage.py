"""Where each pre-registered statistic is reported: every statistic a committed pre-registration
names (its JSON path) maps to the committed output that reports it, by one rule per kind.

* ``analysis.primary``, ``analysis.secondary[i]``, ``analysis.calibration_claim`` (each paired
  comparison): a row of notebook 08's ``08_preregistered_statistics.md``;
* ``analysis.per_task_verdicts``: the study's ``<prefix>_verdicts.md``, a row per method;
* ``analysis.calibration_metrics``: the study's ``<prefix>_heldout_calibration.md``;
* ``analysis.claim_5``: claim 5's row of ``08_claims_matrix.md``;
* ``analysis.distractor_claim``: ``07_difference_in_differences.md``, a row per method.

Every other key of an analysis is a planning entry (:data:`PLANNING_KEYS`: choices, caps, the
smallest detectable effect, the reporting rule…). A key in neither list is refused, so a new
pre-registered statistic cannot go unreported without a test failing.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

STATISTIC_KEYS = ("primary", "secondary", "calibration_claim", "per_task_verdicts", "calibration_metrics", "claim_5",
                  "distractor_claim")
PLANNING_KEYS = ("arms_that_coincide_with_the_authors_window", "choices", "compute_caps_hours",
                 "minimum_detectable_effect", "pooled_sd", "reported_separately", "reporting_prefixes",
                 "reporting_rule", "taus_cm", "sparse_arm", "descriptive")


def coverage_map(path: str | Path) -> dict[str, list[tuple[str, str]]]:
    """{JSON path of a pre-registered statistic: [(output file, text one of its lines holds)]}
    for the pre-registration ``path``; ValueError for an analysis key that is neither a known
    statistic nor a planning entry."""
    path = Path(path)
    prefix = path.name.split("_")[0]
    analysis: Mapping[str, Any] = json.loads(path.read_text(encoding="utf-8"))["analysis"]
    unknown = sorted(set(analysis) - set(STATISTIC_KEYS) - set(PLANNING_KEYS))
    if unknown:
        raise ValueError(f"{path.name}: analysis keys {unknown} are neither statistics with a place where they are "
                         f"reported nor planning entries; add them to uanb.studies.coverage")
    from .preregistration import registered_comparisons

    out: dict[str, list[tuple[str, str]]] = {}
    for entry, method, base in registered_comparisons(analysis):
        out.setdefault(entry, []).append(("08_preregistered_statistics.md",
                                          f"| {path.name} | {entry} | {method} − {base} |"))
    if "per_task_verdicts" in analysis:
        out["analysis.per_task_verdicts"] = [(f"{prefix}_verdicts.md", f"| {m} ")  # a label may follow
                                             for m in analysis["per_task_verdicts"]["methods"]]
    if "calibration_metrics" in analysis:
        out["analysis.calibration_metrics"] = [(f"{prefix}_heldout_calibration.md", "ECE")]
    if "claim_5" in analysis:
        out["analysis.claim_5"] = [("08_claims_matrix.md", "Spearman")]
    if "distractor_claim" in analysis:
        out["analysis.distractor_claim"] = [("07_difference_in_differences.md", f"| {m} |")
                                            for m in analysis["distractor_claim"]["methods"]]
    return out


def reportable(folder: str | Path, name: str) -> bool:
    """Whether the test of the pre-registration ``name`` in ``folder`` can be reported: its test
    records (``<prefix>_<family>_test.jsonl.gz``) complete the smallest pre-registered reporting
    prefix (:func:`uanb.studies.committed.reporting_shortfall`); before that nothing is reported."""
    from .committed import reporting_shortfall

    folder = Path(folder)
    prefix = name.split("_")[0]
    tests = sorted(folder.glob(f"{prefix}_*_test.jsonl.gz"))
    if len(tests) != 1:
        return False
    family = tests[0].name[len(prefix) + 1:-len("_test.jsonl.gz")]
    return reporting_shortfall(folder, prefix, family, folder / name) is None


def uncovered(folder: str | Path, names: tuple[str, ...] | None = None) -> list[str]:
    """Every pre-registered statistic of ``names`` (default: every ``*_preregistration.json`` of
    ``folder`` whose test can be reported, :func:`reportable`) whose output is missing or does not
    report it (empty: all are reported)."""
    folder = Path(folder)
    if names is None:
        names = tuple(sorted(p.name for p in folder.glob("*_preregistration.json") if reportable(folder, p.name)))
    problems = []
    for name in names:
        for entry, places in coverage_map(folder / name).items():
            for file, text in places:
                f = folder / file
                if not f.is_file():
                    problems.append(f"{name} {entry}: {file} is missing")
                elif not any(text in line for line in f.read_text(encoding="utf-8").splitlines()):
                    problems.append(f"{name} {entry}: no line of {file} holds {text!r}")
    return problems
