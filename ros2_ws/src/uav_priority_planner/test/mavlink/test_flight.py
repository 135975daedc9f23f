"""
Mission flights over MAVLink on loopback: argument checks, a scripted flyer, MAVSDK's vehicle.

The scripted vehicle (:class:`FakeFlyer`, pymavlink on a thread) answers what a real autopilot
answers in a flight, in fast motion: ready after a moment, arms, starts, "flies" the items
(100 ms of vehicle time per sample) and lands and disarms, or refuses on the way. MAVSDK's
MissionRawServer (:class:`VehicleProcess`) holds missions but cannot arm: the checks before
arming. Real flights on ArduCopter and PX4 SITLs are tested end to end elsewhere. Times are
asserted only as generous upper bounds of "ends within the configured bound".
"""

import math
import os
import threading
import time

import numpy as np
import pytest
from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.mission import mission_items_from_plan
from uav_priority_planner.core.plan import Plan, Waypoint
from uav_priority_planner.mavlink.flight import (FlightConfig, fly_mission, read_parameters,
                                                 wait_ready)
from uav_priority_planner.mavlink.sim_vehicle import free_udp_port, VehicleProcess
from uav_priority_planner.mavlink.upload import upload_mission

#: Short bounds for the scripted vehicle (it answers at once).
FAST = FlightConfig(ready_timeout_s=5.0, arm_timeout_s=5.0, mission_timeout_s=20.0,
                    heartbeat_timeout_s=2.0)
URL = 'udpout:127.0.0.1:9'


def mavutil2():
    """Return pymavlink's mavutil on the MAVLink 2 dialect (whoever imported it first)."""
    os.environ['MAVLINK20'] = '1'
    from pymavlink import mavutil
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != '2.0':
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def four_waypoint_mission(profile: str = 'px4') -> list:
    """Return the mission of a plan with four airborne waypoints, one with a dwell."""
    station = (0.0, 0.0, 1.5)
    flown = [Waypoint(0.0, 0.0, 41.5, 4.0), Waypoint(120.0, 0.0, 41.5, 16.0),
             Waypoint(120.0, 60.0, 41.5, 26.0, dwell_s=3.0), Waypoint(0.0, 0.0, 41.5, 40.0)]
    plan = Plan(origin=GeodeticOrigin(60.1716, 24.9443, 20.0), altitude_m=40.0,
                speed_mps=10.0, t_max_s=900.0, iw=0.5, station_m=station, link=LinkConfig(),
                waypoints=tuple([Waypoint(*station, 0.0)] + flown + [Waypoint(*station, 44.0)]),
                users=(), objective=0.0, mission_time_s=44.0, feasible=True)
    return mission_items_from_plan(plan, profile=profile)


# ---------------------------------------------------------------------------------------------
# Arguments (pure).

def test_default_config():
    config = FlightConfig()
    assert (config.ready_timeout_s, config.arm_timeout_s, config.mission_timeout_s,
            config.position_rate_hz, config.heartbeat_timeout_s) == (60.0, 20.0, 600.0, 10.0,
                                                                     5.0)


@pytest.mark.parametrize('field', ['ready_timeout_s', 'arm_timeout_s', 'mission_timeout_s',
                                   'position_rate_hz', 'heartbeat_timeout_s'])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf, '5', True, None, 1e9])
def test_invalid_config_is_named(field, value):
    with pytest.raises(InvalidInputError, match=f'^FlightConfig.{field} must be a finite '
                                                'number in '):
        FlightConfig(**{field: value})


