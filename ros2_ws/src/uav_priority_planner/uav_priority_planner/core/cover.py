"""
Conservative cover of a footprint polygon by a few oriented rectangles.

The union of the rectangles contains the polygon, so cuboids built on them never invent a
line of sight. The cover starts from the polygon's minimum rotated rectangle and splits the
polygon, best split first, until the rectangles' total area is within ``tolerance`` of the
polygon's area or ``max_rects`` rectangles are used:

- a split cuts one piece of the polygon by a straight line into the parts on either side
  (shapely intersection and difference with the same half-plane, so the parts tile the
  piece); each part is covered by its own minimum rotated rectangle;
- the cut lines tried are those through each reflex vertex of the piece (and each vertex of
  its holes) along the piece's rectangle axes and along the vertex's two edges, and the lines
  across the rectangle at 1/4, 1/2 and 3/4 of either side (the split "along the longer axis"
  is the one at 1/2 of the long side);
- among the pieces, the split that removes the most rectangle area is applied; a split that
  removes less than :data:`MIN_GAIN` of the footprint's area is not worth a cuboid and is not
  made.

The final rectangles are re-measured along their own axes from the piece's vertices, so each
contains its piece to rounding (about 1e-12 m), not only to the tolerance of shapely's
minimum rotated rectangle. A cut is used only if its parts' areas add up to the piece's:
GEOS overlays can, rarely, drop a polygon (e.g. libgeos/geos#965, "Polygon disappears in
unaryUnion", seen here with GEOS 3.14.1 on three rectangles of one Helsinki building), and a
lost part would leave a hole in the cover. :func:`union_polygons` is a union checked the same
way, for the other modules.

:func:`cover_polygons` covers many polygons (a map's footprints) with the same rectangles, bit
for bit, as one :func:`cover_polygon` call each, but those whose cover is one rectangle (most
footprints) all at once: at 50,000 buildings the per-call overhead was most of the cover's time.
"""

from dataclasses import dataclass
import functools
import math
from typing import List, Sequence, Tuple

import numpy as np
import shapely

from .constants import (AREA_SUM_ABS_M2, AREA_SUM_REL_TOL, AXIS_ALIGN_TOL, MIN_CUBOID_SIDE_M,
                        SLIVER_REL, UNION_REL_TOL)
from .validate import integer, real

#: A split must remove at least this fraction of the footprint's area from the cover.
MIN_GAIN = 0.01

#: Reflex vertices tried per split, the deepest into the piece's rectangle first.
MAX_REFLEX = 16

#: Edges closer than this to the rectangle's axes give no cut of their own [rad].
SNAP_RAD = math.radians(3.0)


@dataclass(frozen=True)
class Cover:
    """
    Rectangles whose union contains a footprint.

    Parameters
    ----------
    rects : (k, 5) float
        One row per rectangle: centre x, centre y [m], length, width [m] (extent along the
        rectangle's own x and y axes), yaw [rad] (rotation of its x axis from east, CCW).
    footprint_area_m2
        Area of the polygon covered [m^2].
    cover_area_m2
        Sum of the rectangles' areas [m^2] (an upper bound of their union's area).

    """

    rects: np.ndarray
    footprint_area_m2: float
    cover_area_m2: float

    @property
    def extra_pct(self) -> float:
        """Return how much larger the rectangles' total area is than the footprint [%]."""
        return 100.0 * (self.cover_area_m2 / self.footprint_area_m2 - 1.0)


@dataclass
class _Piece:
    geom: shapely.Polygon
    area: float
    rect_area: float
    split: object = None  # cached (gain, parts, rect areas, children's splits), False: none


