"""A Ravens-style pybullet tabletop: suction tool, heightmaps, CLIPort's tasks and experts.

    import uanb.sim as sim
    env = sim.make("stack-block-pyramid-seq-seen-colors")
    obs, info = env.reset(seed=sim.seeds("validation", 1)[0])

* :mod:`~uanb.sim.world` (a world owning its pybullet client), :mod:`~uanb.sim.physics`
  (the frozen parameters, :data:`SIM_VERSION`), :mod:`~uanb.sim.objects` (procedural bodies),
  :mod:`~uanb.sim.suction` (the tool and the pick-place primitive), :mod:`~uanb.sim.camera`
  (workspace, pixel ↔ world, heightmap), :mod:`~uanb.sim.splits` (seed splits),
  :mod:`~uanb.sim.tasks` (one file per task family), :mod:`~uanb.sim.registry`,
  :mod:`~uanb.sim.env`, :mod:`~uanb.sim.demos` (expert demonstrations).
"""

from .camera import BOUNDS, IMAGE_SHAPE, PICK_GRID, PIXEL_SIZE, PLACE_GRID, pixel_to_world, world_to_pixel
from .env import TabletopEnv
from .physics import PHYSICS, SIM_VERSION
from .registry import PAPER_NAMES, PAPER_TASKS, make, make_task, task_names
from .splits import SPLITS, mode_of, seeds, split_of
from .suction import Outcome, PickPlace

__all__ = [
    "BOUNDS", "IMAGE_SHAPE", "PICK_GRID", "PIXEL_SIZE", "PLACE_GRID", "PHYSICS", "SIM_VERSION",
    "SPLITS", "Outcome", "PAPER_NAMES", "PAPER_TASKS", "PickPlace", "TabletopEnv", "make",
    "make_task", "mode_of", "pixel_to_world", "seeds", "split_of", "task_names", "world_to_pixel",
]
