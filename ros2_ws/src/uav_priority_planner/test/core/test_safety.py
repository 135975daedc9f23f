"""
The clearance check (core/safety.py) against hand-computed cases and an independent construction.

The reference of the random tests builds the forbidden solid itself: a cuboid grown by the
clearance c horizontally (shapely's distance to the footprint polygon) and vertically (the
slab base - c < z < top + c). A segment breaks the clearance iff its part inside the slab
comes closer than c, in 2D, to the footprint (GEOS' segment-polygon distance). The check
under test minimizes max(d_xy, d_z) along the segment by ternary search instead.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.optimize import minimize_scalar
import shapely

from uav_priority_planner.core.errors import UnsafePlanError
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.obstacles import CuboidSet, ObstacleMap
from uav_priority_planner.core.plan import Waypoint
from uav_priority_planner.core.safety import check_path, require_safe, SafetyLimits

LIMITS = SafetyLimits(5.0, 10.0, 120.0)


def boxes(*rows):
    """Return cuboids of rows (cx, cy, length, width, yaw, base, top), ids b0, b1, ..."""
    r = np.array(rows, dtype=float).reshape(-1, 7)
    return CuboidSet(r[:, :2], r[:, 2], r[:, 3], r[:, 4], r[:, 5], r[:, 6],
                     tuple(f'b{i}' for i in range(len(r))))


def airborne(*points):
    """Return a path checked without station ends."""
    return np.array(points, dtype=float)


def test_over_a_roof_the_clearance_is_the_height_above_it():
    cub = boxes((0, 0, 10, 10, 0, 0, 50))
    report = check_path(airborne((-50, 0, 60), (50, 0, 60)), cub, LIMITS, station_ends=False)
    assert report.safe
    assert report.closest_m == pytest.approx(10.0, abs=1e-9)
    assert report.closest_leg == 0 and report.closest_obstacle == 'b0'
    tight = SafetyLimits(12.0, 10.0, 120.0)
    bad = check_path(airborne((-50, 0, 60), (50, 0, 60)), cub, tight, station_ends=False)
    assert not bad.safe
    (v,) = bad.violations
    assert (v.leg, v.kind, v.obstacle) == (0, 'obstacle', 'b0')
    assert v.value_m == pytest.approx(10.0, abs=1e-9)
    assert 'leg 0' in v.message and 'b0' in v.message


def test_beside_a_wall_and_past_a_corner():
    cub = boxes((0, 0, 10, 10, 0, 0, 50))
    # Along the east wall (x = 5) at 7 m, below the roof: 7 m.
    side = check_path(airborne((12, -40, 30), (12, 40, 30)), cub, LIMITS, station_ends=False)
    assert side.safe and side.closest_m == pytest.approx(7.0, abs=1e-9)
    # Past the corner (5, 5) on the line x + y = 14: distance (14 - 10) / sqrt(2).
    corner = check_path(airborne((24, -10, 30), (-10, 24, 30)), cub, LIMITS, station_ends=False)
    assert not corner.safe    # 4 / sqrt(2) = 2.83 m < 5 m
    assert corner.closest_m == pytest.approx(4.0 / math.sqrt(2.0), abs=1e-9)
    # Above the roof and beside it: max(horizontal 3, vertical 4) = 4 m.
    both = check_path(airborne((8, -40, 54), (8, 40, 54)), cub, LIMITS, station_ends=False)
    assert both.closest_m == pytest.approx(4.0, abs=1e-9)
    assert not both.safe


def test_a_rotated_box_is_measured_in_its_own_axes():
    # A 20 x 4 box turned by 45 degrees: its long axis is the diagonal y = x.
    cub = boxes((0, 0, 20, 4, math.pi / 4, 0, 80))
    # The line y = -x passes through the centre: 0 m; the line y = x + 10 runs parallel to the
    # long side at 10 / sqrt(2) - 2 from it.
    across = check_path(airborne((30, -30, 50), (-30, 30, 50)), cub, LIMITS, station_ends=False)
    assert across.closest_m == pytest.approx(0.0, abs=1e-9)
    along = check_path(airborne((-8, 2, 50), (2, 12, 50)), cub, LIMITS, station_ends=False)
    assert along.closest_m == pytest.approx(10.0 / math.sqrt(2.0) - 2.0, abs=1e-9)


def test_the_station_pad_is_exempt_and_the_rest_of_the_climb_is_not():
    roof = boxes((0, 0, 20, 20, 0, 0, 30))
    up = [(0, 0, 30), (0, 0, 100), (60, 0, 100), (0, 0, 100), (0, 0, 30)]
    assert check_path(up, roof, LIMITS).safe                       # from its own roof
    tower = boxes((6.5, 0, 4, 4, 0, 0, 200))                       # its face 4.5 m away
    up = [(0, 0, 0), (0, 0, 100), (-60, 0, 100), (0, 0, 100), (0, 0, 0)]
    report = check_path(up, tower, LIMITS)
    assert [(v.leg, v.obstacle) for v in report.violations] == [(i, 'b0') for i in range(4)]
    assert all(v.value_m == pytest.approx(4.5, abs=1e-9) for v in report.violations)


def test_floor_and_ceiling_name_the_waypoint():
    path = [(0, 0, 0), (0, 0, 100), (50, 0, 130), (80, 0, 5), (0, 0, 100), (0, 0, 0)]
    report = check_path(path, CuboidSet.empty(), LIMITS)
    kinds = [(v.leg, v.kind) for v in report.violations]
    assert kinds == [(2, 'ceiling'), (3, 'floor')]
    assert 'waypoint 2' in report.violations[0].message
    assert '120' in report.violations[0].message
    assert report.summary().startswith('unsafe: waypoint 2')
    # The station itself may be on the ground (below the floor), not above the ceiling.
    assert check_path([(0, 0, 0), (0, 0, 50), (0, 0, 0)], CuboidSet.empty(), LIMITS).safe
    high = check_path([(0, 0, 130), (0, 0, 110), (0, 0, 130)], CuboidSet.empty(), LIMITS)
    assert [v.kind for v in high.violations] == ['ceiling', 'ceiling']


def test_bad_paths_are_named():
    with pytest.raises(ValueError, match='path_xyz_m'):
        check_path([(0, 0, math.nan), (1, 1, 1)], CuboidSet.empty(), LIMITS)
    with pytest.raises(ValueError, match='at least 2'):
        check_path([(0, 0, 1)], CuboidSet.empty(), LIMITS)
    with pytest.raises(ValueError, match='min_altitude_m'):
        SafetyLimits(5.0, 130.0, 120.0)


class _Plan:
    """The two fields require_safe reads."""

    def __init__(self, points):
        self.waypoints = tuple(Waypoint(*p, float(i)) for i, p in enumerate(points))


def test_require_safe_refuses_unsafe_plans_and_plans_of_another_place():
    omap = ObstacleMap(GeodeticOrigin(60.0, 25.0, 0.0), boxes((100, 0, 20, 20, 0, 0, 90)),
                       'test')
    ok = _Plan([(0, 0, 0), (0, 0, 100), (200, 0, 100), (0, 0, 100), (0, 0, 0)])
    assert require_safe(ok, omap, LIMITS).safe
    through = _Plan([(0, 0, 0), (0, 0, 80), (200, 0, 80), (0, 0, 80), (0, 0, 0)])
    with pytest.raises(UnsafePlanError, match=r'leg 1 .* obstacle b0'):
        require_safe(through, omap, LIMITS)
    far = _Plan([(0, 0, 0), (0, 0, 100), (5000, 0, 100), (0, 0, 100), (0, 0, 0)])
    with pytest.raises(UnsafePlanError, match='waypoint 2 .* outside the map'):
        require_safe(far, omap, LIMITS)


# -- Random cities and paths against the independent construction ---------------------------

def _reference_violates(a, b, cub: CuboidSet, k: int, c: float) -> bool:
    """Whether segment a-b comes closer than c to cuboid k (grown solid, shapely)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    lo_z, hi_z = cub.base_m[k] - c, cub.top_m[k] + c
    dz = b[2] - a[2]
    if abs(dz) < 1e-12:
        if not lo_z < a[2] < hi_z:
            return False
        s0, s1 = 0.0, 1.0
    else:
        t0, t1 = sorted(((lo_z - a[2]) / dz, (hi_z - a[2]) / dz))
        s0, s1 = max(t0, 0.0), min(t1, 1.0)
        if s0 >= s1:
            return False
    p, q = a + s0 * (b - a), a + s1 * (b - a)
    piece = (shapely.Point(p[:2]) if np.allclose(p[:2], q[:2])
             else shapely.LineString([p[:2], q[:2]]))
    return piece.distance(cub.footprints()[k]) < c


