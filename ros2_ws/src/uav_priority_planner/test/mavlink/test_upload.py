"""
Mission protocol over MAVLink on loopback: a MAVSDK vehicle, a fault proxy, scripted fakes.

Every socket is on 127.0.0.1 at a free port. Times are asserted only as generous upper bounds
of "fails within the configured bound" (and lower bounds that the protocol guarantees).
"""

import dataclasses
import math
import os
from pathlib import Path
import socket
import threading
import time

import pytest
from sample_plans import clear_map
from uav_priority_planner.cli import main as cli_main
from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.mission import (
    held_by_ardupilot, items_from_dicts, items_to_dicts, mission_items_from_plan, MissionItem)
from uav_priority_planner.core.plan import Plan, PlannedUser, Waypoint
from uav_priority_planner.mavlink.fault_proxy import FaultProxy
from uav_priority_planner.mavlink.sim_vehicle import (free_udp_port, held_items, run_vehicle,
                                                      VehicleProcess)
from uav_priority_planner.mavlink.upload import (
    clear_mission, download_mission, first_mismatch, follow_progress, set_current_item,
    upload_mission, UploadConfig)

#: Short timeouts for the scripted vehicles (they answer at once); the defaults are tested apart.
FAST = UploadConfig(step_timeout_s=0.3, item_timeout_s=0.1, heartbeat_timeout_s=2.0)
KEY = '42' * 32


def mavutil2():
    """Return pymavlink's mavutil on the MAVLink 2 dialect (whoever imported it first)."""
    os.environ['MAVLINK20'] = '1'
    from pymavlink import mavutil
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != '2.0':
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def sample_plan(airborne: int = 9, shift_m: float = 0.0) -> Plan:
    """Return a plan with ``airborne`` airborne waypoints (the first above the station)."""
    station = (0.0, 0.0, 1.5)
    flown = [Waypoint(0.0, 0.0, 61.5, 4.0)] + [
        Waypoint(73.1 * k + shift_m, -41.9 * k + 0.37 * k * k, 61.5 + 0.3 * k, 4.0 + 9.0 * k)
        for k in range(1, airborne)]
    waypoints = [Waypoint(*station, 0.0)] + flown + [Waypoint(*station, 120.0)]
    user = PlannedUser(user_id='u1', w=0.9, position_m=(146.2, -82.3, 0.0), d_max_m=70.0,
                       served=True, t_s=22.0, service_xyz_m=(146.2, -82.3, 62.1))
    return Plan(origin=GeodeticOrigin(60.1716, 24.9443, 20.0), altitude_m=60.0,
                speed_mps=9.7, t_max_s=900.0, iw=0.5, station_m=station, link=LinkConfig(),
                waypoints=tuple(waypoints), users=(user,), objective=0.9,
                mission_time_s=120.0, feasible=True)


def twelve_item_mission() -> list:
    """Return the mission of a plan with 9 airborne waypoints (takeoff, speed, 9, land)."""
    items = mission_items_from_plan(sample_plan(), acceptance_radius_m=2.5)
    assert len(items) == 12
    return items


@pytest.fixture
def vehicle(tmp_path):
    with VehicleProcess(tmp_path / 'received.json', duration_s=30.0, missions=0) as sim:
        yield sim


