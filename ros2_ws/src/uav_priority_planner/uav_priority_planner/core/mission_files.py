"""
Mission files users already use: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` (text).

Both hold the items of :mod:`.mission` (MISSION_ITEM_INT) and a home position, with these
rules (QGroundControl's: ``MissionItem::save``/``load``, ``MissionController``, and its
documentation, docs.qgroundcontrol.com, "Plan File Format"; mavlink.io "File Formats"):

- **Home.** In a ``.plan`` the home is never an item, for either firmware: it is
  ``mission.plannedHomePosition`` [lat, lon, AMSL altitude]. For ArduPilot, the mission's
  item 0 (the home item) is that position; export writes items 1.. as ``mission.items``
  and import rebuilds item 0 from ``plannedHomePosition`` (NAV_WAYPOINT,
  MAV_FRAME_GLOBAL_INT, params 0; export refuses a home item with other params, which a
  ``.plan`` cannot hold). In a WPL file line 0 (index 0) is always the home, as
  QGroundControl writes and reads it: for ArduPilot it is also the mission's item 0, for PX4
  it is only the home and the items are lines 1.. (item seq = index - 1). A WPL file does not
  say which firmware it is for, so its importer takes the profile; a ``.plan`` says it in
  ``firmwareType`` (12 PX4, 3 ArduPilot), which must agree with a profile if one is given.
  The home line must be a NAV_WAYPOINT in an AMSL frame (0 or 5): a takeoff there, which
  ArduPilot would overwrite with its home, is refused. For ArduPilot a WPL's home is the
  position of its home item (degE7, float32 altitude).
- **Frames.** Files carry the non-INT frame numbers that QGroundControl and Mission Planner
  write and offer for editing (MAV_FRAME_GLOBAL 0, MAV_FRAME_GLOBAL_RELATIVE_ALT 3);
  MISSION_ITEM_INT's frames 5 and 6 mean the same, and are what import returns (frames 5
  and 6 found in a file are read as they are). MAV_FRAME_MISSION (2) is kept. Other frames
  (local, terrain) are refused.
- **Numbers.** Latitude and longitude are written in degrees (the double nearest x / 1e7) and read
  back as ``round(deg * 1e7)``; params and altitudes are float32 values, written as the
  shortest decimal that reads back to the same float32. NaN params are ``null`` in a
  ``.plan`` and ``nan`` in WPL; latitude, longitude and altitude must be finite. The readers
  turn a file's values into numbers (WPL text, a JSON ``3.0`` for an integer) and check
  what is the file's own (its frames, a WPL ``current`` of 0 or 1, latitude and longitude,
  which become degE7); :class:`.mission.MissionItem` and :class:`.mission.HomePosition`
  check the rest, and the message says the line or item (``mission.items[3]: mission item
  z must be a finite number, got None``).
- **Not in the files.** ``current`` (a ``.plan`` has none; WPL marks the home line): import
  sets it on seq 0 only, as :func:`.mission.mission_items_from_plan` does, and export refuses
  items that do otherwise. ``mission_type`` is 0 (a flight mission). ``doJumpId`` is written
  1, 2, .. (QGroundControl's numbering) and not read. Geofence and rally points are written
  empty and not read; QGroundControl's display keys (``Altitude``, ``AltitudeMode``,
  ``AMSLAltAboveTerrain``) are not written (it derives them from the frame) and not read.

So export -> import gives the same items (:meth:`.mission.MissionItem.same_as`) and home.
"""

from dataclasses import dataclass
import json
import math
from typing import Optional, Sequence

import numpy as np

from .errors import InvalidInputError
from .mission import (
    check_profile, DEG_E7, home_position, HomePosition, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_FRAME_MISSION, MAV_MISSION_TYPE_MISSION, mission_items_from_plan, MissionItem)
from .plan import Plan
from .validate import boolean, choice, integer, parse_number, real

#: ``mission.firmwareType`` of each profile (MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_ARDUPILOTMEGA).
FIRMWARE_TYPES = {'px4': 12, 'ardupilot': 3}
#: ``mission.vehicleType`` written: MAV_TYPE_QUADROTOR (QGroundControl's multirotor).
MAV_TYPE_QUADROTOR = 2
#: File formats: QGroundControl ``.plan`` JSON, ``QGC WPL 110`` text.
FORMATS = ('plan', 'wpl')
#: First line of a WPL file.
WPL_HEADER = 'QGC WPL 110'

