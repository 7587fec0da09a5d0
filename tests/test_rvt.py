"""The RVT-style multi-view head: shapes and errors, per-view softmax, RVT's Gaussian target, the
view batches of the keyframe demonstrations and a mini pre-training run.

Demonstrations are written under ``tmp_path`` (``UANB_DEMO_CACHE``): 3 train and 2 validation
episodes of reach_target and slide_block_to_color_target (a few seconds on one core).
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from uanb.heads.cliport import state_dict_sha256  # noqa: E402
from uanb.heads.peract import PROPRIO  # noqa: E402
from uanb.heads.rvt import VIEW_FEATURES, RVTHead, gaussian_target, translation_loss  # noqa: E402
from uanb.modes import PERACT_STUDY  # noqa: E402
from uanb.sim.rlbench import views  # noqa: E402
from uanb.train import keyframes, rvt  # noqa: E402
from uanb.train.keyframe_heads import KeyframeTrainConfig  # noqa: E402

TASKS = ("reach_target", "slide_block_to_color_target")
QUICK_TASKS = tuple(PERACT_STUDY["quick"]["tasks"])  # the runners' quick mode: a subset of TASKS
#: fp32, so the mini head runs as fast on a CPU without native bf16 kernels as on one with them
MINI = KeyframeTrainConfig(tasks=TASKS, demos_per_task=3, val_demos_per_task=2, steps=4, batch=2,
                           warmup=2, eval_every=2, lr=1e-3, checkpoint_seconds=1e9,
                           architecture=(("view_depth", 1), ("cross_depth", 1)), bf16=False)


pytestmark = pytest.mark.usefixtures("one_thread_and_tmp_demo_cache")


@pytest.fixture(scope="module")
def train_data():
    from uanb.train.keyframe_heads import load_keyframes

    return load_keyframes(MINI, "train", progress=False)[0]


def _inputs(b: int, size: int = 32):
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.uniform(0, 1, (b, 5, VIEW_FEATURES, size, size)).astype(np.float32))
    return x, torch.zeros(b, PROPRIO), ["stack the red blocks"] * b


def test_head_outputs_one_heatmap_per_view_and_the_small_heads():
    head = RVTHead(vocabulary=["stack", "the", "red", "blocks"], size=32).eval()
    with torch.no_grad():
        out = head(*_inputs(2))
    assert out["translation"].shape == (2, 5, 32, 32)
    assert out["rotation"].shape == (2, 3, 72)
    assert out["gripper"].shape == (2, 2) and out["collision"].shape == (2, 2)


def test_views_interact_only_through_the_cross_view_blocks():
    """Changing one view moves the other views' heatmaps only if a cross-view block exists."""
    x, p, t = _inputs(1)
    y = x.clone()
    y[0, 0] = torch.rand_like(y[0, 0])
    for cross, moved in ((0, False), (1, True)):
        head = RVTHead(size=32, cross_depth=cross).eval()
        with torch.no_grad():
            a, b = head(x, p, t)["translation"], head(y, p, t)["translation"]
        assert not torch.equal(a[0, 0], b[0, 0])
        assert (not torch.allclose(a[0, 1:], b[0, 1:])) == moved


def test_head_weights_follow_the_seed_and_leave_the_global_rng_alone():
    torch.manual_seed(7)
    before = torch.rand(1)
    torch.manual_seed(7)
    a, b, c = RVTHead(seed=0), RVTHead(seed=0), RVTHead(seed=1)
    assert torch.equal(torch.rand(1), before)
    assert state_dict_sha256(a) == state_dict_sha256(b) != state_dict_sha256(c)
    assert state_dict_sha256(RVTHead(seed=0, cross_depth=1)) != state_dict_sha256(a)


def test_head_parameters_fit_the_families_checkpoint_budget():
    params = sum(p.numel() for p in RVTHead().parameters())
    assert params * 4 < 8e6, f"{params} float32 parameters exceed the RVT-style family's 8 MB"


def test_head_refuses_inputs_of_the_wrong_shape():
    head = RVTHead(size=32)
    x, p, t = _inputs(1)
    with pytest.raises(ValueError, match=r"expected a \(B, 5, 7, 32, 32\)"):
        head(x[:, :4], p, t)
    with pytest.raises(ValueError, match="proprio must be"):
        head(x, torch.zeros(1, 2), t)
    with pytest.raises(ValueError, match="multiple of the patch size"):
        RVTHead(size=30)


