"""Mission upload over MAVLink on loopback: a MAVSDK vehicle, and scripted fake vehicles."""

import json
import math
import os
from pathlib import Path
import queue
import socket
import subprocess
import sys
import threading
import time

import pytest
import uav_priority_planner
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.link import LinkBudget
from uav_priority_planner.core.mission import (
    items_from_dicts, items_to_dicts, mission_items_from_plan)
from uav_priority_planner.core.plan import Plan, PlannedUser, Waypoint
from uav_priority_planner.mavlink.upload import upload_mission

PACKAGE_ROOT = Path(uav_priority_planner.__file__).resolve().parents[1]


def mavutil2():
    """Return pymavlink's mavutil on the MAVLink 2 dialect (whoever imported it first)."""
    os.environ['MAVLINK20'] = '1'
    from pymavlink import mavutil
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != '2.0':
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def twelve_item_mission() -> list:
    """Return the mission of a plan with 9 airborne waypoints (takeoff, speed, 9, land)."""
    station = (0.0, 0.0, 1.5)
    airborne = [Waypoint(0.0, 0.0, 61.5, 4.0)] + [
        Waypoint(73.1 * k, -41.9 * k + 0.37 * k * k, 61.5 + 0.3 * k, 4.0 + 9.0 * k)
        for k in range(1, 9)]
    waypoints = [Waypoint(*station, 0.0)] + airborne + [Waypoint(*station, 120.0)]
    user = PlannedUser(user_id='u1', w=0.9, position_m=(146.2, -82.3, 0.0), d_max_m=70.0,
                       served=True, t_s=22.0, service_xyz_m=(146.2, -82.3, 62.1))
    plan = Plan(origin=GeodeticOrigin(60.1716, 24.9443, 20.0), altitude_m=60.0,
                speed_mps=9.7, t_max_s=900.0, iw=0.5, station_m=station, link=LinkBudget(),
                waypoints=tuple(waypoints), users=(user,), objective=0.9,
                mission_time_s=120.0, feasible=True)
    items = mission_items_from_plan(plan, acceptance_radius_m=2.5)
    assert len(items) == 12
    return items


