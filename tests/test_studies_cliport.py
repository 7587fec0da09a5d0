"""The CLIPort study's pieces: methods and τ units, the pipeline's stages on its configuration,
record summaries and analyses, calibration on real demos."""

from __future__ import annotations

import numpy as np
import pytest

from uanb.evaluate import Decoder, EpisodeStore
from uanb.sim.camera import PICK_GRID, PIXEL_SIZE, PLACE_GRID, pixel_to_world
from uanb.studies import cliport as st
from uanb.studies import pipeline
from uanb.studies.cliport import analysis


def test_tau_5_px_is_the_authors_11_by_11_window():
    method = st.ua_method("ua_pick_cal", 5)
    assert method.metric == "linf" and method.closed and method.heads == ("pick",)
    assert method.tau == pytest.approx(5 * PIXEL_SIZE)
    rng = np.random.default_rng(0)
    logits = rng.normal(size=PICK_GRID.shape).astype(np.float32)
    choice = Decoder(method, {"pick": 1.0}).choose("pick", logits, PICK_GRID)
    p = np.exp(logits - logits.max())
    p /= p.sum()
    r, c = choice.index
    box = p[max(0, r - 5):r + 6, max(0, c - 5):c + 6].sum()
    assert choice.neighbourhood_mass == pytest.approx(box, rel=1e-6)


def test_six_methods_with_the_authors_window_as_a_fixed_arm():
    methods = st.final_methods({v.name: 2 for v in st.SWEPT_VARIANTS})
    assert [m.name for m in methods] == ["greedy", "ua_pick_T1", "ua_pick_cal", "ua_both_T1", "ua_both_cal",
                                         "authors_window"]
    assert [m.temperature for m in methods[1:]] == ["one", "fitted", "one", "fitted", "fitted"]
    assert methods[3].heads == ("pick", "place") and methods[5].heads == ("pick",)
    assert methods[2].tau == pytest.approx(2 * PIXEL_SIZE)
    assert methods[5].tau == pytest.approx(5 * PIXEL_SIZE)  # fixed, whatever the sweep chose
    with pytest.raises(ValueError, match="fixed τ 5"):
        st.final_methods({**{v.name: 2 for v in st.SWEPT_VARIANTS}, "authors_window": 3})
    with pytest.raises(ValueError, match="no τ chosen"):
        st.final_methods({"ua_pick_T1": 2})
    with pytest.raises(ValueError, match="unknown variant"):
        st.ua_method("ua_everything", 5)
    assert 1 in st.TAUS_PX and 5 in st.TAUS_PX and min(st.TAUS_PX) < 2 < max(st.TAUS_PX)


def test_a_family_refuses_an_unknown_primary_variant_and_repeated_names():
    from dataclasses import replace

    with pytest.raises(ValueError, match="unknown variant"):
        replace(st.CLIPORT, primary_variant="ua_everything")
    # a fixed arm may be the primary one (RVT's own blur is) when the sweep runs it too
    with pytest.raises(ValueError, match="sweep_fixed_arms"):
        replace(st.CLIPORT, primary_variant="authors_window")
    assert replace(st.CLIPORT, primary_variant="authors_window", sweep_fixed_arms=True).primary_variant \
        == "authors_window"
    with pytest.raises(ValueError, match="repeat"):
        replace(st.CLIPORT, variants=st.VARIANTS + st.VARIANTS[:1])


def _record(task, seed, method, outcomes, rewards, offsets=None):
    steps = [{"outcome": o, "reward": r, "heads": [],
              **({"diagnostics": {"pick_offset_m": d, "target": "x"}} if offsets else {})}
             for o, r, d in zip(outcomes, rewards, offsets or [None] * len(outcomes))]
    return {"task": task, "seed": seed, "method": method, "reward": sum(rewards), "success": False,
            "step_records": steps, "config_id": "c"}


