"""The paper's five claims, each decided by one stated rule, the same rule for every family.

The paper states its claims per family; claim 2 differs: for PerAct and RVT the model is
over-confident and calibration is needed for the gain, for CLIPort it is already roughly
calibrated, so calibration changes little. Each rule below takes plain statistics (a paired
difference with its SE and p, temperatures, intervals), so that a test can build a case on each
side of it, and returns a :class:`Verdict` that says where its rule came from:

* :data:`BEFORE_TEST` — the rule was committed before the family's test episodes (PerAct- and
  RVT-style: ``peract_analysis.claims``, commit ``8bea0ff``) and applies unchanged;
* :data:`PREREGISTERED` — no rule existed before the test, and the statistic that test's
  pre-registration names decides, read in the direction the claim states at the pre-registered
  α (two-sided 0.05);
* :data:`AFTER_TEST` — the rule was written after the test; every place that shows its verdict
  says so.

Rules (α = 0.05; a paired comparison is *better* when Δ > 0 with p ≤ α, *worse* when Δ < 0
with p ≤ α, else *no difference*):

1. calibrated UA beats greedy: the primary arm's multi-task paired Δ against greedy is better.
2. over-confident (PerAct, RVT): T > 1 on more than half of the tasks **and** calibrated UA is
   better than UA at T = 1. Roughly calibrated (CLIPort): calibrated UA shows no difference
   from UA at T = 1 (the pre-registered ``calibration_claim``), arm by arm.
3. small distractors crush greedy, UA stays close (CLIPort): on a (task, distractor task) pair,
   the seed-level difference in differences (greedy's drop − UA's drop) and UA's paired Δ on the
   distractor task are both > 0 with p ≤ α; ``holds`` on every pair, ``partly holds`` on some.
4. temperature scaling cuts ECE: on more than half of the tasks the named head's held-out
   neighbourhood ECE after scaling has a 95 % interval entirely below the one before.
5. gains are largest where the model is least confident: Spearman's ρ of maximum entropy
   against the UA gain has a 95 % interval above 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

ALPHA = 0.05
BEFORE_TEST = "rule committed before the test"
PREREGISTERED = "the pre-registered statistic decides"
AFTER_TEST = "rule written after the test"

#: each claim as the paper states it, per family (claim 3 is the paper's for CLIPort only)
STATEMENTS: dict[str, dict[str, str]] = {
    "1": {f: "calibrated UA beats greedy" for f in ("peract", "rvt", "cliport")},
    "2": {"peract": "the model is over-confident, and calibration is needed for the gain",
          "rvt": "the model is over-confident, and calibration is needed for the gain",
          "cliport": "the model is already roughly calibrated, so calibration changes little"},
    "3": {"cliport": "small distractors crush greedy; UA stays close"},
    "4": {f: "temperature scaling cuts the calibration error (ECE)" for f in ("peract", "rvt", "cliport")},
    "5": {f: "the gains are largest where the model is least confident" for f in ("peract", "rvt", "cliport")},
}

#: where each family's rule of each claim came from (see the module docstring)
ORIGINS: dict[str, dict[str, str]] = {
    "peract": {"1": BEFORE_TEST, "2": BEFORE_TEST, "4": BEFORE_TEST, "5": BEFORE_TEST},
    "rvt": {"1": BEFORE_TEST, "2": BEFORE_TEST, "4": BEFORE_TEST, "5": BEFORE_TEST},
    "cliport": {"1": PREREGISTERED, "2": AFTER_TEST, "3": PREREGISTERED, "4": AFTER_TEST, "5": PREREGISTERED},
}


@dataclass(frozen=True)
class Paired:
    """A paired difference: mean Δ, its SE, the two-sided p-value and the number of pairs."""

    diff: float
    se: float
    p: float
    seeds: int
    #: decimals shown (None: 3, or 4 where the SE is below 0.001 but not 0)
    digits: int | None = None

    def compare(self, alpha: float = ALPHA) -> str:
        """"better" (Δ > 0, p ≤ α), "worse" (Δ < 0, p ≤ α) or "no difference"."""
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must lie in (0, 1), got {alpha!r}")
        if self.p <= alpha and self.diff != 0:
            return "better" if self.diff > 0 else "worse"
        return "no difference"

    def shown(self, what: str) -> str:
        """``what = Δ ± SE (p, seeds)``, to :attr:`digits` decimals."""
        d = self.digits if self.digits is not None else (4 if 0 < self.se < 0.001 else 3)
        return f"{what} = {self.diff:+.{d}f} ± {self.se:.{d}f} (p = {self.p:.3g}, {self.seeds} seeds)"


@dataclass(frozen=True)
class Verdict:
    """One claim for one family: the verdict word, the statistic behind it, the rule's origin."""

    claim: str
    family: str
    verdict: str
    evidence: str
    origin: str

    @property
    def statement(self) -> str:
        return STATEMENTS[self.claim][self.family]

    @property
    def label(self) -> str:
        """The verdict as shown: the word, and "(rule written after the test)" where that is so."""
        return self.verdict + (f" ({AFTER_TEST})" if self.origin == AFTER_TEST else "")


