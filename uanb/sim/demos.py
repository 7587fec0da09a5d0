"""Expert demonstrations: the one pipeline that runs the oracle and keeps the episodes that succeed.

:func:`expert_episodes` is the kit's demonstration loop (reset → oracle action → step, keep
the episode when the environment reports ``info["success"]``); training sets
(:mod:`uanb.train.demos`), calibration (:mod:`uanb.evaluate.calibrate`) and the CLIPort study
(:func:`uanb.studies.pipeline.collect`), and through them the notebooks, draw their
demonstrations from it. Success is the task's own rule,
``is_success`` (Ravens-style: every sub-goal banked, which is exactly a total reward above
0.99; RLBench-style: the task's success condition), never a reward threshold here. Failed
episodes are discarded and their seeds recorded, never silently dropped. Seeds are taken
consecutively from one split (:mod:`uanb.sim.splits`) within the one budget of
:func:`seed_budget`, so a demonstration set is named by (task, split, first seed, count)
and regenerated bit for bit.

:func:`play` runs one episode of any policy (default: the oracle); :func:`rollout` and
:func:`collect_demos` give them as :class:`Episode` records with images.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import splits
from .env import TabletopEnv
from .physics import SIM_VERSION
from .registry import make
from .suction import PickPlace

#: a set of n demonstrations may try the next ``2·n + 10`` consecutive seeds of its split
EXTRA_TRIES = 10


def seed_budget(split: str, n: int, start: int = 0, max_tries: int | None = None) -> list[int]:
    """The seeds a set of ``n`` demonstrations may try: ``2·n + 10`` (or ``max_tries``)
    consecutive seeds of ``split`` from its ``start``-th seed, fewer where the split ends."""
    if split not in splits.SPLITS:
        raise ValueError(f"unknown split {split!r}; splits: {', '.join(splits.SPLITS)}")
    tries = tries_for(n) if max_tries is None else int(max_tries)
    return splits.seeds(split, min(tries, len(splits.SPLITS[split]) - start), start)


def tries_for(n: int) -> int:
    """How many seeds a set of ``n`` demonstrations may try: ``2·n + 10``."""
    return 2 * int(n) + EXTRA_TRIES


@dataclass
class ExpertStep:
    """One step: the observation before it, the action taken, what ``record(obs, action, env)``
    returned before the step (None without ``record``), and the step's reward and info."""

    obs: Mapping[str, Any]
    action: Any
    record: Any
    reward: float
    info: dict


@dataclass
class ExpertEpisode:
    """One played episode: its steps, the last observation, the summed reward, whether the
    environment reported success (``info["success"]`` of the last step), and the reset's info."""

    task: str
    seed: int
    steps: list[ExpertStep]
    final_obs: Mapping[str, Any]
    total_reward: float
    terminated: bool
    success: bool
    reset_info: dict = field(default_factory=dict)


def _success(info: Mapping[str, Any], env: Any) -> bool:
    try:
        return bool(info["success"])
    except KeyError:
        raise KeyError(f"{type(env).__name__}.step did not report info['success']: every environment "
                       "of the kit reports whether the episode succeeded (its task's is_success)") from None


def play(env: Any, seed: int, task: str | None = None, *,
         policy: Callable[[Mapping[str, Any]], Any] | None = None,
         record: Callable[[Mapping[str, Any], Any, Any], Any] | None = None) -> ExpertEpisode:
    """Episode ``seed`` of ``env`` with ``policy(obs)`` (default: ``env.oracle_action()``), to
    its end (terminated or truncated by the environment); ``record(obs, action, env)`` is called
    before each step and its result kept with the step."""
    obs, reset_info = env.reset(seed=seed)
    steps: list[ExpertStep] = []
    total = 0.0
    while True:
        action = env.oracle_action() if policy is None else policy(obs)
        payload = record(obs, action, env) if record is not None else None
        after, reward, terminated, truncated, info = env.step(action)
        steps.append(ExpertStep(obs, action, payload, float(reward), info))
        total += float(reward)
        obs = after
        if terminated or truncated:
            break
    name = task if task is not None else str(getattr(env, "name", ""))
    return ExpertEpisode(name, int(seed), steps, obs, total, bool(terminated), _success(info, env),
                         dict(reset_info))


