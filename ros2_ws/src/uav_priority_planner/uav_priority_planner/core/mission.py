"""
A plan as a MAVLink mission: the MISSION_ITEM_INT records a vehicle's autopilot flies.

Pure data and arithmetic (no pymavlink): ``uav_priority_planner.mavlink`` carries the items
over the MAVLink mission protocol and :mod:`.mission_files` writes and reads them as
QGroundControl files. The mission is a pure function of the plan and a vehicle profile::

    px4        ardupilot
    -          0      home: NAV_WAYPOINT at the station, MAV_FRAME_GLOBAL_INT, the station's
                      AMSL altitude, params 0 (ArduPilot overwrites item 0 with its home)
    0          1      NAV_TAKEOFF at the station to the first airborne waypoint's altitude
    1          2      DO_CHANGE_SPEED to the plan's ground speed, in MAV_FRAME_MISSION (not
                      a position: PX4 refuses a DO_ command in a global frame with
                      MAV_MISSION_UNSUPPORTED; QGroundControl writes it in this frame)
    2..        3..    one NAV_WAYPOINT per airborne plan waypoint (all but the first and
                      last; the plan's return leg to the station is the last of them)
    n - 1      n - 1  NAV_LAND at the station, or NAV_RETURN_TO_LAUNCH (``end='rtl'``)

Every positioned item but the ArduPilot home uses the one frame of the mission:

- MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (the default): z = waypoint z - station z, the height
  above the station, which is where the vehicle arms (its home).
- MAV_FRAME_GLOBAL_INT: z = waypoint z + ``plan.origin.alt_m`` (the map frame's z = 0 is the
  origin's altitude). This treats ``origin.alt_m`` as the AMSL height of the map's z = 0: the
  plan calls it the ellipsoidal height, and the two differ by the geoid undulation (tens of
  metres in places), which the planner does not model; give the origin's altitude above mean
  sea level when the mission is flown in this frame.

Both are the ENU model heights as they are, without the Earth's curvature (0.08 m at 1 km,
2 m at 5 km from the origin), like the planner's line-of-sight model. Latitude and longitude
are the ENU positions converted exactly (:func:`.frames.enu_to_geodetic`) and rounded to
integer degE7 (``round(deg * 1e7)``, error <= 0.5e-7 deg, 5.6 mm).

NAV_WAYPOINT param1 is the hold time [s] at the waypoint: the plan's ``Waypoint.dwell_s``,
the service time of the users served there at a stop (0 where none has one, and at the
points where users are served on the way). PX4 takes it as a float number of seconds, as it
is (float32 on the wire). ArduPilot Copter keeps whole seconds (it stores the hold as a
uint16 and drops the fraction), so for the ``ardupilot`` profile it is rounded up,
``ceil(dwell_s - 1e-6)``: every user gets at least its service time, and a dwell that float
arithmetic made a hair above a whole number (3.0000000001 s) stays that number; it must be
at most 65535 s. param2 is the acceptance radius, param4 (yaw) NaN: unchanged. The plan's
station waypoints (the first and last) have no item of their own and must not dwell.

Float fields are held as the float32 values MAVLink puts on the wire, so an item built here
compares equal, field by field, with what a vehicle receives.
"""

from dataclasses import dataclass, fields
import math
import struct
from typing import Iterable, Sequence

import numpy as np

from .constants import HOLD_ROUNDING_EPS_S, STATION_MATCH_M
from .errors import InvalidInputError
from .frames import enu_to_geodetic
from .plan import Plan
from .validate import choice, finite_array, integer, is_integer, real

