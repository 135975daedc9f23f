"""
Exact decomposition of a footprint polygon into convex pieces.

The exact obstacle model (:class:`~uav_priority_planner.core.obstacles.PrismSet`) stores each
building as convex vertical prisms whose footprints tile the building's footprint: their union
is the footprint and their interiors are disjoint, with no new vertex. A convex footprint is
kept as it is; any other (holes allowed) is triangulated (shapely's constrained Delaunay
triangulation, which uses the polygon's own vertices only) and the triangles are merged back
along their shared edges as long as the merged piece stays convex (Hertel and Mehlhorn: one
pass over the diagonals; at most four times the fewest convex pieces possible).

A decomposition is used only if its pieces' areas add up to the polygon's (as the cuboid cover
checks its cuts, :mod:`.cover`; areas are summed relative to one of the polygon's vertices,
as GEOS does, so that map coordinates km from the origin lose no precision) and every piece
passes the prisms' own convexity check (:func:`turn_sines`; a triangle whose orientation is
down to rounding, at two vertices 1e-100 m apart, does not): otherwise
:func:`convex_pieces` returns None and the caller falls back to a conservative cover.
"""

import math
from typing import Dict, List, Optional, Tuple

import numpy as np
import shapely

from .constants import AREA_SUM_ABS_M2, AREA_SUM_REL_TOL, CONVEX_SINE_TOL


def convex_pieces(polygon: shapely.Polygon) -> Optional[List[np.ndarray]]:
    """
    Split a polygon into convex pieces that tile it exactly.

    Parameters
    ----------
    polygon
        A valid polygon of positive area (holes allowed) [m].

    Returns
    -------
    list of (k, 2) float or None
        The pieces' vertices, counter-clockwise, each piece closed implicitly (no repeated
        first vertex; k >= 3); None if the triangulation failed or lost area.

    """
    polygon = shapely.remove_repeated_points(shapely.normalize(polygon))
    if not polygon.interiors:
        ring = _ccw(np.asarray(polygon.exterior.coords)[:-1])
        start = np.array([0, ring.shape[0]])
        if ring.shape[0] >= 3 and np.all(turn_sines(ring, start) >= -CONVEX_SINE_TOL):
            return [ring]
    try:
        triangles = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    except shapely.errors.GEOSException:
        return None
    if triangles.size == 0:
        return None
    pieces = _merge(triangles)
    xy = np.concatenate(pieces)
    start = np.concatenate([[0], np.cumsum([len(p) for p in pieces])])
    nxt = next_vertex(start)
    rel = xy - xy[0]
    total = 0.5 * float(np.sum(rel[:, 0] * rel[nxt, 1] - rel[nxt, 0] * rel[:, 1]))
    if not math.isclose(total, polygon.area, rel_tol=AREA_SUM_REL_TOL,
                        abs_tol=AREA_SUM_ABS_M2):
        return None
    if (np.any(turn_sines(xy, start) < -CONVEX_SINE_TOL)
            or np.any(np.all(xy == xy[nxt], axis=1))):
        return None
    return pieces


def _merge(triangles) -> List[np.ndarray]:
    """Merge triangles across shared edges while the result stays convex (one pass)."""
    corners = shapely.get_coordinates(triangles).reshape(-1, 4, 2)[:, :3]
    d1 = corners[:, 1] - corners[:, 0]
    d2 = corners[:, 2] - corners[:, 0]
    clockwise = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0.0
    corners[clockwise] = corners[clockwise, ::-1]
    unique, ids = np.unique(corners.reshape(-1, 2), axis=0, return_inverse=True)
    pieces: Dict[int, List[int]] = dict(enumerate(ids.reshape(-1, 3).tolist()))
    xy = [tuple(p) for p in unique.tolist()]
    owner = {}
    for k, ids in pieces.items():
        for a, b in zip(ids, ids[1:] + ids[:1]):
            owner[(a, b)] = k
    diagonals = [(a, b) for (a, b) in owner if a < b and (b, a) in owner]
    for a, b in diagonals:
        p, q = owner[(a, b)], owner[(b, a)]
        if p == q:
            continue
        merged = _joined(pieces[p], pieces[q], a, b, xy)
        if merged is None:
            continue
        del pieces[q]
        pieces[p] = merged
        for u, v in zip(merged, merged[1:] + merged[:1]):
            owner[(u, v)] = p
    return [unique[ids] for ids in pieces.values()]


def _joined(p: List[int], q: List[int], a: int, b: int,
            xy: List[Tuple[float, float]]) -> Optional[List[int]]:
    """Return piece p (edge a->b) joined with q (edge b->a) if convex at a and b, else None."""
    i, j = p.index(a), q.index(b)
    n, m = len(p), len(q)
    # Around a: p's vertex before a, then q's vertex after a (q runs b, a, ...).
    if _cross(xy[p[i - 1]], xy[a], xy[q[(j + 2) % m]]) < 0.0:
        return None
    # Around b: q's vertex before b, then p's vertex after b.
    if _cross(xy[q[j - 1]], xy[b], xy[p[(i + 2) % n]]) < 0.0:
        return None
    # p from b round to a, then q's vertices strictly between a and b.
    return [p[(i + 1 + r) % n] for r in range(n)] + [q[(j + 2 + r) % m] for r in range(m - 2)]


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _ccw(ring: np.ndarray) -> np.ndarray:
    return ring if _area(ring - ring[0]) >= 0.0 else ring[::-1].copy()


def next_vertex(start: np.ndarray) -> np.ndarray:
    """
    Return, for every vertex of rings stored one after another, the index of the next one.

    Parameters
    ----------
    start : (n + 1,) int
        Where each ring's vertices start; ``start[n]`` is the vertex count.

    """
    start = np.asarray(start, dtype=np.int64)
    count = np.diff(start)
    owner = np.repeat(np.arange(count.size), count)
    return start[owner] + (np.arange(int(start[-1])) - start[owner] + 1) % count[owner]


def turn_sines(xy: np.ndarray, start: np.ndarray) -> np.ndarray:
    """
    Return the sine of the turn at every vertex of rings stored one after another.

    The sine is the cross product of the edges into and out of the next vertex over their
    lengths (>= 0: a left turn; 0 for a repeated vertex). A convex counter-clockwise ring
    turns left or goes straight everywhere, to rounding (``CONVEX_SINE_TOL``).

    Parameters
    ----------
    xy : (V, 2) float
        The rings' vertices, ring by ring, the first not repeated [m].
    start : (n + 1,) int
        Where each ring's vertices start.

    Returns
    -------
    (V,) float
        At entry k: the turn from edge k (vertex k to the next) to the edge after it.

    """
    if xy.shape[0] == 0:
        return np.zeros(0)
    nxt = next_vertex(start)
    edge = xy[nxt] - xy
    edge_next = edge[nxt]
    cross = edge[:, 0] * edge_next[:, 1] - edge[:, 1] * edge_next[:, 0]
    norm = np.hypot(edge[:, 0], edge[:, 1]) * np.hypot(edge_next[:, 0], edge_next[:, 1])
    return np.divide(cross, norm, out=np.zeros_like(cross), where=norm > 0.0)