# MISSION_ITEM_INT frame -> frame written in files, and file frame -> item frame.
_FILE_FRAME = {MAV_FRAME_GLOBAL_INT: MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL: MAV_FRAME_GLOBAL,
               MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: MAV_FRAME_GLOBAL_RELATIVE_ALT,
               MAV_FRAME_GLOBAL_RELATIVE_ALT: MAV_FRAME_GLOBAL_RELATIVE_ALT,
               MAV_FRAME_MISSION: MAV_FRAME_MISSION}
_ITEM_FRAME = {MAV_FRAME_GLOBAL: MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_INT: MAV_FRAME_GLOBAL_INT,
               MAV_FRAME_GLOBAL_RELATIVE_ALT: MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
               MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
               MAV_FRAME_MISSION: MAV_FRAME_MISSION}
_AMSL_FRAMES = (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT)
_RELATIVE_FRAMES = (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
# QGroundControl's AltMode values (QGroundControlQmlGlobal.h) for globalPlanAltitudeMode.
_ALT_MODE_MIXED, _ALT_MODE_RELATIVE, _ALT_MODE_ABSOLUTE = 0, 1, 2
_WPL_FIELDS = ('index', 'current', 'frame', 'command', 'param1', 'param2', 'param3', 'param4',
               'lat', 'lon', 'alt', 'autocontinue')


@dataclass(frozen=True)
class MissionFile:
    """
    What a mission file holds: the items (seq 0..), the home, and the profile they are for.

    ``cruise_speed_mps`` and ``hover_speed_mps`` are the ``.plan``'s default speeds (None
    when the file has none, and for WPL files).
    """

    profile: str
    home: HomePosition
    items: tuple
    cruise_speed_mps: Optional[float] = None
    hover_speed_mps: Optional[float] = None


def _short(value: float) -> float:
    """Return the shortest decimal that reads back as the float32 ``value`` (NaN kept)."""
    return value if math.isnan(value) else float(str(np.float32(value)))


def _text(value: float) -> str:
    """Return the float32 ``value`` as WPL text: ``nan``, or its shortest decimal."""
    return 'nan' if math.isnan(value) else str(np.float32(value))


def _checked_items(items: Sequence[MissionItem], profile: str, home: Optional[HomePosition],
                   fmt: str) -> tuple:
    """Return (items, home) after checking that a ``fmt`` file holds them without loss."""
    check_profile(profile)
    items = list(items)
    if not items:
        raise InvalidInputError('a mission file needs at least one mission item')
    for index, item in enumerate(items):
        if not isinstance(item, MissionItem):
            raise InvalidInputError(
                f'mission item {index}: expected a MissionItem, got {type(item).__name__}')
        if item.seq != index:
            raise InvalidInputError(f'mission item {index}: seq is {item.seq}, expected {index}')
        if item.mission_type != MAV_MISSION_TYPE_MISSION:
            raise InvalidInputError(
                f'mission item {index}: mission_type {item.mission_type}; mission files hold '
                f'flight missions only ({MAV_MISSION_TYPE_MISSION})')
        if item.current != int(index == 0):
            raise InvalidInputError(
                f'mission item {index}: current is {item.current}; files do not carry it, '
                'so only item 0 may be current (1)')
        if item.frame not in _FILE_FRAME:
            raise InvalidInputError(
                f'mission item {index}: frame {item.frame} is not one files are written in '
                f'(expected one of {sorted(_FILE_FRAME)})')
    if home is not None and not isinstance(home, HomePosition):
        raise InvalidInputError(f'home must be a HomePosition, got {type(home).__name__}')
    if profile == 'px4':
        if home is None:
            raise InvalidInputError('a PX4 mission file needs the home position')
        return items, home
    first = items[0]
    if first.command != MAV_CMD_NAV_WAYPOINT or first.frame not in _AMSL_FRAMES:
        raise InvalidInputError(
            'mission item 0: an ArduPilot mission starts with the home item (NAV_WAYPOINT '
            f'{MAV_CMD_NAV_WAYPOINT} in frame {MAV_FRAME_GLOBAL_INT}), got command '
            f'{first.command} in frame {first.frame}')
    params = [first.param1, first.param2, first.param3, first.param4]
    if fmt == 'plan' and params != [0.0] * 4:
        raise InvalidInputError(
            f'mission item 0: the home item has params {params}; a .plan keeps only its '
            'position (plannedHomePosition), so they must be 0')
    if len(items) < 2:
        raise InvalidInputError('an ArduPilot mission needs an item after the home item')
    if home is None:
        return items, HomePosition.from_item(first)
    if (round(home.lat_deg * DEG_E7), round(home.lon_deg * DEG_E7),
            float(np.float32(home.alt_amsl_m))) != (first.x, first.y, first.z):
        raise InvalidInputError(
            f'home {home} is not the position of the ArduPilot home item 0 '
            f'({HomePosition.from_item(first)})')
    return items, home


def to_qgc_plan(items: Sequence[MissionItem], profile: str,
                home: Optional[HomePosition] = None, *, cruise_speed_mps: float,
                hover_speed_mps: float) -> dict:
    """
    Return the mission as a QGroundControl ``.plan`` structure (strict JSON, see the module).

    Parameters
    ----------
    items
        The mission (seq 0..), as :func:`.mission.mission_items_from_plan` builds it.
    profile
        ``'px4'`` or ``'ardupilot'`` (whose item 0 is the home item, not written as an item).
    home
        The home position; required for PX4, for ArduPilot taken from item 0 (if given, it
        must be that item's position).
    cruise_speed_mps, hover_speed_mps
        ``mission.cruiseSpeed`` and ``hoverSpeed`` [m/s], finite and > 0.

    Raises
    ------
    InvalidInputError
        If the items cannot be written without loss (the message names the item and field),
        the profile is unknown, or the home or a speed is missing or invalid.

    """
    items, home = _checked_items(items, profile, home, 'plan')
    cruise = real(cruise_speed_mps, 'cruise_speed_mps', lo=0.0, lo_open=True, unit='m/s')
    hover = real(hover_speed_mps, 'hover_speed_mps', lo=0.0, lo_open=True, unit='m/s')
    written = items[1:] if profile == 'ardupilot' else items
    rows = []
    for jump_id, item in enumerate(written, start=1):
        params = [_short(item.param1), _short(item.param2), _short(item.param3),
                  _short(item.param4), item.x / DEG_E7, item.y / DEG_E7, _short(item.z)]
        rows.append({'autoContinue': bool(item.autocontinue), 'command': item.command,
                     'doJumpId': jump_id, 'frame': _FILE_FRAME[item.frame],
                     'params': [None if math.isnan(p) else p for p in params],
                     'type': 'SimpleItem'})
    frames = {_FILE_FRAME[item.frame] for item in written} - {MAV_FRAME_MISSION}
    if frames == {MAV_FRAME_GLOBAL}:
        alt_mode = _ALT_MODE_ABSOLUTE
    elif frames <= {MAV_FRAME_GLOBAL_RELATIVE_ALT}:
        alt_mode = _ALT_MODE_RELATIVE
    else:
        alt_mode = _ALT_MODE_MIXED
    return {
        'fileType': 'Plan',
        'geoFence': {'circles': [], 'polygons': [], 'version': 2},
        'groundStation': 'QGroundControl',
        'mission': {
            'cruiseSpeed': cruise,
            'firmwareType': FIRMWARE_TYPES[profile],
            'globalPlanAltitudeMode': alt_mode,
            'hoverSpeed': hover,
            'items': rows,
            'plannedHomePosition': [home.lat_deg, home.lon_deg, home.alt_amsl_m],
            'vehicleType': MAV_TYPE_QUADROTOR,
            'version': 2,
        },
        'rallyPoints': {'points': [], 'version': 2},
        'version': 1,
    }


def qgc_plan_text(data: dict) -> str:
    """Return a ``.plan`` structure as JSON text, keys sorted and indented as QGC writes."""
    return json.dumps(data, indent=4, sort_keys=True, allow_nan=False) + '\n'


def _json_integer(value, where: str, lo: Optional[int] = None, hi: Optional[int] = None) -> int:
    """Return a JSON integer (``3`` or ``3.0``: JSON has one number type), within [lo, hi]."""
    return integer(value, where, lo=lo, hi=hi, whole_float=True)


def _item(seq: int, frame: int, command, autocontinue, params: Sequence, where: str,
          lat_name: str = 'latitude', lon_name: str = 'longitude') -> MissionItem:
    """
    Return the MissionItem of a file's item (frame as in the file); errors name ``where``.

    The file's own rules are checked here (a frame files are written in; latitude and
    longitude, which become degE7 integers, finite and in range but for MAV_FRAME_MISSION);
    MissionItem checks the rest (params, z, command, autocontinue).
    """
    if frame not in _ITEM_FRAME:
        raise InvalidInputError(
            f'{where}: frame {frame} is not supported (expected one of {sorted(_ITEM_FRAME)}: '
            'global AMSL, global relative, mission)')
    item_frame = _ITEM_FRAME[frame]
    lat_range, lon_range = ({}, {}) if item_frame == MAV_FRAME_MISSION else (
        {'lo': -90.0, 'hi': 90.0}, {'lo': -180.0, 'hi': 180.0})
    try:
        lat = real(params[4], lat_name, unit='deg', **lat_range)
        lon = real(params[5], lon_name, unit='deg', **lon_range)
        return MissionItem(seq=seq, frame=item_frame, command=command, current=int(seq == 0),
                           autocontinue=autocontinue, param1=params[0], param2=params[1],
                           param3=params[2], param4=params[3], x=round(lat * DEG_E7),
                           y=round(lon * DEG_E7), z=params[6])
    except InvalidInputError as err:
        raise InvalidInputError(f'{where}: {err}') from err


def _home_item(home: HomePosition) -> MissionItem:
    """Return the ArduPilot home item at ``home``."""
    return _item(0, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 1,
                 (0.0, 0.0, 0.0, 0.0, home.lat_deg, home.lon_deg, home.alt_amsl_m),
                 'mission.plannedHomePosition')


def _profile_of(firmware: int, profile: Optional[str]) -> str:
    known = {v: k for k, v in FIRMWARE_TYPES.items()}
    if profile is None:
        if firmware not in known:
            raise InvalidInputError(
                f'mission.firmwareType {firmware} is neither PX4 (12) nor ArduPilot (3): give '
                'the profile')
        return known[firmware]
    check_profile(profile)
    if firmware != FIRMWARE_TYPES[profile]:
        raise InvalidInputError(
            f'mission.firmwareType {firmware} does not match profile {profile!r} '
            f'(firmwareType {FIRMWARE_TYPES[profile]})')
    return profile


def from_qgc_plan(data, profile: Optional[str] = None) -> MissionFile:
    """
    Read a QGroundControl ``.plan`` structure (parsed JSON; see the module docstring).

    Parameters
    ----------
    data
        The parsed file.
    profile
        ``'px4'`` or ``'ardupilot'``; None: the file's ``firmwareType`` says.

    Returns
    -------
    MissionFile

    Raises
    ------
    InvalidInputError
        If the structure is not a ``.plan`` of SimpleItems we can hold (the message names the
        key, e.g. ``mission.items[2].params[4]``, and what is wrong with it).

    """
    if not isinstance(data, dict):
        raise InvalidInputError(f'a .plan file is a JSON object, got {type(data).__name__}')
    if data.get('fileType') != 'Plan':
        raise InvalidInputError(f"fileType must be 'Plan', got {data.get('fileType')!r}")
    if data.get('version') != 1:
        raise InvalidInputError(f'version must be 1 (the Plan file version), got '
                                f'{data.get("version")!r}')
    mission = data.get('mission')
    if not isinstance(mission, dict):
        raise InvalidInputError(f'mission must be an object, got {mission!r}')
    if mission.get('version') != 2:
        raise InvalidInputError(f'mission.version must be 2, got {mission.get("version")!r}')
    for key in ('firmwareType', 'plannedHomePosition', 'items'):
        if key not in mission:
            raise InvalidInputError(f'mission.{key} is missing')
    profile = _profile_of(_json_integer(mission['firmwareType'], 'mission.firmwareType', 0, 255),
                          profile)
    speeds = []
    for key in ('cruiseSpeed', 'hoverSpeed'):
        value = mission.get(key)
        speeds.append(None if value is None else real(value, f'mission.{key}', unit='m/s'))
    where = 'mission.plannedHomePosition'
    raw_home = mission['plannedHomePosition']
    if not isinstance(raw_home, list) or len(raw_home) != 3:
        raise InvalidInputError(f'{where} must be [lat, lon, AMSL alt], got {raw_home!r}')
    try:
        home = HomePosition(*raw_home)
    except InvalidInputError as err:
        raise InvalidInputError(f'{where}: {err}') from err
    rows = mission['items']
    if not isinstance(rows, list) or not rows:
        raise InvalidInputError(f'mission.items must be a non-empty list, got {rows!r}')
    offset = 1 if profile == 'ardupilot' else 0
    items = [_home_item(home)] if profile == 'ardupilot' else []
    for index, row in enumerate(rows):
        where = f'mission.items[{index}]'
        if not isinstance(row, dict):
            raise InvalidInputError(f'{where} must be an object, got {row!r}')
        if row.get('type') != 'SimpleItem':
            raise InvalidInputError(
                f"{where}: type {row.get('type')!r} is not supported (only 'SimpleItem'; "
                'complex items such as surveys are not)')
        for key in ('autoContinue', 'command', 'frame', 'params'):
            if key not in row:
                raise InvalidInputError(f'{where}: key {key!r} is missing')
        auto = boolean(row['autoContinue'], f'{where}.autoContinue')
        if 'doJumpId' in row:
            _json_integer(row['doJumpId'], f'{where}.doJumpId', -1, 2 ** 31 - 1)
        params = row['params']
        if not isinstance(params, list) or len(params) != 7:
            raise InvalidInputError(f'{where}.params must be a list of 7 numbers, got '
                                    f'{params!r}')
        # null is NaN (unset) for param1..4; MissionItem checks every value.
        values = [math.nan if v is None and i < 4 else v for i, v in enumerate(params)]
        items.append(_item(index + offset, _json_integer(row['frame'], f'{where}.frame'),
                           _json_integer(row['command'], f'{where}.command'), int(auto),
                           values, where, 'params[4] (latitude)', 'params[5] (longitude)'))
    return MissionFile(profile, home, tuple(items), speeds[0], speeds[1])


def to_wpl(items: Sequence[MissionItem], profile: str,
           home: Optional[HomePosition] = None) -> str:
    """
    Return the mission as ``QGC WPL 110`` text (tab-separated; line 0 is the home).

    Parameters
    ----------
    items
        The mission (seq 0..).
    profile
        ``'px4'`` (line 0 is ``home``, items from line 1) or ``'ardupilot'`` (line 0 is the
        home item 0).
    home
        As for :func:`to_qgc_plan`.

    Raises
    ------
    InvalidInputError
        As :func:`to_qgc_plan`.

    """
    items, home = _checked_items(items, profile, home, 'wpl')
    lines = [WPL_HEADER]
    if profile == 'px4':
        lines.append('\t'.join(['0', '1', str(MAV_FRAME_GLOBAL), str(MAV_CMD_NAV_WAYPOINT),
                                '0', '0', '0', '0', repr(home.lat_deg), repr(home.lon_deg),
                                repr(home.alt_amsl_m), '1']))
    offset = 1 if profile == 'px4' else 0
    for item in items:
        index = item.seq + offset
        lines.append('\t'.join([
            str(index), str(int(index == 0)), str(_FILE_FRAME[item.frame]), str(item.command),
            _text(item.param1), _text(item.param2), _text(item.param3), _text(item.param4),
            f'{item.x / DEG_E7:.7f}', f'{item.y / DEG_E7:.7f}', _text(item.z),
            str(item.autocontinue)]))
    return '\n'.join(lines) + '\n'


def from_wpl(text: str, profile: str) -> MissionFile:
    """
    Read ``QGC WPL 110`` text (fields separated by tabs, or by any whitespace).

    Parameters
    ----------
    text
        The file's text.
    profile
        ``'px4'`` (line 0 is only the home) or ``'ardupilot'`` (line 0 is the home item 0):
        the file does not say.

    Returns
    -------
    MissionFile

    Raises
    ------
    InvalidInputError
        If the profile is unknown, or a line is malformed (the message names the file line,
        counting the header as line 1, and the field).

    """
    check_profile(profile)
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        got = lines[0].strip() if lines else ''
        raise InvalidInputError(f'line 1: expected the header {WPL_HEADER!r}, got {got!r}')
    home = None
    items = []
    index = 0
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if not fields:
            continue
        where = f'line {number}'
        if len(fields) != len(_WPL_FIELDS):
            raise InvalidInputError(
                f'{where}: expected {len(_WPL_FIELDS)} fields ({", ".join(_WPL_FIELDS)}), got '
                f'{len(fields)}')
        # The text becomes numbers here; what they must be is checked where they are used.
        try:
            row = {name: parse_number(field, f'field {name!r}', int if name in (
                'index', 'current', 'frame', 'command', 'autocontinue') else float)
                for name, field in zip(_WPL_FIELDS, fields)}
            for name in ('current', 'autocontinue'):
                choice(row[name], f'field {name!r}', (0, 1))
        except InvalidInputError as err:
            raise InvalidInputError(f'{where}: {err}') from err
        if row['index'] != index:
            raise InvalidInputError(
                f"{where}: field 'index' is {row['index']}, expected {index} (indices count up "
                'from 0, the home)')
        params = [row[name] for name in _WPL_FIELDS[4:11]]
        if index == 0:
            if row['command'] != MAV_CMD_NAV_WAYPOINT or row['frame'] not in _AMSL_FRAMES:
                raise InvalidInputError(
                    f'{where}: index 0 is the home position: expected command '
                    f'{MAV_CMD_NAV_WAYPOINT} (NAV_WAYPOINT) in frame {MAV_FRAME_GLOBAL} (AMSL), '
                    f"got command {row['command']} in frame {row['frame']}")
            try:
                home = HomePosition(row['lat'], row['lon'], row['alt'])
            except InvalidInputError as err:
                raise InvalidInputError(f'{where}: {err}') from err
        if index > 0 or profile == 'ardupilot':
            seq = index - 1 if profile == 'px4' else index
            items.append(_item(seq, row['frame'], row['command'], row['autocontinue'], params,
                               where, "field 'lat'", "field 'lon'"))
            if index == 0:
                home = HomePosition.from_item(items[0])
        index += 1
    if home is None:
        raise InvalidInputError('line 2: no home line (index 0) after the header')
    if len(items) < (2 if profile == 'ardupilot' else 1):
        raise InvalidInputError('the file holds no mission item after the home')
    return MissionFile(profile, home, tuple(items))


def export_mission(plan: Plan, fmt: str, profile: str = 'px4', *, frame='relative',
                   end: str = 'land', acceptance_radius_m: float = 2.0) -> str:
    """
    Return the text of the mission file of ``plan``.

    Parameters
    ----------
    plan
        The plan.
    fmt
        ``'plan'`` (QGroundControl JSON) or ``'wpl'`` (``QGC WPL 110``).
    profile, frame, end, acceptance_radius_m
        As :func:`.mission.mission_items_from_plan`. The home is the station
        (:func:`.mission.home_position`); the ``.plan`` speeds are the plan's speed.

    Raises
    ------
    InvalidInputError
        If the format, profile, frame or ending is unknown, or the plan is not a mission.

    """
    choice(fmt, 'file format', FORMATS)
    items = mission_items_from_plan(plan, acceptance_radius_m, profile=profile, frame=frame,
                                    end=end)
    home = home_position(plan)
    if fmt == 'wpl':
        return to_wpl(items, profile, home)
    return qgc_plan_text(to_qgc_plan(items, profile, home, cruise_speed_mps=plan.speed_mps,
                                     hover_speed_mps=plan.speed_mps))


def read_mission_file(path, profile: Optional[str] = None) -> MissionFile:
    """
    Read a ``.plan`` or a ``QGC WPL 110`` file (told apart by content).

    Parameters
    ----------
    path
        The file.
    profile
        ``'px4'`` or ``'ardupilot'``; required for WPL, None for a ``.plan`` means its
        ``firmwareType``.

    Raises
    ------
    InvalidInputError
        If the file cannot be read or is invalid; the message starts with the path.

    """
    try:
        with open(path, encoding='utf-8') as src:
            text = src.read()
    except (OSError, UnicodeDecodeError) as err:
        raise InvalidInputError(f'{path}: cannot read: {err}') from err
    try:
        if text.lstrip().startswith('QGC WPL'):
            if profile is None:
                raise InvalidInputError(
                    'a QGC WPL file does not say its firmware: give the profile (px4 or '
                    'ardupilot)')
            return from_wpl(text, profile)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise InvalidInputError(
                f'neither QGC WPL nor JSON: line {err.lineno}, column {err.colno}: '
                f'{err.msg}') from err
        return from_qgc_plan(data, profile)
    except InvalidInputError as err:
        raise InvalidInputError(f'{path}: {err}') from err