def test_upload_verify_set_current_clear_with_mavsdk(vehicle):
    items = twelve_item_mission()
    result = upload_mission(vehicle.url, items, timeout_s=20.0)
    assert result.success, result
    assert (result.error, result.items_sent, result.verified) == ('', 12, True)
    assert 'accepted by 1/1 and verified by download' in result.message
    assert vehicle.wait_line('vehicle: mission 1:', 10.0).endswith('12 items (SUCCESS)')
    assert vehicle.holds(items)
    # Exactly what was sent, every field (NaN params are null in the file).
    back = items_from_dicts(held_items(str(vehicle.out)))
    for got, sent in zip(back, items):
        assert got.same_as(sent)

    down = download_mission(vehicle.url, timeout_s=10.0)
    assert down.success, down
    assert items_to_dicts(down.items) == items_to_dicts(items)

    current = set_current_item(vehicle.url, 3, timeout_s=10.0)
    assert current.success, current
    assert current.message == 'current item of 1/1 is 3'
    vehicle.wait_line('vehicle: current item 3', 5.0)

    cleared = clear_mission(vehicle.url, timeout_s=10.0)
    assert cleared.success, cleared
    vehicle.wait_line('vehicle: mission cleared', 5.0)
    empty = download_mission(vehicle.url, timeout_s=10.0)
    assert empty.success and empty.items == (), empty

    # MAVSDK answers a seq it does not hold with a STATUSTEXT only: a timeout naming it.
    short = UploadConfig(step_timeout_s=0.3, max_retries=1)
    missing = set_current_item(vehicle.url, 3, timeout_s=10.0, params=short)
    assert (missing.success, missing.error) == (False, 'timeout')
    assert 'after 2 MISSION_SET_CURRENT' in missing.message
    assert "vehicle said: 'No Mission Loaded'" in missing.message


def test_progress_of_a_flown_mission(tmp_path):
    with VehicleProcess(tmp_path / 'received.json', duration_s=30.0, missions=0,
                        fly_period_s=0.2) as sim:
        events = []
        follower = threading.Thread(target=lambda: events.extend(
            follow_progress(sim.url, timeout_s=30.0, total=12)), daemon=True)
        follower.start()
        items = twelve_item_mission()
        result = upload_mission(sim.url, items, timeout_s=20.0)
        assert result.success, result
        follower.join(timeout=40.0)
        assert not follower.is_alive()
    assert events[-1].kind == 'end' and events[-1].error == '', events[-1]
    assert 'finished (item 11 reached)' in events[-1].message
    assert [e.seq for e in events if e.kind == 'reached'] == list(range(12))
    assert [e.seq for e in events if e.kind == 'current'] == list(range(12))
    assert [e.kind for e in events].count('end') == 1


def test_progress_without_vehicle_ends_within_bound():
    start = time.monotonic()
    events = list(follow_progress(f'udpout:127.0.0.1:{free_udp_port()}', timeout_s=10.0,
                                  params=UploadConfig(heartbeat_timeout_s=1.0)))
    assert time.monotonic() - start < 1.0 + 3.0
    assert [(e.kind, e.error) for e in events] == [('end', 'no_vehicle')]
    bad = list(follow_progress('nowhere', timeout_s=1.0))
    assert [(e.kind, e.error) for e in bad] == [('end', 'bad_url')]


def _uploads_through_proxy(tmp_path: Path, seed: int, runs: int, outcomes: list) -> None:
    """Upload ``runs`` different missions through a fault proxy to a MAVSDK vehicle."""
    params = UploadConfig(heartbeat_timeout_s=5.0)
    with VehicleProcess(tmp_path / f'received-{seed}.json', duration_s=170.0, missions=0) as sim:
        with FaultProxy(sim.port, loss=0.2, duplicate=0.03, reorder=0.05, seed=seed,
                        max_packets=50000, duration_s=160.0) as proxy:
            for run in range(runs):
                # A different mission each time: a success can only be this one.
                plan = sample_plan(airborne=2, shift_m=3.0 * run + 50.0 * seed)
                items = mission_items_from_plan(plan)
                result = upload_mission(f'udpout:127.0.0.1:{proxy.port}', items,
                                        timeout_s=30.0, params=params)
                holds = sim.holds(items, timeout_s=5.0 if result.success else 0.5)
                outcomes.append((result, holds, None))
            outcomes.append((None, None, proxy.tally))


