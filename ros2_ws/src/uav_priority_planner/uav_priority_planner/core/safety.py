"""
The one independent clearance check: no plan that can touch an obstacle leaves the program.

Every segment the vehicle flies (the straight lines between consecutive waypoints of a plan,
which are the mission's items: the climb from the station, transit, service, the descent)
keeps at least ``clearance_m`` from every obstacle, horizontally and vertically, and every
airborne waypoint is within ``[min_altitude_m, max_altitude_m]`` (z of the map frame).

"Horizontally and vertically" is one distance: a point p is closer than c to a cuboid B when
some q in B has both |p_xy - q_xy| < c and |p_z - q_z| < c, i.e.
d(p, B) = max(d_xy(p, footprint), d_z(p, [base, top])). Along a segment P(s) both terms are
convex in s (distances of an affine point to convex sets), so their maximum is convex too:
the segment's clearance, its minimum over s, is found by ternary search, vectorized over
every (segment, cuboid) pair near enough to matter. The station is the exception: the first
and last segments (take-off and landing) are not checked within ``clearance_m`` of their end
on the station, which stands on the ground or on a roof.

This check shares no code with the planner's transit graph or its line-of-sight tests; the
planner (``plan_mission``), the plan file and mission writers of the command line and the
MAVLink bridge each run it before a plan leaves, and refuse a plan that fails it.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from .constants import CLEARANCE_REPORT_M, SAFETY_TOLERANCE_M
from .errors import InvalidInputError, UnsafePlanError
from .obstacles import CuboidSet
from .validate import finite_array, real

#: Ternary-search steps: (2/3)^100 of a leg is far below a micrometre.
_STEPS = 100


@dataclass(frozen=True)
class SafetyLimits:
    """
    The airspace a plan may use.

    Parameters
    ----------
    clearance_m
        Least distance from every obstacle, horizontally and vertically [m], >= 0.
    min_altitude_m, max_altitude_m
        Floor and ceiling of every airborne waypoint, map frame [m].

    """

    clearance_m: float
    min_altitude_m: float
    max_altitude_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, 'clearance_m', real(self.clearance_m, 'clearance_m', lo=0.0,
                                                     unit='m'))
        for name in ('min_altitude_m', 'max_altitude_m'):
            object.__setattr__(self, name, real(getattr(self, name), name, unit='m'))
        if self.min_altitude_m >= self.max_altitude_m:
            raise InvalidInputError(f'min_altitude_m {self.min_altitude_m:g} m must be below '
                                    f'max_altitude_m {self.max_altitude_m:g} m')

    @classmethod
    def of(cls, uav) -> 'SafetyLimits':
        """Return the limits of a :class:`core.config.UavConfig`."""
        return cls(uav.clearance_m, uav.min_altitude_m, uav.max_altitude_m)


@dataclass(frozen=True)
class Violation:
    """
    One way a path breaks the limits.

    Attributes
    ----------
    leg : int
        Segment index: from waypoint ``leg`` to ``leg + 1`` (for an altitude, the waypoint).
    kind : str
        'obstacle' (closer than the clearance), 'ceiling' or 'floor'.
    value_m : float
        The leg's clearance from the obstacle, or the waypoint's altitude [m].
    obstacle : str or None
        The obstacle's building id (kind 'obstacle').
    message : str
        The violation for people: leg, ends, obstacle, by how much.

    """

    leg: int
    kind: str
    value_m: float
    obstacle: Optional[str]
    message: str


@dataclass(frozen=True)
class SafetyReport:
    """
    The outcome of :func:`check_path`.

    Attributes
    ----------
    limits : SafetyLimits
        What was checked.
    legs : int
        Segments checked.
    violations : tuple of Violation
        Every leg-obstacle pair and waypoint that breaks the limits, by leg.
    closest_m : float
        Least clearance of any leg from any obstacle [m]; inf when none is within
        ``CLEARANCE_REPORT_M``. With station ends, the take-off and landing legs do not
        count here (a station on a roof is always exactly the clearance from it); they are
        checked all the same.
    closest_leg : int
        The leg of ``closest_m`` (-1 when inf).
    closest_obstacle : str or None
        Its obstacle.

    """

    limits: SafetyLimits
    legs: int
    violations: tuple
    closest_m: float
    closest_leg: int
    closest_obstacle: Optional[str]

    @property
    def safe(self) -> bool:
        """Return whether no leg and no waypoint breaks the limits."""
        return not self.violations

    def summary(self) -> str:
        """Return one line: safe with the closest leg's margin, or the first violation."""
        if not self.safe:
            more = len(self.violations) - 1
            return ('unsafe: ' + self.violations[0].message
                    + (f' (and {more} more violation(s))' if more else ''))
        if math.isinf(self.closest_m):
            closest = f'no obstacle within {CLEARANCE_REPORT_M:g} m of any leg'
        else:
            closest = (f'closest leg {self.closest_leg} passes {self.closest_m:.2f} m from '
                       f'obstacle {self.closest_obstacle}')
        return (f'clear: {self.legs} legs keep >= {self.limits.clearance_m:g} m from every '
                f'obstacle and fly within {self.limits.min_altitude_m:g}..'
                f'{self.limits.max_altitude_m:g} m; {closest}')