def cover_polygon(polygon: shapely.Polygon, tolerance: float = 0.15,
                  max_rects: int = 8) -> Cover:
    """
    Cover a polygon by at most ``max_rects`` oriented rectangles.

    Parameters
    ----------
    polygon
        A valid polygon of positive area (holes allowed) [m].
    tolerance
        Stop splitting once the rectangles' total area is at most (1 + tolerance) times the
        polygon's area [-], >= 0.
    max_rects
        Largest number of rectangles, >= 1 (1: the minimum rotated rectangle).

    Returns
    -------
    Cover
        The rectangles; their union contains ``polygon``.

    Raises
    ------
    ValueError
        If the polygon is empty or not a Polygon, or an argument is out of range.

    """
    if not isinstance(polygon, shapely.Polygon) or polygon.is_empty or polygon.area <= 0.0:
        raise ValueError('cover_polygon needs a non-empty polygon')
    tolerance = real(tolerance, 'cover_polygon: tolerance', lo=0.0, inf_ok=True,
                     error=ValueError)
    max_rects = integer(int(max_rects), 'cover_polygon: max_rects', lo=1, error=ValueError)
    area = polygon.area
    pieces = [_Piece(polygon, area, _mrr_area(polygon))]
    while len(pieces) < max_rects:
        total = sum(p.rect_area for p in pieces)
        if total <= (1.0 + tolerance) * area:
            break
        budget = max_rects - len(pieces) + 1
        best = None
        # A split gains at most the piece's excess (rectangle area - area): pieces are tried
        # by decreasing excess, until no remaining one could beat the best split found.
        by_excess = sorted(range(len(pieces)), key=lambda i: pieces[i].area - pieces[i].rect_area)
        for index in by_excess:
            piece = pieces[index]
            excess = piece.rect_area - piece.area
            if excess < MIN_GAIN * area or (best is not None and excess <= best[0]):
                break
            if piece.split is None or (piece.split and len(piece.split[1]) > budget):
                piece.split = _best_split(piece, budget, MIN_GAIN * area) or False
            if piece.split and (best is None or piece.split[0] > best[0]):
                best = (piece.split[0], index)
        if best is None:
            break
        piece = pieces.pop(best[1])
        _, parts, rect_areas, children = piece.split
        pieces.extend(_Piece(g, g.area, a, c) for g, a, c in zip(parts, rect_areas, children))
    rects = np.array([_rect_of(p.geom) for p in pieces], dtype=float).reshape(-1, 5)
    return Cover(rects, float(area), float(np.sum(rects[:, 2] * rects[:, 3])))


def cover_polygons(polygons: Sequence[shapely.Geometry], tolerance: float = 0.15,
                   max_rects: int = 8) -> List[np.ndarray]:
    """
    Return ``cover_polygon(p, tolerance, max_rects).rects`` for every polygon, batched.

    The result is the same, bit for bit, as one :func:`cover_polygon` call per polygon; the
    polygons whose cover is their one rectangle (the minimum rotated rectangle within the
    tolerance, or ``max_rects`` 1: most footprints) are done together, with the same
    floating-point operations in the same order, and the others one by one.

    Parameters
    ----------
    polygons
        Valid polygons of positive area (holes allowed) [m].
    tolerance, max_rects
        As :func:`cover_polygon`.

    Returns
    -------
    list of (k, 5) float
        Each polygon's rectangles, as ``Cover.rects``.

    Raises
    ------
    ValueError
        As :func:`cover_polygon`.

    """
    geoms = np.array(list(polygons), dtype=object).reshape(-1)
    out: List[np.ndarray] = [None] * geoms.size
    if geoms.size:
        tolerance = real(tolerance, 'cover_polygon: tolerance', lo=0.0, inf_ok=True,
                         error=ValueError)
        max_rects = integer(int(max_rects), 'cover_polygon: max_rects', lo=1,
                            error=ValueError)
        for i, rect in zip(*_one_rect_covers(geoms, tolerance, max_rects)):
            out[i] = rect[None]
    for i in range(geoms.size):
        if out[i] is None:
            out[i] = cover_polygon(geoms[i], tolerance, max_rects).rects
    return out


