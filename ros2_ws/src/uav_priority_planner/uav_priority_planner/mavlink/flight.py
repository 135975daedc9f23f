"""
Fly the mission a vehicle holds and record its track (pymavlink, MAVLink 2).

The ground station side of a mission flight, for an ArduPilot Copter or a PX4 multicopter
that already holds the mission (:func:`.upload.upload_mission` put it there):

1. :func:`.upload._open`: heartbeats until the vehicle's autopilot heartbeat names it.
2. MISSION_REQUEST_LIST: the vehicle must hold ``n_items`` items (else 'no_mission' or
   'wrong_mission'); our MISSION_ACK ends that transfer.
3. MAV_CMD_SET_MESSAGE_INTERVAL for the messages below (rates in the vehicle's time, which
   is simulated time on a SITL: a SITL at speed-up 10 sends ten times as many per second).
4. Ready to arm (:func:`wait_ready`): a 3D GPS fix (GPS_RAW_INT), a home position
   (HOME_POSITION), the pre-arm checks passing (SYS_STATUS health bit
   MAV_SYS_STATUS_PREARM_CHECK, which both autopilots set) and, for ArduPilot, the EKF using
   GPS (EKF_STATUS_REPORT: attitude, horizontal velocity and absolute horizontal position
   valid, not in constant-position mode; ArduPilot's STATUSTEXT 'EKF3 IMU0 is using GPS').
   ArduPilot passes its pre-arm checks a while before its EKF uses GPS, and answers an upload
   soon after boot with MAV_MISSION_NO_SPACE: an uploader may call :func:`wait_ready` first.
5. ArduPilot: MAV_CMD_DO_SET_MODE GUIDED (custom mode 4), MAV_CMD_COMPONENT_ARM_DISARM,
   MAV_CMD_MISSION_START (which switches to AUTO, custom mode 3, and lets Copter take off
   without a raised throttle). PX4: MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_MISSION_START
   (AUTO.MISSION). Each command is sent again (confirmation + 1) while its COMMAND_ACK does
   not come; a refused mode or start is sent again, and a refused arm every
   :data:`ARM_RETRY_S` (a pre-arm check may pass soon), until ``arm_timeout_s``. When the
   start fails after the vehicle armed, it is disarmed again.
6. The flight: every GLOBAL_POSITION_INT is a sample of the track, MISSION_CURRENT (a new
   seq) and MISSION_ITEM_REACHED (a new seq) are events; it ends when the vehicle disarmed
   (HEARTBEAT base_mode without MAV_MODE_FLAG_SAFETY_ARMED after it was armed), or at
   ``mission_timeout_s``, or when ``stop_requested`` returns True (the vehicle flies on:
   nothing is sent to it then).

Times of the track are the vehicle's: GLOBAL_POSITION_INT ``time_boot_ms`` (simulated time on
a SITL), in seconds relative to t = 0, the ``time_boot_ms`` of the first GLOBAL_POSITION_INT
that arrived after the vehicle accepted MAV_CMD_MISSION_START (so the first sample has
t_s = 0; the vehicle armed a moment before and is still on the ground). An event has the
time of the last GLOBAL_POSITION_INT that arrived before it (it lags by at most one sample
period, 1 / ``position_rate_hz`` of vehicle time); events before the first sample have 0.
Both autopilots send MISSION_ITEM_REACHED once, when an item is done (after its hold time). A
'current' event lags by the vehicle's MISSION_CURRENT period: ArduPilot takes our rate, PX4
refuses SET_MESSAGE_INTERVAL for it (MAV_RESULT_FAILED) and sends it about once a second of
its time, so its 'current' events come up to 1 s (vehicle time) after the item began; the
'reached' event of the item before is the better time there. ArduPilot makes item 1 current
again when it has landed (it resets its mission), a moment before it disarms: the last
'current' event of an ArduPilot flight is that one.

Nothing the link or the vehicle does raises: every outcome is a :class:`FlightResult` with
the track recorded so far. The caller's mistakes (bad arguments) raise InvalidInputError
before anything is sent.
"""

from dataclasses import dataclass
import math
import socket
import struct
import time
from typing import Callable, Optional, Sequence

import numpy as np

from .upload import (_ask, _Failure, _Link, _mission_type_is, _open, enum_name,
                     parse_url, UploadConfig)
from ..core.errors import InvalidInputError
from ..core.mission import check_profile
from ..core.validate import integer, real

#: Seconds between arming attempts after a refusal.
ARM_RETRY_S = 1.0
#: Seconds between HOME_POSITION requests while the vehicle has none.
HOME_REQUEST_S = 2.0
#: Longest time the stream requests may take together [s] (a vehicle may not answer them).
STREAMS_BOUND_S = 5.0
#: Rate of the status messages (SYS_STATUS, GPS_RAW_INT, HOME_POSITION, BATTERY_STATUS,
#: EKF_STATUS_REPORT) [Hz], in the vehicle's time.
STATUS_RATE_HZ = 1.0
#: Receive buffer asked for [bytes]: a SITL at speed-up 10 streams thousands of messages a
#: second (PX4's offboard link), more than the default buffer holds while Python is busy.
RECEIVE_BUFFER_BYTES = 1 << 22
#: Without EXTENDED_SYS_STATE, a disarmed vehicle this close to home's altitude has landed [m].
LANDED_REL_ALT_M = 1.0

