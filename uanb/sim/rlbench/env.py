"""A Gymnasium-style environment for the RLBench-style tasks: keyframe in, RGB-D and voxels out.

    env = uanb.sim.rlbench.make("stack_blocks")
    obs, info = env.reset(seed=11000)
    while True:
        obs, reward, terminated, truncated, info = env.step(env.oracle_action())
        if terminated or truncated:
            break
    env.close()

An action is a :class:`~uanb.sim.rlbench.keyframe.Keyframe` (or a mapping with its fields, or
an (8,) array); a position outside the workspace cube raises ValueError and is not counted.
The reward is 1 on the keyframe after which the task's success condition holds (the episode
then terminates; ``info["success"]`` is the task's ``is_success``), else 0, as in RLBench; an
episode is truncated after 25 keyframes.

``obs`` (with the default ``observe=True``):

* ``"{camera}_rgb"`` uint8 (128, 128, 3) and ``"{camera}_depth"`` float32 (128, 128) metres,
  for the cameras front, left_shoulder, right_shoulder, overhead (RLBench's keys);
* ``"point_cloud"`` float32 (N, 3) world metres and ``"point_colors"`` uint8 (N, 3): the
  fused cloud inside the workspace cube;
* ``"voxels"``: a :class:`~uanb.sim.rlbench.voxels.VoxelGrid` (PerAct's input);
* ``"views"``: :class:`~uanb.sim.rlbench.views.VirtualViews` (RVT's input);
* ``"instruction"`` str; ``"gripper_pose"`` float (7,) TCP position and xyzw quaternion;
  ``"gripper_open"`` bool; ``"gripper_opening"`` float metres.

``observe`` may also be False (no images: fast expert checks) or a subset of
``{"cameras", "cloud", "voxels", "views"}`` (each implies the ones before it).
``env.timings`` accumulates wall seconds per stage (physics, render, fusion, voxels, views)
for the benchmark.

Each episode is named by its seed. As in the Ravens-style tasks the seed spawns three
generators (:func:`uanb.sim.env.episode_generators`): the scene, the variation and its
description, and the oracle; nothing else is random and nothing reads a clock.
"""

from __future__ import annotations

import time

import numpy as np

from .. import splits
from ..env import episode_generators
from ..world import World
from . import geometry
from .cameras import PointCloud, fuse, make_cameras
from .gripper import Gripper
from .keyframe import Keyframe, Motion
from .physics import RLBENCH_SIM_VERSION
from .tasks.base import RLBenchTask, stay
from .views import render_views
from .voxels import voxelise

STAGES = ("cameras", "cloud", "voxels", "views")
TIMED = ("physics", "render", "fusion", "voxels", "views")


def _stages(observe) -> tuple[str, ...]:
    if observe is True:
        return STAGES
    if not observe:
        return ()
    wanted = set(observe)
    unknown = wanted - set(STAGES)
    if unknown:
        raise ValueError(f"unknown observation stages {sorted(unknown)}; choose from {STAGES}")
    last = max(STAGES.index(s) for s in wanted)
    return STAGES[:last + 1]


