"""
What flying between two points costs: the one travel model every optimizer asks.

No optimizer measures a leg itself. Each gets its legs from the problem's travel model
(:attr:`problem.Problem.travel`): as a matrix between service points, the point above the
station and grid nodes (``matrix_m``, ``times_s``), or leg by leg for many pairs at once
(``leg_m``, the GA's population); ``path_m`` gives the polyline a leg flies. The compiled
kernels receive these matrices.

A leg's "length" is its flight time times the cruise speed: horizontal metres plus vertical
metres scaled by speed / climb rate, so that length / speed is the time every optimizer
uses (the dynamic programmes, both MILPs, the GA and the local search alike).

- :class:`StraightLineTravel` flies every leg in a straight line (one service altitude,
  and no building comes within the clearance of it).
- :class:`TransitTravel` flies the shortest collision-free path among the buildings: at one
  of the flight levels, along the visibility graph of the grown footprints' corners
  (:class:`core.geometry.visibility.PlanarVisibility`), with vertical climbs or descents at
  both ends when the level is not the ends' own. ``straight_line`` is False: the default
  optimizer then refines service points over the grid nodes with these legs instead of its
  closed-form straight-line refinement (:func:`kernels.refine_points`).

:func:`travel_model` chooses between them.
"""

import numpy as np
import shapely

from ..geometry.visibility import PlanarVisibility
from ..obstacles import CuboidSet
from ..transit import grown_corners, near_band
from ..validate import finite_array, real


#: Most round-the-corner legs a TransitTravel level remembers (then it starts afresh).
_CACHE_LEGS = 200_000


