"""Every figure of notebooks 01–07 follows the kit's one style (:mod:`uanb.plots.style`).

Each public figure function of :mod:`uanb.plots.calibration`, :mod:`~uanb.plots.cliport`,
:mod:`~uanb.plots.keyframes`, :mod:`~uanb.plots.selection`, :mod:`~uanb.plots.tasks` and
:mod:`~uanb.plots.rlbench` is drawn from a few rows or small arrays made up here: no text of the
figure is below :data:`~uanb.plots.style.MIN_FONT_PT`, and a line, bar or error bar labelled with a
method (an arm of the kit's studies) has that method's colour, :func:`~uanb.plots.style.method_colour`.

Left out: :func:`uanb.plots.tasks.record_frames` (it steps a pybullet scene and draws nothing) and
:func:`uanb.plots.tasks.write_gif` (it only saves :func:`~uanb.plots.tasks.animation`'s frames;
the test of ``animation`` saves its GIF the same way). The marks of a choice on a heatmap (greedy
white, UA sky blue: style.MARK_COLOURS) are drawn to be seen against the colour map, not in the arms'
colours, so the colour check skips the heatmap figures.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.container import BarContainer, ErrorbarContainer  # noqa: E402

from uanb.plots import calibration, cliport, keyframes, rlbench, selection, style, tasks  # noqa: E402

RNG = np.random.default_rng(0)
CLIPORT_ARMS = ["greedy", "ua_pick_T1", "ua_pick_cal", "ua_both_T1", "ua_both_cal", "authors_window"]
CLIPORT_TASKS = ["put-block-in-bowl-seen-colors", "stack-block-pyramid-seq-seen-colors"]


def _styled(fig) -> None:
    """No text of ``fig`` below the minimum; then it is closed."""
    try:
        fig.canvas.draw()  # a drawn figure: tight_layout and tick labels are final
        assert style.smallest_font_pt(fig) >= style.MIN_FONT_PT
    finally:
        plt.close(fig)


def _method_of(label: str) -> str | None:
    """The arm a legend label names (``"greedy"``, ``"ua_pick_cal@5"``, ``"learned head, greedy"``,
    ``"UA (sparse_cal)"``, ``"greedy (median 3.0 mm)"``), or None."""
    for token in re.findall(r"[A-Za-z0-9_]+(?:@[0-9.]+)?", label):
        if token.split("@")[0] in style.METHOD_COLOURS:
            return token
    return None


def _method_colours_match(fig) -> int:
    """Asserts that every labelled line, bar, error bar and histogram of a method has its colour;
    returns how many it checked."""
    checked = 0
    for ax in fig.axes:
        drawn = [(line.get_label(), line.get_color()) for line in ax.lines]
        for container in ax.containers:
            if isinstance(container, BarContainer) and container.patches:
                drawn.append((container.get_label(), container.patches[0].get_facecolor()))
            elif isinstance(container, ErrorbarContainer) and container.lines[0] is not None:
                drawn.append((container.get_label(), container.lines[0].get_color()))
        drawn += [(p.get_label(), p.get_edgecolor() if not p.get_fill() else p.get_facecolor()) for p in ax.patches
                  if not p.get_label().startswith("_")]
        for label, colour in drawn:
            method = _method_of(str(label))
            if method is not None and not str(label).startswith("_"):
                assert to_hex(colour) == to_hex(style.method_colour(method)), (label, colour)
                checked += 1
    return checked


def _reliability_pairs(n: int = 120):
    c = RNG.uniform(0.2, 1.0, n)
    return c, (RNG.random(n) < c).astype(float)


# -- calibration -------------------------------------------------------------------------------


def test_calibration_figures():
    _styled(calibration.reliability_diagrams({"T = 1": _reliability_pairs(), "fitted": _reliability_pairs()},
                                             suptitle="two panels"))
    rows = [{"bins": m, "n": n, "ece_width": 1 / n ** 0.5, "ece_mass": 0.5 / n ** 0.5, "debiased": 0.01}
            for m in (5, 15) for n in (100, 1000)]
    _styled(calibration.ece_bias_figure(rows))
    betas = np.linspace(0.2, 2.0, 20)
    _styled(calibration.nll_convexity_figure(betas, (betas - 1.0) ** 2 + 1.0, 1.0))
    logits = RNG.normal(size=(60, 5))
    labels = RNG.integers(0, 5, 60)
    _styled(calibration.temperature_sweep_figure(logits, labels, [0.5, 1.0, 2.0], n_bins=5, fitted=1.0))
    img = RNG.random((12, 12))
    _styled(calibration.heatmap_panels({"logits": img, "softmax": img / img.sum()},
                                       markers={"logits": [(3, 4, "wx", "expert")]}))


def test_the_reliability_colours_are_the_palette_s():
    fig, ax = plt.subplots()
    calibration.draw_reliability(ax, *_reliability_pairs(), n_bins=5)
    outputs, gap = ax.containers
    assert to_hex(outputs.patches[0].get_facecolor()) == to_hex(style.OKABE_ITO["blue"])
    assert to_hex(gap.patches[0].get_facecolor()) == to_hex(style.OKABE_ITO["vermillion"])
    plt.close(fig)


# -- CLIPort-style study -----------------------------------------------------------------------


def test_cliport_has_no_colours_of_its_own():
    assert not hasattr(cliport, "METHOD_COLOURS")


def test_cliport_training_and_size_figures():
    curve = [{"step": s, "train_pick": 2 / (s + 1), "val_pick": 2.2 / (s + 1), "train_place": 3 / (s + 1),
              "val_place": 3.1 / (s + 1)} for s in (0, 100, 200)]
    _styled(cliport.training_curve_figure(curve, best_step=100))
    _styled(cliport.size_study_figure(*_size_rows(("pick", "place"))))


def _size_rows(heads):
    ece = [{"n_demos": n, "head": h, "event": e, "ece": 0.1 / n, "subset": k}
           for n in (1, 10) for h in heads for e in ("exact", "neighbourhood") for k in (0, 1)]
    gain = [{"n_demos": n, "method": m, "gain": 0.01 * n, "gain_se": 0.01}
            for n in (1, 10) for m in ("greedy", "ua_pick_cal@5|n=1")]
    return ece, gain


def test_cliport_tau_sweep_results_and_offsets_use_the_method_colours():
    chosen = {"ua_pick_cal": 5.0, "ua_both_cal": 3.0}
    rows = [{"task": t, "method": "greedy", "reward": 0.5} for t in CLIPORT_TASKS]
    rows += [{"task": t, "method": f"{v}@{tau:g}", "reward": 0.5 + 0.01 * tau}
             for t in CLIPORT_TASKS for v in chosen for tau in (1, 3, 5)]
    fig = cliport.tau_sweep_figure(rows, chosen, CLIPORT_TASKS)
    assert _method_colours_match(fig) >= 2 * len(chosen) + 1
    _styled(fig)

    results = [{"task": t, "method": m, "reward": 0.6, "reward_se": 0.02, "success": 0.5, "success_se": 0.05}
               for t in CLIPORT_TASKS for m in CLIPORT_ARMS]
    for value in ("reward", "success"):
        fig = cliport.results_figure(results, CLIPORT_TASKS, CLIPORT_ARMS, value=value)
        assert _method_colours_match(fig) == len(CLIPORT_ARMS)
        _styled(fig)

    offsets = {(t, m): RNG.uniform(0, 0.03, 30) for t in CLIPORT_TASKS for m in ("greedy", "ua_pick_cal")}
    fig = cliport.offsets_figure(offsets, CLIPORT_TASKS)
    assert _method_colours_match(fig) == 2 * len(CLIPORT_TASKS)
    _styled(fig)

    bins = [{"method": m, "steps": 10, "low_mm": lo, "high_mm": lo + 5, "success": 0.8, "success_se": 0.1}
            for m in ("greedy", "ua_pick_cal", "authors_window") for lo in (0, 5, 10)]
    expert = [{"object": o, "place": p, "offset_mm": d, "success": 1 - d / 40}
              for o in ("block", "kit shapes") for p in ("compensated", "uncompensated") for d in (0, 10, 20)]
    fig = cliport.offset_success_figure(bins, expert, methods=("greedy", "ua_pick_cal", "authors_window"))
    assert _method_colours_match(fig) == 3
    _styled(fig)


def test_cliport_failures_landings_and_step_figures():
    from uanb.studies.cliport.analysis import FAILURES, LANDINGS

    counts = [{"task": t, "method": m, "steps": 20, **{f: k + 1 for k, f in enumerate(FAILURES)}}
              for t in CLIPORT_TASKS for m in ("greedy", "ua_pick_cal")]
    _styled(cliport.failures_figure(counts, CLIPORT_TASKS))

    rows = [{"tau_px": tau, "selector": sel, "on": LANDINGS[k % len(LANDINGS)], "box_goal_pixels": k / 12}
            for tau in (3.0, 5.0) for sel in ("greedy", "ua") for k in range(12)]
    fig = cliport.landings_figure(rows)
    assert _method_colours_match(fig) >= 4
    _styled(fig)

    image = RNG.integers(0, 255, (16, 32, 3), dtype=np.uint8)
    probs = RNG.random((16, 32)) + 1e-3
    case = {"color": image, "pick_probs": probs / probs.sum(), "greedy_pick": (3, 4), "ua_pick": (5, 6),
            "place_probs": probs / probs.sum(), "place": (8, 9), "rotation_deg": 30.0, "color_after": image,
            "reward": 0.25, "outcome": "placed on the wrong bowl"}
    _styled(cliport.step_figure(case, "packing-shapes · test seed 3 · “pack the letter R in the brown box”"))


# -- keyframe heads ----------------------------------------------------------------------------


def test_keyframe_figures():
    from uanb.studies.keyframe.analysis import FAILURE_KINDS

    probs = RNG.random((8, 8, 8))
    probs /= probs.sum()
    rotations = {label: {axis: np.full(72, 1 / 72) for axis in ("roll", "pitch", "yaw")}
                 for label in ("T = 1", "fitted")}
    _styled(keyframes.translation_outputs_figure(probs, {"greedy": (1, 2, 3), "ua": (2, 2, 3), "expert": (3, 4, 3)},
                                                 rotations))
    _styled(keyframes.size_study_figure(*_size_rows(("translation",))))
    methods = ["greedy", "sparse_T1", "sparse_cal", "exact_T1", "exact_cal", "authors_division"]
    table = [{"task": "close_jar", "method": m, "episodes": 10, **{k: 1 for k in FAILURE_KINDS}} for m in methods]
    _styled(keyframes.failures_figure(table, FAILURE_KINDS, methods))

    rows = [{"task": t, "max_entropy": 2.0 + k, "gain": 0.01 * k}
            for k, t in enumerate(("close_jar", "open_drawer", "put_item_in_drawer", "stack_blocks"))]
    fig = keyframes.entropy_gain_figure(rows, {"rho": 0.4, "ci_low": -0.2, "ci_high": 0.9, "n": 4}, "sparse_cal")
    assert _method_colours_match(fig) == 1
    _styled(fig)

    task_names = ["put_item_in_drawer", "close_jar"]
    tables = {}
    for t in task_names:
        for label in ("T=1", "fitted"):
            (ce, ye), (cn, yn) = _reliability_pairs(), _reliability_pairs()
            tables[(t, "translation", label)] = {"exact_confidence": ce, "exact_correct": ye,
                                                 "neighbourhood_confidence": cn, "neighbourhood_correct": yn}
    _styled(keyframes.heldout_reliability_figure(tables, task_names))


# -- uncertainty-aware selection (notebook 02) --------------------------------------------------


@pytest.fixture(scope="module")
def toy():
    from uanb.teaching import selection_demos as demos

    return demos.toy_heatmap(np.random.default_rng(0))


def test_selection_heatmap_figures(toy):
    from uanb import selection as sel
    from uanb.teaching import selection_demos as demos

    _styled(selection.toy_selection_figure(toy.logits, 1.0, demos.TOY_TAU))
    _styled(selection.tau_temperature_grid(toy.logits[:20, :20], [1.5, 3.0], [0.3, 1.0]))
    _styled(selection.neighbourhood_stencils_figure({"l2": sel.neighbourhood_offsets((11, 11), 5),
                                                     "linf": sel.neighbourhood_offsets((11, 11), 3, "linf")}))
    p = demos.softmax_grid(toy.logits, 1.0)
    search = sel.sparse_search(p, 3.0, k=200, search_size=6)
    _styled(selection.sparse_search_figure(p, search, sel.ua_select(p, 3.0), 3.0))
    _styled(selection.rvt_gaussian_figure(p, demos.rotation_example()))


def test_selection_curve_figures():
    t = np.geomspace(0.01, 100, 30)
    fig = selection.temperature_choice_figure(t, {"spike": np.where(t < 1, 0, 12), "object": np.where(t < 1, 12, 0)},
                                              0.1, 1.0, list(np.where(t < 1, 0, 3)), 3, 3.0, 2.0)
    assert _method_colours_match(fig) == 2  # greedy's two lines
    _styled(fig)
    taus = np.arange(0.5, 20, 0.5)
    curves = {f"{metric}, {kind}": np.maximum(0, 15 - taus - k) for k, (metric, kind)
              in enumerate((m, c) for m in ("l2", "linf", "l1") for c in ("open", "closed"))}
    _styled(selection.tau_sweep_figure(taus, curves, 20.6, 1.0))

    size = 1000
    paper = RNG.random(size)
    paper /= paper.sum()
    authors = np.full(size, 1 / size)
    counts = RNG.integers(1, 50, 40)
    fig = selection.authors_division_figure(paper, authors, counts * 1e-3, counts, counts / size, counts, 2.0, k=100)
    assert to_hex(fig.axes[0].lines[0].get_color()) == to_hex(style.method_colour("sparse_cal"))
    assert to_hex(fig.axes[0].lines[1].get_color()) == to_hex(style.method_colour("authors_division"))
    _styled(fig)

    from uanb.teaching.selection_demos import SPEED_METHODS

    rows = [{"method": m, "side": n, "cells": n ** 3, "seconds": 1e-4 * n * (k + 1)}
            for k, m in enumerate(SPEED_METHODS) for n in (4, 8)]
    _styled(selection.speed_figure(rows))


# -- Ravens-style scenes (notebook 03) ----------------------------------------------------------


def _image(h: int = 20, w: int = 10):
    return RNG.integers(0, 255, (h, w, 3), dtype=np.uint8)


def test_task_scene_figures(tmp_path):
    observations = {name: {"color": _image(), "height": RNG.random((20, 10)) * 0.1,
                           "instruction": "put the red block in the green bowl, then the blue one"}
                    for name in ("put-block-in-bowl-seen-colors", "stack-block-pyramid-seq-unseen-colors")}
    _styled(tasks.scenes_figure(observations))

    action = SimpleNamespace(pick=(0.4, -0.1, 0.0), place=(0.6, 0.2, 0.5))
    steps = [SimpleNamespace(color=_image(), action=action, reward=0.5, outcome="placed on target",
                             instruction="put the red block in the green bowl") for _ in range(2)]
    episode = SimpleNamespace(steps=steps, final_color=_image(), total_reward=1.0,
                              task="put-block-in-bowl-seen-colors", seed=7)
    _styled(tasks.rollout_strip(episode))

    fig, anim = tasks.animation([_image(), _image()], ["pick the block", "place it in the bowl"])
    from matplotlib.animation import PillowWriter

    anim.save(str(tmp_path / "two.gif"), writer=PillowWriter(fps=2))
    _styled(fig)


def test_task_mechanism_figures():
    from uanb.teaching.mechanism import Trial

    trials = [Trial(shape, d, a, comp, d < 0.025, 0.0, d / 2, d < 0.02)
              for shape in ("block", "letter_r") for d in (0.0, 0.01, 0.02, 0.03) for a in (0.0, 1.5)
              for comp in (True, False)]
    _styled(tasks.offset_curve_figure(trials))
    _styled(tasks.offset_curve_figure(trials, {"letters (1)": ["letter_r"]}))
    action = SimpleNamespace(pick=(0.45, -0.2, 0.0))
    cases = [(label, trials[k], _image(), _image(), action) for k, label in ((0, "centred"), (3, "missed"))]
    _styled(tasks.pick_cases_figure(cases))


# -- RLBench-style tasks (notebook 03b) --------------------------------------------------------


def test_rlbench_figures():
    from uanb.sim.rlbench.geometry import BOUNDS, CAMERA_NAMES, VIEW_NAMES

    obs = {"instruction": "put the item in the top drawer"}
    for name in CAMERA_NAMES:
        obs[f"{name}_rgb"] = _image(16, 16)
        obs[f"{name}_depth"] = RNG.random((16, 16)) * 2
    _styled(rlbench.cameras_figure(obs))

    points = RNG.uniform(BOUNDS[:, 0], BOUNDS[:, 1], (200, 3))
    colours = RNG.integers(0, 255, (200, 3))
    centres = RNG.uniform(BOUNDS[:, 0], BOUNDS[:, 1], (30, 3))
    voxels = SimpleNamespace(occupied=lambda: np.arange(30), centres=lambda: centres,
                             rgb=RNG.integers(0, 255, (30, 3)), size=0.05, voxels=20)
    _styled(rlbench.cloud_and_voxels_figure(points, colours, voxels))

    n = len(VIEW_NAMES)
    views = SimpleNamespace(rgb=RNG.random((n, 12, 12, 3)), filled=RNG.random((n, 12, 12)) > 0.3,
                            depth=RNG.random((n, 12, 12)), size=12)
    _styled(rlbench.views_figure(views))

    first = {t: {"front_rgb": _image(16, 16), "instruction": "slide the block to the pink target on the table"}
             for t in ("slide_block_to_color_target", "put_item_in_drawer", "close_jar")}
    _styled(rlbench.tasks_figure(first, camera="front"))

    rollouts = {t: [_image(8, 8) for _ in range(4)] for t in ("put_item_in_drawer", "close_jar")}
    captions = {t: ["0: open", "1: close, avoid", "2: open, avoid", "success"] for t in rollouts}
    _styled(rlbench.rollout_figure(rollouts, captions, max_frames=4))
    _styled(rlbench.rollout_figure(rollouts, None, max_frames=3))


# -- the style is applied and left behind -------------------------------------------------------


def test_a_figure_function_leaves_matplotlib_s_settings_as_they_were():
    before = dict(matplotlib.rcParams)
    _styled(cliport.training_curve_figure([{"step": 0, "train_pick": 1.0, "val_pick": 1.0, "train_place": 1.0,
                                            "val_place": 1.0}]))
    assert dict(matplotlib.rcParams) == before