def test_fault_proxy_never_reports_a_mission_the_vehicle_does_not_hold(tmp_path):
    """Ten uploads through 20 % loss, duplicates and reordering; each checked on the vehicle."""
    outcomes = []
    # Two vehicles, each behind its own proxy, five uploads each, side by side.
    streams = [threading.Thread(target=_uploads_through_proxy,
                                args=(tmp_path, seed, 5, outcomes), daemon=True)
               for seed in (7, 8)]
    for stream in streams:
        stream.start()
    for stream in streams:
        stream.join(timeout=200.0)
        assert not stream.is_alive()
    tallies = [t for _, _, t in outcomes if t is not None]
    results = [(r, holds) for r, holds, t in outcomes if t is None]
    false_successes = [r for r, holds in results if r.success and not holds]
    completed = [r for r, holds in results if r.success and holds]
    failed = [r for r, _ in results if not r.success]
    print(f'fault proxy: {len(results)} uploads, {len(completed)} completed, {len(failed)} '
          f'failed with an error, {len(false_successes)} false successes; {tallies}')
    assert false_successes == []
    assert len(results) == 10 and len(tallies) == 2
    assert completed, [r.message for r in failed]
    for r in completed:
        assert r.verified and r.error == ''
    for r in failed:
        assert r.error in ('timeout', 'verify_failed', 'no_vehicle', 'rejected'), r
        assert r.message and not r.verified
        assert r.elapsed_s < 30.0 + 5.0
    for tally in tallies:
        assert tally.dropped > 0 and tally.to_vehicle > 0 and tally.to_gcs > 0


def test_no_vehicle_fails_within_the_bound():
    port = free_udp_port()  # nothing listens there
    start = time.monotonic()
    result = upload_mission(f'udpout:127.0.0.1:{port}', twelve_item_mission(),
                            timeout_s=10.0, heartbeat_timeout_s=1.5)
    wall_s = time.monotonic() - start
    assert not result.success
    assert result.error == 'no_vehicle'
    assert result.message == f'no heartbeat from udpout:127.0.0.1:{port} within 1.5 s'
    assert result.items_sent == 0
    assert 1.5 <= result.elapsed_s and wall_s <= 1.5 + 3.0


@pytest.mark.parametrize('url', ['udpout:127.0.0.1', 'udpout:127.0.0.1:99999', 'mission.tlog',
                                 'http://127.0.0.1:14540', '', '/dev/null', 'udpout::14540',
                                 'tcp:127.0.0.1:abc', None])
def test_bad_url(url):
    result = upload_mission(url, twelve_item_mission())
    assert not result.success
    assert result.error == 'bad_url'
    assert 'bad MAVLink URL' in result.message
    assert result.elapsed_s < 2.0


def test_default_parameters_are_qgroundcontrols():
    params = UploadConfig()
    assert (params.step_timeout_s, params.item_timeout_s, params.max_retries) == (1.5, 0.25, 5)
    assert params.verify and params.profile == '' and params.signing_key == ''
    assert UploadConfig(signing_key=KEY).key_bytes() == bytes([0x42] * 32)


@pytest.mark.parametrize('kwargs, field', [
    ({'step_timeout_s': 0.0}, 'step_timeout_s'), ({'step_timeout_s': math.nan}, 'step_timeout_s'),
    ({'item_timeout_s': -1.0}, 'item_timeout_s'), ({'item_timeout_s': '0.25'}, 'item_timeout_s'),
    ({'heartbeat_timeout_s': math.inf}, 'heartbeat_timeout_s'),
    ({'max_retries': -1}, 'max_retries'), ({'max_retries': 2.0}, 'max_retries'),
    ({'max_retries': True}, 'max_retries'), ({'verify': 1}, 'verify'),
    ({'profile': 'apm'}, 'profile'), ({'signing_key': 'abc'}, 'signing_key'),
    ({'signing_key': 'g' * 64}, 'signing_key'), ({'signing_key': b'\x00' * 32}, 'signing_key'),
])
def test_invalid_parameters_are_named(kwargs, field):
    with pytest.raises(InvalidInputError, match=f'UploadConfig.{field}'):
        UploadConfig(**kwargs)