# Values of common.xml / ardupilotmega.xml enums (they equal pymavlink's constants).
_MAV_CMD_DO_SET_MODE = 176
_MAV_CMD_MISSION_START = 300
_MAV_CMD_COMPONENT_ARM_DISARM = 400
_MAV_CMD_SET_MESSAGE_INTERVAL = 511
_MAV_CMD_REQUEST_MESSAGE = 512
_MAV_RESULT_ACCEPTED = 0
_MAV_RESULT_IN_PROGRESS = 5
_MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
_MAV_MODE_FLAG_SAFETY_ARMED = 128
_MAV_LANDED_STATE_UNDEFINED = 0
_MAV_LANDED_STATE_ON_GROUND = 1
_MAV_SYS_STATUS_PREARM_CHECK = 0x10000000
_GPS_FIX_TYPE_3D_FIX = 3
_MAV_MISSION_ACCEPTED = 0
# EKF_STATUS_REPORT flags: attitude, horizontal velocity, absolute horizontal position ...
_EKF_NEEDED = 0x01 | 0x02 | 0x10
# ... and not EKF_CONST_POS_MODE (no GPS yet: the EKF holds a constant position).
_EKF_CONST_POS_MODE = 0x80
# ArduCopter custom modes.
_COPTER_GUIDED = 4
# Message ids.
_SYS_STATUS = 1
_GPS_RAW_INT = 24
_GLOBAL_POSITION_INT = 33
_MISSION_CURRENT = 42
_BATTERY_STATUS = 147
_EKF_STATUS_REPORT = 193
_HOME_POSITION = 242
_EXTENDED_SYS_STATE = 245
# PARAM_VALUE types that PX4 sends byte-wise (the int's bytes in the float).
_PX4_INT_PARAM_TYPES = {1: '<B', 2: '<b', 3: '<H', 4: '<h', 5: '<I', 6: '<i'}

# Messages every wait of this module takes in (their content is kept in the _State).
_STATE_TYPES = ('HEARTBEAT', 'GLOBAL_POSITION_INT', 'MISSION_CURRENT', 'MISSION_ITEM_REACHED',
                'EXTENDED_SYS_STATE', 'BATTERY_STATUS', 'SYS_STATUS', 'GPS_RAW_INT',
                'HOME_POSITION', 'EKF_STATUS_REPORT')


@dataclass(frozen=True)
class FlightConfig:
    """
    Bounds of a mission flight (wall seconds) and the rate of the track.

    ``ready_timeout_s`` [s] bounds the wait until the vehicle is ready to arm (GPS, EKF,
    pre-arm checks, home; see the module docstring); ``arm_timeout_s`` [s] the mode change,
    arming and mission start, refusals retried; ``mission_timeout_s`` [s] the flight from the
    accepted start until the vehicle disarmed; ``position_rate_hz`` [Hz] is the
    GLOBAL_POSITION_INT (and MISSION_CURRENT, EXTENDED_SYS_STATE) rate asked for, in the
    vehicle's time (simulated time on a SITL); ``heartbeat_timeout_s`` [s] bounds the wait for
    the vehicle's first heartbeat.

    Raises
    ------
    InvalidInputError
        If a value is not a finite number in range (the message names the field).

    """

    ready_timeout_s: float = 60.0
    arm_timeout_s: float = 20.0
    mission_timeout_s: float = 600.0
    position_rate_hz: float = 10.0
    heartbeat_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        for name, hi, unit in (('ready_timeout_s', 3600.0, 's'), ('arm_timeout_s', 3600.0, 's'),
                               ('mission_timeout_s', 86400.0, 's'),
                               ('position_rate_hz', 1000.0, 'Hz'),
                               ('heartbeat_timeout_s', 3600.0, 's')):
            object.__setattr__(self, name, real(getattr(self, name), f'FlightConfig.{name}',
                                                lo=0.0, hi=hi, lo_open=True, unit=unit))


