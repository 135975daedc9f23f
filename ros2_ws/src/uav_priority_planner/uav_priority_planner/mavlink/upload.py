"""
Talk to a vehicle over the MAVLink mission protocol (pymavlink, MAVLink 2).

The ground station side of https://mavlink.io/en/services/mission.html, for mission_type 0:

- :func:`upload_mission`: heartbeats until the vehicle's autopilot heartbeat names its system
  and component, MISSION_COUNT, one MISSION_ITEM_INT for each MISSION_REQUEST_INT (or the
  deprecated MISSION_REQUEST) in whatever order the vehicle asks, its MISSION_ACK; then, by
  default, the mission is downloaded back and compared item by item (:func:`first_mismatch`):
  success means that the vehicle holds the mission.
- :func:`download_mission`: MISSION_REQUEST_LIST, MISSION_COUNT, one MISSION_REQUEST_INT per
  item, our MISSION_ACK.
- :func:`clear_mission` (MISSION_CLEAR_ALL), :func:`set_current_item` (MISSION_SET_CURRENT,
  answered by MISSION_CURRENT) and :func:`follow_progress` (MISSION_CURRENT and
  MISSION_ITEM_REACHED as events).

Timeouts and retries are QGroundControl's (:class:`UploadConfig`). Where we wait for an answer
to a message of ours (MISSION_REQUEST_LIST, MISSION_REQUEST_INT, MISSION_CLEAR_ALL,
MISSION_SET_CURRENT), we send it again after the timeout, at most ``max_retries`` times.
During an upload the vehicle drives the transfer and re-requests what it missed, so items are
never sent unrequested: a repeated request within half the item timeout of our answer is taken
as a duplicate on the link and not answered again (two answers double the traffic on a lossy
link, and a vehicle that appended items without checking seq would hold one twice). When the
vehicle is silent for a step timeout before the first request, or after it gave up
mid-transfer, the transfer is started again with MISSION_COUNT, at most ``max_retries`` times.
When every item went out but the vehicle's MISSION_ACK did not come, the download decides.
MAV_MISSION_INVALID_SEQUENCE is recoverable (the vehicle asks again), ``max_retries`` times;
any other error ACK ends the transfer with its name and meaning.

Every outcome is a result object; nothing the link or the vehicle does raises. The caller's
mistakes (bad items, bad parameters) raise InvalidInputError before anything is sent.
"""

from dataclasses import dataclass, replace
import math
import os
import re
import struct
import time
from typing import Callable, Iterator, Optional, Sequence

from ..core.errors import InvalidInputError
from ..core.mission import held_by_ardupilot, MissionItem, PROFILES
from ..core.validate import boolean, choice, integer, real

#: Our MAVLink system and component ids (a ground station: MAV_COMP_ID_MISSIONPLANNER).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190
#: Seconds between our heartbeats.
HEARTBEAT_PERIOD_S = 1.0
#: Largest difference of latitude/longitude (x, y) a download may show [degE7] (1e-7 deg).
LATLON_TOLERANCE_DEGE7 = 1
#: Largest difference of altitude (z) a download may show [m] ...
ALTITUDE_TOLERANCE_M = 0.01
# ... plus this fraction of z: float32 keeps about 7 digits (1 mm at 10 km).
_ALTITUDE_REL_TOL = 1e-6

# URL schemes passed to pymavlink, with 'scheme:host:port' or 'scheme://host:port'.
_URL_RE = re.compile(r'^(udpin|udpout|udp|udpbcast|tcp|tcpin):(?://)?([^:/\s]+):(\d{1,5})$')

# Values of common.xml enums used here (they equal pymavlink's mavutil.mavlink constants).
_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8
_MAV_COMP_ID_AUTOPILOT1 = 1
_MAV_MISSION_ACCEPTED = 0
_MAV_MISSION_INVALID_SEQUENCE = 13
# A frame and its _INT twin mean the same (ArduPilot answers a download with the plain one).
_FRAME_TWINS = {0: 5, 3: 6, 10: 11}
# Fields compared after a download; ``current`` is the vehicle's state, not mission content.
_EXACT_FIELDS = ('seq', 'frame', 'command', 'autocontinue', 'mission_type')
_PARAM_FIELDS = ('param1', 'param2', 'param3', 'param4')


