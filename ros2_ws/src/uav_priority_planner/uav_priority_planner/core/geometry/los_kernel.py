"""
Compiled exact line of sight: a uniform 2D grid over the cuboids and a numba kernel.

The kernel answers the same question as the vectorized numpy test of :mod:`.los`, with the
same floating-point operations: a segment P(s) = A + s (B - A), s in [0, 1], is blocked by a
cuboid when the slab method in the cuboid's frame finds a non-empty parameter interval
against the box inflated by the tolerance (touching is blocked). Only the choice of which
cuboids to test differs, and it is conservative:

- Each cuboid is registered in every cell of a uniform grid that its inflated footprint's
  bounding box, grown by ``LOS_PREFILTER_PAD_M``, overlaps (CSR arrays: ``cell_start``,
  ``cell_items``), and each cell keeps the highest inflated top of its cuboids
  (``cell_top_m``, also grown by ``LOS_PREFILTER_PAD_M``).
- A segment is first clipped (by the same slab rule, with the same pad) to the height band
  and the 2D bounds spanned by all cuboids; only that part can be blocked.
- The clipped part is walked from its lower end, row of cells by row of cells, visiting in
  each row every cell its 2D projection comes within ``LOS_GRID_EDGE_CELLS`` cell widths of (a
  conservative rasterization: a segment exactly on a cell edge visits both cells). A cell is
  skipped when the segment is higher, where it enters the cell, than every cuboid in it.
- The candidates of a visited cell are tested exactly; the first hit ends the walk.

The pad (1e-3 m) and the edge margin are many orders of magnitude larger than float64
rounding at city coordinates (below 1e-9 m for |x| < 1e6 m), so a cuboid that the exact test
would report is always among those tested: the kernel and the numpy test agree bit for bit.
The kernel is compiled without fastmath (IEEE float64 throughout, no contraction into fused
multiply-adds), runs in parallel over segments for large batches (serially for small ones),
releases the GIL, and is cached on disk (``cache=True``, in ``__pycache__`` next to this file)
so only the first process after a change pays the compilation (about 1.5 s for the serial
kernel, 2 s for the parallel one, on the project's 2-core machine; loading from the cache
takes about 0.3 s).
"""

from dataclasses import dataclass
import math
import threading
from typing import Optional

import numba
import numpy as np

# LOS_GRID_EDGE_CELLS is frozen into the compiled kernel when it compiles (constants.py).
from ..constants import LOS_GRID_EDGE_CELLS, LOS_PREFILTER_PAD_M

#: Most cells a grid may have; the cell size grows when a scene would need more.
_MAX_CELLS = 1 << 22

#: Smallest batch run in parallel (smaller ones run serially).
PARALLEL_MIN_SEGMENTS = 4096

#: Segments per parallel work item.
_CHUNK_SEGMENTS = 2048

#: Held while a parallel launch runs: a second caller thread meanwhile runs serially (some
#: numba threading layers, e.g. workqueue, cannot launch from two threads at once).
_PARALLEL_LOCK = threading.Lock()

#: Cell size relative to the median footprint bounding-box side (chosen by bench/bench_los.py).
_CELL_PER_FOOTPRINT = 0.75


@dataclass(frozen=True)
class LosGrid:
    """
    The uniform 2D grid of the compiled kernel (cells of ``cell_m`` x ``cell_m``).

    Parameters
    ----------
    origin_xy_m : (2,) float
        Lower-left corner of cell (0, 0), ENU [m].
    cell_m
        Side of a cell [m].
    nx, ny
        Number of cells along x and y; cell (ix, iy) is number ``iy * nx + ix``.
    cell_start : (nx * ny + 1,) int64
        The cuboids of cell c are ``cell_items[cell_start[c]:cell_start[c + 1]]``.
    cell_items : (m,) int64
        Cuboid indices, cell by cell.
    cell_top_m : (nx * ny,) float
        Highest inflated top among a cell's cuboids plus the pad, -inf for an empty cell [m].
    bounds_m : (6,) float
        xmin, xmax, ymin, ymax, zmin, zmax of all inflated cuboids, grown by the pad [m].

    """

    origin_xy_m: np.ndarray
    cell_m: float
    nx: int
    ny: int
    cell_start: np.ndarray
    cell_items: np.ndarray
    cell_top_m: np.ndarray
    bounds_m: np.ndarray


