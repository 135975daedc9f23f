"""
The travel models: straight legs, and transit among the buildings over flight levels.

Truth: hand-computed detours and climbs, the polyline each leg flies (its length must be the
leg's, and the independent clearance check must clear it), and a brute force over the
levels with the planar visibility graph.
"""

import math

import numpy as np
import pytest
import shapely

from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.optimize.travel import (StraightLineTravel, TransitTravel,
                                                       travel_model)
from uav_priority_planner.core.safety import check_path, SafetyLimits
from uav_priority_planner.core.transit import flight_levels, keep_out, service_levels

CLEAR = 5.0
#: The grown footprint's half side over the footprint's: clearance and the 1 cm margin.
GROW = CLEAR + 0.01


def boxes(*rows):
    """Return cuboids of rows (cx, cy, length, width, top), axis-aligned on the ground."""
    r = np.array(rows, dtype=float).reshape(-1, 5)
    n = len(r)
    return CuboidSet(r[:, :2], r[:, 2], r[:, 3], np.zeros(n), np.zeros(n), r[:, 4],
                     tuple(f'b{i}' for i in range(n)))


def polyline_length(path, speed=5.0, climb=5.0):
    """Return the flight-time length of a polyline: horizontal + vertical x speed / climb."""
    d = np.diff(path, axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum() + np.abs(d[:, 2]).sum() * speed / climb)


def test_no_obstacle_near_the_altitude_gives_straight_legs():
    low = boxes((0, 0, 20, 20, 40))
    assert isinstance(travel_model(low, (60.0,), 5.0, 5.0, CLEAR), StraightLineTravel)
    assert isinstance(travel_model(low, (44.0,), 5.0, 5.0, CLEAR), TransitTravel)


def test_a_tower_in_the_way_is_flown_around_by_its_grown_corners():
    tower = boxes((0, 0, 20, 20, 300))
    travel = TransitTravel(tower, (100.0,), 5.0, 5.0, CLEAR)
    a, b = np.array([-50.0, 0.0, 100.0]), np.array([50.0, 0.0, 100.0])
    # By hand: to the grown corner (-h, h), along the grown side to (h, h), down to b.
    h = 10.0 + GROW
    want = 2.0 * math.hypot(50.0 - h, h) + 2.0 * h
    assert travel.leg_m(a, b) == pytest.approx(want, rel=1e-9)
    path = travel.path_m(a, b)
    assert polyline_length(path) == pytest.approx(want, rel=1e-9)
    assert len(path) == 4 and np.all(path[:, 2] == 100.0)
    report = check_path(path, tower, SafetyLimits(CLEAR, 10.0, 120.0), station_ends=False)
    assert report.safe and report.closest_m == pytest.approx(GROW, abs=1e-6)
    # A free line stays straight; a point inside the grown footprint has no leg.
    c = np.array([-50.0, 40.0, 100.0])
    assert travel.leg_m(a, c) == pytest.approx(40.0)
    assert np.isinf(travel.leg_m(a, np.array([12.0, 0.0, 100.0])))


def test_a_low_block_is_flown_over_when_that_is_faster():
    # A 400 m long block 60 m high between two points at 50 m: around it is far longer than
    # climbing to the next level (70 m) and back.
    block = boxes((0, 0, 20, 400, 60))
    levels = flight_levels(50.0, 120.0, 3)
    assert levels == (50.0, 85.0, 120.0)
    travel = TransitTravel(block, levels, 5.0, 2.5, CLEAR)
    a, b = np.array([-40.0, 0.0, 50.0]), np.array([40.0, 0.0, 50.0])
    # Over at 85 m: 80 m across + 2 x 35 m of climb at half the speed (x 2).
    assert travel.leg_m(a, b) == pytest.approx(80.0 + 2.0 * 35.0 * 2.0, rel=1e-9)
    path = travel.path_m(a, b)
    assert [tuple(p) for p in path] == [(-40.0, 0.0, 50.0), (-40.0, 0.0, 85.0),
                                        (40.0, 0.0, 85.0), (40.0, 0.0, 50.0)]
    assert polyline_length(path, 5.0, 2.5) == pytest.approx(travel.leg_m(a, b), rel=1e-12)
    assert check_path(path, block, SafetyLimits(CLEAR, 10.0, 120.0), station_ends=False).safe
    # Around it at 50 m: 2 x hypot(40 - g', 200 + g') + 2 g' with g' = 10 + GROW.
    flat = TransitTravel(block, (50.0,), 5.0, 2.5, CLEAR)
    g = 10.0 + GROW
    around = 2.0 * math.hypot(40.0 - g, 200.0 + GROW) + 2.0 * g
    assert flat.leg_m(a, b) == pytest.approx(around, rel=1e-9)
    assert travel.leg_m(a, b) < around