@dataclass(frozen=True)
class UploadConfig:
    """
    Timeouts, retries and options of the mission protocol (defaults: QGroundControl's).

    ``step_timeout_s`` [s] bounds the wait for the answer to one protocol step: the first
    request after MISSION_COUNT, the next request (or the ACK) after an item, MISSION_COUNT
    after MISSION_REQUEST_LIST, the ACK of MISSION_CLEAR_ALL, MISSION_CURRENT after
    MISSION_SET_CURRENT. ``item_timeout_s`` [s] bounds the wait for one requested item of a
    download. ``max_retries`` is how often a step is repeated after its timeout (and how many
    MAV_MISSION_INVALID_SEQUENCE answers an upload survives). ``heartbeat_timeout_s`` [s]
    bounds the wait for the vehicle's first heartbeat. ``verify``: download the mission after
    an accepted upload and succeed only if it matches. ``profile``: what the vehicle keeps of
    each item, for that comparison: '' or 'px4' (every field as sent: PX4, MAVSDK) or
    'ardupilot' (item 0 is a home position that the vehicle replaces with its own, not
    compared; the others as ArduPilot stores them, :func:`.held_by_ardupilot`).
    ``signing_key``: '' (no signing) or 64 hex digits, the 32-byte MAVLink 2 signing key;
    then our messages are signed and only correctly signed ones are accepted.
    ``target_system``: the vehicle's MAVLink system id (1-255), the one vehicle of the link
    that is talked to (several may share one link, e.g. a fleet behind one router); 0: the
    first autopilot heard.

    Raises
    ------
    InvalidInputError
        If a value is not of its type or out of range (the message names the field).

    """

    step_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    max_retries: int = 5
    heartbeat_timeout_s: float = 3.0
    verify: bool = True
    profile: str = ''
    signing_key: str = ''
    target_system: int = 0

    def __post_init__(self) -> None:
        setattr_ = object.__setattr__
        for name in ('step_timeout_s', 'item_timeout_s', 'heartbeat_timeout_s'):
            setattr_(self, name, real(getattr(self, name), f'UploadConfig.{name}', lo=0.0,
                                      hi=3600.0, lo_open=True, unit='s'))
        setattr_(self, 'max_retries', integer(self.max_retries, 'UploadConfig.max_retries',
                                              lo=0, hi=100))
        setattr_(self, 'verify', boolean(self.verify, 'UploadConfig.verify'))
        setattr_(self, 'target_system', integer(self.target_system, 'UploadConfig.target_system',
                                                lo=0, hi=255))
        choice(self.profile, 'UploadConfig.profile', ('',) + PROFILES)
        key = self.signing_key
        if not isinstance(key, str) or (key and not re.fullmatch(r'[0-9a-fA-F]{64}', key)):
            shown = f'{len(key)} characters' if isinstance(key, str) else repr(key)
            raise InvalidInputError('UploadConfig.signing_key must be empty or 64 hex digits '
                                    f'(a 32-byte key), got {shown}')

    def key_bytes(self) -> Optional[bytes]:
        """Return the signing key as 32 bytes, or None without signing."""
        return bytes.fromhex(self.signing_key) if self.signing_key else None


@dataclass(frozen=True)
class UploadResult:
    """
    Outcome of :func:`upload_mission` (and of :func:`clear_mission`, :func:`set_current_item`).

    ``error`` is '' on success, else 'bad_url', 'no_vehicle' (no heartbeat, or the link
    cannot be opened or fails), 'rejected' (the vehicle answered an error MISSION_ACK;
    ``mission_result`` holds its MAV_MISSION_RESULT name), 'timeout' (the vehicle stopped
    answering within the retries, or the call's bound passed), 'verify_failed' (the upload
    was accepted but the mission downloaded back differs or could not be downloaded; the
    message names the first differing item and field) or 'cancelled' (``stop_requested``
    returned True). ``items_sent`` counts the distinct items the vehicle requested and got;
    ``verified`` is True when a download matched; ``elapsed_s`` is the call's duration [s].
    """

    success: bool
    message: str
    items_sent: int
    error: str
    elapsed_s: float
    verified: bool = False
    mission_result: str = ''


@dataclass(frozen=True)
class DownloadResult:
    """
    Outcome of :func:`download_mission`: the vehicle's mission, seq 0..n-1.

    ``error`` is '' on success, else 'bad_url', 'no_vehicle', 'rejected' (an error
    MISSION_ACK), 'timeout' or 'invalid_item' (the vehicle sent an item out of range).
    """

    success: bool
    message: str
    items: tuple
    error: str
    elapsed_s: float


@dataclass(frozen=True)
class ProgressEvent:
    """
    One event of :func:`follow_progress`.

    ``kind`` is 'current' (MISSION_CURRENT with a new seq), 'reached' (MISSION_ITEM_REACHED)
    or 'end' (the last event, always exactly one: ``message`` says why, ``error`` is '' when
    the mission was seen to finish, else 'bad_url', 'no_vehicle', 'timeout' or 'cancelled').
    ``seq`` is the
    item (-1 for 'end'); ``elapsed_s`` [s] is measured from the call.
    """

    kind: str
    seq: int
    elapsed_s: float
    message: str = ''
    error: str = ''


def parse_url(url: str) -> str:
    """
    Return ``url`` as a pymavlink device string ('udpout:127.0.0.1:14540').

    Parameters
    ----------
    url
        'udpin', 'udpout', 'udp', 'udpbcast', 'tcp' or 'tcpin', then ':host:port' or
        '://host:port' (as MAVSDK writes it); port in [1, 65535].

    Raises
    ------
    InvalidInputError
        If the URL is not of that form.

    """
    match = _URL_RE.match(url.strip()) if isinstance(url, str) else None
    if match is None or not 1 <= int(match.group(3)) <= 65535:
        raise InvalidInputError(
            f'bad MAVLink URL {url!r}: expected scheme:host:port or scheme://host:port with '
            'scheme udpin, udpout, udp, udpbcast, tcp or tcpin and port 1..65535')
    scheme, host, port = match.groups()
    return f'{scheme}:{host}:{int(port)}'