def test_failure_counts_and_offsets():
    recs = [_record("t", 1, "greedy", ["missed", "grasped target", "grasped target", "grasped distractor"],
                    [0.0, 0.0, 0.2, 0.0], [0.03, 0.001, 0.002, 0.01]),
            _record("t", 1, "ua", ["tilted", "grasped other"], [0.0, 0.0], [0.02, 0.05])]
    counts = {c["method"]: c for c in analysis.failure_counts(recs)}
    assert counts["greedy"] | {} == {"task": "t", "method": "greedy", "steps": 4, "missed": 1,
                                     "wrong object": 0, "distractor": 1, "tilted": 0, "misplaced": 1}
    assert counts["ua"]["tilted"] == 1 and counts["ua"]["wrong object"] == 1
    offsets = analysis.pick_offsets(recs)
    np.testing.assert_allclose(offsets[("t", "greedy")], [0.03, 0.001, 0.002, 0.01])


def test_completed_seeds_is_the_complete_prefix(tmp_path):
    store = EpisodeStore(tmp_path / "s.jsonl")
    recs = [_record(t, s, m, [], []) for s in (5, 6) for t in ("a", "b") for m in ("g", "u")]
    recs = [r for r in recs if not (r["seed"] == 6 and r["task"] == "b" and r["method"] == "u")]
    recs.append(_record("a", 7, "g", [], []))
    store.append(recs)
    assert pipeline.completed_seeds(store, ["a", "b"], ["g", "u"], [5, 6, 7]) == [5]
    assert pipeline.completed_seeds(store, ["a"], ["g", "u"], [5, 6, 7]) == [5, 6]
    # episodes of another head do not count
    other = EpisodeStore(tmp_path / "o.jsonl")
    other.append([{**r, "checkpoint_hash": "old" if r["seed"] == 6 else "new"} for r in recs])
    assert pipeline.completed_seeds(other, ["a"], ["g", "u"], [5, 6, 7]) == [5, 6]
    assert pipeline.completed_seeds(other, ["a"], ["g", "u"], [5, 6, 7], checkpoint_hash="new") == [5]
    assert pipeline.completed_seeds(other, ["a"], ["g", "u"], [5, 6, 7], checkpoint_hash="old") == []


@pytest.mark.parametrize("seed", [13000, 12000, 11000, 11100])
def test_sweep_refuses_seeds_outside_the_validation_range_reserved_for_sweeps(tmp_path, seed):
    with pytest.raises(ValueError, match="reserved for sweeps"):
        pipeline.sweep(st.CLIPORT, lambda: None, ["stack-block-pyramid-seq-seen-colors"], [seed], {},
                       tmp_path / "s.jsonl")


def test_the_test_stage_refuses_test_seeds_without_a_committed_pre_registration(tmp_path):
    from uanb.studies.preregistration import PreregistrationError

    study = st.CLIPortStudy(tmp_path, progress=False)
    with pytest.raises(PreregistrationError, match="no pre-registration"):
        study.test(["stack-block-pyramid-seq-seen-colors"], 1, {v.name: 2.0 for v in st.SWEPT_VARIANTS},
                   {"stack-block-pyramid-seq-seen-colors": {"pick": 1.0, "place": 1.0}}, split="test",
                   preregistration=tmp_path / "missing.json")
    assert not (tmp_path / "test.jsonl").exists()  # nothing ran


