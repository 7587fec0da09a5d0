"""The synthetic noisy-expert policy on a real Ravens-style task, through the whole engine."""

from __future__ import annotations

from collections import Counter

import pytest

sim = pytest.importorskip("uanb.sim", reason="the simulator extra (pybullet) is not installed")

from uanb.calibration import CalibrationStore  # noqa: E402
from uanb.evaluate import evaluate, greedy, summarize, ua  # noqa: E402
from uanb.evaluate.calibrate import calibrate  # noqa: E402
from uanb.heads.noisy_expert import make_noisy_expert  # noqa: E402

TASK = "stack-block-pyramid-seq-seen-colors"


def test_calibration_recovers_the_noisy_experts_overconfidence(tmp_path):
    temps = calibrate(make_noisy_expert, [TASK], sim.seeds("calibration", 3),
                      CalibrationStore(tmp_path / "calibration.json"), sim.make)
    assert 2.5 < temps[TASK]["pick"] < 6.0  # built with overconfidence 4


def test_engine_records_spike_misses_that_calibrated_ua_avoids(tmp_path):
    from functools import partial

    factory = partial(make_noisy_expert, spike_prob=1.0)
    temps = {TASK: {"pick": 4.0, "place": 1.0}}
    methods = [greedy(), ua(0.008, heads=("pick",))]
    recs = evaluate(factory, [TASK], methods, sim.seeds("validation", 2), tmp_path / "s.jsonl",
                    temperatures=temps, env_factory=sim.make, executor="inline", progress=False)
    outcomes = {m.name: Counter(s["outcome"] for r in recs if r["method"] == m.name for s in r["step_records"])
                for m in methods}
    assert outcomes["greedy"]["missed"] > outcomes["ua_calibrated"]["missed"]
    assert all(r["synthetic"] for r in recs)
    assert all(row["synthetic"] for row in summarize(recs, bootstrap=False))
