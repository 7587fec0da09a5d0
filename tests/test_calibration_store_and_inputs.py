"""Nothing a user does loses work, and bad input gets a clear error: the calibration store under
concurrent writers and hand edits, PolicyCalibration's head selection, the student destination."""

from __future__ import annotations

import json
import multiprocessing as mp

import numpy as np
import pytest

from uanb.calibration.policy import CalibrationStore, PolicyCalibration


def _fitted(task: str, n: int = 5) -> PolicyCalibration:
    cal = PolicyCalibration("ckpt", task, n)
    cal.temperatures_ = {"pick": 1.5}
    return cal


def _writer(path: str, worker: int, puts: int) -> None:
    store = CalibrationStore(path)
    for k in range(puts):
        store.put(_fitted(f"w{worker}-{k}"))


def test_concurrent_writers_keep_every_entry(tmp_path):
    path = str(tmp_path / "calibration.json")
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(path, w, 30)) for w in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    assert len(json.loads(open(path).read())) == 120, "concurrent puts lost entries"


@pytest.mark.parametrize("bad, match", [
    ({"temperatures": {"pick": float("nan")}}, "finite number > 0"),
    ({"temperatures": {"pick": -1.0}}, "finite number > 0"),
    ({"temperatures": {"pick": 0}}, "finite number > 0"),
    ({"temperatures": {"pick": float("inf")}}, "finite number > 0"),
    ({"shared": "false"}, "true or false"),
    ({"task": "other"}, "edited by hand"),
])
def test_a_hand_edited_entry_is_refused_with_its_file_and_key(tmp_path, bad, match):
    store = CalibrationStore(tmp_path / "calibration.json")
    store.put(_fitted("t"))
    data = json.loads(store.path.read_text())
    (key, entry), = data.items()
    entry.update(bad)
    store.path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=match) as err:
        store.get("ckpt", "t", 5)
    assert str(store.path) in str(err.value)


@pytest.mark.parametrize("payload", ["[]", "null", "3"])
def test_a_store_file_that_holds_no_object_is_refused(tmp_path, payload):
    path = tmp_path / "calibration.json"
    path.write_text(payload)
    with pytest.raises(ValueError, match="not a calibration store"):
        CalibrationStore(path).get("ckpt", "t", 5)


def _data(rng, heads=("pick",)):
    return {h: (rng.standard_normal((40, 6)), rng.integers(0, 6, 40)) for h in heads}


def test_asked_for_heads_without_data_and_a_string_of_heads_are_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"\['place'\] were asked for"):
        PolicyCalibration("c", "t", 5, heads=("pick", "place")).fit(_data(rng))
    with pytest.raises(ValueError, match="tuple of head names"):
        PolicyCalibration("c", "t", 5, heads="pick").fit(_data(rng))


def test_a_fit_that_fails_on_its_second_head_leaves_the_calibration_unfitted():
    rng = np.random.default_rng(0)
    data = _data(rng, ("pick", "place"))
    data["place"] = (data["place"][0], np.full(40, 99))  # targets off the grid
    cal = PolicyCalibration("c", "t", 5)
    with pytest.raises(ValueError):
        cal.fit(data)
    assert not cal.fitted and cal.temperatures_ == {}


def test_student_editions_are_never_written_into_the_instructor_notebooks(tmp_path):
    from uanb.artifacts import repo_root
    from uanb.repro.coursework import check_destination

    with pytest.raises(ValueError, match="inside the instructor notebooks"):
        check_destination(repo_root() / "notebooks", ["01_calibration_and_ece.ipynb"])
    with pytest.raises(ValueError, match="inside the instructor notebooks"):
        check_destination(repo_root() / "notebooks" / "sub", ["a.ipynb"])
    (tmp_path / "a.ipynb").write_text("{}")
    with pytest.raises(ValueError, match="--force"):
        check_destination(tmp_path, ["a.ipynb"])
    check_destination(tmp_path, ["a.ipynb"], force=True)
    check_destination(tmp_path / "new", ["a.ipynb"])


def test_the_student_command_refuses_the_notebooks_folder_with_one_line(capsys):
    from uanb import __main__ as cli

    assert cli.main(["student", "--dest", "notebooks"]) == 2
    err = capsys.readouterr().err
    assert "inside the instructor notebooks" in err and "Traceback" not in err