def _counting(monkeypatch, module, name):
    """Replace ``module.name`` by a wrapper that records each call's arguments and calls the original."""
    calls, real = [], getattr(module, name)

    def wrapper(*args, **kwargs):
        calls.append((args, kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapper)
    return calls


def test_calibration_on_real_demonstrations_lowers_nll_and_reports_both_events(tmp_path, monkeypatch):
    """Committed head, two calibration demonstrations of the pyramid: the fit lowers the NLL of
    both heads, and the reliability pairs cover every expert step."""
    from uanb.heads.pretrained import cliport_policy
    from uanb.sim import demos

    experts = _counting(monkeypatch, demos, "expert_episodes")
    policy = cliport_policy()
    data = pipeline.collect(policy, st.CLIPORT, "stack-block-pyramid-seq-seen-colors", 2, "calibration", tmp_path,
                            progress=False)
    assert len(experts) == 1
    assert data["pick"].logits.shape[1:] == (320, 160) and data["place"].logits.shape[1:] == (36, 320, 160)
    assert len(data["pick"].targets) == len(data["place"].targets) >= 12
    calibration = pipeline.fit(data)
    for head in ("pick", "place"):
        assert calibration.diagnostics_[head]["nll_after"] < calibration.diagnostics_[head]["nll_before"]
        assert calibration.diagnostics_[head]["rows"] == len(data[head].targets)
        assert calibration.temperature(head) != pytest.approx(1.0, abs=1e-3)
    rows, pairs = pipeline.calibration_rows("pyramid", data, calibration, st.CLIPORT)
    assert {(r["head"], r["temperature"], r["event"]) for r in rows} == {
        (h, t, e) for h in ("pick", "place") for t in ("T=1", "fitted") for e in ("exact", "neighbourhood")}
    assert all(r["n"] == len(data["pick"].targets) for r in rows)
    # cached: a second call reads the spool instead of rerunning the expert
    again = pipeline.collect(policy, st.CLIPORT, "stack-block-pyramid-seq-seen-colors", 2, "calibration", tmp_path,
                            progress=False)
    assert len(experts) == 1
    for head in ("pick", "place"):
        np.testing.assert_array_equal(again[head].targets, data[head].targets)
        np.testing.assert_array_equal(again[head].logits, data[head].logits)
    # another number of demonstrations is another spool: the expert runs again, on the same seeds
    one = pipeline.collect(policy, st.CLIPORT, "stack-block-pyramid-seq-seen-colors", 1, "calibration", tmp_path,
                           progress=False)
    assert len(experts) == 2
    np.testing.assert_array_equal(one["pick"].targets, data["pick"].first(1).targets)


def _synthetic_collect(monkeypatch):
    """Replace :func:`pipeline.collect` by small synthetic spools (two rows per demonstration, the real
    grid shapes); returns the list of (task, n_demos, split) it is asked for."""
    import zlib

    collected = []

    def fake_collect(policy, family, task, n_demos, split, run_dir, progress=True, start=0):
        collected.append((task, n_demos, split))
        rng = np.random.default_rng(zlib.crc32(f"{task}|{split}".encode()))
        demo = np.repeat(np.arange(n_demos), 2)
        out = {}
        for head, grid, dtype in (("pick", PICK_GRID, np.float32), ("place", PLACE_GRID, np.float16)):
            logits = (3.0 * rng.standard_normal((len(demo), *grid.shape))).astype(dtype)
            targets = rng.integers(0, int(np.prod(grid.shape)), len(demo))
            logits.reshape(len(demo), -1)[np.arange(0, len(demo), 2), targets[::2]] += 12  # half found
            out[head] = pipeline.HeadData(logits, targets, demo)
        return out

    # the study's stages reach these through the module that holds the Study class
    from uanb.studies.pipeline import study as study_module

    monkeypatch.setattr(study_module, "collect", fake_collect)
    monkeypatch.setattr(study_module, "spooled_seeds", lambda policy, task, split, n, run_dir: list(range(n)))
    return collected


def _stub_study(run_dir, checkpoint_hash="ab" * 32):
    """A study whose policy is a stand-in with only a checkpoint hash."""
    from types import SimpleNamespace

    study = st.CLIPortStudy(run_dir, progress=False)
    study._policy = SimpleNamespace(checkpoint_hash=checkpoint_hash)
    return study


def test_cached_temperatures_are_not_refitted_and_a_changed_argument_refits(tmp_path, monkeypatch):
    fits = _counting(monkeypatch, pipeline.study, "fit")  # the module that holds the Study class
    collected = _synthetic_collect(monkeypatch)
    study = _stub_study(tmp_path)
    task, other = "stack-block-pyramid-seq-seen-colors", "put-block-in-bowl-seen-colors"
    temps, fitted = study.temperatures_from([task], 2, 2)
    assert len(fits) == 1 and collected == [(task, 2, "calibration")]
    assert set(temps[task]) == {"pick", "place"} and temps[task]["pick"] == fitted[task]["pick"]["temperature"]
    # the same arguments again, and from a new study on the same run directory: read, not refitted
    assert study.temperatures_from([task], 2, 2) == (temps, fitted)
    fresh = _stub_study(tmp_path)
    assert fresh.temperatures_from([task], 2, 2) == (temps, fitted)
    assert len(fits) == 1 and len(collected) == 1
    # fewer demonstrations of the same pool: a new fit, on the first demonstration only
    _, first = study.temperatures_from([task], 2, 1)
    assert len(fits) == 2 and first[task]["pick"]["rows"] == 2 and fitted[task]["pick"]["rows"] == 4
    # a second task fits that task only
    study.temperatures_from([task, other], 2, 2)
    assert len(fits) == 3 and collected[-1] == (other, 2, "calibration")
    # another head's weights do not read this head's fits
    third = _stub_study(tmp_path, checkpoint_hash="cd" * 32)
    third.temperatures_from([task], 2, 2)
    assert len(fits) == 4


def test_cached_size_study_is_not_recomputed_and_changed_arguments_recompute(tmp_path, monkeypatch):
    fits = _counting(monkeypatch, pipeline.study, "fit")  # the module that holds the Study class
    collected = _synthetic_collect(monkeypatch)
    study = _stub_study(tmp_path)
    task, other = "stack-block-pyramid-seq-seen-colors", "put-block-in-bowl-seen-colors"
    rows = study.size_study([task], (1, 2), 1, subsets=1)
    assert len(fits) == 2 and collected == [(task, 2, "calibration"), (task, 1, "holdout")]
    assert {(r["n_demos"], r["head"], r["event"]) for r in rows} == {
        (n, h, e) for n in (1, 2) for h in ("pick", "place") for e in ("exact", "neighbourhood")}
    assert study.size_study([task], (1, 2), 1, subsets=1) == rows
    assert len(fits) == 2 and len(collected) == 2
    # other sizes, or other tasks, are not read from that cache; the fits themselves are
    # (calibration.json holds one per task and size)
    single = study.size_study([task], (1,), 1, subsets=1)
    assert {r["n_demos"] for r in single} == {1} and len(fits) == 2
    assert single == [r for r in rows if r["n_demos"] == 1]
    both = study.size_study([task, other], (1, 2), 1, subsets=1)
    assert len(fits) == 4 and {r["task"] for r in both} == {task, other}  # the other task's two sizes


def test_the_size_study_repeats_a_size_on_disjoint_subsets(tmp_path, monkeypatch):
    fits = _counting(monkeypatch, pipeline.study, "fit")  # the module that holds the Study class
    _synthetic_collect(monkeypatch)
    study = _stub_study(tmp_path)
    task = "stack-block-pyramid-seq-seen-colors"
    rows = study.size_study([task], (1, 3), 1)  # a pool of 3: size 1 on demos 0, 1, 2; size 3 once
    assert {(r["n_demos"], r["subset"]) for r in rows} == {(1, 0), (1, 1), (1, 2), (3, 0)}
    subset_fits = [args[0] for args, _ in fits if len(args) == 1 and "first" not in _]
    demos = sorted({tuple(np.unique(d["pick"].demo)) for d in subset_fits})
    assert demos == [(1,), (2,)]  # each extra subset is one other demonstration
    t = {(r["n_demos"], r["subset"]): r["T"] for r in rows if r["head"] == "pick" and r["event"] == "exact"}
    assert len({t[(1, 0)], t[(1, 1)], t[(1, 2)]}) == 3  # three different fits


def _step_record(action, info):
    act = {"pick": list(action["pick"]) if isinstance(action, dict) else list(action.pick),
           "place": list(action["place"]) if isinstance(action, dict) else list(action.place)}
    return {"action": act, "outcome": str(info["outcome"].value), "reward": 0.0, "heads": []}


def test_replay_reproduces_recorded_steps_and_refuses_a_diverging_record():
    from uanb import sim

    task, seed = "stack-block-pyramid-seq-seen-colors", sim.seeds("validation", 1)[0]
    steps = []
    with sim.make(task) as env:
        env.reset(seed=seed)
        for _ in range(2):
            action = env.oracle_action()
            obs, _, _, _, info = env.step(action)
            steps.append(_step_record(action, info))
        replayed = analysis.replay(env, seed, steps)
        assert np.array_equal(replayed["color"], obs["color"])
        assert np.array_equal(replayed["height"], obs["height"])
        bad = [steps[0], {**steps[1], "outcome": "grasped distractor"}]
        with pytest.raises(ValueError, match="diverged at step 1"):
            analysis.replay(env, seed, bad)


def test_distractor_step_cases_replays_a_greedy_distractor_grasp_and_lets_ua_choose():
    from uanb import sim

    task, seed = "stack-block-pyramid-seq-seen-colors-diff-sizes", sim.seeds("validation", 1)[0]
    with sim.make(task) as env:
        env.reset(seed=seed)
        centres = [np.array(env.world.xy_yaw(b)[:2]) for b in env.world.bodies.values() if b.role == "distractor"]
        cube = next(b for b in env.world.bodies.values() if b.role == "distractor")
        x, y, _ = env.world.xy_yaw(cube)
        action = {"pick": (x, y, 0.0), "place": (x, y + 0.1, 0.0)}
        _, _, _, _, info = env.step(action)
    assert info["outcome"].value == "grasped distractor"
    record = {"task": task, "seed": seed, "method": "greedy", "step_records": [_step_record(action, info)]}
    other = {**record, "method": "ua_pick_cal"}  # only greedy episodes are replayed
    policy = _counting_policy()
    rows = analysis.distractor_step_cases(policy, [record, other], {task: {"pick": 1.0, "place": 1.0}}, 5)
    assert len(rows) == 1 and policy.runs == {"pick": 1, "place": 1}  # each head once per case
    row = rows[0]
    assert (row["task"], row["seed"], row["step"]) == (task, seed, 0)
    assert row["ua_outcome"] in {o.value for o in sim.suction.Outcome}
    assert 0 < row["greedy_peak"] <= row["greedy_box_mass"] <= 1
    for name in ("greedy", "ua"):  # each pick's distance from the nearest distractor centre
        xy = np.array(pixel_to_world(*row[name]))
        assert row[f"{name}_distractor_m"] == pytest.approx(min(np.linalg.norm(c - xy) for c in centres))



def _counting_policy():
    """A CLIPort policy (untrained head) that counts how often each head runs."""
    from uanb.heads.cliport import CLIPortHead, CLIPortPolicy

    class Counting(CLIPortPolicy):
        runs = {"pick": 0, "place": 0}

        def pick_logits(self, obs):
            self.runs["pick"] += 1
            return super().pick_logits(obs)

        def place_logits(self, obs, pick_rc):
            self.runs["place"] += 1
            return super().place_logits(obs, pick_rc)

    return Counting(CLIPortHead(seed=0))


@pytest.mark.parametrize("execute", ["ua", "greedy"])
def test_qualitative_step_runs_each_head_once_and_shows_the_maps_the_choices_were_made_on(execute):
    from uanb import sim
    from uanb.calibration import apply_temperature

    policy = _counting_policy()
    task, seed = "stack-block-pyramid-seq-seen-colors", sim.seeds("validation", 1)[0]
    temps = {"pick": 2.0, "place": 0.5}
    case = analysis.qualitative_step(policy, task, seed, temps, 5, "ua_both_cal", execute)
    assert policy.runs == {"pick": 1, "place": 1}
    with sim.make(task) as env:
        obs, _ = env.reset(seed=seed)
    method = st.ua_method("ua_both_cal", 5)
    ua_pick = Decoder(method, temps).choose("pick", policy.pick_logits(obs), PICK_GRID)
    np.testing.assert_array_equal(case["pick_probs"], apply_temperature(policy.pick_logits(obs), 2.0, 2))
    assert case["ua_pick"] == ua_pick.index and case["greedy_pick"] == ua_pick.greedy_index
    executed = ua_pick.index if execute == "ua" else ua_pick.greedy_index
    place = apply_temperature(policy.place_logits(obs, executed), 0.5, 3)
    np.testing.assert_array_equal(case["place_probs"], place[int(case["rotation_deg"] // 10)])


def _box_mass_reference(p, rc, tau_px):
    """The study's former slice: rows/columns within int(τ) px of ``rc``, clipped at the edges."""
    r, c, k = int(rc[0]), int(rc[1]), int(tau_px)
    return float(p[max(0, r - k):r + k + 1, max(0, c - k):c + k + 1].sum(dtype=np.float64))


def _nll_reference(d, temperature):
    """The study's former held-out NLL: float64 logsumexp row by row."""
    from scipy.special import logsumexp

    total = 0.0
    for i in range(len(d.targets)):
        z = np.asarray(d.logits[i], dtype=np.float64).reshape(-1) / temperature
        total += float(logsumexp(z) - z[int(d.targets[i])])
    return total / len(d.targets)


def test_box_mass_is_the_closed_linf_box_clipped_at_the_map_edges():
    rng = np.random.default_rng(3)
    for _ in range(40):
        logits = rng.normal(scale=rng.uniform(0.5, 8), size=PICK_GRID.shape)
        p = np.exp(logits - logits.max())
        p = (p / p.sum()).astype(np.float32)
        for rc in [(0, 0), (319, 159), (0, 159), (3, 80), (316, 2), tuple(rng.integers(0, (320, 160)))]:
            for tau in (1, 5, 5.5, 10):
                assert analysis._box_mass(p, rc, tau) == _box_mass_reference(p, rc, tau)


def test_heldout_nll_matches_a_float64_logsumexp_on_float16_and_float32_spools():
    rng = np.random.default_rng(4)
    for dtype, shape in ((np.float32, (320, 160)), (np.float16, (36, 20, 10))):
        logits = rng.normal(scale=4, size=(7, *shape)).astype(dtype)
        targets = rng.integers(0, int(np.prod(shape)), size=7)
        d = pipeline.HeadData(logits, targets, np.arange(7) // 3)
        for t in (1.0, 0.37, 2.9):
            assert pipeline.heldout_nll(d, t) == pytest.approx(_nll_reference(d, t), rel=1e-12, abs=0)


def _noisy_family(**changes):
    """The synthetic noisy expert as a second head family of the same pipeline."""
    from dataclasses import replace

    from uanb.heads.noisy_expert import make_noisy_expert

    family = replace(st.CLIPORT, name="noisy", spool_dtypes={"pick": "float32", "place": "float32"},
                     policy_factory=lambda weights, bf16: make_noisy_expert, default_weights="synthetic",
                     metric="success")
    return replace(family, **changes)


def test_the_pipeline_runs_another_head_family_through_the_same_stages(tmp_path):
    """Family-agnostic: the noisy expert's calibration goes through the CLIPort study's stages
    with its own spool dtypes, and its fits land in the same kind of store."""
    study = pipeline.Study(_noisy_family(), tmp_path, progress=False)
    temps, fits = study.temperatures(["stack-block-pyramid-seq-seen-colors"], 1)
    t = temps["stack-block-pyramid-seq-seen-colors"]
    assert 2.0 < t["pick"] < 8.0  # built with over-confidence 4
    assert study.calibration_data("stack-block-pyramid-seq-seen-colors", 1)["place"].logits.dtype == np.float32
    stored = study.calibration_store.get(study.policy.checkpoint_hash, "stack-block-pyramid-seq-seen-colors", 1)
    assert stored.temperatures_ == t and stored.seeds and fits["stack-block-pyramid-seq-seen-colors"]["pick"]["rows"]


@pytest.mark.parametrize("changes, message", [({"metric": "steps"}, "metric"),
                                               ({"spool_dtypes": {"pick": "float32"}}, "spool dtype"),
                                               ({"primary_variant": "ua_nothing"}, "unknown variant")])
def test_a_family_configuration_that_cannot_run_is_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        _noisy_family(**changes)


def test_segmentation_sees_each_object_at_its_centre():
    from uanb import sim
    from uanb.sim.camera import world_to_pixel

    with sim.make("assembling-kits-seq-seen-colors") as env:
        env.reset(seed=11500)
        seg = env.world.segmentation()
        assert seg.shape == PICK_GRID.shape and seg.dtype == np.int32
        for body in env.task.goal_objects():
            r, c = world_to_pixel(*env.world.xy_yaw(body)[:2])
            window = seg[max(0, r - 1):r + 2, max(0, c - 1):c + 2]
            assert body.id in window, body.name


def test_pick_landings_say_what_each_selector_picked():
    from uanb.heads.pretrained import cliport_policy

    rows = analysis.pick_landings(cliport_policy(), "assembling-kits-seq-seen-colors", [11501],
                                  {"pick": 1.0, "place": 1.0}, 5)
    assert [r["selector"] for r in rows] == ["greedy", "ua"]
    for r in rows:
        assert r["on"] in analysis.LANDINGS
        assert 0.0 <= r["box_goal_pixels"] <= 1.0 and 0.0 <= r["box_goal_mass"] <= 1.0
        assert 0.0 < r["box_mass"] <= 1.0 and 0.0 <= r["goal_mass"] <= 1.0
        if r["on"] == "goal object":
            assert r["box_goal_pixels"] > 0 and r["offset_mm"] < 60
    assert rows[1]["box_mass"] >= rows[0]["box_mass"] - 1e-6  # UA maximises the box mass


def test_offset_success_bins_steps_by_their_pick_offset():
    recs = [_record("t", 1, "greedy", ["grasped target"] * 4, [0.2, 0.0, 0.2, 0.0], [0.001, 0.004, 0.012, 0.05]),
            _record("t", 2, "greedy", ["grasped target"], [0.2], [0.0045])]
    rows = analysis.offset_success(recs, edges_mm=(0, 5, 10, 1e9))
    by = {(r["low_mm"]): r for r in rows}
    assert by[0.0]["steps"] == 3 and by[0.0]["success"] == pytest.approx(2 / 3)
    assert 5.0 not in by  # no step in [5, 10) mm
    assert by[10.0]["steps"] == 2 and by[10.0]["success"] == pytest.approx(0.5)
    assert by[10.0]["success_se"] == pytest.approx(0.5 / np.sqrt(2))


def test_a_compact_record_replays_through_the_policy_that_ran_it():
    """Compact records keep each step's cells, not its world action: the policy rebuilds the action."""
    from uanb import sim
    from uanb.evaluate import greedy
    from uanb.evaluate.policy import run_episode
    from uanb.evaluate.records import compact, expand
    from uanb.heads.pretrained import cliport_policy

    task, seed = "packing-seen-objects-seq", sim.seeds("validation", 1)[0]
    policy = cliport_policy(bf16=False)
    with sim.make(task) as env:
        full = run_episode(env, policy, greedy(), {}, task, seed)
        steps = expand(compact(full))["step_records"][:2]
        assert "action" not in steps[0]
        with pytest.raises(ValueError, match="no world actions"):
            analysis.replay(env, seed, steps)
        rebuilt = analysis.replay(env, seed, steps, policy)
        direct = analysis.replay(env, seed, full["step_records"][:2])
        assert np.array_equal(rebuilt["color"], direct["color"]) and np.array_equal(rebuilt["height"], direct["height"])