@pytest.mark.parametrize('kwargs, match', [
    ({'url': 'nowhere'}, 'bad MAVLink URL'), ({'url': None}, 'bad MAVLink URL'),
    ({'profile': 'apm'}, "vehicle profile must be one of 'px4', 'ardupilot', got 'apm'"),
    ({'n_items': 0}, r'n_items must be an integer in \[1, 65535\], got 0'),
    ({'n_items': 3.0}, 'n_items must be an integer'), ({'n_items': True}, 'n_items'),
    ({'config': {'ready_timeout_s': 1.0}}, 'config must be a FlightConfig'),
    ({'on_sample': 3}, 'on_sample must be callable or None'),
    ({'on_event': 'print'}, 'on_event must be callable or None'),
    ({'stop_requested': True}, 'stop_requested must be callable or None'),
])
def test_invalid_arguments_raise_before_sending(kwargs, match):
    call = {'url': URL, 'profile': 'px4', 'n_items': 8}
    call.update(kwargs)
    start = time.monotonic()
    with pytest.raises(InvalidInputError, match=match):
        fly_mission(**call)
    assert time.monotonic() - start < 1.0


def test_invalid_arguments_of_the_helpers():
    with pytest.raises(InvalidInputError, match='timeout_s'):
        wait_ready(URL, 'px4', timeout_s=0.0)
    with pytest.raises(InvalidInputError, match='vehicle profile'):
        wait_ready(URL, 'PX4')
    with pytest.raises(InvalidInputError, match='UploadConfig.heartbeat_timeout_s'):
        wait_ready(URL, 'px4', heartbeat_timeout_s=-1.0)
    with pytest.raises(InvalidInputError, match='parameter name must be 1 to 16 ASCII'):
        read_parameters(URL, ['WPNAV_SPEED', 'X' * 17])
    with pytest.raises(InvalidInputError, match='parameter name'):
        read_parameters(URL, [''])


def test_no_vehicle_fails_within_the_bound():
    url = f'udpout:127.0.0.1:{free_udp_port()}'
    start = time.monotonic()
    result = fly_mission(url, 'ardupilot', 9, FlightConfig(heartbeat_timeout_s=1.0))
    assert time.monotonic() - start < 1.0 + 3.0
    assert (result.success, result.error) == (False, 'no_vehicle')
    assert result.message == f'no heartbeat from {url} within 1 s'
    assert result.t_s.shape == (0,) and result.rel_alt_m.shape == (0,)
    assert result.events == () and not result.disarmed
    assert math.isnan(result.flight_time_s) and math.isnan(result.battery_used_mah_end)
    ready = wait_ready(url, 'px4', timeout_s=5.0, heartbeat_timeout_s=1.0)
    assert (ready.success, ready.error) == (False, 'no_vehicle')
    values = read_parameters(url, ['MPC_XY_CRUISE'], profile='px4', heartbeat_timeout_s=1.0)
    assert list(values) == ['MPC_XY_CRUISE'] and math.isnan(values['MPC_XY_CRUISE'])


# ---------------------------------------------------------------------------------------------
# A scripted vehicle.

