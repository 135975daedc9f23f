"""
Model reduction: merge neighbouring cuboids of similar height into fewer covering cuboids.

The paper reduces its 3D city from 3150 cubes to 128 before planning. :func:`simplify` does
it greedily and conservatively: two cuboids (or already merged groups) are merged when

- their footprints overlap, touch or lie within ``gap_tolerance_m`` of each other, and
- the tops of all the original cuboids of the merged group span at most
  ``height_tolerance_m``, and so do their bases;

the merged cuboid's footprint is the minimum rotated rectangle of the two footprints (its
extents measured from their corners, :func:`.cover.enclosing_rect`), its base the lower base,
its top the higher top, so it contains both. Among the pairs allowed, the one adding the
least volume (merged cuboid minus the union of the two) is merged first, until no pair is
left. Every original cuboid lies inside the result cuboid of its group: the result never
invents a line of sight.

Volumes are reported as sums and as the volume of the union (:func:`union_volume_m3`): the
cuboids are grouped into clusters of overlapping or touching footprints (distinct clusters
are disjoint); in each cluster the heights where a cuboid starts or ends cut the space into
horizontal slabs, and a slab's volume is its thickness times the area of the shapely union
(checked, :func:`.cover.union_polygons`) of the footprints of the cuboids spanning it.
``added_volume_m3`` is the union volume after less the union volume before.
"""

from dataclasses import dataclass
import heapq
from typing import List, Optional, Tuple

import numpy as np
import shapely

from .constants import SIMPLIFY_AREA_SLACK_M2, SIMPLIFY_HEIGHT_REL_SLACK, SIMPLIFY_HEIGHT_SLACK_M
from .cover import enclosing_rect, union_polygons
from .obstacles import CuboidSet
from .validate import real


@dataclass(frozen=True)
class SimplifyReport:
    """
    What :func:`simplify` did.

    Parameters
    ----------
    count_before, count_after
        Number of cuboids in and out.
    volume_before_m3, volume_after_m3
        Sum of the cuboids' volumes in and out [m^3].
    union_volume_before_m3, union_volume_after_m3
        Volume of the union of the cuboids in and out [m^3].
    added_volume_m3
        union_volume_after_m3 - union_volume_before_m3 [m^3] (>= 0): space the simplified
        model blocks that the original did not.
    groups
        For each cuboid out, the indices of the cuboids in that it covers.

    """

    count_before: int
    count_after: int
    volume_before_m3: float
    volume_after_m3: float
    union_volume_before_m3: float
    union_volume_after_m3: float
    added_volume_m3: float
    groups: tuple


def simplify(cuboids: CuboidSet, height_tolerance_m: float, gap_tolerance_m: float = 0.0,
             max_area_growth: Optional[float] = None) -> Tuple[CuboidSet, SimplifyReport]:
    """
    Merge neighbouring cuboids of similar height into fewer cuboids that contain them.

    Parameters
    ----------
    cuboids
        The cuboids (e.g. ``ObstacleMap.cuboids``).
    height_tolerance_m
        Largest spread of the tops (and of the bases) of the cuboids merged into one [m].
    gap_tolerance_m
        Footprints this close count as neighbours [m] (0: they must touch or overlap).
    max_area_growth
        If given, a merge is refused when the merged footprint's area exceeds the area of
        the union of the original footprints it covers by more than this fraction [-];
        None: no limit (the paper's aggressive reduction).

    Returns
    -------
    (CuboidSet, SimplifyReport)
        The merged cuboids (ordered by their first original cuboid; a merged cuboid's id is
        its first original's id with ``+k`` for the k others) and the report.

    Raises
    ------
    InvalidInputError
        If a tolerance is negative or not finite.

    """
    height_tolerance_m = real(height_tolerance_m, 'simplify: height_tolerance_m', lo=0.0,
                              unit='m')
    gap_tolerance_m = real(gap_tolerance_m, 'simplify: gap_tolerance_m', lo=0.0, unit='m')
    if max_area_growth is not None:
        max_area_growth = real(max_area_growth, 'simplify: max_area_growth', lo=0.0,
                               inf_ok=True)
    n = len(cuboids)
    merger = _Merger(cuboids, height_tolerance_m, gap_tolerance_m, max_area_growth)
    merger.run()
    out, groups = merger.result()
    before = _volumes(cuboids)
    after = _volumes(out)
    u_before = union_volume_m3(cuboids)
    u_after = union_volume_m3(out) if len(out) < n else u_before
    report = SimplifyReport(n, len(out), before, after, u_before, u_after,
                            max(u_after - u_before, 0.0), groups)
    return out, report


def _volumes(c: CuboidSet) -> float:
    return float(np.sum(c.length_m * c.width_m * (c.top_m - c.base_m)))


