"""
Exact line of sight between 3D segments and vertical convex prisms (cuboids included).

A segment P(s) = A + s (B - A), s in [0, 1], is blocked by a prism when it meets the closed
prism inflated by ``LOS_TOLERANCE_M`` (so touching a face, an edge or a corner is blocked).
The obstacles are a :class:`~uav_priority_planner.core.obstacles.PrismSet`, the exact model of
the buildings (footprints split into convex pieces), or a
:class:`~uav_priority_planner.core.obstacles.CuboidSet` taken as prisms. The test clips the
segment's parameter interval by the prism's height band and by the half-plane of each of its
footprint's edges, each moved out by the tolerance, two antiparallel edges as one slab (for a
cuboid: the slab method in its own frame; :class:`.los_kernel.KernelPrisms`), with the
axis-parallel cases handled without dividing by zero.

Two backends run that same test with the same floating-point operations and give the same
answers; they differ in how they pick the (segment, prism) pairs to test:

- ``'numba'`` (default): a compiled kernel (:mod:`.los_kernel`) walks each segment through a
  uniform 2D grid over the prisms from its lower end, skips cells lower than the segment,
  and stops at the first hit; parallel over segments.
- ``'strtree'``: the reference, vectorized numpy; candidate pairs come from a shapely STRtree
  over the inflated footprints' bounding boxes queried with the segments' 2D projections.
"""

from typing import Optional

import numpy as np
import shapely

from .los_kernel import blocked_kernel, build_grid, LosGrid, pack_prisms
from ..constants import LOS_PREFILTER_PAD_M, LOS_TOLERANCE_M
from ..errors import InvalidInputError
from ..obstacles import as_prisms, Obstacles
from ..validate import choice, real

#: Segments per STRtree query batch (bounds peak memory).
_CHUNK = 65536

#: The backends of :class:`LosIndex`.
BACKENDS = ('numba', 'strtree')