def test_matrices_are_the_legs_and_the_best_level_by_brute_force():
    rng = np.random.default_rng(4)
    n = 12
    cub = CuboidSet(rng.uniform(-150, 150, (n, 2)), rng.uniform(10, 40, n),
                    rng.uniform(10, 40, n), rng.uniform(-1, 1, n), np.zeros(n),
                    rng.uniform(40, 200, n))
    levels = (60.0, 90.0, 120.0)
    travel = TransitTravel(cub, levels, 5.0, 4.0, CLEAR)
    free = keep_out(cub, 60.0, CLEAR)
    pts = []
    while len(pts) < 8:
        x, y = rng.uniform(-160, 160, 2)
        if not free.intersects(shapely.Point(x, y)):
            pts.append((x, y, 60.0))
    pts = np.array(pts)
    m = travel.matrix_m(pts)
    for i in range(len(pts)):
        for j in range(len(pts)):
            assert m[i, j] == pytest.approx(float(travel.leg_m(pts[i], pts[j])), rel=1e-12)
            # Brute force: every level open to both columns, its planar distance + climbs.
            best = math.inf
            for k, h in enumerate(levels):
                single = TransitTravel(cub, (60.0,) if k == 0 else (60.0, h), 5.0, 4.0, CLEAR)
                best = min(best, float(single.leg_m(pts[i], pts[j])))
            assert m[i, j] == pytest.approx(best, rel=1e-9)
            if i != j and math.isfinite(m[i, j]):
                path = travel.path_m(pts[i], pts[j])
                assert polyline_length(path, 5.0, 4.0) == pytest.approx(m[i, j], rel=1e-9)
                assert check_path(path, cub, SafetyLimits(CLEAR, 10.0, 120.0),
                                  station_ends=False).safe
    times = travel.times_s(pts[0], pts[1:])
    assert times[0, 1:] == pytest.approx(m[0, 1:] / 5.0)


def test_levels_and_points_are_checked():
    with pytest.raises(ValueError, match='above the ceiling'):
        flight_levels(130.0, 120.0, 3)
    assert flight_levels(120.0, 120.0, 3) == (120.0,)
    travel = TransitTravel(boxes((0, 0, 20, 20, 300)), (100.0,), 5.0, 5.0, CLEAR)
    with pytest.raises(ValueError, match='flight level'):
        travel.leg_m(np.array([0.0, 50.0, 90.0]), np.array([0.0, -50.0, 100.0]))


def test_automatic_service_levels_clear_every_roof_under_the_ceiling():
    city = boxes((0, 0, 10, 10, 40), (50, 0, 10, 10, 100), (100, 0, 10, 10, 300))
    # The tallest roof under the ceiling's band is 100 m: 100 + 5 + 0.01 + 0.01.
    assert service_levels(city, 120.0, 10.0, CLEAR, 2) == pytest.approx((105.02, 120.0))
    assert service_levels(city, 120.0, 10.0, CLEAR, 3) == pytest.approx((105.02, 112.51, 120.0))
    assert service_levels(city, 120.0, 10.0, CLEAR, 1) == (120.0,)
    # A roof at 112 m leaves less than 10 m below the ceiling: the ceiling alone.
    assert service_levels(boxes((0, 0, 10, 10, 112)), 120.0, 10.0, CLEAR, 2) == (120.0,)
    # Only towers: down to the floor.
    assert service_levels(boxes((0, 0, 10, 10, 300)), 120.0, 30.0, CLEAR, 2) == (30.0, 120.0)


def test_points_at_different_levels_climb_or_descend_at_their_ends():
    tower = boxes((0, 0, 20, 20, 300))
    travel = TransitTravel(tower, (60.0, 120.0), 5.0, 5.0, CLEAR)
    a, b = np.array([-50.0, 0.0, 60.0]), np.array([-50.0, 40.0, 120.0])
    assert travel.leg_m(a, b) == pytest.approx(40.0 + 60.0)
    path = travel.path_m(a, b)
    assert polyline_length(path) == pytest.approx(100.0)
    assert check_path(path, tower, SafetyLimits(CLEAR, 10.0, 120.0), station_ends=False).safe
    with pytest.raises(ValueError, match='flight level'):
        travel.leg_m(a, np.array([0.0, 50.0, 90.0]))
