"""RVT's way from per-view 2-D heatmaps to one 3-D point, and UA over the recovered scores.

RVT predicts one heatmap h_v per virtual view v (each with its own softmax). A candidate 3-D
point x projects to a continuous pixel location u_v(x) in every view; its score is the mean
of the views' values there,

    s(x) = (1/V) Σ_v h_v(u_v(x)),

and greedy takes argmax_x s(x) over a grid of candidate points (RVT: res³ points of the
workspace cube, res = the view size). ``h_v(u)`` interpolates the heatmap at u:

- ``"inverse_distance"`` (RVT's ``select_feat_from_hm``): the four pixels at the floor and
  ceiling of each coordinate, weighted w_i ∝ 1 / (‖u − c_i‖ + 10⁻¹⁰) and normalised, so a
  location on a pixel centre takes that pixel's value;
- ``"bilinear"``: the usual bilinear weights over the same four pixels;
- ``"nearest"``: the pixel whose centre is nearest.

Pixel locations are (row, col) in *index space*: pixel (i, j) has its centre at (i, j). A
location outside [0, H − 1] × [0, W − 1] gets weight 0 in that view (as RVT does), so it
adds 0 to the mean. The views' layout (which pixel a point lands on) belongs to the
renderer; this module only needs the locations, so a practitioner with real RVT heatmaps and
their own projection can use it: build a :class:`ViewSampler` once per candidate grid (RVT
caches the same gather), then score any number of heatmap sets with it.

UA over the recovered scores (the kit's exact 3-D variant) is Algorithm 1 on the grid of
scores: S(x) = Σ_{x'} s(x') 1(d(x, x') < τ), with τ in the candidate grid's units (metres).
RVT's own deployed variant blurs each view's probabilities first (a 3 × 3 Gaussian, σ = 3 px)
and then recovers the point as greedy does: :func:`multiview_gaussian_select`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ..geometry import Grid, Metric
from .exact import ua_select
from .gaussian import gaussian_blur
from .validation import check_probs, index_tuple

Interpolation = Literal["inverse_distance", "bilinear", "nearest"]
INTERPOLATIONS: tuple[str, ...] = ("inverse_distance", "bilinear", "nearest")
#: RVT's guard against a zero distance in the inverse-distance weights
DISTANCE_EPSILON = 1e-10


def _corners(pixels: np.ndarray, interpolation: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows (…, K), cols (…, K) and unnormalised weights (…, K) of the pixels around each location."""
    r, c = pixels[..., 0], pixels[..., 1]
    if interpolation == "nearest":
        rows, cols = np.floor(r + 0.5)[..., None], np.floor(c + 0.5)[..., None]
        return rows, cols, np.ones_like(rows)
    if interpolation == "inverse_distance":
        r0, r1, c0, c1 = np.floor(r), np.ceil(r), np.floor(c), np.ceil(c)
        rows = np.stack([r0, r0, r1, r1], -1)
        cols = np.stack([c0, c1, c0, c1], -1)
        distance = np.hypot(rows - r[..., None], cols - c[..., None])
        return rows, cols, 1.0 / (distance + DISTANCE_EPSILON)
    r0, c0 = np.floor(r), np.floor(c)
    fr, fc = (r - r0)[..., None], (c - c0)[..., None]
    rows = np.stack([r0, r0, r0 + 1, r0 + 1], -1)
    cols = np.stack([c0, c0 + 1, c0, c0 + 1], -1)
    weights = np.concatenate([(1 - fr) * (1 - fc), (1 - fr) * fc, fr * (1 - fc), fr * fc], -1)
    return rows, cols, weights