class ExpertEpisodes(Iterator[ExpertEpisode]):
    """The successful expert episodes of :func:`expert_episodes`, one at a time.

    ``kept`` and ``discarded`` list the seeds yielded and the seeds whose episode failed, in the
    order tried; ``seeds`` is every seed the run may try. When an episode is yielded the
    environment is still at its end (e.g. ``env.world.steps`` is that episode's). Iterating to
    the end raises RuntimeError if fewer than ``n`` episodes succeeded among ``seeds``.
    """

    def __init__(self, task: str, seeds: Sequence[int], n: int | None, env: Any, owns_env: bool,
                 record: Callable[[Mapping[str, Any], Any, Any], Any] | None,
                 begin: Callable[[int], None] | None, split: str | None) -> None:
        self.task, self.n, self.split = task, n, split
        self.seeds = [int(s) for s in seeds]
        self.kept: list[int] = []
        self.discarded: list[int] = []
        self._env, self._owns_env = env, owns_env
        self._record, self._begin = record, begin
        self._run = self._generate()

    def _release(self) -> None:
        if self._owns_env and self._env is not None:
            self._env.close()
        self._env = None

    @property
    def tried(self) -> int:
        return len(self.kept) + len(self.discarded)

    def _generate(self) -> Iterator[ExpertEpisode]:
        try:
            for seed in self.seeds:
                if self.n is not None and len(self.kept) == self.n:
                    return
                if self._begin is not None:
                    self._begin(seed)
                episode = play(self._env, seed, self.task, record=self._record)
                if not episode.success:
                    self.discarded.append(seed)
                    continue
                self.kept.append(seed)
                yield episode
                del episode  # a caller's per-step records can be large: hold one episode at a time
            if self.n is not None and len(self.kept) < self.n:
                where = f" of {self.split!r}" if self.split else ""
                raise RuntimeError(f"{self.task}: only {len(self.kept)} of {self.n} expert demonstrations "
                                   f"succeeded in {self.tried} seeds{where}")
        finally:
            self._release()

    def __next__(self) -> ExpertEpisode:
        return next(self._run)

    def close(self) -> None:
        """Stop early (closes an environment the run made)."""
        self._run.close()
        self._release()

    def __enter__(self) -> "ExpertEpisodes":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def expert_episodes(task: str, split: str | None = None, n: int | None = None, *, start: int = 0,
                    seeds: Sequence[int] | None = None, max_tries: int | None = None, env: Any = None,
                    record: Callable[[Mapping[str, Any], Any, Any], Any] | None = None,
                    begin: Callable[[int], None] | None = None, render: bool = True) -> ExpertEpisodes:
    """The first ``n`` successful expert episodes of ``task`` on consecutive seeds of ``split``
    from its ``start``-th seed, within :func:`seed_budget` (``max_tries`` overrides its size).

    ``seeds`` instead names the seeds to try, in order (every one when ``n`` is None). ``env``
    is used as given (and left open), else ``uanb.sim.make(task, render=render)`` is made and
    closed at the end. ``begin(seed)`` is called before each reset, ``record(obs, action, env)``
    before each step (e.g. a policy's ``calibration_logits``), so callers keep what they need per
    step without simulating again. Deterministic: the same arguments yield the same episodes.
    """
    if (seeds is None) == (split is None):
        raise ValueError("give either split (with n) or seeds")
    if seeds is None:
        if n is None:
            raise ValueError("a split's demonstrations need n, how many to keep")
        seeds = seed_budget(split, n, start, max_tries)
    owns_env = env is None
    if owns_env:
        env = make(task, render=render)
    return ExpertEpisodes(task, seeds, n, env, owns_env, record, begin, split)


# -- episodes with images, for the notebooks, the benchmark and the tests ------------------------

@dataclass
class Step:
    """One step of an episode: what was seen, what was done, what came of it."""

    color: np.ndarray | None
    height: np.ndarray | None
    instruction: str
    action: PickPlace
    reward: float
    outcome: str
    info: dict = field(default_factory=dict)


@dataclass
class Episode:
    task: str
    seed: int
    steps: list[Step]
    final_color: np.ndarray | None
    final_height: np.ndarray | None
    total_reward: float
    terminated: bool
    success: bool
    sim_version: str = SIM_VERSION
    physics_steps: int = 0


def _episode(played: ExpertEpisode, env: Any, keep_images: bool) -> Episode:
    """``played`` as an :class:`Episode` (images only with ``keep_images``); ``env`` still at its end."""
    steps = []
    for s in played.steps:
        seen = (s.obs["color"], s.obs["height"]) if keep_images else (None, None)
        steps.append(Step(*seen, s.info["instruction"], PickPlace.parse(s.action), s.reward,
                          s.info["outcome"].value, {k: v for k, v in s.info.items() if k != "outcome"}))
    final = played.final_obs
    return Episode(env.name, played.seed, steps, final["color"] if keep_images else None,
                   final["height"] if keep_images else None, float(env.total_reward), played.terminated,
                   played.success, physics_steps=env.world.steps)


def rollout(env: TabletopEnv, seed: int, policy: Callable[[dict], object] | None = None,
            keep_images: bool = True) -> Episode:
    """Run one episode of ``env`` from ``seed`` with ``policy(obs)`` (default: the oracle)."""
    return _episode(play(env, seed, policy=policy), env, keep_images)


@dataclass
class DemoStats:
    task: str
    split: str
    kept: int
    discarded: int
    discarded_seeds: list[int]
    first_seed: int
    last_seed: int

    @property
    def tried(self) -> int:
        return self.kept + self.discarded


def collect_demos(task: str, split: str, n: int, start: int = 0, max_tries: int | None = None,
                  keep_images: bool = True) -> tuple[list[Episode], DemoStats]:
    """``n`` successful expert episodes from consecutive seeds of ``split``, and what was discarded."""
    with make(task, render=keep_images) as env:
        run = expert_episodes(task, split, n, start=start, max_tries=max_tries, env=env)
        kept = [_episode(e, env, keep_images) for e in run]
    first = run.seeds[0]
    stats = DemoStats(task, split, len(kept), len(run.discarded), run.discarded, first,
                      kept[-1].seed if kept else first)
    return kept, stats


def expert_success(names, split: str = "validation", n: int = 10, start: int = 0) -> list[dict]:
    """Per task: the oracle's mean reward over ``n`` consecutive seeds of ``split`` (none dropped),
    and how many of those episodes a demonstration set would discard (not successful)."""
    rows = []
    for name in names:
        with make(name, render=False) as env:
            episodes = [rollout(env, seed, keep_images=False) for seed in splits.seeds(split, n, start)]
        rewards = [e.total_reward for e in episodes]
        rows.append({"task": name, "episodes": n, "mean_reward": float(np.mean(rewards)),
                     "min_reward": float(np.min(rewards)),
                     "discarded": int(sum(not e.success for e in episodes))})
    return rows
