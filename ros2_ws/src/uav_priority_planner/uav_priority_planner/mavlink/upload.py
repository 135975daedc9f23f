"""
Upload a mission to a vehicle over the MAVLink mission protocol (pymavlink, MAVLink 2).

The ground station side of https://mavlink.io/en/services/mission.html: heartbeats until the
vehicle's heartbeat names its system and component, MISSION_COUNT, one MISSION_ITEM_INT per
item the vehicle requests, and the vehicle's MISSION_ACK. Every outcome is an UploadResult;
nothing the link or the vehicle does raises.
"""

from dataclasses import dataclass
import os
import re
import time
from typing import Optional, Sequence

from ..core.errors import InvalidInputError
from ..core.mission import MissionItem

#: Our MAVLink system and component ids (a ground station: MAV_COMP_ID_MISSIONPLANNER).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190
#: Seconds between our heartbeats.
HEARTBEAT_PERIOD_S = 1.0
#: Seconds to wait for the first request after a MISSION_COUNT before sending it again.
COUNT_RESEND_S = 1.5
#: How many times MISSION_COUNT is sent again when no request comes.
COUNT_RETRIES = 5

# URL schemes passed to pymavlink, with 'scheme:host:port' or 'scheme://host:port'.
_URL_RE = re.compile(r'^(udpin|udpout|udp|udpbcast|tcp|tcpin):(?://)?([^:/\s]+):(\d{1,5})$')

# Values of common.xml enums used here (they equal pymavlink's mavutil.mavlink constants).
_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8
_MAV_COMP_ID_AUTOPILOT1 = 1
_MAV_MISSION_ACCEPTED = 0


@dataclass(frozen=True)
class UploadResult:
    """
    Outcome of :func:`upload_mission`.

    ``error`` is '' on success, else 'no_vehicle' (no heartbeat, or the link cannot be
    opened), 'rejected' (the vehicle answered with a MISSION_ACK other than accepted),
    'timeout' (the transfer did not finish in time) or 'bad_url'. ``items_sent`` counts the
    distinct items the vehicle requested and got; ``elapsed_s`` is the call's duration [s].
    """

    success: bool
    message: str
    items_sent: int
    error: str
    elapsed_s: float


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
    entry = _mavutil().mavlink.enums['MAV_MISSION_RESULT'].get(code)
    return entry.name if entry is not None else f'unknown MAV_MISSION_RESULT {code}'


def upload_mission(url: str, items: Sequence[MissionItem], timeout_s: float = 10.0,
                   heartbeat_timeout_s: float = 3.0) -> UploadResult:
    """
    Upload ``items`` to the vehicle at ``url`` and wait for its acknowledgement.

    Parameters
    ----------
    url
        Where the vehicle is, see :func:`parse_url` ('udpout:127.0.0.1:14540' reaches a
        vehicle listening on udpin://127.0.0.1:14540).
    items
        The mission, seq 0..n-1, one mission type.
    timeout_s
        Bound of the whole call [s], > 0.
    heartbeat_timeout_s
        How long to wait for the vehicle's first heartbeat [s], > 0.

    Returns
    -------
    UploadResult
        ``success`` True when the vehicle accepted the mission.

    Raises
    ------
    InvalidInputError
        If ``items`` is not numbered 0..n-1 or mixes mission types, or a timeout is not
        positive (the caller's mistakes; nothing is sent then).

    """
    start = time.monotonic()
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
    for name, value in (('timeout_s', timeout_s), ('heartbeat_timeout_s', heartbeat_timeout_s)):
        if not (isinstance(value, (int, float)) and 0.0 < value < float('inf')):
            raise InvalidInputError(f'{name} must be finite and > 0, got {value!r}')

    def done(success: bool, message: str, sent: int, error: str) -> UploadResult:
        return UploadResult(success=success, message=message, items_sent=sent, error=error,
                            elapsed_s=time.monotonic() - start)

    try:
        device = parse_url(url)
    except InvalidInputError as err:
        return done(False, str(err), 0, 'bad_url')
    mavutil = _mavutil()
    try:
        conn = mavutil.mavlink_connection(device, source_system=GCS_SYSTEM_ID,
                                          source_component=GCS_COMPONENT_ID, retries=0)
    except (OSError, ValueError) as err:
        return done(False, f'cannot open {url}: {err}', 0, 'no_vehicle')
    try:
        transfer = _Transfer(conn, mavutil.mavlink, items, start + timeout_s)
        wait_s = min(heartbeat_timeout_s, timeout_s)
        return transfer.run(url, start + wait_s, wait_s, done)
    except OSError as err:
        return done(False, f'link error on {url}: {err}', 0, 'no_vehicle')
    finally:
        conn.close()


