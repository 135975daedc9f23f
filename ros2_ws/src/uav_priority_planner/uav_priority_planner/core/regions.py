"""
Exact service regions: where on a flight plane the UAV serves a user (geometry notes, 2 and 3).

A UAV at X = (x, y, z_u) serves user U = (ux, uy, uz) when |X - U| <= d_max and the segment
U-X has line of sight. On the plane z = z_u this set is

    Region = Disk(U_xy, r) minus the union of the shadows of all prisms,
    r = sqrt(d_max^2 - (z_u - uz)^2)   (empty when d_max < z_u - uz).

The obstacles are convex vertical prisms: the exact model of the buildings (``PrismSet``,
footprints split into convex pieces), or cuboids taken as prisms. The segment U-X is at
height z in the slab [base, top] of a prism exactly for the parameters
s in [(base - uz) / H, (top - uz) / H] (H = z_u - uz), clipped to [0, 1]; its 2D point there
is U + s (X - U). So X is blocked by the prism iff X lies in U + v (F - U) for a v in
[v_lo, v_hi] with v_lo = max(1, k_top), k_top = H / (top - uz), and v_hi = k_base =
H / (base - uz) when base > uz, else infinity. For a convex footprint F that set is the convex
hull of F scaled by v_lo and by v_hi about U (with v_hi capped where the scaled footprint has
left the disk). Special cases: top <= uz never blocks; base > z_u never blocks; top >= z_u
gives v_lo = 1 (the cone of F itself); a user under a raised box (base > uz) is handled by the
same formula. Candidate prisms come from an STRtree query (footprints farther than r from U
in 2D cannot shadow the disk). A non-convex footprint's shadow is the union of its convex
pieces' shadows, so the region is exact for any footprint.

Semantics and tolerances:

- Touching counts as blocked, so the true region is open at shadow boundaries and closed at
  the disk boundary. ``ServiceRegion.polygon`` is a shapely (closed) polygon; treat its
  boundary as not served.
- The disk is the regular polygon inscribed in the true disk with sagitta ``DISK_SAGITTA_M``,
  so the polygon never claims a point farther than d_max (it loses a band at most that wide).
- The prisms are used as given (not inflated by ``LOS_TOLERANCE_M`` as
  :class:`~uav_priority_planner.core.geometry.los.LosIndex` does); the two agree except
  within a tiny band of the shadow boundaries (``core/constants.py`` says why they keep
  their own bands, and holds these tolerances).
- ``rasterize`` turns a region into the paper's grid S_u,i (Algorithm 3); it agrees with
  :func:`~uav_priority_planner.core.service_area.service_area_grid` (LoS per node) except at
  nodes within about 1e-3 m of the region boundary (the two tolerances above).
- A user inside a prism (base <= uz < top, footprint closed) sees nothing. A user closer
  than ``wall_clearance_m`` (3D) to a prism that rises to or above the user's height is
  reported unserviceable: near a wall the region degenerates and a position error of the user
  could put it on the other side. Standing on a roof is fine (that prism's top is below).
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence
import weakref

import numpy as np
import shapely

from .constants import DISK_SAGITTA_M, LOS_TOLERANCE_M, OVERLAY_SNAP_M, RASTER_EPS_M
from .errors import InvalidInputError
from .obstacles import as_prisms, Obstacles, PrismSet
from .users import GroundUser
from .validate import finite_array, integer, real

#: Default clearance between a user and any wall rising above it [m].
WALL_CLEARANCE_M = 0.5
#: Fewest vertices of the disk polygon.
_MIN_DISK_VERTICES = 64
#: Most prism sets whose spatial index is kept.
_CACHE_SIZE = 8


@dataclass(frozen=True)
class ServiceRegion:
    """
    One user's exact service region on the plane z = altitude_m.

    Parameters
    ----------
    user_id
        The user's id.
    altitude_m
        UAV altitude (map frame) [m].
    d_max_m
        The user's largest service distance [m].
    radius_m
        Radius of the service disk on the plane [m] (0 when out of range).
    polygon
        The region, a shapely Polygon or MultiPolygon in the map frame [m] (possibly empty).
        Its boundary is not served where it is a shadow boundary (touching is blocked).
    reason
        Why the region is empty (None when it is not).

    """

    user_id: str
    altitude_m: float
    d_max_m: float
    radius_m: float
    polygon: shapely.Geometry
    reason: Optional[str] = None

    @property
    def area_m2(self) -> float:
        """Return the area of the region [m^2]."""
        return float(self.polygon.area)

    @property
    def empty(self) -> bool:
        """Return True when the region has no point."""
        return bool(self.polygon.is_empty)


class _Index:
    """Footprints and an STRtree over one prism set."""

    def __init__(self, prisms: PrismSet) -> None:
        self.footprints = prisms.footprints()
        self.tree = shapely.STRtree(self.footprints) if len(prisms) else None


_CACHE: dict = {}


def _index_of(prisms: PrismSet) -> _Index:
    """Return the (cached) spatial index of a prism set."""
    key = id(prisms)
    entry = _CACHE.get(key)
    if entry is not None and entry[0]() is prisms:
        return entry[1]
    index = _Index(prisms)
    while len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (weakref.ref(prisms), index)
    return index


def disk_polygon(center_xy_m, radius_m: float) -> shapely.Polygon:
    """
    Return the regular polygon inscribed in a disk, within ``DISK_SAGITTA_M`` of the circle.

    The vertex count is a multiple of 4, with vertices on the axes through the centre.

    Parameters
    ----------
    center_xy_m : (2,) float
        Centre [m].
    radius_m
        Radius [m], > 0.

    """
    cx, cy = (float(v) for v in center_xy_m)
    r = float(radius_m)
    n = _MIN_DISK_VERTICES
    if r > DISK_SAGITTA_M:
        n = max(n, 4 * math.ceil(math.pi / math.acos(1.0 - DISK_SAGITTA_M / r) / 4.0))
    ang = 2.0 * math.pi * np.arange(n) / n
    return shapely.Polygon(np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)]))


def _empty(user: GroundUser, altitude_m: float, d_max: float, radius: float,
           reason: str) -> ServiceRegion:
    return ServiceRegion(user.user_id, altitude_m, d_max, radius, shapely.Polygon(), reason)


def _obstruction(user: GroundUser, prisms: PrismSet, index: _Index,
                 clearance_m: float) -> Optional[str]:
    """Return why the user's own position rules out any service (inside, at a wall), or None."""
    if index.tree is None:
        return None
    u = shapely.Point(user.x_m, user.y_m)
    near = index.tree.query(u, predicate='dwithin', distance=clearance_m)
    if near.size == 0:
        return None
    near = np.sort(near)
    d2 = shapely.distance(index.footprints[near], u)
    base, top = prisms.base_m[near], prisms.top_m[near]
    inside = (d2 == 0.0) & (base <= user.z_m) & (user.z_m < top)
    if inside.any():
        return f'user is inside obstacle {prisms.building_ids[near[np.argmax(inside)]]}'
    d3 = np.hypot(d2, np.maximum(0.0, base - user.z_m))
    close = (top >= user.z_m) & (d3 < clearance_m)
    if close.any():
        return (f'user is within {clearance_m:g} m of obstacle '
                f'{prisms.building_ids[near[np.argmax(close)]]}')
    return None


