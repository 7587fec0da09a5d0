"""The shared pre-training loop: safe loading of resume state, continuations from committed
weights, and snapshots every N steps."""

from __future__ import annotations

import dataclasses
import os
import pickle
from pathlib import Path

import pytest
import torch

from uanb.heads.frozen import state_dict_sha256
from uanb.train import loop
from uanb.train.peract import PerActTrainConfig

CFG = PerActTrainConfig(tasks=("reach_target",), steps=6, batch=2, warmup=0, eval_every=3, lr=1e-2,
                        checkpoint_seconds=1e9, bf16=False, lr_schedule="constant", patience=0)


def _sample(rng):
    return torch.from_numpy(rng.standard_normal((8, 4)).astype("float32"))


def _terms(head, x):
    return {"total": head(x).pow(2).mean()}


def _validate(head):
    return {"total": 0.0}


def _run(config, head, run_dir, **kwargs):
    return loop.train_loop(config, head, run_dir, _sample, _terms, _validate, log=lambda _: None, **kwargs)


class _Payload:
    """Unpickling this object calls os.system: what a crafted resume part could carry."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def _write_payload(path: Path, marker: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        pickle.dump({"model": _Payload(marker)}, f, protocol=2)


def test_a_resume_part_carrying_code_is_refused_and_its_payload_never_runs(tmp_path):
    resume = tmp_path / "resume"
    marker = tmp_path / "ran"
    for name in loop.RESUME_PARTS:
        _write_payload(resume / f"{name}.pt", marker)
    with pytest.raises(ValueError, match=r"model\.pt: refused"):
        _run(CFG, torch.nn.Linear(4, 1), tmp_path / "run", resume_dir=resume)
    assert not marker.exists(), "the crafted part ran its payload"


def test_a_checkpoint_carrying_code_is_refused_and_its_payload_never_runs(tmp_path):
    marker = tmp_path / "ran"
    _write_payload(tmp_path / "run" / "checkpoint.pt", marker)
    with pytest.raises(ValueError, match=r"checkpoint\.pt: refused"):
        _run(CFG, torch.nn.Linear(4, 1), tmp_path / "run")
    assert not marker.exists(), "the crafted checkpoint ran its payload"


def test_a_real_resume_state_still_loads_safely(tmp_path):
    """The state the loop writes (tensors, dicts, lists, numbers) passes weights_only loading:
    an interrupted run resumes to the uninterrupted run's weights."""
    torch.manual_seed(0)
    whole = _run(CFG, torch.nn.Linear(4, 1), tmp_path / "whole")
    torch.manual_seed(0)
    head = torch.nn.Linear(4, 1)
    part = _run(CFG, head, tmp_path / "part", stop_after_seconds=0, resume_dir=tmp_path / "resume")
    assert not part.finished
    done = _run(CFG, head, tmp_path / "part2", resume_dir=tmp_path / "resume")
    assert done.finished and state_dict_sha256(done.head) == state_dict_sha256(whole.head)


def test_snapshots_every_n_steps_are_kept_and_a_resumed_run_writes_the_same_ones(tmp_path):
    cfg = dataclasses.replace(CFG, snapshot_every=2)
    seen: list[int] = []
    torch.manual_seed(0)
    _run(cfg, torch.nn.Linear(4, 1), tmp_path / "whole", on_snapshot=lambda step, path: seen.append(step))
    assert seen == [2, 4, 6]
    whole = {s: torch.load(p, weights_only=True) for s, p in loop.snapshots(tmp_path / "whole")}
    assert sorted(whole) == [2, 4, 6]
    assert not torch.equal(whole[2]["weight"], whole[6]["weight"]), "every snapshot holds the same weights"

    torch.manual_seed(0)
    head = torch.nn.Linear(4, 1)
    again: list[int] = []
    cut = dataclasses.replace(cfg)
    _run(cut, head, tmp_path / "cut", stop_after_seconds=0, on_snapshot=lambda s, p: again.append(s))
    _run(cut, head, tmp_path / "cut", on_snapshot=lambda s, p: again.append(s))
    assert again == [2, 4, 6], "a resumed run skipped or repeated a snapshot"
    for step, path in loop.snapshots(tmp_path / "cut"):
        assert all(torch.equal(v, whole[step][k]) for k, v in torch.load(path, weights_only=True).items())


