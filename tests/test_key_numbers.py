"""The key numbers of each notebook's quick-mode run, against stated values and tolerances.

The numbers come from the one quick-mode execution per notebook that ``test_notebooks.py``
checks under nbval (the ``checked_run`` fixture), so nothing runs twice. ``make test-kernels``
runs this file again under other CPU kernel paths (``uanb/repro/kernel_paths.py``): a number that
moves there depends on how the CPU sums floats and must be computed more stably, not rounded.

Tolerances, by where a number comes from:

- ``EXACT``: counts, grid indices, decisions and values the notebook rounds on purpose
  (notebook 02 rounds a few ratios to the digits its lesson quotes);
- ``CONVEX``: a fit with a unique optimum (temperature scaling, the random-feature
  classifier), solved to a gradient below 1e-12: equal to about 1e-8 on any summation order;
- ``PHYSICS``: pybullet episodes (no BLAS: the same binary gives the same bits), and averages
  of them;
- ``FP32``: the CLIPort-style head's fp32 probe loss (a sum over many pixels: about 1e-7 apart
  between kernel paths) and its temperatures on fp32 logits (quick mode runs every head in
  fp32, ``uanb.modes.STUDY_INFERENCE``; the bf16 temperatures were 1e-3 away);
- ``KEYFRAME_T``: the PerAct- and RVT-style heads' fp32 temperatures. Measured in the two-task
  quick study: the PerAct-style one was 1.1767087 on the default path of a 2-core AVX2 AMD EPYC
  and 1.1769770 on both alternative paths (which agree to 1e-7); the one-task quick study
  (reach_target) gives 1.1474484 on the default path, and both alternative paths pass within
  this tolerance; where between point cloud and logits the paths part is not pinned down;
- ``EPISODES``: rewards of the head's quick-mode episodes. Each step is an argmax over fp32
  maps; on every kernel path tried here every episode came out the same, so they are compared
  exactly. A near-tie that breaks the other way on some CPU would change one episode, and this
  test then names the number that moved (the README says why a live rerun agrees only
  statistically).
"""

from __future__ import annotations

import math

import pytest
from notebook_cases import NOTEBOOK_CASES

from uanb.repro.reproduce import MANIFEST

EXACT = 0.0
CONVEX = 1e-6
PHYSICS = 1e-9
FP32 = 1e-5
KEYFRAME_T = 1e-3
EPISODES = 0.0

