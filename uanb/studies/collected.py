"""The paper, collected: Table I, Table II and the claims matrix from the committed studies.

Notebook 08 reads only committed files (``figures/paper/04_*`` to ``07_*`` and the later
studies'): each family's test records (checked against its committed pre-registration and the
records manifest, at the largest pre-registered reporting prefix), its temperature fits and its
held-out calibration tables. Nothing here runs an episode or trains anything.

* :func:`family_results` — one family's records, temperatures, held-out rows, the pre-registered
  paired comparisons and the claims' verdicts (:mod:`uanb.studies.claims`);
* :func:`table_i` — the three families × greedy / UA at T = 1 / UA calibrated, the paper's row
  beside each, how many tasks each averages and which of the paper's are missing, and the
  pre-registered primary paired Δ;
* :func:`table_ii` — CLIPort's Table II, both halves in one table, the paper's digits as printed;
* :func:`claims_matrix` — 5 claims × 3 families, each cell the verdict word, the statistic and
  where it is computed.

Claim 4 uses the pre-registered interval, the percentile bootstrap over demonstrations
(:func:`heldout_ece_intervals`); the notebooks 04-06 print the bias-corrected (BCa) interval
beside it since the CLIPort test ran (a deviation they disclose).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..paper import TABLE_I
from . import claims as rules
from .preregistration import registered_comparisons

#: the three families: Table I's model name, the committed files' prefix, the arms of Table I's
#: columns (greedy, UA at T = 1, UA calibrated), the pre-registered primary arm and the metric
FAMILIES: dict[str, dict[str, Any]] = {
    "peract": {"model": "PerAct", "prefix": "05", "notebook": "05_peract", "greedy": "greedy",
               "ua_uncalibrated": "sparse_T1", "ua_calibrated": "sparse_cal", "primary": "sparse_cal",
               "metric": "success", "head": "translation"},
    "rvt": {"model": "RVT", "prefix": "06", "notebook": "06_rvt", "greedy": "greedy",
            "ua_uncalibrated": "gaussian_T1", "ua_calibrated": "gaussian_cal", "primary": "gaussian_cal",
            "metric": "success", "head": "translation"},
    "cliport": {"model": "CLIPort", "prefix": "04", "notebook": "04_cliport", "greedy": "greedy",
                "ua_uncalibrated": "ua_pick_T1", "ua_calibrated": "ua_pick_cal", "primary": "ua_pick_cal",
                "metric": "reward", "head": "pick"},
}
TABLE_I_COLUMNS = ("greedy", "ua_uncalibrated", "ua_calibrated")
COLUMN_LABELS = {"greedy": "greedy", "ua_uncalibrated": "UA T = 1", "ua_calibrated": "UA calibrated"}


@dataclass
class FamilyResults:
    """One family's committed test, as the collected tables read it."""

    family: str
    tasks: list[str]  # the Table I tasks (the primary comparison's)
    records: list[dict[str, Any]]
    temperatures: dict[str, dict[str, float]]
    paired: list[dict[str, Any]]  # the pre-registered comparisons: method, baseline, diff, diff_se, p, seeds
    verdicts: list[rules.Verdict] = field(default_factory=list)
    n_seeds: int = 0
    missing_paper_tasks: list[str] = field(default_factory=list)

    @property
    def spec(self) -> dict[str, Any]:
        return FAMILIES[self.family]


def heldout_ece_intervals(tables: Mapping[tuple[str, str, str], Mapping[str, np.ndarray]], head: str,
                          n_resamples: int = 2000, seed: int = 0) -> dict[tuple[str, str], tuple[float, Any]]:
    """{(task, "T=1" | "fitted"): (neighbourhood ECE, its 95 % percentile bootstrap interval over
    demonstrations)} of ``head`` from held-out tables (:meth:`~uanb.studies.pipeline.Study.heldout_tables`):
    the interval the pre-registrations name (None with fewer than two demonstrations)."""
    from ..calibration import expected_calibration_error, grouped_bootstrap_interval
    from .pipeline import ECE_BINS

    def ece(c: np.ndarray, k: np.ndarray) -> float:
        return expected_calibration_error(c, k, n_bins=ECE_BINS)

    out = {}
    for (task, h, label), t in tables.items():
        if h != head:
            continue
        c, k = t["neighbourhood_confidence"], t["neighbourhood_correct"]
        ci = (grouped_bootstrap_interval(ece, t["demo"], c, k, n_resamples=n_resamples, seed=seed, method="percentile")
              if len(np.unique(t["demo"])) >= 2 else None)
        out[(task, label)] = (ece(c, k), ci)
    return out