class TravelModel:
    """
    What the travel models share: matrices and time tables from their ``leg_m``.

    A model sets ``speed_mps`` and ``straight_line`` and provides ``leg_m(a, b)`` (lengths
    of legs a[...] -> b[...], numpy broadcasting) and ``path_m(a, b)`` (one leg's polyline).
    """

    speed_mps: float
    straight_line: bool

    def lower_bound_m(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """
        Return a lower bound of each leg's length a[...] -> b[...] [m] (numpy broadcasting).

        The straight line: no path is shorter (a model with climbs faster than its cruise
        speed bounds them itself).
        """
        return np.linalg.norm(np.asarray(b_m, dtype=float) - np.asarray(a_m, dtype=float),
                              axis=-1)

    def matrix_m(self, a_m: np.ndarray, b_m: np.ndarray = None) -> np.ndarray:
        """
        Return the (len(a), len(b)) lengths of every leg a[i] -> b[j] [m] (b default: a).

        Parameters
        ----------
        a_m : (n, 3) float
            Start points [m].
        b_m : (m, 3) float, optional
            End points [m]; default ``a_m``.

        """
        a = np.asarray(a_m, dtype=float).reshape(-1, 3)
        b = a if b_m is None else np.asarray(b_m, dtype=float).reshape(-1, 3)
        return self.leg_m(a[:, None, :], b[None, :, :])

    def times_s(self, depot_m, points_m, dwell_s=None) -> np.ndarray:
        """
        Return the (n + 1, n + 1) travel times between a depot and points; index 0 is the depot.

        With dwell times, row k + 1 (leaving point k) includes point k's dwell: the time from
        arriving at k to arriving at the next point (or back at the depot). Every model that
        takes this matrix (the dynamic programmes, both MILPs) then counts the hovering
        exactly: a point's time is still its arrival time, and the last dwell is on the way
        back.

        Parameters
        ----------
        depot_m : (3,) float
            Depot position [m].
        points_m : (n, 3) float
            Points [m].
        dwell_s : (n,) float, optional
            Hover time at each point [s], finite and >= 0 (default none).

        Raises
        ------
        InvalidInputError
            If ``dwell_s`` does not hold n finite numbers >= 0.

        """
        pts = np.vstack([np.asarray(depot_m, dtype=float).reshape(1, 3),
                         np.asarray(points_m, dtype=float).reshape(-1, 3)])
        times = self.matrix_m(pts) / self.speed_mps
        if dwell_s is not None:
            dwell = finite_array(np.asarray(dwell_s, dtype=float).reshape(-1), 'dwell_s',
                                 (len(pts) - 1,), unit='s', lo=0.0)
            times[1:, :] += dwell[:, None]
        return times


class StraightLineTravel(TravelModel):
    """
    Straight legs at constant speed.

    Parameters
    ----------
    speed_mps
        Flight speed [m/s], finite and > 0.

    Raises
    ------
    InvalidInputError
        If the speed is not a finite number > 0.

    """

    #: Legs are straight lines (the default optimizer's closed-form refinement holds).
    straight_line = True

    def __init__(self, speed_mps: float) -> None:
        self.speed_mps = real(speed_mps, 'speed_mps', lo=0.0, lo_open=True, unit='m/s')

    def leg_m(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """
        Return the length of each leg a[...] -> b[...] [m] (numpy broadcasting).

        Parameters
        ----------
        a_m, b_m : (..., 3) float
            Leg ends [m].

        Returns
        -------
        (...) float
            Leg lengths [m].

        """
        return np.linalg.norm(np.asarray(b_m, dtype=float) - np.asarray(a_m, dtype=float),
                              axis=-1)

    def path_m(self, a_m, b_m) -> np.ndarray:
        """Return the polyline of the leg a -> b, (2, 3) [m]."""
        return np.vstack([np.asarray(a_m, dtype=float).reshape(1, 3),
                          np.asarray(b_m, dtype=float).reshape(1, 3)])


class TransitTravel(TravelModel):
    """
    Shortest collision-free legs among the buildings, over one or more flight levels.

    Every point a leg joins is at one of the levels (service points, the point above the
    station, grid nodes). A leg a -> b flies at one level h: it climbs or descends
    vertically from a's level to h, flies the shortest path at h that stays out of the
    grown footprints of every obstacle near h, and climbs or descends to b's level; its
    length is the path's plus the vertical metres scaled by speed / climb rate. The leg
    takes the level that gives the least. A vertical move is open only where its column
    keeps the clearance. A point within the clearance of an obstacle at every level it
    could use has no leg (inf).

    Parameters
    ----------
    cuboids
        The obstacles.
    levels_m
        Flight levels [m], increasing.
    speed_mps, climb_mps
        Cruise and vertical speeds [m/s], > 0.
    clearance_m
        Least distance from every obstacle [m], >= 0.

    Attributes
    ----------
    graphs : tuple of PlanarVisibility
        The visibility graph of each level.
    build_s : float
        Time the graphs took to build [s].

    """

    straight_line = False

    def __init__(self, cuboids: CuboidSet, levels_m, speed_mps: float, climb_mps: float,
                 clearance_m: float) -> None:
        self.speed_mps = real(speed_mps, 'speed_mps', lo=0.0, lo_open=True, unit='m/s')
        self.climb_mps = real(climb_mps, 'climb_mps', lo=0.0, lo_open=True, unit='m/s')
        self.clearance_m = real(clearance_m, 'clearance_m', lo=0.0, unit='m')
        levels = finite_array(np.asarray(levels_m, dtype=float).reshape(-1), 'levels_m',
                              (None,), unit='m')
        if levels.size == 0 or np.any(np.diff(levels) <= 0.0):
            raise ValueError(f'levels_m must be increasing and non-empty, got {levels}')
        self.levels_m = tuple(float(h) for h in levels)
        self._levels = levels
        self._factor = self.speed_mps / self.climb_mps
        self._cuboids = cuboids
        self.graphs = tuple(PlanarVisibility(grown_corners(
            cuboids, near_band(cuboids, h, h, self.clearance_m), self.clearance_m))
            for h in self.levels_m)
        # The vertical columns between two levels: a point inside one of these grown
        # footprints cannot climb or descend between them (built when first needed).
        self._columns = {}
        self._cache = tuple({} for _ in self.levels_m)
        self.build_s = float(sum(g.build_s for g in self.graphs))

    def _column(self, i: int, j: int) -> shapely.Geometry:
        key = (min(i, j), max(i, j))
        if key not in self._columns:
            lo, hi = self.levels_m[key[0]], self.levels_m[key[1]]
            self._columns[key] = _prepared(grown_corners(
                self._cuboids, near_band(self._cuboids, lo, hi, self.clearance_m),
                self.clearance_m))
        return self._columns[key]

    def _vertical_open(self, xy: np.ndarray, at: np.ndarray, j: int) -> np.ndarray:
        """Return whether each point xy[k], at level at[k], can move vertically to level j."""
        ok = np.ones(len(xy), dtype=bool)
        for i in np.unique(at):
            if i == j:
                continue
            rows = np.flatnonzero(at == i)
            ok[rows] = ~shapely.contains_xy(self._column(int(i), j), xy[rows, 0], xy[rows, 1])
        return ok

    def _planar(self, j: int, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """Return the shortest path lengths a[i] -> b[i] at level j [m] (inf: none)."""
        graph = self.graphs[j]
        d = np.hypot(*(b_xy - a_xy).T)
        if not len(graph.polygons_xy) or not len(d):
            return d
        blocked = np.flatnonzero(~graph.visible(a_xy, b_xy))
        if not blocked.size:
            return d
        # Blocked pairs go round corners: looked up in this level's cache (the optimizers
        # ask for the same legs again and again), the others computed together.
        cache = self._cache[j]
        keys = [a_xy[k].tobytes() + b_xy[k].tobytes() for k in blocked]
        known = np.array([key in cache for key in keys])
        if known.any():
            d[blocked[known]] = [cache[key] for key, hit in zip(keys, known) if hit]
        todo = blocked[~known]
        if todo.size:
            ua, ia = np.unique(a_xy[todo], axis=0, return_inverse=True)
            ub, ib = np.unique(b_xy[todo], axis=0, return_inverse=True)
            ia, ib = ia.reshape(-1), ib.reshape(-1)
            if len(ua) <= len(ub):
                d[todo] = graph.distances(ua, ub)[ia, ib]
            else:
                d[todo] = graph.distances(ub, ua)[ib, ia]
            if len(cache) + todo.size > _CACHE_LEGS:
                cache.clear()
            cache.update((key, float(v)) for key, v, hit in zip(keys, d[blocked], known)
                         if not hit)
        return d

    def _legs(self, a: np.ndarray, b: np.ndarray) -> tuple:
        """Return (length (m,) [m], level index (m,), -1: none) of legs a[i] -> b[i] (flat)."""
        a_xy, b_xy = a[:, :2], b[:, :2]
        a_at, b_at = self._level_index(a[:, 2]), self._level_index(b[:, 2])
        straight = np.hypot(*(b_xy - a_xy).T)
        best = np.full(len(a), np.inf)
        level = np.full(len(a), -1, dtype=int)
        # Each leg's own levels first (no climb), then the others by their climb.
        for j in sorted(range(len(self.levels_m)),
                        key=lambda k: -int(np.sum((a_at == k) | (b_at == k)))):
            h = self.levels_m[j]
            climb = (np.abs(a[:, 2] - h) + np.abs(b[:, 2] - h)) * self._factor
            # Only a level whose straight line and climb beat the best so far can gain.
            todo = np.flatnonzero(straight + climb < best)
            if not todo.size:
                continue
            todo = todo[self._vertical_open(a_xy[todo], a_at[todo], j)
                        & self._vertical_open(b_xy[todo], b_at[todo], j)]
            if not todo.size:
                continue
            d = self._planar(j, a_xy[todo], b_xy[todo]) + climb[todo]
            better = d < best[todo]
            best[todo[better]] = d[better]
            level[todo[better]] = j
        return best, level

    def _level_index(self, z: np.ndarray) -> np.ndarray:
        """Return the level index of each height (ValueError for one not at a level)."""
        k = np.abs(z[:, None] - self._levels[None, :]).argmin(axis=1)
        off = np.abs(z - self._levels[k]) > 1e-6
        if off.any():
            raise ValueError(f'every point must be at a flight level {self.levels_m} m, got '
                             f'z = {float(z[np.argmax(off)]):g} m')
        return k

    def _points(self, p_m, name: str) -> np.ndarray:
        p = np.asarray(p_m, dtype=float)
        if p.shape[-1:] != (3,):
            raise ValueError(f'{name} must end in 3 coordinates, got shape {p.shape}')
        return p

    def leg_m(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """
        Return the length of each leg a[...] -> b[...] [m] (numpy broadcasting; inf: none).

        Parameters
        ----------
        a_m, b_m : (..., 3) float
            Leg ends [m], each at a flight level.

        Raises
        ------
        ValueError
            If a point is not at a flight level.

        """
        a, b = np.broadcast_arrays(self._points(a_m, 'a_m'), self._points(b_m, 'b_m'))
        shape = a.shape[:-1]
        length, _ = self._legs(a.reshape(-1, 3), b.reshape(-1, 3))
        return length.reshape(shape)

    def lower_bound_m(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """Return horizontal distance + the height difference scaled by speed / climb [m]."""
        d = np.asarray(b_m, dtype=float) - np.asarray(a_m, dtype=float)
        return np.hypot(d[..., 0], d[..., 1]) + np.abs(d[..., 2]) * self._factor

    def path_m(self, a_m, b_m) -> np.ndarray:
        """
        Return the polyline of the leg a -> b, (k, 3) [m]: climb, corners, descent.

        Raises
        ------
        ValueError
            If no collision-free path joins them, or an end is not at a flight level.

        """
        a = self._points(a_m, 'a_m').reshape(1, 3)
        b = self._points(b_m, 'b_m').reshape(1, 3)
        length, level = self._legs(a, b)
        if not np.isfinite(length[0]):
            raise ValueError(f'no collision-free path from {a[0]} to {b[0]}')
        j = int(level[0])
        h = self.levels_m[j]
        graph = self.graphs[j]
        if len(graph.polygons_xy) and not graph.visible(a[:, :2], b[:, :2])[0]:
            xy = graph.path(a[0, :2], b[0, :2])
        else:
            xy = np.vstack([a[:, :2], b[:, :2]])
        flat = np.column_stack([xy, np.full(len(xy), h)])
        return np.vstack(([a] if a[0, 2] != h else []) + [flat]
                         + ([b] if b[0, 2] != h else []))


def _prepared(corners: np.ndarray) -> shapely.Geometry:
    """Return the prepared union of the rectangles ``corners`` (k, 4, 2)."""
    geom = shapely.union_all(shapely.polygons(corners)) if len(corners) else shapely.Polygon()
    shapely.prepare(geom)
    return geom


def travel_model(cuboids: CuboidSet, levels_m, speed_mps: float, climb_mps: float,
                 clearance_m: float) -> TravelModel:
    """
    Return the travel model of a vehicle flying at ``levels_m`` among ``cuboids``.

    :class:`StraightLineTravel` at one level with no obstacle within the clearance of it
    (then none is near a higher level either, nor in a column: every leg is straight), else
    :class:`TransitTravel`.
    """
    levels = np.asarray(levels_m, dtype=float).reshape(-1)
    if levels.size == 1 and not near_band(cuboids, float(levels[0]), np.inf,
                                          clearance_m).size:
        return StraightLineTravel(speed_mps)
    return TransitTravel(cuboids, levels_m, speed_mps, climb_mps, clearance_m)