@dataclass(frozen=True, eq=False)
class FlightResult:
    """
    Outcome of :func:`fly_mission`: how it ended and the track recorded.

    ``error`` is '' on success (the vehicle took the mission to its last item, landed and
    disarmed), else 'no_vehicle' (no heartbeat, or the link failed), 'no_mission' (the
    vehicle holds no mission), 'wrong_mission' (it holds another number of items than
    ``n_items``), 'not_ready' (not ready to arm within ``ready_timeout_s``), 'mode_refused'
    (GUIDED or the mission start refused or unanswered), 'arm_refused' (arming refused or
    unanswered within ``arm_timeout_s``), 'timeout' (not disarmed within
    ``mission_timeout_s``), 'aborted' (it disarmed before the last item, or not on the
    ground) or 'cancelled' (``stop_requested`` returned True). The message says what
    happened, with the vehicle's last STATUSTEXT on failure.

    The track, one entry per GLOBAL_POSITION_INT: ``t_s`` [s] vehicle time relative to t = 0
    (the first sample after the accepted mission start, see the module docstring),
    ``lat_deg``, ``lon_deg`` [deg], ``alt_amsl_m`` [m] (``alt``), ``rel_alt_m`` [m] above
    home (``relative_alt``). ``events``: tuple of (kind, seq, t_s), kind 'current' (a new
    MISSION_CURRENT seq) or 'reached' (MISSION_ITEM_REACHED), in the same time base.
    ``t0_boot_s`` is t = 0 as the vehicle's time since boot [s] (NaN without samples).

    ``landed``: the last EXTENDED_SYS_STATE said MAV_LANDED_STATE_ON_GROUND (a vehicle that
    never sent it: disarmed within :data:`LANDED_REL_ALT_M` of home's altitude);
    ``disarmed``: it disarmed after it was armed. ``takeoff_t_s``: first landed state other
    than on the ground, ``landed_t_s``: first on the ground after that, ``flight_time_s``:
    the disarm, all in the track's time base [s] (NaN when not seen).

    Battery (BATTERY_STATUS ``current_consumed`` [mAh] and ``battery_remaining`` [%], else
    SYS_STATUS ``battery_remaining``; NaN when not reported): ``*_start`` is the last report
    before the mission start (else the first after it), ``*_end`` the last one.

    ``home``: (lat_deg, lon_deg, alt_amsl_m) of the vehicle's HOME_POSITION, () if none came;
    ``elapsed_s`` [s] is the call's wall duration.
    """

    success: bool
    message: str
    error: str
    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_amsl_m: np.ndarray
    rel_alt_m: np.ndarray
    events: tuple
    landed: bool
    disarmed: bool
    battery_used_mah_start: float
    battery_used_mah_end: float
    battery_remaining_pct_start: float
    battery_remaining_pct_end: float
    flight_time_s: float
    elapsed_s: float
    takeoff_t_s: float = math.nan
    landed_t_s: float = math.nan
    t0_boot_s: float = math.nan
    home: tuple = ()

    @property
    def battery_used_mah(self) -> float:
        """Return the charge used between the start and the end [mAh] (NaN if unknown)."""
        return self.battery_used_mah_end - self.battery_used_mah_start

    def to_json_dict(self) -> dict:
        """Return the result as a JSON-ready dict (arrays as lists, NaN as None)."""
        def num(value):
            value = float(value)
            return None if math.isnan(value) else value

        out = {'success': self.success, 'message': self.message, 'error': self.error}
        for name in ('t_s', 'lat_deg', 'lon_deg', 'alt_amsl_m', 'rel_alt_m'):
            out[name] = [float(v) for v in getattr(self, name)]
        out['events'] = [{'kind': kind, 'seq': seq, 't_s': t} for kind, seq, t in self.events]
        out['landed'], out['disarmed'] = self.landed, self.disarmed
        for name in ('battery_used_mah_start', 'battery_used_mah_end',
                     'battery_remaining_pct_start', 'battery_remaining_pct_end',
                     'flight_time_s', 'elapsed_s', 'takeoff_t_s', 'landed_t_s', 't0_boot_s'):
            out[name] = num(getattr(self, name))
        out['home'] = list(self.home)
        return out


@dataclass(frozen=True)
class ReadyResult:
    """
    Outcome of :func:`wait_ready`.

    ``error`` is '' when the vehicle is ready to arm, else 'no_vehicle', 'not_ready' (the
    message lists what is missing and the vehicle's last STATUSTEXT) or 'cancelled';
    ``elapsed_s`` [s] is the call's wall duration.
    """

    success: bool
    message: str
    error: str
    elapsed_s: float