# MAVLink enum values, from message_definitions/v1.0/common.xml (names as there).
#: MAV_FRAME_GLOBAL: WGS84, altitude above mean sea level (the frame files write for 5).
MAV_FRAME_GLOBAL = 0
#: MAV_FRAME_MISSION: not a position (DO_ commands in QGroundControl's files).
MAV_FRAME_MISSION = 2
#: MAV_FRAME_GLOBAL_RELATIVE_ALT: WGS84, altitude relative to home (files write it for 6).
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: MAV_FRAME_GLOBAL_INT: WGS84, altitude above mean sea level, lat/lon as degE7.
MAV_FRAME_GLOBAL_INT = 5
#: MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: WGS84, altitude relative to home, lat/lon as degE7.
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
#: MAV_CMD_NAV_WAYPOINT: param1 hold [s], param2 acceptance radius [m], param3 pass
#: radius [m], param4 yaw [deg] (NaN: unchanged).
MAV_CMD_NAV_WAYPOINT = 16
#: MAV_CMD_NAV_RETURN_TO_LAUNCH: no parameters.
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
#: MAV_CMD_NAV_LAND: param1 abort altitude [m], param2 precision land mode, param4 yaw [deg].
MAV_CMD_NAV_LAND = 21
#: MAV_CMD_NAV_TAKEOFF: param1 minimum pitch [deg], param4 yaw [deg].
MAV_CMD_NAV_TAKEOFF = 22
#: MAV_CMD_DO_CHANGE_SPEED: param1 SPEED_TYPE, param2 speed [m/s], param3 throttle [%]
#: (-1: no change).
MAV_CMD_DO_CHANGE_SPEED = 178
#: SPEED_TYPE_GROUNDSPEED (SPEED_TYPE enum), for DO_CHANGE_SPEED param1.
SPEED_TYPE_GROUNDSPEED = 1
#: MAV_MISSION_TYPE_MISSION (MAV_MISSION_TYPE enum): the flight mission.
MAV_MISSION_TYPE_MISSION = 0

#: Scale of MISSION_ITEM_INT x/y: latitude and longitude are integers in degrees * 1e7.
DEG_E7 = 1e7

#: Vehicle profiles: the autopilots whose mission layout differs (see the module docstring).
PROFILES = ('px4', 'ardupilot')
#: Mission frames by name (the CLI's ``--frame``), in the order the CLI lists them.
FRAMES = {'relative': MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 'amsl': MAV_FRAME_GLOBAL_INT}
#: How a mission ends: NAV_LAND at the station, or NAV_RETURN_TO_LAUNCH.
ENDINGS = ('land', 'rtl')

# Longest ArduPilot hold [s]: it stores NAV_WAYPOINT param1 as a uint16.
_ARDUPILOT_MAX_HOLD_S = 0xFFFF

# (name, lowest, highest) of the integer fields, as MISSION_ITEM_INT types them.
_INT_FIELDS = (('seq', 0, 0xFFFF), ('frame', 0, 0xFF), ('command', 0, 0xFFFF),
               ('current', 0, 0xFF), ('autocontinue', 0, 0xFF),
               ('x', -2 ** 31, 2 ** 31 - 1), ('y', -2 ** 31, 2 ** 31 - 1),
               ('mission_type', 0, 0xFF))
# Float fields; the params may be NaN ("unset"), z may not.
_PARAM_FIELDS = ('param1', 'param2', 'param3', 'param4')
_FLOAT_FIELDS = _PARAM_FIELDS + ('z',)


def _deg_e7(value: float) -> int:
    """Return an angle [deg] as the nearest integer degE7."""
    return int(round(float(value) * DEG_E7))


def _float32(value: float) -> float:
    """Return ``value`` rounded to the nearest float32 (the MAVLink wire type)."""
    return struct.unpack('<f', struct.pack('<f', value))[0]


