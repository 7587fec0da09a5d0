"""Bad input while loading is refused with an error that names the argument or file and what
would be accepted: weights of another head family, a corrupt provenance file, a training
configuration whose ``bf16`` or ``augment`` is not a bool, a truncated or corrupt records file,
and the command line's ``bench`` without a name and ``compare-outputs`` on a missing folder."""

from __future__ import annotations

import dataclasses
import gzip
import json
import re

import pytest

from uanb.__main__ import main as uanb_main
from uanb.bench.__main__ import BENCHMARKS
from uanb.bench.__main__ import main as bench_main
from uanb.evaluate.records import read_compact, write_compact
from uanb.heads import pretrained
from uanb.repro import output_diff
from uanb.train.cliport import TrainConfig
from uanb.train.keyframe_heads import KeyframeTrainConfig

LOADERS = {"cliport": pretrained.load_cliport, "peract": pretrained.load_peract, "rvt": pretrained.load_rvt}


def _write_provenance(directory, name, family=None):
    """A provenance file in ``directory``: the family check comes before the weights file is read."""
    info = {"name": name, "file": f"{name}.pt", "file_sha256": "0" * 64, "state_dict_sha256": "0" * 64,
            "architecture": {}, "vocabulary": []}
    if family is not None:
        info["family"] = family
    (directory / f"{name}.json").write_text(json.dumps(info), encoding="utf-8")


# --- weights: the family of the provenance ------------------------------------------------------

@pytest.mark.parametrize("found, wanted", [(f, w) for f in ("cliport", "peract", "rvt")
                                           for w in ("cliport", "peract", "rvt") if f != w])
def test_every_loader_refuses_weights_of_another_family_naming_weights_and_family(tmp_path, found, wanted):
    # a CLIPort-style provenance has no family field: it counts as "cliport"
    _write_provenance(tmp_path, "some-weights", family=None if found == "cliport" else found)
    with pytest.raises(ValueError, match=f"some-weights: these are {found}-style weights, not {wanted}-style"):
        LOADERS[wanted]("some-weights", tmp_path)


def test_load_cliport_of_the_committed_peract_weights_names_their_family():
    if not (pretrained.weights_dir() / f"{pretrained.DEFAULT_PERACT}.json").is_file():
        pytest.skip("the PerAct-style head is not trained yet")
    with pytest.raises(ValueError, match=r"peract-rlbench11: these are peract-style weights, not cliport-style"
                                         r".*load_peract"):
        pretrained.load_cliport(pretrained.DEFAULT_PERACT)


def test_keyframe_loaders_refuse_the_committed_cliport_weights_that_have_no_family_field():
    if not (pretrained.weights_dir() / f"{pretrained.DEFAULT_CLIPORT}.json").is_file():
        pytest.skip("the CLIPort-style head is not trained yet")
    assert "family" not in pretrained.provenance(pretrained.DEFAULT_CLIPORT)
    for family in ("peract", "rvt"):
        with pytest.raises(ValueError, match=f"these are cliport-style weights, not {family}-style"):
            LOADERS[family](pretrained.DEFAULT_CLIPORT)


@pytest.mark.parametrize("text", ['{"name": "broken", "file": ', "\xff\xfe not text", ""])
def test_a_corrupt_provenance_file_error_names_the_file(tmp_path, text):
    path = tmp_path / "broken.json"
    path.write_bytes(text.encode("latin-1"))
    for load in (pretrained.provenance, *LOADERS.values()):
        with pytest.raises(ValueError, match=re.escape(str(path)) + " is not valid JSON"):
            load("broken", tmp_path)


def test_a_provenance_that_is_not_a_json_object_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "listed.json"
    path.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(ValueError, match=re.escape(str(path)) + " holds a JSON list"):
        pretrained.load_cliport("listed", tmp_path)


# --- training configurations: bf16 and augment are bools -----------------------------------------

@pytest.mark.parametrize("config_class", [TrainConfig, KeyframeTrainConfig])
@pytest.mark.parametrize("field", ["bf16", "augment"])
@pytest.mark.parametrize("value", ["false", "True", 0, 1, None])
def test_training_configs_refuse_a_bf16_or_augment_that_is_not_a_bool(config_class, field, value):
    with pytest.raises(ValueError, match=f"^{field} must be True or False"):
        config_class(**{field: value})
    with pytest.raises(ValueError, match=f"^{field} must be True or False"):
        dataclasses.replace(config_class(), **{field: value})
    with pytest.raises(ValueError, match=f"^{field} must be True or False"):
        config_class.from_dict({**config_class().to_dict(), field: value})


@pytest.mark.parametrize("config_class", [TrainConfig, KeyframeTrainConfig])
def test_training_configs_still_take_real_bools(config_class):
    config = config_class(bf16=False, augment=False)
    assert config.bf16 is False and config.augment is False
    assert config_class.from_dict(config.to_dict()) == config


# --- committed episode records: truncated or corrupt .jsonl.gz ------------------------------------