class FakeFlyer(threading.Thread):
    """
    A scripted autopilot on pymavlink that holds ``n_items`` items and flies them.

    ``profile`` 'ardupilot' (it arms only in GUIDED, sends EKF_STATUS_REPORT) or 'px4'.
    ``behaviour``: 'fly'; 'refuse_arm_twice' (MAV_RESULT_TEMPORARILY_REJECTED twice, then
    arms); 'refuse_arm' (always MAV_RESULT_DENIED with a pre-arm STATUSTEXT); 'refuse_start'
    (MISSION_START denied); 'never_lands' (flies the items, then hovers); 'early_disarm'
    (disarms in the air at item 2); 'never_ready' (no GPS fix, ever).
    Its vehicle time advances 100 ms per position sample, a sample every 10 ms of wall time;
    the flight takes ``ticks_per_item`` samples per item.
    """

    def __init__(self, n_items: int, profile: str = 'px4', behaviour: str = 'fly',
                 ticks_per_item: int = 5) -> None:
        super().__init__(daemon=True)
        self.port = free_udp_port()
        self.url = f'udpout:127.0.0.1:{self.port}'
        mavutil = mavutil2()
        self.mavlink = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(f'udpin:127.0.0.1:{self.port}',
                                               source_system=1, source_component=1)
        self.n_items = n_items
        self.profile = profile
        self.behaviour = behaviour
        self.ticks_per_item = ticks_per_item
        self.stop_event = threading.Event()
        self.commands = []          # (command, param1, param2) in arrival order
        self.mission_acks = 0
        self.armed = False
        self.mode = 0
        self.arm_refusals = 0
        self.boot_ms = 10000
        self.start_boot_ms = None   # vehicle time of the first sample after the start
        self.flight_tick = None     # None: on the ground, not started
        self.used_mah = 0.0

    def run(self) -> None:
        next_heartbeat = next_status = 0.0
        ready_at = time.monotonic() + 0.3
        deadline = time.monotonic() + 60.0
        next_sample = time.monotonic()
        try:
            while not self.stop_event.is_set() and time.monotonic() < deadline:
                now = time.monotonic()
                ready = now >= ready_at and self.behaviour != 'never_ready'
                if now >= next_heartbeat:
                    self._heartbeat()
                    next_heartbeat = now + 0.1
                if now >= next_status:
                    self._status(ready)
                    next_status = now + 0.05
                if now >= next_sample:
                    self._tick()
                    next_sample = now + 0.01
                msg = self.conn.recv_match(type=['COMMAND_LONG', 'MISSION_REQUEST_LIST',
                                                 'MISSION_ACK'], blocking=True, timeout=0.005)
                if msg is not None:
                    self._on(msg, ready)
        finally:
            self.conn.close()

    def _heartbeat(self) -> None:
        mavlink = self.mavlink
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA if self.profile == 'ardupilot'
                     else mavlink.MAV_AUTOPILOT_PX4)
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, autopilot, base, self.mode,
                                     mavlink.MAV_STATE_ACTIVE if self.armed
                                     else mavlink.MAV_STATE_STANDBY)

    def _status(self, ready: bool) -> None:
        mav = self.conn.mav
        prearm = self.mavlink.MAV_SYS_STATUS_PREARM_CHECK
        remaining = int(round(100 - self.used_mah / 50.0))
        mav.sys_status_send(prearm, prearm, prearm if ready else 0, 0, 12000, 100, remaining,
                            0, 0, 0, 0, 0, 0)
        mav.gps_raw_int_send(0, 3 if ready else 1, 0, 0, 0, 100, 100, 0, 0, 10)
        if ready:
            mav.home_position_send(601716000, 249443000, 21500, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
        if self.profile == 'ardupilot':
            mav.ekf_status_report_send(0x33f if ready else 0xa7, 0, 0, 0, 0, 0)
        mav.battery_status_send(0, 0, 0, 2000, [12000] + [65535] * 9, 1000,
                                int(self.used_mah), -1, remaining)

    def _tick(self) -> None:
        """Advance the vehicle time by 100 ms: one sample, the flight's progress."""
        mav = self.conn.mav
        self.boot_ms += 100
        landed = self.mavlink.MAV_LANDED_STATE_ON_GROUND
        rel_mm = 0
        tick = self.flight_tick
        if tick is not None:
            if self.start_boot_ms is None:
                self.start_boot_ms = self.boot_ms
            self.used_mah += 2.0
            item, step = divmod(tick, self.ticks_per_item)
            landing = item >= self.n_items
            if self.behaviour == 'never_lands':
                landing = False
                item = min(item, self.n_items - 1)
            if step == 0 and item < self.n_items:
                mav.mission_current_send(item)
                if item > 0:
                    mav.mission_item_reached_send(item - 1)
            if landing and step == 0 and item == self.n_items:
                mav.mission_item_reached_send(self.n_items - 1)
            if tick >= 2 and not (landing and step >= 2):
                landed = self.mavlink.MAV_LANDED_STATE_IN_AIR
                rel_mm = 30000
            if self.behaviour == 'early_disarm' and item == 2:
                self.armed, self.flight_tick = False, None
                self._heartbeat()
            elif landing and step == 4:
                self.armed, self.flight_tick = False, None
                rel_mm = 0
                mav.extended_sys_state_send(0, landed)
                self._heartbeat()
            else:
                self.flight_tick += 1
        mav.global_position_int_send(self.boot_ms, 601716000 + (tick or 0), 249443000,
                                     21500 + rel_mm, rel_mm, 0, 0, 0, 0)
        mav.extended_sys_state_send(0, landed)

    def _on(self, msg, ready: bool) -> None:
        mavlink = self.mavlink
        kind = msg.get_type()
        if kind == 'MISSION_REQUEST_LIST':
            self.conn.mav.mission_count_send(255, 190, self.n_items, 0)
            return
        if kind == 'MISSION_ACK':
            self.mission_acks += 1
            return
        self.commands.append((msg.command, msg.param1, msg.param2))
        result = mavlink.MAV_RESULT_ACCEPTED
        if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 == 1:
            refuse = (self.behaviour == 'refuse_arm'
                      or (self.behaviour == 'refuse_arm_twice' and self.arm_refusals < 2)
                      or (self.profile == 'ardupilot' and self.mode != 4) or not ready)
            if refuse:
                self.arm_refusals += 1
                self.conn.mav.statustext_send(mavlink.MAV_SEVERITY_CRITICAL,
                                              b'PreArm: Need Position Estimate')
                result = (mavlink.MAV_RESULT_DENIED if self.behaviour == 'refuse_arm'
                          else mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            else:
                self.armed = True
        elif msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = False
        elif msg.command == mavlink.MAV_CMD_DO_SET_MODE:
            self.mode = int(msg.param2)
        elif msg.command == mavlink.MAV_CMD_MISSION_START:
            if self.behaviour == 'refuse_start' or not self.armed:
                result = mavlink.MAV_RESULT_DENIED
            else:
                self.flight_tick = 0
        self.conn.mav.command_ack_send(msg.command, result, 0, 0, 255, 190)
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self._heartbeat()


def fly_fake(n_items: int = 8, profile: str = 'px4', behaviour: str = 'fly',
             config: FlightConfig = FAST, **kwargs):
    fake = FakeFlyer(n_items, profile, behaviour)
    fake.start()
    try:
        return fake, fly_mission(fake.url, profile, n_items, config, **kwargs)
    finally:
        fake.stop_event.set()
        fake.join(timeout=5)


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_a_flight_is_recorded_in_vehicle_time(profile):
    samples, events = [], []
    fake, result = fly_fake(8, profile, on_sample=lambda *s: samples.append(s),
                            on_event=lambda *e: events.append(e))
    assert result.success, result
    assert result.error == '' and result.landed and result.disarmed
    assert 'flew the mission of 8 items' in result.message
    # The order a real autopilot needs: ArduPilot GUIDED before arming; both start last.
    arm, start, guided = 400, 300, (176, 1.0, 4.0)
    commands = [c for c in fake.commands if c[0] not in (511, 512)]
    expected = [(arm, 1.0, 0.0), (start, 0.0, 0.0)]
    if profile == 'ardupilot':
        expected.insert(0, guided)
    assert commands == expected
    assert fake.mission_acks == 1       # the MISSION_COUNT check ended its transfer
    # t = 0 is the first sample after the accepted start; vehicle time, 0.1 s a sample.
    assert result.t0_boot_s == fake.start_boot_ms / 1000.0
    assert result.t_s[0] == 0.0
    assert np.allclose(np.diff(result.t_s), 0.1)
    assert len(samples) == len(result.t_s) > 40
    assert [s[0] for s in samples] == list(result.t_s)
    assert np.allclose(result.lat_deg, 60.1716 + np.arange(len(result.t_s)) * 1e-7)
    assert np.all(result.lon_deg == 24.9443)
    assert result.rel_alt_m.max() == 30.0
    assert np.allclose(result.alt_amsl_m - result.rel_alt_m, 21.5)
    # Item k is current from sample 5 k (k - 1 reached then), the landing ends at sample
    # 44; an event has the time of the sample before it (sent after it), 0 before the first.
    assert tuple(events) == result.events
    assert [s for k, s, _ in result.events if k == 'current'] == list(range(8))
    assert [s for k, s, _ in result.events if k == 'reached'] == list(range(8))
    for kind, seq, t_s in result.events:
        k = seq + (kind == 'reached')
        assert t_s == pytest.approx(max(0.0, 0.5 * k - 0.1), abs=1e-9), (kind, seq)
    assert result.takeoff_t_s == pytest.approx(0.2, abs=1e-9)
    assert result.landed_t_s == pytest.approx(4.2, abs=1e-9)
    assert result.flight_time_s == pytest.approx(4.3, abs=1e-9)
    assert result.home == (60.1716, 24.9443, 21.5)
    assert result.battery_used_mah_start == 0.0
    assert result.battery_used_mah_end > 50.0
    assert result.battery_used_mah == result.battery_used_mah_end
    assert result.battery_remaining_pct_start == 100.0
    assert result.battery_remaining_pct_end < 100.0
    data = result.to_json_dict()
    assert data['t_s'] == list(result.t_s) and data['events'][0]['kind'] == 'current'
    assert data['error'] == '' and data['home'] == [60.1716, 24.9443, 21.5]


def test_a_refused_arm_is_retried():
    fake, result = fly_fake(behaviour='refuse_arm_twice')
    assert result.success, result
    assert fake.arm_refusals == 2
    assert [c[0] for c in fake.commands if c[0] not in (511, 512)] == [400, 400, 400, 300]


def test_arm_refused_names_the_result_and_the_vehicle_text():
    config = FlightConfig(arm_timeout_s=1.5, heartbeat_timeout_s=2.0)
    start = time.monotonic()
    fake, result = fly_fake(profile='ardupilot', behaviour='refuse_arm', config=config)
    assert time.monotonic() - start < 2.0 + 5.0 + 1.5 + 3.0
    assert (result.success, result.error) == (False, 'arm_refused')
    assert result.message.startswith('vehicle 1/1 refused to arm within 1.5 s '
                                     '(MAV_RESULT_DENIED)')
    assert result.message.endswith("vehicle said: 'PreArm: Need Position Estimate'")
    assert fake.arm_refusals >= 2 and not result.disarmed and result.t_s.size == 0


def test_a_refused_start_disarms_again():
    fake, result = fly_fake(behaviour='refuse_start',
                            config=FlightConfig(arm_timeout_s=1.0, heartbeat_timeout_s=2.0))
    assert (result.success, result.error) == (False, 'mode_refused')
    assert 'refused to start the mission' in result.message
    assert 'MAV_RESULT_DENIED; disarmed again' in result.message
    assert fake.commands[-1][:2] == (400, 0.0) and not fake.armed


def test_not_ready_lists_what_is_missing():
    config = FlightConfig(ready_timeout_s=0.5, heartbeat_timeout_s=2.0)
    fake, result = fly_fake(profile='ardupilot', behaviour='never_ready', config=config)
    assert (result.success, result.error) == (False, 'not_ready')
    assert result.message == ('vehicle 1/1 not ready to arm within 0.5 s: no 3D GPS fix '
                              '(GPS_RAW_INT fix_type 1), EKF not using GPS (flags 0xa7), '
                              'pre-arm checks failing, no home position')
    assert not [c for c in fake.commands if c[0] == 400]     # never tried to arm


def test_wait_ready_on_a_ready_and_a_booting_vehicle():
    fake = FakeFlyer(8, 'ardupilot')
    fake.start()
    try:
        result = wait_ready(fake.url, 'ardupilot', timeout_s=5.0)
    finally:
        fake.stop_event.set()
        fake.join(timeout=5)
    assert result.success and result.error == '' and result.message == (
        'vehicle 1/1 is ready to arm'), result
    fake = FakeFlyer(8, 'px4', 'never_ready')
    fake.start()
    try:
        result = wait_ready(fake.url, 'px4', timeout_s=0.5)
    finally:
        fake.stop_event.set()
        fake.join(timeout=5)
    assert (result.success, result.error) == (False, 'not_ready')
    assert 'no 3D GPS fix' in result.message and 'EKF' not in result.message


def test_mission_timeout_keeps_the_track():
    config = FlightConfig(mission_timeout_s=1.0, heartbeat_timeout_s=2.0)
    fake, result = fly_fake(behaviour='never_lands', config=config)
    assert (result.success, result.error) == (False, 'timeout')
    assert result.message.startswith('timeout: vehicle 1/1 not disarmed within 1 s of the '
                                     'mission start (armed, in the air, 30.0 m above home, '
                                     'current item 7)')
    assert result.t_s.size > 20 and not result.disarmed and not result.landed
    assert math.isnan(result.flight_time_s)


def test_a_disarm_in_the_air_is_aborted():
    fake, result = fly_fake(behaviour='early_disarm')
    assert (result.success, result.error) == (False, 'aborted')
    assert 'the last item 7 was never current (highest 2)' in result.message
    assert 'not on the ground' in result.message
    assert result.disarmed and not result.landed


def test_cancel_ends_the_flight_with_the_track_so_far():
    samples = []

    def stop() -> bool:
        return len(samples) >= 10

    fake, result = fly_fake(on_sample=lambda *s: samples.append(s), stop_requested=stop)
    assert (result.success, result.error) == (False, 'cancelled')
    assert 10 <= result.t_s.size <= 12


def test_a_wrong_mission_is_named():
    fake = FakeFlyer(5)
    fake.start()
    try:
        result = fly_mission(fake.url, 'px4', 8, FAST)
        # fly_mission returns once its MISSION_ACK is sent: let the fake read it (a loaded
        # machine stopped it first once), within a bound.
        until = time.monotonic() + 5.0
        while fake.mission_acks == 0 and time.monotonic() < until:
            time.sleep(0.01)
    finally:
        fake.stop_event.set()
        fake.join(timeout=5)
    assert (result.error, result.message) == (
        'wrong_mission', 'vehicle 1/1 holds a mission of 5 items, expected 8')
    assert fake.mission_acks == 1 and not fake.commands


# ---------------------------------------------------------------------------------------------
# MAVSDK's vehicle: holds missions, cannot arm.

@pytest.fixture
def vehicle(tmp_path):
    with VehicleProcess(tmp_path / 'received.json', duration_s=60.0, missions=0) as sim:
        yield sim


def test_mavsdk_vehicle_without_mission_fails_fast(vehicle):
    start = time.monotonic()
    result = fly_mission(vehicle.url, 'px4', 8, FlightConfig(heartbeat_timeout_s=5.0))
    assert time.monotonic() - start < 5.0 + 3.0
    assert (result.success, result.error) == (False, 'no_mission')
    assert result.message == 'vehicle 1/1 holds no mission'


def test_mavsdk_vehicle_is_never_ready(vehicle):
    items = four_waypoint_mission('px4')
    assert len(items) == 7
    uploaded = upload_mission(vehicle.url, items, timeout_s=20.0)
    assert uploaded.success, uploaded
    config = FlightConfig(ready_timeout_s=1.0, heartbeat_timeout_s=5.0)
    wrong = fly_mission(vehicle.url, 'px4', 8, config)
    assert (wrong.error, wrong.message) == ('wrong_mission',
                                            'vehicle 1/1 holds a mission of 7 items, expected 8')
    start = time.monotonic()
    result = fly_mission(vehicle.url, 'px4', 7, config)
    # Heartbeat, the stream requests (bounded), the ready wait.
    assert time.monotonic() - start < 5.0 + 5.0 + 1.0 + 3.0
    assert (result.success, result.error) == (False, 'not_ready')
    assert result.message.startswith('vehicle 1/1 not ready to arm within 1 s: no 3D GPS fix')
    assert 'no home position' in result.message
    assert result.t_s.size == 0 and not result.disarmed