def build_grid(center_xy_m: np.ndarray, cos: np.ndarray, sin: np.ndarray, half_m: np.ndarray,
               zlo_m: np.ndarray, zhi_m: np.ndarray, cell_m: Optional[float] = None) -> LosGrid:
    """
    Register inflated cuboids in a uniform grid sized from their median footprint.

    Parameters
    ----------
    center_xy_m : (n, 2) float
        Footprint centres, ENU [m]; n >= 1.
    cos, sin : (n,) float
        Cosine and sine of each cuboid's yaw.
    half_m : (n, 2) float
        Inflated half-length and half-width [m].
    zlo_m, zhi_m : (n,) float
        Inflated bottom and top [m].
    cell_m
        Side of a cell [m], > 0; None: ``_CELL_PER_FOOTPRINT`` times the median side of the
        footprints' bounding boxes. Either way it grows if the grid would exceed
        ``_MAX_CELLS`` cells.

    Returns
    -------
    LosGrid
        The grid and its cell lists.

    """
    pad = LOS_PREFILTER_PAD_M
    ext_x = np.abs(cos) * half_m[:, 0] + np.abs(sin) * half_m[:, 1] + pad
    ext_y = np.abs(sin) * half_m[:, 0] + np.abs(cos) * half_m[:, 1] + pad
    xmin = center_xy_m[:, 0] - ext_x
    xmax = center_xy_m[:, 0] + ext_x
    ymin = center_xy_m[:, 1] - ext_y
    ymax = center_xy_m[:, 1] + ext_y
    x0, y0 = float(xmin.min()), float(ymin.min())
    span_x = float(xmax.max()) - x0
    span_y = float(ymax.max()) - y0
    if cell_m is None:
        cell = _CELL_PER_FOOTPRINT * float(np.median(ext_x + ext_y))
    else:
        cell = float(cell_m)
    # Never more than _MAX_CELLS cells, however spread out the scene is.
    cell = max(cell, math.sqrt(span_x * span_y / _MAX_CELLS), 1e-3)
    nx = int(span_x // cell) + 1
    ny = int(span_y // cell) + 1
    while nx * ny > _MAX_CELLS:
        cell *= 1.5
        nx = int(span_x // cell) + 1
        ny = int(span_y // cell) + 1
    ix0 = np.clip(np.floor((xmin - x0) / cell), 0, nx - 1).astype(np.int64)
    ix1 = np.clip(np.floor((xmax - x0) / cell), 0, nx - 1).astype(np.int64)
    iy0 = np.clip(np.floor((ymin - y0) / cell), 0, ny - 1).astype(np.int64)
    iy1 = np.clip(np.floor((ymax - y0) / cell), 0, ny - 1).astype(np.int64)
    wx = ix1 - ix0 + 1
    wy = iy1 - iy0 + 1
    per_cuboid = wx * wy
    owner = np.repeat(np.arange(len(cos), dtype=np.int64), per_cuboid)
    # Position of each registration inside its cuboid's rectangle of cells.
    local = np.arange(owner.size, dtype=np.int64) - np.repeat(
        np.cumsum(per_cuboid) - per_cuboid, per_cuboid)
    cx = ix0[owner] + local % wx[owner]
    cy = iy0[owner] + local // wx[owner]
    cells = cy * nx + cx
    order = np.argsort(cells, kind='stable')
    cells = cells[order]
    items = owner[order]
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(np.bincount(cells, minlength=nx * ny), out=start[1:])
    top = np.full(nx * ny, -np.inf)
    np.maximum.at(top, cells, zhi_m[items] + pad)
    bounds = np.array([x0, float(xmax.max()), y0, float(ymax.max()),
                       float(zlo_m.min()) - pad, float(zhi_m.max()) + pad])
    return LosGrid(np.array([x0, y0]), cell, nx, ny, start, np.ascontiguousarray(items), top,
                   bounds)


@numba.njit(cache=True, inline='always')
def walk_rows(gy0, dgy, e, ny):
    """
    Return the grid rows a walk from row coordinate gy0 by dgy visits, in walking order.

    (first row, last row, step +1 or -1, where the walk enters and leaves a row relative to
    its lower edge): within ``e`` cell widths of each row, on the side the walk comes from,
    clamped to the ny rows. The transit graph's walk (:mod:`.visibility`) uses it too.
    """
    if dgy >= 0.0:
        r_a = math.floor(gy0 - e)
        r_b = math.floor(gy0 + dgy + e)
        r_step = 1
        y_in = -e
        y_out = 1.0 + e
    else:
        r_a = math.floor(gy0 + e)
        r_b = math.floor(gy0 + dgy - e)
        r_step = -1
        y_in = 1.0 + e
        y_out = -e
    return min(max(r_a, 0), ny - 1), min(max(r_b, 0), ny - 1), r_step, y_in, y_out


@numba.njit(cache=True, inline='always')
def clip_interval(p, d, lo, hi, t_lo, t_hi):
    """
    Intersect [t_lo, t_hi] with {t : lo <= p + t d <= hi}, as ``los._clip_slab``.

    One slab of the slab method; the transit graph's kernels (:mod:`.visibility`) use it too.
    """
    if d != 0.0:
        t1 = (lo - p) / d
        t2 = (hi - p) / d
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > t_lo:
            t_lo = t1
        if t2 < t_hi:
            t_hi = t2
    elif p < lo or p > hi:
        t_hi = -np.inf
    return t_lo, t_hi


@numba.njit(cache=True, inline='always')
def _cuboid_blocks(ax, ay, az, d2x, d2y, dz, c, s, cx, cy, hx, hy, zlo, zhi):
    """Exact slab test of one segment against one inflated cuboid, as ``_pairs_blocked``."""
    # The final interval is max(0, nears) .. min(1, fars): the order of the slabs does not
    # change it, so the cheapest (z) goes first and the test stops once it is empty.
    t_lo, t_hi = clip_interval(az, dz, zlo, zhi, 0.0, 1.0)
    if t_lo > t_hi:
        return False
    rx = ax - cx
    ry = ay - cy
    px = c * rx + s * ry
    ddx = c * d2x + s * d2y
    t_lo, t_hi = clip_interval(px, ddx, -hx, hx, t_lo, t_hi)
    if t_lo > t_hi:
        return False
    py = -s * rx + c * ry
    ddy = -s * d2x + c * d2y
    t_lo, t_hi = clip_interval(py, ddy, -hy, hy, t_lo, t_hi)
    return t_lo <= t_hi


@numba.njit(cache=True, nogil=True)
def _blocked_range(a, b, cub, bounds, ox, oy, cell, nx, ny, cell_start, cell_items, cell_top,
                   out, first, stop):
    """Set out[i] for the segments first <= i < stop, walking the grid from each lower end."""
    # One function body for the whole range, helpers on scalars only: numba would otherwise
    # count references to the arrays (atomically) at every segment.
    e = LOS_GRID_EDGE_CELLS
    inv = 1.0 / cell
    z_top = bounds[5]
    for i in range(first, stop):
        ax = a[i, 0]
        ay = a[i, 1]
        az = a[i, 2]
        d2x = b[i, 0] - ax
        d2y = b[i, 1] - ay
        dz = b[i, 2] - az
        out[i] = False
        # The part of the segment inside the obstacles' padded bounding box.
        s_lo, s_hi = clip_interval(az, dz, bounds[4], bounds[5], 0.0, 1.0)
        s_lo, s_hi = clip_interval(ax, d2x, bounds[0], bounds[1], s_lo, s_hi)
        s_lo, s_hi = clip_interval(ay, d2y, bounds[2], bounds[3], s_lo, s_hi)
        if s_lo > s_hi:
            continue
        if dz < 0.0:
            s_lo, s_hi = s_hi, s_lo
        # Walk parameter t in [0, 1] from the lower end Q0 to the higher end Q1, in cells.
        gx0 = (ax + s_lo * d2x - ox) * inv
        gy0 = (ay + s_lo * d2y - oy) * inv
        dgx = (ax + s_hi * d2x - ox) * inv - gx0
        dgy = (ay + s_hi * d2y - oy) * inv - gy0
        z0 = az + s_lo * dz
        dzw = max(az + s_hi * dz - z0, 0.0)
        # Rows in walking order, and where the walk enters and leaves a row, relative to its
        # lower edge (within e of it, on the side the walk comes from).
        r_a, r_b, r_step, y_in, y_out = walk_rows(gy0, dgy, e, ny)
        # The same for the columns of a row.
        if dgx >= 0.0:
            c_step = 1
            x_in = -e
        else:
            c_step = -1
            x_in = 1.0 + e
        flat = dgy == 0.0
        inv_dgy = 1.0 / dgy if dgy != 0.0 else 0.0
        inv_dgx = 1.0 / dgx if dgx != 0.0 else 0.0   # dgx = 0: the t_c below is t_in
        hit = False
        for k in range((r_b - r_a) * r_step + 1):
            iy = r_a + k * r_step
            # Parameter range over which the walk is within e of row iy.
            if flat:
                t_in = 0.0
                t_out = 1.0
            else:
                t_in = max((iy + y_in - gy0) * inv_dgy, 0.0)
                t_out = min((iy + y_out - gy0) * inv_dgy, 1.0)
                if t_in > t_out:
                    continue
            if z0 + t_in * dzw > z_top:
                break
            xa = gx0 + t_in * dgx
            xb = gx0 + t_out * dgx
            if c_step > 0:
                c_a = math.floor(xa - e)
                c_b = math.floor(xb + e)
            else:
                c_a = math.floor(xa + e)
                c_b = math.floor(xb - e)
            c_a = min(max(c_a, 0), nx - 1)
            c_b = min(max(c_b, 0), nx - 1)
            row = iy * nx
            for m in range((c_b - c_a) * c_step + 1):
                ix = c_a + m * c_step
                c = row + ix
                # Height of the walk where it enters (within e) the cell: its lowest there.
                if z0 + max((ix + x_in - gx0) * inv_dgx, t_in) * dzw > cell_top[c]:
                    continue
                for j in range(cell_start[c], cell_start[c + 1]):
                    q = cell_items[j]
                    if _cuboid_blocks(ax, ay, az, d2x, d2y, dz, cub[q, 0], cub[q, 1],
                                      cub[q, 2], cub[q, 3], cub[q, 4], cub[q, 5], cub[q, 6],
                                      cub[q, 7]):
                        hit = True
                        break
                if hit:
                    break
            if hit:
                break
        out[i] = hit


def blocked_kernel(a: np.ndarray, b: np.ndarray, cuboids: np.ndarray, grid: LosGrid,
                   out: np.ndarray) -> None:
    """
    Write into ``out`` whether each segment a[i] b[i] is blocked.

    Batches of ``PARALLEL_MIN_SEGMENTS`` or more run in parallel, in chunks of
    ``_CHUNK_SEGMENTS`` handed to whichever thread is free (so a thread slowed down by another
    process does not hold the others up); smaller batches run serially (waking the threads
    costs more than they take, and far more on a busy machine), and so does a batch that
    arrives from another Python thread while a parallel one runs. Thread-safe.

    Parameters
    ----------
    a, b : (n, 3) float, C-contiguous
        Segment endpoints, ENU [m].
    cuboids : (m, 8) float, C-contiguous
        Per cuboid: yaw cosine and sine, centre x and y, inflated half-length and
        half-width, inflated bottom and top [m] (see :func:`pack_cuboids`).
    grid
        The grid of the same cuboids.
    out : (n,) bool
        Result.

    """
    g = grid
    args = (a, b, cuboids, g.bounds_m, float(g.origin_xy_m[0]), float(g.origin_xy_m[1]),
            float(g.cell_m), int(g.nx), int(g.ny), g.cell_start, g.cell_items, g.cell_top_m,
            out)
    n = a.shape[0]
    if n < PARALLEL_MIN_SEGMENTS or not _PARALLEL_LOCK.acquire(blocking=False):
        _blocked_range(*args, 0, n)
        return
    previous = numba.set_parallel_chunksize(1)
    try:
        _blocked_parallel(*args, _CHUNK_SEGMENTS)
    finally:
        numba.set_parallel_chunksize(previous)
        _PARALLEL_LOCK.release()


def pack_cuboids(cos: np.ndarray, sin: np.ndarray, center_xy_m: np.ndarray, half_m: np.ndarray,
                 zlo_m: np.ndarray, zhi_m: np.ndarray) -> np.ndarray:
    """
    Return the kernel's cuboid table: one row of 8 floats (64 bytes) per cuboid.

    Parameters
    ----------
    cos, sin : (m,) float
        Cosine and sine of each cuboid's yaw.
    center_xy_m : (m, 2) float
        Footprint centres, ENU [m].
    half_m : (m, 2) float
        Inflated half-length and half-width [m].
    zlo_m, zhi_m : (m,) float
        Inflated bottom and top [m].

    Returns
    -------
    (m, 8) float
        cos, sin, centre x, centre y, half-length, half-width, bottom, top.

    """
    return np.ascontiguousarray(np.column_stack([cos, sin, center_xy_m, half_m, zlo_m, zhi_m]),
                                dtype=float)


@numba.njit(parallel=True, cache=True, nogil=True)
def _blocked_parallel(a, b, cub, bounds, ox, oy, cell, nx, ny, cell_start, cell_items,
                      cell_top, out, chunk):
    n = a.shape[0]
    for c in numba.prange((n + chunk - 1) // chunk):
        _blocked_range(a, b, cub, bounds, ox, oy, cell, nx, ny, cell_start, cell_items,
                       cell_top, out, c * chunk, min(n, (c + 1) * chunk))