class _Merger:
    """Greedy merging state: one entry per group (original cuboids first, merges appended)."""

    def __init__(self, cuboids: CuboidSet, height_tol: float, gap: float,
                 growth: Optional[float]) -> None:
        self.ids = cuboids.building_ids
        self.height_tol = height_tol * (1.0 + SIMPLIFY_HEIGHT_REL_SLACK) + SIMPLIFY_HEIGHT_SLACK_M
        self.gap = gap
        self.growth = growth
        n = len(cuboids)
        cap = max(2 * n, 1)
        self.corners = np.zeros((cap, 4, 2))
        self.corners[:n] = cuboids.corners_xy()
        self.rect = np.zeros((cap, 5))
        self.rect[:n] = np.column_stack([cuboids.center_xy_m, cuboids.length_m, cuboids.width_m,
                                         cuboids.yaw_rad])
        self.bbox = np.zeros((cap, 4))
        self.bbox[:n] = np.column_stack([self.corners[:n].min(axis=1),
                                         self.corners[:n].max(axis=1)])
        # base, top of the group's cuboid; min/max of its originals' tops and bases.
        self.base = np.zeros(cap)
        self.top = np.zeros(cap)
        self.top_lo = np.zeros(cap)
        self.base_hi = np.zeros(cap)
        self.base[:n] = cuboids.base_m
        self.top[:n] = cuboids.top_m
        self.top_lo[:n] = cuboids.top_m
        self.base_hi[:n] = cuboids.base_m
        self.alive = np.zeros(cap, dtype=bool)
        self.alive[:n] = True
        self.members: List[List[int]] = [[i] for i in range(n)]
        # With a growth limit: the union of each group's original footprints.
        self.ugeom = np.empty(cap, dtype=object)
        if growth is not None:
            self.ugeom[:n] = cuboids.footprints()
        self.count = n
        self.heap: list = []

    def footprints(self, idx) -> np.ndarray:
        return shapely.polygons(self.corners[idx])

    def run(self) -> None:
        n = self.count
        if n < 2:
            return
        fps = self.footprints(np.arange(n))
        tree = shapely.STRtree(fps)
        if self.gap > 0.0:
            a, b = tree.query(fps, predicate='dwithin', distance=self.gap)
        else:
            a, b = tree.query(fps, predicate='intersects')
        keep = a < b
        self._push(a[keep], b[keep])
        while self.heap:
            _, i, j = heapq.heappop(self.heap)
            if not (self.alive[i] and self.alive[j]):
                continue
            k = self._merge(i, j)
            self._push_neighbours(k)

    def _compatible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        top_hi = np.maximum(self.top[a], self.top[b])
        top_lo = np.minimum(self.top_lo[a], self.top_lo[b])
        base_lo = np.minimum(self.base[a], self.base[b])
        base_hi = np.maximum(self.base_hi[a], self.base_hi[b])
        return (top_hi - top_lo <= self.height_tol) & (base_hi - base_lo <= self.height_tol)

    def _push(self, a: np.ndarray, b: np.ndarray) -> None:
        ok = self._compatible(a, b)
        a, b = a[ok], b[ok]
        if a.size == 0:
            return
        fa, fb = self.footprints(a), self.footprints(b)
        points = shapely.multipoints(np.concatenate([self.corners[a], self.corners[b]], axis=1))
        merged = shapely.area(shapely.minimum_rotated_rectangle(points))
        area_a = self.rect[a, 2] * self.rect[a, 3]
        area_b = self.rect[b, 2] * self.rect[b, 3]
        inter = shapely.area(shapely.intersection(fa, fb))
        lo = np.minimum(self.base[a], self.base[b])
        hi = np.maximum(self.top[a], self.top[b])
        overlap_h = np.maximum(0.0, np.minimum(self.top[a], self.top[b])
                               - np.maximum(self.base[a], self.base[b]))
        union_vol = (area_a * (self.top[a] - self.base[a]) + area_b * (self.top[b] - self.base[b])
                     - inter * overlap_h)
        cost = merged * (hi - lo) - union_vol
        ok = np.ones(a.size, dtype=bool)
        if self.growth is not None:
            ua, ub = self.ugeom[a], self.ugeom[b]
            covered = shapely.area(ua) + shapely.area(ub) - shapely.area(
                shapely.intersection(ua, ub))
            ok = merged <= (1.0 + self.growth) * covered + SIMPLIFY_AREA_SLACK_M2
        for c, i, j in zip(cost[ok], a[ok], b[ok]):
            heapq.heappush(self.heap, (float(c), int(i), int(j)))

    def _merge(self, i: int, j: int) -> int:
        k = self.count
        self.count += 1
        pts = np.concatenate([self.corners[i], self.corners[j]])
        cx, cy, length, width, yaw = enclosing_rect(shapely.multipoints(pts))
        self.rect[k] = (cx, cy, length, width, yaw)
        self.corners[k] = CuboidSet(np.array([[cx, cy]]), [length], [width], [yaw], [0.0],
                                    [1.0]).corners_xy()[0]
        self.bbox[k] = np.concatenate([self.corners[k].min(axis=0), self.corners[k].max(axis=0)])
        self.base[k] = min(self.base[i], self.base[j])
        self.top[k] = max(self.top[i], self.top[j])
        self.top_lo[k] = min(self.top_lo[i], self.top_lo[j])
        self.base_hi[k] = max(self.base_hi[i], self.base_hi[j])
        self.alive[[i, j]] = False
        self.alive[k] = True
        self.members.append(self.members[i] + self.members[j])
        if self.growth is not None:
            self.ugeom[k] = union_polygons([self.ugeom[i], self.ugeom[j]])[0]
        return k

    def _push_neighbours(self, k: int) -> None:
        live = np.flatnonzero(self.alive[:self.count])
        live = live[live != k]
        if live.size == 0:
            return
        g = self.gap
        bb = self.bbox[live]
        mine = self.bbox[k]
        near = live[(bb[:, 0] <= mine[2] + g) & (bb[:, 2] >= mine[0] - g)
                    & (bb[:, 1] <= mine[3] + g) & (bb[:, 3] >= mine[1] - g)]
        if near.size == 0:
            return
        fk = self.footprints(np.array([k]))[0]
        fn = self.footprints(near)
        hit = shapely.dwithin(fk, fn, g) if g > 0.0 else shapely.intersects(fk, fn)
        near = near[hit]
        self._push(np.full(near.size, k), near)

    def result(self) -> Tuple[CuboidSet, tuple]:
        live = np.flatnonzero(self.alive[:self.count])
        order = sorted(live, key=lambda g: min(self.members[g]))
        groups = tuple(tuple(sorted(self.members[g])) for g in order)
        ids = tuple(self.ids[m[0]] if len(m) == 1 else f'{self.ids[m[0]]}+{len(m) - 1}'
                    for m in groups)
        r = self.rect[order].reshape(-1, 5)
        out = CuboidSet(r[:, :2], r[:, 2], r[:, 3], r[:, 4], self.base[order], self.top[order],
                        ids)
        return out, groups