def test_gaussian_target_is_a_normalised_bump_at_the_pixel():
    target = gaussian_target(torch.tensor([[[3.0, 5.0], [0.0, 0.0]]]), size=9, sigma=1.5)
    assert target.shape == (1, 2, 9, 9)
    np.testing.assert_allclose(target.sum((-1, -2)).numpy(), 1.0, rtol=1e-6)
    assert np.unravel_index(int(target[0, 0].argmax()), (9, 9)) == (3, 5)
    # the bump's shape: one pixel away in a row is exp(−1 / (2·1.5²)) of the peak
    ratio = float(target[0, 0, 3, 6] / target[0, 0, 3, 5])
    assert ratio == pytest.approx(np.exp(-1 / (2 * 1.5 ** 2)), rel=1e-5)
    with pytest.raises(ValueError, match="sigma"):
        gaussian_target(torch.zeros(1, 2), size=4, sigma=0.0)
    # RVT cuts the bump at 3σ: 4.5 px away is 0, 4 px away is not
    wide = gaussian_target(torch.tensor([[10.0, 10.0]]), size=21)[0]
    assert float(wide[10, 14]) > 0 and float(wide[10, 15]) == 0 and float(wide[13, 14]) == 0 and float(wide[13, 13]) > 0
    with pytest.raises(ValueError, match="outside"):
        gaussian_target(torch.tensor([[-20.0, 3.0]]), size=8)


def test_a_run_directory_holds_one_kind_of_calibration_target(tmp_path):
    from uanb.studies.pipeline import check_target_kind

    check_target_kind(tmp_path, "")  # plain heads leave no mark
    assert not (tmp_path / "calibration_target.txt").exists()
    check_target_kind(tmp_path, "gaussian")
    check_target_kind(tmp_path, "gaussian")
    with pytest.raises(ValueError, match="'gaussian' targets; this policy uses 'one_hot'"):
        check_target_kind(tmp_path, "one_hot")


def test_translation_loss_is_the_per_view_cross_entropy_averaged_over_views():
    rng = np.random.default_rng(1)
    logits = torch.from_numpy(rng.normal(size=(2, 5, 6, 6)).astype(np.float32))
    target = torch.zeros(2, 5, 6, 6)
    cells = rng.integers(0, 36, size=(2, 5))
    for b in range(2):
        for v in range(5):
            target[b, v].view(-1)[cells[b, v]] = 1.0
    want = torch.stack([torch.nn.functional.cross_entropy(logits[b].reshape(5, -1), torch.from_numpy(cells[b]))
                        for b in range(2)])
    torch.testing.assert_close(translation_loss(logits, target), want)


# ---------------------------------------------------------------- batches and pre-training


def test_view_batches_target_the_keyframes_pixels_and_augment_cloud_and_target_together(train_data):
    plain = keyframes.make_view_batch(train_data, [0, 1], None)
    assert plain["views"].shape == (2, 5, 7, 128, 128) and plain["pixels"].shape == (2, 5, 2)
    for b in range(2):
        pos = train_data.rows["position"][b]
        np.testing.assert_allclose(plain["pixels"][b], views.project(pos)[0] - 0.5, atol=1e-4)
        pts, rgb, _ = train_data.cloud(b)
        np.testing.assert_array_equal(plain["views"][b], keyframes.views_of_cloud(pts, rgb))
    # the augmented batch is the plain one after the same rigid motion of the cloud and keyframe
    moved = keyframes.make_view_batch(train_data, [0], np.random.default_rng(3))
    pts, rgb, cnt = train_data.cloud(0)
    p2, c2, _, pos2, rot2 = keyframes.augment(pts, rgb, cnt, train_data.rows["position"][0],
                                              train_data.rows["rotation"][0], np.random.default_rng(3))
    np.testing.assert_allclose(moved["pixels"][0], views.project(pos2)[0] - 0.5, atol=1e-4)
    np.testing.assert_array_equal(moved["views"][0], keyframes.views_of_cloud(p2, c2))
    assert tuple(moved["rotation"][0]) == tuple(rot2)


