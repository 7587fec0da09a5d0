"""The RLBench-style task registry: ``make(name)`` builds an environment, ``task_names()`` lists them.

Names are RLBench's (snake_case), so they never collide with the Ravens-style tasks'
(kebab-case) names of :mod:`uanb.sim.registry`; ``uanb.sim.make`` builds either.
"""

from __future__ import annotations

from collections.abc import Callable

from .tasks.base import RLBenchTask
from .tasks.close_jar import CloseJar
from .tasks.insert_onto_square_peg import InsertOntoSquarePeg
from .tasks.meat_off_grill import MeatOffGrill
from .tasks.open_drawer import OpenDrawer
from .tasks.push_buttons import PushButtons
from .tasks.put_groceries_in_cupboard import PutGroceriesInCupboard
from .tasks.put_item_in_drawer import PutItemInDrawer
from .tasks.reach_target import ReachTarget
from .tasks.slide_block_to_color_target import SlideBlockToColorTarget
from .tasks.stack_blocks import StackBlocks
from .tasks.turn_tap import TurnTap

TASKS: dict[str, Callable[[], RLBenchTask]] = {
    "close_jar": CloseJar,
    "insert_onto_square_peg": InsertOntoSquarePeg,
    "meat_off_grill": MeatOffGrill,
    "open_drawer": OpenDrawer,
    "push_buttons": PushButtons,
    "put_groceries_in_cupboard": PutGroceriesInCupboard,
    "put_item_in_drawer": PutItemInDrawer,
    "reach_target": ReachTarget,
    "slide_block_to_color_target": SlideBlockToColorTarget,
    "stack_blocks": StackBlocks,
    "turn_tap": TurnTap,
}

#: PerAct's 18 RLBench tasks (the paper's PerAct and RVT evaluations), in PerAct's order
PERACT_TASKS: tuple[str, ...] = (
    "open_drawer", "slide_block_to_color_target", "sweep_to_dustpan_of_size", "meat_off_grill",
    "turn_tap", "put_item_in_drawer", "close_jar", "reach_and_drag", "stack_blocks", "light_bulb_in",
    "put_money_in_safe", "place_wine_at_rack_location", "put_groceries_in_cupboard",
    "place_shape_in_shape_sorter", "push_buttons", "insert_onto_square_peg", "stack_cups", "place_cups",
)


def task_names() -> list[str]:
    """Every registered RLBench-style task name, sorted."""
    return sorted(TASKS)


def make_task(name: str) -> RLBenchTask:
    try:
        factory = TASKS[name]
    except KeyError:
        raise ValueError(f"unknown RLBench-style task {name!r}; known tasks: {', '.join(task_names())}") from None
    return factory()


def make(name: str, gui: bool = False, observe=True):
    """A :class:`uanb.sim.rlbench.env.RLBenchEnv` for task ``name``."""
    from .env import RLBenchEnv

    return RLBenchEnv(make_task(name), gui=gui, observe=observe)