@dataclass(frozen=True)
class MissionItem:
    """
    One MAVLink MISSION_ITEM_INT.

    ``x``/``y`` are latitude/longitude as int32 degE7 in the global frames; ``z`` is the
    altitude [m] (relative to home in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT). ``param1`` ..
    ``param4`` and ``z`` are rounded to float32 on construction; the params may be NaN,
    everything else must be finite and in its MAVLink type's range.

    Raises
    ------
    InvalidInputError
        If a field is not a number of its kind or out of range (the message names it:
        ``mission item z must be ...``; a bool is no number).

    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MAV_MISSION_TYPE_MISSION

    def __post_init__(self) -> None:
        for name, lo, hi in _INT_FIELDS:
            object.__setattr__(self, name, integer(getattr(self, name), f'mission item {name}',
                                                   lo=lo, hi=hi))
        for name in _FLOAT_FIELDS:
            value = real(getattr(self, name), f'mission item {name}',
                         nan_ok=name in _PARAM_FIELDS)
            if math.isnan(value):
                object.__setattr__(self, name, math.nan)
                continue
            try:
                rounded = _float32(value)
            except OverflowError:
                rounded = math.inf
            if not math.isfinite(rounded):
                raise InvalidInputError(
                    f'mission item {name} must be finite in float32'
                    f'{" or NaN" if name in _PARAM_FIELDS else ""}, got {value!r}')
            object.__setattr__(self, name, rounded)

    def same_as(self, other: 'MissionItem') -> bool:
        """
        Return True if every field equals ``other``'s, NaN equal to NaN.

        Parameters
        ----------
        other
            The item to compare with.

        """
        return items_to_dicts([self]) == items_to_dicts([other])


@dataclass(frozen=True)
class HomePosition:
    """
    A planned home position: WGS84 latitude, longitude [deg] and altitude [m] AMSL.

    Raises
    ------
    InvalidInputError
        If a value is not a finite number, or the latitude/longitude is out of range.

    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def __post_init__(self) -> None:
        for name, lo, hi, unit in (('lat_deg', -90.0, 90.0, 'deg'),
                                   ('lon_deg', -180.0, 180.0, 'deg'),
                                   ('alt_amsl_m', None, None, 'm')):
            object.__setattr__(self, name, real(getattr(self, name), f'home {name}', lo=lo,
                                                hi=hi, unit=unit))

    @classmethod
    def from_item(cls, item: MissionItem) -> 'HomePosition':
        """Return the position of ``item`` (degE7 to degrees; z taken as AMSL)."""
        return cls(item.x / DEG_E7, item.y / DEG_E7, item.z)


def check_profile(profile: str) -> str:
    """
    Return ``profile`` if it is one of :data:`PROFILES`.

    Raises
    ------
    InvalidInputError
        Naming the value and the allowed ones (``vehicle profile must be one of 'px4',
        'ardupilot', got 'apm'``).

    """
    return choice(profile, 'vehicle profile', PROFILES)


def hold_time_s(dwell_s: float, profile: str) -> float:
    """
    Return the NAV_WAYPOINT hold time (param1) [s] for a waypoint dwell (module docstring).

    Parameters
    ----------
    dwell_s
        The waypoint's dwell [s], finite and >= 0.
    profile
        ``'px4'``: the dwell as it is; ``'ardupilot'``: rounded up to whole seconds,
        forgiving ``HOLD_ROUNDING_EPS_S`` (1e-6 s) of float noise.

    Raises
    ------
    InvalidInputError
        If the dwell is not finite or negative, or the profile is unknown.

    """
    check_profile(profile)
    dwell_s = real(dwell_s, 'dwell_s', lo=0.0, unit='s')
    if profile == 'ardupilot':
        return float(max(0, math.ceil(dwell_s - HOLD_ROUNDING_EPS_S)))
    return dwell_s


def _check_frame(frame) -> int:
    """Return the MAV_FRAME of ``frame`` (a value or a name of :data:`FRAMES`)."""
    if isinstance(frame, str) and frame in FRAMES:
        return FRAMES[frame]
    if is_integer(frame) and int(frame) in FRAMES.values():
        return int(frame)
    allowed = ', '.join(f'{value} ({name!r})' for name, value in FRAMES.items())
    raise InvalidInputError(f'unknown mission frame {frame!r}; expected one of {allowed}')