def _mavutil():
    """Import pymavlink's mavutil with the MAVLink 2 dialect selected."""
    os.environ['MAVLINK20'] = '1'
    from pymavlink import mavutil
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != '2.0':
        # Imported earlier in this process without MAVLINK20: load the v2.0 dialect now.
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def mission_result_name(code: int) -> str:
    """
    Return the MAV_MISSION_RESULT enum name of ``code`` (e.g. 'MAV_MISSION_INVALID_SEQUENCE').

    Parameters
    ----------
    code
        A MISSION_ACK ``type``.

    """
    return enum_name('MAV_MISSION_RESULT', code)


def enum_name(enum: str, code: int) -> str:
    """Return the name of value ``code`` of the MAVLink enum ``enum``, or 'unknown ENUM code'."""
    entry = _mavutil().mavlink.enums[enum].get(code)
    return entry.name if entry is not None else f'unknown {enum} {code}'


def _result_text(code: int) -> str:
    """Return 'NAME (meaning)' of a MAV_MISSION_RESULT."""
    entry = _mavutil().mavlink.enums['MAV_MISSION_RESULT'].get(code)
    if entry is None:
        return f'unknown MAV_MISSION_RESULT {code}'
    meaning = entry.description.strip().rstrip('.')
    return f'{entry.name} ({meaning})' if meaning else entry.name


