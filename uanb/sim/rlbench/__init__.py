"""RLBench-style tasks in pybullet for the PerAct- and RVT-style heads.

    import uanb.sim.rlbench as rlb
    env = rlb.make("stack_blocks")
    obs, info = env.reset(seed=rlb.seeds("validation", 1)[0])
    obs, reward, terminated, truncated, info = env.step(env.oracle_action())

PerAct and RVT were trained and evaluated on 18 RLBench tasks, simulated in CoppeliaSim with a
Franka arm. CoppeliaSim is not available here, so the kit rebuilds RLBench-style tasks on the
Ravens-style world of :mod:`uanb.sim` (its :class:`~uanb.sim.world.World`, frozen physics, seed
splits and seeding), with

* a floating parallel-jaw gripper that holds by friction only (:mod:`.gripper`, frozen
  parameters and :data:`RLBENCH_SIM_VERSION` in :mod:`.physics`);
* keyframe actions — position, 3 × 72 Euler bins, gripper, collision avoidance — executed at a
  bounded speed without teleporting (:mod:`.keyframe`);
* four 128² RGB-D cameras fused into a world-frame point cloud (:mod:`.cameras`), PerAct's voxel
  grid (:mod:`.voxels`) and RVT's five orthographic virtual views (:mod:`.views`), with the
  geometry written once in :mod:`.geometry`;
* tasks with RLBench's names, variations and language templates, one file each in
  :mod:`.tasks`, a keyframe expert each, success read from the physics, 25 keyframes at most;
  the registry :mod:`.registry` and the environment :mod:`.env`.

Which of PerAct's 18 tasks exist, and what differs from RLBench (every kit task: no arm, so no
kinematic limits or arm collisions; procedural bodies instead of CoppeliaSim models; the
variation and its description drawn from the episode seed):

=============================  =====  ==============================================================
PerAct task                    kit    what differs from RLBench
=============================  =====  ==============================================================
open_drawer                    yes    3 variations as RLBench; a generated chest of drawers (prismatic
                                      joints, bar handles), turned by up to ±45° as RLBench
slide_block_to_color_target    yes    4 colours as PerAct's version; the four squares lie around the
                                      block on the scene's axes (RLBench: fixed layout, 2–5 waypoints)
sweep_to_dustpan_of_size       no     needs a held broom and granular dirt
meat_off_grill                 yes    chicken / steak are box compounds; the grill has no lid; the
                                      success area is a rectangle beside the grill's +y side
turn_tap                       yes    2 variations as RLBench; T-shaped handles on revolute joints
                                      with friction, turned about the hub (RLBench: lever handles)
put_item_in_drawer             yes    3 drawers as RLBench; the item is a 4 cm cube on the cabinet
close_jar                      yes    20 colours as RLBench; the lid is lowered onto the jar, not
                                      screwed (RLBench's condition: lid on the jar, nothing held)
reach_and_drag                 no     needs a held stick dragging a cube
stack_blocks                   yes    60 variations (20 colours × 2–4 cubes) as RLBench; 4.5 cm cubes;
                                      success: the cubes within 2.2 cm of the target's centre
light_bulb_in                  no     screwing a bulb into a holder
put_money_in_safe              no     a thin note slid into a shelf of a safe
place_wine_at_rack_location    no     horizontal insertion of a bottle into a rack
put_groceries_in_cupboard      yes    RLBench's 9 groceries as boxes and cans scaled to the 8 cm
                                      gripper; an open cupboard standing on the table (RLBench:
                                      on the wall), slid in level from the front
place_shape_in_shape_sorter    no     needs shaped holes (star, moon) with tight clearances
push_buttons                   yes    50 variations from RLBench's 18 button colours (first 1–3
                                      pushed in order); plungers on springs, pressed 3 mm counts
insert_onto_square_peg         yes    20 colours as RLBench; ring hole 4.5 cm over 2.5 cm spokes
stack_cups                     no     nesting cups needs thin walls and tight clearances
place_cups                     no     hanging cups on a holder
=============================  =====  ==============================================================

``reach_target`` (RLBench, not one of PerAct's 18) is there too, as the simplest task.
"""

from ..splits import SPLITS, seeds, split_of
from .env import RLBenchEnv
from .geometry import (
                       BOUNDS,
                       CAMERA_NAMES,
                       COLLISION_GRID,
                       EPISODE_LENGTH,
                       GRIPPER_GRID,
                       ROTATION_BINS,
                       ROTATION_GRID,
                       TRANSLATION_GRID,
                       VIEW_GRID,
                       VIEW_NAMES,
                       VIEW_SIZE,
                       VOXEL_SIZE,
                       VOXELS,
)
from .keyframe import Keyframe
from .physics import GRIPPER, RLBENCH_SIM_VERSION
from .registry import PERACT_TASKS, make, make_task, task_names

__all__ = [
    "BOUNDS", "CAMERA_NAMES", "COLLISION_GRID", "EPISODE_LENGTH", "GRIPPER", "GRIPPER_GRID", "Keyframe",
    "PERACT_TASKS", "RLBENCH_SIM_VERSION", "RLBenchEnv", "ROTATION_BINS", "ROTATION_GRID", "SPLITS",
    "TRANSLATION_GRID", "VIEW_GRID", "VIEW_NAMES", "VIEW_SIZE", "VOXELS", "VOXEL_SIZE", "make",
    "make_task", "seeds", "split_of", "task_names",
]
