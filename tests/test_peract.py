"""The PerAct-style voxel head: shapes and errors, the policy's head-by-head decoding, the keyframe
demonstrations (1 cm clouds, PerAct's SE(3) augmentation) and a mini pre-training run.

Demonstrations are written under ``tmp_path`` (``UANB_DEMO_CACHE``): 3 train and 2 validation
episodes of reach_target and slide_block_to_color_target (a few seconds on one core).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from uanb.evaluate import Decoder, greedy, sparse, ua  # noqa: E402
from uanb.heads.cliport import state_dict_sha256  # noqa: E402
from uanb.heads.peract import (  # noqa: E402
    GRIDS,
    HEADS,
    PROPRIO,
    PerActHead,
    PerActPolicy,
    keyframe_targets,
    proprio_of,
    split_heads,
)
from uanb.modes import PERACT_STUDY  # noqa: E402
from uanb.sim.rlbench.cameras import PointCloud  # noqa: E402
from uanb.sim.rlbench.geometry import BOUNDS, VOXEL_SIZE, in_workspace, voxel_to_world  # noqa: E402
from uanb.sim.rlbench.keyframe import Keyframe  # noqa: E402
from uanb.sim.rlbench.voxels import voxelise  # noqa: E402
from uanb.train import demos as demo_io  # noqa: E402
from uanb.train import keyframes, peract  # noqa: E402

TASKS = ("reach_target", "slide_block_to_color_target")
QUICK_TASKS = tuple(PERACT_STUDY["quick"]["tasks"])  # the runners' quick mode: a subset of TASKS
#: fp32, so the mini head runs as fast on a CPU without native bf16 kernels as on one with them
MINI = peract.PerActTrainConfig(tasks=TASKS, demos_per_task=3, val_demos_per_task=2, steps=6, batch=2,
                                warmup=2, eval_every=3, lr=1e-3, checkpoint_seconds=1e9, bf16=False)


pytestmark = pytest.mark.usefixtures("one_thread_and_tmp_demo_cache")


@pytest.fixture(scope="module")
def train_data():
    data, records = peract.load_keyframes(MINI, "train", progress=False)
    return data


@pytest.fixture(scope="module")
def mini_run(tmp_path_factory):
    lines: list[str] = []
    result = peract.train(MINI, tmp_path_factory.mktemp("run"), progress=False, log=lines.append)
    return result, lines


def _inputs(batch: int = 1, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = torch.from_numpy(rng.uniform(0, 1, (batch, 10, 50, 50, 50)).astype(np.float32))
    return x, torch.zeros(batch, PROPRIO), ["reach the red target"] * batch


# ---------------------------------------------------------------- the head


def test_head_outputs_one_logit_per_voxel_and_the_five_small_heads():
    head = PerActHead(vocabulary=["reach", "the", "red", "target"]).eval()
    with torch.no_grad():
        out = head(*_inputs(2))
    assert out["translation"].shape == (2, 50, 50, 50)
    assert out["rotation"].shape == (2, 3, 72)
    assert out["gripper"].shape == (2, 2) and out["collision"].shape == (2, 2)
    named = split_heads({k: v[0] for k, v in out.items()})
    assert list(named) == list(HEADS)
    assert all(tuple(named[h].shape) == GRIDS[h].shape for h in HEADS)


def test_head_weights_follow_the_seed_and_leave_the_global_rng_alone():
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    a, b, c = PerActHead(seed=0), PerActHead(seed=0), PerActHead(seed=1)
    assert torch.equal(torch.rand(1), before)
    assert state_dict_sha256(a) == state_dict_sha256(b) != state_dict_sha256(c)
    assert state_dict_sha256(PerActHead(seed=0, depth=2)) != state_dict_sha256(a)  # architecture in the hash


def test_head_parameters_fit_the_families_checkpoint_budget():
    params = sum(p.numel() for p in PerActHead().parameters())
    assert params * 4 < 8e6, f"{params} float32 parameters exceed the PerAct-style family's 8 MB"


def test_head_refuses_inputs_of_the_wrong_shape():
    head = PerActHead()
    x, p, t = _inputs(1)
    with pytest.raises(ValueError, match=r"expected a \(B, 10, 50, 50, 50\)"):
        head(x[:, :, :40], p, t)
    with pytest.raises(ValueError, match="proprio must be"):
        head(x, torch.zeros(1, 3), t)
    with pytest.raises(ValueError, match="must be a multiple of the patch size"):
        PerActHead(voxels=48)


def test_keyframe_targets_name_the_voxel_bins_and_states_of_a_keyframe():
    kf = Keyframe((0.51, -0.03, 0.105), (36, 0, 40), gripper_open=False, avoid_collisions=True)
    t = keyframe_targets(kf)
    assert np.unravel_index(t["translation"], (50, 50, 50)) == (25, 23, 5)
    assert (t["rot_x"], t["rot_y"], t["rot_z"], t["gripper"], t["collision"]) == (36, 0, 40, 0, 1)


# ---------------------------------------------------------------- the policy


@pytest.fixture(scope="module")
def env_and_obs():
    import uanb.sim.rlbench as rlb

    env = rlb.make("reach_target")
    obs, _ = env.reset(seed=rlb.seeds("validation", 1)[0])
    yield env, obs
    env.close()


def test_policy_decodes_the_six_heads_in_order_into_a_keyframe(env_and_obs):
    env, obs = env_and_obs
    policy = PerActPolicy(PerActHead(seed=3))
    decoder = Decoder(greedy())
    action = policy.act(obs, decoder, env)
    assert isinstance(action, Keyframe)
    assert [c.head for c in decoder.choices] == list(HEADS)
    logits = policy.logits(obs, env.steps)
    ijk = np.unravel_index(int(np.argmax(logits["translation"])), (50, 50, 50))
    np.testing.assert_allclose(action.position, voxel_to_world(np.array(ijk)))
    assert action.rotation == tuple(int(np.argmax(logits[h])) for h in ("rot_x", "rot_y", "rot_z"))
    assert action.gripper_open == bool(np.argmax(logits["gripper"]) == 1)
    assert in_workspace(np.array(action.position))


def test_policy_memo_reuses_the_same_read_only_logits_within_a_seed(env_and_obs):
    env, obs = env_and_obs
    policy = PerActPolicy(PerActHead(seed=3))
    policy.begin_episode("reach_target", 1)
    a = policy.logits(obs, 0)
    assert policy.logits(obs, 0)["translation"] is a["translation"]
    assert not a["translation"].flags.writeable
    assert policy.logits(obs, 1)["translation"] is not a["translation"]  # the keyframe index is an input
    policy.begin_episode("reach_target", 2)
    assert policy.logits(obs, 0)["translation"] is not a["translation"]
    fresh = PerActPolicy(PerActHead(seed=3), memo=False).logits(obs, 0)
    np.testing.assert_array_equal(fresh["translation"], a["translation"])


def test_ua_methods_move_only_the_translation_and_calibration_scores_the_experts_cells(env_and_obs):
    env, obs = env_and_obs
    policy = PerActPolicy(PerActHead(seed=3))
    for method in (ua(0.05, calibrated=False, heads=("translation",)),
                   sparse(0.05, calibrated=False, heads=("translation",), search_size=10, search_step=1)):
        d = Decoder(method)
        policy.act(obs, d, env)
        assert all(c.index == c.greedy_index for c in d.choices if c.head != "translation")
    expert = env.oracle_action()
    cal = policy.calibration_logits(obs, expert, env)
    assert list(cal) == list(HEADS)
    assert {h: cal[h][1] for h in HEADS} == keyframe_targets(expert)


# ---------------------------------------------------------------- keyframe demonstrations


def test_keyframe_sets_are_cached_under_the_rlbench_simulator_version(train_data):
    from uanb.sim.rlbench.physics import RLBENCH_SIM_VERSION

    path = demo_io.path_of(demo_io.DemoSet("reach_target", "train", 3))
    assert path.parent.name == RLBENCH_SIM_VERSION and path.is_file()
    assert train_data.tasks() == sorted(TASKS)
    assert len(train_data) == len(train_data.rows["position"]) == len(train_data.offset) - 1
    assert set(train_data.rows["step"][train_data.rows["task"] == "reach_target"]) == {0}


def test_the_weighted_1cm_cloud_gives_the_2cm_grid_of_the_raw_cloud(env_and_obs):
    _, obs = env_and_obs
    cloud = PointCloud(obs["point_cloud"], obs["point_colors"])
    direct = voxelise(cloud)
    fine = voxelise(cloud, keyframes.FINE_VOXELS)
    via = keyframes.voxel_grid(fine.points.astype(np.float16).astype(np.float32), fine.rgb,
                               fine.counts.astype(float))
    np.testing.assert_array_equal(via.index, direct.index)
    # a point on a 2 cm boundary can fall on either side at float32 rounding: a few voxels differ by one
    assert via.counts.sum() == direct.counts.sum() and np.mean(via.counts != direct.counts) < 0.01
    assert np.median(np.abs(via.points - direct.points)) < 5e-4  # float16 storage (m)
    assert np.abs(via.rgb.astype(int) - direct.rgb.astype(int)).max() <= 1
    with pytest.raises(ValueError, match="weights must be"):
        voxelise(cloud, weights=-np.ones(len(cloud.points)))


def test_augmentation_moves_cloud_and_keyframe_by_one_rigid_motion(train_data):
    rng = np.random.default_rng(0)
    pts, rgb, cnt = train_data.cloud(0)
    pos, rot = train_data.rows["position"][0], train_data.rows["rotation"][0]
    near = np.sort(np.linalg.norm(pts - pos, axis=1))[:20]
    for _ in range(5):
        p2, c2, n2, pos2, rot2 = keyframes.augment(pts, rgb, cnt, pos, rot, rng)
        assert np.all(in_workspace(p2)) and in_workspace(pos2)
        # distances from the keyframe to the cloud's nearest points are unchanged (up to float32)
        np.testing.assert_allclose(np.sort(np.linalg.norm(p2 - pos2, axis=1))[:20], near, atol=1e-4)
    # pointing down, yaw 20°: Euler (180°, 0°, 20°) → bins (0, 36, 40); a 45° yaw adds 9 bins
    assert tuple(keyframes.transform_rotation(np.array([0, 36, 40]), 0.0)) == (0, 36, 40)
    assert tuple(keyframes.transform_rotation(np.array([0, 36, 40]), 45.0)) == (0, 36, 49)
    # the experts' Euler triplets are scipy's own (|pitch| ≤ 90°), so a zero yaw keeps every label
    for bins in train_data.rows["rotation"]:
        assert tuple(keyframes.transform_rotation(bins, 0.0)) == tuple(bins)
    yaw, shift = keyframes.draw_transform(rng, np.array([0.5, 0.0, 0.3]))
    assert abs(yaw) <= keyframes.MAX_YAW and np.all(np.abs(shift) <= keyframes.MAX_SHIFT)


def test_augmentation_keeps_the_table_in_the_workspace(train_data):
    """The kit's cube starts at the table: a shift never moves the scene down, so the table and
    the objects on it stay in view (only the yaw's corners leave the cube)."""
    rng = np.random.default_rng(1)
    for i in range(min(len(train_data), 40)):
        pts, rgb, cnt = train_data.cloud(i)
        yaw, shift = keyframes.draw_transform(rng, train_data.rows["position"][i])
        assert 0.0 <= shift[2] <= keyframes.MAX_SHIFT
        p2, *_ = keyframes.augment(pts, rgb, cnt, train_data.rows["position"][i], train_data.rows["rotation"][i], rng)
        assert len(p2) > 0.5 * len(pts)


def test_batches_hold_the_targets_of_their_rows_without_augmentation(train_data):
    batch = keyframes.make_batch(train_data, [0, 1], None)
    assert batch["voxels"].shape == (2, 10, 50, 50, 50) and batch["proprio"].shape == (2, PROPRIO)
    for b, i in enumerate([0, 1]):
        ijk = np.unravel_index(batch["translation"][b], (50, 50, 50))
        np.testing.assert_allclose(voxel_to_world(np.array(ijk)), train_data.rows["position"][i],
                                   atol=VOXEL_SIZE / 2 + 1e-6)
        assert batch["voxels"][b, 6].sum() > 100  # occupied voxels
    assert np.all(batch["voxels"][:, 7:] >= 0) and BOUNDS.shape == (3, 2)


# ---------------------------------------------------------------- pre-training


def test_mini_pretraining_lowers_the_loss_and_exports_a_loadable_head(mini_run, train_data, tmp_path):
    result, lines = mini_run
    before = peract.evaluate_loss(peract.head_for(MINI, result.head.vocabulary), train_data, bf16=False)
    after = peract.evaluate_loss(result.head, train_data, bf16=False)
    assert after["total"] < before["total"], (before, after)
    assert [p["step"] for p in result.loop.curve] == [3, 6]
    assert {"val_translation", "val_rotation", "val_gripper", "val_collision"} <= set(result.loop.curve[0])
    assert "reach" in result.head.vocabulary and "slide" in result.head.vocabulary
    pt = peract.export(result, "peract-mini", out_dir=tmp_path)
    from uanb.heads.pretrained import load_peract, peract_policy

    loaded = load_peract("peract-mini", tmp_path)
    assert state_dict_sha256(loaded) == state_dict_sha256(result.head)
    assert loaded.vocabulary == result.head.vocabulary
    meta = json.loads((tmp_path / "peract-mini.json").read_text())
    assert meta["config"] == MINI.to_dict() and meta["best_step"] in (3, 6)
    assert meta["parameters"] == sum(p.numel() for p in loaded.parameters())
    data = pt.read_bytes()
    pt.write_bytes(data[:-1] + bytes([data[-1] ^ 0xFF]))
    with pytest.raises(ValueError, match="does not match its provenance"):
        load_peract("peract-mini", tmp_path)
    with pytest.raises(FileNotFoundError, match="make pretrain"):
        load_peract("peract-absent", tmp_path)
    with pytest.raises(FileNotFoundError, match="make pretrain"):
        peract_policy("peract-absent")


def test_peract_config_refuses_unknown_tasks_and_round_trips():
    with pytest.raises(ValueError, match="not RLBench-style tasks"):
        peract.PerActTrainConfig(tasks=("stack-block-pyramid-seq-seen-colors",))
    cfg = dataclasses.replace(MINI, architecture=(("depth", 2),))
    assert peract.PerActTrainConfig.from_dict(cfg.to_dict()) == cfg
    assert peract.head_for(cfg, []).depth == 2


# ---------------------------------------------------------------- the study's configuration


def test_study_variants_are_the_papers_sparse_search_the_exact_sum_and_the_authors_division():
    from uanb.studies.keyframe import peract as st

    assert [m.name for m in st.PERACT.final_methods({v.name: 5.0 for v in st.VARIANTS})] == [
        "greedy", "sparse_T1", "sparse_cal", "exact_T1", "exact_cal", "authors_division"]
    cal = st.ua_method("sparse_cal", 5.0)
    assert (cal.selector, cal.temperature, cal.heads, cal.tau) == ("sparse", "fitted", ("translation",), 0.05)
    assert cal.sparse == {"alpha": None, "k": 4000, "search_size": 10, "search_step": 1}  # D = 20 cm, 2 cm stride
    assert st.ua_method("sparse_T1", 3.0).temperature == "one"
    exact = st.ua_method("exact_cal", 4.0)
    assert (exact.selector, exact.metric, exact.tau) == ("ua", "l2", 0.04)
    authors = st.ua_method("authors_division", 5.0)
    assert authors.divides_probabilities and authors.selector == "sparse"
    assert st.PERACT.shared_temperature and st.PERACT.metric == "success"
    assert "reach_target" in st.SEPARATE_TASKS and "reach_target" not in st.PAPER_TASKS
    assert set(st.PAPER_TASKS) | set(st.SEPARATE_TASKS) == set(st.TASKS)


def test_a_shared_temperature_reports_each_heads_own_nll():
    from uanb.calibration import PolicyCalibration

    rng = np.random.default_rng(0)
    z1, z2 = 4 * rng.standard_normal((40, 30)), 4 * rng.standard_normal((40, 5))
    t1, t2 = z1.argmax(1), rng.integers(0, 5, 40)  # head 1 right and over-confident, head 2 noise
    cal = PolicyCalibration("h", "t", 40, shared=True).fit({"a": (z1, t1), "b": (z2, t2)})
    assert cal.temperature("a") == cal.temperature("b")
    assert set(cal.diagnostics_) == {"shared", "a", "b"}
    total = cal.diagnostics_["a"]["nll_after"] + cal.diagnostics_["b"]["nll_after"]
    assert total == pytest.approx(cal.diagnostics_["shared"]["nll_after"], rel=1e-6)  # the sum it minimised


def test_expert_diagnostics_compare_each_keyframe_with_the_experts_and_change_nothing(env_and_obs):
    """The diagnostics ask the oracle for its next keyframe; the episode (actions, motions, success)
    is the same with and without them, and the compact record keeps the errors."""
    from uanb.evaluate.policy import run_episode
    from uanb.evaluate.records import compact, expand

    env, _ = env_and_obs
    seed = 11_000 + 3
    head = PerActHead(seed=5)
    runs = [run_episode(env, PerActPolicy(head, expert_diagnostics=flag), greedy(), {}, "reach_target", seed)
            for flag in (True, False)]
    strip = [[{k: v for k, v in s.items() if k != "diagnostics"} for s in r["step_records"]] for r in runs]
    assert strip[0] == strip[1] and runs[0]["success"] == runs[1]["success"]
    diag = runs[0]["step_records"][0]["diagnostics"]
    assert set(diag) == {"translation_error_m", "rotation_error_bins", "gripper_match", "collision_match"}
    assert diag["translation_error_m"] >= 0 and 0 <= diag["rotation_error_bins"] <= 36
    assert runs[0]["step_records"][0]["outcome"] in ("reached", "blocked", "unreachable", "timeout")
    back = expand(json.loads(json.dumps(compact(runs[0]))))
    assert back["step_records"][0]["diagnostics"]["rotation_error_bins"] == diag["rotation_error_bins"]
    assert back["step_records"][0]["diagnostics"]["translation_error_m"] == pytest.approx(
        diag["translation_error_m"], rel=1e-5)


# ---------------------------------------------------------------- the study's analyses


def _record(task, method, seed, success, steps):
    return {"task": task, "method": method, "seed": seed, "success": success, "reward": float(success),
            "step_records": steps}


def _step(outcome="reached", err=0.0, rot=0, grip=True, coll=True, index=(10, 10, 10), greedy=(10, 10, 10),
          entropy=1.0):
    return {"outcome": outcome, "diagnostics": {"translation_error_m": err, "rotation_error_bins": rot,
                                                "gripper_match": grip, "collision_match": coll},
            "heads": [{"head": "translation", "index": list(index), "greedy_index": list(greedy),
                       "entropy": entropy}]}


def test_the_first_wrong_keyframe_of_a_failed_episode_is_named_by_its_kind():
    from uanb.studies.keyframe import analysis as pa

    records = [
        _record("t", "greedy", 1, False, [_step(), _step(err=0.08), _step(rot=5)]),
        _record("t", "greedy", 2, False, [_step(rot=3), _step(outcome="blocked")]),
        _record("t", "greedy", 3, False, [_step(outcome="unreachable", err=0.3)]),
        _record("t", "greedy", 4, False, [_step(grip=False)]),
        _record("t", "greedy", 5, False, [_step(err=0.02)]),  # within the voxel tolerance
        _record("t", "greedy", 6, True, [_step(err=0.5)]),  # successes are not failures
    ]
    rows = {r["seed"]: r for r in pa.failed_keyframes(records)}
    assert (rows[1]["keyframe"], rows[1]["kind"], rows[1]["translation_error_m"]) == (1, "translation", 0.08)
    assert (rows[2]["keyframe"], rows[2]["kind"]) == (0, "rotation")
    assert rows[3]["kind"] == "motion" and rows[4]["kind"] == "gripper"
    assert (rows[5]["keyframe"], rows[5]["kind"]) == (None, "no keyframe off") and 6 not in rows
    table = pa.failure_table(records)[0]
    assert (table["episodes"], table["failures"], table["translation"], table["motion"]) == (6, 5, 1, 1)


def test_translation_shift_and_entropy_against_gain():
    from uanb.studies.keyframe import analysis as pa

    records = []
    for k, task in enumerate(("a", "b", "c", "d")):
        for seed in range(4):
            records.append(_record(task, "greedy", seed, seed < 2, [_step(entropy=1.0 + k)]))
            records.append(_record(task, "ua", seed, seed < 2 + (k >= 2), [_step(index=(10, 12, 10))]))
    shift = pa.translation_shift(records)
    np.testing.assert_allclose(shift[("a", "ua")], [0.04] * 4)
    np.testing.assert_allclose(shift[("a", "greedy")], [0.0] * 4)
    out = pa.entropy_against_gain(records, ("a", "b", "c", "d"), "ua", n_resamples=50)
    assert [r["max_entropy"] for r in out["rows"]] == [1.0, 2.0, 3.0, 4.0]
    assert [r["gain"] for r in out["rows"]] == [0.0, 0.0, 0.25, 0.25]
    assert out["spearman"]["rho"] > 0.8


def test_training_resumes_bit_for_bit_from_the_committed_resume_parts(mini_run, tmp_path):
    """Stopped after 4 steps (past the first evaluation), the run's state is written in parts under
    10 MB each; a fresh run directory resumed from those parts alone ends with the uninterrupted
    run's weights, and the parts are deleted once training ends."""
    import shutil

    from uanb.train.loop import RESUME_PARTS

    result, _ = mini_run
    resume = tmp_path / "resume"
    for _ in range(4):
        peract.train(MINI, tmp_path / "a", progress=False, log=lambda _: None, stop_after_seconds=0,
                     resume_dir=resume)
    assert sorted(p.stem for p in resume.glob("*.pt")) == sorted(RESUME_PARTS)
    assert all(p.stat().st_size < 10e6 for p in resume.glob("*.pt"))
    shutil.rmtree(tmp_path / "a")
    lines: list[str] = []
    done = peract.train(MINI, tmp_path / "b", progress=False, log=lines.append, resume_dir=resume)
    assert any("reading the resume state" in line for line in lines)
    assert any("resumed at step 4" in line for line in lines)
    assert state_dict_sha256(done.head) == state_dict_sha256(result.head)
    assert not list(resume.glob("*.pt"))


def test_the_real_policy_check_counts_tasks_above_the_bar_and_below_the_expert():
    from uanb.studies.keyframe import analysis as pa

    tasks = [f"t{k}" for k in range(7)]
    greedy_records = [_record(t, "greedy", s, s < (10 + 5 * k), []) for k, t in enumerate(tasks) for s in range(50)]
    expert = [{"task": t, "episodes": 50, "discarded": 0} for t in tasks]
    out = pa.real_policy_check(greedy_records, expert, tasks)
    assert [r["success"] for r in out["rows"]] == [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
    assert out["verdict"] == "real" and len(out["passing"]) == 7
    out = pa.real_policy_check(greedy_records, expert, tasks[:5])  # five of PerAct's tasks only
    assert out["verdict"] == "weak" and out["weak_tasks"] == tasks[:5]
    worse = [{"task": t, "episodes": 50, "discarded": 45} for t in tasks]  # the expert at 0.1: not below it
    assert pa.real_policy_check(greedy_records, worse, tasks)["passing"] == []


@pytest.mark.slow
def test_the_quick_study_runs_every_stage_on_a_mini_head(mini_run, tmp_path, capsys):
    """The PerAct-style runner end to end in quick mode (the quick study's tasks, a seed or two each) on the mini
    head: shared temperatures, greedy and the expert, the τ sweep, the size study, the committed
    files, and the test stage's compact records with the expert diagnostics."""
    from uanb.evaluate.records import read_compact
    from uanb.studies.keyframe import peract_run

    result, _ = mini_run
    peract.export(result, "peract-mini", out_dir=tmp_path / "weights")
    run_dir = tmp_path / "run"
    peract_run.run("quick", run_dir, workers=1, weights=str(tmp_path / "weights" / "peract-mini"))
    fits = json.loads((run_dir / "records" / "05_calibration.json").read_text())
    assert {f["task"] for f in fits.values()} == set(QUICK_TASKS)
    assert all(len(set(f["temperatures"].values())) == 1 and f["shared"] for f in fits.values())
    records = read_compact(run_dir / "records" / "05_peract_test.jsonl.gz")
    assert {r["method"] for r in records} == {"greedy", "sparse_T1", "sparse_cal", "exact_T1", "exact_cal",
                                              "authors_division"}
    assert {r["task"] for r in records} == set(QUICK_TASKS) and all(r["seed"] >= 12_000 for r in records)
    assert "translation_error_m" in records[0]["step_records"][0]["diagnostics"]
    study = json.loads((run_dir / "records" / "05_study.json").read_text())
    assert {r["task"] for r in study["extras"]["expert_rows"]["rows"]} == set(QUICK_TASKS)

    # on another machine: an empty run directory resumes the test stage from the committed files
    committed = (run_dir / "records" / "05_peract_test.jsonl.gz").read_bytes()
    capsys.readouterr()
    moved = tmp_path / "moved"
    peract_run.run("quick", moved, workers=1, weights=str(tmp_path / "weights" / "peract-mini"), stage="test",
                   records_dir=run_dir / "records")
    assert json.loads((moved / "taus.json").read_text())["chosen"] == study["taus"]["chosen"]
    from uanb.evaluate.records import write_compact
    from uanb.evaluate.store import EpisodeStore

    restored = EpisodeStore(moved / "test.jsonl").records()
    assert len(restored) == len(records)
    assert write_compact(tmp_path / "again.jsonl.gz", restored).read_bytes() == committed  # recompacts bit for bit
    from uanb.modes import PERACT_STUDY
    from uanb.studies.committed import restore_run_state
    from uanb.studies.keyframe.peract import PerActStudy
    from uanb.studies.keyframe.run import EXPORTED_SETTINGS

    other = {**{k: PERACT_STUDY["quick"][k] for k in EXPORTED_SETTINGS}, "taus_cm": [2, 5]}
    fresh = PerActStudy(tmp_path / "other", weights=str(tmp_path / "weights" / "peract-mini"))
    with pytest.raises(ValueError, match="nothing is restored"):
        restore_run_state(fresh, run_dir / "records", "05", other, list(QUICK_TASKS))
    assert not (tmp_path / "other" / "taus.json").exists()
    said = capsys.readouterr().out
    assert "restored from the committed files" in said and f"{len(records)} test episodes" in said
    assert "already complete, resuming" in said

    # the mini head fails every validation episode: no task reaches the weak bar, so there is no
    # test to pre-register (a real head's check is recorded in its pre-registration's choices)
    with pytest.raises(ValueError, match="the head is no policy"):
        peract_run.run("quick", run_dir, workers=1, weights=str(tmp_path / "weights" / "peract-mini"),
                       stage="preregister", preregistration=tmp_path / "pre.json")
    assert not (tmp_path / "pre.json").exists()


def test_proprioception_is_the_gripper_state_and_a_one_hot_keyframe_index():
    p = proprio_of(True, 1)
    assert p.shape == (PROPRIO,) == (26,) and p[0] == 1.0 and p[2] == 1.0 and p.sum() == 2.0
    assert proprio_of(False, 0)[1] == 1.0 and proprio_of(False, 99)[-1] == 1.0  # past the end: the last slot


def test_the_studys_environments_observe_the_voxels_and_skip_the_views():
    import pickle

    import uanb.sim.rlbench as rlb
    from uanb.studies.keyframe.peract import PERACT

    factory = pickle.loads(pickle.dumps(PERACT.env_factory))  # workers receive it pickled
    lean, full = factory("reach_target"), rlb.make("reach_target")
    try:
        seed = rlb.seeds("validation", 1)[0]
        a, _ = lean.reset(seed=seed)
        b, _ = full.reset(seed=seed)
        assert "views" not in a and "views" in b
        for key in ("index", "rgb", "points", "counts"):
            np.testing.assert_array_equal(getattr(a["voxels"], key), getattr(b["voxels"], key))
    finally:
        lean.close(), full.close()


def test_diagnostics_survive_an_expert_with_no_keyframe_from_the_state_reached(env_and_obs):
    """A knocked-off object can send the expert's plan outside the workspace: the step is
    recorded without the comparison instead of ending the episode."""
    env, obs = env_and_obs
    policy = PerActPolicy(PerActHead(seed=3))
    action = policy.act(obs, Decoder(greedy()), env)

    class LostExpert:
        def oracle_action(self):
            return Keyframe((-0.06, 0.05, 0.16), (0, 36, 0), True, False)

    try:
        Keyframe.parse(LostExpert().oracle_action())
        outside_is_refused = False
    except ValueError:
        outside_is_refused = True
    assert outside_is_refused
    assert policy.diagnose(obs, action, LostExpert()) == {"expert_valid": False}
    from uanb.studies.keyframe.analysis import keyframe_fault

    assert keyframe_fault({"outcome": "reached", "diagnostics": {"expert_valid": False}}) is None


def test_the_claims_are_decided_by_the_stated_rules():
    from uanb.studies.keyframe import analysis as pa

    def pair(m, b, d, p):
        return {"method": m, "baseline": b, "seeds": 100, "diff": d, "diff_se": 0.01, "p": p}

    temps = {t: {"translation": v} for t, v in (("a", 2.0), ("b", 3.0), ("c", 0.8))}
    held = []
    ece = (("a", (0.3, 0.4), (0.1, 0.2)), ("b", (0.3, 0.4), (0.25, 0.35)), ("c", (0.1, 0.2), (0.0, 0.1)))
    for t, before, after in ece:
        held += [{"task": t, "head": "translation", "temperature": "T=1", "ece_neighbourhood": sum(before) / 2,
                  "ece_neighbourhood_ci": before},
                 {"task": t, "head": "translation", "temperature": "fitted", "ece_neighbourhood": sum(after) / 2,
                  "ece_neighbourhood_ci": after}]
    claim5 = {"rows": [{}, {}, {}], "spearman": {"rho": 0.5, "ci_low": -0.2, "ci_high": 0.9}}
    paired = [pair("sparse_cal", "greedy", 0.05, 0.01), pair("sparse_T1", "greedy", 0.0, 0.9),
              pair("sparse_cal", "sparse_T1", 0.05, 0.02)]
    c = pa.claims(paired, temps, held, claim5, ["a", "b", "c"])
    assert c["1"]["verdict"] == "holds" and c["2"]["verdict"] == "holds"
    assert c["4"]["verdict"] == "does not hold" and "disjoint 95 % intervals on 1" in c["4"]["evidence"]
    assert c["5"]["verdict"] == "does not hold"
    paired[0] = pair("sparse_cal", "greedy", 0.05, 0.2)
    paired[2] = pair("sparse_cal", "sparse_T1", -0.05, 0.01)
    c = pa.claims(paired, temps, held, {"rows": [], "spearman": None}, ["a", "b", "c"])
    assert c["1"]["verdict"] == "does not hold" and c["2"]["verdict"] == "does not hold"
    assert c["5"]["verdict"] == "not measured"


def test_a_weak_head_is_tested_on_the_tasks_at_the_weak_bar_only():
    from uanb.studies.keyframe import analysis as pa

    rows = [{"task": t, "success": v} for t, v in (("a", 0.3), ("b", 0.1), ("c", 0.05))]
    assert pa.study_tasks({"verdict": "real", "rows": rows}, ["a", "b", "c"]) == ["a", "b", "c"]
    assert pa.study_tasks({"verdict": "weak", "rows": rows}, ["a", "b", "c"]) == ["a", "b"]
    with pytest.raises(ValueError, match="no policy"):
        pa.study_tasks({"verdict": "weak", "rows": rows[2:]}, ["c"])
