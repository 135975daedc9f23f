"""
Compiled exact line of sight: a uniform 2D grid over convex prisms and a numba kernel.

The kernel answers the same question as the vectorized numpy test of :mod:`.los`, with the
same floating-point operations: a segment P(s) = A + s (B - A), s in [0, 1], is blocked by a
convex prism when clipping the parameter interval by the prism's height band and by the
half-plane of each footprint edge, all moved out by the tolerance, leaves it non-empty
(touching is blocked; for a cuboid this is the slab method in its own frame). Only the choice
of which prisms to test differs, and it is conservative:

- Each prism is registered in every cell of a uniform grid that the bounding box of its
  inflated footprint, grown by ``LOS_PREFILTER_PAD_M``, overlaps (CSR arrays:
  ``cell_start``, ``cell_items``), and each cell keeps the highest inflated top of its prisms
  (``cell_top_m``, also grown by ``LOS_PREFILTER_PAD_M``).
- A segment is first clipped (by the same slab rule, with the same pad) to the height band
  and the 2D bounds spanned by all prisms; only that part can be blocked.
- The clipped part is walked from its lower end, row of cells by row of cells, visiting in
  each row every cell its 2D projection comes within ``LOS_GRID_EDGE_CELLS`` cell widths of (a
  conservative rasterization: a segment exactly on a cell edge visits both cells). A cell is
  skipped when the segment is higher, where it enters the cell, than every prism in it.
- The candidates of a visited cell are tested exactly; the first hit ends the walk.

The pad (1e-3 m) and the edge margin are many orders of magnitude larger than float64
rounding at city coordinates (below 1e-9 m for |x| < 1e6 m), so a prism that the exact test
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

#: Two edges of a piece share a slab when their normals are opposite to this sine [-]: the
#: shared slab moves the second face by at most this times the piece's radius (1e-9 m for a
#: 1 km piece), far inside LOS_TOLERANCE_M.
PAIR_SINE_TOL = 1e-12

#: A vertex whose inflated (mitred) corner would reach more than this many tolerances beyond
#: it gets a bevel (its interior angle is below 60 degrees).
BEVEL_MITRE_RATIO = 2.0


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


def build_grid(bounds_xy_m: np.ndarray, zlo_m: np.ndarray, zhi_m: np.ndarray,
               cell_m: Optional[float] = None) -> LosGrid:
    """
    Register inflated prisms in a uniform grid sized from their median footprint.

    Parameters
    ----------
    bounds_xy_m : (n, 4) float
        Bounding box of each inflated footprint: xmin, ymin, xmax, ymax, ENU [m]; n >= 1.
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
    xmin = bounds_xy_m[:, 0] - pad
    ymin = bounds_xy_m[:, 1] - pad
    xmax = bounds_xy_m[:, 2] + pad
    ymax = bounds_xy_m[:, 3] + pad
    x0, y0 = float(xmin.min()), float(ymin.min())
    span_x = float(xmax.max()) - x0
    span_y = float(ymax.max()) - y0
    if cell_m is None:
        cell = _CELL_PER_FOOTPRINT * float(np.median(0.5 * (xmax - xmin + ymax - ymin)))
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
    owner = np.repeat(np.arange(len(zhi_m), dtype=np.int64), per_cuboid)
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
def _prism_blocks(ax, ay, az, d2x, d2y, dz, first, table):
    """Exact test of one segment against one inflated convex prism, as ``_pairs_blocked``."""
    # The prism's row from table[first]: bottom, top, reference x and y, the end of the row,
    # then (nx, ny, lo, hi) per slab. The final interval is max(0, nears) .. min(1, fars):
    # the order of the clips does not change it, so the cheapest (z) goes first and the test
    # stops once it is empty.
    t_lo, t_hi = clip_interval(az, dz, table[first], table[first + 1], 0.0, 1.0)
    if t_lo > t_hi:
        return False
    rx = ax - table[first + 2]
    ry = ay - table[first + 3]
    for k in range(first + 5, int(table[first + 4]), 4):
        t_lo, t_hi = clip_interval(table[k] * rx + table[k + 1] * ry,
                                   table[k] * d2x + table[k + 1] * d2y, table[k + 2],
                                   table[k + 3], t_lo, t_hi)
        if t_lo > t_hi:
            return False
    return True


@numba.njit(cache=True)
def _pair_edges(normal, start, sine_tol):
    """Return each edge's antiparallel partner in its piece (-1: none), greedily in order."""
    partner = np.full(normal.shape[0], -1, dtype=np.int64)
    for q in range(start.size - 1):
        for i in range(start[q], start[q + 1]):
            if partner[i] >= 0:
                continue
            for j in range(i + 1, start[q + 1]):
                if partner[j] >= 0:
                    continue
                dot = normal[i, 0] * normal[j, 0] + normal[i, 1] * normal[j, 1]
                cross = normal[i, 0] * normal[j, 1] - normal[i, 1] * normal[j, 0]
                if dot < 0.0 and abs(cross) <= sine_tol:
                    partner[i] = j
                    partner[j] = i
                    break
    return partner