def _reference_clearance(a, b, cub: CuboidSet, k: int) -> float:
    """Return min over the segment of max(d_xy, d_z): bounded Brent on the convex function."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    foot = cub.footprints()[k]

    def f(s):
        p = a + s * (b - a)
        dz = max(cub.base_m[k] - p[2], p[2] - cub.top_m[k], 0.0)
        return max(foot.distance(shapely.Point(p[:2])), dz)

    res = minimize_scalar(f, bounds=(0.0, 1.0), method='bounded', options={'xatol': 1e-10})
    return min(res.fun, f(0.0), f(1.0))


_coord = st.floats(-60.0, 60.0)
_box = st.tuples(_coord, _coord, st.floats(2.0, 30.0), st.floats(2.0, 30.0),
                 st.floats(-math.pi, math.pi), st.floats(0.0, 20.0), st.floats(25.0, 90.0))
_point = st.tuples(_coord, _coord, st.floats(10.0, 110.0))


@settings(max_examples=120, deadline=None)
@given(st.lists(_box, min_size=1, max_size=6), st.lists(_point, min_size=2, max_size=6),
       st.floats(0.5, 12.0))
def test_random_cities_agree_with_the_grown_solid(rows, points, clearance):
    cub = boxes(*rows)
    limits = SafetyLimits(clearance, 0.0, 1000.0)
    report = check_path(points, cub, limits, station_ends=False)
    got = {(v.leg, v.obstacle) for v in report.violations if v.kind == 'obstacle'}
    for leg, (a, b) in enumerate(zip(points[:-1], points[1:])):
        for k in range(len(cub)):
            # Cases within 1e-4 m of the clearance are rounding, not geometry: skipped.
            near = [_reference_violates(a, b, cub, k, clearance + e) for e in (-1e-4, 1e-4)]
            if near[0] != near[1]:
                continue
            name = cub.building_ids[k]
            assert ((leg, name) in got) == near[0], (leg, name)


@settings(max_examples=60, deadline=None)
@given(st.lists(_box, min_size=1, max_size=4), st.lists(_point, min_size=2, max_size=4))
def test_random_cities_closest_clearance_matches_brent(rows, points):
    cub = boxes(*rows)
    report = check_path(points, cub, LIMITS, station_ends=False)
    want = min(_reference_clearance(a, b, cub, k)
               for a, b in zip(points[:-1], points[1:]) for k in range(len(cub)))
    assert report.closest_m == pytest.approx(want, abs=1e-5)
