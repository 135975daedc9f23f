"""
The main job through ROS, end to end: the four nodes, a MAVSDK vehicle, and a rosbag2 bag.

One graph (in this process, its own context and ROS domain) serves all tests here. The
flow registers users, asks for a plan, uploads it; the vehicle's received items are compared
with what the bridge builds from the plan, and the recorded bag with what was published.
"""

import dataclasses
import json
import math
import pathlib
import time

from action_msgs.msg import GoalStatus
from bag_recorder import BagRecorder
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Path
from plan_oracle import check_plan
import pytest
from rclpy.parameter import Parameter
from ros_domains import next_domain_id
from rosbags.rosbag2 import Reader
from uav_planner_msgs.action import PlanMission, UploadMission
from uav_planner_msgs.msg import (GroundUser as GroundUserMsg, GroundUserArray, MissionProgress,
                                  ObstacleMap, Plan)
from uav_planner_msgs.srv import RegisterUsers

from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.mission import (items_from_dicts, MAV_CMD_NAV_WAYPOINT,
                                               mission_items_from_plan)
from uav_priority_planner.core.scenario import random_users, roof_station_xy
from uav_priority_planner.mavlink.sim_vehicle import free_udp_port, VehicleProcess
from uav_priority_planner.ros.bringup import graph_session
from uav_priority_planner.ros.conversions import msg_to_plan, user_msg_to_core
from uav_priority_planner.ros.qos import DIAGNOSTICS, EVENTS, LATCHED
from visualization_msgs.msg import Marker, MarkerArray

pytestmark = pytest.mark.ros

N_USERS = 6
DWELL_S = (0.0, 4.5, 0.0, 0.0, 2.0, 0.0)


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    """Start vehicle, graph, client and recorder; run the flow once; yield what happened."""
    tmp = tmp_path_factory.mktemp('graph')
    map_path = str(default_map_path())
    base = load_config(None, {'planner.iterations': 30})
    obstacle_map = load_map(map_path, base.buildings)
    # Two users need a service time: it must reach the plan and the vehicle's holds.
    users = [dataclasses.replace(u, dwell_s=d) for u, d in
             zip(random_users(obstacle_map, N_USERS, seed=3), DWELL_S)]
    sx, sy = roof_station_xy(obstacle_map)
    config = load_config(None, {'planner.iterations': 30, 'station.x_m': sx, 'station.y_m': sy})
    received = tmp / 'received.json'
    # The vehicle "flies" the mission: one item every 0.2 s after it holds it.
    vehicle = VehicleProcess(received, duration_s=120.0, fly_period_s=0.2,
                             start_timeout_s=None)
    recorder = None
    try:
        with graph_session(config, map_path, vehicle.url, next_domain_id(),
                           'test_client') as (graph, client):
            recorder = BagRecorder(client.node, tmp / 'bag', {
                'obstacles': (ObstacleMap, LATCHED), 'users': (GroundUserArray, LATCHED),
                'plan': (Plan, LATCHED), 'path': (Path, LATCHED),
                'markers': (MarkerArray, LATCHED),
                'mission_progress': (MissionProgress, EVENTS)})
            progress = []
            client.node.create_subscription(MissionProgress, 'mission_progress',
                                            progress.append, EVENTS)
            bridge = next(n for n in graph.nodes if n.get_name() == 'mavlink_bridge')
            bridge.set_parameters([Parameter('follow_progress_s', value=30.0)])
            client.wait_for_services()
            reply = client.register(users)
            client.wait_for_users(N_USERS)
            feedback = []
            status, result = client.plan(on_feedback=feedback.append)
            upload_feedback = []
            upload = client.upload(on_feedback=upload_feedback.append)
            n_items = len(mission_items_from_plan(msg_to_plan(result.plan)))
            # Follow the flight until the last item is reached (bounded).
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline and not any(
                    p.event == MissionProgress.EVENT_REACHED and p.seq == n_items - 1
                    for p in progress):
                client.executor.spin_once(timeout_sec=0.1)
            bridge.set_parameters([Parameter('follow_progress_s', value=0.0)])
            vehicle.proc.wait(timeout=15.0)
            # Let the recorder take the latched plan and path before the bag is closed.
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and min(recorder.counts.values()) == 0:
                client.executor.spin_once(timeout_sec=0.1)
            recorder.close()
            yield {'obstacle_map': obstacle_map, 'users': users, 'reply': reply,
                   'status': status, 'result': result, 'upload': upload, 'feedback': feedback,
                   'upload_feedback': upload_feedback, 'progress': progress,
                   'received': received, 'client': client, 'graph': graph,
                   'recorder': recorder, 'bag': tmp / 'bag'}
    finally:
        if recorder is not None:
            recorder.close()
        vehicle.stop()


