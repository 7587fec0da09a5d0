"""What every task shares: goals, Ravens' banked reward, free poses, distractors, the expert.

A task is a list of sub-goals whose maxima sum to 1. Only the first unfinished goal is
scored; each step returns the change in banked reward, and a goal is banked (and the next
one starts) once it is within 0.01 of its maximum (Ravens' ``Task.reward``).

* ``pose`` goals: an object matches a target when its xy is within ``pos_eps`` (1 cm; bowls
  5 cm) and its yaw within 15° modulo its symmetry (z is not checked, as in Ravens); a goal
  over several objects and targets scores each object on a distinct target.
* ``zone`` goals (packing): the fraction of the goal objects' box points inside the
  container's footprint.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import ClassVar

import numpy as np

from ..camera import BOUNDS
from ..expert import place_action, sample_pick
from ..objects import COLORS, SEEN_COLORS, UNSEEN_COLORS, Design, distractor_cube, kit_shape
from ..suction import PickPlace
from ..world import Body, World

POS_EPS = 0.01
ROT_EPS = math.radians(15.0)
FREE_POSE_TRIES = 2000


@dataclass
class Goal:
    """One sub-goal: move ``objects`` onto ``targets`` (x, y, yaw), worth ``max_reward``."""

    objects: list[Body]
    targets: list[tuple[float, float, float]]
    max_reward: float
    instruction: str
    metric: str = "pose"  # or "zone"
    zone: tuple[float, float, float, float, float] | None = None  # x, y, yaw, half_x, half_y
    pos_eps: float = POS_EPS
    rot_eps: float = ROT_EPS


def pose_matches(world: World, body: Body, target, pos_eps: float = POS_EPS, rot_eps: float = ROT_EPS) -> bool:
    """Ravens' ``is_match``: xy within ``pos_eps`` and yaw within ``rot_eps`` mod symmetry."""
    x, y, yaw = world.xy_yaw(body)
    if math.hypot(x - target[0], y - target[1]) >= pos_eps:
        return False
    if body.symmetry > 0:
        diff = abs(math.remainder(yaw - target[2], 2 * math.pi)) % body.symmetry
        diff = min(diff, body.symmetry - diff)
        return diff < rot_eps
    return True


def zone_fraction(world: World, bodies: list[Body], zone) -> float:
    """Fraction of the bodies' box points inside the zone's footprint (x, y, yaw, hx, hy)."""
    zx, zy, zyaw, hx, hy = zone
    c, s = math.cos(zyaw), math.sin(zyaw)
    inside = total = 0
    for body in bodies:
        pts = world.world_points(body)
        dx, dy = pts[0] - zx, pts[1] - zy
        u, v = c * dx + s * dy, -s * dx + c * dy
        inside += int(np.sum((np.abs(u) < hx) & (np.abs(v) < hy) & (pts[2] < BOUNDS[2, 1])))
        total += pts.shape[1]
    return inside / total if total else 0.0


#: every colour an instruction can name: the training and the evaluation colours
INSTRUCTION_COLORS: tuple[str, ...] = tuple(c for c in COLORS if c in SEEN_COLORS or c in UNSEEN_COLORS)


