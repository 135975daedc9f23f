"""
Exact line of sight between 3D segments and oriented cuboids.

A segment P(s) = A + s (B - A), s in [0, 1], is blocked by a cuboid when it meets the closed
box inflated by ``LOS_TOLERANCE_M`` (so touching a face, an edge or a corner is blocked).
The test is the slab method in each cuboid's own frame (x along its length, y along its
width, z up), with the axis-parallel cases handled without dividing by zero.

Two backends run that same test with the same floating-point operations and give the same
answers; they differ in how they pick the (segment, cuboid) pairs to test:

- ``'numba'`` (default): a compiled kernel (:mod:`.los_kernel`) walks each segment through a
  uniform 2D grid over the cuboids from its lower end, skips cells lower than the segment,
  and stops at the first hit; parallel over segments.
- ``'strtree'``: the reference, vectorized numpy; candidate pairs come from a shapely STRtree
  over the inflated footprints queried with the segments' 2D projections.
"""

from typing import Optional

import numpy as np
import shapely

from .los_kernel import blocked_kernel, build_grid, LosGrid, pack_cuboids
from ..constants import LOS_TOLERANCE_M
from ..errors import InvalidInputError
from ..obstacles import CuboidSet
from ..validate import choice, real

#: Segments per STRtree query batch (bounds peak memory).
_CHUNK = 65536

#: The backends of :class:`LosIndex`.
BACKENDS = ('numba', 'strtree')


class LosIndex:
    """
    A spatial index over a set of cuboids, answering batched line-of-sight queries.

    Parameters
    ----------
    cuboids
        The obstacles.
    tolerance_m
        Inflation of every cuboid [m], >= 0; contact within it counts as blocked.
    backend
        ``'numba'`` (the compiled grid walk) or ``'strtree'`` (the numpy reference); both
        give the same answers.

    Raises
    ------
    InvalidInputError
        If the backend is unknown or the tolerance is negative or not finite.

    """

    def __init__(self, cuboids: CuboidSet, tolerance_m: float = LOS_TOLERANCE_M,
                 backend: str = 'numba') -> None:
        choice(backend, 'LoS backend', BACKENDS)
        tolerance_m = real(tolerance_m, 'LoS tolerance', lo=0.0, unit='m')
        self.cuboids = cuboids
        self.backend = backend
        self.tolerance_m = tolerance_m
        self._cos = np.cos(cuboids.yaw_rad)
        self._sin = np.sin(cuboids.yaw_rad)
        self._half = np.stack([cuboids.length_m / 2.0 + self.tolerance_m,
                               cuboids.width_m / 2.0 + self.tolerance_m], axis=1)
        self._zlo = cuboids.base_m - self.tolerance_m
        self._zhi = cuboids.top_m + self.tolerance_m
        inflated = _inflated_rectangles(cuboids, self.tolerance_m)
        self._tree = shapely.STRtree(inflated) if len(cuboids) else None
        #: The numba backend's grid (None for the STRtree backend or an empty scene).
        self.grid: Optional[LosGrid] = None
        if backend == 'numba' and len(cuboids):
            self.grid = build_grid(cuboids.center_xy_m, self._cos, self._sin, self._half,
                                   self._zlo, self._zhi)
            self._kernel_cuboids = pack_cuboids(self._cos, self._sin, cuboids.center_xy_m,
                                                self._half, self._zlo, self._zhi)

    def blocked(self, a_m, b_m) -> np.ndarray:
        """
        Return, for each segment A_i B_i, whether any cuboid blocks it.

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
        if self._tree is None or a.shape[0] == 0:
            return out
        if self.grid is not None:
            # C-contiguous and writeable: the kernel is compiled for exactly those types.
            blocked_kernel(np.require(a, requirements=['C', 'W']),
                           np.require(b, requirements=['C', 'W']), self._kernel_cuboids,
                           self.grid, out)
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
            seg, cub = self._tree.query(lines, predicate='intersects')
            if seg.size == 0:
                continue
            rows = live[sl][seg]
            hit = self._pairs_blocked(a[rows], b[rows], cub)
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
        if self._tree is None:
            return None
        for i in self._tree.query(shapely.Point(x, y), predicate='intersects'):
            if self.cuboids.base_m[i] <= z < self.cuboids.top_m[i]:
                return self.cuboids.building_ids[i]
        return None

    def _pairs_blocked(self, a: np.ndarray, b: np.ndarray, cub: np.ndarray) -> np.ndarray:
        c, s = self._cos[cub], self._sin[cub]
        center = self.cuboids.center_xy_m[cub]
        rel = a[:, :2] - center
        d2 = b[:, :2] - a[:, :2]
        # Into each cuboid's frame: rotate by -yaw.
        px = c * rel[:, 0] + s * rel[:, 1]
        py = -s * rel[:, 0] + c * rel[:, 1]
        dx = c * d2[:, 0] + s * d2[:, 1]
        dy = -s * d2[:, 0] + c * d2[:, 1]
        half = self._half[cub]
        t_lo = np.zeros(a.shape[0])
        t_hi = np.ones(a.shape[0])
        for p, d, lo, hi in ((px, dx, -half[:, 0], half[:, 0]),
                             (py, dy, -half[:, 1], half[:, 1]),
                             (a[:, 2], b[:, 2] - a[:, 2], self._zlo[cub], self._zhi[cub])):
            t_lo, t_hi = _clip_slab(p, d, lo, hi, t_lo, t_hi)
        return t_lo <= t_hi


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


def _inflated_rectangles(cuboids: CuboidSet, tol: float):
    grown = CuboidSet(cuboids.center_xy_m, cuboids.length_m + 2.0 * tol,
                      cuboids.width_m + 2.0 * tol, cuboids.yaw_rad, cuboids.base_m,
                      cuboids.top_m, cuboids.building_ids)
    # A little extra margin in 2D only, so the STRtree prefilter never misses a pair that
    # the exact test (with the same tolerance) would report because of rounding.
    return shapely.buffer(grown.footprints(), tol, join_style='mitre')