def _parent(tmp_path: Path) -> tuple[str, str, torch.nn.Module]:
    """A committed-weights stand-in: ``<tmp>/weights/parent.pt`` and its provenance."""
    import hashlib
    import json

    torch.manual_seed(3)
    head = torch.nn.Linear(4, 1)
    folder = tmp_path / "weights"
    folder.mkdir()
    torch.save(head.state_dict(), folder / "parent.pt")
    sha = hashlib.sha256((folder / "parent.pt").read_bytes()).hexdigest()
    (folder / "parent.json").write_text(json.dumps({"file": "parent.pt", "file_sha256": sha}))
    return str(folder / "parent"), sha, head


def _load(name, folder):
    head = torch.nn.Linear(4, 1)
    head.load_state_dict(torch.load(Path(folder) / f"{name}.pt", weights_only=True))
    return head


def _provenance(name, folder):
    import json

    return json.loads((Path(folder) / f"{name}.json").read_text())


def test_a_continuation_starts_from_the_parent_its_configuration_names(tmp_path):
    parent, sha, original = _parent(tmp_path)
    cfg = dataclasses.replace(CFG, parent=parent, parent_sha256=sha)
    head = loop.load_parent(cfg, _load, _provenance)
    assert state_dict_sha256(head) == state_dict_sha256(original)
    with pytest.raises(ValueError, match="parent_sha256"):
        dataclasses.replace(CFG, parent=parent)  # a parent without its hash
    with pytest.raises(ValueError, match="records file sha256"):
        loop.load_parent(dataclasses.replace(cfg, parent_sha256="0" * 64), _load, _provenance)


def test_the_constant_schedule_keeps_the_learning_rate_and_bad_settings_are_refused():
    assert [loop.learning_rate(CFG, s) for s in (0, 3, 5)] == [CFG.lr] * 3
    with pytest.raises(ValueError, match="lr_schedule"):
        dataclasses.replace(CFG, lr_schedule="linear")
    with pytest.raises(ValueError, match="snapshot_every"):
        dataclasses.replace(CFG, snapshot_every=-1)
    with pytest.raises(ValueError, match="label_smoothing"):
        dataclasses.replace(CFG, label_smoothing=1.0)


def test_label_smoothing_enters_the_voxel_heads_training_loss():
    import numpy as np

    from uanb.heads.peract import PerActHead
    from uanb.train.peract import per_sample_losses

    head = PerActHead(seed=0, vocabulary=["open", "drawer"], voxels=10, patch=5, dim=16, latents=8, depth=1,
                      heads=2, stem=4, up=4, lang_dim=8).eval()
    rng = np.random.default_rng(0)
    batch = {"voxels": rng.uniform(0, 1, (2, 10, 10, 10, 10)).astype(np.float32),
             "proprio": rng.uniform(0, 1, (2, 26)).astype(np.float32), "instruction": ["open drawer"] * 2,
             "translation": np.array([3, 7]), "rotation": np.array([[1, 2, 3], [4, 5, 6]]),
             "gripper": np.array([0, 1]), "collision": np.array([1, 0])}
    with torch.no_grad():
        plain, smooth = per_sample_losses(head, batch), per_sample_losses(head, batch, 0.1)
    assert all(not torch.allclose(plain[k], smooth[k]) for k in plain)


def test_a_snapshot_whose_callback_was_cut_off_is_reported_again_on_resume(tmp_path):
    cfg = dataclasses.replace(CFG, snapshot_every=2)

    class Killed(Exception):
        pass

    def dies_at_four(step, path):
        if step == 4:
            raise Killed
        seen.append(step)

    seen: list[int] = []
    torch.manual_seed(0)
    head = torch.nn.Linear(4, 1)
    with pytest.raises(Killed):
        _run(cfg, head, tmp_path / "run", on_snapshot=dies_at_four)
    assert seen == [2]
    _run(cfg, head, tmp_path / "run", on_snapshot=lambda s, p: seen.append(s))
    assert seen == [2, 4, 6], "a snapshot whose callback was cut off was never reported again"