class _State:
    """What the vehicle reported so far, and the track once recording started."""

    def __init__(self, on_sample: Optional[Callable] = None,
                 on_event: Optional[Callable] = None) -> None:
        self.on_sample = on_sample
        self.on_event = on_event
        self.armed = None
        self.was_armed = False
        self.landed_state = None
        self.prearm_ok = False
        self.gps_fix = None
        self.ekf_flags = None
        self.home = ()
        self.used_mah = math.nan
        self.pct_battery = math.nan     # BATTERY_STATUS
        self.pct_sys = math.nan         # SYS_STATUS
        self.last_ms = None
        self.rel_alt = math.nan
        self.recording = False
        self.t0_ms = None
        self.samples = []
        self.events = []
        self.current = None
        self.reached = None
        self.highest_current = -1
        self.highest_reached = -1
        self.disarm_t = math.nan
        self.start_battery = (math.nan, math.nan)
        self.takeoff_t = math.nan
        self.landed_t = math.nan

    def disarmed(self) -> bool:
        """Return True if the vehicle disarmed after it was armed."""
        return self.was_armed and self.armed is False

    def describe(self) -> str:
        """Return the vehicle's state in a few words, for a message."""
        armed = {None: 'no heartbeat state', True: 'armed', False: 'disarmed'}[self.armed]
        landed = {None: 'landed state unknown', 0: 'landed state undefined', 1: 'on the ground',
                  2: 'in the air', 3: 'taking off', 4: 'landing'}.get(
                      self.landed_state, f'landed state {self.landed_state}')
        return (f'{armed}, {landed}, {self.rel_alt:.1f} m above home, current item '
                f'{self.current}')

    def battery(self) -> tuple:
        """Return (used mAh, remaining %) as last reported."""
        pct = self.pct_battery if not math.isnan(self.pct_battery) else self.pct_sys
        return self.used_mah, pct

    def start_recording(self) -> None:
        """Record from now on: samples, events, the battery at the start."""
        self.recording = True
        self.start_battery = self.battery()
        self.current = None
        self.reached = None

    def t_now(self) -> float:
        """Return the vehicle time of the last sample in the track's time base [s] (0 before)."""
        if self.t0_ms is None or self.last_ms is None:
            return 0.0
        return (self.last_ms - self.t0_ms) / 1000.0

    def event(self, kind: str, seq: int) -> None:
        t_s = self.t_now()
        self.events.append((kind, seq, t_s))
        if self.on_event is not None:
            self.on_event(kind, seq, t_s)

    def feed(self, msg) -> None:
        """Take in one message of :data:`_STATE_TYPES`."""
        kind = msg.get_type()
        if kind == 'HEARTBEAT':
            self.armed = bool(msg.base_mode & _MAV_MODE_FLAG_SAFETY_ARMED)
            self.was_armed = self.was_armed or self.armed
            if self.recording and self.disarmed() and math.isnan(self.disarm_t):
                self.disarm_t = self.t_now()
        elif kind == 'GLOBAL_POSITION_INT':
            self.last_ms = msg.time_boot_ms
            self.rel_alt = msg.relative_alt / 1000.0
            if not self.recording:
                return
            if self.t0_ms is None:
                self.t0_ms = msg.time_boot_ms
            sample = (self.t_now(), msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0,
                      msg.relative_alt / 1000.0)
            self.samples.append(sample)
            if self.on_sample is not None:
                self.on_sample(*sample)
        elif kind == 'MISSION_CURRENT':
            if self.recording and msg.seq != self.current:
                self.current = msg.seq
                self.highest_current = max(self.highest_current, msg.seq)
                self.event('current', msg.seq)
        elif kind == 'MISSION_ITEM_REACHED':
            if self.recording and msg.seq != self.reached:
                self.reached = msg.seq
                self.highest_reached = max(self.highest_reached, msg.seq)
                self.event('reached', msg.seq)
        elif kind == 'EXTENDED_SYS_STATE':
            self.landed_state = msg.landed_state
            if self.recording and msg.landed_state != _MAV_LANDED_STATE_UNDEFINED:
                on_ground = msg.landed_state == _MAV_LANDED_STATE_ON_GROUND
                if not on_ground and math.isnan(self.takeoff_t):
                    self.takeoff_t = self.t_now()
                elif on_ground and not math.isnan(self.takeoff_t) and math.isnan(self.landed_t):
                    self.landed_t = self.t_now()
        elif kind == 'BATTERY_STATUS':
            if msg.id == 0:
                if msg.current_consumed >= 0:
                    self.used_mah = float(msg.current_consumed)
                if msg.battery_remaining >= 0:
                    self.pct_battery = float(msg.battery_remaining)
        elif kind == 'SYS_STATUS':
            self.prearm_ok = bool(msg.onboard_control_sensors_health
                                  & _MAV_SYS_STATUS_PREARM_CHECK)
            if msg.battery_remaining >= 0:
                self.pct_sys = float(msg.battery_remaining)
        elif kind == 'GPS_RAW_INT':
            self.gps_fix = msg.fix_type
        elif kind == 'HOME_POSITION':
            self.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        elif kind == 'EKF_STATUS_REPORT':
            self.ekf_flags = msg.flags
        if self.recording and math.isnan(self.start_battery[0] + self.start_battery[1]):
            # Nothing reported before the start: the first report after it.
            used, pct = self.start_battery
            now_used, now_pct = self.battery()
            self.start_battery = (now_used if math.isnan(used) else used,
                                  now_pct if math.isnan(pct) else pct)

    def not_ready(self, profile: str) -> list:
        """Return what keeps the vehicle from being ready to arm (empty: ready)."""
        missing = []
        if self.gps_fix is None or self.gps_fix < _GPS_FIX_TYPE_3D_FIX:
            missing.append('no 3D GPS fix' + ('' if self.gps_fix is None
                                              else f' (GPS_RAW_INT fix_type {self.gps_fix})'))
        if profile == 'ardupilot':
            flags = self.ekf_flags
            if (flags is None or flags & _EKF_NEEDED != _EKF_NEEDED
                    or flags & _EKF_CONST_POS_MODE):
                missing.append('EKF not using GPS' + ('' if flags is None
                                                      else f' (flags {flags:#x})'))
        if not self.prearm_ok:
            missing.append('pre-arm checks failing')
        if not self.home:
            missing.append('no home position')
        return missing