class Task:
    """Base class: subclasses set ``max_steps`` and implement :meth:`build`.

    A Ravens-style task also declares its language: ``templates`` holds (template, slot
    names) of every instruction it gives, ``slot_values`` the names each slot can take, and
    ``done_text`` what it says once every goal is done. :meth:`say` fills a template, so the
    instructions and the tokenizer's vocabulary (:mod:`uanb.heads.language`) share one source.
    """

    max_steps: int = 10
    colors: str = "seen"  # "seen": training colours always; "unseen": evaluation colours off train
    done_text: str = "done."
    templates: ClassVar[tuple[tuple[str, tuple[str, ...]], ...]] = ()
    slot_values: ClassVar[Mapping[str, tuple[str, ...]]] = MappingProxyType({})

    def __init__(self, name: str, n_distractors: int = 0, distractor: str = "cube") -> None:
        self.name = name
        self.n_distractors = n_distractors
        self.distractor = distractor  # "cube" (1 cm, the authors' -diff-sizes) or "tiny-shape"
        self.goals: list[Goal] = []
        self.objects: list[Body] = []
        self._occupied: list[tuple[float, float, float]] = []
        self.progress = 0.0
        self._banked = 0.0

    # -- what a task file writes -----------------------------------------------------------
    def build(self, world: World, rng: np.random.Generator, mode: str) -> None:
        raise NotImplementedError

    def next_move(self, world: World, goal: Goal) -> tuple[Body, tuple[float, float, float]]:
        """The object the expert moves next and its target (default: pose/zone generic)."""
        if goal.metric == "zone":
            for body, target in zip(goal.objects, goal.targets):
                if zone_fraction(world, [body], goal.zone) < 0.99:
                    return body, target
            return goal.objects[0], goal.targets[0]
        used, free = self._assignment(world, goal)
        for body in goal.objects:
            if body.id not in used:
                x, y, _ = world.xy_yaw(body)
                j = min(free, key=lambda j: math.hypot(goal.targets[j][0] - x, goal.targets[j][1] - y))
                return body, goal.targets[j]
        return goal.objects[0], goal.targets[0]

    # -- episode ---------------------------------------------------------------------------
    def reset(self, world: World, rng: np.random.Generator, mode: str,
              distractor_rng: np.random.Generator | None = None) -> None:
        self.goals, self.objects, self._occupied = [], [], []
        self.progress, self._banked = 0.0, 0.0
        self.build(world, rng, mode)
        if self.n_distractors:
            self._add_distractors(world, distractor_rng if distractor_rng is not None else rng)
        total = sum(g.max_reward for g in self.goals)
        if not math.isclose(total, 1.0, abs_tol=1e-6):
            raise RuntimeError(f"{self.name}: goal maxima sum to {total}, not 1")

    def instruction(self) -> str:
        return self.goals[0].instruction if self.goals else self.done_text

    @classmethod
    def say(cls, index: int = 0, **slots: str) -> str:
        """Template ``index`` of :attr:`templates` filled with ``slots`` (exactly its slot names)."""
        template, names = cls.templates[index]
        if set(slots) != set(names):
            raise ValueError(f"{cls.__name__} template {index} takes slots {names}, got {tuple(slots)}")
        return template.format(**slots)

    def done(self) -> bool:
        return not self.goals

    def is_success(self) -> bool:
        """True once every sub-goal is banked (each within 0.01 of its maximum, :meth:`reward`).

        The banked reward is the episode's total reward, so success is exactly a total above
        0.99: while a goal is open the total is at most 0.99 (the open goal is at least 0.01
        short of its maximum), and banking the last one brings it within 0.01 of 1.
        """
        return not self.goals

    def reward(self, world: World) -> float:
        """Ravens' reward: the change in banked reward; bank the goal when it is complete."""
        if not self.goals:
            return 0.0
        goal = self.goals[0]
        step = self.goal_reward(world, goal)
        delta = self.progress + step - self._banked
        self._banked = self.progress + step
        if abs(goal.max_reward - step) < 0.01:
            self.progress += goal.max_reward
            self.goals.pop(0)
        return float(delta)

    def goal_reward(self, world: World, goal: Goal) -> float:
        if goal.metric == "zone":
            return goal.max_reward * zone_fraction(world, goal.objects, goal.zone)
        used, _ = self._assignment(world, goal)
        return goal.max_reward * len(used) / len(goal.objects)

    def _assignment(self, world: World, goal: Goal) -> tuple[set[int], list[int]]:
        """Objects matched to distinct targets (greedy, in order) and the targets left free."""
        free = list(range(len(goal.targets)))
        used: set[int] = set()
        for body in goal.objects:
            for j in free:
                if pose_matches(world, body, goal.targets[j], goal.pos_eps, goal.rot_eps):
                    used.add(body.id)
                    free.remove(j)
                    break
        return used, free

    def expert(self, world: World, rng: np.random.Generator) -> PickPlace:
        """Ravens' oracle: pick uniformly on the next object's top face, place compensated."""
        if not self.goals:
            raise RuntimeError(f"{self.name}: every goal is done; nothing left for the expert")
        body, target = self.next_move(world, self.goals[0])
        return place_action(world, body, sample_pick(world, body, rng), target)

    def goal_objects(self) -> list[Body]:
        return list(self.goals[0].objects) if self.goals else []

    # -- helpers for task files ------------------------------------------------------------
    def color_names(self, mode: str) -> tuple[str, ...]:
        """CLIPort's colours: training colours, or evaluation colours for unseen tasks off train."""
        return UNSEEN_COLORS if (self.colors == "unseen" and mode != "train") else SEEN_COLORS

    def free_pose(self, rng: np.random.Generator, radius: float, gap: float = 0.01) -> tuple[float, float, float]:
        """A random (x, y, yaw) whose footprint circle fits the workspace and overlaps nothing."""
        lo, hi = BOUNDS[:2, 0] + radius + 0.01, BOUNDS[:2, 1] - radius - 0.01
        for _ in range(FREE_POSE_TRIES):
            x, y = rng.uniform(lo, hi)
            yaw = rng.uniform(0, 2 * math.pi)
            if all(math.hypot(x - ox, y - oy) > radius + r + gap for ox, oy, r in self._occupied):
                self._occupied.append((float(x), float(y), radius))
                return float(x), float(y), float(yaw)
        raise RuntimeError(f"{self.name}: no free pose for a footprint of radius {radius:.3f} m")

    def occupy(self, x: float, y: float, radius: float) -> None:
        self._occupied.append((x, y, radius))

    def place_fixture(self, world: World, design: Design, rng: np.random.Generator,
                      radius: float | None = None) -> tuple[Body, tuple[float, float, float]]:
        x, y, yaw = self.free_pose(rng, design.radius if radius is None else radius)
        return world.add(design, (x, y), yaw), (x, y, yaw)

    def add_object(self, world: World, design: Design, rng: np.random.Generator) -> Body:
        x, y, yaw = self.free_pose(rng, design.radius)
        body = world.add(design, (x, y), yaw)
        self.objects.append(body)
        return body

    def _add_distractors(self, world: World, rng: np.random.Generator) -> None:
        colors = [b.design.color_name for b in self.objects if b.design.color_name in COLORS]
        for k in range(self.n_distractors):
            color = colors[k % len(colors)]
            if self.distractor == "tiny-shape":
                source = self.objects[k % len(self.objects)]
                shape = source.design.tags[0]
                design = replace(kit_shape(shape, color, scale=0.25, tags=("distractor",)),
                                 mass=world.physics.distractor_mass)
            else:
                design = distractor_cube(color, world.physics.distractor_mass)
            x, y, yaw = self.free_pose(rng, design.radius, gap=0.005)
            world.add(design, (x, y), yaw, role="distractor")