def _record(seed: int) -> dict:
    step = {"outcome": "grasped target", "reward": 0.5, "diagnostics": {"pick_offset_m": 0.001},
            "heads": [{"head": "pick", "index": [1, 2], "greedy_index": [1, 2], "confidence": 0.5,
                       "entropy": 1.0, "neighbourhood_mass": 0.9}]}
    return {"task": "stack-block-pyramid-seq-seen-colors", "seed": seed, "method": "greedy", "config_id": "c",
            "checkpoint_hash": "ab" * 32, "reward": 0.5, "success": False, "steps": 1, "truncated": False,
            "step_records": [step]}


@pytest.fixture
def records_file(tmp_path):
    return write_compact(tmp_path / "04_cliport_test.jsonl.gz", [_record(s) for s in range(12000, 12040)])


def _refused(path, what="truncated or corrupt"):
    with pytest.raises(ValueError) as info:
        read_compact(path)
    message = str(info.value)
    assert str(path) in message and what in message and f"git checkout -- {path}" in message, message


def test_a_truncated_records_file_is_refused_naming_it_and_how_to_restore_it(records_file):
    data = records_file.read_bytes()
    assert len(read_compact(records_file)) == 40
    records_file.write_bytes(data[: len(data) // 2])
    _refused(records_file)


def test_a_records_file_that_is_not_gzip_is_refused_naming_it(records_file):
    records_file.write_bytes(b"this is not a gzip file\n" * 4)
    _refused(records_file)


def test_a_records_file_with_damaged_bytes_is_refused_naming_it(records_file):
    data = bytearray(records_file.read_bytes())
    for i in range(20, len(data) - 10, 7):
        data[i] ^= 0x5A
    records_file.write_bytes(bytes(data))
    _refused(records_file)


def test_a_records_file_with_a_line_that_is_not_a_record_is_refused_naming_it_and_the_line(tmp_path):
    path = tmp_path / "records.jsonl.gz"
    good = json.dumps({"v": 1}) + "\n"
    path.write_bytes(gzip.compress(('{"v": 1, "task": "x"\n' + good).encode()))
    _refused(path, "line 1 is not JSON")
    path.write_bytes(gzip.compress(b'{"v": 99}\n'))
    _refused(path, "line 1 is not a compact record")


# --- the command line -----------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["bench"], None], ids=["python -m uanb bench", "python -m uanb.bench"])
def test_bench_without_a_name_lists_every_benchmark(capsys, argv):
    code = uanb_main(argv) if argv else bench_main([])
    out, err = capsys.readouterr()
    assert code in (0, 2)
    for name in BENCHMARKS:
        assert name in out + err, name
    assert "Traceback" not in err


def test_bench_with_an_unknown_name_lists_the_benchmarks_and_exits_2(capsys):
    assert uanb_main(["bench", "no-such-bench"]) == 2
    err = capsys.readouterr().err
    assert "no-such-bench" in err and all(name in err for name in BENCHMARKS)


def _one_line_error(capsys, code, *names):
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("python -m uanb compare-outputs: error:"), lines[0]
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


def test_compare_outputs_of_a_missing_folder_is_one_line_on_stderr_and_exit_2(tmp_path, capsys):
    missing = tmp_path / "no-such-folder"
    for main in (lambda argv: uanb_main(["compare-outputs", *argv]), output_diff.main):
        line = _one_line_error(capsys, main([str(missing), str(tmp_path)]), str(missing))
        assert "does not exist" in line and "output folders" in line
        line = _one_line_error(capsys, main([str(tmp_path), str(missing)]), str(missing))


def test_compare_outputs_of_a_file_instead_of_a_folder_is_one_line_on_stderr_and_exit_2(tmp_path, capsys):
    a_file = tmp_path / "numbers.json"
    a_file.write_text("{}", encoding="utf-8")
    line = _one_line_error(capsys, output_diff.main([str(tmp_path), str(a_file)]), str(a_file))
    assert "is a file" in line


def test_compare_outputs_with_wrong_arguments_is_one_line_on_stderr_and_exit_2(tmp_path, capsys):
    _one_line_error(capsys, output_diff.main([]), "BEFORE AFTER")
    _one_line_error(capsys, output_diff.main([str(tmp_path), str(tmp_path), "--rel-tol", "-0.1"]), "--rel-tol")
    _one_line_error(capsys, output_diff.main([str(tmp_path), str(tmp_path), "--rel-tol", "nan"]), "--rel-tol")


def test_compare_outputs_of_an_unreadable_table_is_one_line_naming_it_and_exit_2(tmp_path, capsys):
    before, after = tmp_path / "before", tmp_path / "after"
    before.mkdir(), after.mkdir()
    (before / "table.csv").write_text("a,b\n1,2\n", encoding="utf-8")
    (after / "table.csv").write_bytes(b"a,b\n\xff\xfe,2\n")
    _one_line_error(capsys, uanb_main(["compare-outputs", str(before), str(after)]), str(after / "table.csv"))


def test_compare_outputs_of_two_good_folders_still_reports_their_differences(tmp_path, capsys):
    before, after = tmp_path / "before", tmp_path / "after"
    before.mkdir(), after.mkdir()
    (before / "table.csv").write_text("a,b\n1,2\n", encoding="utf-8")
    (after / "table.csv").write_text("a,b\n1,3\n", encoding="utf-8")
    assert output_diff.main([str(before), str(after)]) == 1
    assert "table.csv: row 1 (1), b: 2 -> 3" in capsys.readouterr().out