def test_invalid_call_arguments_raise_before_sending():
    items = twelve_item_mission()
    with pytest.raises(InvalidInputError, match='timeout_s'):
        upload_mission('udpout:127.0.0.1:9', items, timeout_s=0.0)
    with pytest.raises(InvalidInputError, match='item 1 has seq 2'):
        upload_mission('udpout:127.0.0.1:9', [items[0], items[2]])
    with pytest.raises(InvalidInputError, match='params'):
        upload_mission('udpout:127.0.0.1:9', items, params={'verify': False})
    with pytest.raises(InvalidInputError, match='seq'):
        set_current_item('udpout:127.0.0.1:9', -1)
    with pytest.raises(InvalidInputError, match='total'):
        next(follow_progress('udpout:127.0.0.1:9', 1.0, total=0))
    # The heartbeat bound given to a call is checked by UploadConfig, as the others are.
    for bad in ('3', 0.0, True, 4000.0):
        with pytest.raises(InvalidInputError, match=r'^UploadConfig.heartbeat_timeout_s must be '
                                                    r'a finite number in \(0, 3600\] s, got '):
            upload_mission('udpout:127.0.0.1:9', items, heartbeat_timeout_s=bad)
    with pytest.raises(InvalidInputError, match=r'^mission_type must be an integer in \[0, 255\], '
                                                r'got True$'):
        download_mission('udpout:127.0.0.1:9', mission_type=True)


def _item(**changes) -> MissionItem:
    fields = {'seq': 0, 'frame': 6, 'command': 16, 'current': 1, 'autocontinue': 1,
              'param1': 0.0, 'param2': 2.5, 'param3': 0.0, 'param4': math.nan,
              'x': 601716000, 'y': 249443000, 'z': 61.5}
    fields.update(changes)
    return MissionItem(**fields)


def test_sim_vehicle_refuses_bad_arguments_before_starting(tmp_path, capsys):
    out = tmp_path / 'received.json'
    assert run_vehicle('udpin://127.0.0.1:14540', str(out), 0.0, True, -1.0, math.nan) == 2
    assert capsys.readouterr().err.splitlines() == [
        'vehicle: duration_s must be a finite number > 0 s, got 0.0',
        'vehicle: linger_s must be a finite number >= 0 s, got -1.0',
        'vehicle: fly_period_s must be a finite number >= 0 s, got nan',
        'vehicle: expect_missions must be an integer >= 0, got True']
    assert not out.exists()


def test_first_mismatch_tolerances():
    sent = [_item(), _item(seq=1, current=0, command=21)]
    assert first_mismatch(sent, sent) == ''
    same = [_item(x=601716001, y=249442999, z=61.509, current=0, frame=3),
            _item(seq=1, current=1, command=21)]
    assert first_mismatch(sent, same) == ''
    assert first_mismatch(sent, sent[:1]) == 'the vehicle holds 1 items, 2 were sent'
    cases = [({'x': 601716002}, 'item 0 field x: sent 601716000, the vehicle holds 601716002'),
             ({'y': 249443002}, 'item 0 field y'), ({'z': 61.52}, 'item 0 field z'),
             ({'param4': 0.0}, 'item 0 field param4: sent nan'),
             ({'param2': 2.6}, 'item 0 field param2: sent 2.5'),
             ({'command': 22}, 'item 0 field command: sent 16, the vehicle holds 22'),
             ({'frame': 5}, 'item 0 field frame'),
             ({'autocontinue': 0}, 'item 0 field autocontinue')]
    for change, expected in cases:
        got = first_mismatch(sent, [_item(**change), sent[1]])
        assert got.startswith(expected), (change, got)
        ardupilot = [_item(**change), held_by_ardupilot(sent[1])]
        assert first_mismatch(sent, ardupilot, profile='ardupilot') == ''
    later = first_mismatch(sent, [sent[0], _item(seq=1, current=0, command=21, x=5)])
    assert later.startswith('item 1 field x')
    # An ArduPilot that handed back every field as sent would hold a different mission.
    assert first_mismatch(sent, sent, profile='ardupilot') == ''  # kept as sent: fine too
    held = held_by_ardupilot(sent[1])
    got = first_mismatch(sent, [sent[0], dataclasses.replace(held, param4=-1.0)],
                         profile='ardupilot')
    assert got == 'item 1 field param4: sent, as ArduPilot keeps it, 1.0, the vehicle holds -1.0'


