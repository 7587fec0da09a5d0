"""A Gymnasium-style environment around a world and a task.

    env = uanb.sim.make("stack-block-pyramid-seq-seen-colors")
    obs, info = env.reset(seed=11000)
    while True:
        obs, reward, terminated, truncated, info = env.step(env.oracle_action())
        if terminated or truncated:
            break
    env.close()

``obs`` = {"color": uint8 (320, 160, 3), "height": float32 (320, 160) metres above the table,
"instruction": str}; the images follow :mod:`uanb.sim.camera` (rows along y, columns along x).
An action is a :class:`~uanb.sim.suction.PickPlace` (or {"pick": (x, y, yaw), "place": ...},
or a (2, 3) array) in world coordinates; one outside the workspace raises ValueError.

Each episode is named by its seed. The seed feeds three independent generators: the scene,
the distractors (so a ``-diff-sizes`` scene is its plain task's scene plus six cubes) and the
oracle; nothing else is random and nothing reads a clock.
"""

from __future__ import annotations

import numpy as np

from . import splits
from .camera import IMAGE_SHAPE, PICK_GRID, PLACE_GRID
from .physics import SIM_VERSION
from .suction import TILT_LIMIT_DEG, Outcome, PickPlace, PrimitiveResult, SuctionTool, pick_place
from .tasks.base import Task
from .world import Body, World

SCENE, DISTRACTORS, ORACLE = 0, 1, 2


def episode_generators(seed: int) -> tuple[np.random.Generator, ...]:
    """(scene, distractors, oracle) generators of episode ``seed``."""
    children = np.random.SeedSequence(int(seed)).spawn(3)
    return tuple(np.random.Generator(np.random.PCG64(c)) for c in children)


def classify(result: PrimitiveResult, goal_objects: list[Body]) -> Outcome:
    """Name what a pick did, knowing which objects the current goal wants moved."""
    held = result.grasped
    if held is None:
        return Outcome.MISSED
    if any(held.id == b.id for b in goal_objects):
        return Outcome.TILTED if result.tilt_deg > TILT_LIMIT_DEG else Outcome.GRASPED_TARGET
    if held.role == "distractor":
        return Outcome.GRASPED_DISTRACTOR
    return Outcome.GRASPED_OTHER


class TabletopEnv:
    """reset(seed) → (obs, info); step(action) → (obs, reward, terminated, truncated, info)."""

    pick_grid = PICK_GRID
    place_grid = PLACE_GRID
    image_shape = IMAGE_SHAPE
    sim_version = SIM_VERSION

    def __init__(self, task: Task, gui: bool = False, render: bool = True) -> None:
        self.task = task
        self.world = World(gui=gui)
        self.render_observations = render
        self.tool: SuctionTool | None = None
        self.seed: int | None = None
        self.steps = 0
        self.total_reward = 0.0
        self._over = True
        self._oracle_rng: np.random.Generator | None = None

    @property
    def name(self) -> str:
        return self.task.name

    @property
    def max_steps(self) -> int:
        return self.task.max_steps

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Build episode ``seed`` (an int of one split of :mod:`uanb.sim.splits`)."""
        seed = splits.require_seed(seed)
        split, mode = splits.split_of(seed), splits.mode_of(seed)
        scene_rng, distractor_rng, self._oracle_rng = episode_generators(seed)
        self.world.reset()
        self.tool = SuctionTool(self.world)
        self.task.reset(self.world, scene_rng, mode, distractor_rng)
        ph = self.world.physics
        self.world.settle(min_time=ph.reset_settle_time, max_time=2 * ph.reset_settle_time)
        self.seed, self.steps, self.total_reward, self._over = seed, 0, 0.0, False
        info = {"seed": seed, "split": split, "mode": mode, "task": self.name, "sim_version": SIM_VERSION,
                "max_steps": self.max_steps, "n_goals": len(self.task.goals),
                "instruction": self.task.instruction()}
        return self.observe(), info

    def observe(self) -> dict:
        """The current observation (rendered now)."""
        if self.render_observations:
            color, height = self.world.render()
        else:
            color, height = None, None
        return {"color": color, "height": height, "instruction": self.task.instruction()}

    def oracle_action(self) -> PickPlace:
        """The expert's next action, from privileged state (the oracle's own generator)."""
        if self._over or self._oracle_rng is None:
            raise RuntimeError("no episode in progress: call reset(seed=...) first")
        return self.task.expert(self.world, self._oracle_rng)

    def step(self, action):
        """Execute one pick-and-place; reward = change in banked reward (Ravens);
        ``info["success"]`` is the task's :meth:`~uanb.sim.tasks.base.Task.is_success`."""
        if self._over:
            raise RuntimeError("the episode is over (or never started): call reset(seed=...)")
        act = PickPlace.parse(action)
        act.check_workspace()
        instruction = self.task.instruction()
        goal_objects = self.task.goal_objects()
        result = pick_place(self.world, self.tool, act)
        reward = self.task.reward(self.world)
        self.steps += 1
        self.total_reward += reward
        terminated = self.task.done()
        truncated = not terminated and self.steps >= self.max_steps
        self._over = terminated or truncated
        info = {
            "outcome": classify(result, goal_objects),
            "grasped": result.grasped.name if result.grasped is not None else None,
            "touched": [b.name for b in result.touched],
            "released_on": [b.name for b in result.released_on],
            "tilt_deg": result.tilt_deg,
            "instruction": instruction,
            "physics_steps": result.steps,
            "total_reward": self.total_reward,
            "goals_left": len(self.task.goals),
            "success": bool(self.task.is_success()),
            "step": self.steps,
        }
        return self.observe(), float(reward), bool(terminated), bool(truncated), info

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> "TabletopEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