def _shadows(user: GroundUser, altitude_m: float, r: float, prisms: PrismSet,
             index: _Index) -> np.ndarray:
    """Return the shadows (convex polygons, clipped to the disk's box) that reach the disk."""
    if index.tree is None:
        return np.zeros(0, dtype=object)
    uxy = np.array([user.x_m, user.y_m])
    u = shapely.Point(uxy)
    height = altitude_m - user.z_m
    cand = index.tree.query(u, predicate='dwithin', distance=r)
    base, top = prisms.base_m[cand], prisms.top_m[cand]
    live = (top > user.z_m) & (base <= altitude_m)
    cand, base, top = cand[live], base[live], top[live]
    d2 = shapely.distance(index.footprints[cand], u)
    v_lo = np.maximum(1.0, height / (top - user.z_m))
    reach = v_lo * d2 <= r
    cand, base, d2, v_lo = cand[reach], base[reach], d2[reach], v_lo[reach]
    if cand.size == 0:
        return np.zeros(0, dtype=object)
    raised = base > user.z_m
    v_hi = np.full(cand.size, np.inf)
    v_hi[raised] = height / (base[raised] - user.z_m)
    # Beyond v = (r + 1) / ref the scaled footprint has left the disk (user outside F: ref is
    # its distance to F) or covers it (user inside F, under a raised box: ref is its distance
    # to F's boundary); either way a larger v changes nothing inside the disk.
    ref = d2.copy()
    under = d2 == 0.0
    if under.any():
        ref[under] = shapely.distance(shapely.boundary(index.footprints[cand[under]]), u)
    cap = np.divide(r + 1.0, ref, out=np.full(cand.size, np.inf), where=ref > 0.0)
    v_hi = np.maximum(v_lo, np.minimum(v_hi, cap))
    # (v_hi is finite: an infinite one needs ref = 0 and base <= uz, i.e. a user on a
    # footprint below its top, which _obstruction has refused as inside.)
    # Each candidate's vertices scaled by v_lo, then by v_hi, candidate by candidate.
    count = prisms.vertex_counts()[cand]
    owner = np.repeat(np.arange(cand.size), count)
    first = np.cumsum(count) - count
    vertex = prisms.piece_start[cand][owner] + np.arange(owner.size) - first[owner]
    rel = prisms.vertex_xy_m[vertex] - uxy
    pts = np.concatenate([uxy + v_lo[owner, None] * rel, uxy + v_hi[owner, None] * rel])
    group = np.concatenate([owner, owner])
    order = np.argsort(group, kind='stable')
    hulls = shapely.convex_hull(shapely.multipoints(pts[order], indices=group[order]))
    pad = 1.0
    return shapely.clip_by_rect(hulls, uxy[0] - r - pad, uxy[1] - r - pad, uxy[0] + r + pad,
                                uxy[1] + r + pad)


def polygonal(geom: shapely.Geometry) -> shapely.Geometry:
    """Return the polygonal part of an overlay result (Polygon, MultiPolygon or empty)."""
    if geom.is_empty:
        return shapely.Polygon()
    if geom.geom_type in ('Polygon', 'MultiPolygon'):
        return geom
    parts = [p for p in shapely.get_parts(geom) if p.geom_type in ('Polygon', 'MultiPolygon')]
    polys = [q for p in parts for q in shapely.get_parts(p)]
    if not polys:
        return shapely.Polygon()
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)


def _disk_minus(disk: shapely.Polygon, shadows: np.ndarray) -> shapely.Geometry:
    """Return disk minus the union of the shadows (snapped to 1 nm if GEOS fails on them)."""
    try:
        return shapely.difference(disk, shapely.union_all(shadows))
    except shapely.errors.GEOSException:     # a robustness failure of the overlay
        return shapely.difference(disk, shapely.union_all(shadows, grid_size=OVERLAY_SNAP_M),
                                  grid_size=OVERLAY_SNAP_M)


def service_region(user: GroundUser, d_max_m: float, altitude_m: float, obstacles: Obstacles,
                   wall_clearance_m: float = WALL_CLEARANCE_M) -> ServiceRegion:
    """
    Return a user's exact service region on the plane z = ``altitude_m``.

    Parameters
    ----------
    user
        The user (map frame, ENU) [m].
    d_max_m
        Its largest service distance [m], > 0 (see :func:`core.link.d_max_m`).
    altitude_m
        UAV altitude in the map frame [m].
    obstacles
        The obstacles: a PrismSet (``ObstacleMap.prisms``, exact) or a CuboidSet.
    wall_clearance_m
        A user closer than this (3D) to an obstacle that rises to or above it is not served
        [m], >= 0 (at least ``LOS_TOLERANCE_M`` is used: touching is blocked).

    Returns
    -------
    ServiceRegion
        With an empty polygon and ``reason`` set when nothing on the plane serves the user:
        'user is inside obstacle <id>', 'user is within <tol> m of obstacle <id>', at or
        above the flight altitude, out of range, or every point shadowed.

    Raises
    ------
    InvalidInputError
        On a non-finite altitude, d_max_m <= 0, a negative clearance, or obstacles that are
        neither prisms nor cuboids.

    """
    d_max = real(d_max_m, 'd_max_m', lo=0.0, lo_open=True, unit='m')
    z_u = real(altitude_m, 'altitude_m', unit='m')
    clearance = max(real(wall_clearance_m, 'wall_clearance_m', lo=0.0, unit='m'),
                    LOS_TOLERANCE_M)
    prisms = as_prisms(obstacles)
    index = _index_of(prisms)
    why = _obstruction(user, prisms, index, clearance)
    if why is not None:
        return _empty(user, z_u, d_max, 0.0, why)
    height = z_u - user.z_m
    if height <= 0.0:
        return _empty(user, z_u, d_max, 0.0, f'user is at or above the flight altitude {z_u} m')
    if d_max <= height:
        return _empty(user, z_u, d_max, 0.0,
                      f'out of range: d_max {d_max:.1f} m <= {height:.1f} m height above user')
    r = math.sqrt(d_max ** 2 - height ** 2)
    disk = disk_polygon((user.x_m, user.y_m), r)
    shadows = _shadows(user, z_u, r, prisms, index)
    polygon = disk if shadows.size == 0 else polygonal(_disk_minus(disk, shadows))
    reason = None if not polygon.is_empty else 'every point of the service disk is shadowed'
    return ServiceRegion(user.user_id, z_u, d_max, r, polygon, reason)


