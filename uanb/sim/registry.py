"""The task registry: ``make(name)`` builds an environment, ``task_names()`` lists them.

One registry for both families: the Ravens-style tabletop tasks below (kebab-case, CLIPort's
names) and the RLBench-style tasks of :mod:`uanb.sim.rlbench` (snake_case, RLBench's names).

Names follow CLIPort. ``packing-seen-objects-*`` stand in for the paper's
``packing-seen-google-objects-*`` (procedurally built named objects instead of Google Scanned
Objects). The ``-diff-sizes`` variants add six 1 cm cubes (mass 0.001 kg) at random free
poses, each the colour of one task object and part of no goal, as the authors registered
them; ``assembling-kits-seq-seen-colors-tiny-shapes`` (not registered by the authors) adds
six copies of the kit's shapes at 0.25× scale instead. Distractors are drawn from their own
random stream, so a distractor scene is its plain task's scene plus six small objects.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from .tasks.assembling_kits import AssemblingKitsSeq
from .tasks.base import Task
from .tasks.packing import PackingSeenObjectsGroup, PackingSeenObjectsSeq
from .tasks.put_block_in_bowl import PutBlockInBowl
from .tasks.stack_block_pyramid import StackBlockPyramidSeq
from .tasks.towers_of_hanoi import TowersOfHanoiSeq

N_DISTRACTORS = 6

TASKS: dict[str, Callable[[str], Task]] = {
    "stack-block-pyramid-seq-seen-colors": partial(StackBlockPyramidSeq, colors="seen"),
    "stack-block-pyramid-seq-unseen-colors": partial(StackBlockPyramidSeq, colors="unseen"),
    "assembling-kits-seq-seen-colors": partial(AssemblingKitsSeq, colors="seen"),
    "assembling-kits-seq-unseen-colors": partial(AssemblingKitsSeq, colors="unseen"),
    "packing-seen-objects-seq": PackingSeenObjectsSeq,
    "packing-seen-objects-group": PackingSeenObjectsGroup,
    "put-block-in-bowl-seen-colors": partial(PutBlockInBowl, colors="seen"),
    "put-block-in-bowl-unseen-colors": partial(PutBlockInBowl, colors="unseen"),
    "towers-of-hanoi-seq-seen-colors": partial(TowersOfHanoiSeq, colors="seen"),
    "towers-of-hanoi-seq-unseen-colors": partial(TowersOfHanoiSeq, colors="unseen"),
    "stack-block-pyramid-seq-seen-colors-diff-sizes":
        partial(StackBlockPyramidSeq, colors="seen", n_distractors=N_DISTRACTORS),
    "assembling-kits-seq-seen-colors-diff-sizes":
        partial(AssemblingKitsSeq, colors="seen", n_distractors=N_DISTRACTORS),
    "assembling-kits-seq-seen-colors-tiny-shapes":
        partial(AssemblingKitsSeq, colors="seen", n_distractors=N_DISTRACTORS, distractor="tiny-shape"),
}

#: the tasks of the paper's Table II (CLIPort), in its order
PAPER_TASKS: tuple[str, ...] = (
    "stack-block-pyramid-seq-seen-colors", "packing-seen-objects-seq", "packing-seen-objects-group",
    "assembling-kits-seq-seen-colors", "stack-block-pyramid-seq-seen-colors-diff-sizes",
    "assembling-kits-seq-seen-colors-diff-sizes",
)
#: the paper's task name for each kit task that stands in for one
PAPER_NAMES: dict[str, str] = {
    "packing-seen-objects-seq": "packing-seen-google-objects-seq",
    "packing-seen-objects-group": "packing-seen-google-objects-group",
}


FAMILIES = ("ravens", "rlbench", "all")


def task_names(family: str = "all") -> list[str]:
    """Registered task names, sorted: Ravens-style (kebab-case), RLBench-style (snake_case) or all."""
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
    names = []
    if family in ("ravens", "all"):
        names += sorted(TASKS)
    if family in ("rlbench", "all"):
        from .rlbench.registry import task_names as rlbench_names

        names += rlbench_names()
    return names


def make_task(name: str) -> Task:
    """A fresh task object (no world) for ``name``."""
    try:
        factory = TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(task_names())}") from None
    return factory(name)


def is_rlbench(name: str) -> bool:
    """Whether ``name`` is an RLBench-style task (snake_case, :mod:`uanb.sim.rlbench`)."""
    from .rlbench.registry import TASKS as RLBENCH_TASKS

    return name in RLBENCH_TASKS


def make(name: str, gui: bool = False, render: bool = True):
    """An environment for task ``name`` (DIRECT pybullet unless ``gui``).

    Ravens-style names give a :class:`uanb.sim.env.TabletopEnv`; RLBench-style names a
    :class:`uanb.sim.rlbench.env.RLBenchEnv` (``render=False`` skips its observations).
    """
    if is_rlbench(name):
        from .rlbench.registry import make as make_rlbench

        return make_rlbench(name, gui=gui, observe=render)
    from .env import TabletopEnv

    return TabletopEnv(make_task(name), gui=gui, render=render)