def test_mini_pretraining_lowers_the_loss_and_exports_the_family(train_data, tmp_path):
    from uanb.train import keyframe_heads

    result = rvt.train(MINI, tmp_path / "run", progress=False, log=lambda _: None)
    untrained = rvt.head_for(MINI, result.head.vocabulary)
    before = keyframe_heads.evaluate_loss(rvt.FAMILY, untrained, train_data, MINI)
    after = keyframe_heads.evaluate_loss(rvt.FAMILY, result.head, train_data, MINI)
    assert after["total"] < before["total"], (before, after)
    assert [p["step"] for p in result.loop.curve] == [2, 4]
    keyframe_heads.export(result, "rvt-mini", out_dir=tmp_path)
    import json

    meta = json.loads((tmp_path / "rvt-mini.json").read_text())
    assert meta["family"] == "rvt" and meta["architecture"]["cross_depth"] == 1
    assert meta["parameters"] == sum(p.numel() for p in result.head.parameters())
    from uanb.heads.pretrained import load_peract, load_rvt, rvt_policy

    assert state_dict_sha256(load_rvt("rvt-mini", tmp_path)) == state_dict_sha256(result.head)
    policy = rvt_policy(str(tmp_path / "rvt-mini"), bf16=False, calibration_target="one_hot")
    assert policy.checkpoint_hash == state_dict_sha256(result.head) and policy.calibration_target == "one_hot"
    with pytest.raises(ValueError, match="rvt-style weights, not peract-style"):
        load_peract("rvt-mini", tmp_path)


# ---------------------------------------------------------------- the policy


@pytest.fixture(scope="module")
def env_and_obs():
    import uanb.sim.rlbench as rlb

    env = rlb.make("reach_target", observe=("cloud",))
    obs, _ = env.reset(seed=rlb.seeds("validation", 1)[0])
    yield env, obs
    env.close()


def test_the_translation_space_reads_every_voxel_centre_inside_every_view():
    from uanb.heads.rvt import translation_space

    space = translation_space()
    assert space.shape == (5, 128, 128) and space.candidates.shape == (50, 50, 50)
    for v in range(5):  # no voxel centre falls outside a view; a view sees 50 × 50 distinct locations
        assert np.allclose(space.sampler.weight[v].sum(-1), 1.0)
        assert len(space.sampler.weight[v]) == 2500
    assert translation_space() is space  # built once


def test_policy_decodes_the_translation_by_rvts_recovery(env_and_obs):
    from uanb.evaluate import Decoder, gaussian, greedy
    from uanb.heads.peract import HEADS
    from uanb.heads.rvt import RVTPolicy, translation_space
    from uanb.selection import recover_point
    from uanb.sim.rlbench.geometry import in_workspace, voxel_to_world

    env, obs = env_and_obs
    policy = RVTPolicy(RVTHead(seed=3))
    decoder = Decoder(greedy())
    action = policy.act(obs, decoder, env)
    assert [c.head for c in decoder.choices] == list(HEADS)
    z = policy.logits(obs, env.steps)["translation"].astype(np.float64)
    p = np.exp(z - z.max(axis=(1, 2), keepdims=True))
    p /= p.sum(axis=(1, 2), keepdims=True)
    ijk = recover_point(p, translation_space().sampler)
    np.testing.assert_allclose(action.position, voxel_to_world(np.array(ijk)))
    assert in_workspace(np.array(action.position))
    assert policy.logits(obs, env.steps)["translation"] is policy.logits(obs, env.steps)["translation"]
    blur = Decoder(gaussian(3 * 1.0 / 128, radius=1, calibrated=False, heads=("translation",)))
    policy.act(obs, blur, env)
    assert all(c.index == c.greedy_index for c in blur.choices if c.head != "translation")