@dataclass(frozen=True, eq=False)
class ViewSampler:
    """The gather that reads V heatmaps of ``view_shape`` at fixed pixel locations.

    Candidate points that share a location in a view (on an orthographic view every point of a
    ray does) are read once: per view, ``index[v]`` (U_v, K) holds the flat indices into the
    stacked heatmaps (V·H·W) of the pixels around each distinct location, ``weight[v]``
    (U_v, K) their normalised weights (0 outside the view), and ``inverse`` (V, N) each point's
    location row. ``points_shape`` is the shape of the candidate points (N = its product).
    Build it with :meth:`build`. Compared and hashed by identity (its arrays are large).
    """

    view_shape: tuple[int, int]
    points_shape: tuple[int, ...]
    index: tuple[np.ndarray, ...]
    weight: tuple[np.ndarray, ...]
    inverse: np.ndarray
    interpolation: str

    @classmethod
    def build(cls, pixels: Any, view_shape: Sequence[int],
              interpolation: Interpolation = "inverse_distance") -> "ViewSampler":
        """A sampler from ``pixels`` (V, *points_shape, 2): the (row, col) of every candidate
        point in every view, in index space (pixel centres at integers).

        ValueError for an unknown interpolation, a view shape that is not two positive sizes,
        a last axis other than 2 or non-finite locations.
        """
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}")
        shape = tuple(int(n) for n in view_shape)
        if len(shape) != 2 or min(shape) < 1:
            raise ValueError(f"view_shape must be two positive sizes (H, W), got {tuple(view_shape)}")
        pix = np.asarray(pixels, dtype=np.float64)
        if pix.ndim < 3 or pix.shape[-1] != 2:
            raise ValueError(f"pixels must have shape (views, *points, 2) of (row, col), got {pix.shape}")
        if not np.isfinite(pix).all():
            raise ValueError("pixels contain NaN or infinite locations")
        views, points_shape = pix.shape[0], pix.shape[1:-1]
        height, width = shape
        indices, weights, inverse = [], [], []
        for v, flat in enumerate(pix.reshape(views, -1, 2)):
            where, inv = np.unique(flat, axis=0, return_inverse=True)
            inside = ((where[:, 0] >= 0) & (where[:, 0] <= height - 1)
                      & (where[:, 1] >= 0) & (where[:, 1] <= width - 1))
            rows, cols, weight = _corners(where, interpolation)
            weight = weight * inside[:, None]
            # a bilinear corner one past the edge carries weight 0; clip it onto the image
            rows = np.clip(rows, 0, height - 1).astype(np.int64)
            cols = np.clip(cols, 0, width - 1).astype(np.int64)
            total = weight.sum(-1, keepdims=True)
            weights.append(weight / np.where(total > 0, total, 1.0))
            indices.append(v * height * width + rows * width + cols)
            inverse.append(inv.reshape(-1))
        return cls(shape, tuple(int(n) for n in points_shape), tuple(indices), tuple(weights),
                   np.stack(inverse).astype(np.int64), str(interpolation))

    @property
    def views(self) -> int:
        return len(self.index)

    def _check(self, heatmaps: Any) -> np.ndarray:
        h, layout, _ = check_probs(heatmaps, channel_axis=True, max_summed=2, name="heatmaps")
        expected = (self.views, *self.view_shape)
        if layout.shape != expected:
            raise ValueError(f"heatmaps have shape {layout.shape}; this sampler reads {expected} "
                             f"(views, H, W)")
        return h

    def values(self, heatmaps: Any) -> np.ndarray:
        """h_v(u_v(x)) for every view and point: (V, *points_shape), float64."""
        h = np.asarray(self._check(heatmaps), dtype=np.float64).reshape(-1)
        out = np.empty(self.inverse.shape)
        for v, (idx, w) in enumerate(zip(self.index, self.weight)):
            out[v] = np.einsum("uk,uk->u", h[idx], w)[self.inverse[v]]
        return out.reshape((self.views, *self.points_shape))

    def scores(self, heatmaps: Any) -> np.ndarray:
        """s(x) = mean over views of h_v(u_v(x)): (*points_shape), float64."""
        return self.values(heatmaps).mean(axis=0)


def recover_point(heatmaps: Any, sampler: ViewSampler) -> tuple[int, ...]:
    """RVT's greedy translation: argmax_x s(x) as an index into the candidate points
    (ties: the lowest flat index)."""
    scores = sampler.scores(heatmaps)
    return index_tuple(int(np.argmax(scores)), scores.shape)


def multiview_ua_select(heatmaps: Any, sampler: ViewSampler, tau: float, *, grid: Grid,
                        metric: Metric = "l2", closed: bool = False) -> tuple[int, ...]:
    """The kit's exact 3-D UA: argmax_x Σ_{x'} s(x') 1(d(x, x') < τ) over the candidate grid.

    ``grid`` describes the candidate points (its shape must be the sampler's points shape;
    τ in its units, e.g. metres on a 2 cm grid). Ties: the lowest flat index.
    """
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be a uanb.geometry.Grid, got {type(grid).__name__}")
    if grid.shape != sampler.points_shape:
        raise ValueError(f"grid shape {grid.shape} is not the sampler's points shape {sampler.points_shape}")
    scores = sampler.scores(heatmaps)
    if not scores.any():
        raise ValueError("every candidate point scores 0: no point projects inside a view where the "
                         "heatmaps carry mass")
    return ua_select(scores, tau, metric=metric, closed=closed, grid=grid)


def multiview_gaussian_select(heatmaps: Any, sampler: ViewSampler, sigma: float = 3.0,
                              radius: int | None = 1) -> tuple[int, ...]:
    """RVT's deployed UA: blur each view with a Gaussian (σ and ``radius`` in pixels; RVT:
    σ = 3, radius 1, a 3 × 3 kernel with zero padding), then recover the point greedily."""
    blurred = gaussian_blur(heatmaps, sigma, radius, channel_axis=True)
    return recover_point(blurred, sampler)


@dataclass(frozen=True, eq=False)
class MultiViewGrid:
    """The translation action space of an RVT-style head: V heatmaps over ``view`` (each its
    own softmax), read at the projections of the points of ``candidates`` by ``sampler``.

    ``view`` is one view's pixel Grid (spacing in metres per pixel, so σ and τ are lengths),
    ``candidates`` the Grid of candidate 3-D points (its spacing in metres) whose flat order is
    the sampler's points order. ``shape`` is the heatmaps' (V, H, W).
    """

    view: Grid
    candidates: Grid
    sampler: ViewSampler

    def __post_init__(self) -> None:
        if self.view.ndim != 2 or self.view.shape != self.sampler.view_shape:
            raise ValueError(f"view grid {self.view.shape} is not the sampler's view shape {self.sampler.view_shape}")
        if self.candidates.shape != self.sampler.points_shape:
            raise ValueError(f"candidate grid {self.candidates.shape} is not the sampler's points shape "
                             f"{self.sampler.points_shape}")

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.sampler.views, *self.view.shape)