def test_plan_is_made_valid_and_streamed(world):
    assert world['reply'].accepted == N_USERS and world['reply'].error_code == 0
    result = world['result']
    assert result.error_code == 0, result.error_msg
    plan = msg_to_plan(result.plan)
    assert len(plan.users) == N_USERS and all(u.served for u in plan.users)
    # Line of sight is checked against the exact model the planner received (the prisms): the
    # cuboids are a cover, larger than the buildings, and would block sight the map allows.
    check_plan(plan, world['obstacle_map'].prisms, world['users'])
    stages = [fb.stage for fb in world['feedback']]
    assert 'service_areas' in stages and stages[-1] == 'optimizing'
    assert world['feedback'][-1].iteration == world['feedback'][-1].iterations_total == 30


def test_vehicle_received_exactly_the_items_the_bridge_sent(world):
    upload = world['upload']
    assert upload.success, upload.error_msg
    sent = mission_items_from_plan(msg_to_plan(world['result'].plan))
    record = json.loads(pathlib.Path(world['received']).read_text())
    (mission,) = record['missions']
    assert mission['result'] == 'SUCCESS'
    got = items_from_dicts(mission['items'])
    assert upload.items_sent == len(sent) == len(got)
    assert all(a.same_as(b) for a, b in zip(sent, got))
    assert 'verified' in upload.error_msg
    # The service times travelled registry -> planner -> bridge -> vehicle as holds (PX4).
    holds = sorted(it.param1 for it in got
                   if it.command == MAV_CMD_NAV_WAYPOINT and it.param1 > 0.0)
    assert holds == sorted(d for d in DWELL_S if d > 0.0)


def test_upload_feedback_counts_the_items_and_progress_follows_the_flight(world):
    n = len(mission_items_from_plan(msg_to_plan(world['result'].plan)))
    fb = world['upload_feedback']
    uploading = [f.items_done for f in fb if f.stage == 'uploading']
    verifying = [f.items_done for f in fb if f.stage == 'verifying']
    assert fb[0].stage == 'connecting' and uploading[-1] == n and verifying[-1] == n
    assert uploading == sorted(uploading) and all(f.items_total == n for f in fb[1:])
    # The vehicle reached every item in order, and the bridge republished that.
    reached = [p.seq for p in world['progress'] if p.event == MissionProgress.EVENT_REACHED]
    assert reached == list(range(n))
    assert all(p.items_total == n for p in world['progress'])


def test_bag_holds_what_was_published(world):
    store = world['recorder'].typestore
    with Reader(world['bag']) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {'obstacles': 'uav_planner_msgs/msg/ObstacleMap',
                          'users': 'uav_planner_msgs/msg/GroundUserArray',
                          'plan': 'uav_planner_msgs/msg/Plan', 'path': 'nav_msgs/msg/Path',
                          'markers': 'visualization_msgs/msg/MarkerArray',
                          'mission_progress': 'uav_planner_msgs/msg/MissionProgress'}
        msgs = {}
        for conn, _, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
    assert len(msgs['obstacles']) == 1
    assert len(msgs['obstacles'][0].cuboids) == len(world['obstacle_map'].cuboids)
    # The Helsinki map has buildings: the message carries their exact convex pieces too.
    assert world['obstacle_map'].buildings
    assert len(msgs['obstacles'][0].prisms) == len(world['obstacle_map'].prisms) > 0
    assert [u.id for u in msgs['users'][-1].users] == sorted(u.user_id for u in world['users'])
    plan = world['result'].plan
    (bag_plan,) = msgs['plan']
    assert bag_plan.objective == plan.objective and bag_plan.feasible == plan.feasible
    assert [(w.position.x, w.position.y, w.position.z, w.t_s) for w in bag_plan.waypoints] == \
        [(w.position.x, w.position.y, w.position.z, w.t_s) for w in plan.waypoints]
    # The latched markers: the map's (at start) or the plan's, each a DELETEALL then cubes.
    last_markers = msgs['markers'][-1].markers
    assert last_markers[0].action == Marker.DELETEALL
    assert sum(m.ns == 'buildings' for m in last_markers) == len(world['obstacle_map'].cuboids)
    recorded = [(m.event, m.seq) for m in msgs['mission_progress']]
    assert recorded == [(m.event, m.seq) for m in world['progress']] and recorded
    (path,) = msgs['path']
    assert [(p.pose.position.x, p.pose.position.y) for p in path.poses] == \
        [(w.position.x, w.position.y) for w in plan.waypoints]


def _user(uid, x=0.0, y=0.0, z=0.0, w=0.5):
    msg = GroundUserMsg(id=uid, priority=w)
    msg.position.x, msg.position.y, msg.position.z = x, y, z
    return msg