def _one_rect_covers(geoms: np.ndarray, tolerance: float,
                     max_rects: int) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (indices, (k, 5) rects) of the polygons whose cover is one rectangle.

    Each rectangle is what :func:`cover_polygon` gives (``_rect_of``: the minimum rotated
    rectangle's axes, the extents measured from the polygon's vertices), computed for all of
    them at once by the same operations. Polygons that ``cover_polygon`` would refuse, whose
    minimum rotated rectangle is degenerate, or that need splitting are left out.
    """
    polygon = ((shapely.get_type_id(geoms) == 3) & ~shapely.is_empty(geoms))
    area = np.where(polygon, shapely.area(geoms), 0.0)
    idx = np.flatnonzero(polygon & (area > 0.0))
    if idx.size == 0:
        return idx, np.zeros((0, 5))
    rect = _mrr(geoms[idx])
    # cover_polygon stops at once when the rectangle is within the tolerance (the sum of one
    # piece's rectangle area is that area) or when one rectangle is all it may use.
    one = (np.full(idx.size, True) if max_rects <= 1
           else shapely.area(rect) <= (1.0 + tolerance) * area[idx])
    # _axes's own case: a polygon rectangle of 4 corners (else its degenerate branch).
    one &= (shapely.get_type_id(rect) == 3) & (shapely.get_num_coordinates(rect) == 5)
    idx, rect = idx[one], rect[one]
    if idx.size == 0:
        return idx, np.zeros((0, 5))
    ring = shapely.get_coordinates(rect).reshape(-1, 5, 2)
    e1, e2 = ring[:, 1] - ring[:, 0], ring[:, 2] - ring[:, 1]
    l1, l2 = np.hypot(e1[:, 0], e1[:, 1]), np.hypot(e2[:, 0], e2[:, 1])
    first = (l1 >= l2)[:, None]
    u = np.where(first, e1 / np.maximum(l1, 1e-300)[:, None],
                 e2 / np.maximum(l2, 1e-300)[:, None])
    # _rect_of: math's atan2, cos and sin, element by element (numpy's may round otherwise).
    yaw = np.array([math.atan2(y, x) for x, y in u.tolist()])
    c = np.array([math.cos(t) for t in yaw.tolist()])
    s = np.array([math.sin(t) for t in yaw.tolist()])
    pts, owner = shapely.get_coordinates(geoms[idx], return_index=True)
    count = np.bincount(owner, minlength=idx.size)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    # The mean of each polygon's vertices as pts.mean(axis=0) sums them: one after another
    # along the slow axis (numpy sums pairwise only along the fast one), then divides.
    origin = np.empty((idx.size, 2))
    for k in np.unique(count):
        group = np.flatnonzero(count == k)
        rows = start[group][None, :] + np.arange(k)[:, None]
        origin[group] = np.ascontiguousarray(pts[rows]).mean(axis=0)
    rel = pts - origin[owner]
    ce, se = c[owner], s[owner]
    a = rel[:, 0] * ce + rel[:, 1] * se
    b = -rel[:, 0] * se + rel[:, 1] * ce
    a0, a1 = np.minimum.reduceat(a, start), np.maximum.reduceat(a, start)
    b0, b1 = np.minimum.reduceat(b, start), np.maximum.reduceat(b, start)
    length, width = a1 - a0, b1 - b0
    am, bm = (a0 + a1) / 2.0, (b0 + b1) / 2.0
    length = np.maximum(length, MIN_CUBOID_SIDE_M)
    width = np.maximum(width, MIN_CUBOID_SIDE_M)
    cx = origin[:, 0] + am * c - bm * s
    cy = origin[:, 1] + am * s + bm * c
    return idx, np.column_stack([cx, cy, length, width, yaw])


def _mrr(geoms):
    """Minimum rotated rectangles (vectorized); the envelope where GEOS fails on one."""
    try:
        return shapely.minimum_rotated_rectangle(geoms)
    except shapely.errors.GEOSException:
        if isinstance(geoms, shapely.Geometry):
            return shapely.envelope(geoms)
        return np.array([_mrr(g) for g in geoms], dtype=object)


def _mrr_area(geom) -> float:
    return float(_mrr(geom).area)


def _axes(geom) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return (corner ring (4, 2), unit long axis, unit short axis, side lengths)."""
    rect = _mrr(geom)
    ring = np.asarray(rect.exterior.coords) if isinstance(rect, shapely.Polygon) else None
    if ring is None or len(ring) < 5:
        # A degenerate (zero-width) rectangle: use the geometry's principal direction.
        pts = shapely.get_coordinates(geom)
        d = pts.max(axis=0) - pts.min(axis=0)
        u = np.array([1.0, 0.0]) if d[0] >= d[1] else np.array([0.0, 1.0])
        v = np.array([-u[1], u[0]])
        return np.repeat(pts.mean(axis=0)[None], 4, 0), u, v, np.array([max(d), 0.0])
    ring = ring[:4]
    e1, e2 = ring[1] - ring[0], ring[2] - ring[1]
    l1, l2 = float(np.hypot(*e1)), float(np.hypot(*e2))
    if l1 >= l2:
        u, v, sides = e1 / max(l1, 1e-300), e2 / max(l2, 1e-300), np.array([l1, l2])
    else:
        u, v, sides = e2 / max(l2, 1e-300), e1 / max(l1, 1e-300), np.array([l2, l1])
    return ring, u, v, sides


