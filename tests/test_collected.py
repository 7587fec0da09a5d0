"""The paper, collected (notebook 08): Table I's layout and SE, the paper's digits as printed, the
claims matrix's rules, the pre-registered percentile intervals of claim 4, the figure style and
the manifest of the paper's artifacts."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from uanb import modes
from uanb.paper import TABLE_I, TABLE_II
from uanb.plots import style
from uanb.studies import claims as rules
from uanb.studies import collected

PAPER = Path(__file__).resolve().parents[1] / "figures" / "paper"


def test_the_paper_s_table_ii_keeps_its_printed_digits_and_table_i_its_three():
    assert str(TABLE_II["packing-seen-google-objects-seq"]["greedy"]) == "0.8090 ± 0.0104"
    assert str(TABLE_II["assembling-kits-seq-seen-colors-diff-sizes"]["ua"]) == "0.5544 ± 0.0030"
    assert str(TABLE_I["CLIPort"]["greedy"]) == "0.803 ± 0.005"


def _records(task: str, method: str, successes: list[int]) -> list[dict]:
    return [{"task": task, "method": method, "seed": s, "success": bool(v), "reward": float(v), "step_records": []}
            for s, v in enumerate(successes)]


def test_table_i_averages_task_means_with_the_se_of_independent_tasks():
    recs = []
    for task, rates in (("a", (1, 0, 1, 1)), ("b", (0, 0, 1, 0))):
        for method in ("greedy", "sparse_T1", "sparse_cal"):
            recs += _records(task, method, list(rates))
    paired = [{"method": "sparse_cal", "baseline": "greedy", "diff": 0.0, "diff_se": 0.0, "p": 1.0, "seeds": 4}]
    res = collected.FamilyResults("peract", ["a", "b"], recs, {}, paired, missing_paper_tasks=["x", "y"])
    row = collected.table_i([res])[0]
    se_a, se_b = np.std([1, 0, 1, 1], ddof=1) / 2, np.std([0, 0, 1, 0], ddof=1) / 2
    assert row["ours greedy"] == f"{0.5:.3f} ± {math.sqrt(se_a ** 2 + se_b ** 2) / 2:.3f}"
    assert row["tasks"] == "2 of 4" and row["paper tasks missing"] == "x, y"
    assert row["paper UA calibrated"] == str(TABLE_I["PerAct"]["ua_calibrated"])
    assert row["primary Δ (cal. UA − greedy)"].startswith("+0.000 ± 0.000 (p = 1")


def _table(n_demos: int, rows_per_demo: int, confident: float, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = n_demos * rows_per_demo
    c = np.full(n, confident)
    return {"demo": np.repeat(np.arange(n_demos), rows_per_demo), "neighbourhood_confidence": c,
            "neighbourhood_correct": rng.random(n) < 0.5}


def test_claim_4_reads_percentile_intervals_and_flips_when_the_interval_after_falls_below():
    tasks = ["a", "b", "c"]
    over = {(t, "translation", "T=1"): _table(10, 8, 0.99, i) for i, t in enumerate(tasks)}
    good = {(t, "translation", "fitted"): _table(10, 8, 0.5, i) for i, t in enumerate(tasks)}
    bad = {(t, "translation", "fitted"): _table(10, 8, 0.98, i) for i, t in enumerate(tasks)}
    ece = collected.heldout_ece_intervals({**over, **good}, "translation")
    value, (lo, hi) = ece[("a", "T=1")]
    assert lo <= value <= hi  # a percentile interval of a nearly constant ECE holds it
    assert collected._claim_4("peract", "translation", tasks, {**over, **good}).verdict == "holds"
    assert collected._claim_4("peract", "translation", tasks, {**over, **bad}).verdict == "does not hold"


def test_the_claims_matrix_marks_a_rule_written_after_the_test_and_families_without_the_claim():
    after = rules.Verdict("4", "cliport", "holds", "x", rules.AFTER_TEST)
    before = rules.Verdict("4", "peract", "does not hold", "y", rules.BEFORE_TEST)
    only_cliport = rules.Verdict("3", "cliport", "partly holds", "z", rules.PREREGISTERED)
    res = [collected.FamilyResults("peract", [], [], {}, [], [before]),
           collected.FamilyResults("cliport", [], [], {}, [], [after, only_cliport])]
    rows = {r["claim"]: r for r in collected.claims_matrix(res)}
    assert rows["4"]["cliport"] == f"holds ({rules.AFTER_TEST})" and rows["4"]["peract"] == "does not hold"
    assert rows["3"]["peract"] == "not the paper's claim for this family"
    assert "05_*" in rows["4"]["computed in"] and "04_*" in rows["4"]["computed in"]


def test_every_method_has_one_colour_everywhere_and_an_unknown_one_is_refused():
    assert style.method_colour("sparse_cal@5") == style.method_colour("sparse_cal") == style.OKABE_ITO["blue"]
    assert style.method_colour("sparse_cal@5|n=10") == style.METHOD_COLOURS["sparse_cal"]
    with pytest.raises(ValueError, match="no colour for method 'mystery'"):
        style.method_colour("mystery")


def test_a_paper_figure_keeps_its_text_at_eight_points_or_more():
    import matplotlib

    matplotlib.use("Agg")
    from uanb.plots import paper_figures

    recs = _records("close_jar", "greedy", [1, 0]) + _records("close_jar", "sparse_T1", [0, 0]) \
        + _records("close_jar", "sparse_cal", [1, 1])
    fig = paper_figures.per_task_success(recs, ["close_jar"], ["greedy", "sparse_T1", "sparse_cal"], "PerAct")
    assert style.smallest_font_pt(fig) >= style.MIN_FONT_PT


def test_formats_are_checked_before_a_notebook_draws_anything():
    assert modes.parameter_problem("formats", ["png", "pdf"]) is None
    for bad in ([], ["gif"], "png"):
        assert "formats must be a non-empty list" in modes.parameter_problem("formats", bad)


def _indexed(folder: Path, name: str, data: bytes, commit: str = "a" * 40, mode: str = "paper") -> dict:
    (folder / name).write_bytes(data)
    return {name: {"provenance": {"commit": commit, "mode": mode}, "sha256": hashlib.sha256(data).hexdigest()}}


def test_the_manifest_check_finds_missing_changed_dirty_and_quick_files(tmp_path):
    manifest = collected.paper_manifest(["png"])
    index = {}
    for entry in manifest["artifacts"].values():
        for f in entry["files"]:
            index |= _indexed(tmp_path, f, f.encode())
    (tmp_path / "08_manifest.json").write_text(json.dumps(manifest))
    (tmp_path / "provenance.json").write_text(json.dumps(index))
    assert collected.manifest_problems(tmp_path) == []
    (tmp_path / "08_table_i.md").write_text("edited")
    index |= _indexed(tmp_path, "08_fig1_overview.png", b"x", commit="b" * 40 + "-dirty")
    index |= _indexed(tmp_path, "08_fig2_cliport_examples.png", b"y", mode="quick")
    (tmp_path / "provenance.json").write_text(json.dumps(index))
    (tmp_path / "08_fig3_peract_tasks.png").unlink()
    problems = collected.manifest_problems(tmp_path)
    assert any("08_table_i.md changed" in p for p in problems)
    assert any("08_fig1_overview.png was made from a dirty" in p for p in problems)
    assert any("08_fig2_cliport_examples.png was made in quick mode" in p for p in problems)
    assert any("08_fig3_peract_tasks.png is missing" in p for p in problems)


def test_the_pictures_use_development_seeds_only():
    with pytest.raises(ValueError, match="development seeds only"):
        collected.cliport_examples(PAPER, scenes=(("packing-seen-objects-seq", 13000),))


def test_the_committed_manifest_maps_every_paper_artifact_to_a_clean_paper_mode_file():
    assert collected.manifest_problems(PAPER) == []


@pytest.mark.slow  # reads every committed study (42 s); the tables it checks change only with a paper run
def test_every_statistic_of_every_reportable_committed_preregistration_is_reported():
    from uanb.studies import coverage

    assert {"04_preregistration.json", "05_preregistration.json", "06_preregistration.json"} <= {
        p.name for p in PAPER.glob("*_preregistration.json") if coverage.reportable(PAPER, p.name)}
    assert coverage.uncovered(PAPER) == []


def test_a_new_analysis_key_without_a_place_to_be_reported_is_refused(tmp_path):
    from uanb.studies import coverage

    body = json.loads((PAPER / "05_preregistration.json").read_text())
    body["analysis"]["claim_6"] = {"statistic": "something new"}
    (tmp_path / "05_preregistration.json").write_text(json.dumps(body))
    with pytest.raises(ValueError, match="claim_6"):
        coverage.coverage_map(tmp_path / "05_preregistration.json")
    del body["analysis"]["claim_6"]
    body["analysis"]["secondary"].append({"method": "exact_cal", "baseline": "sparse_T1", "tasks": []})
    (tmp_path / "05_preregistration.json").write_text(json.dumps(body))
    for f in ("08_preregistered_statistics.md", "05_verdicts.md", "05_heldout_calibration.md", "08_claims_matrix.md"):
        (tmp_path / f).write_text((PAPER / f).read_text())
    assert coverage.uncovered(tmp_path, ("05_preregistration.json",)) == [
        "05_preregistration.json analysis.secondary[6]: no line of 08_preregistered_statistics.md holds "
        "'| 05_preregistration.json | analysis.secondary[6] | exact_cal − sparse_T1 |'"]