@pytest.mark.parametrize('bad,reason', [
    (_user('nan', x=math.nan), 'user nan: x_m must be a finite number [m], got nan'),
    (_user('w0', w=0.0), 'priority w must be a finite number in (0, 1], got 0.0'),
    (_user('w15', w=1.5), 'priority w must be a finite number in (0, 1], got 1.5'),
    (_user(''), 'non-empty'),
])
def test_bad_user_is_rejected_and_changes_nothing(world, bad, reason):
    client = world['client']
    before = [(u.id, u.priority) for u in client.wait_for_users(N_USERS).users]
    reply = client.register([bad])
    assert reply.accepted == 0
    assert reply.error_code == RegisterUsers.Response.ERROR_INVALID_INPUT
    assert reason in reply.rejection_reasons[0] and reason in reply.error_msg
    for _ in range(5):
        client.executor.spin_once(timeout_sec=0.1)
    assert [(u.id, u.priority) for u in client.users_msg.users] == before


def test_unreachable_vehicle_fails_within_bound(world):
    client = world['client']
    t0 = time.monotonic()
    reply = client.upload(url=f'udpout:127.0.0.1:{free_udp_port()}', timeout_s=5.0)
    elapsed = time.monotonic() - t0
    assert not reply.success
    assert reply.error_code == UploadMission.Result.ERROR_NO_VEHICLE
    assert 'no heartbeat' in reply.error_msg
    assert elapsed < 3.0 + 3.0     # heartbeat_timeout_s (3 s) plus slack
    reply = client.upload(timeout_s=math.inf)
    assert reply.error_code == UploadMission.Result.ERROR_INVALID_INPUT
    reply = client.upload(profile='apm')
    assert reply.error_code == UploadMission.Result.ERROR_INVALID_INPUT
    assert 'apm' in reply.error_msg


def test_second_upload_is_rejected_and_cancel_stops_the_first(world):
    client = world['client']
    absent = f'udpout:127.0.0.1:{free_udp_port()}'
    first = client.send_upload(url=absent, timeout_s=20.0)
    assert first.accepted
    second = client.send_upload(url=absent, timeout_s=20.0)
    assert not second.accepted
    client.cancel(first)
    status, result = client.result_of(first, wait_s=10.0)
    # Cancelled (not the no-heartbeat failure the 3 s wait would end in).
    assert status == GoalStatus.STATUS_CANCELED
    assert result.error_code == UploadMission.Result.ERROR_CANCELLED and not result.success
    # Free again afterwards.
    third = client.send_upload(url=absent, timeout_s=0.5)
    assert third.accepted
    assert client.result_of(third)[1].error_code == UploadMission.Result.ERROR_NO_VEHICLE


def test_mixed_batch_stores_the_valid_entries_only(world):
    client = world['client']
    reply = client.register([_user('ok', x=5.0, w=0.3), _user('bad', w=2.0)])
    assert reply.accepted == 1 and reply.rejected_ids == ['bad']
    users = client.wait_for_users(N_USERS + 1)
    assert 'ok' in [u.id for u in users.users] and 'bad' not in [u.id for u in users.users]


def test_planner_rejects_a_bad_parameter_and_keeps_the_old_value(world):
    planner = next(n for n in world['graph'].nodes if n.get_name() == 'planner')
    # Out of the declared range: refused by ROS's range check.
    (outcome,) = planner.set_parameters([Parameter('uav.speed_mps', value=-1.0)])
    assert not outcome.successful and 'out of range' in outcome.reason
    # In the declared range [0, 100] but not > 0: refused by the config validation.
    (outcome,) = planner.set_parameters([Parameter('uav.speed_mps', value=0.0)])
    assert not outcome.successful and \
        'uav.speed_mps must be a finite number in (0, 100] m/s, got 0.0' in outcome.reason
    assert planner.get_parameter('uav.speed_mps').value == 5.0
    (outcome,) = planner.set_parameters([Parameter('planner.iw', value=4.0)])
    assert outcome.successful
    assert planner.get_parameter('planner.iw').value == 4.0


def test_markers_show_the_map_the_users_their_regions_and_the_plan(world):
    client = world['client']
    got = []
    sub = client.node.create_subscription(MarkerArray, 'markers', got.append, LATCHED)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not got:
        client.executor.spin_once(timeout_sec=0.1)
    client.node.destroy_subscription(sub)
    markers = got[-1].markers
    assert markers[0].action == Marker.DELETEALL
    by_ns = {}
    for m in markers[1:]:
        assert m.header.frame_id == 'map'
        by_ns.setdefault(m.ns, []).append(m)
    plan = msg_to_plan(world['result'].plan)
    assert len(by_ns['buildings']) == len(world['obstacle_map'].cuboids)
    assert sorted(m.text for m in by_ns['users']) == sorted(u.user_id for u in world['users'])
    assert len(by_ns['regions']) >= N_USERS
    (path,) = by_ns['path']
    assert [(p.x, p.y, p.z) for p in path.points] == [tuple(w.position()) for w in plan.waypoints]
    served = sum(len(by_ns[ns][0].points) for ns in ('stops', 'en_route'))
    assert served == sum(u.served for u in plan.users)
    # Users are coloured by priority: the most urgent is the reddest (least green).
    users = sorted(by_ns['users'], key=lambda m: m.color.g)
    w_of = {u.user_id: u.w for u in world['users']}
    assert w_of[users[0].text] == max(w_of.values())


