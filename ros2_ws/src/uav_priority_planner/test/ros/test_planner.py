"""The planner's action answers every failure with an error code and a message."""

import threading

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from ros_domains import next_domain_id
from uav_planner_msgs.action import PlanMission
from uav_planner_msgs.msg import GroundUserArray

from uav_priority_planner.core.config import Config
from uav_priority_planner.core.users import GroundUser
from uav_priority_planner.ros.client import PlannerClient
from uav_priority_planner.ros.conversions import users_to_msg
from uav_priority_planner.ros.map_server import MapServer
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