def test_what_ardupilot_keeps_of_each_command():
    # By hand from AP_Mission.cpp (mavlink_int_to_mission_cmd, mission_cmd_to_mavlink_int).
    waypoint = held_by_ardupilot(_item(seq=3, current=0, param1=7.9, z=61.509))
    kept = (waypoint.frame, waypoint.param1, waypoint.param2, waypoint.param4)
    assert kept == (3, 7.0, 0.0, 0.0)
    assert (waypoint.x, waypoint.y, waypoint.z) == (601716000, 249443000,
                                                    pytest.approx(61.50, abs=1e-5))
    assert held_by_ardupilot(_item(frame=5, z=-0.015)).frame == 0
    assert held_by_ardupilot(_item(z=-0.015)).z == pytest.approx(-0.01, abs=1e-6)
    land = held_by_ardupilot(_item(command=21, param1=0.0, param4=math.nan))
    assert (land.param1, land.param4) == (0.0, 1.0)
    assert held_by_ardupilot(_item(command=21, param4=-30.0)).param4 == -1.0
    speed = held_by_ardupilot(_item(command=178, frame=2, param1=1.0, param2=8.25,
                                    param3=-1.0, param4=0.0, x=0, y=0, z=0.0))
    assert (speed.frame, speed.param1, speed.param2, speed.param3, speed.param4) == (
        0, 1.0, 8.25, -1.0, 0.0)
    rtl = held_by_ardupilot(_item(command=20, param4=0.0, z=30.0))
    assert (rtl.frame, rtl.x, rtl.y, rtl.z) == (0, 0, 0, 0.0)
    takeoff = held_by_ardupilot(_item(command=22, param1=15.0, autocontinue=0))
    assert (takeoff.param1, takeoff.param4, takeoff.autocontinue) == (15.0, 0.0, 1)
    other = _item(command=183, frame=2, param1=9.0)
    assert held_by_ardupilot(other) is other


