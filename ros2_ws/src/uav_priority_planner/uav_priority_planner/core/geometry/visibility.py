"""
Exact planar shortest paths among convex polygons, on a reduced visibility graph.

At one flight level the obstacles are convex polygons (the footprints of the buildings that
reach that level, grown by a clearance; they may overlap). A path may touch or slide along a
polygon's boundary but never enter the OPEN interior of any polygon. Between two free points
the shortest such path is a polyline whose inner vertices are polygon corners, and at each of
them the path bends around the corner's own polygon: both path segments at a corner c of
polygon P leave all of P on one closed side of their lines (P's wedge at c lies inside the
turn; no other polygon at c can make the path bend, since an obstacle that stops a shortcut
must lie inside the turn without containing either path segment, and only a corner of angle
below 180 degrees fits there). So the graph below holds every shortest path:

- Nodes: every corner (of every polygon) that is not strictly inside another polygon. Two
  polygons sharing a corner give two nodes at the same place, each with its own polygon.
- Corner edges: u-v whenever the segment crosses no open interior and is tangent at both
  ends, each with respect to its own corner's polygon (both neighbours of u in its polygon
  on one closed side of the line u-v, within ``_TANGENT_SLACK_M``; the same at v). The
  rule prunes about three pairs in four and never an edge a shortest path can use; loosening
  it only adds valid edges.
- A query point joins every corner it sees (tangent rule at the corner only) and the other
  query points it sees directly; shortest paths are scipy's Dijkstra on that graph.

The visibility test is exact for convex polygons: a segment A + t (B - A), t in [0, 1],
crosses polygon P when the Cyrus-Beck clip of the segment against P's half-planes, each moved
``VISIBILITY_TOLERANCE_M`` inwards, leaves a non-empty parameter interval: the segment gets
more than 1e-9 m deep into P. A segment along an edge, through a corner or ending on the
boundary is therefore visible, and a point is blocked only when it is more than 1e-9 m inside
some polygon. Consequences of the definition: two polygons that only touch (along an edge or
at a corner) leave a zero-width passage between them; a polygon of zero area blocks nothing.

Candidate polygons come from a uniform grid over the polygons' bounding boxes (grown by
``_PREFILTER_PAD_M``), walked row by row as in :mod:`.los_kernel`; the grid only chooses which
polygons to test, conservatively, so the result is that of testing every polygon. The kernels
are compiled with numba without fastmath (IEEE float64) and cached on disk.
"""

import math
import time
from typing import Optional, Tuple

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .los_kernel import clip_interval, walk_rows
from ..errors import InvalidInputError

#: Depth [m] a segment must reach inside a polygon to cross its open interior (and a point
#: to be blocked). float64 rounding of the clip at city coordinates (|x| < 1e5 m) stays below
#: 1e-10 m, so exact contact (along an edge, through a corner) is visible, and any real
#: crossing deeper than a nanometre is caught. It is a property of this module's exact test
#: only (the 3D LoS model has its own, ``LOS_TOLERANCE_M``), hence kept here.
VISIBILITY_TOLERANCE_M = 1e-9

#: Slack of the tangent rule [m]: a neighbour within this distance of the line counts as on
#: it. Pruning less is always safe (every edge kept is checked for visibility), so this is
#: generous against rounding.
_TANGENT_SLACK_M = 1e-6

#: Growth of every polygon's bounding box in the grid prefilter only [m]; far above rounding.
_PREFILTER_PAD_M = 1e-3

#: The grid walk visits every cell a segment passes within this many cell widths of [-].
_EDGE_CELLS = 1e-6

#: Most cells a grid may have; the cell size grows when a scene would need more.
_MAX_CELLS = 1 << 20

#: Cell side relative to the median polygon bounding-box side.
_CELL_PER_FOOTPRINT = 1.0

#: Relative tolerance of the convexity check of the input polygons.
_CONVEX_REL_TOL = 1e-9


