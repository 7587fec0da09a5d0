"""The committed CLIPort-style weights (``uanb/heads/weights/<DEFAULT_CLIPORT>.pt``) and their provenance.

These tests fail (they do not skip) when the files are missing: the kit ships them, and
``make pretrain`` rebuilds them. The probe check regenerates 2 validation demonstrations into
a temporary cache (seconds) and scores the weights in fp32.
"""

from __future__ import annotations

import re

import pytest

torch = pytest.importorskip("torch")

from uanb.heads import pretrained  # noqa: E402
from uanb.heads.cliport import CLIPortHead, state_dict_sha256  # noqa: E402
from uanb.sim import SIM_VERSION, splits  # noqa: E402
from uanb.train import cliport  # noqa: E402
from uanb.train.cliport import TrainConfig, config_for  # noqa: E402

NAME = pretrained.DEFAULT_CLIPORT
DIRECTORY = pretrained.weights_dir()
#: what ``make pretrain ARGS="--name NAME"`` trains: the committed weights must come from it
EXPECTED_CONFIG = config_for(NAME)
MAX_BYTES = 25 * 1024 * 1024
CLIPORT_BUDGET = 6 * 1024 * 1024  # the CLIPort-style family's share, leaving room for the other heads


@pytest.fixture(scope="module")
def info() -> dict:
    path = DIRECTORY / f"{NAME}.json"
    assert path.is_file(), f"{path} is missing: train and export the weights with `make pretrain`"
    return pretrained.provenance(NAME, DIRECTORY)


@pytest.fixture(scope="module")
def weights_file(info):
    path = DIRECTORY / info["file"]
    assert path.is_file(), f"{path} is missing: train and export the weights with `make pretrain`"
    return path


@pytest.fixture(scope="module")
def head(weights_file) -> CLIPortHead:
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield pretrained.load_cliport(NAME, DIRECTORY)
    torch.set_num_threads(previous)


def test_the_committed_weights_and_provenance_exist():
    for path in (DIRECTORY / f"{NAME}.pt", DIRECTORY / f"{NAME}.json"):
        assert path.is_file(), f"{path} is missing: train and export the weights with `make pretrain`"


def test_weights_file_is_a_plain_state_dict_loadable_with_weights_only(info, weights_file):
    state = torch.load(weights_file, map_location="cpu", weights_only=True)
    reference = CLIPortHead(**info["architecture"]).state_dict()
    assert isinstance(state, dict) and set(state) == set(reference)
    for key, value in state.items():
        assert isinstance(value, torch.Tensor), key
        assert value.shape == reference[key].shape and value.dtype == reference[key].dtype, key
        assert torch.isfinite(value.float()).all(), key
    # the architecture numbers stored with the weights are the current head's
    assert torch.equal(state["config"], reference["config"])


def test_all_committed_weights_together_are_small(weights_file):
    assert sum(p.stat().st_size for p in DIRECTORY.glob("*.pt")) < MAX_BYTES
    cliport = sum(p.stat().st_size for p in DIRECTORY.glob("cliport*.pt"))
    assert cliport <= CLIPORT_BUDGET, f"the CLIPort-style family's weights take {cliport} bytes"


def test_default_head_reads_the_word_that_names_what_to_pick(head):
    """The sentence vector must change with the picked colour, which comes first in the
    instruction; the first checkpoint's forward GRU all but lost it (spread ≈ 0.04)."""
    colours = ["red", "green", "blue", "yellow", "orange", "purple"]
    assert head.text_encoder == "bigru"
    assert head.sentence_spread([f"put the {c} block on the lightest brown block" for c in colours]) > 0.1
    assert head.sentence_spread([f"move the {c} ring to the middle of the stand" for c in colours]) > 0.1


def test_file_and_state_dict_hashes_match_the_provenance(info, weights_file, head):
    assert info["name"] == NAME and info["file"] == weights_file.name
    assert cliport.file_sha256(weights_file) == info["file_sha256"]
    assert state_dict_sha256(head) == info["state_dict_sha256"]
    assert info["parameters"] == sum(p.numel() for p in head.parameters())
    assert info["vocabulary"] == list(CLIPortHead().tokenizer.vocab)
    assert not head.training


