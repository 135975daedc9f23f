"""The planner's action answers every failure with an error code and a message."""

import dataclasses
import re
import threading
import time

from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Time
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from ros_domains import next_domain_id
from uav_planner_msgs.action import FlyMission, PlanMission, UploadMission
from uav_planner_msgs.msg import GroundUserArray, Plan as PlanMsg

from uav_priority_planner.core import planning
from uav_priority_planner.core.config import Config, LinkConfig, load_config
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.maps.cuboid_json import write_cuboid_json
from uav_priority_planner.core.obstacles import CuboidSet, ObstacleMap
from uav_priority_planner.core.plan import Plan, PlannedUser, Waypoint
from uav_priority_planner.core.users import GroundUser
from uav_priority_planner.mavlink.sim_vehicle import free_udp_port
from uav_priority_planner.ros.client import PlannerClient
from uav_priority_planner.ros.conversions import plan_to_msg, users_to_msg
from uav_priority_planner.ros.map_server import MapServer
from uav_priority_planner.ros.mavlink_bridge import MavlinkBridge
from uav_priority_planner.ros.planner import Planner
from uav_priority_planner.ros.qos import LATCHED
from uav_priority_planner.ros.user_registry import UserRegistry

pytestmark = pytest.mark.ros


@pytest.fixture
def nodes():
    """Start the given nodes on their own domain; yield (start, client)."""
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    executor = MultiThreadedExecutor(context=context)
    started = []

    def start(*factories):
        for factory in factories:
            node = factory(context=context)
            started.append(node)
            executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        return PlannerClient(context, 'error_client')

    yield start
    executor.shutdown(timeout_sec=5.0)
    for node in started:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def _plan(client, method=''):
    client.wait_for_services(names=['plan_mission'])
    _, result = client.plan(method=method, timeout_s=60.0)
    client.destroy()
    return result


def test_no_map(nodes):
    result = _plan(nodes(lambda context: Planner(Config(), context=context)))
    assert result.error_code == PlanMission.Result.ERROR_NO_MAP
    assert 'no obstacle map' in result.error_msg


def test_no_users(nodes):
    result = _plan(nodes(lambda context: MapServer(Config(), context=context),
                         lambda context: Planner(Config(), context=context)))
    assert result.error_code == PlanMission.Result.ERROR_NO_USERS


def test_unknown_method(nodes):
    client = nodes(lambda context: MapServer(Config(), context=context),
                   lambda context: UserRegistry(context=context),
                   lambda context: Planner(Config(), context=context))
    client.wait_for_services(names=['register_users'])
    client.register([GroundUser('a', 0.0, 0.0, 0.0, 0.5)])
    client.wait_for_users(1)
    result = _plan(client, method='magic')
    assert result.error_code == PlanMission.Result.ERROR_INVALID_INPUT
    assert 'method must be one of' in result.error_msg and "'magic'" in result.error_msg


def test_a_second_user_with_the_same_id_on_the_users_topic_is_ignored(nodes):
    # Ids are checked where users enter; the planner's users topic is such an entry (the
    # registry publishes unique ids, but anything may publish there).
    client = nodes(lambda context: MapServer(Config(), context=context),
                   lambda context: Planner(Config(), context=context))
    users = [GroundUser('a', 0.0, 0.0, 0.0, 0.5), GroundUser('a', 40.0, 0.0, 0.0, 0.9),
             GroundUser('b', 20.0, 0.0, 0.0, 0.3)]
    pub = client.node.create_publisher(GroundUserArray, 'users', LATCHED)
    pub.publish(users_to_msg(users, client.node.get_clock().now().to_msg()))
    result = _plan(client)
    assert result.plan.waypoints, result.error_msg
    planned = {u.id: u.position.x for u in result.plan.users}
    assert planned == {'a': 0.0, 'b': 20.0}


# -- The clearance check in the nodes ---------------------------------------------------------

def _tower_map(tmp_path) -> str:
    """Write a map: a 300 m tower between the station (origin) and x = 400; two kerbs."""
    cub = CuboidSet(np.array([(200.0, 0.0), (-100.0, -100.0), (500.0, 300.0)]),
                    np.array([40.0, 2.0, 2.0]), np.array([40.0, 2.0, 2.0]), np.zeros(3),
                    np.zeros(3), np.array([300.0, 1.0, 1.0]), ('tower', 'kerb/0', 'kerb/1'))
    return str(write_cuboid_json(ObstacleMap(GeodeticOrigin(47.0, 8.0, 0.0), cub, 'tower'),
                                 tmp_path / 'tower.cuboids.json'))


