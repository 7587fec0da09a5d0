"""The kit's committed heads, exported in the real models' native layouts (uanb.heads.native) and
read back through uanb.adapters, choose the same cells as the head's own policy, bit for bit, and
decode to the same world action (to the last bits of float64), for greedy and for UA methods."""

from __future__ import annotations

import numpy as np
import pytest

from uanb import sim
from uanb.evaluate import Decoder, greedy, ua
from uanb.heads import native, pretrained
from uanb.heads.peract import HEADS

KEYFRAME_TEMPERATURES = {h: 1.7 for h in HEADS}


def _rlbench_obs(task: str, seed_index: int = 0):
    import uanb.sim.rlbench as rlb

    env = rlb.make(task, observe=("cloud", "voxels"))
    obs, _ = env.reset(seed=rlb.seeds("validation", seed_index + 1)[seed_index])
    return env, obs


def _read_back(heads, method, temperatures):
    decoder = Decoder(method, temperatures)
    return decoder, {h: decoder.choose(h, m.logits, m.grid).index for h, m in heads.items()}


def _same_keyframe(policy_decoder, cells, action, kit_action):
    own = {c.head: c.index for c in policy_decoder.choices}
    assert {h: own[h] for h in HEADS if h != "collision"} == {h: cells[h] for h in HEADS if h != "collision"}
    assert cells["collision"] == (1 - own["collision"][0],)  # PerAct's index: 1 = ignore collisions
    np.testing.assert_allclose(action.position, kit_action.position, rtol=0, atol=1e-12)
    assert tuple(int(round((e + 180.0) / 5.0)) for e in action.euler_deg) == tuple(kit_action.rotation)
    assert action.gripper_open == kit_action.gripper_open
    assert native.native_collision_to_kit(action.ignore_collisions) == kit_action.avoid_collisions


@pytest.fixture(scope="module")
def peract_policy():
    return pretrained.peract_policy()


@pytest.mark.parametrize("method", [greedy(), ua(0.05, calibrated=True, heads=("translation",), name="exact"),
                                    ua(0.03, calibrated=False, heads=("translation",), name="t1")],
                         ids=["greedy", "ua-5cm", "ua-3cm-T1"])
def test_the_peract_style_head_reads_back_from_peracts_layout(peract_policy, method):
    env, obs = _rlbench_obs("close_jar")
    try:
        own = Decoder(method, KEYFRAME_TEMPERATURES)
        kit_action = peract_policy.act(obs, own, env)
        exported = native.peract_native(peract_policy.logits(obs, env.steps))
        assert exported["q_trans"].shape == (1, 1, 50, 50, 50) and exported["rot_grip_q"].shape == (1, 218)
        heads = native.PERACT_LAYOUT.heads(**exported)[0]
        _, cells = _read_back(heads, method, KEYFRAME_TEMPERATURES)
        _same_keyframe(own, cells, native.PERACT_LAYOUT.decode(cells), kit_action)
    finally:
        env.close()


def test_the_peract_style_sparse_arm_reads_back_too(peract_policy):
    from uanb.studies.keyframe.peract import ua_method

    method = ua_method("sparse_cal", 5.0)
    env, obs = _rlbench_obs("stack_blocks")
    try:
        own = Decoder(method, KEYFRAME_TEMPERATURES)
        kit_action = peract_policy.act(obs, own, env)
        heads = native.PERACT_LAYOUT.heads(**native.peract_native(peract_policy.logits(obs, env.steps)))[0]
        _, cells = _read_back(heads, method, KEYFRAME_TEMPERATURES)
        _same_keyframe(own, cells, native.PERACT_LAYOUT.decode(cells), kit_action)
    finally:
        env.close()


def test_the_rvt_style_head_reads_back_from_rvts_layout_and_projection():
    from uanb.studies.keyframe.rvt import ua_method

    policy = pretrained.rvt_policy()
    layout = native.rvt_layout()
    env, obs = _rlbench_obs("close_jar")
    try:
        for method in (greedy(), ua_method("exact_cal", 3.0), ua_method("gaussian_cal", 3.0)):
            own = Decoder(method, KEYFRAME_TEMPERATURES)
            kit_action = policy.act(obs, own, env)
            exported = native.rvt_native(policy.logits(obs, env.steps))
            assert exported["trans"].shape == (1, 5, 128, 128) and exported["feat"].shape == (1, 220)
            heads = layout.heads(**exported, cubes=native.RVT_CUBE)[0]
            _, cells = _read_back(heads, method, KEYFRAME_TEMPERATURES)
            _same_keyframe(own, cells, layout.decode(cells, native.RVT_CUBE), kit_action)
    finally:
        env.close()


def test_the_rvt_layout_projects_the_candidates_where_the_kits_views_do():
    from uanb.sim.rlbench.geometry import TRANSLATION_GRID, voxel_to_world
    from uanb.sim.rlbench.views import project

    layout = native.rvt_layout()
    centres = voxel_to_world(np.stack(np.indices(TRANSLATION_GRID.shape), axis=-1))
    np.testing.assert_allclose(layout.pixels(layout.points()), project(centres, 128)[0] - 0.5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(native.RVT_CUBE.to_world(layout.points()), centres, rtol=0, atol=1e-12)


@pytest.mark.parametrize("variant", ["greedy", "ua_pick_cal", "ua_both_cal"])
def test_the_cliport_style_head_reads_back_from_cliports_layout(variant):
    from uanb.studies.cliport.family import ua_method

    method = greedy() if variant == "greedy" else ua_method(variant, 3)
    temperatures = {"pick": 1.3, "place": 0.9}
    policy = pretrained.cliport_policy()
    with sim.make("put-block-in-bowl-seen-colors", render=True) as env:
        obs, _ = env.reset(seed=sim.splits.seeds("validation", 1)[0])
        own = Decoder(method, temperatures)
        kit_action = policy.act(obs, own, env)
        pick_cell = own.choices[0].index
        exported = native.cliport_native(policy.pick_logits(obs), policy.place_logits(obs, pick_cell))
        assert exported["attention"].shape == (1, 320 * 160) and exported["transport"].shape == (1, 36, 320, 160)
        layout = native.CLIPORT_LAYOUT
        decoder = Decoder(method, temperatures)
        pick = decoder.choose("pick", *layout.pick(exported["attention"]))
        place = decoder.choose("place", *layout.place(exported["transport"]))
        assert pick.index == pick_cell
        k = own.choices[1].index[0]
        assert place.index == ((-k) % 36, *own.choices[1].index[1:])
        out = layout.decode(pick.index, place.index)
        assert out["pick_xy"] == pytest.approx(kit_action.pick[:2], abs=1e-12)
        assert out["place_xy"] == pytest.approx(kit_action.place[:2], abs=1e-12)
        assert np.angle(np.exp(1j * (out["place_yaw"] - kit_action.place[2]))) == pytest.approx(0.0, abs=1e-9)