def enclosing_rect(geom: shapely.Geometry) -> Tuple[float, float, float, float, float]:
    """
    Return the rectangle along ``geom``'s minimum rotated rectangle's axes that contains it.

    The extents are measured from ``geom``'s own vertices along those axes, so every vertex
    lies inside to rounding (about 1e-12 m), whatever the accuracy of GEOS's rectangle.

    Parameters
    ----------
    geom
        Any geometry with at least one vertex [m].

    Returns
    -------
    tuple of float
        (centre x, centre y, length, width, yaw): length along the axis at ``yaw`` [rad]
        from east; sides below MIN_CUBOID_SIDE_M grow to it about the centre.

    """
    return _rect_of(geom)


def _rect_of(geom) -> Tuple[float, float, float, float, float]:
    """Return (cx, cy, length, width, yaw) of the rectangle along the MRR axes containing geom."""
    _, u, _, _ = _axes(geom)
    yaw = math.atan2(u[1], u[0])
    c, s = math.cos(yaw), math.sin(yaw)
    pts = shapely.get_coordinates(geom)
    origin = pts.mean(axis=0)
    rel = pts - origin
    a = rel[:, 0] * c + rel[:, 1] * s
    b = -rel[:, 0] * s + rel[:, 1] * c
    a0, a1, b0, b1 = a.min(), a.max(), b.min(), b.max()
    length, width = a1 - a0, b1 - b0
    am, bm = (a0 + a1) / 2.0, (b0 + b1) / 2.0
    # Sides below MIN_CUBOID_SIDE_M grow about the centre (the rectangle still contains geom).
    length, width = max(length, MIN_CUBOID_SIDE_M), max(width, MIN_CUBOID_SIDE_M)
    cx = origin[0] + am * c - bm * s
    cy = origin[1] + am * s + bm * c
    return float(cx), float(cy), float(length), float(width), float(yaw)