class LosIndex:
    """
    A spatial index over a set of prisms, answering batched line-of-sight queries.

    Parameters
    ----------
    obstacles
        The obstacles: a PrismSet (``ObstacleMap.prisms``, exact) or a CuboidSet.
    tolerance_m
        Inflation of every prism [m], >= 0; contact within it counts as blocked.
    backend
        ``'numba'`` (the compiled grid walk) or ``'strtree'`` (the numpy reference); both
        give the same answers.

    Raises
    ------
    InvalidInputError
        If the backend is unknown, the tolerance is negative or not finite, or the
        obstacles are neither prisms nor cuboids.

    """

    def __init__(self, obstacles: Obstacles, tolerance_m: float = LOS_TOLERANCE_M,
                 backend: str = 'numba') -> None:
        choice(backend, 'LoS backend', BACKENDS)
        tolerance_m = real(tolerance_m, 'LoS tolerance', lo=0.0, unit='m')
        #: The obstacles as prisms.
        self.prisms = as_prisms(obstacles)
        self.backend = backend
        self.tolerance_m = tolerance_m
        p = self.prisms
        self._kernel_prisms = pack_prisms(p.vertex_xy_m, p.piece_start, p.base_m, p.top_m,
                                          tolerance_m)
        self._bounds = self._kernel_prisms.bounds_xy_m
        self._zlo = self._kernel_prisms.pieces[:, 0]
        self._zhi = self._kernel_prisms.pieces[:, 1]
        self._footprint_tree = None
        self._tree = None
        self._rows = (None, None)
        #: The numba backend's grid (None for the STRtree backend or an empty scene).
        self.grid: Optional[LosGrid] = None
        if len(p) == 0:
            return
        if backend == 'numba':
            self.grid = build_grid(self._bounds, self._zlo, self._zhi)
        else:
            # Boxes a little larger than the inflated footprints, so the prefilter never
            # misses a pair that the exact test would report because of rounding.
            pad = LOS_PREFILTER_PAD_M
            self._tree = shapely.STRtree(shapely.box(self._bounds[:, 0] - pad,
                                                     self._bounds[:, 1] - pad,
                                                     self._bounds[:, 2] + pad,
                                                     self._bounds[:, 3] + pad))

    def blocked(self, a_m, b_m) -> np.ndarray:
        """
        Return, for each segment A_i B_i, whether any prism blocks it.

        Parameters
        ----------
        a_m, b_m : (n, 3) float
            Segment endpoints, ENU [m] (a single (3,) point is broadcast).

        Returns
        -------
        (n,) bool
            True where the segment meets an obstacle (touching included).

        Raises
        ------
        InvalidInputError
            If the endpoints are not finite or not (n, 3).

        """
        a, b = _as_segments(a_m, b_m)
        out = np.zeros(a.shape[0], dtype=bool)
        if len(self.prisms) == 0 or a.shape[0] == 0:
            return out
        if self.grid is not None:
            # C-contiguous and writeable: the kernel is compiled for exactly those types.
            blocked_kernel(np.require(a, requirements=['C', 'W']),
                           np.require(b, requirements=['C', 'W']), self._kernel_prisms,
                           self.grid, self._rows_of(self.grid), out)
            return out
        # Only the part of each segment inside the slab spanned by all obstacles can be
        # blocked: clip to it (exactly) so the 2D prefilter sees shorter lines.
        s_lo, s_hi = _clip_slab(a[:, 2], b[:, 2] - a[:, 2], self._zlo.min(), self._zhi.max(),
                                np.zeros(a.shape[0]), np.ones(a.shape[0]))
        live = np.flatnonzero(s_lo <= s_hi)
        d = b - a
        a_cut = a[live] + s_lo[live, None] * d[live]
        b_cut = a[live] + s_hi[live, None] * d[live]
        for start in range(0, live.size, _CHUNK):
            sl = slice(start, start + _CHUNK)
            lines = shapely.linestrings(np.stack([a_cut[sl, :2], b_cut[sl, :2]], axis=1))
            seg, piece = self._tree.query(lines, predicate='intersects')
            if seg.size == 0:
                continue
            rows = live[sl][seg]
            hit = self._pairs_blocked(a[rows], b[rows], piece)
            out[np.unique(rows[hit])] = True
        return out

    def obstacle_containing(self, point_m) -> Optional[str]:
        """
        Return the building id of an obstacle the point is inside (or on), else None.

        A point on a roof (z equal to the top) is not inside; a point on a wall is.

        Parameters
        ----------
        point_m : (3,) float
            Point, ENU [m].

        """
        x, y, z = (float(v) for v in point_m)
        if len(self.prisms) == 0:
            return None
        if self._footprint_tree is None:
            self._footprint_tree = shapely.STRtree(self.prisms.footprints())
        for i in np.sort(self._footprint_tree.query(shapely.Point(x, y),
                                                    predicate='intersects')):
            if self.prisms.base_m[i] <= z < self.prisms.top_m[i]:
                return self.prisms.building_ids[i]
        return None

    def _rows_of(self, grid: LosGrid) -> np.ndarray:
        """Return where each prism registered in the grid's cells starts in the kernel table."""
        if self._rows[0] is not grid:
            self._rows = (grid, self._kernel_prisms.row_start[grid.cell_items])
        return self._rows[1]

    def _pairs_blocked(self, a: np.ndarray, b: np.ndarray, piece: np.ndarray) -> np.ndarray:
        """Return whether segment a_i b_i meets inflated prism piece_i, for each pair."""
        kp = self._kernel_prisms
        t_lo, t_hi = _clip_slab(a[:, 2], b[:, 2] - a[:, 2], self._zlo[piece], self._zhi[piece],
                                np.zeros(a.shape[0]), np.ones(a.shape[0]))
        live = np.flatnonzero(t_lo <= t_hi)
        out = np.zeros(a.shape[0], dtype=bool)
        if live.size == 0:
            return out
        q = piece[live]
        rx = a[live, 0] - kp.pieces[q, 2]
        ry = a[live, 1] - kp.pieces[q, 3]
        d2x = b[live, 0] - a[live, 0]
        d2y = b[live, 1] - a[live, 1]
        count = kp.slab_start[q + 1] - kp.slab_start[q]
        pair = np.repeat(np.arange(live.size), count)
        first = np.cumsum(count) - count
        row = kp.slab_start[q][pair] + np.arange(pair.size) - first[pair]
        nx, ny = kp.slabs[row, 0], kp.slabs[row, 1]
        lo, hi = _clip_slab(nx * rx[pair] + ny * ry[pair], nx * d2x[pair] + ny * d2y[pair],
                            kp.slabs[row, 2], kp.slabs[row, 3], np.zeros(pair.size),
                            np.ones(pair.size))
        lo = np.maximum.reduceat(lo, first)
        hi = np.minimum.reduceat(hi, first)
        out[live] = np.maximum(t_lo[live], lo) <= np.minimum(t_hi[live], hi)
        return out


def _clip_slab(p, d, lo, hi, t_lo, t_hi):
    """Intersect the parameter interval [t_lo, t_hi] with {t : lo <= p + t d <= hi}."""
    moving = d != 0.0
    safe_d = np.where(moving, d, 1.0)
    with np.errstate(over='ignore'):   # a subnormal d: the slab's t range is +-inf, correctly
        t1 = (lo - p) / safe_d
        t2 = (hi - p) / safe_d
    near = np.where(moving, np.minimum(t1, t2), -np.inf)
    far = np.where(moving, np.maximum(t1, t2), np.inf)
    outside = ~moving & ((p < lo) | (p > hi))
    t_lo = np.maximum(t_lo, near)
    t_hi = np.where(outside, -np.inf, np.minimum(t_hi, far))
    return t_lo, t_hi


def _as_segments(a_m, b_m):
    a = np.asarray(a_m, dtype=float)
    b = np.asarray(b_m, dtype=float)
    a, b = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
    if a.ndim != 2 or a.shape[1] != 3:
        raise InvalidInputError(
            f'segment endpoints must be (n, 3) arrays in metres, got {a.shape}')
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise InvalidInputError('segment endpoints must be finite')
    return a, b