def _enlarge_receive_buffer(link: _Link) -> None:
    """Ask for a larger socket receive buffer (best effort: the system may cap it)."""
    sock = getattr(link.conn, 'port', None)
    if isinstance(sock, socket.socket):
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        except OSError:
            pass


def _next(link: _Link, state: _State, types: Sequence[str], until: float,
          match: Optional[Callable] = None):
    """Return the next message of ``types`` that ``match`` takes (None at ``until``)."""
    listen = list(types) + [t for t in _STATE_TYPES if t not in types]
    while True:
        msg = link.wait(listen, until)
        if msg is None:
            return None
        if msg.get_type() in _STATE_TYPES:
            state.feed(msg)
        if msg.get_type() in types and (match is None or match(msg)):
            return msg


def _command(link: _Link, state: _State, command: int, params: Sequence[float],
             until: float, tries: Optional[int] = None) -> Optional[int]:
    """
    Send COMMAND_LONG ``command``; return the MAV_RESULT of its COMMAND_ACK.

    None if no final ACK came within ``tries`` sends (default: ``max_retries`` + 1), a step
    timeout each, or by ``until``; MAV_RESULT_IN_PROGRESS extends the wait.
    """
    step = link.params.step_timeout_s
    tries = link.params.max_retries + 1 if tries is None else tries
    values = list(params) + [0.0] * (7 - len(params))
    for confirmation in range(tries):
        now = time.monotonic()
        if now >= until:
            return None
        link.mav.command_long_send(link.sysid, link.compid, command, min(confirmation, 255),
                                   *values)
        wait_until = min(until, now + step)
        while True:
            ack = _next(link, state, ['COMMAND_ACK'], wait_until,
                        lambda m: m.command == command)
            if ack is None:
                break
            if ack.result == _MAV_RESULT_IN_PROGRESS:
                wait_until = min(until, time.monotonic() + step)
                continue
            return ack.result
    return None


def _result_name(result: Optional[int]) -> str:
    """Return the MAV_RESULT name of ``result``, or 'no COMMAND_ACK'."""
    return 'no COMMAND_ACK' if result is None else enum_name('MAV_RESULT', result)


def _request_streams(link: _Link, state: _State, rates: dict) -> list:
    """Ask for each message id of ``rates`` at its rate [Hz]; return the refusals as text."""
    until = time.monotonic() + STREAMS_BOUND_S
    refused = []
    for msg_id, rate_hz in rates.items():
        result = _command(link, state, _MAV_CMD_SET_MESSAGE_INTERVAL,
                          (msg_id, 1e6 / rate_hz), until, tries=2)
        if result != _MAV_RESULT_ACCEPTED:
            refused.append(f'message {msg_id}: {_result_name(result)}')
    return refused


def _status_rates(profile: str) -> dict:
    """Return the message ids (and rates) that tell whether the vehicle is ready."""
    rates = {_SYS_STATUS: STATUS_RATE_HZ, _GPS_RAW_INT: STATUS_RATE_HZ,
             _HOME_POSITION: STATUS_RATE_HZ}
    if profile == 'ardupilot':
        rates[_EKF_STATUS_REPORT] = STATUS_RATE_HZ
    return rates


def _wait_ready(link: _Link, state: _State, profile: str, timeout_s: float) -> None:
    """Wait until the vehicle is ready to arm; raise a 'not_ready' _Failure at the timeout."""
    until = time.monotonic() + timeout_s
    next_home = time.monotonic()
    while True:
        missing = state.not_ready(profile)
        if not missing:
            return
        now = time.monotonic()
        if now >= until:
            raise _Failure('not_ready', f'vehicle {link.vehicle} not ready to arm within '
                           f'{timeout_s:g} s: {", ".join(missing)}{link.text_note()}')
        if not state.home and now >= next_home:
            # A vehicle sends HOME_POSITION once it has a home: ask now and then.
            link.mav.command_long_send(link.sysid, link.compid, _MAV_CMD_REQUEST_MESSAGE, 0,
                                       _HOME_POSITION, 0, 0, 0, 0, 0, 0)
            next_home = now + HOME_REQUEST_S
        _next(link, state, _STATE_TYPES, min(until, next_home) if not state.home else until)


