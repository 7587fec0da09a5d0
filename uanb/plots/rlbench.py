"""Figures of the RLBench-style tasks for notebook 03b and the tests.

Every function returns a matplotlib figure, so the notebook and a test draw the same thing:
the four camera images, the fused cloud, the voxel grid, the five virtual views, one first
view per task, and an expert rollout as a strip of camera images. Each figure draws in the kit's
style (:mod:`uanb.plots.style`): no text below :data:`~uanb.plots.style.MIN_FONT_PT`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence

import numpy as np

from ..sim.rlbench.geometry import BOUNDS, CAMERA_NAMES, VIEW_NAMES
from .style import MIN_FONT_PT, rc


def _wrap(text: str, width: int = 30) -> str:
    return "\n".join(textwrap.wrap(text, width))


def cameras_figure(obs: Mapping, depth_max: float = 2.0):
    """The four RGB images (top row) and metric depth images (bottom row) of one observation."""
    import matplotlib.pyplot as plt

    with rc():
        fig, axes = plt.subplots(2, len(CAMERA_NAMES), figsize=(2.4 * len(CAMERA_NAMES), 5.0), squeeze=False)
        for k, name in enumerate(CAMERA_NAMES):
            axes[0, k].imshow(obs[f"{name}_rgb"], interpolation="nearest")
            axes[0, k].set_title(name.replace("_", " "), fontsize=9)
            im = axes[1, k].imshow(obs[f"{name}_depth"], cmap="viridis", vmin=0.0, vmax=depth_max,
                                   interpolation="nearest")
            for ax in axes[:, k]:
                ax.set_xticks([])
                ax.set_yticks([])
        rgb = obs[f"{CAMERA_NAMES[0]}_rgb"]
        axes[0, 0].set_ylabel(f"RGB {rgb.shape[0]} × {rgb.shape[1]} px", fontsize=MIN_FONT_PT)
        axes[1, 0].set_ylabel("depth (m)", fontsize=MIN_FONT_PT)
        fig.colorbar(im, ax=list(axes[1]), fraction=0.02, pad=0.01, label="depth (m)")
        fig.suptitle(_wrap(obs["instruction"], 90), fontsize=9)
    return fig


def _cube_axes(ax, zmax: float = 0.6):
    ax.set_xlim(*BOUNDS[0])
    ax.set_ylim(*BOUNDS[1])
    ax.set_zlim(BOUNDS[2, 0], zmax)
    ax.set_xlabel("x (m)", fontsize=MIN_FONT_PT)
    ax.set_ylabel("y (m)", fontsize=MIN_FONT_PT)
    ax.set_zlabel("z (m)", fontsize=MIN_FONT_PT)
    ax.tick_params(labelsize=MIN_FONT_PT)
    ax.view_init(elev=28, azim=-150)
    ax.set_box_aspect((1, 1, zmax - BOUNDS[2, 0]))


def cloud_and_voxels_figure(points: np.ndarray, colors: np.ndarray, voxels, max_points: int = 12000,
                            zmax: float = 0.6):
    """The fused point cloud (left) and the occupied voxels in their mean colour (right)."""
    import matplotlib.pyplot as plt

    step = max(1, len(points) // max_points)
    pts, cols = points[::step], colors[::step]
    idx = voxels.occupied()
    centres = voxels.centres()
    rgb = voxels.rgb / 255.0
    above = centres[:, 2] > BOUNDS[2, 0] + voxels.size  # hide the table layer
    with rc():
        fig = plt.figure(figsize=(10, 4.6))
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=cols / 255.0, s=0.6, depthshade=False)
        ax.set_title(f"fused point cloud: {len(points)} points", fontsize=9)
        _cube_axes(ax, zmax)
        ax = fig.add_subplot(1, 2, 2, projection="3d")
        ax.scatter(*centres[above].T, c=rgb[above], s=6, marker="s", depthshade=False)
        ax.set_title(f"voxel grid {voxels.voxels}³ at {100 * voxels.size:.0f} cm: {len(idx)} occupied\n"
                     f"({int(above.sum())} above the table)", fontsize=9)
        _cube_axes(ax, zmax)
        fig.tight_layout()
    return fig


def views_figure(views, depth_max: float = 1.0):
    """RVT's five virtual views: RGB (top) and depth from the cube's face (bottom)."""
    import matplotlib.pyplot as plt

    n = len(VIEW_NAMES)
    with rc():
        fig, axes = plt.subplots(2, n, figsize=(2.3 * n, 4.9), squeeze=False)
        for k, name in enumerate(VIEW_NAMES):
            axes[0, k].imshow(views.rgb[k], interpolation="nearest")
            axes[0, k].set_title(name, fontsize=9)
            depth = np.where(views.filled[k], views.depth[k], np.nan)
            im = axes[1, k].imshow(depth, cmap="magma", vmin=0.0, vmax=depth_max, interpolation="nearest")
            for ax in axes[:, k]:
                ax.set_xticks([])
                ax.set_yticks([])
        axes[0, 0].set_ylabel(f"RGB {views.size} × {views.size} px", fontsize=MIN_FONT_PT)
        axes[1, 0].set_ylabel("depth (m)", fontsize=MIN_FONT_PT)
        fig.colorbar(im, ax=list(axes[1]), fraction=0.02, pad=0.01, label="depth (m)")
    return fig


def tasks_figure(first: Mapping[str, Mapping], camera: str = "front"):
    """One camera image of each task's first scene, with its instruction."""
    import matplotlib.pyplot as plt

    n = len(first)
    cols = min(n, 5)
    rows = (n + cols - 1) // cols
    with rc():
        # a little taller a row than before: the instruction under each image is 8 pt, wrapped at 30
        fig, axes = plt.subplots(rows, cols, figsize=(2.5 * cols, 3.3 * rows), squeeze=False)
        for ax in axes.ravel():
            ax.axis("off")
        for ax, (name, obs) in zip(axes.ravel(), first.items()):
            ax.imshow(obs[f"{camera}_rgb"], interpolation="nearest")
            ax.set_title(name, fontsize=MIN_FONT_PT)
            ax.text(0.5, -0.04, _wrap(obs["instruction"], 30), transform=ax.transAxes, ha="center", va="top",
                    fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig


def rollout_figure(rollouts: Mapping[str, Sequence[np.ndarray]], captions: Mapping[str, Sequence[str]] | None = None,
                   max_frames: int = 8):
    """One row per task: the camera image before each keyframe and after the last one."""
    import matplotlib.pyplot as plt

    n = len(rollouts)
    width = min(max_frames, max(len(f) for f in rollouts.values()))
    with rc():
        # larger frames than before: the captions and task names are 8 pt, the captions wrapped at 16
        fig, axes = plt.subplots(n, width, figsize=(1.7 * width, 1.95 * n), squeeze=False)
        for ax in axes.ravel():
            ax.axis("off")
        for r, (name, frames) in enumerate(rollouts.items()):
            picks = np.unique(np.linspace(0, len(frames) - 1, min(width, len(frames))).round().astype(int))
            for c, k in enumerate(picks):
                axes[r, c].imshow(frames[k], interpolation="nearest")
                label = captions[name][k] if captions else f"{k}"
                axes[r, c].set_title(_wrap(label, 16), fontsize=MIN_FONT_PT)
            axes[r, 0].text(-0.08, 0.5, name.replace("_", "\n"), transform=axes[r, 0].transAxes, ha="right",
                            va="center", fontsize=MIN_FONT_PT)
        fig.tight_layout()
    return fig
