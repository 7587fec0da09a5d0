"""Figures of the simulator for notebook 03 and the tests: scenes, rollouts, the offset curve.

Every function returns a matplotlib figure (or writes a GIF) so the notebook and a test draw
the same thing. Images are shown as a top view in metres: x to the right, y up
(``origin="lower"`` with the workspace as extent), matching :mod:`uanb.sim.camera`. Each figure
draws in the kit's style (:mod:`uanb.plots.style`): no text below
:data:`~uanb.plots.style.MIN_FONT_PT`, colours from the Okabe–Ito palette.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence

import numpy as np

from ..sim.camera import BOUNDS
from ..teaching.mechanism import Trial, success_curve
from .calibration import REFERENCE_COLOUR, SERIES_COLOURS
from .style import MIN_FONT_PT, OKABE_ITO, rc

EXTENT = (BOUNDS[0, 0], BOUNDS[0, 1], BOUNDS[1, 0], BOUNDS[1, 1])


def _top_view(ax, image, cmap=None, vmax=None):
    ax.imshow(image, origin="lower", extent=EXTENT, cmap=cmap, vmin=0 if vmax else None, vmax=vmax,
              interpolation="nearest")
    ax.set_xticks([0.25, 0.5, 0.75])
    ax.set_yticks([-0.5, 0.0, 0.5])
    ax.tick_params(labelsize=MIN_FONT_PT)


def _wrap(text: str, width: int = 28) -> str:
    return "\n".join(textwrap.wrap(text, width))


def scenes_figure(observations: Mapping[str, dict], height_max: float = 0.15):
    """For each task: its colour image and heightmap, with the instruction underneath."""
    import matplotlib.pyplot as plt

    n = len(observations)
    with rc():
        # a little wider a column than before: names and instructions are 8 pt, wrapped at 20 characters
        fig, axes = plt.subplots(2, n, figsize=(2.1 * n, 7.6), squeeze=False)
        for k, (name, obs) in enumerate(observations.items()):
            _top_view(axes[0, k], obs["color"])
            axes[0, k].set_title(_wrap(name, 20), fontsize=MIN_FONT_PT)
            _top_view(axes[1, k], obs["height"], cmap="viridis", vmax=height_max)
            axes[1, k].set_xlabel(_wrap(obs["instruction"], 22), fontsize=MIN_FONT_PT)
        axes[0, 0].set_xlabel("x (m)", fontsize=MIN_FONT_PT)
        axes[0, 0].set_ylabel("colour (y, m)", fontsize=MIN_FONT_PT)
        axes[1, 0].set_ylabel(f"height 0–{100 * height_max:.0f} cm (y, m)", fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def rollout_strip(episode, max_frames: int = 8):
    """The episode as a strip: the scene before each step with its pick (×) and place (○)."""
    import matplotlib.pyplot as plt

    steps = episode.steps[:max_frames]
    n = len(steps) + 1
    with rc():
        # wider frames than before and the titles on three lines: they are 8 pt now
        fig, axes = plt.subplots(1, n, figsize=(2.1 * n, 4.8), squeeze=False)
        total = 0.0
        for k, step in enumerate(steps):
            ax = axes[0, k]
            _top_view(ax, step.color)
            (px, py, _), (qx, qy, qyaw) = step.action.pick, step.action.place
            ax.plot(px, py, "x", color="white", ms=7, mew=2)
            ax.plot(qx, qy, "o", mfc="none", mec="white", ms=8, mew=1.5)
            ax.plot([qx, qx + 0.04 * math.cos(qyaw)], [qy, qy + 0.04 * math.sin(qyaw)], color="white", lw=1)
            total += step.reward
            ax.set_title(f"step {k + 1}: {step.outcome}\nreward {step.reward:+.2f}\n(total {total:.2f})",
                         fontsize=MIN_FONT_PT)
            ax.set_xlabel(_wrap(step.instruction, 22), fontsize=MIN_FONT_PT)
        _top_view(axes[0, -1], episode.final_color)
        axes[0, -1].set_title(f"end:\ntotal reward {episode.total_reward:.2f}", fontsize=MIN_FONT_PT)
        axes[0, 0].set_ylabel("y (m)", fontsize=MIN_FONT_PT)
        fig.suptitle(f"{episode.task}, seed {episode.seed} (top view, x and y in m)", fontsize=9)
        fig.tight_layout()
    return fig


def record_frames(env, seed: int, every: int = 40, max_frames: int = 400):
    """Expert rollout of ``env`` from ``seed`` with a colour frame every ``every`` physics steps.

    Returns (frames, captions, total reward). Rendering does not change the physics: the same
    seed gives the same episode with or without frames.
    """
    frames, captions = [], []
    caption = [""]

    def grab(world):
        if len(frames) < max_frames:
            frames.append(world.render()[0])
            captions.append(caption[0])

    obs, _ = env.reset(seed=seed)
    frames.append(obs["color"])
    captions.append(obs["instruction"])
    env.world.observer, env.world.observe_every = grab, every
    try:
        for _ in range(env.max_steps):
            caption[0] = env.task.instruction()
            obs, _, terminated, truncated, _ = env.step(env.oracle_action())
            frames.append(obs["color"])
            captions.append(obs["instruction"])
            if terminated or truncated:
                break
    finally:
        env.world.observer, env.world.observe_every = None, 0
    return frames, captions, env.total_reward


def animation(frames: Sequence[np.ndarray], captions: Sequence[str], interval_ms: int = 120):
    """A matplotlib FuncAnimation of the frames (for a GIF or an inline HTML player)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    with rc():
        # a little wider than before: the caption is 8 pt, wrapped at 28 characters
        fig, ax = plt.subplots(figsize=(2.8, 4.7))
        im = ax.imshow(frames[0], origin="lower", extent=EXTENT, interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        title = ax.set_title(_wrap(captions[0], 28), fontsize=MIN_FONT_PT)
        fig.tight_layout()

    def update(k):
        im.set_data(frames[k])
        title.set_text(_wrap(captions[k], 28))
        return im, title

    anim = FuncAnimation(fig, update, frames=len(frames), interval=interval_ms, blit=False)
    return fig, anim


def write_gif(frames, captions, path, fps: int = 8) -> None:
    """Write the frames as an animated GIF (matplotlib's PillowWriter)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    fig, anim = animation(frames, captions)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)


def offset_curve_figure(trials: Sequence[Trial], kit_groups: Mapping[str, Sequence[str]] | None = None,
                        half_side: float = 0.02, tip_radius: float = 0.0015):
    """Success of one pick-and-place against the pick's distance from the object's centre."""
    import matplotlib.pyplot as plt

    shapes = sorted({t.shape for t in trials})
    groups = {"block (4 cm)": ["block"]} if "block" in shapes else {}
    kit = [s for s in shapes if s != "block"]
    if kit_groups:
        groups.update({k: [s for s in v if s in kit] for k, v in kit_groups.items()})
    elif kit:
        groups[f"kit shapes ({len(kit)})"] = kit
    with rc():
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
        for color, (label, members) in zip(SERIES_COLOURS, groups.items()):
            if not members:
                continue
            for ax, comp in zip(axes, (True, False)):
                offs, rate, grasp, n = success_curve(trials, comp, members)
                if len(offs) == 0:
                    continue
                ax.plot(1000 * offs, rate, "o-", color=color, ms=3.5, label=f"{label}: placed on target")
                ax.plot(1000 * offs, grasp, ":", color=color, lw=1.2, label=f"{label}: grasped")
        for ax, title in zip(axes, ("place compensates the pick offset (oracle)", "place as if the pick were centred")):
            ax.axvline(1000 * half_side, color=REFERENCE_COLOUR, alpha=0.6, lw=0.8, ls="--")
            ax.axvline(1000 * half_side * math.sqrt(2), color=REFERENCE_COLOUR, alpha=0.6, lw=0.8, ls="-.")
            ax.text(1000 * half_side, 0.03, " block edge", fontsize=MIN_FONT_PT, color=REFERENCE_COLOUR, alpha=0.7)
            ax.text(1000 * half_side * math.sqrt(2), 0.12, " block corner", fontsize=MIN_FONT_PT,
                    color=REFERENCE_COLOUR, alpha=0.7)
            ax.set_xlabel("pick distance from the object's centre (mm)")
            ax.set_title(title, fontsize=9)
            ax.set_ylim(-0.03, 1.05)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("fraction of trials")
        axes[0].legend(fontsize=MIN_FONT_PT, loc="lower left")
        fig.tight_layout()
    return fig


def pick_cases_figure(cases, crop: float = 0.09):
    """Centred vs edge vs missed pick on one block: the scene before (pick ×) and after (target ○)."""
    import matplotlib.pyplot as plt

    from ..teaching.mechanism import START, TARGET

    with rc():
        fig, axes = plt.subplots(2, len(cases), figsize=(2.5 * len(cases), 5.2), squeeze=False)
        for k, (label, trial, before, after, action) in enumerate(cases):
            for row, (image, (cx, cy)) in enumerate(((before, START), (after, TARGET[:2]))):
                ax = axes[row, k]
                _top_view(ax, image)
                ax.set_xlim(cx - crop / 2, cx + crop / 2)
                ax.set_ylim(cy - crop / 2, cy + crop / 2)
                ax.set_xticks([])
                ax.set_yticks([])
            px, py, _ = action.pick
            axes[0, k].plot(px, py, "x", color="white", ms=9, mew=2)
            axes[1, k].plot(*TARGET[:2], "o", mfc="none", mec="white", ms=10, mew=1.5)
            axes[1, k].add_patch(plt.Circle(TARGET[:2], 0.01, fill=False, ec=OKABE_ITO["yellow"], lw=1, ls="--"))
            verdict = "on target" if trial.success else ("not grasped" if not trial.grasped else "off target")
            axes[0, k].set_title(f"{label}\n{1000 * trial.offset:.0f} mm from the centre", fontsize=MIN_FONT_PT)
            axes[1, k].set_title(f"{verdict}: {1000 * trial.placed_error:.1f} mm off", fontsize=MIN_FONT_PT)
        axes[0, 0].set_ylabel(f"before: pick × ({100 * crop:g} cm crop)", fontsize=MIN_FONT_PT)
        axes[1, 0].set_ylabel("after: target ○ (1 cm)", fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig
