"""
An exact line-of-sight oracle over the buildings themselves, independent of the core's LoS code.

A building is a vertical prism: its footprint polygon (holes allowed, not split into pieces)
between ``base_m`` and ``top_m``. A segment P(s) = A + s (B - A), s in [0, 1], meets it iff
the part of the segment inside the height slab, one interval [s0, s1] found in closed form
(``../shared/notes/exact-los-geometry.md``, section 1), projected to 2D, meets the closed
footprint: a shapely ``intersects`` of that 2D segment (a point when the part is vertical or
a single point) with the footprint polygon. Touching is blocked. Nothing here uses
``core.convex``, ``PrismSet`` or ``core.geometry``: candidate pairs come from a shapely
STRtree over the footprints queried with the segments' 2D projections, then every pair is
decided by shapely, all with shapely 2's array functions.

``delta_m`` grows (> 0) or shrinks (< 0) every building before the test: footprints buffered
with mitre joins (limit :data:`MITRE_LIMIT`), the slab moved out (in) by ``|delta_m|`` at both
ends. A segment whose answer is the same at +delta and at -delta is "far from any face": its
exact answer is that one, whatever tolerance below delta a model under test uses
(:func:`classify`). A helper of the tests and of ``bench/bench_exact_los.py`` (not a test
file).
"""

from typing import Sequence, Tuple

import numpy as np
import shapely

#: Mitre limit of the grown footprints (in multiples of delta): high, so that a sharp corner
#: grows at least as much as any model inflating its edges by a tolerance far below delta.
MITRE_LIMIT = 100.0
#: Segments per STRtree query batch (bounds peak memory).
_CHUNK = 50_000


class PrismOracle:
    """
    Exact LoS against buildings (footprint prisms), each grown by ``delta_m``.

    Parameters
    ----------
    buildings
        Objects with ``footprint`` (shapely Polygon or MultiPolygon, ENU [m]), ``base_m`` and
        ``top_m`` [m] (``core.obstacles.Building``).
    delta_m
        Growth of every building [m]: > 0 grows (mitred buffer, slab grown at both ends),
        < 0 shrinks (a building that vanishes is dropped), 0 uses them as they are.

    """

    def __init__(self, buildings: Sequence, delta_m: float = 0.0) -> None:
        self.delta_m = float(delta_m)
        fps = np.array([b.footprint for b in buildings], dtype=object)
        base = np.array([b.base_m for b in buildings], dtype=float) - self.delta_m
        top = np.array([b.top_m for b in buildings], dtype=float) + self.delta_m
        if self.delta_m != 0.0 and fps.size:
            # (GEOS's numpy warnings on a sliver shrunk away are harmless: it comes out empty.)
            with np.errstate(divide='ignore', invalid='ignore'):
                fps = shapely.buffer(fps, self.delta_m, join_style='mitre',
                                     mitre_limit=MITRE_LIMIT)
        keep = np.flatnonzero(~shapely.is_empty(fps) & (base <= top)) if fps.size else \
            np.zeros(0, dtype=np.int64)
        #: The (grown or shrunk) footprints, slab bottoms and tops that remain.
        self.footprints, self.base_m, self.top_m = fps[keep], base[keep], top[keep]
        #: Index of each remaining footprint among the given buildings.
        self.building_index = keep
        shapely.prepare(self.footprints)
        self._tree = shapely.STRtree(self.footprints) if keep.size else None

    def blocked(self, a_m, b_m) -> np.ndarray:
        """
        Return, for each segment A_i B_i, whether it meets any (grown) building.

        Parameters
        ----------
        a_m, b_m : (n, 3) float
            Segment endpoints, ENU [m] (a single (3,) point is broadcast).

        Returns
        -------
        (n,) bool
            True where the segment meets a building (touching included).

        """
        a, b = np.broadcast_arrays(np.atleast_2d(np.asarray(a_m, dtype=float)),
                                   np.atleast_2d(np.asarray(b_m, dtype=float)))
        out = np.zeros(a.shape[0], dtype=bool)
        if self._tree is None or a.shape[0] == 0:
            return out
        # Only the part inside the slab spanned by all buildings can be blocked.
        s0, s1 = slab_interval(a[:, 2], b[:, 2], self.base_m.min(), self.top_m.max())
        live = np.flatnonzero(s0 <= s1)
        for start in range(0, live.size, _CHUNK):
            rows = live[start:start + _CHUNK]
            seg, fp = self._tree.query(
                segments_2d(a[rows], b[rows], s0[rows], s1[rows]), predicate='intersects')
            if seg.size == 0:
                continue
            rows = rows[seg]
            out[np.unique(rows[self._pairs_blocked(a[rows], b[rows], fp)])] = True
        return out

    def _pairs_blocked(self, a: np.ndarray, b: np.ndarray, fp: np.ndarray) -> np.ndarray:
        """Return whether segment a_i b_i meets building fp_i (its slab and footprint)."""
        s0, s1 = slab_interval(a[:, 2], b[:, 2], self.base_m[fp], self.top_m[fp])
        out = np.zeros(a.shape[0], dtype=bool)
        live = np.flatnonzero(s0 <= s1)
        if live.size:
            geoms = segments_2d(a[live], b[live], s0[live], s1[live])
            out[live] = shapely.intersects(self.footprints[fp[live]], geoms)
        return out


def slab_interval(az, bz, lo, hi) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return [s0, s1], the parameters s in [0, 1] at which lo <= az + s (bz - az) <= hi.

    Empty (s0 > s1) when the segment never is in the slab. A horizontal segment is in it
    entirely or not at all; no division by zero.

    Parameters
    ----------
    az, bz : (n,) float
        Heights of the endpoints [m].
    lo, hi : float or (n,) float
        Slab bottom and top [m].

    """
    az, bz = np.asarray(az, dtype=float), np.asarray(bz, dtype=float)
    lo, hi = np.broadcast_to(lo, az.shape), np.broadcast_to(hi, az.shape)
    dz = bz - az
    flat = dz == 0.0
    s0, s1 = np.zeros(az.shape), np.ones(az.shape)
    inside = (az >= lo) & (az <= hi)
    s1[flat & ~inside] = -1.0
    up, down = dz > 0.0, dz < 0.0
    with np.errstate(over='ignore', divide='ignore', invalid='ignore'):
        t_lo = (lo - az) / dz
        t_hi = (hi - az) / dz
    s0[up] = np.maximum(0.0, t_lo[up])
    s1[up] = np.minimum(1.0, t_hi[up])
    s0[down] = np.maximum(0.0, t_hi[down])
    s1[down] = np.minimum(1.0, t_lo[down])
    return s0, s1


def segments_2d(a: np.ndarray, b: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """
    Return the 2D projections of the parts [s0, s1] of segments a-b as shapely geometries.

    A part whose two ends project to the same 2D point (vertical, or a single point) is that
    Point; any other a two-point LineString.
    """
    d = b - a
    p = a[:, :2] + s0[:, None] * d[:, :2]
    q = a[:, :2] + s1[:, None] * d[:, :2]
    out = np.empty(a.shape[0], dtype=object)
    point = np.all(p == q, axis=1)
    if point.any():
        out[point] = shapely.points(p[point])
    if (~point).any():
        out[~point] = shapely.linestrings(np.stack([p[~point], q[~point]], axis=1))
    return out


def exact_blocked(a_m, b_m, buildings: Sequence, delta_m: float = 0.0) -> np.ndarray:
    """
    Return whether each segment meets a building grown by ``delta_m`` (:class:`PrismOracle`).

    Parameters
    ----------
    a_m, b_m : (n, 3) float
        Segment endpoints, ENU [m].
    buildings
        The buildings (``footprint``, ``base_m``, ``top_m``).
    delta_m
        Growth (> 0) or shrinkage (< 0) of every building [m].

    """
    return PrismOracle(buildings, delta_m).blocked(a_m, b_m)


def classify(a_m, b_m, buildings: Sequence, delta_m: float = 1e-3) -> Tuple[np.ndarray,
                                                                            np.ndarray]:
    """
    Return the exact answers and which segments are far from every face.

    Parameters
    ----------
    a_m, b_m : (n, 3) float
        Segment endpoints, ENU [m].
    buildings
        The buildings (``footprint``, ``base_m``, ``top_m``).
    delta_m
        Half-width of the band around the faces [m], > 0.

    Returns
    -------
    blocked : (n,) bool
        The exact answer (the buildings as they are, touching blocked).
    far : (n,) bool
        True where the answer with every building grown by delta_m equals the answer with
        every building shrunk by delta_m: there ``blocked`` is the answer of any model within
        delta_m of the buildings.

    """
    a, b = np.broadcast_arrays(np.atleast_2d(np.asarray(a_m, dtype=float)),
                               np.atleast_2d(np.asarray(b_m, dtype=float)))
    grown = PrismOracle(buildings, abs(delta_m)).blocked(a, b)
    # Clear when grown implies clear as they are and shrunk: test only the rest again.
    rest = np.flatnonzero(grown)
    blocked = np.zeros(a.shape[0], dtype=bool)
    far = ~grown
    if rest.size:
        blocked[rest] = PrismOracle(buildings).blocked(a[rest], b[rest])
        far[rest] = PrismOracle(buildings, -abs(delta_m)).blocked(a[rest], b[rest])
    return blocked, far


def uav_to_ground(buildings: Sequence, bounds_xy_m, n: int, seed: int,
                  uav_z_m: Tuple[float, float] = (30.0, 120.0),
                  ground_z_m: Tuple[float, float] = (0.0, 2.0),
                  reach_m: float = 300.0) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return n random UAV-to-ground segments over a map (the tests' and the bench's sample).

    Ground points are uniform over the bounds, outside every footprint (closed: a point on a
    wall is redrawn), at a height uniform in ``ground_z_m``; each UAV is uniform in the disk
    of radius ``reach_m`` around its ground point, at a height uniform in ``uav_z_m``.

    Parameters
    ----------
    buildings
        The buildings (``footprint``).
    bounds_xy_m
        (xmin, ymin, xmax, ymax) of the ground points [m].
    n
        Number of segments.
    seed
        Random seed.
    uav_z_m, ground_z_m
        Height ranges of the UAV and ground ends [m].
    reach_m
        Largest horizontal distance between the ends [m].

    Returns
    -------
    uav, ground : (n, 3) float
        Endpoints, ENU [m].

    """
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = (float(v) for v in bounds_xy_m)
    tree = shapely.STRtree([b.footprint for b in buildings])
    ground = np.zeros((0, 3))
    while ground.shape[0] < n:
        p = np.column_stack([rng.uniform(x0, x1, 2 * n), rng.uniform(y0, y1, 2 * n),
                             rng.uniform(*ground_z_m, 2 * n)])
        hit = tree.query(shapely.points(p[:, :2]), predicate='intersects')[0]
        free = np.ones(p.shape[0], dtype=bool)
        free[hit] = False
        ground = np.concatenate([ground, p[free]])
    ground = ground[:n]
    r = reach_m * np.sqrt(rng.random(n))
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    uav = np.column_stack([ground[:, 0] + r * np.cos(ang), ground[:, 1] + r * np.sin(ang),
                           rng.uniform(*uav_z_m, n)])
    return uav, ground
