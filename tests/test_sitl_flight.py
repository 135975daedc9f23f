"""
The mission flown by the real autopilots, end to end through ROS: ArduCopter and PX4 SITL.

For each autopilot: the four nodes (own context and ROS domain), users registered, a plan
made with that autopilot's time model (``uav.autopilot``), a SITL started on loopback with
its home on the plan's station (:class:`mavlink.sitl.Sitl`, speed-up 10, own working
directory), ``upload_mission`` with the autopilot's profile (verified by download, as the
autopilot keeps the items), then ``fly_mission`` (ready, arm, AUTO / mission start, landing,
disarm) while ``vehicle_pose``, ``mission_progress`` and the plan are recorded in a rosbag2
bag. The flown track is then checked against the plan (:func:`core.flight_check.check_flight`):

- every mission waypoint is reached within the acceptance radius + :data:`TOLERANCE_M`;
- every user the plan serves has LoS and distance <= d_max from a point of the flown track,
  first at a time reported next to the planned one (the lag; only loosely bounded);
- the flown mission time is within :data:`TIME_RATIO` of the planned one (reported);
- the vehicle lands on the station, and the battery SITL reports is not exhausted.

The report (tables, figures) is written to the test's folder and printed (``pytest -s``).
Without the SITL binaries the tests skip with the reason, which says how to get them.
"""

import math
import time

from bag_recorder import BagRecorder, project_typestore
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from ros_domains import next_domain_id
from rosbags.rosbag2 import Reader
from uav_planner_msgs.action import FlyMission, UploadMission
from uav_planner_msgs.msg import MissionProgress, Plan as PlanMsg

from uav_priority_planner.cli import main as cli_main
from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.constants import FLOWN_TOLERANCE_M
from uav_priority_planner.core.flight_check import check_flight, read_flight_json, Track
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.mission import MAV_CMD_NAV_WAYPOINT, mission_items_from_plan
from uav_priority_planner.core.planning import plan_mission
from uav_priority_planner.core.scenario import random_users, roof_station_xy
from uav_priority_planner.mavlink.sitl import home_from_plan, Sitl, sitl_missing_reason
from uav_priority_planner.ros.bringup import graph_session
from uav_priority_planner.ros.conversions import msg_to_plan
from uav_priority_planner.ros.qos import EVENTS, LATCHED, TRACK
from uav_priority_planner.view.png import plot_flight

pytestmark = pytest.mark.ros

#: Users of the flown scenario (a short mission: under a minute of wall time at speed-up 10).
N_USERS = 3
SEED = 4
SPEEDUP = 10.0
#: Waypoints count as reached within the acceptance radius + this [m].
TOLERANCE_M = FLOWN_TOLERANCE_M
#: Acceptance radius of the mission's waypoints [m] (ArduCopter keeps its WPNAV_RADIUS, 2 m).
ACCEPTANCE_M = 2.0
#: On the ground means within this of the station's height [m]: PX4 SIH's altitude estimate
#: drifts (0.66 m above home after one touch-down).
GROUND_BAND_M = FLOWN_TOLERANCE_M
#: Flown / planned mission time must lie within this range (a loose bound: SITL accelerates,
#: brakes and turns; the figure is reported).
TIME_RATIO = (0.8, 1.25)
#: Bounds on the flight [s of wall time].
FLY_WAIT_S = 240.0


def _scenario(autopilot: str):
    obstacle_map = load_map(str(default_map_path()), load_config().buildings)
    sx, sy = roof_station_xy(obstacle_map)
    config = load_config(None, {'station.x_m': sx, 'station.y_m': sy, 'planner.seed': SEED,
                                'planner.time_limit_s': 5.0, 'uav.speed_mps': 8.0,
                                'uav.autopilot': autopilot})
    users = random_users(obstacle_map, N_USERS, seed=SEED)
    return obstacle_map, users, config


def _fly(autopilot: str, folder):
    obstacle_map, users, config = _scenario(autopilot)
    with graph_session(config, str(default_map_path()), 'udpout:127.0.0.1:9',
                       next_domain_id(), 'sitl_client') as (_graph, client):
        recorder = BagRecorder(client.node, folder / 'bag', {
            'plan': (PlanMsg, LATCHED), 'vehicle_pose': (PoseStamped, TRACK),
            'mission_progress': (MissionProgress, EVENTS)})
        try:
            client.wait_for_services(names=('register_users', 'upload_mission',
                                            'plan_mission', 'fly_mission'))
            client.register(users)
            client.wait_for_users(N_USERS)
            status, result = client.plan(timeout_s=120.0)
            assert result.error_code == 0, result.error_msg
            plan = msg_to_plan(result.plan)
            start = time.monotonic()
            with Sitl(autopilot, home_from_plan(plan), speedup=SPEEDUP) as sitl:
                upload = client.upload(url=sitl.url, profile=autopilot, timeout_s=60.0,
                                       wait_s=90.0)
                assert upload.success, upload.error_msg
                assert upload.error_code == UploadMission.Result.ERROR_NONE
                fly_status, flown = client.fly(url=sitl.url, profile=autopilot,
                                               timeout_s=FLY_WAIT_S, wait_s=FLY_WAIT_S + 30.0)
            wall_s = time.monotonic() - start
            # Let the recorder take the last poses before the bag is closed.
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                client.executor.spin_once(timeout_sec=0.1)
        finally:
            recorder.close()
    return {'map': obstacle_map, 'config': config, 'plan': plan, 'upload': upload,
            'flown': flown, 'status': fly_status, 'wall_s': wall_s,
            'recorded': dict(recorder.counts), 'bag': folder / 'bag', 'folder': folder}


