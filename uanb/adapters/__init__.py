"""Bring your own policy: a real PerAct's, RVT's or CLIPort's output tensors as the kit's heads.

Each layout takes the model's outputs in its native layout (numpy arrays or torch tensors,
any device and float dtype; torch is never imported here) and returns, per sample, the heads
as :class:`HeadMap` (logits, grid) pairs — what :class:`uanb.calibration.PolicyCalibration`,
the selectors of :mod:`uanb.selection`, :class:`uanb.evaluate.Decoder` and
:class:`uanb.conformal.ConformalActionSets` take unchanged — and decodes chosen cells into the
model's own action (metres, degrees, radians):

- :class:`PerActLayout` — ``q_trans`` (B, 1, V, V, V), ``rot_grip_q`` (B, 3·72 + 2),
  ``collision_q`` (B, 2); the voxel grid in metres over PerAct's scene bounds;
- :class:`RVTLayout`, :class:`RVTCube` — ``trans`` (B, 5, H, W), one softmax per view, and
  ``feat`` (B, 3·72 + 4); the views' projection is given (:class:`~uanb.selection.MultiViewGrid`);
- :class:`CLIPortLayout` — the attention (pick) and transport (place) maps, logits or
  ``softmax=True`` probabilities (a flag, checked), 36 place rotations.

Every layout, axis order and unit is stated in its module's docstring with the file of the
model's public code that defines it. A tensor of another shape or dtype is refused with a
message that names the expected layout.
"""

from ._common import HeadMap
from .cliport import CLIPORT_BOUNDS, CLIPortLayout
from .peract import HEADS, PERACT_SCENE_BOUNDS, PerActAction, PerActLayout
from .rvt import RVT_VIEWS, RVTCube, RVTLayout

__all__ = ["CLIPORT_BOUNDS", "HEADS", "PERACT_SCENE_BOUNDS", "RVT_VIEWS", "CLIPortLayout", "HeadMap",
           "PerActAction", "PerActLayout", "RVTCube", "RVTLayout"]