def _paired_rows(records: Sequence[Mapping[str, Any]], tasks: Sequence[str],
                 comparisons: Sequence[tuple[str, str, str]]) -> list[dict[str, Any]]:
    from ..evaluate.statistics import multi_task_paired

    out = []
    for entry, method, base in comparisons:
        d = multi_task_paired(records, tasks, method, base)
        out.append({"entry": entry, "method": method, "baseline": base, "tasks": len(tasks), "seeds": d["n"],
                    "diff": d["diff"], "diff_se": d["diff_se"], "p": d["p_value"], "method_mean": d["method_mean"],
                    "base_mean": d["base_mean"]})
    return out


def _claim_4(family: str, head: str, tasks: Sequence[str], tables: Mapping) -> rules.Verdict:
    ece = heldout_ece_intervals(tables, head)
    before = {t: ece[(t, "T=1")] for t in tasks if (t, "T=1") in ece}
    after = {t: ece[(t, "fitted")] for t in tasks if (t, "fitted") in ece}
    return rules.claim_4(family, head, tasks, before, after)


def _keyframe_results(family: str, records_dir: Path) -> FamilyResults:
    from ..sim.rlbench.registry import PERACT_TASKS
    from .keyframe import run as keyframe_run
    from .keyframe.analysis import entropy_against_gain

    spec = FAMILIES[family]
    # nothing is replayed: the head is loaded for its checkpoint hash only, in fp32 (the records'
    # configuration ids are recomputed from the registered plan, whatever precision it pins)
    study = keyframe_run.study_for(family, "committed", None, records_dir, precision="fp32")
    module = keyframe_run.spec(family).module
    settings = study.body["settings"]
    tasks = list(study.body["tasks"])
    main = [t for t in tasks if t in module.PAPER_TASKS]
    temps, _ = study.temperatures(tasks, int(settings["n_calibration"]))
    taus = study.family.final_taus(study.body["taus"]["chosen"])
    records = study.test(tasks, max(study.prefixes), taus, temps, run_missing=False, split="test")
    paired = _paired_rows(records, main, registered_comparisons(_registered_analysis(module.PREREGISTRATION)))
    claim5 = entropy_against_gain(records, main, spec["primary"])
    tables = study.heldout_tables(tasks, int(settings["n_calibration"]), int(settings["n_holdout"]))
    verdicts = _keyframe_verdicts(family, paired, temps, main, claim5, tables)
    return FamilyResults(family, main, records, temps, paired, verdicts, n_seeds=_n_seeds(records),
                         missing_paper_tasks=[t for t in PERACT_TASKS if t not in tasks])


def _keyframe_verdicts(family: str, paired: Sequence[Mapping[str, Any]], temps: Mapping[str, Mapping[str, float]],
                       tasks: Sequence[str], claim5: Mapping[str, Any], tables: Mapping) -> list[rules.Verdict]:
    spec = FAMILIES[family]
    by = {(r["method"], r["baseline"]): r for r in paired}
    primary, uncal = spec["primary"], spec["ua_uncalibrated"]

    def pair(m: str, b: str) -> rules.Paired:
        r = by.get((m, b))
        if r is None:  # the rules read pre-registered comparisons only
            raise ValueError(f"{family}: {m} vs {b} is not among the pre-registered comparisons {sorted(by)}")
        return rules.Paired(float(r["diff"]), float(r["diff_se"]), float(r["p"]), int(r["seeds"]), digits=3)
    rho = claim5.get("spearman")
    return [rules.claim_1(family, pair(primary, "greedy"), primary, len(tasks)),
            rules.claim_2_overconfident(family, {t: temps[t][spec["head"]] for t in tasks}, pair(uncal, "greedy"),
                                        pair(primary, uncal), primary, uncal),
            _claim_4(family, spec["head"], tasks, tables),
            rules.claim_5(family, None if rho is None else rho["rho"],
                          None if rho is None else (rho["ci_low"], rho["ci_high"]), len(claim5.get("rows", ())))]