class FakeVehicle(threading.Thread):
    """
    A scripted vehicle on pymavlink, for the answers MAVSDK does not give.

    It requests items in order, holds the mission once the last item came and answers a
    download from what it holds. ``behaviour``: 'accept'; 'reject' (MAV_MISSION_NO_SPACE after
    item 0); 'silent' (heartbeats, never requests); 'late_legacy' (ignores two MISSION_COUNTs,
    then requests with the deprecated MISSION_REQUEST, last item first and item 1 twice, the
    second time after 0.3 s);
    'nack_once' (answers the first item 2 with MAV_MISSION_INVALID_SEQUENCE and asks for it
    again); 'nack_always' (every item); 'no_ack' (holds the mission, never sends the final
    ACK); 'corrupt' (holds item 5 with x + 5); 'no_download' (ignores MISSION_REQUEST_LIST);
    'double_request' (every request sent twice); 'booting' (answers the first two
    MISSION_COUNTs with MAV_MISSION_NO_SPACE, as a booting ArduPilot does, then accepts);
    'full' (answers every MISSION_COUNT with MAV_MISSION_NO_SPACE).
    """

    def __init__(self, behaviour: str, signing_key: str = '') -> None:
        super().__init__(daemon=True)
        self.port = free_udp_port()
        self.url = f'udpout:127.0.0.1:{self.port}'
        mavutil = mavutil2()
        self.mavlink = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(f'udpin:127.0.0.1:{self.port}',
                                               source_system=1, source_component=1)
        if signing_key:
            self.conn.setup_signing(bytes.fromhex(signing_key), sign_outgoing=True)
        self.behaviour = behaviour
        self.stop_event = threading.Event()
        self.counts = 0
        self.items_got = []  # every MISSION_ITEM_INT seq, in arrival order
        self.received = {}
        self.held = []
        self.request_lists = 0
        self.download_acks = 0
        self.nacked = 0

    def run(self) -> None:
        mavlink = self.mavlink
        next_heartbeat = 0.0
        order, count = [], 0
        deadline = time.monotonic() + 30.0
        types = ['MISSION_COUNT', 'MISSION_ITEM_INT', 'MISSION_REQUEST_LIST',
                 'MISSION_REQUEST_INT', 'MISSION_ACK']
        try:
            while not self.stop_event.is_set() and time.monotonic() < deadline:
                if time.monotonic() >= next_heartbeat:
                    self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR,
                                                 mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0)
                    next_heartbeat = time.monotonic() + 0.2
                msg = self.conn.recv_match(type=types, blocking=True, timeout=0.05)
                if msg is None:
                    continue
                kind = msg.get_type()
                if kind == 'MISSION_COUNT':
                    self.counts += 1
                    if self.behaviour == 'silent' or (self.behaviour == 'late_legacy'
                                                      and self.counts <= 2):
                        continue
                    if self.behaviour == 'full' or (self.behaviour == 'booting'
                                                    and self.counts <= 2):
                        self._ack(mavlink.MAV_MISSION_NO_SPACE)
                        continue
                    count = msg.count
                    self.received = {}
                    order = ([count - 1, 1, 1] + list(range(count - 1))
                             if self.behaviour == 'late_legacy' else list(range(count)))
                    self._request(order[0])
                elif kind == 'MISSION_ITEM_INT':
                    self._on_item(msg, order, count)
                elif kind == 'MISSION_REQUEST_LIST':
                    self.request_lists += 1
                    if self.behaviour != 'no_download':
                        self.conn.mav.mission_count_send(255, 190, len(self.held), 0)
                elif kind == 'MISSION_REQUEST_INT':
                    if 0 <= msg.seq < len(self.held):
                        self.conn.mav.mission_item_int_send(255, 190, *self.held[msg.seq])
                elif kind == 'MISSION_ACK':
                    self.download_acks += 1
        finally:
            self.conn.close()

    def _on_item(self, msg, order: list, count: int) -> None:
        mavlink = self.mavlink
        self.items_got.append(msg.seq)
        if not order or msg.seq != order[0]:
            return  # not the one asked for
        if self.behaviour == 'reject':
            self._ack(mavlink.MAV_MISSION_NO_SPACE)
            return
        if (self.behaviour == 'nack_always'
                or (self.behaviour == 'nack_once' and msg.seq == 2 and not self.nacked)):
            self.nacked += 1
            self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE)
            self._request(order[0])
            return
        self.received[msg.seq] = msg
        order.pop(0)
        if order:
            if order[0] == msg.seq:
                time.sleep(0.3)  # asking again for the same item, after a timeout of its own
            self._request(order[0])
            return
        self.held = []
        for seq in range(count):
            m = self.received[seq]
            x = m.x + 5 if self.behaviour == 'corrupt' and seq == 5 else m.x
            self.held.append((seq, m.frame, m.command, m.current, m.autocontinue, m.param1,
                              m.param2, m.param3, m.param4, x, m.y, m.z, m.mission_type))
        if self.behaviour != 'no_ack':
            self._ack(mavlink.MAV_MISSION_ACCEPTED)

    def _request(self, seq: int) -> None:
        for _ in range(2 if self.behaviour == 'double_request' else 1):
            if self.behaviour == 'late_legacy':
                self.conn.mav.mission_request_send(255, 190, seq, 0)
            else:
                self.conn.mav.mission_request_int_send(255, 190, seq, 0)

    def _ack(self, code: int) -> None:
        self.conn.mav.mission_ack_send(255, 190, code, 0)


def run_fake(behaviour: str, signing_key: str = '', **kwargs):
    fake = FakeVehicle(behaviour, signing_key)
    fake.start()
    kwargs.setdefault('params', FAST)
    kwargs.setdefault('timeout_s', 10.0)
    try:
        items = twelve_item_mission()
        result = upload_mission(fake.url, items, **kwargs)
        # The download's final MISSION_ACK is sent just before upload_mission returns: let
        # the fake take it before it stops (bounded).
        deadline = time.monotonic() + 2.0
        while result.verified and fake.download_acks == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        return fake, items, result
    finally:
        fake.stop_event.set()
        fake.join(timeout=5)