def _candidate_lines(piece: _Piece) -> List[Tuple[np.ndarray, np.ndarray]]:
    """Return cut lines (point, unit direction) worth trying for a piece."""
    ring, u, v, sides = _axes(piece.geom)
    lines = []
    corner = ring[0]
    # Offsets of the rectangle's sides from its corner, along u and v.
    rel = ring - corner
    u0, v0 = (rel @ u).min(), (rel @ v).min()
    for frac in (0.25, 0.5, 0.75):
        lines.append((corner + (u0 + frac * sides[0]) * u + v0 * v, v))
        lines.append((corner + u0 * u + (v0 + frac * sides[1]) * v, u))
    reflex = []
    # Exterior counter-clockwise, holes clockwise: the piece is on the left of every edge,
    # so a vertex is reflex where the boundary turns right.
    geom = shapely.orient_polygons(piece.geom, exterior_cw=False)
    for r in [geom.exterior, *geom.interiors]:
        pts = np.asarray(r.coords)[:-1]
        if len(pts) < 3:
            continue
        prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
        cross = ((pts[:, 0] - prev[:, 0]) * (nxt[:, 1] - pts[:, 1])
                 - (pts[:, 1] - prev[:, 1]) * (nxt[:, 0] - pts[:, 0]))
        is_reflex = cross < 0.0
        for i in np.flatnonzero(is_reflex):
            # Depth: distance from the vertex to the rectangle's boundary.
            p = pts[i] - corner
            du, dv = p @ u - u0, p @ v - v0
            depth = min(du, sides[0] - du, dv, sides[1] - dv)
            reflex.append((depth, i, pts[i], pts[i] - prev[i], nxt[i] - pts[i]))
    reflex.sort(key=lambda item: -item[0])
    for _, _, p, e_in, e_out in reflex[:MAX_REFLEX]:
        lines.append((p, u))
        lines.append((p, v))
        for e in (e_in, e_out):
            n = float(np.hypot(*e))
            if n > 0.0:
                e = e / n
                # An edge within SNAP_RAD of an axis is cut along that axis (already tried).
                if math.sin(SNAP_RAD) < abs(float(e @ u)) < math.cos(SNAP_RAD):
                    lines.append((p, e))
    return lines


def _best_split(piece: _Piece, budget: int, min_gain: float):
    """Return (gain, parts, rect areas, parts' cached splits) of the best cut, or None."""
    best = _single_split(piece, budget, min_gain)
    if best is None and piece.geom.interiors and budget >= 3:
        best = _hole_split(piece, budget, min_gain)
    return best


def _hole_split(piece: _Piece, budget: int, min_gain: float):
    """
    Cut a piece with holes along a hole's side, if that pays off one cut later.

    A courtyard block (a square with a square hole) gains nothing from any single cut: each
    leaves a U-shape as large as the whole. The cuts tried here are the lines along the
    rectangle's axes touching the largest hole on each side; a cut is scored by its own gain
    plus the best single-cut gain of each part (kept, for the parts' next split).
    """
    _, u, v, _ = _axes(piece.geom)
    holes = sorted(piece.geom.interiors, key=lambda r: -shapely.Polygon(r).area)[:1]
    best = None
    for ring in holes:
        pts = np.asarray(ring.coords)[:-1]
        for axis, normal in ((u, v), (v, u)):
            proj = pts @ normal
            for j in (int(np.argmin(proj)), int(np.argmax(proj))):
                box = _half_planes(pts[j:j + 1], axis[None], piece.geom)[0]
                cut = [g for side in (shapely.intersection(piece.geom, box),
                                      shapely.difference(piece.geom, box))
                       for g in shapely.get_parts(side)
                       if isinstance(g, shapely.Polygon) and g.area > 0.0]
                parts = _tidy_parts(cut, piece.area)
                if not 2 <= len(parts) <= budget - 1 or not _tiles(parts, piece.area):
                    continue
                rect_areas = [float(x) for x in shapely.area(_mrr(
                    np.array(parts, dtype=object)))]
                gain = piece.rect_area - sum(rect_areas)
                left = budget - len(parts) + 1
                children = []
                for part, rect_area in zip(parts, rect_areas):
                    child = _single_split(_Piece(part, part.area, rect_area), left, min_gain)
                    gain += child[0] if child else 0.0
                    # No single cut: final, unless it still has a hole (then try again).
                    children.append(child or (None if part.interiors else False))
                if gain >= min_gain and (best is None or gain > best[0]):
                    best = (gain, parts, rect_areas, children)
    return best