@numba.njit(cache=True, nogil=True)
def _blocked_range(a, b, table, bounds, ox, oy, cell, nx, ny, cell_start, cell_rows, cell_top,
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
                    q = cell_rows[j]
                    if _prism_blocks(ax, ay, az, d2x, d2y, dz, q, table):
                        hit = True
                        break
                if hit:
                    break
            if hit:
                break
        out[i] = hit


def blocked_kernel(a: np.ndarray, b: np.ndarray, prisms: 'KernelPrisms', grid: LosGrid,
                   cell_rows: np.ndarray, out: np.ndarray) -> None:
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
    prisms
        The kernel's tables of the inflated prisms (:func:`pack_prisms`).
    grid
        The grid of the same prisms.
    cell_rows : (m,) int64
        ``prisms.row_start[grid.cell_items]``: where each registered prism's row starts in
        ``prisms.table`` (the kernel reads the rows directly).
    out : (n,) bool
        Result.

    """
    g = grid
    args = (a, b, prisms.table, g.bounds_m, float(g.origin_xy_m[0]), float(g.origin_xy_m[1]),
            float(g.cell_m), int(g.nx), int(g.ny), g.cell_start, cell_rows, g.cell_top_m, out)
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


@dataclass(frozen=True)
class KernelPrisms:
    """
    The kernel's tables of inflated convex prisms.

    Piece q spans the heights ``pieces[q, 0:2]``; its footprint is the set of points X with
    ``lo <= nx * (X - ref)_x + ny * (X - ref)_y <= hi`` for each of its slab rows
    ``slabs[slab_start[q]:slab_start[q + 1]] = (nx, ny, lo, hi)``, ``ref = pieces[q, 2:4]``.
    A slab is an edge's half-plane (outward unit normal (nx, ny), ``hi`` its offset, ``lo``
    -inf), a bevel's (the half-plane across a sharp vertex's bisector at the tolerance, so
    the inflated piece reaches no farther beyond the vertex than BEVEL_MITRE_RATIO
    tolerances), or, where the footprint has an antiparallel edge (a rectangle has two
    pairs), both edges': ``lo`` is then the other edge's offset taken along this normal,
    moved out by the most the direction's rounding can shift it there (so the slab contains
    both half-planes' intersection). Every offset includes the tolerance. For a cuboid this
    is the slab method in its own frame. The compiled kernel reads the same numbers from one
    flat table, a prism's row after another (its memory is read in order):
    ``table[row_start[q]:row_start[q + 1]]`` is bottom, top, ref x, ref y, the row's end
    (``row_start[q + 1]``, as a float), then the piece's slab rows.

    Parameters
    ----------
    pieces : (n, 4) float
        Inflated bottom and top [m], reference point x and y, ENU [m].
    slab_start : (n + 1,) int64
        Where each piece's slab rows start.
    slabs : (S, 4) float
        Unit normal, lower and upper offsets [m] of every slab.
    bounds_xy_m : (n, 4) float
        Bounding box of each inflated footprint (xmin, ymin, xmax, ymax) [m].
    table : (5 n + 4 S,) float
        The rows of the compiled kernel.
    row_start : (n + 1,) int64
        Where each prism's row starts in ``table``.

    """

    pieces: np.ndarray
    slab_start: np.ndarray
    slabs: np.ndarray
    bounds_xy_m: np.ndarray
    table: np.ndarray
    row_start: np.ndarray


def pack_prisms(vertex_xy_m: np.ndarray, piece_start: np.ndarray, base_m: np.ndarray,
                top_m: np.ndarray, tolerance_m: float) -> KernelPrisms:
    """
    Return the kernel's tables of convex prisms inflated by ``tolerance_m``.

    Each edge's half-plane is moved out by the tolerance (for a cuboid: the box grown by it on
    every side), antiparallel edges paired into slabs; the reference point of a piece is the
    mean of its vertices, so the offsets are small numbers whatever the map's extent. The
    bounding boxes are those of the inflated footprints, mitred corners included.

    Parameters
    ----------
    vertex_xy_m : (V, 2) float
        Convex counter-clockwise footprints, piece by piece (``PrismSet``) [m].
    piece_start : (n + 1,) int
        Where each piece's vertices start.
    base_m, top_m : (n,) float
        Bottom and top [m].
    tolerance_m
        Inflation [m], >= 0.

    Returns
    -------
    KernelPrisms
        The tables.

    """
    start = np.asarray(piece_start, dtype=np.int64)
    count = np.diff(start)
    n = count.size
    owner = np.repeat(np.arange(n), count)
    xy = np.asarray(vertex_xy_m, dtype=float)
    ref = np.add.reduceat(xy, start[:-1], axis=0) / count[:, None] if n else np.zeros((0, 2))
    nxt = start[owner] + (np.arange(xy.shape[0]) - start[owner] + 1) % count[owner]
    d = xy[nxt] - xy
    # (A PrismSet repeats no vertex: every edge has a length.)
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    rel = xy - ref[owner]
    h = normal[:, 0] * rel[:, 0] + normal[:, 1] * rel[:, 1] + tolerance_m
    # Antiparallel edges share a slab: the partner's half-plane n_j . r <= h_j is taken as
    # -n_i . r <= h_j + |n_i x n_j| R (R: the piece's largest |vertex - ref|), which contains
    # it over the piece (n_j differs from -n_i by at most that sine), within 1e-9 m.
    partner = _pair_edges(normal, start, PAIR_SINE_TOL)
    radius = np.maximum.reduceat(np.hypot(rel[:, 0], rel[:, 1]), start[:-1]) if n else rel[:0, 0]
    first = (partner < 0) | (partner > np.arange(partner.size))
    i = np.flatnonzero(first)
    j = partner[i]
    paired = j >= 0
    lo = np.full(i.size, -np.inf)
    jp = j[paired]
    sine = np.abs(normal[i[paired], 0] * normal[jp, 1] - normal[i[paired], 1] * normal[jp, 0])
    lo[paired] = -(h[jp] + sine * radius[owner[jp]])
    # Inflated corners: where consecutive offset edges meet (the mitre), or the vertex moved
    # out along its edge's normal where the edge before it runs straight on.
    prev = start[owner] + (np.arange(xy.shape[0]) - start[owner] - 1) % count[owner]
    n_in, n_out = normal[prev], normal
    bis = n_in + n_out
    denom = 1.0 + np.sum(n_in * n_out, axis=1)
    # At a sharp vertex the mitre reaches tolerance / sin(angle / 2) beyond it (1 cm for a
    # sliver's 2e-4 rad): a bevel, the half-plane across the bisector at the tolerance, cuts
    # it back (kept where the mitre would reach beyond BEVEL_MITRE_RATIO tolerances).
    bis_len = np.hypot(bis[:, 0], bis[:, 1])
    sharp = np.flatnonzero((denom < 2.0 / BEVEL_MITRE_RATIO ** 2) & (bis_len > 1e-12))
    b_n = bis[sharp] / bis_len[sharp, None]
    b_h = b_n[:, 0] * rel[sharp, 0] + b_n[:, 1] * rel[sharp, 1] + tolerance_m
    slab_owner = np.concatenate([owner[i], owner[sharp]])
    order = np.argsort(slab_owner, kind='stable')
    slab_owner = slab_owner[order]
    slabs = np.concatenate([np.column_stack([normal[i], lo, h[i]]),
                            np.column_stack([b_n, np.full(sharp.size, -np.inf), b_h])])[order]
    slab_start = np.concatenate([[0], np.cumsum(np.bincount(slab_owner, minlength=n))])
    mitre = xy + tolerance_m * np.divide(bis, denom[:, None], out=n_out.copy(),
                                         where=denom[:, None] > 1e-12)
    corner = np.concatenate([mitre, xy + tolerance_m * n_out, xy + tolerance_m * n_in])
    corner_owner = np.concatenate([owner, owner, owner])
    order = np.argsort(corner_owner, kind='stable')
    cs = corner[order]
    cstart = 3 * start[:-1]
    if n:
        bounds = np.column_stack([np.minimum.reduceat(cs[:, 0], cstart),
                                  np.minimum.reduceat(cs[:, 1], cstart),
                                  np.maximum.reduceat(cs[:, 0], cstart),
                                  np.maximum.reduceat(cs[:, 1], cstart)])
    else:
        bounds = np.zeros((0, 4))
    pieces = np.column_stack([np.asarray(base_m, dtype=float) - tolerance_m,
                              np.asarray(top_m, dtype=float) + tolerance_m, ref])
    row_start = (5 * np.arange(n + 1) + 4 * slab_start).astype(np.int64)
    table = np.empty(int(row_start[-1]))
    head = row_start[:-1]
    for k in range(4):
        table[head + k] = pieces[:, k]
    table[head + 4] = row_start[1:]
    slot = row_start[slab_owner] + 5 + 4 * (np.arange(slab_owner.size) - slab_start[slab_owner])
    for k in range(4):
        table[slot + k] = slabs[:, k]
    return KernelPrisms(np.ascontiguousarray(pieces), slab_start.astype(np.int64),
                        np.ascontiguousarray(slabs), bounds, table, row_start)


@numba.njit(parallel=True, cache=True, nogil=True)
def _blocked_parallel(a, b, table, bounds, ox, oy, cell, nx, ny, cell_start, cell_rows,
                      cell_top, out, chunk):
    n = a.shape[0]
    for c in numba.prange((n + chunk - 1) // chunk):
        _blocked_range(a, b, table, bounds, ox, oy, cell, nx, ny, cell_start, cell_rows,
                       cell_top, out, c * chunk, min(n, (c + 1) * chunk))