def _held_equals(fake: FakeVehicle, items: list) -> bool:
    rows = [dict(zip(('seq', 'frame', 'command', 'current', 'autocontinue', 'param1',
                      'param2', 'param3', 'param4', 'x', 'y', 'z', 'mission_type'), h))
            for h in fake.held]
    return first_mismatch(items, items_from_dicts(rows)) == ''


def test_fake_vehicle_upload_is_verified():
    fake, items, result = run_fake('accept')
    assert result.success and result.verified, result
    assert fake.request_lists == 1 and fake.download_acks == 1
    assert fake.items_got == list(range(12))
    assert _held_equals(fake, items)


def test_error_ack_names_the_result_and_its_meaning():
    _, _, result = run_fake('reject')
    assert (result.success, result.error) == (False, 'rejected')
    assert result.mission_result == 'MAV_MISSION_NO_SPACE'
    assert 'MAV_MISSION_NO_SPACE (Mission items exceed storage space)' in result.message
    assert result.items_sent == 1


def test_a_booting_vehicle_is_waited_for():
    fake, items, result = run_fake('booting')
    assert result.success and result.verified, result
    assert fake.counts == 3
    assert _held_equals(fake, items)


def test_a_vehicle_without_space_is_rejected_after_the_retries():
    fake, _, result = run_fake('full')
    assert (result.success, result.error) == (False, 'rejected')
    assert result.mission_result == 'MAV_MISSION_NO_SPACE' and result.items_sent == 0
    assert fake.counts == FAST.max_retries + 1


def test_invalid_sequence_is_recovered():
    fake, items, result = run_fake('nack_once')
    assert result.success and result.verified, result
    assert fake.nacked == 1
    assert fake.items_got == [0, 1, 2, 2] + list(range(3, 12))
    assert _held_equals(fake, items)


def test_invalid_sequence_ends_the_upload_after_the_retries():
    fake, _, result = run_fake('nack_always')
    assert (result.success, result.error) == (False, 'rejected')
    assert result.mission_result == 'MAV_MISSION_INVALID_SEQUENCE'
    assert 'after 5 recovered' in result.message
    assert fake.nacked == 6


def test_legacy_requests_answered_with_int_items_after_count_resent():
    fake, items, result = run_fake('late_legacy', params=UploadConfig(heartbeat_timeout_s=2.0))
    assert result.success, result
    assert result.items_sent == 12
    assert fake.counts == 3  # the first two MISSION_COUNTs went unanswered
    assert result.elapsed_s >= 2 * 1.5  # 1.5 s per unanswered MISSION_COUNT
    sent = items_to_dicts(items)
    for seq, msg in fake.received.items():
        got = {name: getattr(msg, name) for name in sent[seq]}
        got['param4'] = None if math.isnan(got['param4']) else got['param4']
        assert got == sent[seq]
    assert sorted(fake.received) == list(range(12))
    assert _held_equals(fake, items)


def test_duplicate_requests_are_answered_once():
    fake, items, result = run_fake('double_request')
    assert result.success, result
    assert fake.items_got == list(range(12))


def test_lost_final_ack_is_decided_by_the_download():
    fake, items, result = run_fake('no_ack')
    assert result.success and result.verified, result
    assert 'MISSION_ACK did not come' in result.message
    assert fake.counts == 1
    unverified = run_fake('no_ack', params=UploadConfig(step_timeout_s=0.3, max_retries=2,
                                                        verify=False))[2]
    assert (unverified.success, unverified.error) == (False, 'timeout')
    assert 'sent no MISSION_ACK, 12 of 12 items sent, after 3 MISSION_COUNT' in unverified.message


def test_verification_names_the_first_difference():
    _, _, result = run_fake('corrupt')
    assert (result.success, result.error, result.verified) == (False, 'verify_failed', False)
    assert 'item 5 field x' in result.message and '(tolerance 1 degE7)' in result.message


