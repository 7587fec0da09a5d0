"""Plausible wrong answers to notebook 03b's graded exercises: each must fail its exercise's tests."""

_GRASP = """from uanb.sim.objects import block
from uanb.sim.rlbench.gripper import Gripper
from uanb.sim.rlbench.keyframe import Keyframe, Motion
from uanb.sim.world import World
def held_after_grasp(offset):
    world = World()
    try:
        world.reset()
        cube = world.add(block("red", 0.04), (0.5, 0.1), 0.0)
        world.settle()
        motion = Motion(world, Gripper(world))
        x, y, down = {xy}, (180.0, 0.0, 0.0)
        motion.execute(Keyframe.from_euler((x, y, 0.1), down, {opened}, True))
        motion.execute(Keyframe.from_euler((x, y, 0.02), down, {opened}, False))
        motion.execute(Keyframe.from_euler((x, y, 0.02), down, not {opened}, False))
        lifted = motion.execute(Keyframe.from_euler((x, y, 0.17), down, not {opened}, False))
        return lifted.held is cube
    finally:
        world.close()
"""

WRONG = {
    "03b-voxel-index": [
        # rounded to the nearest index instead of the floor
        """import numpy as np
def voxel_index(points, voxels=50):
    lo = np.array([0.0, -0.5, -0.005])
    return np.round((np.asarray(points, float) - lo) * voxels).astype(np.int64)
""",
        # every axis taken to start at 0 (y starts at −0.5 m, z at −0.005 m)
        """import numpy as np
def voxel_index(points, voxels=50):
    return np.floor(np.asarray(points, float) * voxels).astype(np.int64)
""",
        # the kit's 2 cm voxels whatever the grid
        """import numpy as np
def voxel_index(points, voxels=50):
    lo = np.array([0.0, -0.5, -0.005])
    return np.floor((np.asarray(points, float) - lo) / 0.02).astype(np.int64)
""",
    ],
    "03b-voxel-centre": [
        # the voxel's corner, not its centre
        """import numpy as np
def voxel_centre(index, voxels=50):
    return np.array([0.0, -0.5, -0.005]) + np.asarray(index, float) / voxels
""",
        # the z offset of the cube forgotten
        """import numpy as np
def voxel_centre(index, voxels=50):
    return np.array([0.0, -0.5, 0.0]) + (np.asarray(index, float) + 0.5) / voxels
""",
    ],
    "03b-two-views": [
        # the pixel read as (col, row)
        """import numpy as np
from uanb.sim.rlbench import geometry, views
def point_from_views(pixels, view_ids):
    pix = np.asarray(pixels, float).reshape(len(view_ids), 2)
    a, b = [], []
    for (col, row), v in zip(pix, view_ids):
        r, d, _ = views.FRAMES[v]; o = views.ORIGINS[v]
        a += [r, d]; b += [o[0] + geometry.VIEW_PIXEL * col, o[1] + geometry.VIEW_PIXEL * row]
    a = np.array(a)
    if np.linalg.matrix_rank(a) < 3:
        raise ValueError("an axis is not fixed")
    return np.linalg.lstsq(a, np.array(b), rcond=None)[0]
""",
        # lstsq's minimum-norm answer returned when an axis is not fixed
        """import numpy as np
from uanb.sim.rlbench import geometry, views
def point_from_views(pixels, view_ids):
    pix = np.asarray(pixels, float).reshape(len(view_ids), 2)
    a, b = [], []
    for (row, col), v in zip(pix, view_ids):
        r, d, _ = views.FRAMES[v]; o = views.ORIGINS[v]
        a += [r, d]; b += [o[0] + geometry.VIEW_PIXEL * col, o[1] + geometry.VIEW_PIXEL * row]
    return np.linalg.lstsq(np.array(a), np.array(b), rcond=None)[0]
""",
    ],
    "03b-finger-miss": [
        # shifted along y, the direction in which the fingers close: they push the block and grasp it
        _GRASP.format(xy="0.5, 0.1 + offset", opened="True"),
        # the gripper flag read as "closed" instead of "open": it never closes on the block
        _GRASP.format(xy="0.5 + offset, 0.1", opened="False"),
    ],
}