class _Transfer:
    """One mission upload over an open connection (the state of :func:`upload_mission`)."""

    def __init__(self, conn, mavlink, items: list, deadline: float) -> None:
        self.conn = conn
        self.mavlink = mavlink
        self.items = items
        self.mission_type = items[0].mission_type if items else 0
        self.deadline = deadline
        self.next_heartbeat = time.monotonic()
        self.sent = set()

    def heartbeat_if_due(self) -> None:
        """Send our heartbeat if a period has passed since the last one."""
        now = time.monotonic()
        if now >= self.next_heartbeat:
            self.conn.mav.heartbeat_send(_MAV_TYPE_GCS, _MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.next_heartbeat = now + HEARTBEAT_PERIOD_S

    def receive(self, types: list, until: float):
        """Return the next message of ``types``, or None at ``until`` or the next heartbeat."""
        wait = min(until, self.next_heartbeat) - time.monotonic()
        if wait <= 0.0:
            return None
        return self.conn.recv_match(type=types, blocking=True, timeout=wait)

    def wait_vehicle(self, until: float) -> Optional[tuple]:
        """Return the (system, component) of the first vehicle heartbeat, or None."""
        while True:
            self.heartbeat_if_due()
            if time.monotonic() >= until:
                return None
            msg = self.receive(['HEARTBEAT'], until)
            if msg is None:
                continue
            if msg.get_srcSystem() == GCS_SYSTEM_ID or msg.type == _MAV_TYPE_GCS:
                continue
            if (msg.autopilot != _MAV_AUTOPILOT_INVALID
                    or msg.get_srcComponent() == _MAV_COMP_ID_AUTOPILOT1):
                return msg.get_srcSystem(), msg.get_srcComponent()

    def run(self, url: str, heartbeat_deadline: float, heartbeat_timeout_s: float,
            done) -> UploadResult:
        """Run the transfer; ``done(success, message, sent, error)`` makes the result."""
        target = self.wait_vehicle(heartbeat_deadline)
        if target is None:
            return done(False, f'no heartbeat from {url} within {heartbeat_timeout_s:g} s', 0,
                        'no_vehicle')
        sysid, compid = target
        n = len(self.items)
        self.conn.mav.mission_count_send(sysid, compid, n, self.mission_type)
        count_sent_at = time.monotonic()
        retries = 0
        requested = False
        types = ['MISSION_REQUEST_INT', 'MISSION_REQUEST', 'MISSION_ACK']
        while True:
            self.heartbeat_if_due()
            now = time.monotonic()
            if now >= self.deadline:
                return done(False, f'timeout after {now - count_sent_at:.1f} s of transfer: '
                            f'{len(self.sent)} of {n} items requested by {sysid}/{compid}',
                            len(self.sent), 'timeout')
            if not requested and now - count_sent_at >= COUNT_RESEND_S:
                if retries >= COUNT_RETRIES:
                    return done(False, f'timeout: no MISSION_REQUEST from {sysid}/{compid} '
                                f'after {retries + 1} MISSION_COUNT', 0, 'timeout')
                self.conn.mav.mission_count_send(sysid, compid, n, self.mission_type)
                count_sent_at = now
                retries += 1
            until = self.deadline if requested else min(self.deadline,
                                                        count_sent_at + COUNT_RESEND_S)
            msg = self.receive(types, until)
            if msg is None or not self._for_us(msg, sysid, compid):
                continue
            if msg.get_type() == 'MISSION_ACK':
                if msg.type != _MAV_MISSION_ACCEPTED:
                    name = mission_result_name(msg.type)
                    return done(False, f'vehicle {sysid}/{compid} rejected the mission: {name} '
                                f'({len(self.sent)} of {n} items sent)', len(self.sent),
                                'rejected')
                if len(self.sent) == n:
                    return done(True, f'mission of {n} items accepted by {sysid}/{compid}',
                                n, '')
                continue  # an accept before our last item is not about this upload
            requested = True
            if 0 <= msg.seq < n:
                self._send_item(sysid, compid, self.items[msg.seq])
                self.sent.add(msg.seq)

    def _for_us(self, msg, sysid: int, compid: int) -> bool:
        """Return True if ``msg`` comes from the vehicle, to us, about our mission type."""
        return (msg.get_srcSystem() == sysid and msg.get_srcComponent() == compid
                and msg.target_system in (0, GCS_SYSTEM_ID)
                and getattr(msg, 'mission_type', 0) == self.mission_type)

    def _send_item(self, sysid: int, compid: int, item: MissionItem) -> None:
        """Send one MISSION_ITEM_INT."""
        self.conn.mav.mission_item_int_send(
            sysid, compid, item.seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, item.mission_type)