@numba.njit(cache=True, inline='always')
def _crosses(ax, ay, dx, dy, tab, q, tol):
    """Whether A + t d, t in [0, 1], gets deeper than tol into polygon q (Cyrus-Beck)."""
    t_lo = 0.0
    t_hi = 1.0
    for e in range(4):
        nx = tab[q, 8 + 2 * e]
        ny = tab[q, 9 + 2 * e]
        if nx == 0.0 and ny == 0.0:
            continue   # a zero-length edge: no half-plane
        # Signed depth of A beyond the moved edge line, and its rate along the segment.
        num = nx * (ax - tab[q, 2 * e]) + ny * (ay - tab[q, 2 * e + 1]) - tol
        den = nx * dx + ny * dy
        if den == 0.0:
            if num <= 0.0:
                return False
        elif den > 0.0:
            t = -num / den
            if t > t_lo:
                t_lo = t
        else:
            t = -num / den
            if t < t_hi:
                t_hi = t
        if t_lo >= t_hi:
            return False
    return True


@numba.njit(cache=True, inline='always')
def _tangent(ux, uy, dx, dy, px, py, qx, qy, lim):
    """Whether neighbours p and q of corner u lie on one closed side of the line u + s d."""
    s1 = dx * (py - uy) - dy * (px - ux)
    s2 = dx * (qy - uy) - dy * (qx - ux)
    return not ((s1 > lim and s2 < -lim) or (s1 < -lim and s2 > lim))


@numba.njit(cache=True)
def _blocked(ax, ay, bx, by, tab, tol, bounds, ox, oy, inv, nx, ny, cell_start, cell_items,
             stamp, sid):
    """Whether segment a-b crosses a polygon, testing each candidate of the grid walk once."""
    e = _EDGE_CELLS
    dx = bx - ax
    dy = by - ay
    s_lo, s_hi = clip_interval(ax, dx, bounds[0], bounds[1], 0.0, 1.0)
    s_lo, s_hi = clip_interval(ay, dy, bounds[2], bounds[3], s_lo, s_hi)
    if s_lo > s_hi:
        return False
    gx0 = (ax + s_lo * dx - ox) * inv
    gy0 = (ay + s_lo * dy - oy) * inv
    dgx = (ax + s_hi * dx - ox) * inv - gx0
    dgy = (ay + s_hi * dy - oy) * inv - gy0
    r_a, r_b, r_step, y_in, y_out = walk_rows(gy0, dgy, e, ny)
    inv_dgy = 1.0 / dgy if dgy != 0.0 else 0.0
    for k in range((r_b - r_a) * r_step + 1):
        iy = r_a + k * r_step
        # Parameter range over which the walk is within e of row iy.
        if dgy == 0.0:
            t_in = 0.0
            t_out = 1.0
        else:
            t_in = max((iy + y_in - gy0) * inv_dgy, 0.0)
            t_out = min((iy + y_out - gy0) * inv_dgy, 1.0)
            if t_in > t_out:
                continue
        xa = gx0 + t_in * dgx
        xb = gx0 + t_out * dgx
        if dgx >= 0.0:
            c_a = math.floor(xa - e)
            c_b = math.floor(xb + e)
            c_step = 1
        else:
            c_a = math.floor(xa + e)
            c_b = math.floor(xb - e)
            c_step = -1
        c_a = min(max(c_a, 0), nx - 1)
        c_b = min(max(c_b, 0), nx - 1)
        row = iy * nx
        for m in range((c_b - c_a) * c_step + 1):
            c = row + c_a + m * c_step
            for j in range(cell_start[c], cell_start[c + 1]):
                q = cell_items[j]
                if stamp[q] == sid:
                    continue
                stamp[q] = sid
                if _crosses(ax, ay, dx, dy, tab, q, tol):
                    return True
    return False


@numba.njit(cache=True, nogil=True)
def _segments_blocked(a, b, tab, tol, bounds, ox, oy, inv, nx, ny, cell_start, cell_items,
                      out):
    """Set out[i] to whether segment a[i]-b[i] crosses a polygon's open interior."""
    stamp = np.full(tab.shape[0], -1, np.int64)
    for i in range(a.shape[0]):
        out[i] = _blocked(a[i, 0], a[i, 1], b[i, 0], b[i, 1], tab, tol, bounds, ox, oy, inv,
                          nx, ny, cell_start, cell_items, stamp, i)


@numba.njit(cache=True)
def _grow(arr, m):
    """Return arr with twice the room, its first m entries kept."""
    bigger = np.empty(2 * arr.shape[0], arr.dtype)
    bigger[:m] = arr[:m]
    return bigger


