"""Shape of a prediction set on a head's grid: size, connected pieces, diameter, ambiguity.

A set is a boolean mask of the grid's shape, or a batch of them (B, *grid) when a ``grid`` is
given and the mask's trailing axes are its shape; without a ``grid`` the mask is one set on a
grid of its own shape (spacing 1, no periodic axis). Results are a scalar per set: an int or
float for one set, an array (B,) for a batch.

- size: the number of cells in the set;
- components: the connected pieces, ``scipy.ndimage.label`` with face connectivity (cells
  sharing a face: 2·d neighbours) or ``connectivity="full"`` (sharing a face, edge or corner:
  3^d − 1 neighbours); periodic axes of the grid wrap (a set across the seam of a rotation axis
  is one piece);
- diameter: max_{a, a' ∈ C} d(a, a') in the grid's units (spacing s_k per axis, wrapped on
  periodic axes, as :mod:`uanb.geometry` measures it); 0 for one cell, NaN for an empty set;
- ambiguity: a set is *unambiguous at k cells* when, dilated by k cells (``k`` steps of the same
  connectivity: an L1 ball of radius k for faces, a (2k+1)^d box for full), it is one piece —
  the rule an "ask for help when the set is ambiguous" policy uses. An empty set is ambiguous.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .._arrays import to_numpy
from ..geometry import Grid, Metric, check_metric
from ._inputs import CHUNK_ELEMENTS, check_count

Connectivity = Literal["face", "full"]
CONNECTIVITIES: tuple[str, ...] = ("face", "full")


def _masks(mask: Any, grid: Grid | None) -> tuple[np.ndarray, Grid, bool]:
    """(masks as (B, *grid) bool, grid, whether the input was one set)."""
    m = np.asarray(to_numpy(mask, "mask"))
    if m.dtype != np.bool_:
        raise ValueError(f"mask must be a boolean array (a prediction set), got dtype {m.dtype}")
    if grid is None:
        if m.ndim < 1:
            raise ValueError(f"mask must have at least one axis, got shape {m.shape}")
        return m[None], Grid.of(m.shape), True
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be a uanb.geometry.Grid, got {type(grid).__name__}")
    if m.shape == grid.shape:
        return m[None], grid, True
    if m.ndim == grid.ndim + 1 and m.shape[1:] == grid.shape:
        return m, grid, False
    raise ValueError(f"mask has shape {m.shape}; expected the grid's shape {grid.shape} (one set) or "
                     f"(B, *{grid.shape}) (a batch)")


def _structure(ndim: int, connectivity: Any) -> np.ndarray:
    if not isinstance(connectivity, str) or connectivity not in CONNECTIVITIES:
        raise ValueError(f"connectivity must be one of {CONNECTIVITIES} ('face': cells sharing a face; "
                         f"'full': sharing a face, edge or corner), got {connectivity!r}")
    return ndimage.generate_binary_structure(ndim, ndim if connectivity == "full" else 1)


def _out(values: np.ndarray, single: bool) -> Any:
    return values[0].item() if single else values


def set_size(mask: Any, grid: Grid | None = None) -> Any:
    """|C|, the number of cells in the set (int, or (B,) int64 for a batch)."""
    m, _, single = _masks(mask, grid)
    return _out(m.reshape(m.shape[0], -1).sum(axis=1).astype(np.int64), single)


def _wrap_pad(grid: Grid, width: int) -> list[tuple[int, int]]:
    """np.pad widths: none on the batch axis, ``width`` each side of every periodic axis."""
    return [(0, 0)] + [(width, width) if p and n > 1 else (0, 0) for n, p in zip(grid.shape, grid.periodic)]


def _component_counts(m: np.ndarray, grid: Grid, connectivity: Any) -> np.ndarray:
    """Connected pieces of each set of the batch (B,) int64, periodic axes wrapped."""
    inner = _structure(grid.ndim, connectivity)
    structure = np.zeros((3,) + inner.shape, dtype=bool)
    structure[1] = inner  # never connect two sets of the batch
    pad = _wrap_pad(grid, 1)
    wraps = any(w for w, _ in pad)
    x = np.pad(m, pad, mode="wrap") if wraps else m
    labels, count = ndimage.label(x, structure)
    core = labels[tuple(slice(w, w + n) for (w, _), n in zip(pad, m.shape))]
    if wraps:
        # a seam cell is labelled twice (in the grid and in its wrapped copy): join the two labels
        copies = np.pad(core, pad, mode="wrap")
        on = x
        graph = coo_matrix((np.ones(int(on.sum())), (labels[on], copies[on])), shape=(count + 1, count + 1))
        _, root = connected_components(graph, directed=False)
    else:
        root = np.arange(count + 1)
    batch = np.nonzero(core)[0]
    owner = np.full(count + 1, -1, dtype=np.int64)
    owner[root[core[core > 0]]] = batch
    return np.bincount(owner[owner >= 0], minlength=m.shape[0]).astype(np.int64)


def n_components(mask: Any, grid: Grid | None = None, *, connectivity: Connectivity = "face") -> Any:
    """The number of connected pieces of the set (0 when empty); see the module docstring."""
    m, g, single = _masks(mask, grid)
    return _out(_component_counts(m, g, connectivity), single)


def dilate(mask: Any, cells: int, grid: Grid | None = None, *, connectivity: Connectivity = "face") -> np.ndarray:
    """The set grown by ``cells`` steps of ``connectivity`` (``scipy.ndimage.binary_dilation``).

    Periodic axes wrap; on the others the growth stops at the grid's border. ``cells = 0``
    returns a copy.
    """
    k = check_count(cells, "cells", low=0)
    m, g, single = _masks(mask, grid)
    out = m.copy() if k == 0 else _dilated(m, g, k, connectivity)
    return out[0] if single else out


def _dilated(m: np.ndarray, grid: Grid, k: int, connectivity: Any) -> np.ndarray:
    structure = _structure(grid.ndim, connectivity)[None]
    pad = _wrap_pad(grid, k)
    x = np.pad(m, pad, mode="wrap") if any(w for w, _ in pad) else m
    grown = ndimage.binary_dilation(x, structure, iterations=k)
    return grown[tuple(slice(w, w + n) for (w, _), n in zip(pad, m.shape))]


def is_unambiguous(mask: Any, dilate_cells: int = 0, grid: Grid | None = None, *,
                   connectivity: Connectivity = "face") -> Any:
    """True when the set, dilated by ``dilate_cells`` cells, is exactly one connected piece.

    Gaps of fewer than about ``dilate_cells`` cells between pieces are forgiven (two pixels of
    one handle); a set in two far-apart places (two objects) is ambiguous. Empty: False.
    """
    k = check_count(dilate_cells, "dilate_cells", low=0)
    m, g, single = _masks(mask, grid)
    grown = m if k == 0 else _dilated(m, g, k, connectivity)
    return _out(_component_counts(grown, g, connectivity) == 1, single)


def set_diameter(mask: Any, grid: Grid | None = None, *, metric: Metric = "l2") -> Any:
    """max_{a, a' ∈ C} d(a, a') in the grid's units (float, or (B,) float64); NaN when empty.

    Without periodic axes d is a (weighted) norm, whose largest pairwise distance is attained
    at extreme points of the set's hull, so only cells with a face neighbour outside the set are
    compared; with periodic axes every cell is. The comparison is pairwise, in chunks:
    O(m²) for m compared cells.
    """
    check_metric(metric)
    m, g, single = _masks(mask, grid)
    out = np.array([_diameter(one, g, metric) for one in m], dtype=np.float64)
    return _out(out, single)


#: boundary cells above which only the vertices of their convex hull are compared (a norm's
#: largest pairwise distance over a set is attained at two extreme points of its hull)
HULL_ABOVE = 2000


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (in grid units); all points when the hull
    is degenerate (the points on a line or a plane of a 3-D grid)."""
    from scipy.spatial import ConvexHull, QhullError

    if points.shape[1] < 2:
        return points[[int(np.argmin(points[:, 0])), int(np.argmax(points[:, 0]))]]
    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        return points