def test_plan_goal_policy_and_cancel_returns_the_best_plan_so_far(world):
    client, graph = world['client'], world['graph']
    planner = next(n for n in graph.nodes if n.get_name() == 'planner')
    planner.set_parameters([Parameter('planner.iterations', value=10_000_000)])
    try:
        feedback = []
        first = client.send_plan(method='default', time_limit_s=60.0,
                                 on_feedback=feedback.append)
        assert first.accepted
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not any(
                f.stage == 'optimizing' and math.isfinite(f.best_objective) for f in feedback):
            client.executor.spin_once(timeout_sec=0.1)
        second = client.send_plan(method='default', time_limit_s=1.0)
        assert not second.accepted
        client.cancel(first)
        status, result = client.result_of(first, wait_s=20.0)
    finally:
        planner.set_parameters([Parameter('planner.iterations', value=30)])
    assert status == GoalStatus.STATUS_CANCELED
    assert result.error_code == PlanMission.Result.ERROR_CANCELLED
    assert 'cancelled' in result.error_msg
    plan = msg_to_plan(result.plan)
    # Earlier tests may have registered more users: plan for whoever is registered now.
    registered = [user_msg_to_core(u) for u in client.users_msg.users]
    check_plan(plan, world['obstacle_map'].prisms, registered)
    optimizing = [f for f in feedback if f.stage == 'optimizing']
    assert optimizing[-1].users_served == len(registered) == len(plan.users)
    assert plan.objective <= min(f.best_objective for f in optimizing
                                 if math.isfinite(f.best_objective)) + 1e-9


def test_every_node_reports_its_health_on_diagnostics(world):
    client = world['client']
    seen = {}
    sub = client.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda msg: seen.update({s.name: s for s in msg.status}), DIAGNOSTICS)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and len(seen) < 4:
        client.executor.spin_once(timeout_sec=0.1)
    client.node.destroy_subscription(sub)
    values = {name: {kv.key: kv.value for kv in s.values} for name, s in seen.items()}
    assert seen['/map_server'].level == DiagnosticStatus.OK
    assert values['/map_server']['cuboids'] == str(len(world['obstacle_map'].cuboids))
    assert values['/map_server']['prisms'] == str(len(world['obstacle_map'].prisms))
    # The graph's registry keeps the users in memory: it warns that they would not survive.
    assert seen['/user_registry'].level == DiagnosticStatus.WARN
    assert int(values['/user_registry']['users']) >= N_USERS
    assert seen['/planner'].level == DiagnosticStatus.OK
    assert int(values['/planner']['users']) >= N_USERS
    assert values['/planner']['prisms'] == str(len(world['obstacle_map'].prisms))
    assert float(values['/planner']['last_plan_age_s']) >= 0.0
    # The last upload of the tests before may have failed on purpose: the bridge says so.
    bridge = seen['/mavlink_bridge']
    assert values['/mavlink_bridge']['plan_received'] == 'True'
    assert (bridge.level == DiagnosticStatus.OK) == (
        values['/mavlink_bridge']['last_upload_error'] == 'none')


def test_automatic_replanning_follows_a_new_user(world):
    client, graph = world['client'], world['graph']
    planner = next(n for n in graph.nodes if n.get_name() == 'planner')
    plans = []
    sub = client.node.create_subscription(Plan, 'plan', plans.append, LATCHED)
    newcomer = world['users'][0]
    planner.set_parameters([Parameter('replan_period_s', value=0.5)])
    try:
        reply = client.register([_user('late', x=newcomer.x_m + 3.0, y=newcomer.y_m, w=0.9)])
        assert reply.accepted == 1
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not any(
                'late' in [u.id for u in p.users] for p in plans):
            client.executor.spin_once(timeout_sec=0.1)
    finally:
        planner.set_parameters([Parameter('replan_period_s', value=0.0)])
        client.node.destroy_subscription(sub)
    plan = msg_to_plan(next(p for p in plans if 'late' in [u.id for u in p.users]))
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and 'late' not in [u.id for u in client.users_msg.users]:
        client.executor.spin_once(timeout_sec=0.1)
    registered = [user_msg_to_core(u) for u in client.users_msg.users]
    check_plan(plan, world['obstacle_map'].prisms, registered)
    assert next(u for u in plan.users if u.user_id == 'late').served
