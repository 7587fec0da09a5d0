"""Pre-training the CLIPort-style head: SE(2) augmentation, schedule, a mini training run that
lowers the loss, bit-identical resume, export/load round trip, demonstration pieces, CLI.

Everything is written under ``tmp_path`` (demonstration cache via ``UANB_DEMO_CACHE``); the
mini run uses 2 demonstrations of one task and a handful of optimiser steps (seconds on one
core).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from uanb.heads import pretrained  # noqa: E402
from uanb.heads.cliport import state_dict_sha256  # noqa: E402
from uanb.train import augment, cliport  # noqa: E402
from uanb.train import demos as demo_io  # noqa: E402
from uanb.train.cliport import TrainConfig  # noqa: E402

H, W = 320, 160
TASK = "stack-block-pyramid-seq-seen-colors"

#: a tiny but complete configuration: 2 train + 1 validation demonstration (12 + 6 rows),
#: 8 steps with evaluations at 4 and 8, augmentation and bf16 on as in the real run
MINI = TrainConfig(tasks=(TASK,), demos_per_task=2, val_demos_per_task=1, steps=8, batch=2,
                   lr=1e-3, lr_final=1e-4, warmup=2, eval_every=4, augment=True, bf16=True,
                   checkpoint_seconds=1e9)


# ---------------------------------------------------------------- shared setup


pytestmark = pytest.mark.usefixtures("one_thread_and_tmp_demo_cache")


@pytest.fixture(scope="module")
def train_data():
    data, _ = cliport.load_demos(MINI, "train", progress=False)
    return data


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """MINI trained without interruption: (result, run directory, log lines)."""
    run_dir = tmp_path_factory.mktemp("run-full")
    lines: list[str] = []
    result = cliport.train(MINI, run_dir, progress=False, log=lines.append)
    return result, run_dir, lines


def _checkpoint(run_dir: Path) -> dict:
    return torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=True)


def _hash(state: dict) -> str:
    head = cliport.head_for(MINI)
    head.load_state_dict(state)
    return state_dict_sha256(head)


# ---------------------------------------------------------------- augmentation


def _blobs(labels: np.ndarray) -> torch.Tensor:
    """(B, 4, H, W) zeros with a Gaussian blob (σ = 1.5 px) per label, label l in channel l."""
    rows = torch.arange(H, dtype=torch.float32)[:, None] + 0.5
    cols = torch.arange(W, dtype=torch.float32)[None, :] + 0.5
    img = torch.zeros(labels.shape[0], 4, H, W)
    for i, sample in enumerate(labels):
        for ch, (r, c) in enumerate(sample):
            img[i, ch] = torch.exp(-((rows - r - 0.5) ** 2 + (cols - c - 0.5) ** 2) / (2 * 1.5 ** 2))
    return img


def _argmax_rc(img: torch.Tensor) -> np.ndarray:
    """(B, C, H, W) → (B, C, 2) (row, col) of each channel's maximum."""
    flat = img.flatten(2).argmax(-1).numpy()
    return np.stack(np.unravel_index(flat, (H, W)), axis=-1)


def test_warp_moves_image_content_exactly_with_its_labels():
    rng = np.random.default_rng(0)
    b = 24
    labels = np.stack([rng.integers(20, H - 20, (b, 2)), rng.integers(20, W - 20, (b, 2))], axis=-1)
    theta, shift = augment.draw_transforms(rng, labels, (H, W), max_shift=20.0)
    assert np.ptp(theta) > 1.0 and np.abs(shift).max() > 5  # real rotations and shifts were drawn
    moved = augment.move_labels(labels, theta, shift, (H, W))
    found = _argmax_rc(augment.warp(_blobs(labels), theta, shift))[:, :2]
    assert np.abs(found - moved).max() <= 1, (found - moved)


def test_warp_of_a_single_pixel_lands_on_the_moved_label():
    rng = np.random.default_rng(1)
    labels = np.array([[[150, 70]], [[40, 30]], [[290, 130]], [[5, 150]]])
    theta, shift = augment.draw_transforms(rng, labels, (H, W))
    img = torch.zeros(len(labels), 4, H, W)
    for i, ((r, c),) in enumerate(labels):
        img[i, 0, r, c] = 1.0
    found = _argmax_rc(augment.warp(img, theta, shift))[:, 0]
    assert np.abs(found - augment.move_labels(labels, theta, shift, (H, W))[:, 0]).max() <= 1