def mission_items_from_plan(plan: Plan, acceptance_radius_m: float = 2.0, *,
                            profile: str = 'px4',
                            frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                            end: str = 'land') -> list[MissionItem]:
    """
    Return the MAVLink mission that flies ``plan`` (see the module docstring).

    Parameters
    ----------
    plan
        The plan; its first and last waypoints are the station (checked horizontally, to
        1 mm), on the ground.
    acceptance_radius_m
        NAV_WAYPOINT acceptance radius [m], finite and >= 0.
    profile
        ``'px4'`` (no home item) or ``'ardupilot'`` (a home item at seq 0).
    frame
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6, ``'relative'``: altitudes above the station)
        or MAV_FRAME_GLOBAL_INT (5, ``'amsl'``: z + the origin's altitude).
    end
        ``'land'`` (NAV_LAND at the station) or ``'rtl'`` (NAV_RETURN_TO_LAUNCH).

    Returns
    -------
    list of MissionItem
        seq 0..n-1; ``current`` is 1 for item 0 only; every item autocontinues.

    Raises
    ------
    InvalidInputError
        If the plan has no airborne waypoint, its first or last waypoint is not at the
        station, a waypoint coordinate is not finite, a latitude/longitude is out of range,
        an airborne altitude relative to the station is negative or not finite, a dwell is
        not finite, negative, on a station waypoint or (ArduPilot) longer than 65535 s, or
        the speed or the acceptance radius is invalid (the message names the waypoint
        index); or if the profile, frame or ending is unknown (the message names it and the
        allowed ones).

    """
    check_profile(profile)
    frame = _check_frame(frame)
    choice(end, 'mission end', ENDINGS)
    acceptance_radius_m = real(acceptance_radius_m, 'acceptance_radius_m', lo=0.0, unit='m')
    speed = real(plan.speed_mps, 'plan speed_mps', lo=0.0, lo_open=True, unit='m/s')
    station = tuple(float(c) for c in finite_array(plan.station_m, 'plan station', (3,),
                                                   unit='m'))
    waypoints = tuple(plan.waypoints)
    if len(waypoints) < 3:
        raise InvalidInputError(
            f'plan has {len(waypoints)} waypoints; a mission needs the station, at least one '
            'airborne waypoint and the station again')
    for index, wp in enumerate(waypoints):
        for name in ('x_m', 'y_m', 'z_m'):
            real(getattr(wp, name), f'waypoint {index}: {name}', unit='m')
    for index in (0, len(waypoints) - 1):
        wp = waypoints[index]
        if max(abs(wp.x_m - station[0]), abs(wp.y_m - station[1])) > STATION_MATCH_M:
            raise InvalidInputError(
                f'waypoint {index}: expected the station at x, y = {station[:2]} m, got '
                f'{(wp.x_m, wp.y_m)}')
    holds = []
    for index, wp in enumerate(waypoints):
        dwell = wp.dwell_s
        try:
            hold = hold_time_s(dwell, profile)
        except InvalidInputError as err:
            raise InvalidInputError(f'waypoint {index}: {err}') from err
        if index in (0, len(waypoints) - 1) and dwell != 0.0:
            raise InvalidInputError(
                f'waypoint {index}: dwell_s {dwell!r} s at the station on the ground; a '
                'mission holds only at airborne waypoints')
        if profile == 'ardupilot' and hold > _ARDUPILOT_MAX_HOLD_S:
            raise InvalidInputError(
                f'waypoint {index}: dwell_s {dwell!r} s is longer than the longest ArduPilot '
                f'hold, {_ARDUPILOT_MAX_HOLD_S} s')
        holds.append(hold)

    # Station last, so that one call converts everything.
    xyz = np.array([wp.position() for wp in waypoints] + [station], dtype=float)
    lat, lon, _ = enu_to_geodetic(xyz[:, 0], xyz[:, 1], xyz[:, 2], plan.origin)
    lat = np.atleast_1d(lat)
    lon = np.atleast_1d(lon)
    for index in range(len(xyz)):
        what = 'station' if index == len(waypoints) else f'waypoint {index}'
        real(lat[index], f'{what}: latitude', lo=-90.0, hi=90.0, unit='deg')
        real(lon[index], f'{what}: longitude', lo=-180.0, hi=180.0, unit='deg')
    rel_alt = [wp.z_m - station[2] for wp in waypoints]
    for index in range(1, len(waypoints) - 1):
        real(rel_alt[index], f'waypoint {index}: altitude relative to the station', lo=0.0,
             unit='m')
    station_amsl_m = station[2] + plan.origin.alt_m
    if frame == MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
        alt = rel_alt
        station_alt = 0.0
    else:
        alt = [wp.z_m + plan.origin.alt_m for wp in waypoints]
        station_alt = station_amsl_m

    st_lat, st_lon = _deg_e7(lat[-1]), _deg_e7(lon[-1])
    rows = []
    if profile == 'ardupilot':
        rows.append((MAV_FRAME_GLOBAL_INT, MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0,
                     st_lat, st_lon, station_amsl_m))
    rows += [
        (frame, MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, math.nan, st_lat, st_lon, alt[1]),
        (MAV_FRAME_MISSION, MAV_CMD_DO_CHANGE_SPEED, float(SPEED_TYPE_GROUNDSPEED),
         float(speed), -1.0, 0.0, 0, 0, 0.0),
    ]
    for index in range(1, len(waypoints) - 1):
        rows.append((frame, MAV_CMD_NAV_WAYPOINT, holds[index], float(acceptance_radius_m),
                     0.0, math.nan, _deg_e7(lat[index]), _deg_e7(lon[index]), alt[index]))
    if end == 'land':
        rows.append((frame, MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, math.nan, st_lat, st_lon,
                     station_alt))
    else:
        rows.append((frame, MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0))
    return [MissionItem(seq=seq, frame=row[0], command=row[1], current=int(seq == 0),
                        autocontinue=1, param1=row[2], param2=row[3], param3=row[4],
                        param4=row[5], x=row[6], y=row[7], z=float(row[8]))
            for seq, row in enumerate(rows)]