def service_region_stack(user: GroundUser, d_max_m: float, altitudes_m: Sequence[float],
                         obstacles: Obstacles,
                         wall_clearance_m: float = WALL_CLEARANCE_M) -> List[ServiceRegion]:
    """
    Return the user's service regions at several altitudes (the paper's altitude dimension).

    Parameters
    ----------
    user
        The user.
    d_max_m
        Its largest service distance [m].
    altitudes_m
        UAV altitudes (map frame) [m].
    obstacles
        The obstacles (prisms or cuboids).
    wall_clearance_m
        As in :func:`service_region` [m].

    Returns
    -------
    list of ServiceRegion
        One per altitude, in the given order.

    """
    alts = np.asarray(altitudes_m, dtype=float).reshape(-1)
    return [service_region(user, d_max_m, float(z), obstacles, wall_clearance_m) for z in alts]


def _region_geometry(region) -> shapely.Geometry:
    geom = region.polygon if isinstance(region, ServiceRegion) else region
    if not isinstance(geom, shapely.Geometry):
        raise InvalidInputError('region must be a ServiceRegion or a shapely geometry')
    return geom


def rasterize(region: ServiceRegion, grid_min_xy_m, spacing_m: float, shape) -> np.ndarray:
    """
    Return which nodes of a grid lie in the region: an exact even-odd scanline fill.

    Node (i, j) is at grid_min_xy_m + (i, j) * spacing_m, as in
    :class:`~uav_priority_planner.core.service_area.ServiceArea`. Each column i (x fixed) is a
    scanline: the polygon's edges cross it (half-open rule on x, so a vertex is counted once),
    the crossings are sorted and filled pairwise. A node is in the mask iff it lies in the
    polygon's interior: nodes on the boundary, to within ``RASTER_EPS_M`` along the scanline,
    including nodes on edges that run along a scanline, are outside. That matches the region
    at shadow boundaries (touching is blocked) and is conservative at the disk boundary (the
    polygon is inscribed in the true disk); it differs from a point-in-polygon test only for
    nodes within ``RASTER_EPS_M`` of the boundary.

    Parameters
    ----------
    region
        The region (or a shapely Polygon / MultiPolygon) [m].
    grid_min_xy_m : (2,) float
        Position of node (0, 0) [m].
    spacing_m
        Grid spacing [m], > 0.
    shape : (M_x, M_y) int
        Number of nodes along x and y.

    Returns
    -------
    (M_x, M_y) bool
        True at nodes inside the region.

    """
    geom = _region_geometry(region)
    origin = finite_array(np.asarray(grid_min_xy_m, dtype=float).reshape(-1), 'grid_min_xy_m',
                          (2,), unit='m')
    s = real(spacing_m, 'spacing_m', lo=0.0, lo_open=True, unit='m')
    try:
        mx, my = (int(v) for v in shape)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f'shape must be (M_x, M_y), got {shape!r}') from err
    mx, my = integer(mx, 'shape M_x', lo=0), integer(my, 'shape M_y', lo=0)
    mask = np.zeros((mx, my), dtype=bool)
    if geom.is_empty or mx == 0 or my == 0:
        return mask
    x0, y0 = origin
    rings = shapely.get_rings(shapely.get_parts(geom))
    coords, ring = shapely.get_coordinates(rings, return_index=True)
    same = ring[1:] == ring[:-1]
    p, q = coords[:-1][same], coords[1:][same]
    # Scanlines i with min(px, qx) <= x_i < max(px, qx).
    tp, tq = (p[:, 0] - x0) / s, (q[:, 0] - x0) / s
    i_lo = np.maximum(np.ceil(np.minimum(tp, tq)), 0).astype(np.int64)
    i_hi = np.minimum(np.ceil(np.maximum(tp, tq)) - 1, mx - 1).astype(np.int64)
    count = np.maximum(i_hi - i_lo + 1, 0)
    total = int(count.sum())
    if total:
        edge = np.repeat(np.arange(count.size), count)
        first = np.cumsum(count) - count
        col = i_lo[edge] + (np.arange(total) - first[edge])
        pe, qe = p[edge], q[edge]
        x = x0 + col * s
        y = pe[:, 1] + (x - pe[:, 0]) * ((qe[:, 1] - pe[:, 1]) / (qe[:, 0] - pe[:, 0]))
        order = np.lexsort((y, col))
        col, y = col[order], y[order]
        rows, ya, yb = col[0::2], y[0::2], y[1::2]
        j_lo = np.floor((ya + RASTER_EPS_M - y0) / s) + 1.0
        j_hi = np.ceil((yb - RASTER_EPS_M - y0) / s) - 1.0
        j_lo = np.maximum(j_lo, 0.0).astype(np.int64)
        j_hi = np.minimum(j_hi, my - 1.0).astype(np.int64)
        keep = j_lo <= j_hi
        rows, j_lo, j_hi = rows[keep], j_lo[keep], j_hi[keep]
        diff = np.zeros((mx, my + 1), dtype=np.int8)
        flat = diff.reshape(-1)
        flat[rows * (my + 1) + j_lo] += 1
        flat[rows * (my + 1) + j_hi + 1] -= 1
        mask = np.cumsum(diff, axis=1, dtype=np.int8)[:, :my] > 0
    # Edges along a scanline: their nodes are on the boundary, hence outside.
    vertical = np.flatnonzero(np.abs(q[:, 0] - p[:, 0]) <= RASTER_EPS_M)
    for e in vertical:
        i = int(round((p[e, 0] - x0) / s))
        if 0 <= i < mx and abs(x0 + i * s - p[e, 0]) <= RASTER_EPS_M:
            lo = min(p[e, 1], q[e, 1]) - RASTER_EPS_M
            hi = max(p[e, 1], q[e, 1]) + RASTER_EPS_M
            j0 = max(int(math.ceil((lo - y0) / s)), 0)
            j1 = min(int(math.floor((hi - y0) / s)), my - 1)
            if j0 <= j1:
                mask[i, j0:j1 + 1] = False
    return mask