def test_zero_rotation_and_shift_is_the_identity():
    rng = np.random.default_rng(2)
    img = torch.rand(3, 4, H, W, generator=torch.Generator().manual_seed(0))
    labels = rng.integers(0, [H, W], (3, 2, 2))
    zero_t, zero_s = np.zeros(3), np.zeros((3, 2))
    # exact up to the float32 rounding of the sampling grid (≈ 5e-6)
    torch.testing.assert_close(augment.warp(img, zero_t, zero_s), img, atol=2e-5, rtol=0)
    np.testing.assert_array_equal(augment.move_labels(labels, zero_t, zero_s, (H, W)), labels)


def test_a_full_turn_and_zero_shift_keep_the_labels():
    labels = np.array([[[10, 20], [300, 140]]])
    out = augment.move_labels(labels, np.array([2 * np.pi]), np.zeros((1, 2)), (H, W))
    np.testing.assert_array_equal(out, labels)


@pytest.mark.parametrize("margin", [2, 10])
def test_moved_labels_stay_inside_the_image_with_the_margin(margin):
    rng = np.random.default_rng(3)
    # anywhere inside the margin, corners and edges included
    labels = np.stack([rng.integers(margin, H - margin, (200, 2)),
                       rng.integers(margin, W - margin, (200, 2))], axis=-1)
    labels[:4, 0] = [[margin, margin], [H - margin - 1, margin], [margin, W - margin - 1],
                     [H - margin - 1, W - margin - 1]]
    theta, shift = augment.draw_transforms(rng, labels, (H, W), max_shift=20.0, margin=margin)
    moved = augment.move_labels(labels, theta, shift, (H, W))
    assert (moved[..., 0] >= margin).all() and (moved[..., 0] < H - margin).all()
    assert (moved[..., 1] >= margin).all() and (moved[..., 1] < W - margin).all()
    assert (theta != 0).mean() > 0.9  # most samples did get a transform


def test_a_sample_without_any_valid_draw_is_left_unchanged():
    rng = np.random.default_rng(4)
    labels = np.array([[[0, 0], [H - 1, W - 1]]])  # no rigid motion keeps both corners inside
    theta, shift = augment.draw_transforms(rng, labels, (H, W), margin=2, tries=5)
    assert theta[0] == 0 and (shift[0] == 0).all()