def test_probe_loss_reproduces_the_recorded_probe(info, head, tmp_path, monkeypatch):
    monkeypatch.setenv("UANB_DEMO_CACHE", str(tmp_path))
    recorded = info["probe"]
    assert {"pick", "place", "total", "rows"} <= set(recorded), recorded
    probe = cliport.probe_loss(head)
    assert probe["rows"] == recorded["rows"]
    for key in ("total", "pick", "place"):
        assert probe[key] == pytest.approx(recorded[key], rel=1e-4), key


def test_provenance_records_how_the_weights_were_made(info):
    for key in ("config", "demonstrations", "sim_version", "code_commit", "curve", "wall_seconds",
                "final_validation_loss", "best_step", "torch", "written"):
        assert key in info, key
    assert info["sim_version"] == SIM_VERSION
    assert re.fullmatch(r"[0-9a-f]{40}", info["code_commit"]), f"built from a dirty tree: {info['code_commit']}"
    assert info["wall_seconds"] > 0
    config = TrainConfig.from_dict(info["config"])
    assert {k: v for k, v in config.to_dict().items() if k in info["config"]} == info["config"]
    assert config == EXPECTED_CONFIG, f"the committed weights were not trained with CONFIGS[{NAME!r}] (make pretrain)"


def test_curve_and_final_validation_loss_are_consistent(info):
    config = TrainConfig.from_dict(info["config"])
    curve = info["curve"]
    steps = [p["step"] for p in curve]
    assert steps == sorted(steps) and steps[-1] <= config.steps
    if info.get("stop_reason", "budget") == "budget":
        assert steps[-1] == config.steps  # the whole budget was trained
    else:  # the plateau rule stopped it: the learning rate fell below lr_final
        assert info["stop_reason"] == "plateau" and config.lr_schedule == "plateau", info["stop_reason"]
    assert info["best_step"] < steps[-1], "the best step is the last one: the budget did not reach a minimum"
    assert all(s % config.eval_every == 0 or s == config.steps for s in steps)
    best = next(p for p in curve if p["step"] == info["best_step"])
    final = info["final_validation_loss"]
    assert final["total"] == pytest.approx(best["val_total"])
    assert final["pick"] == pytest.approx(best["val_pick"]) and final["place"] == pytest.approx(best["val_place"])
    assert final["total"] == pytest.approx(min(p["val_total"] for p in curve))
    assert final["total"] == pytest.approx(final["pick"] + final["place"])


def test_demonstrations_come_from_the_train_and_validation_splits_only(info):
    config = TrainConfig.from_dict(info["config"])
    records = info["demonstrations"]
    assert {r["split"] for r in records} == {"train", "validation"}
    kept: dict[tuple[str, str], int] = {}
    seen: dict[tuple[str, str], set[int]] = {}
    repeated: dict[tuple[str, str], int] = {}
    for r in records:
        assert r["task"] in config.tasks and r["sim_version"] == SIM_VERSION
        split = splits.SPLITS[r["split"]]
        assert r["seeds"] and all(s in split for s in r["seeds"]), (r["task"], r["split"])
        if r["split"] == "train":
            assert all(0 <= s <= 9_999 for s in r["seeds"])
        else:  # checkpoint selection has its own validation seeds, disjoint from held-out metrics
            assert all(s in splits.VALIDATION_RANGES["checkpoint"] for s in r["seeds"] + r["discarded_seeds"])
        assert r["kept"] == r["count"] == len(r["seeds"]) == len(set(r["seeds"]))
        assert not set(r["discarded_seeds"]) & set(r["seeds"])
        key = (r["task"], r["split"])
        # an episode two pieces hold is trained on once, and the second piece lists it as repeated
        again = set(r.get("repeated", []))
        assert again <= seen.get(key, set()), f"{key}: repeated seeds not held by an earlier piece"
        assert not seen.setdefault(key, set()) & (set(r["seeds"]) - again), f"{key}: a seed is used twice"
        seen[key] |= set(r["seeds"])
        kept[key] = kept.get(key, 0) + r["kept"]
        repeated[key] = repeated.get(key, 0) + len(again)
    for task in config.tasks:
        assert kept[(task, "train")] == config.demos_per_task, task
        assert kept[(task, "validation")] == config.val_demos_per_task, task
        assert len(seen[(task, "train")]) == config.demos_per_task - repeated.get((task, "train"), 0)
        assert len(seen[(task, "train")]) >= 0.99 * config.demos_per_task, task