def _cliport_results(records_dir: Path) -> FamilyResults:
    from . import cliport as st
    from .keyframe.analysis import entropy_against_gain

    study = st.study_for("committed", None, records_dir, precision="fp32")
    settings = study.body["settings"]
    all_tasks = list(st.MAIN_TASKS + st.DISTRACTOR_TASKS)
    temps, _ = study.temperatures(all_tasks, int(settings["n_calibration"]))
    taus = study.family.final_taus(study.body["taus"]["chosen"])
    records = study.test(all_tasks, max(study.prefixes), taus, temps, run_missing=False, split="test")
    main = list(st.MAIN_TASKS)
    paired = _paired_rows(records, main, registered_comparisons(_registered_analysis(st.PREREGISTRATION)))
    verdicts = rules.cliport_claims(records, main, st.DISTRACTOR_BASE, {t: temps[t]["pick"] for t in main})
    tables = study.heldout_tables(main, int(settings["n_calibration"]), int(settings["n_holdout"]))
    verdicts.append(_claim_4("cliport", "pick", main, tables))
    claim5 = entropy_against_gain(records, main, "ua_pick_cal", head="pick", value="reward")
    rho = claim5.get("spearman")
    verdicts.append(rules.claim_5("cliport", None if rho is None else rho["rho"],
                                  None if rho is None else (rho["ci_low"], rho["ci_high"]), len(claim5["rows"])))
    return FamilyResults("cliport", main, records, temps, paired, verdicts, n_seeds=_n_seeds(records))


def _n_seeds(records: Sequence[Mapping[str, Any]]) -> int:
    return len({int(r["seed"]) for r in records})


def _registered_analysis(path: str | Path) -> dict[str, Any]:
    from .preregistration import read_registered

    return read_registered(path)["analysis"]