def _diameter(mask: np.ndarray, grid: Grid, metric: str) -> float:
    if not mask.any():
        return float("nan")
    if not any(grid.periodic):
        interior = ndimage.binary_erosion(mask, ndimage.generate_binary_structure(grid.ndim, 1), border_value=0)
        mask = mask & ~interior
    pts = np.argwhere(mask)
    if not any(grid.periodic) and len(pts) > HULL_ABOVE:
        pts = _hull_vertices(pts * np.asarray(grid.spacing)) / np.asarray(grid.spacing)
        pts = np.rint(pts).astype(np.int64)
    n = np.asarray(grid.shape)
    spacing = np.asarray(grid.spacing)
    periodic = np.asarray(grid.periodic)
    step = max(1, CHUNK_ELEMENTS // max(1, len(pts) * grid.ndim))
    best = 0.0
    for start in range(0, len(pts), step):
        d = np.abs(pts[start:start + step, None, :] - pts[None, :, :])
        d = np.where(periodic, np.minimum(d, n - d), d) * spacing
        if metric == "l2":
            far = np.sqrt(np.max(np.sum(d * d, axis=-1)))
        elif metric == "l1":
            far = np.max(np.sum(d, axis=-1))
        else:
            far = np.max(d)
        best = max(best, float(far))
    return best