def test_same_seed_gives_the_same_draw():
    labels = np.full((8, 2, 2), [H // 2, W // 2])
    a = augment.draw_transforms(np.random.default_rng(7), labels, (H, W))
    b = augment.draw_transforms(np.random.default_rng(7), labels, (H, W))
    c = augment.draw_transforms(np.random.default_rng(8), labels, (H, W))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    assert (a[0] >= 0).all() and (a[0] < 2 * np.pi).all() and (np.abs(a[1]) <= 20).all()


def test_make_batch_augments_reproducibly_and_keeps_the_rotation_label(train_data):
    idx = np.array([0, 3, 7])
    plain = cliport.make_batch(train_data, idx, None)
    a = cliport.make_batch(train_data, idx, np.random.default_rng(5))
    b = cliport.make_batch(train_data, idx, np.random.default_rng(5))
    assert plain["x"].shape == a["x"].shape == (3, 6, H, W)
    torch.testing.assert_close(a["x"], b["x"], rtol=0, atol=0)
    np.testing.assert_array_equal(a["pick_rc"], b["pick_rc"])
    np.testing.assert_array_equal(a["rotation"], plain["rotation"])
    np.testing.assert_array_equal(plain["pick_rc"], train_data["pick_rc"][idx])
    assert not np.array_equal(a["pick_rc"], plain["pick_rc"])


# ---------------------------------------------------------------- schedule


def test_learning_rate_warms_up_linearly_then_decays_to_the_final_value():
    cfg = TrainConfig(steps=1000, warmup=100, lr=3e-4, lr_final=3e-5)
    warm = [cliport.learning_rate(cfg, s) for s in range(cfg.warmup)]
    assert warm[0] == pytest.approx(cfg.lr / cfg.warmup)
    assert warm[49] == pytest.approx(cfg.lr * 50 / cfg.warmup)
    assert np.all(np.diff(warm) > 0) and warm[-1] == pytest.approx(cfg.lr)
    decay = [cliport.learning_rate(cfg, s) for s in range(cfg.warmup, cfg.steps + 1)]
    assert decay[0] == pytest.approx(cfg.lr)
    assert np.all(np.diff(decay) <= 0)
    assert cliport.learning_rate(cfg, 550) == pytest.approx((cfg.lr + cfg.lr_final) / 2)
    assert cliport.learning_rate(cfg, cfg.steps) == pytest.approx(cfg.lr_final)
    assert cliport.learning_rate(cfg, cfg.steps + 50) == pytest.approx(cfg.lr_final)
    assert cfg.lr_final < cliport.learning_rate(cfg, cfg.steps - 1) < cfg.lr_final * 1.001


def test_plateau_schedule_decays_by_lr_decay_per_plateau():
    cfg = TrainConfig(warmup=100, lr=3e-4, lr_schedule="plateau", patience=3, lr_decay=0.3)
    assert cliport.learning_rate(cfg, 50) == pytest.approx(cfg.lr * 51 / cfg.warmup)
    assert cliport.learning_rate(cfg, 5000) == cfg.lr
    assert cliport.learning_rate(cfg, 5000, decays=2) == pytest.approx(cfg.lr * 0.09)


@pytest.mark.parametrize("bad", [{"lr_schedule": "step"}, {"lr_schedule": "plateau", "patience": 0},
                                 {"lr_schedule": "plateau", "patience": 2, "lr_decay": 1.0},
                                 {"val_demos_per_task": 46}])
def test_training_configurations_that_cannot_run_as_stated_are_refused(bad):
    with pytest.raises(ValueError):
        TrainConfig(**bad)


def test_the_named_configurations_are_the_committed_heads_and_the_next_one():
    assert cliport.config_for("cliport-ravens6-bigru") == TrainConfig()
    assert cliport.config_for(cliport.DEFAULT_NAME).demos_per_task >= 500
    with pytest.raises(ValueError, match="no training configuration named"):
        cliport.config_for("cliport-nonexistent")


def test_training_stops_when_validation_loss_stops_improving_and_a_rerun_stays_stopped(tmp_path):
    """lr = 0: the weights never change, so no evaluation after the first is a new best; with
    patience 2 the run stops at the third evaluation (step 6 of 40) and keeps the first."""
    from dataclasses import replace

    cfg = replace(MINI, steps=40, eval_every=2, lr=0.0, lr_final=1e-6, lr_schedule="plateau", patience=2)
    lines: list[str] = []
    result = cliport.train(cfg, tmp_path, progress=False, log=lines.append)
    assert result.stop_reason == "plateau" and result.finished
    assert [p["step"] for p in result.curve] == [2, 4, 6] and result.best_step == 2
    assert any("stopped improving" in line for line in lines)
    assert result.cpu_seconds > 0 and result.curve[-1]["cpu_minutes"] > 0
    again = cliport.train(cfg, tmp_path, progress=False, log=lines.append)
    assert again.stop_reason == "plateau" and [p["step"] for p in again.curve] == [2, 4, 6]


# ---------------------------------------------------------------- training


def test_mini_pretraining_lowers_the_loss_on_its_training_rows(full_run, train_data):
    result, _, lines = full_run
    assert len(train_data["seed"]) == 12  # 2 demonstrations of 6 steps
    before = cliport.evaluate_loss(cliport.head_for(MINI), train_data, bf16=False)
    after = cliport.evaluate_loss(result.head, train_data, bf16=False)
    assert after["total"] < before["total"] - 2.0, (before, after)
    assert after["pick"] < before["pick"] and after["place"] < before["place"], (before, after)
    assert [p["step"] for p in result.curve] == [4, 8]
    assert result.best_step in (4, 8)
    assert result.best_val["total"] == min(p["val_total"] for p in result.curve)
    assert not any("resumed" in line for line in lines)


def test_resumed_training_ends_with_the_same_weights_as_an_uninterrupted_run(full_run, tmp_path):
    result, full_dir, _ = full_run
    lines: list[str] = []
    # stop_after_seconds=0 stops after every single step: 5 calls reach step 5, past the
    # evaluation (and best-weights snapshot) at step 4; the last call finishes the budget
    for k in range(1, 6):
        cliport.train(MINI, tmp_path, progress=False, log=lines.append, stop_after_seconds=0)
        assert _checkpoint(tmp_path)["step"] == k
    resumed = cliport.train(MINI, tmp_path, progress=False, log=lines.append)
    assert sum("resumed at step" in line for line in lines) == 5
    assert any("resumed at step 5" in line for line in lines)
    # the chosen (best-validation) weights and the last weights are bit-identical
    assert state_dict_sha256(resumed.head) == state_dict_sha256(result.head)
    a, b = _checkpoint(full_dir), _checkpoint(tmp_path)
    assert a["step"] == b["step"] == MINI.steps
    assert _hash(a["model"]) == _hash(b["model"])
    assert resumed.best_step == result.best_step
    # the whole curve (train losses since the last evaluation included), bar the wall and CPU times
    untimed = [[{k: v for k, v in p.items() if k not in ("minutes", "cpu_minutes")} for p in c]
               for c in (resumed.curve, result.curve)]
    assert untimed[0] == untimed[1]
    for x, y in zip(a["optimizer"]["state"].values(), b["optimizer"]["state"].values()):
        assert torch.equal(x["exp_avg"], y["exp_avg"]) and torch.equal(x["exp_avg_sq"], y["exp_avg_sq"])


def test_a_finished_run_called_again_returns_its_result_without_training(full_run):
    result, run_dir, _ = full_run
    lines: list[str] = []
    again = cliport.train(MINI, run_dir, progress=False, log=lines.append)
    assert any(f"resumed at step {MINI.steps}" in line for line in lines)
    assert not any(line.startswith("step ") for line in lines)
    assert state_dict_sha256(again.head) == state_dict_sha256(result.head)


def test_resuming_with_a_different_configuration_raises(full_run):
    _, run_dir, _ = full_run
    other = dataclasses.replace(MINI, lr=2e-3)
    with pytest.raises(ValueError, match="different configuration") as error:
        cliport.train(other, run_dir, progress=False, log=lambda _: None)
    message = str(error.value)
    assert str(run_dir / "checkpoint.pt") in message and "another run directory" in message
    assert "lr: 0.001 there, 0.002 here" in message and "steps" not in message


def test_config_round_trips_through_its_dict():
    d = json.loads(json.dumps(MINI.to_dict()))
    assert TrainConfig.from_dict(d) == MINI


# ---------------------------------------------------------------- export and load


@pytest.fixture
def exported(full_run, tmp_path):
    result, _, _ = full_run
    pt = cliport.export(result, name="mini", out_dir=tmp_path, probe={"total": 1.0})
    return result, pt


def test_exporting_into_a_clean_tree_records_a_clean_commit(full_run, tmp_path, monkeypatch):
    """The weights being written are not a code change: the commit is read before they exist."""
    import subprocess

    from uanb import artifacts

    repo = tmp_path / "repo"
    (repo / "weights").mkdir(parents=True)
    (repo / "code.py").write_text("x = 1\n")
    identity = ["-c", "user.name=t", "-c", "user.email=t@t"]
    for args in (["init", "-q"], ["add", "code.py"], [*identity, "commit", "-qm", "c"]):
        subprocess.run(["git", "-C", str(repo), *args], check=True)
    monkeypatch.setattr(cliport, "code_commit", lambda: artifacts.code_commit(repo))
    result, _, _ = full_run
    pt = cliport.export(result, name="mini", out_dir=repo / "weights", probe={"total": 1.0})
    commit = json.loads(pt.with_suffix(".json").read_text())["code_commit"]
    assert len(commit) == 40 and not commit.endswith("-dirty"), commit
    assert artifacts.code_commit(repo).endswith("-dirty")  # the new files are there now


def test_export_and_load_round_trip(exported):
    result, pt = exported
    assert pt.is_file() and pt.with_suffix(".json").is_file()
    state = torch.load(pt, map_location="cpu", weights_only=True)
    assert isinstance(state, dict) and set(state) == set(result.head.state_dict())
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    info = pretrained.provenance("mini", pt.parent)
    assert info["file"] == pt.name and info["file_sha256"] == cliport.file_sha256(pt)
    assert info["config"] == MINI.to_dict() and info["best_step"] == result.best_step
    head = pretrained.load_cliport("mini", pt.parent)
    assert not head.training
    assert state_dict_sha256(head) == state_dict_sha256(result.head) == info["state_dict_sha256"]


def test_a_changed_byte_in_the_weights_file_is_refused(exported):
    _, pt = exported
    data = bytearray(pt.read_bytes())
    data[len(data) // 2] ^= 0xFF
    pt.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="sha256"):
        pretrained.load_cliport("mini", pt.parent)


def test_a_changed_vocabulary_is_refused(exported):
    _, pt = exported
    prov = pt.with_suffix(".json")
    info = json.loads(prov.read_text())
    info["vocabulary"] = info["vocabulary"] + ["zebra"]
    prov.write_text(json.dumps(info))
    with pytest.raises(ValueError, match="vocabulary"):
        pretrained.load_cliport("mini", pt.parent)


def test_missing_provenance_or_weights_point_to_make_pretrain(exported, tmp_path):
    _, pt = exported
    with pytest.raises(FileNotFoundError, match="make pretrain"):
        pretrained.load_cliport("absent", tmp_path)
    with pytest.raises(FileNotFoundError, match="make pretrain"):
        pretrained.provenance("absent", tmp_path)
    pt.unlink()
    with pytest.raises(FileNotFoundError, match="make pretrain"):
        pretrained.load_cliport("mini", pt.parent)


def test_probe_loss_is_reproducible_from_the_exported_file(full_run, tmp_path):
    result, _, _ = full_run
    probe = cliport.probe_loss(result.head)
    assert probe["rows"] == len(cliport.probe_data()["seed"]) > 0
    pt = cliport.export(result, name="mini", out_dir=tmp_path, probe=probe)
    again = cliport.probe_loss(pretrained.load_cliport("mini", pt.parent))
    info = pretrained.provenance("mini", pt.parent)
    for key in ("total", "pick", "place"):
        assert again[key] == pytest.approx(info["probe"][key], rel=1e-6)


# ---------------------------------------------------------------- demonstrations


def test_chunked_splits_a_range_into_consecutive_disjoint_pieces():
    whole = demo_io.DemoSet(TASK, "train", 230, start=20)
    pieces = demo_io.chunked(whole, 50)
    assert [p.count for p in pieces] == [50, 50, 50, 50, 30]
    assert [p.start for p in pieces] == [20, 70, 120, 170, 220]
    assert all(p.task == TASK and p.split == "train" for p in pieces)
    covered = [i for p in pieces for i in range(p.start, p.start + p.count)]
    assert covered == list(range(20, 250))  # no overlap, no gap
    assert len({p.stem for p in pieces}) == len(pieces)
    assert demo_io.chunked(demo_io.DemoSet(TASK, "train", 7), 50) == [demo_io.DemoSet(TASK, "train", 7)]
    assert demo_io.chunked(demo_io.DemoSet(TASK, "train", 0), 50) == []


def test_an_episode_two_pieces_hold_is_kept_once(train_data):
    same, repeated = demo_io.drop_repeated(train_data)
    assert repeated == [] and same is train_data
    seed = int(train_data["seed"][0])
    rows = np.flatnonzero(train_data["seed"] == seed)  # the whole first episode, held again at the end
    doubled = {k: np.concatenate([v, v[rows]]) for k, v in train_data.items()}
    kept, repeated = demo_io.drop_repeated(doubled)
    assert repeated == [(TASK, seed)]
    for k in train_data:
        np.testing.assert_array_equal(kept[k], train_data[k])
    other_task = dict(doubled, task=np.concatenate([train_data["task"], ["another-task"] * len(rows)]))
    assert demo_io.drop_repeated(other_task)[1] == []  # the same seed of another task is another episode


def test_demonstration_sets_are_cached_and_recorded(train_data):
    sets = MINI.demo_sets("train")
    assert sets == [demo_io.DemoSet(TASK, "train", 2, 0)]
    path = demo_io.path_of(sets[0])
    assert path.is_file() and str(path).startswith(str(demo_io.default_cache()))
    record = json.loads(path.with_suffix(".json").read_text())
    assert record["kept"] == 2 and record["steps"] == len(train_data["seed"])
    assert sorted({int(s) for s in train_data["seed"]}) == [e["seed"] for e in record["episodes"]]
    assert all(0 <= int(s) < 10_000 for s in train_data["seed"])
    assert demo_io.ensure(sets[0]) == path  # a cached set is not regenerated
    assert train_data["color"].dtype == np.uint8 and train_data["height"].dtype == np.float16


# ---------------------------------------------------------------- command line


def test_pretrain_subcommand_forwards_its_options(monkeypatch, tmp_path):
    import uanb.__main__ as cli

    monkeypatch.setattr("uanb.heads.frozen.native_bf16", lambda environ=None: True)  # a CPU with native bf16
    calls = []
    monkeypatch.setattr(cliport, "pretrain", lambda **kw: calls.append(kw) or tmp_path / "x.pt")
    code = cli.main(["pretrain", "--name", "cliport-ravens6", "--run-dir", str(tmp_path), "--workers", "3",
                     "--stop-after-seconds", "60"])
    assert code == 0
    assert calls == [{"name": "cliport-ravens6", "run_dir": tmp_path, "workers": 3, "stop_after_seconds": 60.0}]
    calls.clear()
    from uanb.train import peract

    monkeypatch.setattr(peract, "pretrain", lambda **kw: calls.append(kw) or tmp_path / "p.pt")
    assert cli.main(["pretrain", "--name", peract.DEFAULT_NAME]) == 0  # the name picks the family
    assert calls == [{"name": peract.DEFAULT_NAME, "run_dir": None, "workers": 2, "stop_after_seconds": None}]
    assert cli.main(["pretrain", "--name", "no-such-head"]) == 2
    calls.clear()
    assert cli.main(["pretrain", "--name", peract.DEFAULT_NAME, "--threads", "2"]) == 0
    assert calls == [{"name": peract.DEFAULT_NAME, "run_dir": None, "workers": 2, "stop_after_seconds": None,
                      "threads": 2}]
    assert cli.main(["pretrain", "--name", peract.DEFAULT_NAME, "--threads", "0"]) == 2
    assert cli.main(["pretrain", "--name", "cliport-ravens6", "--threads", "2"]) == 2  # CLIPort: one setting
    calls.clear()
    monkeypatch.setattr(cliport, "pretrain", lambda **kw: calls.append(kw))
    assert cli.main(["pretrain"]) == 0
    assert calls == [{"name": cliport.DEFAULT_NAME, "run_dir": None, "workers": 2, "stop_after_seconds": None}]


def test_a_process_killed_between_evaluations_keeps_its_cpu_time_in_the_checkpoint(tmp_path):
    """Every checkpoint holds the CPU time so far: a run killed before its first evaluation
    resumes with that time counted (only the CPU time since the last save, the work redone after
    resuming, is not), and none is counted twice."""
    import time

    from uanb.train.loop import train_loop

    cfg = dataclasses.replace(MINI, steps=50, eval_every=50, checkpoint_seconds=0.0)
    head = torch.nn.Linear(64, 1)

    class Killed(Exception):
        pass

    def sample(rng):
        if sample.calls == 5:
            raise Killed
        sample.calls += 1
        x = torch.from_numpy(rng.standard_normal((256, 64)).astype("float32"))
        for _ in range(20):  # some CPU work per step
            x = torch.tanh(x @ torch.eye(64))
        return x

    sample.calls = 0
    cpu_before = time.process_time()
    with pytest.raises(Killed):
        train_loop(cfg, head, tmp_path, sample, lambda h, x: {"total": h(x).pow(2).mean()},
                   lambda h: {"total": 0.0}, log=lambda line: None)
    state = torch.load(tmp_path / "checkpoint.pt", map_location="cpu", weights_only=True)
    assert state["step"] >= 4 and state["curve"] == []
    assert 0 < state["plateau"]["cpu"] <= time.process_time() - cpu_before, "the CPU time before the kill was not kept"


def test_a_bf16_pretraining_is_refused_without_native_bf16_and_runs_in_fp32_when_asked(monkeypatch, tmp_path, capsys):
    import uanb.__main__ as cli
    from uanb.train import peract

    monkeypatch.setattr("uanb.heads.frozen.native_bf16", lambda environ=None: False)
    calls = []
    monkeypatch.setattr(peract, "pretrain", lambda **kw: calls.append(kw) or tmp_path / "p.pt")
    assert cli.main(["pretrain", "--name", peract.DEFAULT_NAME]) == 2
    assert "--precision fp32" in capsys.readouterr().out and not calls
    assert cli.main(["pretrain", "--name", peract.DEFAULT_NAME, "--precision", "fp32"]) == 0
    assert calls[0]["config"].bf16 is False
    assert calls[0]["config"] == dataclasses.replace(peract.config_for(peract.DEFAULT_NAME), bf16=False)


def test_native_bf16_detection_respects_the_kernel_caps():
    from uanb.heads.frozen import native_bf16

    assert native_bf16({"ONEDNN_MAX_CPU_ISA": "AVX2"}) is False
    assert native_bf16({"ATEN_CPU_CAPABILITY": "avx2"}) is False
    assert native_bf16({"ATEN_CPU_CAPABILITY": "default"}) is False
    uncapped = native_bf16({})
    assert uncapped == bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