def _xy_distance(points_xy: np.ndarray, cub: CuboidSet, k: np.ndarray) -> np.ndarray:
    """Return the 2D distance of points[i] from the footprint of cuboid k[i] [m]."""
    d = points_xy - cub.center_xy_m[k]
    c, s = np.cos(cub.yaw_rad[k]), np.sin(cub.yaw_rad[k])
    lx = np.abs(c * d[..., 0] + s * d[..., 1]) - cub.length_m[k] / 2.0
    ly = np.abs(-s * d[..., 0] + c * d[..., 1]) - cub.width_m[k] / 2.0
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


def _clearance(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, cub: CuboidSet,
               k: np.ndarray) -> np.ndarray:
    """
    Return min over s in [lo, hi] of d(A + s (B - A), cuboid k) for each pair [m].

    d is the distance of the module docstring, convex along a segment: ternary search.
    """
    def dist(s: np.ndarray) -> np.ndarray:
        p = a + s[:, None] * (b - a)
        dz = np.maximum(np.maximum(cub.base_m[k] - p[:, 2], p[:, 2] - cub.top_m[k]), 0.0)
        return np.maximum(_xy_distance(p[:, :2], cub, k), dz)

    lo, hi = lo.copy(), hi.copy()
    for _ in range(_STEPS):
        m1 = lo + (hi - lo) / 3.0
        m2 = hi - (hi - lo) / 3.0
        left = dist(m1) <= dist(m2)
        hi = np.where(left, m2, hi)
        lo = np.where(left, lo, m1)
    return np.minimum.reduce([dist(lo), dist(hi), dist((lo + hi) / 2.0)])


def _fmt(p: np.ndarray) -> str:
    return '(' + ', '.join(f'{v:.1f}' for v in p) + ')'


def check_path(path_xyz_m, cuboids: CuboidSet, limits: SafetyLimits,
               station_ends: bool = True) -> SafetyReport:
    """
    Check a flight path against the obstacles and the airspace.

    Parameters
    ----------
    path_xyz_m : (m, 3) float
        The path's vertices in flight order, map frame [m], m >= 2.
    cuboids
        The obstacles.
    limits
        Clearance, floor and ceiling.
    station_ends
        The first and last vertices are the station (take-off and landing): they are exempt
        from the floor, and their segments are not checked within ``clearance_m`` of them.

    Returns
    -------
    SafetyReport
        Every violation, and the closest leg.

    Raises
    ------
    InvalidInputError
        If the path is not (m >= 2, 3) finite numbers.

    """
    path = finite_array(path_xyz_m, 'path_xyz_m', (None, 3), unit='m')
    if path.shape[0] < 2:
        raise InvalidInputError(f'path_xyz_m must hold at least 2 points, got {path.shape[0]}')
    n_legs = path.shape[0] - 1
    violations = []
    tol = SAFETY_TOLERANCE_M
    airborne = np.arange(1, n_legs) if station_ends else np.arange(n_legs + 1)
    for i in airborne:
        z = path[i, 2]
        if z > limits.max_altitude_m + tol:
            violations.append(Violation(
                int(i), 'ceiling', float(z), None,
                f'waypoint {i} {_fmt(path[i])} is at {z:.2f} m, above the ceiling '
                f'{limits.max_altitude_m:g} m'))
        elif z < limits.min_altitude_m - tol:
            violations.append(Violation(
                int(i), 'floor', float(z), None,
                f'waypoint {i} {_fmt(path[i])} is at {z:.2f} m, below the floor '
                f'{limits.min_altitude_m:g} m'))
    if station_ends:
        for i in (0, n_legs):
            if path[i, 2] > limits.max_altitude_m + tol:
                violations.append(Violation(
                    i, 'ceiling', float(path[i, 2]), None,
                    f'the station (waypoint {i}) is at {path[i, 2]:.2f} m, above the ceiling '
                    f'{limits.max_altitude_m:g} m'))
    closest = (math.inf, -1, None)
    if len(cuboids):
        a, b = path[:-1], path[1:]
        # Candidate pairs: the leg's box and the cuboid's box within the report distance.
        corners = cuboids.corners_xy()
        c_lo = np.column_stack([corners.min(axis=1), cuboids.base_m])
        c_hi = np.column_stack([corners.max(axis=1), cuboids.top_m])
        pad = max(CLEARANCE_REPORT_M, limits.clearance_m)
        s_lo, s_hi = np.minimum(a, b) - pad, np.maximum(a, b) + pad
        near = np.all((s_lo[:, None, :] <= c_hi[None]) & (c_lo[None] <= s_hi[:, None, :]),
                      axis=2)
        legs, k = np.nonzero(near)
        if legs.size:
            length = np.linalg.norm(b - a, axis=1)[legs]
            lo, hi = np.zeros(legs.size), np.ones(legs.size)
            if station_ends and limits.clearance_m > 0.0:
                with np.errstate(divide='ignore', invalid='ignore'):
                    skip = np.where(length > 0.0, limits.clearance_m / length, 1.0)
                lo = np.where(legs == 0, np.minimum(skip, 1.0), lo)
                hi = np.where(legs == n_legs - 1, np.maximum(1.0 - skip, 0.0), hi)
                if n_legs == 1:
                    hi = np.maximum(hi, lo)
            d = _clearance(a[legs], b[legs], lo, hi, cuboids, k)
            inner = (np.flatnonzero((legs > 0) & (legs < n_legs - 1)) if station_ends
                     else np.arange(legs.size))
            if inner.size:
                j = int(inner[np.argmin(d[inner])])
                closest = (float(d[j]), int(legs[j]), cuboids.building_ids[k[j]])
            bad = np.flatnonzero(d < limits.clearance_m - tol)
            seen = set()
            for j in bad[np.lexsort((d[bad], legs[bad]))]:
                i = int(legs[j])
                if (i, cuboids.building_ids[k[j]]) in seen:
                    continue    # a building of several cuboids: its closest one
                seen.add((i, cuboids.building_ids[k[j]]))
                violations.append(Violation(
                    i, 'obstacle', float(d[j]), cuboids.building_ids[k[j]],
                    f'leg {i} (waypoint {i} {_fmt(path[i])} -> {i + 1} {_fmt(path[i + 1])}) '
                    f'passes {d[j]:.2f} m from obstacle {cuboids.building_ids[k[j]]} (top '
                    f'{cuboids.top_m[k[j]]:.1f} m), closer than the clearance '
                    f'{limits.clearance_m:g} m'))
    violations.sort(key=lambda v: (v.leg, v.kind != 'obstacle'))
    return SafetyReport(limits, n_legs, tuple(violations), *closest)