@numba.njit(cache=True, nogil=True)
def _corner_edges(xy, prv, nxt, slack, tab, tol, bounds, ox, oy, inv, nx, ny, cell_start,
                  cell_items):
    """Return the corner pairs i < j that are tangent at both ends and see each other."""
    n = xy.shape[0]
    stamp = np.full(tab.shape[0], -1, np.int64)
    ei = np.empty(max(16, 4 * n), np.int64)
    ej = np.empty(max(16, 4 * n), np.int64)
    m = 0
    sid = 0
    for i in range(n):
        ux = xy[i, 0]
        uy = xy[i, 1]
        for j in range(i + 1, n):
            vx = xy[j, 0]
            vy = xy[j, 1]
            dx = vx - ux
            dy = vy - uy
            lim = slack * math.sqrt(dx * dx + dy * dy)
            if lim == 0.0:
                continue   # the same place: never a step of a shortest path
            if not _tangent(ux, uy, dx, dy, prv[i, 0], prv[i, 1], nxt[i, 0], nxt[i, 1], lim):
                continue
            if not _tangent(vx, vy, -dx, -dy, prv[j, 0], prv[j, 1], nxt[j, 0], nxt[j, 1],
                            lim):
                continue
            sid += 1
            if _blocked(ux, uy, vx, vy, tab, tol, bounds, ox, oy, inv, nx, ny, cell_start,
                        cell_items, stamp, sid):
                continue
            if m == ei.shape[0]:
                ei = _grow(ei, m)
                ej = _grow(ej, m)
            ei[m] = i
            ej[m] = j
            m += 1
    return ei[:m].copy(), ej[:m].copy()


@numba.njit(cache=True, nogil=True)
def _query_edges(pts, xy, prv, nxt, slack, tab, tol, bounds, ox, oy, inv, nx, ny, cell_start,
                 cell_items):
    """Return the (point, corner) pairs that see each other, tangent at the corner."""
    n = xy.shape[0]
    stamp = np.full(tab.shape[0], -1, np.int64)
    ei = np.empty(max(16, 4 * n), np.int64)
    ej = np.empty(max(16, 4 * n), np.int64)
    m = 0
    sid = 0
    for i in range(pts.shape[0]):
        px = pts[i, 0]
        py = pts[i, 1]
        for j in range(n):
            cx = xy[j, 0]
            cy = xy[j, 1]
            dx = px - cx
            dy = py - cy
            lim = slack * math.sqrt(dx * dx + dy * dy)
            if lim > 0.0 and not _tangent(cx, cy, dx, dy, prv[j, 0], prv[j, 1], nxt[j, 0],
                                          nxt[j, 1], lim):
                continue
            sid += 1
            if _blocked(cx, cy, px, py, tab, tol, bounds, ox, oy, inv, nx, ny, cell_start,
                        cell_items, stamp, sid):
                continue
            if m == ei.shape[0]:
                ei = _grow(ei, m)
                ej = _grow(ej, m)
            ei[m] = i
            ej[m] = j
            m += 1
    return ei[:m].copy(), ej[:m].copy()


