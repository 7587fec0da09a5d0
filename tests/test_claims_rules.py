"""Every claim's rule (uanb.studies.claims), on a case on each side of it: the verdict flips."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from uanb.studies import claims as c

PAPER = Path(__file__).resolve().parents[1] / "figures" / "paper"
BETTER = c.Paired(0.03, 0.01, 0.003, 100)
NOTHING = c.Paired(0.01, 0.01, 0.32, 100)
WORSE = c.Paired(-0.03, 0.01, 0.003, 100)


def test_a_paired_difference_is_better_worse_or_nothing_at_alpha():
    assert BETTER.compare() == "better" and WORSE.compare() == "worse" and NOTHING.compare() == "no difference"
    assert c.Paired(0.03, 0.01, 0.05, 100).compare() == "better"  # p ≤ α counts
    assert c.Paired(0.03, 0.01, 0.0501, 100).compare() == "no difference"
    with pytest.raises(ValueError, match="alpha"):
        BETTER.compare(alpha=1.5)


def test_claim_1_flips_with_the_primary_comparison():
    assert c.claim_1("peract", BETTER, "sparse_cal", 10).verdict == "holds"
    assert c.claim_1("peract", NOTHING, "sparse_cal", 10).verdict == "does not hold"
    assert c.claim_1("cliport", WORSE, "ua_pick_cal", 4).verdict == "does not hold"


def test_claim_2_overconfident_needs_hot_temperatures_and_a_calibration_gain():
    hot, cold = {"a": 2.0, "b": 3.0, "c": 0.9}, {"a": 0.8, "b": 1.2, "c": 0.9}
    assert c.claim_2_overconfident("rvt", hot, NOTHING, BETTER, "cal", "t1").verdict == "holds"
    assert c.claim_2_overconfident("rvt", cold, NOTHING, BETTER, "cal", "t1").verdict == "does not hold"
    assert c.claim_2_overconfident("rvt", hot, NOTHING, NOTHING, "cal", "t1").verdict == "does not hold"
    with pytest.raises(ValueError, match="temperature"):
        c.claim_2_overconfident("rvt", {}, NOTHING, BETTER, "cal", "t1")


def test_claim_2_roughly_calibrated_holds_only_where_calibration_changes_nothing_detectable():
    t = {"a": 0.9, "b": 1.1}
    assert c.claim_2_roughly_calibrated("cliport", t, {"pick": NOTHING, "both": NOTHING}).verdict == "holds"
    assert c.claim_2_roughly_calibrated("cliport", t, {"pick": NOTHING, "both": WORSE}).verdict == "partly holds"
    assert c.claim_2_roughly_calibrated("cliport", t, {"pick": BETTER, "both": WORSE}).verdict == "does not hold"


def test_claim_3_needs_both_the_difference_in_differences_and_the_distractor_gain():
    assert c.claim_3("cliport", {"kits": (BETTER, BETTER)}).verdict == "holds"
    assert c.claim_3("cliport", {"kits": (BETTER, NOTHING)}).verdict == "does not hold"
    assert c.claim_3("cliport", {"kits": (NOTHING, BETTER)}).verdict == "does not hold"
    assert c.claim_3("cliport", {"kits": (BETTER, BETTER), "pyramid": (NOTHING, BETTER)}).verdict == "partly holds"


def test_claim_4_counts_disjoint_intervals_over_the_tasks_asked_for():
    before = {"a": (0.20, (0.15, 0.25)), "b": (0.20, (0.15, 0.25)), "c": (0.20, (0.15, 0.25))}
    falls = {"a": (0.05, (0.02, 0.08)), "b": (0.05, (0.02, 0.08)), "c": (0.18, (0.12, 0.24))}
    overlaps = {k: (0.14, (0.10, 0.18)) for k in before}
    assert c.claim_4("peract", "translation", list(before), before, falls).verdict == "holds"
    assert c.claim_4("peract", "translation", list(before), before, overlaps).verdict == "does not hold"
    # a task without its held-out ECE counts against the claim
    assert c.claim_4("peract", "translation", [*before, "d", "e"], before, falls).verdict == "does not hold"


def test_claim_5_needs_an_interval_above_zero():
    assert c.claim_5("rvt", 0.6, (0.1, 0.9), 10).verdict == "holds"
    assert c.claim_5("rvt", 0.6, (-0.1, 0.9), 10).verdict == "does not hold"
    assert c.claim_5("rvt", None, None, 2).verdict == "not measured"


def test_a_rule_written_after_the_test_says_so_wherever_its_verdict_is_shown():
    v = c.claim_2_roughly_calibrated("cliport", {"a": 1.0}, {"pick": NOTHING})
    assert v.origin == c.AFTER_TEST and v.label == "holds (rule written after the test)"
    assert c.claim_1("peract", BETTER, "sparse_cal", 10).label == "holds"  # committed before its test
    rows = c.matrix_rows([v, c.claim_1("cliport", BETTER, "ua_pick_cal", 4)])
    assert rows[1]["claim"] == "2" and "rule written after the test" in rows[1]["cliport"]
    with pytest.raises(ValueError, match="no claim 3 for the 'peract' family"):
        c.claim_3("peract", {"x": (BETTER, BETTER)})


def test_the_committed_cliport_records_give_the_preregistered_statistics():
    from uanb.studies.cliport import DISTRACTOR_BASE, MAIN_TASKS

    with gzip.open(PAPER / "04_cliport_test.jsonl.gz", "rt") as f:
        records = [json.loads(line) for line in f]
    plan = json.loads((PAPER / "04_preregistration.json").read_text())["plan"]
    one, two, three = c.cliport_claims(records, MAIN_TASKS, DISTRACTOR_BASE,
                                       {t: v["pick"] for t, v in plan["temperatures"].items()})
    assert one.verdict == "does not hold"
    assert two.verdict == "partly holds"  # pick: +0.0002 ± 0.0005 (p 0.71); both heads: −0.004, p 0.028
    assert "ua_pick_cal − ua_pick_T1 = +0.0002 ± 0.0005" in two.evidence and "p = 0.0279" in two.evidence
    assert three.verdict == "partly holds"  # the kits, not the pyramid