def _float32(value: float) -> float:
    """Return ``value`` rounded to float32, as on the wire."""
    try:
        return struct.unpack('<f', struct.pack('<f', value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def first_mismatch(sent: Sequence[MissionItem], held: Sequence[MissionItem],
                   profile: str = '') -> str:
    """
    Return '' if ``held`` is what the vehicle keeps of ``sent``, else the first difference.

    Equal means: as many items; seq, command, autocontinue and mission_type equal; frame equal
    or its _INT twin; x and y within :data:`LATLON_TOLERANCE_DEGE7`; z within
    :data:`ALTITUDE_TOLERANCE_M`; params equal in float32 or both NaN. ``current`` is not
    compared (it is the vehicle's state).

    Parameters
    ----------
    sent
        The mission uploaded.
    held
        The mission downloaded from the vehicle.
    profile
        '' or 'px4': the vehicle keeps every item as sent. 'ardupilot': item 0 is the home
        position the vehicle replaces (not compared), and every other item must be as sent
        or as ArduPilot's mission storage keeps it (:func:`.held_by_ardupilot`); the
        message names the difference from the latter.

    """
    if len(sent) != len(held):
        return f'the vehicle holds {len(held)} items, {len(sent)} were sent'
    ardupilot = profile == 'ardupilot'
    for index, (want, got) in enumerate(zip(sent, held)):
        if ardupilot and index == 0:
            continue
        differs = _item_mismatch(index, want, got, 'sent')
        if differs and ardupilot:
            differs = _item_mismatch(index, held_by_ardupilot(want), got,
                                     'sent, as ArduPilot keeps it,')
        if differs:
            return differs
    return ''


def _item_mismatch(index: int, want: MissionItem, got: MissionItem, expected: str) -> str:
    """Return '' if ``got`` is ``want`` within tolerance, else its first difference."""
    for name in _EXACT_FIELDS:
        a, b = getattr(want, name), getattr(got, name)
        if name == 'frame':
            a, b = _FRAME_TWINS.get(a, a), _FRAME_TWINS.get(b, b)
        if a != b:
            return (f'item {index} field {name}: {expected} {getattr(want, name)}, the vehicle '
                    f'holds {getattr(got, name)}')
    for name in ('x', 'y'):
        a, b = getattr(want, name), getattr(got, name)
        if abs(a - b) > LATLON_TOLERANCE_DEGE7:
            return (f'item {index} field {name}: {expected} {a}, the vehicle holds {b} '
                    f'(tolerance {LATLON_TOLERANCE_DEGE7} degE7)')
    if not abs(want.z - got.z) <= ALTITUDE_TOLERANCE_M + _ALTITUDE_REL_TOL * abs(want.z):
        return (f'item {index} field z: {expected} {want.z!r} m, the vehicle holds {got.z!r} m '
                f'(tolerance {ALTITUDE_TOLERANCE_M} m)')
    for name in _PARAM_FIELDS:
        a, b = _float32(getattr(want, name)), _float32(getattr(got, name))
        if not (a == b or (math.isnan(a) and math.isnan(b))):
            return f'item {index} field {name}: {expected} {a!r}, the vehicle holds {b!r}'
    return ''


def _check_items(items: Sequence[MissionItem]) -> list:
    """Return ``items`` as a list, checked to be MissionItems seq 0..n-1 of one mission type."""
    items = list(items)
    for index, item in enumerate(items):
        if not isinstance(item, MissionItem):
            raise InvalidInputError(f'item {index} is not a MissionItem: {item!r}')
        if item.seq != index:
            raise InvalidInputError(f'item {index} has seq {item.seq}, expected {index}')
        if item.mission_type != items[0].mission_type:
            raise InvalidInputError(
                f'item {index} has mission_type {item.mission_type}, item 0 has '
                f'{items[0].mission_type}')
    return items


def _check_timeout(value) -> float:
    """Return the bound of a whole call [s], checked: a finite number > 0."""
    return real(value, 'timeout_s', lo=0.0, lo_open=True, unit='s')


def _params(params: Optional[UploadConfig], heartbeat_timeout_s: Optional[float]):
    """Return the parameters to use (``heartbeat_timeout_s`` overrides ``params``')."""
    if params is None:
        params = UploadConfig()
    elif not isinstance(params, UploadConfig):
        raise InvalidInputError(f'params must be an UploadConfig, got {params!r}')
    if heartbeat_timeout_s is not None:
        # UploadConfig checks it, as for every other field.
        params = replace(params, heartbeat_timeout_s=heartbeat_timeout_s)
    return params


class _Failure(Exception):
    """Ends an operation early with (error, message); caught inside this module only."""

    def __init__(self, error: str, message: str, mission_result: str = '') -> None:
        super().__init__(message)
        self.error = error
        self.message = message
        self.mission_result = mission_result


def _no_report(_stage: str, _done: int, _total: int) -> None:
    return None


def _never() -> bool:
    return False


class _Link:
    """An open connection to one vehicle: heartbeats, filtered receive, the deadline."""

    def __init__(self, conn, mavlink, url: str, params: UploadConfig, deadline: float) -> None:
        self.conn = conn
        self.mavlink = mavlink
        self.mav = conn.mav
        self.url = url
        self.params = params
        self.deadline = deadline
        self.next_heartbeat = time.monotonic()
        self.sysid = 0
        self.compid = 0
        self.last_text = ''
        #: Called as report(stage, done, total) as the transfer goes on.
        self.report: Callable = _no_report
        #: Returns True when the caller wants the operation to stop.
        self.stop_requested: Callable = _never

    def heartbeat_if_due(self) -> None:
        """Send our heartbeat if a period has passed since the last one."""
        now = time.monotonic()
        if now >= self.next_heartbeat:
            self.mav.heartbeat_send(_MAV_TYPE_GCS, _MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.next_heartbeat = now + HEARTBEAT_PERIOD_S

    def find_vehicle(self) -> None:
        """Wait for the vehicle's autopilot heartbeat and take its system and component."""
        wait_s = self.params.heartbeat_timeout_s
        until = min(time.monotonic() + wait_s, self.deadline)
        while True:
            self.heartbeat_if_due()
            if self.stop_requested():
                raise _Failure('cancelled', 'cancelled by the caller (waiting for the vehicle)')
            now = time.monotonic()
            if now >= until:
                which = (f' of system {self.params.target_system}'
                         if self.params.target_system else '')
                raise _Failure('no_vehicle', f'no heartbeat{which} from {self.url} within '
                               f'{wait_s:g} s')
            msg = self.conn.recv_match(type=['HEARTBEAT'], blocking=True,
                                       timeout=min(until, self.next_heartbeat) - now)
            if msg is None or msg.get_srcSystem() == GCS_SYSTEM_ID or msg.type == _MAV_TYPE_GCS:
                continue
            if self.params.target_system and msg.get_srcSystem() != self.params.target_system:
                continue
            if (msg.autopilot != _MAV_AUTOPILOT_INVALID
                    or msg.get_srcComponent() == _MAV_COMP_ID_AUTOPILOT1):
                self.sysid, self.compid = msg.get_srcSystem(), msg.get_srcComponent()
                return

    @property
    def vehicle(self) -> str:
        """Return 'system/component' of the vehicle."""
        return f'{self.sysid}/{self.compid}'

    def wait(self, types: list, until: float, accept: Optional[Callable] = None):
        """
        Return the next message of ``types`` from the vehicle, to us, that ``accept`` takes.

        None when ``until`` (or the call's deadline) comes first. Heartbeats go on meanwhile;
        the vehicle's STATUSTEXT is kept in ``last_text``.
        """
        until = min(until, self.deadline)
        types = list(types) + ['STATUSTEXT']
        while True:
            self.heartbeat_if_due()
            if self.stop_requested():
                raise _Failure('cancelled', f'cancelled by the caller (vehicle {self.vehicle})')
            now = time.monotonic()
            if now >= until:
                return None
            msg = self.conn.recv_match(type=types, blocking=True,
                                       timeout=min(until, self.next_heartbeat) - now)
            if msg is None:
                continue
            if msg.get_srcSystem() != self.sysid or msg.get_srcComponent() != self.compid:
                continue
            if msg.get_type() == 'STATUSTEXT':
                self.last_text = msg.text
                continue
            if getattr(msg, 'target_system', 0) not in (0, GCS_SYSTEM_ID):
                continue
            if getattr(msg, 'target_component', 0) not in (0, GCS_COMPONENT_ID):
                continue
            if accept is None or accept(msg):
                return msg

    def check_deadline(self, what: str) -> None:
        """Raise a 'timeout' failure if the call's deadline has passed."""
        if time.monotonic() >= self.deadline:
            raise _Failure('timeout', f'timeout: the bound of the call passed during {what}')

    def text_note(self) -> str:
        """Return '; vehicle said: ...' for the last STATUSTEXT, or ''."""
        return f'; vehicle said: {self.last_text!r}' if self.last_text else ''


def _open(url: str, params: UploadConfig, deadline: float,
          stop_requested: Optional[Callable] = None):
    """Return a _Link to ``url`` with the vehicle found; raise _Failure otherwise."""
    try:
        device = parse_url(url)
    except InvalidInputError as err:
        raise _Failure('bad_url', str(err)) from None
    mavutil = _mavutil()
    try:
        conn = mavutil.mavlink_connection(device, source_system=GCS_SYSTEM_ID,
                                          source_component=GCS_COMPONENT_ID, retries=0)
    except (OSError, ValueError) as err:
        raise _Failure('no_vehicle', f'cannot open {url}: {err}') from None
    link = _Link(conn, mavutil.mavlink, url, params, deadline)
    if stop_requested is not None:
        link.stop_requested = stop_requested
    key = params.key_bytes()
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    try:
        link.find_vehicle()
    except BaseException:
        conn.close()
        raise
    return link


def _run(url: str, params: UploadConfig, timeout_s: float, body: Callable, make: Callable,
         stop_requested: Optional[Callable] = None):
    """Open the link, run ``body(link)``; turn failures into ``make(...)`` results."""
    start = time.monotonic()
    link = None
    try:
        link = _open(url, params, start + timeout_s, stop_requested)
        return body(link, start)
    except _Failure as failure:
        return make(False, failure.message, failure.error, start,
                    mission_result=failure.mission_result)
    except OSError as err:
        return make(False, f'link error on {url}: {err}', 'no_vehicle', start)
    finally:
        if link is not None:
            link.conn.close()


def _mission_type_is(mission_type: int) -> Callable:
    return lambda msg: getattr(msg, 'mission_type', 0) == mission_type


def upload_mission(url: str, items: Sequence[MissionItem], timeout_s: float = 30.0,
                   heartbeat_timeout_s: Optional[float] = None,
                   params: Optional[UploadConfig] = None,
                   on_progress: Optional[Callable] = None,
                   stop_requested: Optional[Callable] = None) -> UploadResult:
    """
    Upload ``items`` to the vehicle at ``url``; by default verify them by a download.

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`parse_url` ('udpout:127.0.0.1:14540' reaches a
        vehicle listening on udpin://127.0.0.1:14540).
    items
        The mission, seq 0..n-1, one mission type.
    timeout_s
        Bound of the whole call, verification included [s], > 0.
    heartbeat_timeout_s
        How long to wait for the vehicle's first heartbeat [s], > 0 (default:
        ``params.heartbeat_timeout_s``).
    params
        Timeouts, retries, verification, signing (default: ``UploadConfig()``).
    on_progress
        Called as on_progress(stage, done, total): ('connecting', 0, n) before the heartbeat
        wait, ('uploading', k, n) after each item sent (k distinct items so far),
        ('verifying', k, m) after each item downloaded back.
    stop_requested
        Polled while waiting for the vehicle; when it returns True the call ends with error
        'cancelled' (whatever the vehicle holds then is not claimed as uploaded).

    Returns
    -------
    UploadResult
        ``success`` True when the vehicle accepted the mission and (with ``params.verify``)
        the mission downloaded back matched it.

    Raises
    ------
    InvalidInputError
        If ``items`` is not numbered 0..n-1 or mixes mission types, or a timeout or parameter
        is invalid (the caller's mistakes; nothing is sent then).

    """
    items = _check_items(items)
    timeout_s = _check_timeout(timeout_s)
    params = _params(params, heartbeat_timeout_s)
    sent = set()

    def make(success, message, error, start, verified=False, mission_result=''):
        return UploadResult(success=success, message=message, items_sent=len(sent),
                            error=error, elapsed_s=time.monotonic() - start,
                            verified=verified, mission_result=mission_result)

    def body(link: _Link, start: float) -> UploadResult:
        if on_progress is not None:
            link.report = on_progress
        acked = _upload_when_ready(link, items, sent)
        n = len(items)
        how = (f'accepted by {link.vehicle}' if acked
               else f'sent to {link.vehicle} (its MISSION_ACK did not come)')
        if not params.verify:
            return make(True, f'mission of {n} items {how} (not verified)', '', start)
        try:
            held = _download(link, items[0].mission_type if items else 0)
        except _Failure as failure:
            raise _Failure('verify_failed', f'not verified: mission of {n} items {how}, but '
                           f'downloading it back failed: {failure.message}') from None
        mismatch = first_mismatch(items, held, params.profile)
        if mismatch:
            raise _Failure('verify_failed', f'verification failed: mission of {n} items {how}, '
                           f'but the download differs: {mismatch}')
        return make(True, f'mission of {n} items {how} and verified by download', '', start,
                    verified=True)

    if on_progress is not None:
        on_progress('connecting', 0, len(items))
    return _run(url, params, timeout_s, body, make, stop_requested)


def _upload_when_ready(link: _Link, items: list, sent: set) -> bool:
    """
    Run :func:`_upload`; while the vehicle answers MAV_MISSION_NO_SPACE before any item, retry.

    ArduPilot answers the MISSION_COUNT of a vehicle that is still booting with
    MAV_MISSION_NO_SPACE (its mission storage holds no items until it is initialized), so
    that answer, before any item was requested, is retried after ``step_timeout_s``, at most
    ``max_retries`` times and within the call's bound; a real lack of space then ends the
    call with the same 'rejected' result.
    """
    params = link.params
    retries = 0
    while True:
        try:
            return _upload(link, items, sent)
        except _Failure as failure:
            if (failure.mission_result != 'MAV_MISSION_NO_SPACE' or sent
                    or retries == params.max_retries
                    or time.monotonic() + params.step_timeout_s >= link.deadline):
                raise
        retries += 1
        link.wait([], time.monotonic() + params.step_timeout_s)  # heartbeats go on


def _upload(link: _Link, items: list, sent: set) -> bool:
    """
    Run the upload transfer; return True on MISSION_ACK accepted, False if it did not come.

    False (only with ``verify``) once every item was sent and the vehicle then stayed silent
    for the step timeout. Raises _Failure otherwise.
    """
    params = link.params
    mission_type = items[0].mission_type if items else 0
    n = len(items)
    step = params.step_timeout_s
    dup_window = params.item_timeout_s / 2.0
    mav = link.mav
    mav.mission_count_send(link.sysid, link.compid, n, mission_type)
    counts_sent = 1
    until = time.monotonic() + step
    last_seq, last_time = None, -math.inf
    nacks = 0
    types = ['MISSION_REQUEST_INT', 'MISSION_REQUEST', 'MISSION_ACK']
    while True:
        msg = link.wait(types, until, _mission_type_is(mission_type))
        now = time.monotonic()
        if msg is None:
            link.check_deadline(f'the upload ({len(sent)} of {n} items requested by '
                                f'{link.vehicle})')
            if len(sent) == n and params.verify:
                return False  # the download decides
            if counts_sent > params.max_retries:
                if not sent:
                    raise _Failure('timeout', f'timeout: no MISSION_REQUEST from {link.vehicle} '
                                   f'after {counts_sent} MISSION_COUNT{link.text_note()}')
                what = ('sent no MISSION_ACK' if len(sent) == n
                        else f'stopped requesting items (last seq {last_seq})')
                raise _Failure('timeout', f'timeout: {link.vehicle} {what}, {len(sent)} of {n} '
                               f'items sent, after {counts_sent} MISSION_COUNT'
                               f'{link.text_note()}')
            # No first request, the vehicle gave up mid-transfer, or (not verifying) its
            # MISSION_ACK was lost: start the transfer again.
            mav.mission_count_send(link.sysid, link.compid, n, mission_type)
            counts_sent += 1
            until = now + step
            continue
        if msg.get_type() == 'MISSION_ACK':
            if msg.type == _MAV_MISSION_ACCEPTED:
                if len(sent) == n:
                    return True
                continue  # an accept before our last item is not about this upload
            if msg.type == _MAV_MISSION_INVALID_SEQUENCE and nacks < params.max_retries:
                # Recoverable: the vehicle got something out of order and will ask again
                # (and its next request is no duplicate, even if for the same item).
                nacks += 1
                last_seq = None
                until = now + step
                continue
            raise _Failure('rejected', f'vehicle {link.vehicle} rejected the mission: '
                           f'{_result_text(msg.type)} ({len(sent)} of {n} items sent'
                           f'{", after " + str(nacks) + " recovered" if nacks else ""})'
                           f'{link.text_note()}', mission_result_name(msg.type))
        seq = msg.seq
        if not 0 <= seq < n:
            continue  # not about this mission (a stale request of an earlier transfer)
        if seq == last_seq and now - last_time < dup_window:
            continue  # the same request twice on the link: answered already
        item = items[seq]
        mav.mission_item_int_send(
            link.sysid, link.compid, item.seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, item.mission_type)
        sent.add(seq)
        link.report('uploading', len(sent), n)
        last_seq, last_time = seq, now
        until = now + step


def _ask(link: _Link, send: Callable, types: list, timeout: float, what: str, gave_up: str,
         accept: Optional[Callable] = None, match: Optional[Callable] = None,
         rejected: Optional[str] = None):
    """
    Send, wait for the answer; send again after ``timeout``, at most ``max_retries`` times.

    Each try calls ``send()`` and waits ``timeout`` [s] for a message of ``types`` that
    ``accept`` (the filter of :meth:`_Link.wait`) and then ``match`` take, and returns it.
    Unless ``rejected`` is None, MISSION_ACKs (that ``accept`` takes) are awaited too: an error
    ACK raises a 'rejected' failure with the message ``rejected`` + the result's name and
    meaning; an accepted ACK is the answer if 'MISSION_ACK' is in ``types``, else a stale
    accept of an earlier transfer (skipped). An unanswered try past the call's deadline raises
    a 'timeout' failure naming ``what`` (the message sent); after the last unanswered try the
    'timeout' failure's message is ``gave_up`` and the vehicle's last STATUSTEXT.
    """
    listen = list(types)
    if rejected is not None and 'MISSION_ACK' not in listen:
        listen.append('MISSION_ACK')
    for _ in range(link.params.max_retries + 1):
        send()
        until = time.monotonic() + timeout
        while True:
            msg = link.wait(listen, until, accept)
            if msg is None:
                break
            if rejected is not None and msg.get_type() == 'MISSION_ACK':
                if msg.type != _MAV_MISSION_ACCEPTED:
                    raise _Failure('rejected', f'{rejected}{_result_text(msg.type)}'
                                   f'{link.text_note()}', mission_result_name(msg.type))
                if 'MISSION_ACK' not in types:
                    continue  # a stale accept of an earlier transfer
            if match is None or match(msg):
                return msg
        link.check_deadline(what)
    raise _Failure('timeout', f'{gave_up}{link.text_note()}')


def _download(link: _Link, mission_type: int = 0) -> list:
    """
    Download the vehicle's mission of ``mission_type``; raise _Failure on failure.

    A request unanswered after the retries starts the download again (at most
    ``max_retries`` times): vehicles bound their resends too and drop a stalled transfer.
    """
    params = link.params
    mav = link.mav
    accept = _mission_type_is(mission_type)

    def ask(send: Callable, types: list, timeout: float, match: Callable, what: str):
        """Send, wait for a message ``match`` takes; resend up to max_retries times."""
        return _ask(link, send, types, timeout, what,
                    f'timeout: no answer from {link.vehicle} to {what} after '
                    f'{params.max_retries + 1} tries', accept=accept, match=match,
                    rejected=f'vehicle {link.vehicle} answered {what} with ')

    downloads = 0
    while True:
        downloads += 1
        count = ask(lambda: mav.mission_request_list_send(link.sysid, link.compid,
                                                          mission_type),
                    ['MISSION_COUNT'], params.step_timeout_s, lambda m: True,
                    'MISSION_REQUEST_LIST').count
        held = []
        try:
            for seq in range(count):
                def request(seq=seq):
                    mav.mission_request_int_send(link.sysid, link.compid, seq, mission_type)
                msg = ask(request, ['MISSION_ITEM_INT'], params.item_timeout_s,
                          lambda m, seq=seq: m.seq == seq,
                          f'MISSION_REQUEST_INT {seq} of {count}')
                held.append(_item_of(msg))
                link.report('verifying', len(held), count)
        except _Failure as failure:
            if failure.error != 'timeout' or downloads > params.max_retries:
                raise
            # The vehicle gave up on this transfer (vehicles bound their resends too):
            # start the download again, from item 0 as the protocol has it.
            link.check_deadline('the download')
            continue
        mav.mission_ack_send(link.sysid, link.compid, _MAV_MISSION_ACCEPTED, mission_type)
        return held


def _item_of(msg) -> MissionItem:
    """Return the MissionItem of a MISSION_ITEM_INT; raise _Failure if it is invalid."""
    try:
        return MissionItem(
            seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
            autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
            param3=msg.param3, param4=msg.param4, x=msg.x, y=msg.y, z=msg.z,
            mission_type=msg.mission_type)
    except InvalidInputError as err:
        raise _Failure('invalid_item', f'the vehicle sent an invalid item {msg.seq}: {err}'
                       ) from None


def download_mission(url: str, timeout_s: float = 30.0,
                     params: Optional[UploadConfig] = None,
                     mission_type: int = 0) -> DownloadResult:
    """
    Download the mission the vehicle at ``url`` holds.

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`parse_url`.
    timeout_s
        Bound of the whole call [s], > 0.
    params
        Timeouts, retries, signing (default: ``UploadConfig()``).
    mission_type
        MAV_MISSION_TYPE, 0 (the flight mission) by default.

    Returns
    -------
    DownloadResult

    Raises
    ------
    InvalidInputError
        If a timeout, ``params`` or ``mission_type`` is invalid.

    """
    timeout_s = _check_timeout(timeout_s)
    params = _params(params, None)
    mission_type = integer(mission_type, 'mission_type', lo=0, hi=255)

    def make(success, message, error, start, items=(), mission_result=''):
        return DownloadResult(success=success, message=message, items=tuple(items),
                              error=error, elapsed_s=time.monotonic() - start)

    def body(link: _Link, start: float) -> DownloadResult:
        held = _download(link, mission_type)
        return make(True, f'{len(held)} items downloaded from {link.vehicle}', '', start,
                    items=held)

    return _run(url, params, timeout_s, body, make)


def _command_result(success: bool, message: str, error: str, start: float,
                    mission_result: str = '') -> UploadResult:
    """Return the UploadResult of a one-message command (clear, set current): no items."""
    return UploadResult(success=success, message=message, items_sent=0, error=error,
                        elapsed_s=time.monotonic() - start, mission_result=mission_result)


def clear_mission(url: str, timeout_s: float = 15.0,
                  params: Optional[UploadConfig] = None) -> UploadResult:
    """
    Clear the vehicle's mission (MISSION_CLEAR_ALL, mission_type 0, answered by MISSION_ACK).

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`parse_url`.
    timeout_s
        Bound of the whole call [s], > 0.
    params
        Timeouts, retries, signing (default: ``UploadConfig()``).

    Returns
    -------
    UploadResult
        ``success`` True when the vehicle acknowledged with MAV_MISSION_ACCEPTED.

    Raises
    ------
    InvalidInputError
        If a timeout or ``params`` is invalid.

    """
    timeout_s = _check_timeout(timeout_s)
    params = _params(params, None)

    def body(link: _Link, start: float) -> UploadResult:
        _ask(link, lambda: link.mav.mission_clear_all_send(link.sysid, link.compid, 0),
             ['MISSION_ACK'], params.step_timeout_s, 'MISSION_CLEAR_ALL',
             f'timeout: no MISSION_ACK from {link.vehicle} after {params.max_retries + 1} '
             'MISSION_CLEAR_ALL', accept=_mission_type_is(0),
             rejected=f'vehicle {link.vehicle} refused to clear its mission: ')
        return _command_result(True, f'mission of {link.vehicle} cleared', '', start)

    return _run(url, params, timeout_s, body, _command_result)


def set_current_item(url: str, seq: int, timeout_s: float = 15.0,
                     params: Optional[UploadConfig] = None) -> UploadResult:
    """
    Make item ``seq`` the vehicle's current item (MISSION_SET_CURRENT -> MISSION_CURRENT).

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`parse_url`.
    seq
        The item, 0..65535; the vehicle must hold it.
    timeout_s
        Bound of the whole call [s], > 0.
    params
        Timeouts, retries, signing (default: ``UploadConfig()``).

    Returns
    -------
    UploadResult
        ``success`` True when the vehicle reported MISSION_CURRENT with ``seq``; otherwise
        'timeout', with the vehicle's last STATUSTEXT (e.g. an unknown seq) in the message.

    Raises
    ------
    InvalidInputError
        If ``seq``, a timeout or ``params`` is invalid.

    """
    seq = integer(seq, 'seq', lo=0, hi=0xFFFF)
    timeout_s = _check_timeout(timeout_s)
    params = _params(params, None)

    def body(link: _Link, start: float) -> UploadResult:
        _ask(link, lambda: link.mav.mission_set_current_send(link.sysid, link.compid, seq),
             ['MISSION_CURRENT'], params.step_timeout_s, 'MISSION_SET_CURRENT',
             f'timeout: no MISSION_CURRENT {seq} from {link.vehicle} after '
             f'{params.max_retries + 1} MISSION_SET_CURRENT', accept=lambda m: m.seq == seq)
        return _command_result(True, f'current item of {link.vehicle} is {seq}', '', start)

    return _run(url, params, timeout_s, body, _command_result)


def follow_progress(url: str, timeout_s: float, total: Optional[int] = None,
                    params: Optional[UploadConfig] = None,
                    stop_requested: Optional[Callable] = None) -> Iterator[ProgressEvent]:
    """
    Yield the vehicle's mission progress as events, for at most ``timeout_s``.

    A 'current' event for each MISSION_CURRENT whose seq differs from the previous one, a
    'reached' event for each MISSION_ITEM_REACHED (a repeat of the same seq is skipped), and
    last one 'end' event: when the last item (``total`` - 1) was reached or MISSION_CURRENT
    reached ``total`` (the mission is over), or at the timeout, or when there is no vehicle.
    Closing the generator early closes the link.

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`parse_url`.
    timeout_s
        Bound of the whole call, the heartbeat wait included [s], > 0.
    total
        Number of items of the mission, >= 1; None: follow until the timeout.
    params
        Heartbeat timeout and signing (default: ``UploadConfig()``).
    stop_requested
        Polled while waiting; when it returns True the 'end' event comes with error
        'cancelled'.

    Raises
    ------
    InvalidInputError
        If an argument is invalid (raised at the first ``next``).

    """
    timeout_s = _check_timeout(timeout_s)
    if total is not None:
        total = integer(total, 'total', lo=1)
    params = _params(params, None)
    start = time.monotonic()

    def end(message: str, error: str) -> ProgressEvent:
        return ProgressEvent('end', -1, time.monotonic() - start, message, error)

    try:
        link = _open(url, params, start + timeout_s, stop_requested)
    except _Failure as failure:
        yield end(failure.message, failure.error)
        return
    except OSError as err:
        yield end(f'link error on {url}: {err}', 'no_vehicle')
        return
    try:
        current, reached = None, None
        while True:
            msg = link.wait(['MISSION_CURRENT', 'MISSION_ITEM_REACHED'], link.deadline)
            if msg is None:
                yield end(f'timeout: followed {link.vehicle} for {timeout_s:g} s', 'timeout')
                return
            seq = msg.seq
            if msg.get_type() == 'MISSION_CURRENT':
                if seq == current:
                    continue
                current = seq
                yield ProgressEvent('current', seq, time.monotonic() - start)
                if total is not None and seq >= total:
                    yield end(f'mission of {link.vehicle} finished (current {seq})', '')
                    return
            else:
                if seq == reached:
                    continue
                reached = seq
                yield ProgressEvent('reached', seq, time.monotonic() - start)
                if total is not None and seq == total - 1:
                    yield end(f'mission of {link.vehicle} finished (item {seq} reached)', '')
                    return
    except _Failure as failure:
        yield end(failure.message, failure.error)
    except OSError as err:
        yield end(f'link error on {url}: {err}', 'no_vehicle')
    finally:
        link.conn.close()