def first_entry(path_xyz_m, region: ServiceRegion,
                step_inside_m: float = 0.0) -> Optional[tuple]:
    """
    Return where a piecewise-linear path first enters the region, or None.

    Only x and y decide membership: the path is meant to fly at the region's altitude, and
    its z is ignored (the returned point interpolates it). Arc length is measured along the
    path in 3D, as :func:`core.optimize.en_route.sample_path` does. The entry is computed by
    segment-polygon intersection (shapely), not by sampling.

    Closure semantics: the result is the infimum of the path times at which the path is in
    the region's interior, i.e. the first point of the first run of positive length inside
    the region that is not along its boundary. Unless the path starts inside, that point is on
    the region boundary: at a shadow boundary its line of sight touches an obstacle (blocked
    by the LoS rule), at the disk boundary it is at distance d_max (served). Every point just
    after it (on that run) is served. So a planner should use a point a little farther on:
    ``step_inside_m`` > 0 does that, advancing that far along the path, but never beyond the
    middle of the first inside run. A path that only touches the region at isolated points, or
    only runs along its boundary, does not enter it.

    Parameters
    ----------
    path_xyz_m : (m, 3) float
        Path vertices in flight order, ENU [m], m >= 1.
    region
        The region.
    step_inside_m
        How far past the entry point to go along the path [m], >= 0.

    Returns
    -------
    tuple or None
        (arc length from the path start [m], point (3,) ENU [m]), or None if the path never
        enters the region.

    """
    geom = _region_geometry(region)
    path = finite_array(path_xyz_m, 'path_xyz_m', (None, 3), unit='m')
    if path.shape[0] == 0:
        raise InvalidInputError('path_xyz_m must hold at least one point')
    step = real(step_inside_m, 'step_inside_m', lo=0.0, unit='m')
    if geom.is_empty:
        return None
    shapely.prepare(geom)
    if shapely.contains_xy(geom, path[0, 0], path[0, 1]):
        return 0.0, path[0].copy()
    seg = np.diff(path, axis=0)
    len3 = np.linalg.norm(seg, axis=1)
    len2 = np.hypot(seg[:, 0], seg[:, 1])
    start = np.concatenate([[0.0], np.cumsum(len3)])
    moving = np.flatnonzero(len2 > 0.0)
    if moving.size == 0:
        return None
    lines = shapely.linestrings(np.stack([path[moving, :2], path[moving + 1, :2]], axis=1))
    hits = moving[shapely.intersects(geom, lines)]
    boundary = None
    for k in hits:
        a, d = path[k, :2], seg[k, :2]
        piece = shapely.intersection(shapely.LineString([a, a + d]), geom)
        if boundary is None:
            boundary = geom.boundary
        # The run along the boundary is not inside: remove it (crossings stay).
        piece = shapely.difference(piece, boundary)
        best = None
        for part in shapely.get_parts(piece):
            if part.geom_type != 'LineString' or part.length <= 0.0:
                continue
            xy = shapely.get_coordinates(part)
            t = (xy - a) @ d / (d @ d)
            t0, t1 = float(np.clip(t.min(), 0.0, 1.0)), float(np.clip(t.max(), 0.0, 1.0))
            if t1 > t0 and (best is None or t0 < best[0]):
                best = (t0, t1)
        if best is None:
            continue
        t0, t1 = best
        t = t0 if step == 0.0 else min(t0 + step / len3[k], 0.5 * (t0 + t1))
        return float(start[k] + t * len3[k]), path[k] + t * seg[k]
    return None