def home_position(plan: Plan) -> HomePosition:
    """
    Return the station as the mission's home: the position of the ArduPilot home item.

    Latitude and longitude are the degE7 values of the items, the altitude the station's
    AMSL altitude (station z + origin altitude) as float32, so that the home of a PX4 file
    and the home item of an ArduPilot mission of the same plan agree exactly.

    Raises
    ------
    InvalidInputError
        As :func:`mission_items_from_plan`.

    """
    return HomePosition.from_item(mission_items_from_plan(plan, profile='ardupilot')[0])


#: Commands ArduPilot stores with a position (AP_Mission::stored_in_location, of ours).
_ARDUPILOT_LOCATED = (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF)
#: MAV_FRAMEs ArduPilot keeps as "relative to home" (relative_alt = 1).
_RELATIVE_FRAMES = (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def _stored_uint(value: float, bits: int) -> float:
    """Return a float param as ArduPilot keeps it in an unsigned integer (C cast: truncated)."""
    if math.isnan(value) or value <= 0.0:
        return 0.0
    return float(min(int(value), (1 << bits) - 1))


def held_by_ardupilot(item: MissionItem) -> MissionItem:
    """
    Return ``item`` as ArduCopter keeps it and hands it back in a mission download.

    ArduPilot stores each item in a packed 15-byte ``AP_Mission::Mission_Command`` and
    rebuilds the MISSION_ITEM_INT from it (``mavlink_int_to_mission_cmd`` and
    ``mission_cmd_to_mavlink_int`` in libraries/AP_Mission/AP_Mission.cpp of the ArduPilot
    source in ../shared/sitl). For the commands of our missions that means:

    - a positioned command (NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND) keeps x and y; z is kept
      in whole centimetres, truncated (``int32(z * 100)``, handed back as ``alt * 0.01``);
      the frame comes back as MAV_FRAME_GLOBAL_RELATIVE_ALT (3) for a relative one, else
      MAV_FRAME_GLOBAL (0), the non-INT twins;
    - NAV_WAYPOINT keeps only param1, the hold, in a uint16 (whole seconds): the acceptance
      radius (param2) is dropped (ArduCopter uses its WPNAV_RADIUS parameter), param3 and
      param4 come back 0;
    - NAV_TAKEOFF keeps param1 (uint16), NAV_LAND param1 (uint16) and the sign of param4
      (handed back as -1 or 1; NaN counts as not negative);
    - DO_CHANGE_SPEED keeps param1 (uint8), param2 and param3 (floats); RETURN_TO_LAUNCH
      nothing; both come back in frame 0 with x = y = 0 and z = 0;
    - every item comes back with autocontinue 1 and param4 0 unless said otherwise.

    Other commands are returned unchanged (our missions do not use them).

    Parameters
    ----------
    item
        An item as sent.

    """
    command = item.command
    if command not in _ARDUPILOT_LOCATED + (MAV_CMD_DO_CHANGE_SPEED,
                                            MAV_CMD_NAV_RETURN_TO_LAUNCH):
        return item
    params = [0.0, 0.0, 0.0, 0.0]
    if command in _ARDUPILOT_LOCATED:
        params[0] = _stored_uint(item.param1, 16)
    if command == MAV_CMD_NAV_LAND:
        params[3] = -1.0 if item.param4 < 0.0 else 1.0
    if command == MAV_CMD_DO_CHANGE_SPEED:
        params[:3] = [_stored_uint(item.param1, 8), item.param2, item.param3]
    if command in _ARDUPILOT_LOCATED:
        frame = (MAV_FRAME_GLOBAL_RELATIVE_ALT if item.frame in _RELATIVE_FRAMES
                 else MAV_FRAME_GLOBAL)
        alt_cm = int(np.float32(item.z) * np.float32(100.0))
        x, y, z = item.x, item.y, float(np.float32(alt_cm) * np.float32(0.01))
    else:
        frame, x, y, z = MAV_FRAME_GLOBAL, 0, 0, 0.0
    return MissionItem(seq=item.seq, frame=frame, command=command, current=item.current,
                       autocontinue=1, param1=params[0], param2=params[1], param3=params[2],
                       param4=params[3], x=x, y=y, z=z, mission_type=item.mission_type)


def items_to_dicts(items: Iterable[MissionItem]) -> list[dict]:
    """
    Return the items as JSON-ready dicts, one per item, keys as the MissionItem fields.

    NaN params become None, so that the result is strict JSON and two lists compare equal
    with ``==`` exactly when every field matches (NaN matching NaN).

    Parameters
    ----------
    items
        The mission items.

    """
    out = []
    for item in items:
        row = {}
        for fld in fields(MissionItem):
            value = getattr(item, fld.name)
            row[fld.name] = None if isinstance(value, float) and math.isnan(value) else value
        out.append(row)
    return out


def items_from_dicts(rows: Sequence[dict]) -> list[MissionItem]:
    """
    Read items written by :func:`items_to_dicts` (None or NaN params are NaN).

    Parameters
    ----------
    rows
        One dict per item; ``mission_type`` may be missing (0).

    Returns
    -------
    list of MissionItem

    Raises
    ------
    InvalidInputError
        If a row is not a dict, lacks a field or holds an invalid value (the message names
        the row index and the field).

    """
    items = []
    for index, row in enumerate(rows):
        if not isinstance(row, dict):
            raise InvalidInputError(f'mission item {index}: expected a dict, got {row!r}')
        kwargs = {}
        for fld in fields(MissionItem):
            if fld.name not in row:
                if fld.name == 'mission_type':
                    continue
                raise InvalidInputError(f'mission item {index}: missing key {fld.name!r}')
            value = row[fld.name]
            if value is None and fld.name in _PARAM_FIELDS:
                value = math.nan
            kwargs[fld.name] = value
        try:
            items.append(MissionItem(**kwargs))
        except InvalidInputError as err:
            raise InvalidInputError(f'mission item {index}: {err}') from err
    return items
