"""calibrate-outputs / select-outputs / export-native: the kit's heads exported in the native
layouts, read back from files, give the targets the kit's own calibration uses and the
temperatures the kit fits; selections, conformal asks and the refusals of bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uanb.__main__ import main
from uanb.calibration import PolicyCalibration
from uanb.outputs.calibrate import joined
from uanb.outputs.export import export_native
from uanb.outputs.formats import read_layout

TASK = "put-block-in-bowl-seen-colors"


@pytest.fixture(scope="module")
def cliport_export(tmp_path_factory):
    root = tmp_path_factory.mktemp("byo")
    export_native("cliport", TASK, 3, root / "cal", log=lambda *_: None)
    export_native("cliport", TASK, 4, root / "conf", start=3, log=lambda *_: None)
    return root


def _kit_targets(family: str, task: str, n: int, start: int = 0):
    """The kit's own calibration targets and logits on the same demonstrations (spooling's path)."""
    from uanb.heads import pretrained
    from uanb.sim.demos import expert_episodes, seed_budget

    if family == "cliport":
        policy, env = pretrained.cliport_policy(), None
    else:
        import uanb.sim.rlbench as rlb

        policy = pretrained.peract_policy()
        env = rlb.make(task, observe=("voxels",))
    run = expert_episodes(task, seeds=seed_budget("calibration", n, start), n=n, record=policy.calibration_logits,
                          begin=lambda seed: policy.begin_episode(task, seed), env=env)
    rows = [s.record for e in run for s in e.steps]
    if env is not None:
        env.close()
    return {h: (np.stack([r[h][0] for r in rows]), np.array([r[h][1] for r in rows])) for h in rows[0]}


def test_the_exported_cliport_files_give_the_kits_targets_and_temperatures(cliport_export, tmp_path):
    recorded, j = joined(cliport_export / "cal" / "outputs", cliport_export / "cal" / "demos", "cliport")
    assert recorded.layout.pixel_origin == "centre"
    kit = _kit_targets("cliport", TASK, 3)
    np.testing.assert_array_equal(j["data"]["pick"][1], kit["pick"][1])
    kit_place = np.unravel_index(kit["place"][1], (36, 320, 160))
    ours = np.unravel_index(j["data"]["place"][1], (36, 320, 160))
    np.testing.assert_array_equal(ours[0], (-kit_place[0]) % 36)  # CLIPort's rotation sense
    np.testing.assert_array_equal(ours[1:], kit_place[1:])
    out = tmp_path / "cal"
    assert main(["calibrate-outputs", "--family", "cliport", "--outputs", str(cliport_export / "cal" / "outputs"),
                 "--demos", str(cliport_export / "cal" / "demos"), "--out", str(out), "--task", TASK]) == 0
    fitted = json.loads((out / "summary.json").read_text())["temperatures"]
    reference = PolicyCalibration("kit", TASK, 3).fit({h: kit[h] for h in ("pick", "place")})
    assert fitted["pick"] == pytest.approx(reference.temperature("pick"), rel=1e-5)
    assert fitted["place"] == pytest.approx(reference.temperature("place"), rel=1e-5)
    assert (out / "reliability.png").is_file() and "| pick | fitted |" in (out / "reliability.md").read_text()


def test_select_outputs_writes_greedy_and_ua_choices_and_conformal_asks(cliport_export, tmp_path):
    cal = tmp_path / "cal"
    main(["calibrate-outputs", "--outputs", str(cliport_export / "cal" / "outputs"),
          "--demos", str(cliport_export / "cal" / "demos"), "--out", str(cal)])
    outputs = cliport_export / "cal" / "outputs"
    for method, extra in (("greedy", []), ("ua", ["--tau", "0.009375"])):
        out = tmp_path / method
        assert main(["select-outputs", "--outputs", str(outputs), "--calibration", str(cal / "calibration.json"),
                     "--method", method, *extra, "--out", str(out), "--conformal", "0.25",
                     "--conformal-outputs", str(cliport_export / "conf" / "outputs"),
                     "--conformal-demos", str(cliport_export / "conf" / "demos")]) == 0
        lines = [json.loads(x) for x in (out / "selections.jsonl").read_text().splitlines()]
        assert len(lines) == len(list(outputs.glob("*.npz")))
        for line in lines:
            assert set(line["conformal"]) == {"alpha", "set_size", "ask"} and line["conformal"]["set_size"] >= 0
        if method == "greedy":
            z = np.load(outputs / lines[0]["file"])["attention"].reshape(320, 160)
            assert tuple(lines[0]["cells"]["pick"]) == np.unravel_index(z.argmax(), z.shape)
            assert not any(line["pick_changed"] for line in lines)


def test_conformal_demonstrations_that_fitted_the_temperature_are_refused(cliport_export, tmp_path, capsys):
    cal = tmp_path / "cal"
    main(["calibrate-outputs", "--outputs", str(cliport_export / "cal" / "outputs"),
          "--demos", str(cliport_export / "cal" / "demos"), "--out", str(cal)])
    code = main(["select-outputs", "--outputs", str(cliport_export / "cal" / "outputs"),
                 "--calibration", str(cal / "calibration.json"), "--out", str(tmp_path / "s"), "--conformal", "0.2",
                 "--conformal-outputs", str(cliport_export / "cal" / "outputs"),
                 "--conformal-demos", str(cliport_export / "cal" / "demos")])
    assert code == 2 and "disjoint from the temperature fit" in capsys.readouterr().err


def test_bad_files_are_refused_with_messages_that_name_the_format(cliport_export, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["calibrate-outputs", "--outputs", str(empty), "--demos", str(empty)]) == 2
    assert "layout.json" in capsys.readouterr().err
    assert main(["calibrate-outputs", "--family", "peract", "--outputs", str(cliport_export / "cal" / "outputs"),
                 "--demos", str(cliport_export / "cal" / "demos")]) == 2
    assert "holds cliport outputs, not peract" in capsys.readouterr().err
    partial = tmp_path / "demos"
    partial.mkdir()
    lines = (cliport_export / "cal" / "demos" / "demos.jsonl").read_text().splitlines()
    (partial / "d.jsonl").write_text("\n".join(lines[:-1]) + "\n")
    assert main(["calibrate-outputs", "--outputs", str(cliport_export / "cal" / "outputs"),
                 "--demos", str(partial), "--out", str(tmp_path / "c")]) == 2
    assert "have no expert step" in capsys.readouterr().err
    assert main(["select-outputs", "--outputs", str(cliport_export / "cal" / "outputs"), "--calibration",
                 str(tmp_path / "missing.json"), "--method", "ua"]) == 2
    assert "calibration.json that calibrate-outputs wrote" in capsys.readouterr().err


def test_the_exported_peract_files_give_the_kits_keyframe_targets(tmp_path):
    task = "close_jar"
    export_native("peract", task, 1, tmp_path, log=lambda *_: None)
    recorded = read_layout(tmp_path / "outputs", "peract")
    assert recorded.layout.voxels == 50
    _, j = joined(tmp_path / "outputs", tmp_path / "demos", "peract")
    kit = _kit_targets("peract", task, 1)
    for head in ("translation", "rot_x", "rot_y", "rot_z", "gripper"):
        np.testing.assert_array_equal(j["data"][head][1], kit[head][1], err_msg=head)
    np.testing.assert_array_equal(j["data"]["collision"][1], 1 - kit["collision"][1])  # PerAct: 1 = ignore
    np.testing.assert_array_equal(j["data"]["translation"][0].reshape(len(kit["translation"][0]), -1),
                                  kit["translation"][0].reshape(len(kit["translation"][0]), -1))


def test_expert_steps_outside_the_layout_and_non_boolean_flags_are_refused_not_clipped():
    from uanb.adapters import CLIPortLayout, PerActLayout
    from uanb.outputs.formats import Recorded, expert_cells

    peract = Recorded("peract", PerActLayout())
    step = {"demo": 0, "step": 0, "euler_deg": [0, 0, 0], "gripper_open": True, "ignore_collisions": False}
    assert expert_cells({**step, "position": [0.2, 0.0, 1.0]}, peract)["translation"] >= 0
    with pytest.raises(ValueError, match="outside the scene bounds"):
        expert_cells({**step, "position": [200.0, 0.0, 1000.0]}, peract)  # millimetres, not metres
    with pytest.raises(ValueError, match=r"outside \[0, 100\)"):
        expert_cells({**step, "voxel": [500, -1, 3]}, peract)
    with pytest.raises(ValueError, match="must be true or false"):
        expert_cells({**step, "position": [0.2, 0.0, 1.0], "gripper_open": "no"}, peract)
    cliport = Recorded("cliport", CLIPortLayout())
    with pytest.raises(ValueError, match="outside the heightmap"):
        expert_cells({"demo": 0, "step": 0, "pick": [0.9, 0.0]}, cliport)
    with pytest.raises(ValueError, match="needs 'place_theta'"):
        expert_cells({"demo": 0, "step": 0, "pick": [0.5, 0.0], "place": [0.5, 0.1]}, cliport)


def test_decode_refuses_cells_outside_a_small_heads_range_and_yaw_stays_in_half_open_pi():
    from uanb.adapters import CLIPortLayout, PerActLayout

    cells = {"translation": (1, 2, 3), "rot_x": (0,), "rot_y": (0,), "rot_z": (0,), "gripper": (1,), "collision": (0,)}
    with pytest.raises(ValueError, match=r"rot_x: a cell is one integer in \[0, 72\)"):
        PerActLayout().decode({**cells, "rot_x": (80,)})
    with pytest.raises(ValueError, match=r"gripper: a cell is one integer in \[0, 2\)"):
        PerActLayout().decode({**cells, "gripper": (2,)})
    assert CLIPortLayout().decode((0, 0), (18, 0, 0))["place_yaw"] == pytest.approx(np.pi)


def test_select_outputs_refuses_a_calibration_of_other_outputs(cliport_export, tmp_path, capsys):
    import shutil

    cal = tmp_path / "cal"
    main(["calibrate-outputs", "--outputs", str(cliport_export / "cal" / "outputs"),
          "--demos", str(cliport_export / "cal" / "demos"), "--out", str(cal)])
    other = tmp_path / "other"
    shutil.copytree(cliport_export / "cal" / "outputs", other)
    layout = json.loads((other / "layout.json").read_text())
    (other / "layout.json").write_text(json.dumps({**layout, "pixel_origin": "corner"}))
    assert main(["select-outputs", "--outputs", str(other), "--calibration", str(cal / "calibration.json"),
                 "--out", str(tmp_path / "s")]) == 2
    assert "was fitted for checkpoint" in capsys.readouterr().err