def family_results(family: str, records_dir: str | Path) -> FamilyResults:
    """The committed test of ``family`` ("peract", "rvt" or "cliport") in ``records_dir``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; families: {', '.join(FAMILIES)}")
    records_dir = Path(records_dir)
    return _cliport_results(records_dir) if family == "cliport" else _keyframe_results(family, records_dir)


def _mean_over_tasks(records: Sequence[Mapping[str, Any]], tasks: Sequence[str], method: str,
                     metric: str) -> tuple[float, float, int]:
    """Mean over ``tasks`` of the per-task mean ``metric`` of ``method``, SE √(Σ SE_t²) / m
    (independent episodes per task), and the number of tasks."""
    means, ses = [], []
    for t in tasks:
        v = np.array([float(r[metric]) for r in records if r["task"] == t and r["method"] == method])
        if v.size == 0:
            continue
        means.append(v.mean())
        ses.append(v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else float("nan"))
    if not means:
        raise ValueError(f"no records of {method} on {list(tasks)}")
    return float(np.mean(means)), math.sqrt(sum(s ** 2 for s in ses)) / len(means), len(means)


def table_i(results: Sequence[FamilyResults], digits: int = 3) -> list[dict[str, str]]:
    """Table I: a row per family — ours (greedy, UA T = 1, UA calibrated; mean over the tasks ±
    √(Σ SE²)/m), the paper's beside each, the tasks averaged and the paper's tasks missing, and
    the pre-registered primary paired Δ (calibrated UA − greedy, per seed over the tasks, ± SE, p)."""
    out = []
    for res in results:
        spec = res.spec
        row = {"model": spec["model"], "metric": spec["metric"],
               "tasks": f"{len(res.tasks)}" + (f" of {len(res.tasks) + len(res.missing_paper_tasks)}"
                                                if res.missing_paper_tasks else "")}
        for col in TABLE_I_COLUMNS:
            mean, se, _ = _mean_over_tasks(res.records, res.tasks, spec[col], spec["metric"])
            row[f"ours {COLUMN_LABELS[col]}"] = f"{mean:.{digits}f} ± {se:.{digits}f}"
        for col in TABLE_I_COLUMNS:
            row[f"paper {COLUMN_LABELS[col]}"] = str(TABLE_I[spec["model"]][col])
        primary = next(p for p in res.paired if p["method"] == spec["primary"] and p["baseline"] == "greedy")
        row["primary Δ (cal. UA − greedy)"] = (f"{primary['diff']:+.{digits}f} ± {primary['diff_se']:.{digits}f} "
                                              f"(p = {primary['p']:.3g}, {primary['seeds']} seeds)")
        row["arms (T = 1 / calibrated)"] = f"{spec['ua_uncalibrated']} / {spec['ua_calibrated']}"
        row["paper tasks missing"] = ", ".join(res.missing_paper_tasks) or "—"
        out.append(row)
    return out


def exact_arm(records_dir: str | Path) -> dict[str, Any] | None:
    """PerAct's exact arm (``05b``, :func:`uanb.studies.keyframe.peract_exact.results`) from its
    committed files, or None while its pre-registration or test records are not committed or its
    test has not yet reached the smallest pre-registered reporting prefix."""
    from .coverage import reportable
    from .keyframe import peract_exact
    from .preregistration import PreregistrationError

    path = Path(records_dir) / peract_exact.PREREGISTRATION.name
    try:
        return peract_exact.results(records_dir, path) if reportable(records_dir, path.name) else None
    except (FileNotFoundError, PreregistrationError):
        return None


def preregistered_statistics(results: Sequence[FamilyResults], digits: int = 3,
                             exact: Mapping[str, Any] | None = None) -> list[dict[str, str]]:
    """Every paired comparison each family's pre-registration names
    (:func:`registered_comparisons`), as registered: over the primary's tasks, per seed the mean
    over the tasks of (method − baseline), mean ± SE over seeds, two-sided paired t-test; and
    those of PerAct's exact arm (:func:`exact_arm`) when it is given."""
    sources = [(f"{res.spec['prefix']}_preregistration.json", res.paired) for res in results]
    if exact is not None:
        sources.append(("05b_preregistration.json", exact["paired"]))
    out = []
    for name, paired in sources:
        for r in paired:
            d = digits + 1 if 0 < r["diff_se"] < 10 ** -digits else digits
            out.append({"pre-registration": name, "entry": r["entry"],
                        "comparison": f"{r['method']} − {r['baseline']}", "tasks": str(r["tasks"]),
                        "seeds": str(r["seeds"]), "paired Δ": f"{r['diff']:+.{d}f} ± {r['diff_se']:.{d}f}",
                        "p": f"{r['p']:.3g}"})
    return out


def table_ii(cliport: FamilyResults, digits: int = 3) -> list[dict[str, str]]:
    """Table II, both halves in one table: CLIPort's mean reward per task (1000 test episodes),
    greedy and calibrated UA (the primary arm) with the paired Δ, beside the paper's numbers as
    printed (four decimals); the distractor tasks last, marked."""
    from ..evaluate import summarize
    from ..evaluate.summary import table_ii as per_half
    from . import cliport as st

    rows = summarize(cliport.records, bootstrap=False)
    out = []
    for half, tasks in (("without distractors", st.MAIN_TASKS), ("small distractors", st.DISTRACTOR_TASKS)):
        for line in per_half([r for r in rows if r["task"] in tasks], ua=cliport.spec["primary"], digits=digits):
            out.append({"half": half, **line})
    return out