def _single_split(piece: _Piece, budget: int, min_gain: float):
    """Return (gain, parts, rect areas, [None...]) of the best single cut, or None."""
    lines = _candidate_lines(piece)
    if not lines:
        return None
    p = np.array([line[0] for line in lines])
    d = np.array([line[1] for line in lines])
    n = np.column_stack([-d[:, 1], d[:, 0]])
    # The same cut found twice (collinear reflex vertices, edges along an axis) counts once.
    n = np.where(n[:, :1] < 0.0, -n, n)
    key = np.round(np.column_stack([n, np.sum(p * n, axis=1)]), 6)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    p, d = p[first], d[first]
    # Score every cut on the piece turned so that its rectangle's long axis is x: cuts along
    # either axis are then axis-aligned and shapely's fast clip_by_rect makes the two sides;
    # other cuts go through the general intersection / difference.
    _, u, _, _ = _axes(piece.geom)
    c, s = u[0], u[1]
    turned = shapely.transform(piece.geom, lambda xy: np.column_stack(
        [xy[:, 0] * c + xy[:, 1] * s, -xy[:, 0] * s + xy[:, 1] * c]))
    bx0, by0, bx1, by1 = turned.bounds
    pad = 1.0 + (bx1 - bx0) + (by1 - by0)
    tp = np.column_stack([p[:, 0] * c + p[:, 1] * s, -p[:, 0] * s + p[:, 1] * c])
    along = np.abs(d @ u)
    sides_of = []
    general = []
    for i in range(len(p)):
        if along[i] > 1.0 - AXIS_ALIGN_TOL:  # horizontal in the turned frame
            y0 = tp[i, 1]
            rects = ((bx0 - pad, by0 - pad, bx1 + pad, y0), (bx0 - pad, y0, bx1 + pad, by1 + pad))
        elif along[i] < AXIS_ALIGN_TOL:  # vertical
            x0 = tp[i, 0]
            rects = ((bx0 - pad, by0 - pad, x0, by1 + pad), (x0, by0 - pad, bx1 + pad, by1 + pad))
        else:
            rects = None
        try:
            sides_of.append(rects and tuple(shapely.clip_by_rect(turned, *r) for r in rects))
        except shapely.errors.GEOSException:
            sides_of.append(None)
        if sides_of[-1] is None:
            general.append(i)
    if general:
        boxes = _half_planes(p[general], d[general], piece.geom)
        for i, a, b in zip(general, shapely.intersection(piece.geom, boxes),
                           shapely.difference(piece.geom, boxes)):
            sides_of[i] = (a, b)
    k = len(p)
    sides = np.array([g for pair in sides_of for g in pair], dtype=object)
    parts, index = shapely.get_parts(sides, return_index=True)
    polygonal = shapely.get_type_id(parts) == 3
    parts, index = parts[polygonal], index[polygonal] // 2
    solid = shapely.area(parts) > SLIVER_REL * piece.area
    counts = np.bincount(index[solid], minlength=k)
    rect_sums = np.bincount(index, weights=shapely.area(
        _mrr(parts)), minlength=k)
    gains = piece.rect_area - rect_sums
    ok = (counts >= 2) & (counts <= budget) & (gains >= min_gain)
    # Most gain first; among equal gains (to rounding), fewer parts.
    order = np.lexsort((counts, -np.round(gains, 9)))
    for i in order[ok[order]][:3]:
        # The parts kept are cut exactly in the piece's own frame (intersection and
        # difference with one half-plane tile the piece).
        box = _half_planes(p[i:i + 1], d[i:i + 1], piece.geom)[0]
        cut = [g for side in (shapely.intersection(piece.geom, box),
                              shapely.difference(piece.geom, box))
               for g in shapely.get_parts(side)
               if isinstance(g, shapely.Polygon) and g.area > 0.0]
        chosen = _tidy_parts(cut, piece.area)
        if not 2 <= len(chosen) <= budget or not _tiles(chosen, piece.area):
            continue
        rect_areas = [float(x) for x in shapely.area(_mrr(
            np.array(chosen, dtype=object)))]
        gain = piece.rect_area - sum(rect_areas)
        if gain >= min_gain:
            return gain, chosen, rect_areas, [None] * len(chosen)
    return None