def _origin(claim: str, family: str) -> str:
    try:
        return ORIGINS[family][claim]
    except KeyError:
        raise ValueError(f"the paper states no claim {claim} for the {family!r} family; claims per family: "
                         f"{ {f: sorted(c) for f, c in ORIGINS.items()} }") from None


def claim_1(family: str, primary_vs_greedy: Paired, primary: str, n_tasks: int, alpha: float = ALPHA) -> Verdict:
    """Claim 1: the primary (calibrated UA) arm's paired Δ against greedy is better."""
    holds = primary_vs_greedy.compare(alpha) == "better"
    return Verdict("1", family, "holds" if holds else "does not hold",
                   f"over {n_tasks} tasks {primary_vs_greedy.shown(f'{primary} − greedy')}", _origin("1", family))


def claim_2_overconfident(family: str, temperatures: Mapping[str, float], uncalibrated_vs_greedy: Paired,
                          calibrated_vs_uncalibrated: Paired, primary: str, uncalibrated: str,
                          alpha: float = ALPHA) -> Verdict:
    """Claim 2 (PerAct, RVT): T > 1 on more than half of the tasks and calibrated UA better than
    UA at T = 1."""
    if not temperatures:
        raise ValueError("claim 2 needs the fitted temperature of at least one task")
    t = {k: float(v) for k, v in temperatures.items()}
    hot = [k for k, v in t.items() if v > 1.0]
    over = len(hot) > len(t) / 2
    holds = over and calibrated_vs_uncalibrated.compare(alpha) == "better"
    return Verdict("2", family, "holds" if holds else "does not hold",
                   f"T > 1 on {len(hot)} of {len(t)} tasks (T from {min(t.values()):.2f} to {max(t.values()):.2f}; "
                   f"the paper's 2.6–6.9); {uncalibrated_vs_greedy.shown(f'{uncalibrated} − greedy')}; "
                   f"{calibrated_vs_uncalibrated.shown(f'{primary} − {uncalibrated}')}", _origin("2", family))


def claim_2_roughly_calibrated(family: str, temperatures: Mapping[str, float],
                               calibrated_vs_uncalibrated: Mapping[str, Paired], alpha: float = ALPHA) -> Verdict:
    """Claim 2 (CLIPort): calibration changes little, i.e. each arm's calibrated − T = 1 paired Δ
    shows no difference; "holds" for every arm, "partly holds" for some, else "does not hold"."""
    if not calibrated_vs_uncalibrated or not temperatures:
        raise ValueError("claim 2 needs at least one calibrated − T = 1 comparison and the fitted temperatures")
    little = [arm for arm, d in calibrated_vs_uncalibrated.items() if d.compare(alpha) == "no difference"]
    verdict = ("holds" if len(little) == len(calibrated_vs_uncalibrated)
               else "partly holds" if little else "does not hold")
    t = [float(v) for v in temperatures.values()]
    shown = "; ".join(d.shown(arm) for arm, d in calibrated_vs_uncalibrated.items())
    return Verdict("2", family, verdict, f"fitted T {min(t):.2f}–{max(t):.2f} over {len(t)} tasks; {shown}",
                   _origin("2", family))


def claim_3(family: str, pairs: Mapping[str, tuple[Paired, Paired]], alpha: float = ALPHA) -> Verdict:
    """Claim 3: per (task → distractor task) pair, (difference in differences, UA − greedy on the
    distractor task); both > 0 with p ≤ α on every pair: "holds", on some: "partly holds"."""
    if not pairs:
        raise ValueError("claim 3 needs at least one (task, distractor task) pair")
    ok = [name for name, (did, gain) in pairs.items()
          if did.compare(alpha) == "better" and gain.compare(alpha) == "better"]
    verdict = "holds" if len(ok) == len(pairs) else "partly holds" if ok else "does not hold"
    shown = "; ".join(f"{name}: {did.shown('difference in differences')}, {gain.shown('UA − greedy')}"
                      for name, (did, gain) in pairs.items())
    return Verdict("3", family, verdict, shown, _origin("3", family))


def _disjoint_below(after: Sequence[float] | None, before: Sequence[float] | None) -> bool:
    """Whether the interval ``after`` lies entirely below ``before`` (False when one is missing)."""
    return after is not None and before is not None and after[1] < before[0]