@pytest.mark.parametrize("target", ["gaussian", "one_hot"])
def test_calibration_fits_one_temperature_with_rvts_per_view_targets(target, tmp_path):
    """The engine's calibration step on two expert demonstrations: a per-view Gaussian (or one-hot)
    target for the translation, its cross-entropies averaged over the views, one T shared with
    the five small heads. (An untrained head's T runs to the search bound: only the mechanics
    are checked here.)"""
    import functools
    import warnings

    import uanb.sim.rlbench as rlb
    from uanb.calibration import CalibrationStore
    from uanb.evaluate.calibrate import calibrate
    from uanb.heads.rvt import RVTPolicy

    factory = functools.partial(RVTPolicy, RVTHead(seed=3), calibration_target=target)
    store = CalibrationStore(tmp_path / "cal.json")
    seeds = rlb.seeds("calibration", 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        temps = calibrate(factory, ["reach_target"], seeds, store, lambda task: rlb.make(task, observe=("cloud",)),
                          shared=True)
    t = temps["reach_target"]
    assert set(t) == {"translation", "rot_x", "rot_y", "rot_z", "gripper", "collision"} and len(set(t.values())) == 1
    # the translation's NLL at T = 1, by hand: per keyframe the mean over views of −Σ q log softmax(z)
    policy, env, nll = factory(), rlb.make("reach_target", observe=("cloud",)), []
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            policy.begin_episode("reach_target", seed)
            z, q = policy.calibration_logits(obs, env.oracle_action(), env)["translation"]
            logp = torch.log_softmax(torch.from_numpy(z).double().reshape(5, -1), -1).numpy()
            if target == "gaussian":
                assert q.shape == z.shape == (5, 128, 128)
                np.testing.assert_allclose(q.sum((1, 2)), 1.0, rtol=1e-5)
                nll.append(-(q.reshape(5, -1) * logp).sum(-1).mean())
            else:
                assert q.shape == (5,) and q.dtype.kind == "i"
                nll.append(-logp[np.arange(5), q].mean())
    finally:
        env.close()
    diagnostics = store.get(policy.checkpoint_hash, "reach_target", len(seeds)).diagnostics_
    assert diagnostics["translation"]["nll_before"] == pytest.approx(float(np.mean(nll)), rel=1e-4)
    with pytest.raises(ValueError, match="calibration_target"):
        RVTPolicy(RVTHead(seed=3), calibration_target="soft")


# ---------------------------------------------------------------- the study pipeline on a multi-view head


def test_the_pipeline_spools_fits_and_scores_a_multiview_head_per_view(tmp_path):
    """Calibration stages on one expert demonstration of reach_target: Gaussian targets spooled
    beside the logits, one T shared by the six heads with the views' cross-entropies averaged,
    and reliability / held-out rows per view (five per keyframe)."""
    import warnings

    from uanb.evaluate import ua
    from uanb.heads.peract import HEADS
    from uanb.heads.rvt import RVTPolicy, translation_space
    from uanb.sim.rlbench.geometry import ROTATION_GRID
    from uanb.studies import pipeline

    policy = RVTPolicy(RVTHead(seed=3))
    family = pipeline.StudyFamily(
        name="rvt-test", heads=HEADS, grids=policy.grids,
        spool_dtypes={h: ("float16" if h == "translation" else "float32") for h in HEADS},
        variants=(pipeline.Variant("exact_cal", True, ("translation",)),), taus=(0.05,), tau_unit="m",
        ua_method=lambda v, t: ua(t, heads=("translation",), name=v), policy_factory=lambda w, b: RVTPolicy,
        default_weights="", preregistration=tmp_path / "p.json", reliability_radius=0.0078125,
        tau_to_grid=float, primary_variant="exact_cal", metric="success", shared_temperature=True)
    assert family.event_ndim == {"translation": 2}
    data = pipeline.collect(policy, family, "reach_target", 1, "calibration", tmp_path, progress=False)
    trans = data["translation"]
    n = len(trans.demo)
    assert trans.logits.shape == (n, 5, 128, 128) and trans.targets.shape == (n, 5, 128, 128)
    assert trans.targets.dtype == np.float16 and data["rot_z"].targets.shape == (n,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an untrained head's T runs to the search bound
        cal = pipeline.fit(data, shared=True, event_ndim=family.event_ndim)
    t = cal.temperature("translation")
    assert len(set(cal.temperatures_.values())) == 1
    table = pipeline.heldout_table(trans, translation_space(), t, 0.0078125)
    assert len(table["demo"]) == 5 * n and np.all(table["demo"] == 0)
    z = np.asarray(trans.logits[0, 2], dtype=np.float64) / t
    log_p = z - z.max() - np.log(np.exp(z - z.max()).sum())
    q = trans.targets[0, 2].astype(np.float64)
    assert table["nll"][2] == pytest.approx(-(q / q.sum() * log_p).sum(), rel=1e-9)
    assert pipeline.heldout_nll(trans, t, translation_space()) == pytest.approx(table["nll"].mean())
    assert cal.diagnostics_["translation"]["nll_after"] == pytest.approx(table["nll"].mean(), rel=2e-3)
    rel = pipeline.reliability(trans, translation_space(), t, 0.0078125)
    assert len(rel["exact"][0]) == len(rel["neighbourhood"][0]) == 5 * n
    assert len(pipeline.reliability(data["rot_z"], ROTATION_GRID, t, 5.0)["exact"][0]) == n
    # a one-hot target per view: its own spool (the Gaussian one's directory refuses it)
    one_hot = RVTPolicy(RVTHead(seed=3), calibration_target="one_hot")
    with pytest.raises(ValueError, match="calibration targets of kind 'gaussian'"):
        pipeline.collect(one_hot, family, "reach_target", 1, "calibration", tmp_path, progress=False)
    other = pipeline.collect(one_hot, family, "reach_target", 1, "calibration", tmp_path / "one-hot",
                             progress=False)["translation"]
    assert other.targets.shape == (n, 5) and other.targets.dtype.kind == "i"
    np.testing.assert_array_equal(other.targets, trans.targets.reshape(n, 5, -1).argmax(-1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipeline.fit({**data, "translation": other}, shared=True, event_ndim=family.event_ndim)
    assert len(pipeline.heldout_table(other, translation_space(), t, 0.0078125)["nll"]) == 5 * n


def test_the_study_arms_are_rvts_fixed_blur_with_both_paddings_and_the_exact_3d_sum():
    from uanb.evaluate import Decoder
    from uanb.sim.rlbench.geometry import ROTATION_GRID
    from uanb.studies.keyframe import rvt as st

    methods = {m.name: m for m in st.RVT.final_methods(st.RVT.final_taus({"exact_cal": 4.0}))}
    assert list(methods) == ["greedy", "gaussian_T1", "gaussian_cal", "gaussian_cal_circular", "exact_cal"]
    zero, circular = methods["gaussian_cal"], methods["gaussian_cal_circular"]
    assert (zero.sigma, zero.radius, zero.sigma_unit, zero.padding) == (3.0, 1, "cells", "zero")
    assert circular.padding == "grid" and zero.heads == circular.heads == st.BLURRED_HEADS
    assert methods["gaussian_T1"].temperature == "one" and zero.temperature == "fitted"
    assert methods["exact_cal"].tau == pytest.approx(0.04) and methods["exact_cal"].heads == ("translation",)
    assert st.RVT.primary_variant == "gaussian_cal" and not st.RVT.variant("gaussian_cal").swept
    # mass split across the wrap of a rotation axis: only the circular arm keeps it together
    p = np.full(72, 1e-4)
    p[[0, 71]], p[35], p[[34, 36]] = 0.3, 0.35, 0.01
    z = np.log(p / p.sum()).astype(np.float32)
    t = {"rot_z": 1.0}
    assert Decoder(zero, t).choose("rot_z", z, ROTATION_GRID).index == (35,)
    assert Decoder(circular, t).choose("rot_z", z, ROTATION_GRID).index in {(0,), (71,)}
    assert st.AUTHORS_WINDOW_CM == pytest.approx(0.78125)


@pytest.mark.slow  # notebook 06 runs the same runner stages in quick mode in the fast tier
def test_the_quick_study_runs_every_stage_on_a_mini_head(tmp_path):
    """The RVT-style runner end to end in quick mode (two tasks, one seed each) on a mini head:
    shared temperatures with the per-view Gaussian targets, greedy and the expert, the τ sweep
    (the fixed arms run there too), the size study, the committed files and the test stage."""
    import json

    from uanb.evaluate.records import read_compact
    from uanb.studies.keyframe import rvt_run

    result = rvt.train(MINI, tmp_path / "train", progress=False, log=lambda _: None)
    from uanb.train import keyframe_heads

    keyframe_heads.export(result, "rvt-mini", out_dir=tmp_path / "weights")
    run_dir = tmp_path / "run"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a mini head's temperatures may sit on the search bound
        rvt_run.run("quick", run_dir, workers=1, weights=str(tmp_path / "weights" / "rvt-mini"))
    fits = json.loads((run_dir / "records" / "06_calibration.json").read_text())
    assert {f["task"] for f in fits.values()} == set(QUICK_TASKS)
    assert all(len(set(f["temperatures"].values())) == 1 and f["shared"] for f in fits.values())
    records = read_compact(run_dir / "records" / "06_rvt_test.jsonl.gz")
    assert {r["method"] for r in records} == {"greedy", "gaussian_T1", "gaussian_cal", "gaussian_cal_circular",
                                              "exact_cal"}
    assert {r["task"] for r in records} == set(QUICK_TASKS) and all(r["seed"] >= 12_000 for r in records)
    sweep = {r["method"] for r in read_compact(run_dir / "records" / "06_rvt_validation.jsonl.gz")}
    assert {"gaussian_cal@0.78125", "exact_cal@5"} <= sweep

    # the one-hot target's temperatures, fitted in their own run directory, are committed beside
    # the Gaussian ones and read back by a committed study that writes nothing into its folder
    from uanb.modes import RVT_STUDY
    from uanb.studies.committed import CommittedStudy
    from uanb.studies.keyframe.rvt import RVT

    n_cal = RVT_STUDY["quick"]["n_calibration"]
    extra = json.loads((run_dir / "records" / "06_study.json").read_text())["extras"]["target_comparison"]
    assert extra["arguments"] == {"n_calibration": n_cal}
    assert (run_dir.with_name("run-onehot") / "calibration_target.txt").read_text().strip() == "one_hot"
    before = sorted(p.name for p in (run_dir / "records").iterdir())
    committed = CommittedStudy(RVT, run_dir / "records", "06", weights=str(tmp_path / "weights" / "rvt-mini"))
    rows = committed.target_comparison(list(QUICK_TASKS), n_cal)
    assert [r["task"] for r in rows] == list(QUICK_TASKS) and rows == extra["rows"]
    fitted = committed.temperatures(list(QUICK_TASKS), n_cal)[0]
    assert all(r["T_gaussian"] == pytest.approx(fitted[r["task"]]["translation"]) for r in rows)
    assert all(r["T_one_hot"] > 0 and np.isfinite(r["nll_one_hot_fitted"]) for r in rows)
    assert committed.policy.calibration_target == "gaussian"
    assert sorted(p.name for p in (run_dir / "records").iterdir()) == before
    with pytest.raises(ValueError, match="used"):
        committed.target_comparison(list(QUICK_TASKS), n_cal + 1)


def test_target_shift_summarises_the_one_hot_against_the_gaussian_temperatures():
    from uanb.studies.keyframe.rvt import target_shift

    rows = [{"T_gaussian": 2.0, "T_one_hot": 1.0}, {"T_gaussian": 0.8, "T_one_hot": 1.6},
            {"T_gaussian": 1.5, "T_one_hot": 3.0}]
    assert target_shift(rows) == {"median_ratio": 2.0, "direction_flips": 2, "tasks": 3}
    empty = target_shift([])
    assert empty["tasks"] == 0 and empty["direction_flips"] == 0 and np.isnan(empty["median_ratio"])


def test_the_keyframe_policies_warn_when_bf16_would_run_on_reference_kernels(monkeypatch):
    import warnings

    from uanb.heads import frozen
    from uanb.heads.peract import PerActPolicy
    from uanb.heads.rvt import RVTPolicy

    monkeypatch.setattr(frozen, "native_bf16", lambda: False)
    for make in (RVTPolicy, PerActPolicy):
        with pytest.warns(frozen.SlowBF16Warning, match="no native bf16 kernels"):
            make(seed=0, bf16=True)
        with warnings.catch_warnings():
            warnings.simplefilter("error", frozen.SlowBF16Warning)
            make(seed=0, bf16=False)


def test_the_rvt_style_study_runs_on_the_peract_style_study_s_tasks():
    """Both keyframe heads are studied on one task list, with reach_target reported apart."""
    from uanb.studies.keyframe import peract
    from uanb.studies.keyframe import rvt as rvt_study

    assert (rvt_study.TASKS, rvt_study.PAPER_TASKS, rvt_study.SEPARATE_TASKS) == (
        peract.TASKS, peract.PAPER_TASKS, peract.SEPARATE_TASKS)
    assert rvt_study.SEPARATE_TASKS == ("reach_target",) and len(rvt_study.PAPER_TASKS) == 10
