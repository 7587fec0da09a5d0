"""The study pipeline of every head family: calibrate → τ sweep → calibration-set size → test.

A :class:`StudyFamily` says what differs between head families (which heads and grids, how
their logits are spooled, the UA variants and τ grid, the policy, the committed
pre-registration); :class:`Study` runs the stages for one family in one run directory, each
stage cached or resumable there:

1. calibration data: :func:`collect` spools each head's logits at the expert's state and the
   expert's flat index, over the first ``n`` successful demonstrations of a split
   (:func:`uanb.sim.demos.expert_episodes`);
2. temperatures: one :class:`~uanb.calibration.PolicyCalibration` per (task, size), kept in the
   run directory's ``calibration.json`` (:class:`~uanb.calibration.CalibrationStore`);
3. the τ sweep on the validation seeds reserved for sweeps: each UA variant gets the τ with
   the best mean validation reward over the tasks it is given (ties → the smaller τ);
4. the calibration-set-size study: held-out ECE and NLL with T fitted on the first n demos;
5. the test stage, seed-major and paired, on development seeds, or on test seeds only after
   a committed pre-registration matches what is about to run.

The family-specific analyses (for CLIPort: pick offsets, failure types, distractor cases) live
beside their family's configuration, not here.
"""

from __future__ import annotations

from .family import (  # noqa: F401
    ECE_BINS,
    SIZE_SUBSETS,
    StudyFamily,
    Variant,
    default_run_dir,
    gain_rows,
    save_json,
    size_gain_method,
    sweep_method,
)
from .fitting import _fit_targets, calibration_rows, fit, fits_view  # noqa: F401
from .heldout import _softmax_rows, heldout_metrics, heldout_nll, heldout_table, reliability  # noqa: F401
from .spooling import HeadData, _collect_dir, collect, spooled_seeds  # noqa: F401
from .study import (  # noqa: F401
    INFERENCE_FILE,
    TARGET_KIND_FILE,
    Study,
    _recorded_setting,
    _test_seeds,
    check_inference,
    check_target_kind,
)
from .sweeps import choose_taus, completed_seeds, sweep, sweep_method_names, sweep_paired_sd  # noqa: F401