def claim_4(family: str, head: str, tasks: Sequence[str], before: Mapping[str, tuple[float, Sequence[float] | None]],
            after: Mapping[str, tuple[float, Sequence[float] | None]]) -> Verdict:
    """Claim 4: per task (ECE before, interval) and (ECE after, interval) of ``head``'s held-out
    neighbourhood event; holds when the interval after lies below the one before on more than
    half of ``tasks`` (the intervals as pre-registered: percentile bootstrap); a task missing
    either value counts against it."""
    if not tasks:
        raise ValueError("claim 4 needs at least one task")
    measured = [t for t in tasks if t in before and t in after]
    lower = [t for t in measured if after[t][0] < before[t][0]]
    falls = [t for t in measured if _disjoint_below(after[t][1], before[t][1])]
    return Verdict("4", family, "holds" if len(falls) > len(tasks) / 2 else "does not hold",
                   f"held-out {head} neighbourhood ECE lower after scaling on {len(lower)} of {len(tasks)} tasks, "
                   f"with disjoint 95 % intervals on {len(falls)}", _origin("4", family))


def claim_5(family: str, rho: float | None, interval: Sequence[float] | None, n_tasks: int) -> Verdict:
    """Claim 5: Spearman's ρ (maximum entropy against gain) with its 95 % interval above 0;
    "not measured" with fewer than three tasks (``rho`` None)."""
    if rho is None or interval is None:
        return Verdict("5", family, "not measured", "fewer than three tasks", _origin("5", family))
    return Verdict("5", family, "holds" if interval[0] > 0 else "does not hold",
                   f"Spearman ρ = {rho:+.2f} [{interval[0]:+.2f}, {interval[1]:+.2f}] over {n_tasks} tasks",
                   _origin("5", family))


def paired_from(d: Mapping[str, float]) -> Paired:
    """A :class:`Paired` from :func:`uanb.evaluate.statistics.multi_task_paired` or
    :func:`~uanb.evaluate.statistics.difference_in_differences` output."""
    return Paired(float(d["diff"]), float(d["diff_se"]), float(d["p_value"]), int(d["n"]))


def cliport_claims(records: Sequence[Mapping], main_tasks: Sequence[str], distractor_base: Mapping[str, str],
                   pick_temperatures: Mapping[str, float], primary: str = "ua_pick_cal",
                   calibration_arms: Mapping[str, tuple[str, str]] | None = None,
                   alpha: float = ALPHA) -> list[Verdict]:
    """Claims 1-3 of the CLIPort-style study from its test ``records``, each by the statistic its
    pre-registration names: the primary's four-task paired Δ against greedy (1); the
    ``calibration_claim``, calibrated − T = 1 of each arm over ``main_tasks`` (2; default
    ua_pick_cal − ua_pick_T1 and ua_both_cal − ua_both_T1); the ``distractor_claim``, per
    distractor task (``distractor_base``: distractor task → its base task) the seed-level
    difference in differences and the primary's paired Δ on the distractor task (3)."""
    from ..evaluate.statistics import difference_in_differences, multi_task_paired

    arms = calibration_arms or {"ua_pick_cal − ua_pick_T1": ("ua_pick_cal", "ua_pick_T1"),
                                "ua_both_cal − ua_both_T1": ("ua_both_cal", "ua_both_T1")}
    family = "cliport"
    one = claim_1(family, paired_from(multi_task_paired(records, main_tasks, primary)), primary, len(main_tasks), alpha)
    two = claim_2_roughly_calibrated(
        family, {t: pick_temperatures[t] for t in main_tasks},
        {name: paired_from(multi_task_paired(records, main_tasks, m, b)) for name, (m, b) in arms.items()}, alpha)
    pairs = {f"{base} → {task}": (paired_from(difference_in_differences(records, base, task, primary)),
                                 paired_from(multi_task_paired(records, [task], primary)))
             for task, base in distractor_base.items()}
    return [one, two, claim_3(family, pairs, alpha)]


def matrix_rows(verdicts: Sequence[Verdict]) -> list[dict[str, str]]:
    """The claims matrix: one row per claim, a column per family (the verdict as shown), then the
    statement, evidence and origin per family as further columns."""
    families = list(dict.fromkeys(v.family for v in verdicts))
    by = {(v.claim, v.family): v for v in verdicts}
    rows = []
    for claim in sorted({v.claim for v in verdicts}):
        row = {"claim": claim}
        for f in families:
            v = by.get((claim, f))
            row[f] = v.label if v else "not the paper's claim for this family"
        for f in families:
            v = by.get((claim, f))
            row[f"{f} evidence"] = f"{v.evidence} [{v.origin}]" if v else "—"
        rows.append(row)
    return rows


__all__ = ["AFTER_TEST", "ALPHA", "BEFORE_TEST", "ORIGINS", "PREREGISTERED", "STATEMENTS", "Paired", "Verdict",
           "claim_1", "claim_2_overconfident", "claim_2_roughly_calibrated", "claim_3", "claim_4", "claim_5",
           "cliport_claims", "matrix_rows", "paired_from"]
