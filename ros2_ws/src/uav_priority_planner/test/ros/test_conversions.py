"""Plan <-> message conversions: plan -> Plan message (and its wire form) -> plan unchanged."""

import math

from builtin_interfaces.msg import Time
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sample_plans import dwell_tour_plan, tiny_plan
from uav_planner_msgs.msg import Plan as PlanMsg

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.ros.conversions import msg_to_plan, plan_to_msg, plan_to_path

STAMP = Time(sec=12, nanosec=5)


def over_the_wire(msg: PlanMsg) -> PlanMsg:
    """Return ``msg`` serialized as DDS carries it and read back."""
    return deserialize_message(serialize_message(msg), PlanMsg)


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