class RLBenchEnv:
    """reset(seed) → (obs, info); step(keyframe) → (obs, reward, terminated, truncated, info)."""

    translation_grid = geometry.TRANSLATION_GRID
    rotation_grid = geometry.ROTATION_GRID
    gripper_grid = geometry.GRIPPER_GRID
    collision_grid = geometry.COLLISION_GRID
    view_grid = geometry.VIEW_GRID
    sim_version = RLBENCH_SIM_VERSION

    def __init__(self, task: RLBenchTask, gui: bool = False, observe=True) -> None:
        self.task = task
        self.world = World(gui=gui)
        self.stages = _stages(observe)
        self.cameras = make_cameras()
        self.gripper: Gripper | None = None
        self.motion: Motion | None = None
        self.seed: int | None = None
        self.steps = 0
        self.instruction = ""
        self.descriptions: list[str] = []
        self.timings = {k: 0.0 for k in TIMED}
        self._over = True
        self._plan = None
        self._oracle_rng: np.random.Generator | None = None

    @property
    def name(self) -> str:
        return self.task.name

    @property
    def max_steps(self) -> int:
        return self.task.max_keyframes

    # -- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Build episode ``seed``; ``options={"variation": k}`` fixes the variation."""
        seed = splits.require_seed(seed)
        split = splits.split_of(seed)
        scene_rng, variation_rng, self._oracle_rng = episode_generators(seed)
        variation = int(variation_rng.integers(self.task.variation_count))
        if options and "variation" in options:
            variation = int(options["variation"])
        t0 = time.perf_counter()
        self.world.reset()
        self.descriptions = self.task.reset(self.world, scene_rng, variation)
        self.instruction = self.descriptions[int(variation_rng.integers(len(self.descriptions)))]
        self.gripper = Gripper(self.world)
        self.motion = Motion(self.world, self.gripper, on_step=lambda: self.task.on_step(self.world))
        self.world.settle(min_time=0.25, max_time=0.5)
        self.timings["physics"] += time.perf_counter() - t0
        self._plan = None
        self.seed, self.steps, self._over = seed, 0, False
        info = {"seed": seed, "split": split, "task": self.name, "variation": variation,
                "variation_count": self.task.variation_count, "descriptions": list(self.descriptions),
                "instruction": self.instruction, "max_steps": self.max_steps,
                "sim_version": RLBENCH_SIM_VERSION}
        return self.observe(), info

    def oracle_action(self) -> Keyframe:
        """The expert's next keyframe, from privileged state (the oracle's own generator)."""
        if self._over or self._oracle_rng is None:
            raise RuntimeError("no episode in progress: call reset(seed=...) first")
        if self._plan is None:
            self._plan = self.task.expert(self.world, self.gripper, self._oracle_rng)
        try:
            return next(self._plan)
        except StopIteration:
            return stay(self.gripper)

    def replan_action(self) -> Keyframe:
        """The expert's next keyframe planned afresh from the current state (a new plan replaces
        the one in progress): what a helper supplies mid-episode, after the robot's own steps.
        The task's expert was written for its start state; from another state its first keyframe
        may not reach (the step's motion status tells)."""
        if self._over or self._oracle_rng is None:
            raise RuntimeError("no episode in progress: call reset(seed=...) first")
        self._plan = self.task.expert(self.world, self.gripper, self._oracle_rng)
        try:
            return next(self._plan)
        except StopIteration:
            return stay(self.gripper)

    def step(self, action):
        """Execute one keyframe; reward 1 (and terminated) once the task succeeds."""
        if self._over:
            raise RuntimeError("the episode is over (or never started): call reset(seed=...)")
        keyframe = Keyframe.parse(action)
        t0 = time.perf_counter()
        result = self.motion.execute(keyframe)
        success = self.task.is_success(self.world, self.gripper)
        self.timings["physics"] += time.perf_counter() - t0
        self.steps += 1
        terminated = success
        truncated = not terminated and self.steps >= self.max_steps
        self._over = terminated or truncated
        info = {"motion": result.status, "physics_steps": result.steps,
                "held": result.held.name if result.held is not None else None,
                "position_error": result.error, "success": success, "step": self.steps,
                "instruction": self.instruction}
        return self.observe(), float(success), terminated, truncated, info

    # -- observation -----------------------------------------------------------------------
    def observe(self) -> dict:
        """The current observation (rendered now; see the module docstring)."""
        pos, quat = self.gripper.pose()
        obs = {"instruction": self.instruction, "gripper_pose": np.concatenate([pos, quat]),
               "gripper_open": bool(self.gripper.is_open), "gripper_opening": self.gripper.opening()}
        if not self.stages:
            return obs
        t = time.perf_counter()
        images = {name: cam.render(self.world.client) for name, cam in self.cameras.items()}
        t, self.timings["render"] = time.perf_counter(), self.timings["render"] + time.perf_counter() - t
        for name, (rgb, depth) in images.items():
            obs[f"{name}_rgb"], obs[f"{name}_depth"] = rgb, depth
        if "cloud" in self.stages:
            cloud = fuse(self.cameras, images)
            obs["point_cloud"], obs["point_colors"] = cloud.points, cloud.colors
            t, self.timings["fusion"] = time.perf_counter(), self.timings["fusion"] + time.perf_counter() - t
            if "voxels" in self.stages:
                obs["voxels"] = voxelise(cloud)
                t, self.timings["voxels"] = time.perf_counter(), self.timings["voxels"] + time.perf_counter() - t
                if "views" in self.stages:
                    obs["views"] = render_views(cloud)
                    self.timings["views"] += time.perf_counter() - t
        return obs

    @staticmethod
    def cloud_of(obs: dict) -> PointCloud:
        return PointCloud(obs["point_cloud"], obs["point_colors"])

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> "RLBenchEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