def check_plan(plan, cuboids: CuboidSet, limits: SafetyLimits) -> SafetyReport:
    """
    Check a :class:`core.plan.Plan`: its waypoints, in order, are the path flown.

    Raises
    ------
    InvalidInputError
        If the plan has fewer than two waypoints or a non-finite coordinate.

    """
    return check_path(np.array([w.position() for w in plan.waypoints], dtype=float).reshape(-1, 3),
                      cuboids, limits)


def require_safe(plan, obstacle_map, limits: SafetyLimits) -> SafetyReport:
    """
    Check a plan about to leave the program (a file, a mission, an upload) over its map.

    The map must be the one the plan flies over: every waypoint lies within the map's
    extent (grown by ``CLEARANCE_REPORT_M``), so a plan is not cleared against a map of
    another place.

    Parameters
    ----------
    plan
        The :class:`core.plan.Plan`.
    obstacle_map
        The :class:`core.obstacles.ObstacleMap`, in the plan's frame.
    limits
        Clearance, floor and ceiling.

    Returns
    -------
    SafetyReport
        The report of a safe plan.

    Raises
    ------
    UnsafePlanError
        If the plan breaks the limits (the message names the first leg and obstacle) or lies
        outside the map.
    InvalidInputError
        If the plan has fewer than two waypoints or a non-finite coordinate.

    """
    path = np.array([w.position() for w in plan.waypoints], dtype=float).reshape(-1, 3)
    if len(obstacle_map.cuboids):
        x0, y0, x1, y1 = obstacle_map.bounds_xy_m()
        pad = CLEARANCE_REPORT_M
        outside = np.flatnonzero((path[:, 0] < x0 - pad) | (path[:, 0] > x1 + pad)
                                 | (path[:, 1] < y0 - pad) | (path[:, 1] > y1 + pad))
        if outside.size:
            i = int(outside[0])
            raise UnsafePlanError(
                f'waypoint {i} {_fmt(path[i])} lies outside the map {obstacle_map.source!r} '
                f'(x {x0:.0f}..{x1:.0f} m, y {y0:.0f}..{y1:.0f} m): give the map the plan was '
                'made on')
    report = check_path(path, obstacle_map.cuboids, limits)
    if not report.safe:
        raise UnsafePlanError(report.summary())
    return report