def test_vehicle_without_download():
    fake, _, result = run_fake('no_download')
    assert (result.success, result.error) == (False, 'verify_failed')
    assert 'no answer from 1/1 to MISSION_REQUEST_LIST after 6 tries' in result.message
    assert fake.request_lists == 6
    unverified = run_fake('no_download', params=UploadConfig(verify=False))[2]
    assert unverified.success and not unverified.verified, unverified
    assert unverified.message.endswith('(not verified)')


def test_silent_vehicle_times_out_at_the_call_bound():
    fake, _, result = run_fake('silent', params=UploadConfig(heartbeat_timeout_s=2.0),
                               timeout_s=2.5)
    assert (result.success, result.error) == (False, 'timeout')
    assert 2.5 <= result.elapsed_s <= 2.5 + 3.0
    assert fake.counts == 2  # sent at ~0 s and again at ~1.5 s


def test_silent_vehicle_gives_up_after_the_retries():
    fake, _, result = run_fake('silent')
    assert (result.success, result.error) == (False, 'timeout')
    assert 'no MISSION_REQUEST from 1/1 after 6 MISSION_COUNT' in result.message
    assert fake.counts == 6


def test_signing():
    fake, items, result = run_fake('accept', signing_key=KEY,
                                   params=UploadConfig(signing_key=KEY))
    assert result.success and result.verified, result
    other = '17' * 32
    _, _, wrong = run_fake('accept', signing_key=KEY,
                           params=UploadConfig(signing_key=other, heartbeat_timeout_s=1.0))
    assert (wrong.success, wrong.error) == (False, 'no_vehicle')  # its heartbeats are refused
    _, _, unsigned = run_fake('accept', signing_key=KEY, timeout_s=3.0)
    assert (unsigned.success, unsigned.error) == (False, 'timeout')  # ours are refused


def test_cli_upload_each_profile(tmp_path, vehicle, capsys):
    plan = sample_plan(airborne=4)
    plan_path = tmp_path / 'plan.json'
    plan.write_json(plan_path)
    kerbs = clear_map(tmp_path, plan.origin)
    for profile in ('px4', 'ardupilot'):
        code = cli_main(['upload', '--plan', str(plan_path), '--url', vehicle.url,
                         '--profile', profile, '--timeout-s', '20', '--map', kerbs])
        out = capsys.readouterr().out
        assert code == 0, out
        assert 'verified by download' in out
        assert vehicle.holds(mission_items_from_plan(plan, 2.0, profile=profile))
    absent = f'udpout:127.0.0.1:{free_udp_port()}'
    code = cli_main(['upload', '--plan', str(plan_path), '--url', absent, '--profile', 'px4',
                     '--timeout-s', '2', '--map', kerbs])
    assert code == 1
    assert 'uav-planner upload: failed (no_vehicle): no heartbeat' in capsys.readouterr().err
    code = cli_main(['upload', '--plan', str(tmp_path / 'missing.json'), '--url', absent,
                     '--profile', 'px4'])
    assert code == 2
    assert 'cannot read' in capsys.readouterr().err


def test_proxy_is_bounded_and_relays_both_ways():
    echo = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    echo.bind(('127.0.0.1', 0))
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.settimeout(2.0)
    try:
        proxy = FaultProxy(echo.getsockname()[1], loss=0.0, duplicate=0.0, reorder=0.0,
                           max_packets=3, duration_s=20.0).start()
        client.sendto(b'ping', ('127.0.0.1', proxy.port))
        echo.settimeout(2.0)
        data, addr = echo.recvfrom(100)
        assert data == b'ping'
        echo.sendto(b'pong', addr)
        assert client.recvfrom(100)[0] == b'pong'
        client.sendto(b'last', ('127.0.0.1', proxy.port))
        echo.recvfrom(100)
        deadline = time.monotonic() + 5.0
        while proxy.running and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not proxy.running  # stopped by itself after 3 datagrams
        assert (proxy.tally.to_vehicle, proxy.tally.to_gcs, proxy.tally.forwarded) == (2, 1, 3)
        proxy.stop()
    finally:
        echo.close()
        client.close()
    with pytest.raises(InvalidInputError, match='loss'):
        FaultProxy(14550, loss=1.0)