def _half_planes(p: np.ndarray, d: np.ndarray, geom) -> np.ndarray:
    """Return, per line (point p, direction d), a box covering geom left of the line."""
    minx, miny, maxx, maxy = geom.bounds
    reach = 4.0 * (math.hypot(maxx - minx, maxy - miny) + 1.0)
    n = np.column_stack([-d[:, 1], d[:, 0]])
    a, b = p - reach * d, p + reach * d
    return shapely.polygons(np.stack([a, b, b + reach * n, a + reach * n, a], axis=1))


def _tidy_parts(polys, piece_area: float) -> List[shapely.Polygon]:
    """Return the polygons of a cut, each sliver merged into its nearest neighbour."""
    big = [g for g in polys if g.area > SLIVER_REL * piece_area]
    small = [g for g in polys if g.area <= SLIVER_REL * piece_area]
    for sliver in small:
        if not big:
            big.append(sliver)
            continue
        j = int(np.argmin([g.distance(sliver) for g in big]))
        merged = shapely.union(big[j], sliver)
        if isinstance(merged, shapely.Polygon):
            big[j] = merged
        else:
            big.append(sliver)
    return big


def _tiles(parts: Sequence[shapely.Polygon], area: float) -> bool:
    """Whether the parts' areas add up to ``area`` (no part lost by the overlay)."""
    return abs(float(np.sum(shapely.area(np.array(parts, dtype=object)))) - area) \
        <= AREA_SUM_REL_TOL * area + AREA_SUM_ABS_M2


def union_polygons(geoms: Sequence[shapely.Geometry]) -> Tuple[shapely.Geometry, bool]:
    """
    Return the union of polygons, checked to cover every input.

    GEOS's unary union can drop an input polygon (libgeos/geos#965 and kin). The union is
    accepted if every input lies within it grown by ``UNION_REL_TOL`` (1e-9) of the inputs'
    extent (a predicate test, not an overlay); else the pairwise fold of unions is tried, then
    a union snapped to a grid of that size (checked within ten grid cells).

    Parameters
    ----------
    geoms
        Polygons (or multipolygons).

    Returns
    -------
    (shapely.Geometry, bool)
        The union and whether it passed the check (if no attempt did, the last attempt).

    """
    geoms = np.array(list(geoms), dtype=object)
    if geoms.size == 0:
        return shapely.Polygon(), True
    if geoms.size == 1:
        return geoms[0], True
    minx, miny, maxx, maxy = shapely.total_bounds(geoms)
    extent = max(maxx - minx, maxy - miny, 1e-9)

    def covers(union, slack: float) -> bool:
        if union is None or union.is_empty:
            return False
        grown = shapely.buffer(union, slack * extent)
        shapely.prepare(grown)
        return bool(np.all(shapely.covers(grown, geoms)))

    attempts = (lambda: shapely.union_all(geoms),
                lambda: functools.reduce(shapely.union, geoms),
                lambda: shapely.union_all(geoms, grid_size=UNION_REL_TOL * extent))
    union = None
    for k, attempt in enumerate(attempts):
        try:
            union = attempt()
        except shapely.errors.GEOSException:
            continue
        if covers(union, UNION_REL_TOL if k < 2 else 10.0 * UNION_REL_TOL):
            return union, True
    return (union if union is not None else shapely.Polygon()), False