def _check_mission(link: _Link, n_items: int) -> None:
    """Raise a 'no_mission' or 'wrong_mission' _Failure unless the vehicle holds n_items."""
    params = link.params
    count = _ask(link, lambda: link.mav.mission_request_list_send(link.sysid, link.compid, 0),
                 ['MISSION_COUNT'], params.step_timeout_s, 'MISSION_REQUEST_LIST',
                 f'timeout: no MISSION_COUNT from {link.vehicle} after '
                 f'{params.max_retries + 1} MISSION_REQUEST_LIST', accept=_mission_type_is(0),
                 rejected=f'vehicle {link.vehicle} answered MISSION_REQUEST_LIST with ').count
    # End the transfer: the vehicle is not left waiting for our item requests.
    link.mav.mission_ack_send(link.sysid, link.compid, _MAV_MISSION_ACCEPTED, 0)
    if count == 0:
        raise _Failure('no_mission', f'vehicle {link.vehicle} holds no mission')
    if count != n_items:
        raise _Failure('wrong_mission', f'vehicle {link.vehicle} holds a mission of {count} '
                       f'items, expected {n_items}')


def _insist(link: _Link, state: _State, command: int, params: Sequence[float],
            until: float) -> Optional[int]:
    """
    Send ``command`` until accepted (again every ARM_RETRY_S) or ``until``.

    Return the last MAV_RESULT the vehicle answered, None if it never answered.
    """
    last = None
    while True:
        result = _command(link, state, command, params, until)
        if result is not None:
            last = result
        if result == _MAV_RESULT_ACCEPTED or time.monotonic() >= until:
            return last
        _next(link, state, (), min(until, time.monotonic() + ARM_RETRY_S))
        if time.monotonic() >= until:
            return last


def _start(link: _Link, state: _State, profile: str, timeout_s: float) -> None:
    """Set the mode, arm and start the mission; raise a _Failure if the vehicle refuses."""
    until = time.monotonic() + timeout_s
    vehicle = link.vehicle
    if profile == 'ardupilot':
        result = _insist(link, state, _MAV_CMD_DO_SET_MODE,
                         (_MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, _COPTER_GUIDED), until)
        if result != _MAV_RESULT_ACCEPTED:
            raise _Failure('mode_refused', f'vehicle {vehicle} refused mode GUIDED within '
                           f'{timeout_s:g} s ({_result_name(result)}){link.text_note()}')
    result = _insist(link, state, _MAV_CMD_COMPONENT_ARM_DISARM, (1,), until)
    if result != _MAV_RESULT_ACCEPTED:
        raise _Failure('arm_refused', f'vehicle {vehicle} refused to arm within {timeout_s:g} s '
                       f'({_result_name(result)}){link.text_note()}')
    # MISSION_START (first and last item 0: the whole mission) is the AUTO mode change too.
    result = _insist(link, state, _MAV_CMD_MISSION_START, (0, 0), until)
    if result != _MAV_RESULT_ACCEPTED:
        note = link.text_note()
        # Do not leave it armed on the ground (it would disarm itself later).
        _command(link, state, _MAV_CMD_COMPONENT_ARM_DISARM, (0,),
                 time.monotonic() + 2 * link.params.step_timeout_s, tries=2)
        raise _Failure('mode_refused', f'vehicle {vehicle} refused to start the mission '
                       f'within {timeout_s:g} s ({_result_name(result)}; disarmed again){note}')


def _fly(link: _Link, state: _State, timeout_s: float) -> None:
    """Follow the flight until the vehicle disarmed; raise a 'timeout' _Failure after."""
    until = time.monotonic() + timeout_s
    while not state.disarmed():
        if _next(link, state, _STATE_TYPES, until) is None:
            raise _Failure('timeout', f'timeout: vehicle {link.vehicle} not disarmed within '
                           f'{timeout_s:g} s of the mission start ({state.describe()})'
                           f'{link.text_note()}')


def _flight_result(state: _State, success: bool, message: str, error: str,
                   start: float) -> FlightResult:
    """Return the FlightResult of what ``state`` recorded."""
    track = np.array(state.samples, dtype=float).reshape(-1, 5)
    if state.landed_state is not None:
        landed = state.landed_state == _MAV_LANDED_STATE_ON_GROUND
    else:
        landed = state.disarmed() and abs(state.rel_alt) < LANDED_REL_ALT_M
    used, pct = state.battery()
    return FlightResult(
        success=success, message=message, error=error, t_s=track[:, 0].copy(),
        lat_deg=track[:, 1].copy(), lon_deg=track[:, 2].copy(),
        alt_amsl_m=track[:, 3].copy(), rel_alt_m=track[:, 4].copy(),
        events=tuple(state.events), landed=bool(landed), disarmed=state.disarmed(),
        battery_used_mah_start=state.start_battery[0], battery_used_mah_end=used,
        battery_remaining_pct_start=state.start_battery[1], battery_remaining_pct_end=pct,
        flight_time_s=state.disarm_t, elapsed_s=time.monotonic() - start,
        takeoff_t_s=state.takeoff_t, landed_t_s=state.landed_t,
        t0_boot_s=math.nan if state.t0_ms is None else state.t0_ms / 1000.0, home=state.home)


