"""Procedural objects of the Ravens-style scenes (lengths in metres, masses in kg).

* :mod:`.primitives`: :class:`Part`, :class:`Design` and the generic builders (boxes,
  cylinders, spheres, rings, blocks).
* :mod:`.palette`: the colours (:data:`COLORS`, CLIPort's :data:`SEEN_COLORS` /
  :data:`UNSEEN_COLORS` split, the stands' browns).
* :mod:`.catalogue`: the named objects shared by several tasks (distractor cubes, the kit's
  shapes, the household-like objects).

Fixtures used by one task only (the kit board and holes, the pyramid and Hanoi stands, the
Hanoi rings, the bowl, the packing box) live in that task's module in :mod:`uanb.sim.tasks`.
"""

from .catalogue import (
                        DISTRACTOR_SIZE,
                        HOUSEHOLD,
                        HOUSEHOLD_NAMES,
                        KIT_SHAPES,
                        SHAPE_SYMMETRY,
                        SHAPE_THICKNESS,
                        STROKE,
                        TEST_SHAPES,
                        TRAIN_SHAPES,
                        distractor_cube,
                        household,
                        kit_shape,
)
from .palette import (
                        BROWNS,
                        COLORS,
                        CONTAINER_COLOR,
                        HOLE_COLOR,
                        KIT_COLOR,
                        NEW_COLORS,
                        SEEN_COLORS,
                        TABLE_COLOR,
                        UNSEEN_COLORS,
                        Rgba,
                        rgb,
)
from .primitives import BLOCK_SIZE, MAX_PARTS, Design, Part, block, box, centred, cylinder, ring_parts, sphere

__all__ = [
    "BLOCK_SIZE", "BROWNS", "COLORS", "CONTAINER_COLOR", "DISTRACTOR_SIZE", "Design", "HOLE_COLOR",
    "HOUSEHOLD", "HOUSEHOLD_NAMES", "KIT_COLOR", "KIT_SHAPES", "MAX_PARTS", "NEW_COLORS", "Part", "Rgba",
    "SEEN_COLORS", "SHAPE_SYMMETRY", "SHAPE_THICKNESS", "STROKE", "TABLE_COLOR", "TEST_SHAPES",
    "TRAIN_SHAPES", "UNSEEN_COLORS", "block", "box", "centred", "cylinder", "distractor_cube",
    "household", "kit_shape", "rgb", "ring_parts", "sphere",
]
