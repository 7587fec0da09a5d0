"""The task registry: ``make(name)`` builds an environment, ``task_names()`` lists them.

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


def task_names() -> list[str]:
    """Every registered task name, sorted."""
    return sorted(TASKS)


def make_task(name: str) -> Task:
    """A fresh task object (no world) for ``name``."""
    try:
        factory = TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; known tasks: {', '.join(task_names())}") from None
    return factory(name)


def make(name: str, gui: bool = False, render: bool = True):
    """A :class:`uanb.sim.env.TabletopEnv` for task ``name`` (DIRECT pybullet unless ``gui``)."""
    from .env import TabletopEnv

    return TabletopEnv(make_task(name), gui=gui, render=render)