def claims_matrix(results: Sequence[FamilyResults]) -> list[dict[str, str]]:
    """The claims matrix: a row per claim, per family the verdict as shown and its evidence with
    the rule's origin (:func:`uanb.studies.claims.matrix_rows`), and where it is computed."""
    verdicts = [v for res in results for v in res.verdicts]
    rows = rules.matrix_rows(verdicts)
    where = {res.family: f"notebook 08 from figures/paper/{res.spec['prefix']}_* ({res.spec['notebook']})"
             for res in results}
    for row in rows:
        said = {f: rules.STATEMENTS[row["claim"]][f] for f in where if f in rules.STATEMENTS[row["claim"]]}
        if len(set(said.values())) == 1:
            row["statement"] = next(iter(said.values()))
        else:  # claim 2: the paper states it otherwise for CLIPort
            by_text: dict[str, list[str]] = {}
            for f, text in said.items():
                by_text.setdefault(text, []).append(FAMILIES[f]["model"])
            row["statement"] = "; ".join(f"{' and '.join(models)}: {text}" for text, models in by_text.items())
        row["computed in"] = "; ".join(f"{f}: {w}" for f, w in where.items())
    return rows


# -- the scenes of the paper's pictures: the committed CLIPort-style head on named development seeds ---

#: figure 1 and 2's scenes: (task, development seed), one instruction each
EXAMPLE_SCENES: tuple[tuple[str, int], ...] = (("packing-seen-objects-seq", 12000),
                                               ("stack-block-pyramid-seq-seen-colors", 12000),
                                               ("assembling-kits-seq-seen-colors", 12000))
#: figure 7's task and the development seeds searched, in order, for the first whose first
#: greedy pick grasps a distractor (the figure shows an example; how often it happens is 07's table)
DISTRACTOR_TASK = "assembling-kits-seq-seen-colors-diff-sizes"
DISTRACTOR_SEARCH: tuple[int, ...] = tuple(range(12000, 12040))


def cliport_examples(records_dir: str | Path, scenes: Sequence[tuple[str, int]] = EXAMPLE_SCENES
                     ) -> tuple[list[dict[str, Any]], float]:
    """The first step of each (task, development seed) of ``scenes`` under the committed
    CLIPort-style head (fp32) with its committed temperatures and calibrated UA at the committed τ
    (:func:`uanb.studies.cliport.analysis.qualitative_step`), and that τ (pixels)."""
    from ..sim import splits
    from . import cliport as st
    from .cliport.analysis import qualitative_step

    bad = [s for _, s in scenes if splits.split_of(int(s)) != "development"]
    if bad:
        raise ValueError(f"the paper's pictures use development seeds only; got {bad}")
    study = st.study_for("committed", None, records_dir, precision="fp32")
    tasks = sorted({t for t, _ in scenes})
    temps, _ = study.temperatures(tasks, int(study.body["settings"]["n_calibration"]))
    tau = float(study.family.final_taus(study.body["taus"]["chosen"])["ua_pick_cal"])
    return [qualitative_step(study.policy, t, s, temps[t], tau) for t, s in scenes], tau


def distractor_example(records_dir: str | Path, task: str = DISTRACTOR_TASK,
                       seeds: Sequence[int] = DISTRACTOR_SEARCH) -> tuple[dict[str, Any] | None, int, float]:
    """The first development seed of ``seeds`` whose first greedy pick grasps a distractor, with
    what greedy and calibrated UA each do from that state: (case or None, seeds searched, τ px)."""
    from ..sim import splits
    from . import cliport as st
    from .cliport.analysis import qualitative_step

    study = st.study_for("committed", None, records_dir, precision="fp32")
    temps, _ = study.temperatures([task], int(study.body["settings"]["n_calibration"]))
    tau = float(study.family.final_taus(study.body["taus"]["chosen"])["ua_pick_cal"])
    for n, seed in enumerate(seeds, start=1):
        if splits.split_of(int(seed)) != "development":
            raise ValueError(f"the paper's pictures use development seeds only; got {seed}")
        greedy = qualitative_step(study.policy, task, seed, temps[task], tau, execute="greedy")
        if greedy["outcome"] != "grasped distractor":
            continue
        ua = qualitative_step(study.policy, task, seed, temps[task], tau, execute="ua")
        return ({**greedy, "greedy_after": greedy["color_after"], "greedy_outcome": greedy["outcome"],
                 "ua_after": ua["color_after"], "ua_outcome": ua["outcome"]}, n, tau)
    return None, len(seeds), tau