def _as_points(points_xy, name: str) -> np.ndarray:
    """Return points as a C-contiguous (m, 2) float array; one point (2,) gives (1, 2)."""
    try:
        arr = np.asarray(points_xy, dtype=float)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f'{name}: not an array of numbers ({err})') from err
    if arr.shape == (2,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidInputError(f'{name}: expected shape (m, 2), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise InvalidInputError(f'{name}: point {bad} is not finite')
    return np.ascontiguousarray(arr)


def _as_polygons(polygons_xy) -> np.ndarray:
    """Return validated convex quadrilaterals, counter-clockwise, as a (k, 4, 2) copy."""
    try:
        arr = np.array(polygons_xy, dtype=float)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f'polygons_xy: not an array of numbers ({err})') from err
    if arr.size == 0:
        arr = arr.reshape(0, 4, 2)
    if arr.ndim != 3 or arr.shape[1:] != (4, 2):
        raise InvalidInputError(f'polygons_xy: expected shape (k, 4, 2), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=(1, 2)))[0])
        raise InvalidInputError(f'polygons_xy: polygon {bad} has a coordinate that is not '
                                'finite')
    x, y = arr[..., 0], arr[..., 1]
    area2 = np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
    cw = area2 < 0.0
    arr[cw] = arr[cw, ::-1]
    edge = np.roll(arr, -1, axis=1) - arr
    prev = np.roll(edge, 1, axis=1)
    turn = prev[..., 0] * edge[..., 1] - prev[..., 1] * edge[..., 0]
    scale = np.hypot(prev[..., 0], prev[..., 1]) * np.hypot(edge[..., 0], edge[..., 1])
    bad = np.flatnonzero((turn < -_CONVEX_REL_TOL * scale).any(axis=1))
    if bad.size:
        raise InvalidInputError(f'polygons_xy: polygon {int(bad[0])} is not convex (or its '
                                'corners are not in order around it)')
    return arr


def _pack(polys: np.ndarray) -> np.ndarray:
    """Return the kernel table: per polygon its 4 corners, then its 4 inward unit normals."""
    edge = np.roll(polys, -1, axis=1) - polys
    length = np.hypot(edge[..., 0], edge[..., 1])
    safe = np.where(length > 0.0, length, 1.0)
    normal = np.stack([-edge[..., 1], edge[..., 0]], axis=-1) / safe[..., None]
    normal[length == 0.0] = 0.0
    return np.ascontiguousarray(np.concatenate([polys.reshape(-1, 8),
                                                normal.reshape(-1, 8)], axis=1))


def _grid(polys: np.ndarray, solid: np.ndarray) -> tuple:
    """
    Register the polygons that have an interior in a uniform grid over their bounding boxes.

    Returns
    -------
    tuple
        bounds (xmin, xmax, ymin, ymax), origin x, origin y, 1 / cell side, nx, ny,
        cell_start, cell_items: the polygons of cell c are
        ``cell_items[cell_start[c]:cell_start[c + 1]]``, cell (ix, iy) being ``iy * nx + ix``.

    """
    idx = np.flatnonzero(solid)
    if idx.size == 0:
        # One empty cell: every walk visits it and finds nothing.
        return (np.zeros(4), 0.0, 0.0, 1.0, 1, 1, np.zeros(2, np.int64),
                np.zeros(0, np.int64))
    pad = _PREFILTER_PAD_M
    lo = polys[idx].min(axis=1) - pad
    hi = polys[idx].max(axis=1) + pad
    x0, y0 = float(lo[:, 0].min()), float(lo[:, 1].min())
    span_x = float(hi[:, 0].max()) - x0
    span_y = float(hi[:, 1].max()) - y0
    cell = _CELL_PER_FOOTPRINT * float(np.median(np.maximum(hi - lo, 0.0).mean(axis=1)))
    cell = max(cell, math.sqrt(span_x * span_y / _MAX_CELLS), 1e-3)
    nx = int(span_x // cell) + 1
    ny = int(span_y // cell) + 1
    while nx * ny > _MAX_CELLS:
        cell *= 1.5
        nx = int(span_x // cell) + 1
        ny = int(span_y // cell) + 1
    ix0 = np.clip(np.floor((lo[:, 0] - x0) / cell), 0, nx - 1).astype(np.int64)
    ix1 = np.clip(np.floor((hi[:, 0] - x0) / cell), 0, nx - 1).astype(np.int64)
    iy0 = np.clip(np.floor((lo[:, 1] - y0) / cell), 0, ny - 1).astype(np.int64)
    iy1 = np.clip(np.floor((hi[:, 1] - y0) / cell), 0, ny - 1).astype(np.int64)
    wx = ix1 - ix0 + 1
    per = wx * (iy1 - iy0 + 1)
    owner = np.repeat(np.arange(idx.size, dtype=np.int64), per)
    local = np.arange(owner.size, dtype=np.int64) - np.repeat(np.cumsum(per) - per, per)
    cells = (iy0[owner] + local // wx[owner]) * nx + ix0[owner] + local % wx[owner]
    order = np.argsort(cells, kind='stable')
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(np.bincount(cells, minlength=nx * ny), out=start[1:])
    bounds = np.array([x0, float(hi[:, 0].max()), y0, float(hi[:, 1].max())])
    return (bounds, x0, y0, 1.0 / cell, nx, ny, start,
            np.ascontiguousarray(idx[owner[order]]))


class PlanarVisibility:
    """
    Shortest obstacle-avoiding paths in the plane among convex quadrilaterals.

    Parameters
    ----------
    polygons_xy : (k, 4, 2) float
        Corners of each polygon, in order around it (counter-clockwise, as
        ``CuboidSet.corners_xy()`` gives them; clockwise ones are reversed), ENU [m]. The
        polygons must be convex and may overlap; k may be 0.

    Attributes
    ----------
    polygons_xy : (k, 4, 2) float
        The polygons, counter-clockwise, read-only.
    corners_xy : (V, 2) float
        The graph nodes: the corners that are not strictly inside another polygon, read-only.
    n_edges : int
        Undirected edges between corners.
    build_s : float
        Time the construction took [s].

    Raises
    ------
    InvalidInputError
        If polygons_xy does not have shape (k, 4, 2), holds a value that is not finite, or a
        polygon that is not convex.

    """

    def __init__(self, polygons_xy: np.ndarray) -> None:
        start = time.perf_counter()
        polys = _as_polygons(polygons_xy)
        self.polygons_xy = polys
        polys.setflags(write=False)
        x, y = polys[..., 0], polys[..., 1]
        area2 = np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
        self._tab = _pack(polys)
        self._geo = (self._tab, VISIBILITY_TOLERANCE_M) + _grid(polys, area2 > 0.0)
        corners = polys.reshape(-1, 2)
        keep = ~self.blocked_xy(corners) if len(corners) else np.zeros(0, bool)
        self.corners_xy = np.ascontiguousarray(corners[keep])
        self.corners_xy.setflags(write=False)
        self._prev = np.ascontiguousarray(np.roll(polys, 1, axis=1).reshape(-1, 2)[keep])
        self._next = np.ascontiguousarray(np.roll(polys, -1, axis=1).reshape(-1, 2)[keep])
        if len(self.corners_xy):
            ei, ej = _corner_edges(self.corners_xy, self._prev, self._next, _TANGENT_SLACK_M,
                                   *self._geo)
        else:
            ei = ej = np.zeros(0, np.int64)
        self._ei, self._ej = ei, ej
        self._ew = np.hypot(*(self.corners_xy[ej] - self.corners_xy[ei]).T)
        self.n_edges = int(ei.size)
        self.build_s = time.perf_counter() - start

    def blocked_xy(self, points_xy: np.ndarray) -> np.ndarray:
        """
        Return whether each point is strictly inside some polygon.

        Parameters
        ----------
        points_xy : (m, 2) float
            Points, ENU [m]; one point (2,) is taken as (1, 2).

        Returns
        -------
        (m,) bool
            True where the point is more than ``VISIBILITY_TOLERANCE_M`` inside a polygon.

        """
        pts = _as_points(points_xy, 'points_xy')
        out = np.zeros(len(pts), dtype=bool)
        _segments_blocked(pts, pts, *self._geo, out)
        return out

    def visible(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """
        Return whether each segment a[i]-b[i] stays out of every polygon's open interior.

        Parameters
        ----------
        a_xy, b_xy : (m, 2) float
            Segment ends, ENU [m]; one point (2,) is taken as (1, 2).

        Returns
        -------
        (m,) bool
            False where the segment gets more than ``VISIBILITY_TOLERANCE_M`` deep into a
            polygon (a blocked end included); touching is visible.

        Raises
        ------
        InvalidInputError
            If the shapes differ or are not (m, 2), or a value is not finite.

        """
        a = _as_points(a_xy, 'a_xy')
        b = _as_points(b_xy, 'b_xy')
        if a.shape != b.shape:
            raise InvalidInputError(f'a_xy and b_xy: {len(a)} and {len(b)} points')
        return ~self._blocked_segments(a, b)

    def distances(self, points_xy: np.ndarray,
                  targets_xy: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return the shortest obstacle-avoiding path lengths between points and targets.

        Parameters
        ----------
        points_xy : (p, 2) float
            Start points, ENU [m].
        targets_xy : (q, 2) float, optional
            End points, ENU [m]; None: the start points.

        Returns
        -------
        (p, q) float
            Path lengths [m]; inf where an end is blocked or no path exists.

        """
        src = _as_points(points_xy, 'points_xy')
        same = targets_xy is None
        dst = src if same else _as_points(targets_xy, 'targets_xy')
        p, q = len(src), len(dst)
        out = np.full((p, q), np.inf)
        if p == 0 or q == 0:
            return out
        free_s = ~self.blocked_xy(src)
        free_d = free_s if same else ~self.blocked_xy(dst)
        # Straight segments.
        ii, jj = np.nonzero(free_s[:, None] & free_d[None, :])
        if same:
            upper = ii <= jj
            ii, jj = ii[upper], jj[upper]
        ok = ~self._blocked_segments(src[ii], dst[jj])
        ii, jj = ii[ok], jj[ok]
        out[ii, jj] = np.hypot(*(dst[jj] - src[ii]).T)
        if same:
            out[jj, ii] = out[ii, jj]
        # Paths around corners, from the smaller side (lengths are symmetric).
        if len(self.corners_xy) and free_s.any() and free_d.any():
            if not same and q < p:
                out = np.minimum(out, self._via_corners(dst, src, free_d, free_s, False)[0].T)
            else:
                out = np.minimum(out, self._via_corners(src, dst, free_s, free_d, same)[0])
        return out

    def path(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """
        Return a shortest obstacle-avoiding path from a to b.

        Parameters
        ----------
        a_xy, b_xy : (2,) float
            Ends, ENU [m].

        Returns
        -------
        (j, 2) float
            The polyline, a and b included (j >= 2), inner vertices at polygon corners;
            shape (0, 2) if an end is blocked or no path exists.

        """
        a = _as_points(a_xy, 'a_xy')
        b = _as_points(b_xy, 'b_xy')
        if len(a) != 1 or len(b) != 1:
            raise InvalidInputError(f'path: one point each, got {len(a)} and {len(b)}')
        none = np.zeros((0, 2))
        if self.blocked_xy(a)[0] or self.blocked_xy(b)[0]:
            return none
        if not self._blocked_segments(a, b)[0]:
            return np.vstack([a, b])
        if not len(self.corners_xy):
            return none
        dist, pred = self._via_corners(a, b, np.ones(1, bool), np.ones(1, bool), False,
                                       predecessors=True)
        if not np.isfinite(dist[0, 0]):
            return none
        v = len(self.corners_xy)
        node = v + 1   # the target's node
        inner = []
        node = pred[0, node]
        while node != v:
            inner.append(node)
            node = pred[0, node]
        return np.vstack([a, self.corners_xy[inner[::-1]], b])

    # -- internals ------------------------------------------------------------------------

    def _blocked_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = np.zeros(len(a), dtype=bool)
        if len(a):
            _segments_blocked(np.ascontiguousarray(a), np.ascontiguousarray(b), *self._geo,
                              out)
        return out

    def _point_edges(self, pts: np.ndarray, free: np.ndarray) -> Tuple[np.ndarray, ...]:
        """Return (point index, corner index, length) of the point-corner edges."""
        idx = np.flatnonzero(free)
        pi, cj = _query_edges(np.ascontiguousarray(pts[idx]), self.corners_xy, self._prev,
                              self._next, _TANGENT_SLACK_M, *self._geo)
        pi = idx[pi]
        return pi, cj, np.hypot(*(self.corners_xy[cj] - pts[pi]).T)

    def _via_corners(self, src: np.ndarray, dst: np.ndarray, free_s: np.ndarray,
                     free_d: np.ndarray, same: bool, predecessors: bool = False) -> tuple:
        """
        Return the lengths of the shortest paths src[i] -> dst[j] through at least a corner.

        The directed graph has the corners (both ways), then one source node per src point
        (edges out to the corners it sees), then one target node per dst point (edges in).
        Returns the (len(src), len(dst)) lengths and, if asked, Dijkstra's predecessors.
        """
        v, p, q = len(self.corners_xy), len(src), len(dst)
        si, sc, sw = self._point_edges(src, free_s)
        ti, tc, tw = (si, sc, sw) if same else self._point_edges(dst, free_d)
        rows = np.concatenate([self._ei, self._ej, v + si, tc])
        cols = np.concatenate([self._ej, self._ei, sc, v + p + ti])
        weights = np.concatenate([self._ew, self._ew, sw, tw])
        n = v + p + q
        graph = csr_matrix((weights, (rows, cols)), shape=(n, n))
        sources = v + np.flatnonzero(free_s)
        out = np.full((p, q), np.inf)
        res = dijkstra(graph, directed=True, indices=sources,
                       return_predecessors=predecessors)
        dist = res[0] if predecessors else res
        out[free_s] = dist[:, v + p:]
        if predecessors:
            return out, res[1]
        return out, None