@pytest.fixture(scope='module', params=['ardupilot', 'px4'])
def flight(request, tmp_path_factory):
    autopilot = request.param
    reason = sitl_missing_reason(autopilot)
    if reason:
        pytest.skip(reason)
    folder = tmp_path_factory.mktemp(f'sitl_{autopilot}')
    run = _fly(autopilot, folder)
    flown = run['flown']
    assert flown.success, f'{autopilot}: {flown.error_msg}'
    t = np.array(flown.track_t_s)
    xyz = np.array([(p.x, p.y, p.z) for p in flown.track_m])
    report = check_flight(run['plan'], Track(t, xyz), LosIndex(run['map'].prisms),
                          acceptance_radius_m=ACCEPTANCE_M, tolerance_m=TOLERANCE_M,
                          reached=list(zip(flown.reached_seq, flown.reached_t_s)),
                          profile=autopilot, ground_band_m=GROUND_BAND_M,
                          landing_tolerance_m=ACCEPTANCE_M + TOLERANCE_M)
    run.update(autopilot=autopilot, t=t, xyz=xyz, report=report)
    text = (f'## {autopilot} SITL (speed-up {SPEEDUP:g}): wall time {run["wall_s"]:.1f} s, '
            f'battery used {flown.battery_used_mah:.1f} mAh, '
            f'{flown.battery_remaining_pct:.0f} % left; the flight is '
            f'{100.0 * flown.flight_time_s / run["plan"].t_max_s:.0f} % of t_max '
            f'{run["plan"].t_max_s:g} s\n\n{report.table()}\n')
    (folder / 'report.md').write_text(text)
    plot_flight(run['plan'], run['map'], Track(t, xyz), report, folder / 'flight.png')
    print(f'\n{text}\nfigure: {folder / "flight.png"}')
    return run


def test_the_flight_lands_on_the_station_and_records_the_track(flight):
    flown = flight['flown']
    assert flown.landed and flown.error_code == FlyMission.Result.ERROR_NONE
    assert flown.track_samples == len(flown.track_t_s) == len(flown.track_m) > 100
    report = flight['report']
    assert report.landed_on_station, report.table()
    assert report.landing_offset_m <= ACCEPTANCE_M + TOLERANCE_M
    items = mission_items_from_plan(flight['plan'], ACCEPTANCE_M, profile=flight['autopilot'])
    first = 1 if flight['autopilot'] == 'ardupilot' else 0  # ArduPilot's home is item 0
    waypoints = {i.seq for i in items[first:] if i.command == MAV_CMD_NAV_WAYPOINT}
    # Every NAV_WAYPOINT is reported reached (take-off and landing as each autopilot does).
    assert waypoints <= set(flown.reached_seq)
    assert flown.items_reached == len(set(flown.reached_seq))


def test_every_waypoint_is_reached(flight):
    report = flight['report']
    missed = [w for w in report.waypoints if not w.reached]
    assert not missed, report.table()


def test_every_planned_user_is_served_from_the_flown_track(flight):
    report = flight['report']
    planned = [u for u in report.users if u.planned_served]
    assert planned
    assert all(u.served for u in planned), report.table()
    assert all(math.isfinite(u.lag_s) for u in planned)


def test_the_flown_mission_time_is_close_to_the_plan(flight):
    report = flight['report']
    low, high = TIME_RATIO
    assert low <= report.mission_time_ratio <= high, report.table()
    flown = flight['flown']
    # The battery SITL simulates is not empty (its capacity is not the plan's t_max).
    if math.isfinite(flown.battery_remaining_pct):
        assert flown.battery_remaining_pct > 0.0


def test_the_bag_holds_the_poses_and_the_progress(flight):
    recorded = flight['recorded']
    flown = flight['flown']
    assert recorded['vehicle_pose'] == flown.track_samples
    assert recorded['mission_progress'] >= 1 and recorded['plan'] >= 1
    store = project_typestore()
    last = None
    with Reader(flight['bag']) as reader:
        conns = [c for c in reader.connections if c.topic == 'vehicle_pose']
        for conn, _, raw in reader.messages(connections=conns):
            last = store.deserialize_cdr(raw, conn.msgtype)
    assert last is not None and last.header.frame_id == 'map'
    end = flown.track_m[-1]
    assert (last.pose.position.x, last.pose.position.y, last.pose.position.z) == (
        end.x, end.y, end.z)


@pytest.mark.skipif(bool(sitl_missing_reason('ardupilot')),
                    reason=sitl_missing_reason('ardupilot') or 'found')
def test_the_command_line_uploads_flies_and_draws_a_flight(tmp_path, capsys):
    # The same path without ROS, as a user with a SITL would take it.
    obstacle_map, users, config = _scenario('ardupilot')
    result = plan_mission(obstacle_map, users[:2], config)
    assert result.plan is not None, result.message
    plan_path = tmp_path / 'plan.json'
    result.plan.write_json(plan_path)
    with Sitl('ardupilot', home_from_plan(result.plan), speedup=SPEEDUP) as sitl:
        common = ['--plan', str(plan_path), '--url', sitl.url, '--profile', 'ardupilot']
        assert cli_main(['upload'] + common) == 0
        assert cli_main(['fly'] + common + ['--out', str(tmp_path / 'flight.json'),
                                            '--timeout-s', str(FLY_WAIT_S)]) == 0
    out = capsys.readouterr().out
    assert 'verified by download' in out and 'planned users served 2/2' in out
    record = read_flight_json(tmp_path / 'flight.json')
    assert record.autopilot == 'ardupilot' and len(record.t_s) > 100
    figure = tmp_path / 'flight.png'
    assert cli_main(['view', '--plan', str(plan_path), '--flight', str(tmp_path / 'flight.json'),
                     '--figure', str(figure)]) == 0
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'waypoints reached' in capsys.readouterr().out