def union_volume_m3(cuboids: CuboidSet) -> float:
    """
    Return the volume of the union of the cuboids [m^3], by height slabs of shapely unions.

    Cuboids whose footprints overlap or touch (transitively) form a cluster; clusters are
    disjoint, so their volumes add. Within a cluster, every distinct base and top height cuts
    space into slabs; each cuboid spans whole slabs; a slab contributes its thickness times
    the area of the union of the footprints spanning it (a checked union,
    :func:`.cover.union_polygons`; going down, a slab whose cuboids include the previous
    slab's reuses that union).

    Parameters
    ----------
    cuboids
        The cuboids.

    Returns
    -------
    float
        The volume [m^3].

    """
    n = len(cuboids)
    if n == 0:
        return 0.0
    fps = cuboids.footprints()
    tree = shapely.STRtree(fps)
    a, b = tree.query(fps, predicate='intersects')
    parent = np.arange(n)

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i, j in zip(a[a < b], b[a < b]):
        ri, rj = find(int(i)), find(int(j))
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)
    roots = np.array([find(i) for i in range(n)])
    volume = 0.0
    single = np.bincount(roots, minlength=n)[roots] == 1
    volume += float(np.sum((cuboids.length_m * cuboids.width_m
                            * (cuboids.top_m - cuboids.base_m))[single]))
    for root in np.unique(roots[~single]):
        idx = np.flatnonzero(roots == root)
        volume += _cluster_volume(fps[idx], cuboids.base_m[idx], cuboids.top_m[idx])
    return volume


def _cluster_volume(fps: np.ndarray, base: np.ndarray, top: np.ndarray) -> float:
    levels = np.unique(np.concatenate([base, top]))[::-1]
    volume = 0.0
    prev: Optional[np.ndarray] = None
    union = None
    for hi, lo in zip(levels[:-1], levels[1:]):
        active = (base <= lo) & (top >= hi)
        if not active.any():
            prev, union = active, None
            continue
        if prev is not None and union is not None and np.all(active[prev]):
            new = active & ~prev
            if new.any():
                union = union_polygons([union, *fps[new]])[0]
        else:
            union = union_polygons(fps[active])[0]
        prev = active
        volume += float(union.area) * float(hi - lo)
    return volume