EXPECTED: dict[str, dict[str, tuple[float, float]]] = {
    "01_calibration_and_ece": {
        "classifier_temperature": (13.125583406013, CONVEX),
        "classifier_ece_before": (0.123132392568, CONVEX),
        "classifier_ece_after": (0.027191185503, CONVEX),
        "heatmap_temperature": (3.954733627844, CONVEX),
        "heatmap_ece_before": (0.302478296052, CONVEX),
        "heatmap_ece_after": (0.047255539256, CONVEX),
    },
    "02_uncertainty_aware_selection": {
        "toy_greedy_row": (10, EXACT),
        "toy_greedy_col": (29, EXACT),
        "toy_ua_row": (24, EXACT),
        "toy_ua_col": (14, EXACT),
        "toy_greedy_limit_temperature": (0.2, EXACT),
        "toy_object_temperature": (0.456, EXACT),
        "toy_ua_large_temperature_is_object_centre": (1, EXACT),
        "edge_large_temperature_row": (4, EXACT),
        "sparse_misses_2d": (1, EXACT),
        "sparse_misses_3d": (1, EXACT),
        "sparse_mass_fraction_3d": (0.0004, EXACT),
        "rotation_zero_padding_degrees": (180, EXACT),
        "rotation_wrap_degrees": (0, EXACT),
        "authors_top_k_mass": (0.0040003, EXACT),
        "authors_max_over_min": (1.1527, EXACT),
        "authors_score_count_correlation": (1.0, EXACT),
        "paper_score_count_correlation": (0.8993, EXACT),
    },
    "03_tasks": {
        "block_success_at_centre": (1.0, PHYSICS),
        "block_edge_mm": (25.0, PHYSICS),
        "kit_success_at_centre": (5 / 6, PHYSICS),
        "kit_edge_mm": (23.0, PHYSICS),
        "uncompensated_edge_mm": (8.75, PHYSICS),
        "expert_min_mean_reward": (1.0, PHYSICS),
        "n_tasks": (13, EXACT),
    },
    "03b_rlbench_tasks": {
        "n_tasks": (11, EXACT),
        "n_peract_tasks": (10, EXACT),
        "expert_min_success": (1.0, EXACT),
        "voxel_size_cm": (2.0, PHYSICS),
        "view_size_px": (128, EXACT),
        "view_roundtrip_error_px": (0.499639107260, CONVEX),
        "rollout_keyframes_stack_blocks": (16, EXACT),
    },
    "03c_evaluation_engine": {
        "pick_temperature_first_task": (3.687951537835, CONVEX),
        "missed_picks_greedy": (55, EXACT),
        "missed_picks_ua_t1": (54, EXACT),
        "missed_picks_ua_calibrated": (10, EXACT),
    },
    "04_cliport": {
        "parameters": (1_385_239, EXACT),
        "probe_loss": (8.756671169, FP32),
        "test_episodes_per_task": (2, EXACT),
        "mean_T_pick": (1.100215558600, FP32),
        "mean_T_place": (0.598669577162, FP32),
        "greedy_mean_reward": (0.900000000000, EPISODES + 1e-12),
        "ua_pick_cal_mean_reward": (0.825000000000, EPISODES + 1e-12),
        "tau_ua_pick_cal_px": (5.0, EXACT),
        "authors_window_mean_reward": (0.825000000000, EPISODES + 1e-12),
    },
    "05_peract": {
        "parameters": (1_373_997, EXACT),
        "test_episodes_per_task": (2, EXACT),
        "mean_T": (1.147448374802, KEYFRAME_T),
        "greedy_mean_success": (1.0, EPISODES),
        "sparse_cal_mean_success": (1.0, EPISODES),
        "sparse_T1_mean_success": (0.5, EPISODES),
        "tau_sparse_cal_cm": (5.0, EXACT),
        "real_policy_tasks": (0, EXACT),
    },
    "06_rvt": {
        "parameters": (1_171_021, EXACT),
        "test_episodes_per_task": (2, EXACT),
        "mean_T": (0.976357993289, KEYFRAME_T),
        "greedy_mean_success": (0.5, EPISODES),
        "gaussian_cal_mean_success": (0.5, EPISODES),
        "gaussian_T1_mean_success": (0.5, EPISODES),
        "tau_exact_cal_cm": (5.0, EXACT),
        "real_policy_tasks": (0, EXACT),
    },
    "07_distractors": {
        "test_episodes_per_task": (2, EXACT),
        "greedy_distractor_grasps_replayed": (0, EXACT),
        "ua_avoids_distractor_cases": (0, EXACT),
        "greedy_stack_diff_sizes": (1.0, EPISODES + 1e-12),
        "greedy_assembling_diff_sizes": (0.4, EPISODES + 1e-12),
        "ua_pick_cal_stack_diff_sizes": (1.0, EPISODES + 1e-12),
        "ua_pick_cal_assembling_diff_sizes": (0.1, EPISODES + 1e-12),
    },
    # read from the committed records in both modes: the same numbers as the paper-mode tables
    "08_paper_tables_and_figures": {
        "peract_greedy_success": (0.426, EXACT),
        "rvt_greedy_success": (0.352, EXACT),
        "cliport_greedy_reward": (0.894, EXACT),
        "claims_holding": (0, EXACT),
        "claims_decided": (13, EXACT),
        "test_episodes_read": (48_100, EXACT),
    },
    # the live continuation's row count; the rest from the committed, complete PerAct-style runs
    "09_premise_dial": {
        "quick_rows": (3, EXACT),
        "peract_h1_rho": (1.0, 1e-12),
        "peract_h1_p": (1 / 120, 1e-12),
        "peract_top_level_step": (5000, EXACT),
        "peract_control_median_T": (0.997414983452936, 1e-12),
    },
    # a 20-demonstration pool scored live: counts, and the exact law's mean k / (n + 1) = 10 / 11
    "10_conformal_ask_for_help": {
        "pool_demonstrations": (20, EXACT),
        "validity_rows": (8, EXACT),
        "validity_rows_within_law": (8, EXACT),
        "law_mean_alpha_0_1_n_10": (10 / 11, 1e-12),
        "shift_rows": (0, EXACT),
    },
}


def test_every_promised_key_number_has_a_stated_value():
    stated = {name: set(keys) for name, keys in EXPECTED.items()}
    for spec in MANIFEST:
        missing = set(spec.key_numbers) - stated.get(spec.name, set())
        assert not missing, f"{spec.name}: state the expected value and tolerance of {sorted(missing)} here"


@pytest.mark.parametrize("spec", NOTEBOOK_CASES)
def test_key_numbers_match_their_stated_values(spec, checked_run):
    run = checked_run(spec)
    assert run.passed, f"{spec.name} did not run through under nbval:\n{run.report[-4000:]}"
    numbers = run.key_numbers()
    wrong = []
    for key, (value, tolerance) in EXPECTED[spec.name].items():
        if key not in numbers:
            wrong.append(f"{key}: not written")
            continue
        got = numbers[key]
        if not math.isclose(got, value, rel_tol=tolerance, abs_tol=tolerance):
            wrong.append(f"{key}: {got!r}, expected {value!r} within {tolerance:g}")
    assert not wrong, f"{spec.name}: " + "; ".join(wrong)
