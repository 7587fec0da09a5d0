"""The committed keyframe weights (PerAct-style voxel head, RVT-style multi-view head): they load
(file and state-dict sha256, family), were trained by ``make pretrain`` with the configuration of
their name from a clean commit, on train- and validation-split demonstrations only, within the
cap of 4 CPU-hours, chose their step by validation loss, and fit their family's 8 MB and the
kit's 60 MB for all weights together (the premise dial's snapshots included)."""

from __future__ import annotations

import re

import pytest

from uanb.heads import pretrained
from uanb.sim.rlbench.physics import RLBENCH_SIM_VERSION
from uanb.train import peract, rvt
from uanb.train.keyframe_heads import KeyframeTrainConfig

DIRECTORY = pretrained.weights_dir()
#: family → (weights name, loader, the other family's loader, training module)
FAMILIES = {
    "peract": (pretrained.DEFAULT_PERACT, pretrained.load_peract, pretrained.load_rvt, peract),
    "rvt": (pretrained.DEFAULT_RVT, pretrained.load_rvt, pretrained.load_peract, rvt),
}


def _trained(family: str) -> bool:
    return (DIRECTORY / f"{FAMILIES[family][0]}.json").is_file()


@pytest.fixture(scope="module", params=[
    pytest.param(f, marks=pytest.mark.skipif(not _trained(f), reason=(
        f"the {f}-style head is not trained yet: make pretrain ARGS='--name {FAMILIES[f][0]}'")))
    for f in sorted(FAMILIES)])
