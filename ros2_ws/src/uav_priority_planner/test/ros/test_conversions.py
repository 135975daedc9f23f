"""
Message <-> core conversions: plan and obstacle map -> message (and its wire form) -> back.

A plan comes back unchanged; a map's exact prisms bit for bit, and a bad prism is refused by
its index.
"""

import copy
import math

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sample_plans import dwell_tour_plan, tiny_plan

from uav_priority_planner.core.config import BuildingsConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.synthetic import synthetic_downtown
from uav_priority_planner.ros.conversions import (msg_to_obstacle_map, msg_to_plan,
                                                  obstacle_map_to_msg, plan_to_msg, plan_to_path)

STAMP = Time(sec=12, nanosec=5)
#: The piece the invalid-prism tests break.
BAD = 7


def over_the_wire(msg):
    """Return ``msg`` serialized as DDS carries it and read back (same type)."""
    return deserialize_message(serialize_message(msg), type(msg))


@pytest.fixture(scope='module')
def helsinki():
    """Return the embedded Helsinki map (buildings) and its message."""
    obstacle_map = load_map(default_map_path(), BuildingsConfig())
    return obstacle_map, obstacle_map_to_msg(obstacle_map, STAMP)


def assert_same_prisms(got, want):
    """Assert two PrismSets are the same bit for bit (vertices, starts, heights, ids)."""
    for name in ('vertex_xy_m', 'piece_start', 'base_m', 'top_m'):
        a, b = getattr(got, name), getattr(want, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert a.tobytes() == b.tobytes(), name
    assert got.building_ids == want.building_ids


@pytest.mark.parametrize('make', [dwell_tour_plan, tiny_plan])
def test_plan_message_round_trip_keeps_everything_but_the_stats(make):
    plan = make()
    assert plan.stats == {}
    assert msg_to_plan(plan_to_msg(plan, STAMP)) == plan
    assert msg_to_plan(over_the_wire(plan_to_msg(plan, STAMP))) == plan


def test_plan_message_carries_the_dwell():
    plan = dwell_tour_plan()
    msg = over_the_wire(plan_to_msg(plan, STAMP))
    # Hand-made tour of test_mission: a (2.4 s) then c (3 s) at P1, d and e (1.5 s) at P2.
    assert [w.dwell_s for w in msg.waypoints] == [0.0, 0.0, 0.0, 2.4, 3.0, 1.5, 0.0, 0.0]
    assert [list(w.serves) for w in msg.waypoints][3:6] == [['a', 'g'], ['c'], ['d', 'e']]
    assert {u.id: u.dwell_s for u in msg.users} == {
        'a': 2.4, 'b': 0.0, 'c': 3.0, 'd': 0.0, 'e': 1.5, 'f': 4.0, 'g': 0.0}
    back = msg_to_plan(msg)
    assert [w.dwell_s for w in back.waypoints] == [w.dwell_s for w in plan.waypoints]
    assert [u.dwell_s for u in back.users] == [u.dwell_s for u in plan.users]
    # The Path has the waypoints, one pose each (a hover is not a pose).
    assert len(plan_to_path(plan, STAMP).poses) == len(plan.waypoints)


@pytest.mark.parametrize('value', [-1.0, math.nan, math.inf])
def test_plan_message_with_a_bad_dwell_names_the_waypoint_or_user(value):
    msg = plan_to_msg(dwell_tour_plan(), STAMP)
    msg.waypoints[4].dwell_s = value
    with pytest.raises(InvalidInputError,
                       match=r'plan: waypoint 4: dwell_s must be a finite number >= 0 s'):
        msg_to_plan(msg)
    msg = plan_to_msg(dwell_tour_plan(), STAMP)
    msg.users[2].dwell_s = value
    with pytest.raises(InvalidInputError,
                       match=r"plan: user 'c': dwell_s must be a finite number >= 0 s"):
        msg_to_plan(msg)


def test_map_message_round_trip_keeps_the_prisms_bit_for_bit(helsinki):
    obstacle_map, msg = helsinki
    prisms = obstacle_map.prisms
    assert obstacle_map.buildings and len(prisms) > len(obstacle_map.cuboids) > 0
    assert len(msg.prisms) == len(prisms) and len(msg.cuboids) == len(obstacle_map.cuboids)
    p = msg.prisms[BAD]
    assert p.building_id == prisms.building_ids[BAD]
    assert len(p.x_m) == len(p.y_m) == prisms.vertex_counts()[BAD] >= 3
    back = msg_to_obstacle_map(over_the_wire(msg))
    assert_same_prisms(back.prisms, prisms)
    assert back.prisms is not back.cuboids.prisms
    # A received map published again (a relay) still carries its exact model.
    again = msg_to_obstacle_map(obstacle_map_to_msg(back, STAMP))
    assert_same_prisms(again.prisms, prisms)


def test_cuboid_only_map_sends_no_prisms_and_takes_its_cuboids_back():
    obstacle_map = synthetic_downtown()
    assert not obstacle_map.buildings
    msg = over_the_wire(obstacle_map_to_msg(obstacle_map, STAMP))
    assert len(msg.prisms) == 0 and len(msg.cuboids) == len(obstacle_map.cuboids)
    back = msg_to_obstacle_map(msg)
    assert back.prisms is back.cuboids.prisms
    want = obstacle_map.prisms
    assert len(back.prisms) == len(want) == len(obstacle_map.cuboids)
    np.testing.assert_array_equal(back.prisms.piece_start, want.piece_start)
    # The cuboids go as centre, size and quaternion: back to rounding, not bit for bit.
    np.testing.assert_allclose(back.prisms.vertex_xy_m, want.vertex_xy_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.prisms.base_m, want.base_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.prisms.top_m, want.top_m, rtol=0, atol=1e-9)
    assert back.prisms.building_ids == want.building_ids


def _set_xy(x, y):
    def change(p):
        p.x_m, p.y_m = [float(v) for v in x], [float(v) for v in y]
    return change


def _shift_first(value):
    def change(p):
        p.x_m[0] = value
    return change


def _reverse(p):
    p.x_m, p.y_m = p.x_m[::-1], p.y_m[::-1]


def _heights(base, top):
    def change(p):
        p.base_m, p.top_m = base, top
    return change


def _drop_last_y(p):
    p.y_m = p.y_m[:-1]


def _repeat_first(p):
    p.x_m, p.y_m = p.x_m + p.x_m[:1], p.y_m + p.y_m[:1]


@pytest.mark.parametrize('change, message', [
    (_drop_last_y, r'prism 7: x_m has \d+ entries but y_m has \d+'),
    (_shift_first(math.nan), r'prism 7: vertex 0 is not finite'),
    (_shift_first(math.inf), r'prism 7: vertex 0 is not finite'),
    (_set_xy([0, 1], [0, 1]), r'prism 7: a footprint needs >= 3 vertices'),
    (_set_xy([], []), r'prism 7: a footprint needs >= 3 vertices'),
    (_reverse, r'prism 7: footprint is not convex and counter-clockwise'),
    (_set_xy([0, 2, 2, 1, 1, 0], [0, 0, 1, 1, 2, 2]),
     r'prism 7: footprint is not convex and counter-clockwise'),
    (_repeat_first, r'prism 7: footprint repeats a vertex'),
    (_heights(20.0, 20.0), r'prism 7: heights must satisfy 0 <= base < top'),
    (_heights(-1.0, 20.0), r'prism 7: heights must satisfy 0 <= base < top'),
    (_heights(0.0, math.nan), r'prism 7: heights must satisfy 0 <= base < top'),
    (_heights(0.0, 1001.0), r'prism 7: heights must satisfy 0 <= base < top'),
], ids=['xy-lengths', 'nan-vertex', 'inf-vertex', 'two-vertices', 'no-vertex', 'clockwise',
        'l-shape', 'repeated-vertex', 'flat', 'below-ground', 'nan-top', 'too-tall'])
def test_map_message_with_a_bad_prism_is_refused_by_its_index(helsinki, change, message):
    msg = copy.deepcopy(helsinki[1])
    change(msg.prisms[BAD])
    with pytest.raises(InvalidInputError, match=message):
        msg_to_obstacle_map(msg)