def _check_callback(value, name: str) -> None:
    """Raise InvalidInputError unless ``value`` is None or callable."""
    if value is not None and not callable(value):
        raise InvalidInputError(f'{name} must be callable or None, got {value!r}')


def fly_mission(url: str, profile: str, n_items: int, config: Optional[FlightConfig] = None,
                on_sample: Optional[Callable] = None, on_event: Optional[Callable] = None,
                stop_requested: Optional[Callable] = None) -> FlightResult:
    """
    Fly the mission the vehicle at ``url`` holds, from the ground to its disarm after landing.

    See the module docstring for the sequence and the time base.

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`.upload.parse_url` ('tcp:127.0.0.1:5760' for an
        ArduPilot SITL, 'udpin:127.0.0.1:14540' for PX4's offboard link).
    profile
        ``'ardupilot'`` (GUIDED, arm, mission start) or ``'px4'`` (arm, mission start).
    n_items
        Number of items the vehicle must hold (ArduPilot: home included), >= 1.
    config
        Bounds and rates (default: ``FlightConfig()``).
    on_sample
        Called as on_sample(t_s, lat_deg, lon_deg, alt_amsl_m, rel_alt_m) for every sample.
    on_event
        Called as on_event(kind, seq, t_s) for every event ('current', 'reached').
    stop_requested
        Polled while waiting; when it returns True the call ends with error 'cancelled' and
        the track so far (the vehicle is left as it is: in the air it flies on).

    Returns
    -------
    FlightResult
        ``success`` True when the vehicle flew to the mission's last item, landed and
        disarmed.

    Raises
    ------
    InvalidInputError
        If the URL is malformed, the profile unknown, ``n_items`` not an integer in
        [1, 65535], ``config`` not a FlightConfig or a callback not callable (nothing is sent
        then). An exception raised by a callback ends the call (the link is closed).

    """
    parse_url(url)
    check_profile(profile)
    n_items = integer(n_items, 'n_items', lo=1, hi=0xFFFF)
    if config is None:
        config = FlightConfig()
    elif not isinstance(config, FlightConfig):
        raise InvalidInputError(f'config must be a FlightConfig, got {config!r}')
    for value, name in ((on_sample, 'on_sample'), (on_event, 'on_event'),
                        (stop_requested, 'stop_requested')):
        _check_callback(value, name)
    start = time.monotonic()
    state = _State(on_sample, on_event)
    params = UploadConfig(heartbeat_timeout_s=config.heartbeat_timeout_s)
    # Each step has its own bound; this one only backs them up.
    bound = (config.heartbeat_timeout_s + config.ready_timeout_s + config.arm_timeout_s
             + config.mission_timeout_s + STREAMS_BOUND_S + 60.0)
    rates = {_GLOBAL_POSITION_INT: config.position_rate_hz,
             _MISSION_CURRENT: config.position_rate_hz,
             _EXTENDED_SYS_STATE: config.position_rate_hz,
             _BATTERY_STATUS: STATUS_RATE_HZ}
    rates.update(_status_rates(profile))
    link = None
    try:
        link = _open(url, params, start + bound, stop_requested)
        _enlarge_receive_buffer(link)
        _check_mission(link, n_items)
        _request_streams(link, state, rates)
        _wait_ready(link, state, profile, config.ready_timeout_s)
        _start(link, state, profile, config.arm_timeout_s)
        state.start_recording()
        _fly(link, state, config.mission_timeout_s)
        result = _flight_result(state, True, '', '', start)
        problems = []
        if not (state.highest_current >= n_items - 1 or state.highest_reached >= n_items - 1):
            problems.append(f'the last item {n_items - 1} was never current (highest '
                            f'{max(state.highest_current, state.highest_reached)})')
        if not result.landed:
            problems.append(f'not on the ground ({state.describe()})')
        if problems:
            raise _Failure('aborted', f'vehicle {link.vehicle} disarmed after '
                           f'{state.disarm_t:.1f} s, but {" and ".join(problems)}'
                           f'{link.text_note()}')
        message = (f'vehicle {link.vehicle} flew the mission of {n_items} items: airborne at '
                   f'{state.takeoff_t:.1f} s, landed at {state.landed_t:.1f} s, disarmed at '
                   f'{state.disarm_t:.1f} s vehicle time; {len(state.samples)} samples, '
                   f'{len(state.events)} events')
        return _flight_result(state, True, message, '', start)
    except _Failure as failure:
        return _flight_result(state, False, failure.message, failure.error, start)
    except OSError as err:
        return _flight_result(state, False, f'link error on {url}: {err}', 'no_vehicle',
                              start)
    finally:
        if link is not None:
            link.conn.close()


