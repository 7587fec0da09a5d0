"""Ravens' pick-then-place decoding, shared by every policy with CLIPort's two heads.

The pick head is decoded first on the 320 × 160 pick grid; the place head's 36 × 320 × 160 map
is then computed *around the chosen pick* and decoded; the two cells become a world action
(pixel centres in metres, the place yaw from its rotation bin). For calibration both heads are
scored at the expert's state: the expert's pick and place cells as flat indices of the grids.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..sim.camera import PICK_GRID, PLACE_GRID, action_cells, bin_to_yaw, pixel_to_world
from ..sim.suction import PickPlace

#: place logits for a chosen pick: f(pick pixel (row, col), pick point (x, y) in metres)
PlaceLogits = Callable[[tuple[int, ...], tuple[float, float]], Any]


def decode_pick_place(decoder: Any, pick_logits: Any, place_logits: PlaceLogits) -> PickPlace:
    """Choose the pick cell, then the place cell around it, through ``decoder`` (its method
    and temperatures); returns the world action."""
    pick = decoder.choose("pick", pick_logits, PICK_GRID)
    px, py = pixel_to_world(*pick.index)
    place = decoder.choose("place", place_logits(pick.index, (px, py)), PLACE_GRID)
    qx, qy = pixel_to_world(place.index[1], place.index[2])
    return PickPlace(pick=(px, py, 0.0), place=(qx, qy, bin_to_yaw(place.index[0])))


def expert_targets(expert_action: Any) -> tuple[tuple[int, int], int, int]:
    """(the expert's pick pixel, its flat index on the pick grid, its place flat index on the place grid)."""
    (r, c), (qr, qc), k = action_cells(expert_action)
    return ((r, c), int(np.ravel_multi_index((r, c), PICK_GRID.shape)),
            int(np.ravel_multi_index((k, qr, qc), PLACE_GRID.shape)))
