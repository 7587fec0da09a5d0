"""``python -m uanb export-native``: the kit's committed heads' outputs on expert demonstrations,
written in the real models' native layouts with the expert steps — a recorded-outputs directory
and a demonstrations directory (:mod:`uanb.outputs.formats`) that ``calibrate-outputs`` and
``select-outputs`` read, so the path a practitioner's PerAct, RVT or CLIPort takes runs offline.

At every expert state of the first ``n`` successful demonstrations of ``split`` (the kit's
seeds), the head's logits are exported by :mod:`uanb.heads.native` (CLIPort-style: the
transport around the expert's pick, as calibration needs) and the expert's action is written in
world units (metres, PerAct's Euler degrees, CLIPort's θ); a demonstration's id is its seed.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from .formats import write_layout

FAMILIES = ("peract", "rvt", "cliport")


def _recorder(family: str, policy: Any):
    from ..heads import native

    if family == "cliport":
        from ..heads.pick_place import expert_targets
        from ..sim.camera import CAMERA, yaw_to_bin
        from ..sim.suction import PickPlace

        def record(obs, expert_action, env):
            a = PickPlace.parse(expert_action)
            (r, c), _, _ = expert_targets(a)
            arrays = native.cliport_native(policy.pick_logits(obs), policy.place_logits(obs, (r, c)))
            k_cliport = (-yaw_to_bin(a.place[2] - a.pick[2])) % CAMERA.rotation_bins
            step = {"pick": [float(a.pick[0]), float(a.pick[1])], "place": [float(a.place[0]), float(a.place[1])],
                    "place_theta": k_cliport * 2 * np.pi / CAMERA.rotation_bins}
            return arrays, step
        return record

    from ..sim.rlbench.geometry import ROTATION_RESOLUTION
    from ..sim.rlbench.keyframe import Keyframe

    def record(obs, expert_action, env):
        kf = Keyframe.parse(expert_action)
        heads = policy.logits(obs, env.steps)
        arrays = native.peract_native(heads) if family == "peract" else native.rvt_native(heads)
        if family == "rvt":
            arrays["cube_centre"] = np.asarray([native.RVT_CUBE.centre])
            arrays["cube_scale"] = np.asarray([native.RVT_CUBE.scale])
        step = {"position": [float(v) for v in kf.position],
                "euler_deg": [float(b * ROTATION_RESOLUTION - 180.0) for b in kf.rotation],
                "gripper_open": bool(kf.gripper_open), "ignore_collisions": not bool(kf.avoid_collisions)}
        return arrays, step
    return record


def export_native(family: str, task: str, n: int, out: Path, split: str = "calibration", start: int = 0,
                  weights: str | None = None, log: Any = print) -> dict[str, Any]:
    """Write ``out/outputs/`` (layout.json, one ``.npz`` per keyframe) and ``out/demos/demos.jsonl``
    for ``n`` demonstrations of ``task``; returns a summary with the wall time."""
    from ..heads import native, pretrained
    from ..sim.demos import expert_episodes, seed_budget
    from ..threads import torch_threads

    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
    started = time.perf_counter()
    out = Path(out)
    outputs, demos = out / "outputs", out / "demos"
    demos.mkdir(parents=True, exist_ok=True)
    if family == "cliport":
        policy, env = pretrained.cliport_policy(weights or pretrained.DEFAULT_CLIPORT), None
        write_layout(outputs, "cliport", native.CLIPORT_LAYOUT)
    else:
        import uanb.sim.rlbench as rlb

        load = pretrained.peract_policy if family == "peract" else pretrained.rvt_policy
        policy = load(weights) if weights else load()
        env = rlb.make(task, observe=("voxels",) if family == "peract" else ("cloud",))
        write_layout(outputs, family, native.PERACT_LAYOUT if family == "peract" else native.rvt_layout())
    keyframes = 0
    lines = []
    with torch_threads(1):
        run = expert_episodes(task, seeds=seed_budget(split, n, start), n=n, record=_recorder(family, policy),
                              begin=lambda seed: policy.begin_episode(task, seed), env=env)
        for episode in run:
            seed = int(run.kept[-1])  # the demonstration's id: its seed, unique across exports
            for s, step in enumerate(episode.steps):
                arrays, expert = step.record
                np.savez(outputs / f"demo{seed:06d}-step{s:02d}.npz", **arrays, demo=np.array([seed]),
                         step=np.array([s]))
                lines.append(json.dumps({"demo": seed, "step": s, **expert}))
                keyframes += 1
    if env is not None:
        env.close()
    (demos / "demos.jsonl").write_text("\n".join(lines) + "\n")
    summary = {"family": family, "task": task, "split": split, "demonstrations": n, "keyframes": keyframes,
               "seeds": list(run.kept), "seconds": round(time.perf_counter() - started, 1)}
    (out / "export.json").write_text(json.dumps(summary, indent=1) + "\n")
    log(f"{family} {task}: {n} demonstrations, {keyframes} keyframes exported in {summary['seconds']} s to {out}")
    return summary
