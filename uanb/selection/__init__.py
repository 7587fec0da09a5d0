"""Action selection from a head's probabilities: greedy, uncertainty-aware (UA), sparse, Gaussian.

Public API (numpy arrays or torch tensors in, index tuples of Python ints out; only numpy and
scipy needed):

- :func:`greedy` — equation (1): argmax p̃;
- :func:`neighbourhood_sum` — S(a) = Σ_{a'} p̃(a') 1(d(a, a') < τ) on 1-, 2- and 3-D grids,
  metrics l2 / linf / l1, spacing and periodic axes per axis, optional channel axis;
- :func:`ua_select` — Algorithm 1, exact over the whole grid;
- :func:`ua_sparse_select`, :func:`sparse_search`, :class:`SparseSearch` — Algorithm 2 as
  the authors ran it for PerAct; :func:`sparse_miss_example` builds a grid where it misses;
- :func:`gaussian_blur`, :func:`gaussian_select`, :func:`gaussian_weights` — RVT's variant;
- :class:`ViewSampler`, :class:`MultiViewGrid`, :func:`recover_point`,
  :func:`multiview_ua_select`, :func:`multiview_gaussian_select` — RVT's 3-D recovery from
  per-view heatmaps (the mean of the views' interpolated values at each candidate point's
  projections) and UA over it;
- :func:`neighbourhood_offsets` — the neighbourhood as integer grid offsets;
- :class:`NeighbourhoodCoversGridWarning` — τ spans the whole grid along the axes it reaches
  (defined in :mod:`uanb.geometry`); a τ / spacing overflowing float64 raises ValueError;
- :mod:`uanb.selection.reference` — slow literal versions (brute force, shifted adds, the
  dense-matrix Algorithm 2) for benchmarks and teaching.

Units: τ and σ are in the units of ``spacing`` (default 1: cells), or of ``grid``, a head's
:class:`uanb.geometry.Grid` over the summed axes, which every selector accepts instead of
``spacing`` / ``periodic`` (``ua_select(p, 0.01, grid=PICK_GRID)``: 1 cm on 3.125 mm pixels).
The sparse and Gaussian selectors convert them to cells once, per axis, with
:meth:`uanb.geometry.Grid.cells` (τ / s_k, σ / s_k); the exact one compares distances in the
grid's units. Counts of cells stay counts of cells: the Gaussian ``radius``, the sparse
search's ``search_size``, ``search_step`` and ``k``.

The channel axis: with ``channel_axis=True`` the first axis of ``probs`` is not summed over
(CLIPort's 36 place rotations × H × W, RVT's 5 views × 220 × 220); ``spacing`` and
``periodic`` then describe the remaining axes, and returned indices start with the channel. A
rotation axis that *is* part of the neighbourhood is an ordinary summed axis with
``periodic=True`` (e.g. ``periodic=(True, False, False)`` for 36 × H × W).

Example (CLIPort's pick: an 11 × 11 box, τ = 5 px, on a 320 × 160 map)::

    ua_select(pick_probs, tau=5, metric="linf", closed=True)
"""

from ..geometry import NeighbourhoodCoversGridWarning
from .exact import greedy, ua_select
from .gaussian import gaussian_blur, gaussian_select, gaussian_weights
from .kernel import neighbourhood_offsets
from .multiview import MultiViewGrid, ViewSampler, multiview_gaussian_select, multiview_ua_select, recover_point
from .neighbourhood import METHODS, neighbourhood_sum
from .sparse import SparseSearch, sparse_miss_example, sparse_search, ua_sparse_select

__all__ = [
    "METHODS",
    "MultiViewGrid",
    "NeighbourhoodCoversGridWarning",
    "SparseSearch",
    "ViewSampler",
    "gaussian_blur",
    "gaussian_select",
    "gaussian_weights",
    "greedy",
    "multiview_gaussian_select",
    "multiview_ua_select",
    "neighbourhood_offsets",
    "neighbourhood_sum",
    "recover_point",
    "sparse_miss_example",
    "sparse_search",
    "ua_select",
    "ua_sparse_select",
]