def test_a_plan_that_fails_the_check_is_refused_and_not_published(nodes, tmp_path,
                                                                  monkeypatch):
    # A planner fault, simulated: the plan gets a waypoint inside the tower. The independent
    # check at the end of plan_mission must refuse it whatever happened before.
    real_build_plan = planning.build_plan

    def faulty(*args, **kwargs):
        plan = real_build_plan(*args, **kwargs)
        wps = list(plan.waypoints)
        inside = Waypoint(200.0, 0.0, wps[1].z_m, wps[1].t_s + 1.0)
        return dataclasses.replace(plan, waypoints=tuple(wps[:2] + [inside] + wps[2:]))

    monkeypatch.setattr(planning, 'build_plan', faulty)
    config = load_config(None, {'station.x_m': 0.0, 'station.y_m': 0.0,
                                'planner.time_limit_s': 5.0})
    map_file = _tower_map(tmp_path)
    client = nodes(lambda context: MapServer(config, map_file, context=context),
                   lambda context: UserRegistry(context=context),
                   lambda context: Planner(config, context=context))
    plans = []
    client.node.create_subscription(PlanMsg, 'plan', plans.append, LATCHED)
    client.wait_for_services(names=['register_users'])
    client.register([GroundUser('far', 400.0, 0.0, 0.0, 0.9)])
    client.wait_for_users(1)
    result = _plan(client)
    assert result.error_code == PlanMission.Result.ERROR_UNSAFE_PLAN
    assert re.search(r'leg 1 .* obstacle tower', result.error_msg), result.error_msg
    assert not result.plan.waypoints and not plans


def _unsafe_plan_msg():
    """Return a plan flying at 80 m straight through the tower of :func:`_tower_map`."""
    wps = [Waypoint(0.0, 0.0, 0.0, 0.0), Waypoint(0.0, 0.0, 80.0, 16.0),
           Waypoint(400.0, 0.0, 80.0, 96.0, ('far',)), Waypoint(0.0, 0.0, 80.0, 176.0),
           Waypoint(0.0, 0.0, 0.0, 192.0)]
    user = PlannedUser('far', 0.9, (400.0, 0.0, 0.0), 300.0, True, 96.0, (400.0, 0.0, 80.0))
    plan = Plan(GeodeticOrigin(47.0, 8.0, 0.0), 80.0, 5.0, 2100.0, 2.0, (0.0, 0.0, 0.0),
                LinkConfig(), tuple(wps), (user,), 86.4, 192.0, True)
    return plan_to_msg(plan, Time())


def test_the_bridge_refuses_an_unsafe_plan_and_a_plan_it_cannot_check(nodes, tmp_path):
    map_file = _tower_map(tmp_path)
    url = f'udpout:127.0.0.1:{free_udp_port()}'
    client = nodes(lambda context: MavlinkBridge(url, context=context))
    publisher = client.node.create_publisher(PlanMsg, 'plan', LATCHED)
    publisher.publish(_unsafe_plan_msg())
    client.wait_for_services(names=['upload_mission'])
    time.sleep(0.5)
    result = client.upload(timeout_s=2.0)
    assert result.error_code == UploadMission.Result.ERROR_NO_MAP and not result.success
    # With the map: refused by the bridge's own check, before any link is opened.
    map_server = MapServer(Config(), map_file, context=client.node.context)
    client.executor.add_node(map_server)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        result = client.upload(timeout_s=2.0)
        if result.error_code != UploadMission.Result.ERROR_NO_MAP:
            break
        time.sleep(0.2)
    map_server.destroy_node()
    assert result.error_code == UploadMission.Result.ERROR_UNSAFE_PLAN and not result.success
    assert 'leg 1 ' in result.error_msg and 'obstacle tower' in result.error_msg
    assert result.items_sent == 0


def test_fly_mission_needs_a_plan_and_a_vehicle_within_its_bound(nodes):
    url = f'udpout:127.0.0.1:{free_udp_port()}'
    client = nodes(lambda context: MavlinkBridge(url, context=context))
    client.wait_for_services(names=['fly_mission'])
    status, result = client.fly(timeout_s=2.0, wait_s=20.0)
    assert result.error_code == FlyMission.Result.ERROR_INVALID_INPUT and not result.success
    assert result.error_msg == 'no plan received yet' and status == GoalStatus.STATUS_ABORTED
    publisher = client.node.create_publisher(PlanMsg, 'plan', LATCHED)
    publisher.publish(_unsafe_plan_msg())
    time.sleep(0.5)
    # Nobody listens at the URL: no heartbeat within the bridge's heartbeat_timeout_s (3 s).
    t0 = time.monotonic()
    status, result = client.fly(timeout_s=5.0, wait_s=30.0)
    assert result.error_code == FlyMission.Result.ERROR_NO_VEHICLE, result.error_msg
    assert not result.success and result.track_samples == 0 and not result.landed
    assert 'heartbeat' in result.error_msg and time.monotonic() - t0 < 15.0
    _, bad = client.fly(profile='apm', wait_s=20.0)
    assert bad.error_code == FlyMission.Result.ERROR_INVALID_INPUT and 'apm' in bad.error_msg