def wait_ready(url: str, profile: str, timeout_s: float = 60.0,
               heartbeat_timeout_s: float = 5.0,
               stop_requested: Optional[Callable] = None) -> ReadyResult:
    """
    Wait until the vehicle at ``url`` is ready to arm (see the module docstring).

    ArduPilot needs this before an upload too: soon after boot it answers MISSION_COUNT with
    MAV_MISSION_NO_SPACE.

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`.upload.parse_url`.
    profile
        ``'ardupilot'`` (its EKF must use GPS too) or ``'px4'``.
    timeout_s
        Bound of the wait after the status messages were requested [s], > 0 (the heartbeat
        wait and the requests, at most :data:`STREAMS_BOUND_S`, come before).
    heartbeat_timeout_s
        Bound of the wait for the vehicle's first heartbeat [s], > 0.
    stop_requested
        Polled while waiting; True ends the call with error 'cancelled'.

    Returns
    -------
    ReadyResult

    Raises
    ------
    InvalidInputError
        If an argument is invalid.

    """
    parse_url(url)
    check_profile(profile)
    timeout_s = real(timeout_s, 'timeout_s', lo=0.0, lo_open=True, unit='s')
    params = UploadConfig(heartbeat_timeout_s=heartbeat_timeout_s)
    _check_callback(stop_requested, 'stop_requested')
    start = time.monotonic()
    state = _State()
    link = None
    try:
        link = _open(url, params, start + heartbeat_timeout_s + STREAMS_BOUND_S + timeout_s,
                     stop_requested)
        _enlarge_receive_buffer(link)
        _request_streams(link, state, _status_rates(profile))
        _wait_ready(link, state, profile, timeout_s)
        return ReadyResult(True, f'vehicle {link.vehicle} is ready to arm', '',
                           time.monotonic() - start)
    except _Failure as failure:
        return ReadyResult(False, failure.message, failure.error, time.monotonic() - start)
    except OSError as err:
        return ReadyResult(False, f'link error on {url}: {err}', 'no_vehicle',
                           time.monotonic() - start)
    finally:
        if link is not None:
            link.conn.close()


def read_parameters(url: str, names: Sequence[str], profile: str = 'ardupilot',
                    timeout_s: float = 20.0, heartbeat_timeout_s: float = 5.0) -> dict:
    """
    Read parameters of the vehicle at ``url`` (PARAM_REQUEST_READ by name, PARAM_VALUE).

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`.upload.parse_url`.
    names
        Parameter names (1 to 16 characters each), e.g. 'WPNAV_SPEED'.
    profile
        ``'px4'`` decodes integer parameters from their bytes (PX4 sends them byte-wise in
        the float); ``'ardupilot'`` sends their values as floats.
    timeout_s
        Bound of the whole call [s], > 0.
    heartbeat_timeout_s
        Bound of the wait for the vehicle's first heartbeat [s], > 0.

    Returns
    -------
    dict
        name: value (float; NaN where the vehicle did not answer, every one without a
        vehicle).

    Raises
    ------
    InvalidInputError
        If an argument is invalid.

    """
    parse_url(url)
    check_profile(profile)
    names = list(names) if not isinstance(names, str) else [names]
    for name in names:
        if not isinstance(name, str) or not 1 <= len(name) <= 16 or not name.isascii():
            raise InvalidInputError(f'parameter name must be 1 to 16 ASCII characters, got '
                                    f'{name!r}')
    timeout_s = real(timeout_s, 'timeout_s', lo=0.0, lo_open=True, unit='s')
    params = UploadConfig(heartbeat_timeout_s=heartbeat_timeout_s, max_retries=3)
    values = {name: math.nan for name in names}
    link = None
    try:
        link = _open(url, params, time.monotonic() + timeout_s)
        for name in names:
            def send(name=name):
                link.mav.param_request_read_send(link.sysid, link.compid,
                                                 name.encode('ascii'), -1)
            try:
                msg = _ask(link, send, ['PARAM_VALUE'], params.step_timeout_s,
                           f'PARAM_REQUEST_READ {name}', f'no PARAM_VALUE {name}',
                           match=lambda m, name=name: m.param_id == name)
            except _Failure as failure:
                if failure.error != 'timeout' or time.monotonic() >= link.deadline:
                    raise
                continue
            value = float(msg.param_value)
            if profile == 'px4' and msg.param_type in _PX4_INT_PARAM_TYPES:
                fmt = _PX4_INT_PARAM_TYPES[msg.param_type]
                raw = struct.pack('<f', msg.param_value)[:struct.calcsize(fmt)]
                value = float(struct.unpack(fmt, raw)[0])
            values[name] = value
    except (_Failure, OSError):
        pass
    finally:
        if link is not None:
            link.conn.close()
    return values