# -- which file of the kit answers which table and figure of the paper -------------------------

NOTEBOOK = "08_paper_tables_and_figures"
#: every table and figure of the paper, the kit's file stem that answers it (notebook 08 writes
#: it; tables as .md/.csv/.tex, figures as .png and, in paper mode, .pdf) and what it shows
PAPER_ARTIFACTS: dict[str, tuple[str, str]] = {
    "Table I": ("08_table_i", "overall score per model: greedy, UA at T = 1, UA calibrated"),
    "Table II": ("08_table_ii", "CLIPort's mean reward per task, with and without small distractors"),
    "Figure 1": ("08_fig1_overview", "overview: the head's heatmap and argmax, the calibrated UA map and its choice"),
    "Figure 2": ("08_fig2_cliport_examples", "CLIPort examples: observation, pick, place, after; greedy vs UA"),
    "Figure 3": ("08_fig3_peract_tasks", "PerAct per-task success: greedy, UA T = 1, UA calibrated"),
    "Figure 4": ("08_fig4_rvt_tasks", "RVT per-task success: greedy, UA T = 1, UA calibrated"),
    "Figure 5": ("08_fig5_peract_entropy", "PerAct's maximum translation entropy per task"),
    "Figure 6": ("08_fig6_peract_reliability", "PerAct reliability diagrams before and after temperature scaling"),
    "Figure 7": ("08_fig7_distractor", "a greedy pick on a small distractor against the UA choice"),
}
TABLE_SUFFIXES = (".md", ".csv", ".tex")


def paper_manifest(formats: Sequence[str]) -> dict[str, Any]:
    """{paper artifact: {"files", "notebook", "shows"}} for figures in ``formats`` (png, pdf)."""
    out = {}
    for name, (stem, shows) in PAPER_ARTIFACTS.items():
        suffixes = TABLE_SUFFIXES if name.startswith("Table") else tuple(f".{f}" for f in formats)
        out[name] = {"files": [stem + s for s in suffixes], "notebook": NOTEBOOK, "shows": shows}
    return {"artifacts": out}


def manifest_problems(folder: str | Path) -> list[str]:
    """What is wrong with ``folder``'s ``08_manifest.json``: a paper artifact it does not map, a
    file it names that is missing, unindexed, changed since written (sha256) or made from a
    dirty tree or outside paper mode (the provenance index, ``provenance.json``)."""
    import hashlib
    import json

    folder = Path(folder)
    path = folder / "08_manifest.json"
    if not path.is_file():
        return [f"no {path}"]
    body = json.loads(path.read_text(encoding="utf-8"))["artifacts"]
    index = json.loads((folder / "provenance.json").read_text(encoding="utf-8"))
    problems = [f"{name} is not mapped" for name in PAPER_ARTIFACTS if name not in body]
    for name, entry in body.items():
        for file in entry["files"]:
            f = folder / file
            record = index.get(file)
            if not f.is_file():
                problems.append(f"{name}: {file} is missing")
            elif record is None:
                problems.append(f"{name}: {file} is not in provenance.json")
            elif hashlib.sha256(f.read_bytes()).hexdigest() != record["sha256"]:
                problems.append(f"{name}: {file} changed since it was written")
            elif str(record["provenance"].get("commit", "")).endswith("-dirty") or \
                    record["provenance"].get("commit") in (None, "unknown"):
                problems.append(f"{name}: {file} was made from a dirty or unknown tree")
            elif record["provenance"].get("mode") != "paper":
                problems.append(f"{name}: {file} was made in {record['provenance'].get('mode')} mode, not paper")
    return problems