def family(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def info(family) -> dict:
    return pretrained.provenance(FAMILIES[family][0])


def test_the_weights_load_and_match_their_provenance(family, info):
    name, load, load_other, _ = FAMILIES[family]
    head = load(name)
    assert info["family"] == family and info["file"] == f"{name}.pt"
    assert info["parameters"] == sum(p.numel() for p in head.parameters())
    assert not head.training
    other = "rvt" if family == "peract" else "peract"
    with pytest.raises(ValueError, match=f"{family}-style weights, not {other}-style"):
        load_other(name)


def test_provenance_records_a_clean_commit_and_the_named_configuration(family, info):
    name, _, _, module = FAMILIES[family]
    for key in ("config", "demonstrations", "sim_version", "code_commit", "curve", "wall_seconds", "cpu_seconds",
                "final_validation_loss", "best_step", "stop_reason", "torch", "written"):
        assert key in info, key
    assert re.fullmatch(r"[0-9a-f]{40}", info["code_commit"]), f"built from a dirty tree: {info['code_commit']}"
    assert info["sim_version"] == RLBENCH_SIM_VERSION
    assert KeyframeTrainConfig.from_dict(info["config"]) == module.config_for(name), \
        f"the committed weights were not trained with CONFIGS[{name!r}] (make pretrain)"
    assert info["cpu_seconds"] <= 4 * 3600, "pre-training exceeded its cap of 4 CPU-hours"


def test_the_checkpoint_is_the_best_validation_step(info):
    config = KeyframeTrainConfig.from_dict(info["config"])
    curve = info["curve"]
    steps = [p["step"] for p in curve]
    assert steps == sorted(steps) and steps[-1] <= config.steps
    assert info["stop_reason"] in ("budget", "plateau"), info["stop_reason"]
    if info["stop_reason"] == "budget":
        assert steps[-1] == config.steps
    best = next(p for p in curve if p["step"] == info["best_step"])
    assert info["final_validation_loss"]["total"] == pytest.approx(best["val_total"])
    assert best["val_total"] == pytest.approx(min(p["val_total"] for p in curve))


def test_demonstrations_come_from_the_train_and_validation_splits_only(info):
    config = KeyframeTrainConfig.from_dict(info["config"])
    by_split: dict[str, set[tuple[str, int]]] = {"train": set(), "validation": set()}
    for r in info["demonstrations"]:
        assert r["split"] in by_split, r["split"]
        by_split[r["split"]] |= {(r["task"], int(s)) for s in r["seeds"]}
    assert {t for t, _ in by_split["train"]} == set(config.tasks)
    assert all(0 <= s < 10_000 for _, s in by_split["train"])
    assert not {s for _, s in by_split["train"]} & {s for _, s in by_split["validation"]}


def test_all_committed_weights_fit_their_budgets(family):
    name = FAMILIES[family][0]
    sizes = {p.stem: p.stat().st_size for p in DIRECTORY.glob("*.pt")}
    assert sizes[name] < 8e6, f"the {family}-style family's 8 MB: {sizes[name]}"
    # the premise dial's chosen snapshots (weights/dial/) count too: 60 MB for all weights together
    every = {str(p.relative_to(DIRECTORY)): p.stat().st_size for p in DIRECTORY.rglob("*.pt")}
    assert sum(every.values()) < 60e6, f"all weights together exceed 60 MB: {every}"


def test_policies_run_in_the_precision_their_weights_were_trained_in(tmp_path, family):
    """bf16 "trained" reads the provenance, None is this machine's choice (bf16 only with native
    kernels); an explicit choice wins."""
    import json
    import shutil

    name = FAMILIES[family][0]
    trained = bool(pretrained.provenance(name)["config"]["bf16"])
    assert pretrained.inference_bf16("trained", name) is trained
    from uanb.heads.frozen import native_bf16

    assert pretrained.inference_bf16(None, name) is (trained and native_bf16())  # this machine's choice
    assert pretrained.inference_bf16(not trained, name) is (not trained)
    info = pretrained.provenance(name)
    info["config"]["bf16"] = not trained
    shutil.copy(DIRECTORY / f"{name}.pt", tmp_path / f"{name}.pt")
    (tmp_path / f"{name}.json").write_text(json.dumps(info))
    make = pretrained.peract_policy if family == "peract" else pretrained.rvt_policy
    assert make(str(tmp_path / name), bf16="trained").bf16 is (not trained)
    assert make(str(tmp_path / name), bf16=trained).bf16 is trained


def test_a_notebook_names_the_precision_and_a_wrong_name_is_refused(tmp_path):
    """Quick mode runs the heads in fp32 on every CPU, paper mode as they were trained; a live
    study gets the ``bf16`` of the named precision; an unknown name fails with the choices."""
    from uanb.modes import NOTEBOOK_PARAMETERS
    from uanb.studies import cliport
    from uanb.studies.keyframe import run as keyframe_run

    for name in ("04_cliport", "05_peract", "06_rvt", "07_distractors"):
        assert NOTEBOOK_PARAMETERS[name]["quick"]["precision"] == "fp32"
        assert NOTEBOOK_PARAMETERS[name]["paper"]["precision"] == "trained"
    assert [pretrained.bf16_for(p) for p in ("fp32", "bf16", "trained", "auto")] == [False, True, "trained", None]
    assert cliport.study_for("live", tmp_path / "c", tmp_path, precision="fp32").bf16 is False
    assert keyframe_run.study_for("peract", "live", tmp_path / "p", tmp_path, precision="bf16").bf16 is True
    with pytest.raises(ValueError, match="unknown precision 'fp16'; choose one of 'fp32', 'bf16', 'trained'"):
        cliport.study_for("live", tmp_path / "c", tmp_path, precision="fp16")


def test_every_study_a_notebook_opens_gets_its_precision():
    """A ``study_for(`` call in a notebook's code that forgets ``precision=`` would run its head
    as trained (bf16 for CLIPort and PerAct) in quick mode."""
    import json
    from pathlib import Path

    calls = 0
    for path in sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("0[4-7]_*.ipynb")):
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        code = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
        for call in code.split("study_for(")[1:]:
            calls += 1
            assert "precision=precision" in call[:call.index(")")], f"{path.name}: study_for({call[:120]}"
    assert calls >= 6


def test_a_run_directory_holds_one_precision(tmp_path):
    """Spools and fits are keyed by checkpoint, not precision: a second precision is refused, and
    caches from before the precision was recorded are reused with a warning."""
    from uanb.studies.pipeline import INFERENCE_FILE, check_inference

    check_inference(tmp_path, "fp32")
    assert (tmp_path / INFERENCE_FILE).read_text().strip() == "fp32"
    check_inference(tmp_path, "fp32")
    with pytest.raises(ValueError, match="ran in fp32; this policy runs in bf16"):
        check_inference(tmp_path, "bf16")
    legacy = tmp_path / "legacy"
    (legacy / "calibration").mkdir(parents=True)
    with pytest.warns(UserWarning, match="from before the head's precision was recorded"):
        check_inference(legacy, "fp32")
    assert not (legacy / INFERENCE_FILE).exists()