class SimVehicle:
    """The MAVSDK vehicle (``python -m uav_priority_planner.mavlink.sim_vehicle``)."""

    def __init__(self, tmp_path: Path, duration_s: float = 20.0) -> None:
        self.port = free_udp_port()
        self.out = tmp_path / 'received.json'
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            p for p in (str(PACKAGE_ROOT), env.get('PYTHONPATH', '')) if p)
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'uav_priority_planner.mavlink.sim_vehicle',
             '--url', f'udpin://127.0.0.1:{self.port}', '--out', str(self.out),
             '--duration-s', str(duration_s), '--missions', '1'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        self.lines = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip('\n'))
        self.lines.put(None)

    def wait_line(self, prefix: str, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            assert remaining > 0, f'vehicle printed no {prefix!r} line in {timeout_s} s'
            line = self.lines.get(timeout=remaining)
            assert line is not None, f'vehicle exited: {self.proc.stderr.read()}'
            if line.startswith(prefix):
                return line

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def test_upload_to_mavsdk_vehicle(tmp_path):
    items = twelve_item_mission()
    vehicle = SimVehicle(tmp_path)
    try:
        vehicle.wait_line('vehicle: listening', 15.0)
        result = upload_mission(f'udpout:127.0.0.1:{vehicle.port}', items, timeout_s=10.0)
        assert result.success, result
        assert (result.error, result.items_sent) == ('', 12)
        assert 'accepted' in result.message
        assert 0.0 < result.elapsed_s < 10.0
        assert vehicle.wait_line('vehicle: mission 1:', 10.0).endswith('12 items (SUCCESS)')
        assert vehicle.proc.wait(timeout=10) == 0
        record = json.loads(vehicle.out.read_text(encoding='utf-8'))
    finally:
        vehicle.stop()
    assert len(record['missions']) == 1
    received = record['missions'][0]
    assert received['result'] == 'SUCCESS'
    # Exactly what was sent, every field (NaN params are null in the file).
    assert received['items'] == items_to_dicts(items)
    back = items_from_dicts(received['items'])
    assert len(back) == len(items)
    for got, sent in zip(back, items):
        for name in ('seq', 'frame', 'command', 'current', 'autocontinue', 'x', 'y',
                     'mission_type', 'param1', 'param2', 'param3', 'z'):
            assert getattr(got, name) == getattr(sent, name), name
        assert math.isnan(got.param4) == math.isnan(sent.param4)
        assert math.isnan(sent.param4) or got.param4 == sent.param4


def test_no_vehicle_fails_fast():
    port = free_udp_port()  # nothing listens there
    start = time.monotonic()
    result = upload_mission(f'udpout:127.0.0.1:{port}', twelve_item_mission(),
                            timeout_s=10.0, heartbeat_timeout_s=1.5)
    wall_s = time.monotonic() - start
    assert not result.success
    assert result.error == 'no_vehicle'
    assert result.message == f'no heartbeat from udpout:127.0.0.1:{port} within 1.5 s'
    assert result.items_sent == 0
    assert 1.5 <= result.elapsed_s <= 2.5 and wall_s <= 2.5


@pytest.mark.parametrize('url', ['udpout:127.0.0.1', 'udpout:127.0.0.1:99999', 'mission.tlog',
                                 'http://127.0.0.1:14540', '', '/dev/null', 'udpout::14540',
                                 'tcp:127.0.0.1:abc', None])
def test_bad_url(url):
    result = upload_mission(url, twelve_item_mission())
    assert not result.success
    assert result.error == 'bad_url'
    assert 'bad MAVLink URL' in result.message
    assert result.elapsed_s < 0.5


class FakeVehicle(threading.Thread):
    """
    A scripted vehicle on pymavlink, for the answers MAVSDK does not give.

    ``behaviour``: 'reject' (NACK after item 0 with MAV_MISSION_INVALID_SEQUENCE), 'silent'
    (heartbeats, never requests), 'late_legacy' (ignores two MISSION_COUNTs, then requests
    with the deprecated MISSION_REQUEST, last item first and item 1 twice, then accepts).
    """

    def __init__(self, behaviour: str) -> None:
        super().__init__(daemon=True)
        self.port = free_udp_port()
        mavutil = mavutil2()
        self.mavlink = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(f'udpin:127.0.0.1:{self.port}',
                                               source_system=1, source_component=1)
        self.behaviour = behaviour
        self.stop_event = threading.Event()
        self.counts = 0
        self.received = {}

    def run(self) -> None:
        mavlink = self.mavlink
        next_heartbeat = 0.0
        order = []
        deadline = time.monotonic() + 30.0
        try:
            while not self.stop_event.is_set() and time.monotonic() < deadline:
                if time.monotonic() >= next_heartbeat:
                    self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR,
                                                 mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0)
                    next_heartbeat = time.monotonic() + 0.2
                msg = self.conn.recv_match(type=['MISSION_COUNT', 'MISSION_ITEM_INT'],
                                           blocking=True, timeout=0.05)
                if msg is None:
                    continue
                if msg.get_type() == 'MISSION_COUNT':
                    self.counts += 1
                    if self.behaviour == 'silent' or (self.behaviour == 'late_legacy'
                                                      and self.counts <= 2):
                        continue
                    order = ([msg.count - 1, 1, 1] + list(range(msg.count - 1))
                             if self.behaviour == 'late_legacy' else [0])
                    self._request(order.pop(0))
                    continue
                self.received[msg.seq] = msg
                if self.behaviour == 'reject':
                    self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE)
                elif order:
                    self._request(order.pop(0))
                else:
                    self._ack(mavlink.MAV_MISSION_ACCEPTED)
        finally:
            self.conn.close()

    def _request(self, seq: int) -> None:
        if self.behaviour == 'late_legacy':
            self.conn.mav.mission_request_send(255, 190, seq, 0)
        else:
            self.conn.mav.mission_request_int_send(255, 190, seq, 0)

    def _ack(self, code: int) -> None:
        self.conn.mav.mission_ack_send(255, 190, code, 0)


def run_fake(behaviour: str, **kwargs):
    vehicle = FakeVehicle(behaviour)
    vehicle.start()
    try:
        items = twelve_item_mission()
        return vehicle, items, upload_mission(f'udpout:127.0.0.1:{vehicle.port}', items,
                                              **kwargs)
    finally:
        vehicle.stop_event.set()
        vehicle.join(timeout=5)


def test_rejection_names_the_mission_result():
    vehicle, _, result = run_fake('reject', timeout_s=5.0)
    assert not result.success
    assert result.error == 'rejected'
    assert 'MAV_MISSION_INVALID_SEQUENCE' in result.message
    assert result.items_sent == 1


def test_count_resent_and_legacy_requests_answered():
    vehicle, items, result = run_fake('late_legacy', timeout_s=8.0)
    assert result.success, result
    assert result.items_sent == 12
    assert vehicle.counts == 3  # the first two MISSION_COUNTs went unanswered
    # 1.5 s per unanswered MISSION_COUNT.
    assert 3.0 <= result.elapsed_s < 6.0
    sent = items_to_dicts(items)
    for seq, msg in vehicle.received.items():
        got = {name: getattr(msg, name) for name in sent[seq]}
        got['param4'] = None if math.isnan(got['param4']) else got['param4']
        assert got == sent[seq]
    assert sorted(vehicle.received) == list(range(12))


def test_silent_vehicle_times_out():
    vehicle, _, result = run_fake('silent', timeout_s=2.5)
    assert not result.success
    assert result.error == 'timeout'
    assert 2.5 <= result.elapsed_s <= 3.0
    assert vehicle.counts == 2  # sent at ~0 s and again at ~1.5 s


def test_silent_vehicle_gives_up_after_five_retries():
    vehicle, _, result = run_fake('silent', timeout_s=20.0)
    assert not result.success
    assert result.error == 'timeout'
    assert 'after 6 MISSION_COUNT' in result.message
    assert vehicle.counts == 6
    assert 9.0 <= result.elapsed_s <= 10.5
