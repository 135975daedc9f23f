"""
A flown track checked against its plan: waypoints reached, users served, time, landing.

A flight helper flies the plan's mission (:func:`.mission.mission_items_from_plan`) on an
autopilot and records the vehicle's track (time [s] from the mission start, latitude,
longitude, altitude) and its MISSION_ITEM_REACHED events. :class:`Track` brings the track into
the plan's map frame (ENU, metres) with :mod:`.frames`; :func:`check_flight` compares it with
the plan and returns a :class:`FlightReport`. It is a report, not a test: it measures, it
asserts no timing.

Times are compared as they are: the plan's count from the moment the UAV leaves the station
(waypoint 0, t = 0), the track's from the mission start as the flight helper takes it, so a
delay before the vehicle lifts off (arming, spool-up) is in every lag; ``t_liftoff_s`` of the
report says how long it was.

- Waypoints (the airborne ones, 1 .. n-2, each a NAV_WAYPOINT item): the closest distance of
  the track, a polyline between its samples (exact point-to-segment distances in 3D), and
  when; ``reached`` when it is within the acceptance radius plus a tolerance. The flown time
  is when the track first comes that close after the previous reached waypoint was reached
  and held for its hold time (so two waypoints at one point, the second after the first's
  dwell, get the two arrival times of the plan, and the point above the station gets the
  climb and the return); the closest approach is looked for there first too. The
  MISSION_ITEM_REACHED time is reported too when events are given, the item's seq mapped
  to the waypoint by the mission's layout (:func:`waypoint_of_item`).
- Users: the first time the track serves each user (Algorithm 2,
  :func:`.service_area.valid_service_points`: within d_max and with line of sight), the track
  sampled every ``sample_step_m`` along its path so that a fast vehicle between two recorded
  samples does not skip a short window, and the first valid sample refined by bisection
  along the path to a millimetre; next to the plan's service start, the lag (flown - planned),
  and the longest stretch of the track that serves the user without a break. Every point of
  the track counts, the climb and the ground at the station included (the plan's service
  starts on the path above the station), and the first service is often before the plan's
  for a user served at a stop, whose planned service starts on arrival there although its
  area may begin earlier on the way: ``t_at_point_s`` (the arrival at the user's waypoint)
  is the comparable time then.
- The mission time, planned (``plan.mission_time_s``) and flown (the landing, else the last
  sample), and the landing: the last sample's horizontal distance from the station and its
  height above it.

Flight record file (:func:`read_flight_json`, :func:`write_flight_json`), JSON::

    {"format_version": 1, "autopilot": "px4" | "ardupilot",
     "t_s": [...], "lat_deg": [...], "lon_deg": [...], "alt_amsl_m": [...],
     "rel_alt_m": [...], "events": [[kind, seq, t_s], ...], "battery": {...}}

``t_s`` [s] from the mission start, non-decreasing, at least two samples; the other arrays one
value per sample: WGS84 latitude and longitude [deg], altitude above mean sea level [m] and
above home (the station) [m]. ``events`` (optional, default none): ``kind`` a non-empty
string (the flight helper's, e.g. ``mavlink.upload.follow_progress``'s 'current',
'reached', 'end'; 'reached' is MISSION_ITEM_REACHED), ``seq`` the item (an integer >= -1),
``t_s`` [s] on the track's clock; an event may also be an object ``{"kind": ..., "seq": ...,
"t_s": ...}`` (as ``FlightResult.to_json_dict`` of ``mavlink.flight`` writes it), read
as the same. ``battery`` (optional, default {}): free-form, each value a number, a string,
a boolean, null or a list of numbers or nulls. No other key is accepted (a misspelt optional
key is an error, not a silent default).
"""

from dataclasses import dataclass, field
import json
import math
from typing import Iterable, Mapping, Optional, Union

import numpy as np

from .errors import InvalidInputError
from .frames import GeodeticOrigin, mission_geodetic_to_enu
from .geometry.los import LosIndex
from .mission import (check_profile, hold_time_s, MAV_CMD_NAV_LAND,
                      MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_WAYPOINT,
                      mission_items_from_plan, PROFILES)
from .plan import Plan
from .service_area import valid_service_points
from .users import GroundUser
from .validate import choice, finite_array, integer, is_real, real

#: Version of the flight record file format.
FLIGHT_FORMAT_VERSION = 1

#: Event kind of a MISSION_ITEM_REACHED in a flight record (as ``follow_progress`` names it).
EVENT_REACHED = 'reached'

#: A user's first service point is refined along the path to within this distance [m].
REFINE_M = 1e-3

#: Altitude sources of :meth:`FlightRecord.track`: above home (recommended) or AMSL.
ALTITUDES = ('relative', 'amsl')

#: What the flown mission time is: the landing, or the last sample of a track still airborne.
TIME_SOURCES = ('landed', 'last sample')

Events = Union[None, Mapping[int, float], Iterable]


@dataclass(frozen=True, eq=False)
class Track:
    """
    A flown track in the plan's map frame: sample times [s] and positions (ENU) [m].

    Parameters
    ----------
    t_s : (n,) float
        Sample times from the mission start [s], finite, non-decreasing, n >= 2.
    xyz_m : (n, 3) float
        Positions, map frame [m], finite. Between samples the vehicle is taken to move on a
        straight line at a constant speed.

    Raises
    ------
    InvalidInputError
        If an array is not finite or of the wrong shape, there are fewer than two samples,
        or a time is earlier than the one before it (the message names the array and the
        sample).

    """

    t_s: np.ndarray
    xyz_m: np.ndarray

    def __post_init__(self) -> None:
        t = np.array(finite_array(self.t_s, 'track t_s', (None,), unit='s'))
        xyz = np.array(finite_array(self.xyz_m, 'track xyz_m', (None, 3), unit='m'))
        if t.size < 2:
            raise InvalidInputError(f'track t_s must have at least 2 samples, got {t.size}')
        if xyz.shape[0] != t.size:
            raise InvalidInputError(f'track xyz_m must have one row per sample of t_s '
                                    f'({t.size}), got {xyz.shape[0]}')
        back = np.flatnonzero(np.diff(t) < 0.0)
        if back.size:
            i = int(back[0]) + 1
            raise InvalidInputError(f'track t_s must not decrease: sample {i} ({t[i]!r} s) is '
                                    f'before sample {i - 1} ({t[i - 1]!r} s)')
        for arr in (t, xyz):
            arr.setflags(write=False)
        object.__setattr__(self, 't_s', t)
        object.__setattr__(self, 'xyz_m', xyz)

    @classmethod
    def from_geodetic(cls, t_s, lat_deg, lon_deg, alt_amsl_m,
                      origin: GeodeticOrigin) -> 'Track':
        """
        Return the track of samples in WGS84 latitude, longitude and altitude AMSL.

        The map z is ``alt_amsl_m - origin.alt_m``, the mission's MAV_FRAME_GLOBAL_INT
        convention (:mod:`.mission`: the map's z = 0 is at ``origin.alt_m``); latitude and
        longitude are converted exactly (:mod:`.frames`). For the frames to agree, the
        vehicle's home (the SITL's start altitude) must be at ``origin.alt_m`` + the station's
        z, and its altitude must be AMSL as the origin's is; any offset there (a SITL started
        at another altitude, ellipsoidal versus mean sea level heights) goes into every z.
        :meth:`from_relative` does not depend on it and is the recommended one.

        Parameters
        ----------
        t_s
            Sample times [s], see the class.
        lat_deg, lon_deg
            Latitude and longitude [deg], one per sample.
        alt_amsl_m
            Altitude above mean sea level [m], one per sample.
        origin
            The plan's (the map's) origin.

        Raises
        ------
        InvalidInputError
            If an array is not finite, out of range or of another length (the message names
            it), or as the class.

        """
        t = finite_array(t_s, 'track t_s', (None,), unit='s')
        alt = finite_array(alt_amsl_m, 'track alt_amsl_m', (t.size,), unit='m')
        return cls(t, mission_geodetic_to_enu(lat_deg, lon_deg, alt - origin.alt_m, origin,
                                              'track'))

    @classmethod
    def from_relative(cls, t_s, lat_deg, lon_deg, rel_alt_m, origin: GeodeticOrigin,
                      station_z_m: float) -> 'Track':
        """
        Return the track of samples in WGS84 latitude, longitude and height above home.

        The map z is ``rel_alt_m + station_z_m``: the vehicle's home is the station, where it
        armed, as in the mission's default frame (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT). This
        does not depend on the vehicle's idea of its AMSL altitude, so it is the recommended
        conversion (:meth:`from_geodetic` needs the home at ``origin.alt_m`` + station z).

        Parameters
        ----------
        t_s
            Sample times [s], see the class.
        lat_deg, lon_deg
            Latitude and longitude [deg], one per sample.
        rel_alt_m
            Height above home [m], one per sample.
        origin
            The plan's (the map's) origin.
        station_z_m
            The station's z in the map frame [m] (``plan.station_m[2]``).

        Raises
        ------
        InvalidInputError
            As :meth:`from_geodetic`, or if the station z is not finite.

        """
        t = finite_array(t_s, 'track t_s', (None,), unit='s')
        rel = finite_array(rel_alt_m, 'track rel_alt_m', (t.size,), unit='m')
        z = rel + real(station_z_m, 'station_z_m', unit='m')
        return cls(t, mission_geodetic_to_enu(lat_deg, lon_deg, z, origin, 'track'))


@dataclass(frozen=True)
class WaypointCheck:
    """
    One airborne plan waypoint against the track.

    Parameters
    ----------
    index
        The waypoint's index in ``plan.waypoints`` (1 .. n-2).
    seq
        Its mission item's seq for the report's profile (:func:`waypoint_of_item`).
    xyz_m
        Its position, map frame [m].
    planned_t_s
        Its arrival time in the plan [s] (it leaves ``dwell_s`` later).
    dwell_s
        Its planned dwell [s] (the item's hold: :func:`.mission.hold_time_s`).
    serves
        The ids of the users whose service the plan starts there.
    closest_m
        The least distance of the track from it [m]: of the track after the previous
        reached waypoint was reached and held (as for ``t_reached_s``) if that part comes
        within reach, else of the whole track (so a waypoint revisited later in the plan,
        such as the point above the station, gets the later pass).
    t_closest_s
        When the track is that close [s] (the first such time).
    closest_xyz_m
        Where the track is then [m].
    reached
        The whole track comes within acceptance radius + tolerance of it (so
        ``closest_m`` does).
    t_reached_s
        When the track first comes within acceptance radius + tolerance of it after the
        previous reached waypoint was reached and held for its hold time; if it does not
        after then (the waypoint was passed out of order), the first time at all; None when
        not reached [s].
    lag_s
        ``t_reached_s - planned_t_s`` [s], None when not reached.
    t_event_s
        The time of its MISSION_ITEM_REACHED event [s] (the earliest if several), None when
        there is none.
    event_lag_s
        ``t_event_s - planned_t_s`` [s], None without an event.

    """

    index: int
    seq: int
    xyz_m: tuple
    planned_t_s: float
    dwell_s: float
    serves: tuple
    closest_m: float
    t_closest_s: float
    closest_xyz_m: tuple
    reached: bool
    t_reached_s: Optional[float]
    lag_s: Optional[float]
    t_event_s: Optional[float] = None
    event_lag_s: Optional[float] = None


@dataclass(frozen=True)
class UserCheck:
    """
    One user of the plan against the track.

    Parameters
    ----------
    user_id, w, d_max_m
        The user, its priority and its largest service distance [m].
    planned_served
        Whether the plan serves it.
    en_route
        Whether the plan serves it on the way (not at a stop).
    planned_t_s
        The plan's service start [s] (None when the plan does not serve it).
    planned_xyz_m
        The plan's service point [m] (None likewise).
    dwell_s
        Its service time [s]: how long the plan hovers for it.
    served
        Whether some point of the track serves it (Algorithm 2).
    t_first_s
        When the track first serves it [s], None if never.
    first_xyz_m
        Where [m], None if never.
    lag_s
        ``t_first_s - planned_t_s`` [s] when both are set, else None. Negative when the
        track comes into the service area before the plan's service start (at a stop, the
        plan starts serving on arrival, and the area may begin before it).
    longest_service_s
        The longest stretch of time during which the track serves it without a break [s],
        from the path samples (short by at most one sample interval at each end); 0 if
        never. Compare with ``dwell_s``.
    t_at_point_s
        When the track reached the plan's waypoint that serves it (``t_reached_s`` of that
        :class:`WaypointCheck`) [s], None when the plan does not serve it or the waypoint
        was not reached: the flown counterpart of ``planned_t_s`` for a user served at a
        stop, whose planned service starts on arrival.
    point_lag_s
        ``t_at_point_s - planned_t_s`` [s], None when either is.

    """

    user_id: str
    w: float
    d_max_m: float
    planned_served: bool
    en_route: bool
    planned_t_s: Optional[float]
    planned_xyz_m: Optional[tuple]
    dwell_s: float
    served: bool
    t_first_s: Optional[float]
    first_xyz_m: Optional[tuple]
    lag_s: Optional[float]
    longest_service_s: float
    t_at_point_s: Optional[float] = None
    point_lag_s: Optional[float] = None


@dataclass(frozen=True)
class FlightReport:
    """
    What :func:`check_flight` found; :meth:`table` is its Markdown text.

    Parameters
    ----------
    profile
        The vehicle profile the mission was built for ('px4', 'ardupilot').
    acceptance_radius_m, tolerance_m
        A waypoint is reached within their sum [m].
    sample_step_m
        Largest step along the path between the samples checked for service [m].
    waypoints
        One :class:`WaypointCheck` per airborne plan waypoint, in plan order.
    users
        One :class:`UserCheck` per user of the plan, in plan order.
    planned_mission_time_s
        ``plan.mission_time_s`` [s]: from leaving the station to landing on it.
    flown_mission_time_s
        ``t_landed_s``, or the last sample's time when the track does not end on the
        ground [s].
    flown_time_source
        'landed' or 'last sample': which of the two.
    mission_time_ratio
        flown / planned (None when the plan's mission time is 0).
    t_liftoff_s
        The first sample higher than ``ground_band_m`` above (or lower below) the station
        [s], None if there is none.
    t_landed_s
        The first sample of the track's final stretch within ``ground_band_m`` of the
        station's height, after it was higher [s]; None if the track ends higher or never
        left the ground.
    landing_offset_m
        Horizontal distance of the last sample from the station [m].
    landing_height_m
        Height of the last sample above the station [m] (negative below it).
    landed_on_station
        ``landing_offset_m <= landing_tolerance_m`` and ``|landing_height_m| <=
        ground_band_m``.
    landing_tolerance_m, ground_band_m
        The tolerances of the landing [m].
    t_takeoff_event_s, t_end_event_s
        MISSION_ITEM_REACHED times of the takeoff and of the last item (land or RTL) [s],
        None without them.
    unmatched_events
        ``(seq, t_s)`` of the MISSION_ITEM_REACHED events of other items (home, speed
        change) or of a seq the mission does not have, earliest per seq.

    """

    profile: str
    acceptance_radius_m: float
    tolerance_m: float
    sample_step_m: float
    waypoints: tuple
    users: tuple
    planned_mission_time_s: float
    flown_mission_time_s: float
    flown_time_source: str
    mission_time_ratio: Optional[float]
    t_liftoff_s: Optional[float]
    t_landed_s: Optional[float]
    landing_offset_m: float
    landing_height_m: float
    landed_on_station: bool
    landing_tolerance_m: float
    ground_band_m: float
    t_takeoff_event_s: Optional[float] = None
    t_end_event_s: Optional[float] = None
    unmatched_events: tuple = ()

    def to_json_dict(self) -> dict:
        """Return the report as JSON-ready nested dicts and lists (unset values None)."""
        def plain(value):
            if isinstance(value, dict):
                return {k: plain(v) for k, v in value.items()}
            if isinstance(value, (list, tuple)):
                return [plain(v) for v in value]
            if isinstance(value, (WaypointCheck, UserCheck)):
                return {name: plain(getattr(value, name))
                        for name in value.__dataclass_fields__}
            if isinstance(value, (np.floating, np.integer, np.bool_)):
                return value.item()
            return value

        return {name: plain(getattr(self, name)) for name in self.__dataclass_fields__}

    def table(self) -> str:
        """Return the report as Markdown: a waypoints table, a users table, a summary."""
        lines = ['### Waypoints', '',
                 '| # | seq | x m | y m | z m | planned t s | dwell s | closest m | '
                 'at t s | reached | flown t s | lag s | event t s | serves |',
                 '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
        for w in self.waypoints:
            lines.append(
                f'| {w.index} | {w.seq} | {w.xyz_m[0]:.1f} | {w.xyz_m[1]:.1f} | '
                f'{w.xyz_m[2]:.1f} | {w.planned_t_s:.1f} | {w.dwell_s:g} | '
                f'{w.closest_m:.2f} | {w.t_closest_s:.1f} | {"yes" if w.reached else "NO"} | '
                f'{_fmt(w.t_reached_s)} | {_fmt(w.lag_s, signed=True)} | '
                f'{_fmt(w.t_event_s)} | {", ".join(w.serves) or "-"} |')
        lines += ['', '### Users', '',
                  '| user | w | en route | planned t s | flown t s | lag s | at point t s | '
                  'point lag s | dwell s | longest service s |',
                  '|---|---|---|---|---|---|---|---|---|---|']
        for u in self.users:
            flown = _fmt(u.t_first_s) if u.served else 'never'
            lines.append(
                f'| {u.user_id} | {u.w:.2f} | {"yes" if u.en_route else "no"} | '
                f'{_fmt(u.planned_t_s) if u.planned_served else "not planned"} | {flown} | '
                f'{_fmt(u.lag_s, signed=True)} | {_fmt(u.t_at_point_s)} | '
                f'{_fmt(u.point_lag_s, signed=True)} | {u.dwell_s:g} | '
                f'{u.longest_service_s:.1f} |')
        ratio = '' if self.mission_time_ratio is None else f', x{self.mission_time_ratio:.3f}'
        reached = sum(w.reached for w in self.waypoints)
        planned = [u for u in self.users if u.planned_served]
        lines += ['', f'mission time: planned {self.planned_mission_time_s:.1f} s, flown '
                  f'{self.flown_mission_time_s:.1f} s ({self.flown_time_source}{ratio}); '
                  f'lift-off at {_fmt(self.t_liftoff_s)} s; waypoints reached '
                  f'{reached}/{len(self.waypoints)}; planned users served '
                  f'{sum(u.served for u in planned)}/{len(planned)}; landing '
                  f'{self.landing_offset_m:.2f} m from the station, '
                  f'{self.landing_height_m:+.2f} m above it '
                  f'({"on" if self.landed_on_station else "NOT on"} the station within '
                  f'{self.landing_tolerance_m:g} m)']
        return '\n'.join(lines) + '\n'


def _fmt(value: Optional[float], signed: bool = False) -> str:
    """Return a time for a table: one decimal, '-' for None."""
    if value is None:
        return '-'
    return f'{value:+.1f}' if signed else f'{value:.1f}'


def _mission_layout(plan: Plan, profile: str) -> tuple:
    """
    Return ({waypoint index: seq}, takeoff seq, end seq) of the plan's mission.

    Taken from the items :func:`.mission.mission_items_from_plan` builds for the profile:
    the NAV_WAYPOINT items after the NAV_TAKEOFF are the airborne plan waypoints 1 .. n-2 in
    order (the ArduPilot home, a NAV_WAYPOINT before it, is none of them), the last item
    the land (or RTL).
    """
    items = mission_items_from_plan(plan, profile=profile)
    takeoff = next(i for i, item in enumerate(items) if item.command == MAV_CMD_NAV_TAKEOFF)
    nav = [item.seq for item in items[takeoff + 1:] if item.command == MAV_CMD_NAV_WAYPOINT]
    if len(nav) != len(plan.waypoints) - 2 or items[-1].command not in (
            MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH):
        raise InvalidInputError(          # the layout of core/mission.py changed
            f'mission of {len(plan.waypoints)} plan waypoints has {len(nav)} NAV_WAYPOINT '
            'items after the takeoff; expected one per airborne waypoint')
    return dict(enumerate(nav, start=1)), items[takeoff].seq, items[-1].seq


def waypoint_of_item(plan: Plan, profile: str = 'px4') -> dict:
    """
    Return {mission item seq: plan waypoint index} of the plan's NAV_WAYPOINT items.

    Derived from the items :func:`.mission.mission_items_from_plan` builds (not a fixed
    offset): for 'px4' seq = index + 1 (takeoff 0, speed change 1), for 'ardupilot'
    seq = index + 2 (its home item first).

    Parameters
    ----------
    plan
        The plan flown.
    profile
        The vehicle profile the mission was built for.

    Raises
    ------
    InvalidInputError
        If the profile is unknown or the plan makes no mission (as
        :func:`.mission.mission_items_from_plan`).

    """
    check_profile(profile)
    seqs, _, _ = _mission_layout(plan, profile)
    return {seq: index for index, seq in seqs.items()}


def _events(reached: Events) -> dict:
    """Return {seq: earliest t_s} of MISSION_ITEM_REACHED events (a dict or (seq, t) pairs)."""
    if reached is None:
        return {}
    pairs = reached.items() if isinstance(reached, Mapping) else reached
    out = {}
    for k, pair in enumerate(pairs):
        try:
            seq, t = pair
        except (TypeError, ValueError):
            raise InvalidInputError(f'reached event {k}: expected (seq, t_s), got {pair!r}') \
                from None
        seq = integer(seq, f'reached event {k}: seq', lo=0, whole_float=True)
        t = real(t, f'reached event {k}: t_s', unit='s')
        out[seq] = min(t, out.get(seq, math.inf))
    return out


def _closest(track: Track, point: np.ndarray, after_s: float = -math.inf) -> Optional[tuple]:
    """
    Return (distance [m], time [s], position (3,)) of the track's closest approach to a point.

    Only the track from ``after_s`` on counts; None if it ends before. The first closest
    point wins a tie.
    """
    t0, dt = track.t_s[:-1], np.diff(track.t_s)
    live = np.flatnonzero(t0 + dt >= after_s)
    if live.size == 0:
        return None
    a = track.xyz_m[:-1][live]
    d = np.diff(track.xyz_m, axis=0)[live]
    t0, dt = t0[live], dt[live]
    timed = dt > 0.0
    s_min = np.where(timed, np.clip((after_s - t0) / np.where(timed, dt, 1.0), 0.0, 1.0), 0.0)
    length2 = np.einsum('ij,ij->i', d, d)
    moving = length2 > 0.0
    s = np.where(moving, np.einsum('ij,ij->i', point - a, d) / np.where(moving, length2, 1.0),
                 0.0)
    s = np.clip(s, s_min, 1.0)
    q = a + s[:, None] * d
    dist = np.linalg.norm(q - point, axis=1)
    k = int(np.argmin(dist))
    return float(dist[k]), float(t0[k] + s[k] * dt[k]), q[k]


def _inside_intervals(track: Track, point: np.ndarray, radius: float) -> tuple:
    """
    Return the time intervals, per segment, when the track is within ``radius`` of ``point``.

    Returns
    -------
    tuple
        (t_in (n-1,), t_out (n-1,), hit (n-1,) bool): segment k is inside the ball from
        t_in[k] to t_out[k] where hit[k].

    """
    a = track.xyz_m[:-1]
    d = np.diff(track.xyz_m, axis=0)
    rel = a - point
    length2 = np.einsum('ij,ij->i', d, d)
    half_b = np.einsum('ij,ij->i', d, rel)
    c = np.einsum('ij,ij->i', rel, rel) - radius ** 2
    moving = length2 > 0.0
    disc = half_b ** 2 - length2 * c
    root = np.sqrt(np.maximum(disc, 0.0))
    safe = np.where(moving, length2, 1.0)
    s_lo = np.where(moving, np.maximum((-half_b - root) / safe, 0.0), 0.0)
    s_hi = np.where(moving, np.minimum((-half_b + root) / safe, 1.0), 1.0)
    hit = np.where(moving, (disc >= 0.0) & (s_lo <= s_hi), c <= 0.0)
    t0, dt = track.t_s[:-1], np.diff(track.t_s)
    return t0 + s_lo * dt, t0 + s_hi * dt, hit


def _first_within(t_in: np.ndarray, t_out: np.ndarray, hit: np.ndarray,
                  after_s: float) -> Optional[float]:
    """Return the first time >= ``after_s`` inside the intervals, None if there is none."""
    live = hit & (t_out >= after_s)
    if not live.any():
        return None
    return float(np.min(np.maximum(t_in[live], after_s)))


def _densify(track: Track, step_m: float) -> tuple:
    """
    Return the track sampled every ``step_m`` or closer along its path, every sample kept.

    Returns
    -------
    tuple
        (points (k, 3) [m], times (k,) [s]); consecutive points lie on one segment of the
        track, where time is linear in the position.

    """
    xyz, t = track.xyz_m, track.t_s
    d = np.diff(xyz, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(d, axis=1) / step_m).astype(np.int64))
    seg = np.repeat(np.arange(n.size), n)
    local = np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n) + 1
    frac = local / n[seg]
    points = np.vstack([xyz[:1], xyz[seg] + frac[:, None] * d[seg]])
    times = np.concatenate([t[:1], t[seg] + frac * (t[seg + 1] - t[seg])])
    return points, times


def _first_service(points: np.ndarray, times: np.ndarray, user: GroundUser, d_max: float,
                   los: LosIndex) -> tuple:
    """
    Return (t_first or None, point or None, longest service [s]) of one user along the path.

    The first valid sample is refined by bisection towards the sample before it (on the same
    segment of the track) to within ``REFINE_M``, keeping the valid end.
    """
    ok = valid_service_points(points, user, d_max, los)
    if not ok.any():
        return None, None, 0.0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    starts, ends = edges[::2], edges[1::2] - 1
    longest = float(np.max(times[ends] - times[starts]))
    i = int(starts[0])
    if i == 0:
        return float(times[0]), points[0].copy(), longest
    p_bad, p_ok = points[i - 1], points[i]
    t_bad, t_ok = times[i - 1], times[i]
    while np.linalg.norm(p_ok - p_bad) > REFINE_M:
        p_mid, t_mid = (p_bad + p_ok) / 2.0, (t_bad + t_ok) / 2.0
        if valid_service_points(p_mid[None, :], user, d_max, los)[0]:
            p_ok, t_ok = p_mid, t_mid
        else:
            p_bad, t_bad = p_mid, t_mid
    return float(t_ok), p_ok, longest


def _tuple(xyz) -> tuple:
    return tuple(float(v) for v in xyz)


def check_flight(plan: Plan, track: Track, los_index: LosIndex, *, acceptance_radius_m: float,
                 tolerance_m: float, reached: Events = None, profile: str = 'px4',
                 sample_step_m: float = 0.5, landing_tolerance_m: float = 1.0,
                 ground_band_m: float = 0.5) -> FlightReport:
    """
    Compare a flown track with its plan (see the module docstring).

    Parameters
    ----------
    plan
        The plan flown (its mission: :func:`.mission.mission_items_from_plan`).
    track
        The flown track, in the plan's map frame (:meth:`Track.from_relative`).
    los_index
        Line-of-sight index of the plan's map.
    acceptance_radius_m
        The mission's NAV_WAYPOINT acceptance radius [m], >= 0.
    tolerance_m
        Slack on it [m], >= 0: a waypoint is reached when the track comes within the sum.
    reached
        MISSION_ITEM_REACHED events: {seq: t_s} or (seq, t_s) pairs
        (:meth:`FlightRecord.reached_events`), or None.
    profile
        The vehicle profile the mission was built for: it decides the item seqs.
    sample_step_m
        Largest step along the path between the samples checked for service [m], > 0.
    landing_tolerance_m
        Largest horizontal distance of the last sample from the station that counts as
        landed on it [m], >= 0.
    ground_band_m
        Heights within this of the station's count as on the ground [m], >= 0.

    Returns
    -------
    FlightReport

    Raises
    ------
    InvalidInputError
        If an argument is invalid (the message names it) or the plan makes no mission.

    """
    check_profile(profile)
    acceptance_radius_m = real(acceptance_radius_m, 'acceptance_radius_m', lo=0.0, unit='m')
    tolerance_m = real(tolerance_m, 'tolerance_m', lo=0.0, unit='m')
    sample_step_m = real(sample_step_m, 'sample_step_m', lo=0.0, lo_open=True, unit='m')
    landing_tolerance_m = real(landing_tolerance_m, 'landing_tolerance_m', lo=0.0, unit='m')
    ground_band_m = real(ground_band_m, 'ground_band_m', lo=0.0, unit='m')
    events = _events(reached)
    seq_of, takeoff_seq, end_seq = _mission_layout(plan, profile)
    radius = acceptance_radius_m + tolerance_m

    waypoints = []
    cursor = -math.inf              # the previous reached waypoint's arrival + hold
    for index in range(1, len(plan.waypoints) - 1):
        wp = plan.waypoints[index]
        point = wp.position()
        closest, t_closest, where = _closest(track, point)
        ok = closest <= radius
        after = _closest(track, point, cursor)
        if after is not None and after[0] <= radius:
            closest, t_closest, where = after
        t_reached = None
        if ok:
            intervals = _inside_intervals(track, point, radius)
            t_reached = _first_within(*intervals, cursor)
            if t_reached is None:
                t_reached = _first_within(*intervals, -math.inf)
            else:
                cursor = t_reached + hold_time_s(wp.dwell_s, profile)
        seq = seq_of[index]
        t_event = events.get(seq)
        waypoints.append(WaypointCheck(
            index, seq, _tuple(point), wp.t_s, wp.dwell_s, tuple(wp.serves), closest,
            t_closest, _tuple(where), bool(ok), t_reached,
            None if t_reached is None else t_reached - wp.t_s, t_event,
            None if t_event is None else t_event - wp.t_s))

    points, times = _densify(track, sample_step_m)
    at_point = {uid: w.t_reached_s for w in waypoints for uid in w.serves}
    users = []
    for pu in plan.users:
        user = GroundUser(pu.user_id, *(float(v) for v in pu.position_m), pu.w, pu.dwell_s)
        t_first, first, longest = _first_service(points, times, user, float(pu.d_max_m),
                                                 los_index)
        planned_t = pu.t_s if pu.served else None
        t_point = at_point.get(pu.user_id) if pu.served else None
        users.append(UserCheck(
            pu.user_id, pu.w, pu.d_max_m, bool(pu.served), bool(pu.en_route), planned_t,
            None if not pu.served or pu.service_xyz_m is None else _tuple(pu.service_xyz_m),
            pu.dwell_s, t_first is not None, t_first,
            None if first is None else _tuple(first),
            None if t_first is None or planned_t is None else t_first - planned_t, longest,
            t_point, None if t_point is None else t_point - planned_t))

    station = np.asarray(plan.station_m, dtype=float)
    height = track.xyz_m[:, 2] - station[2]
    ground = np.abs(height) <= ground_band_m
    airborne = np.flatnonzero(~ground)
    t_liftoff = float(track.t_s[airborne[0]]) if airborne.size else None
    t_landed = None
    if airborne.size and ground[-1]:
        t_landed = float(track.t_s[airborne[-1] + 1])
    flown = t_landed if t_landed is not None else float(track.t_s[-1])
    last = track.xyz_m[-1]
    offset = float(np.hypot(*(last[:2] - station[:2])))
    planned = float(plan.mission_time_s)
    matched = set(seq_of.values()) | {takeoff_seq, end_seq}
    return FlightReport(
        profile=profile, acceptance_radius_m=acceptance_radius_m, tolerance_m=tolerance_m,
        sample_step_m=sample_step_m, waypoints=tuple(waypoints), users=tuple(users),
        planned_mission_time_s=planned, flown_mission_time_s=flown,
        flown_time_source=TIME_SOURCES[0] if t_landed is not None else TIME_SOURCES[1],
        mission_time_ratio=flown / planned if planned > 0.0 else None,
        t_liftoff_s=t_liftoff, t_landed_s=t_landed, landing_offset_m=offset,
        landing_height_m=float(height[-1]),
        landed_on_station=bool(offset <= landing_tolerance_m
                               and abs(height[-1]) <= ground_band_m),
        landing_tolerance_m=landing_tolerance_m, ground_band_m=ground_band_m,
        t_takeoff_event_s=events.get(takeoff_seq), t_end_event_s=events.get(end_seq),
        unmatched_events=tuple(sorted((s, t) for s, t in events.items() if s not in matched)))


# -- Flight record file ---------------------------------------------------------------------

#: The per-sample arrays of a flight record, in file order.
_ARRAYS = ('t_s', 'lat_deg', 'lon_deg', 'alt_amsl_m', 'rel_alt_m')
#: Their bounds and units: (lo, hi, unit).
_ARRAY_BOUNDS = {'t_s': (None, None, 's'), 'lat_deg': (-90.0, 90.0, 'deg'),
                 'lon_deg': (-180.0, 180.0, 'deg'), 'alt_amsl_m': (None, None, 'm'),
                 'rel_alt_m': (None, None, 'm')}


def _sample_array(value, name: str, n: Optional[int]) -> np.ndarray:
    """Return one per-sample array of a record, checked: numbers (no bool, no text), bounds."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise InvalidInputError(f'{name} must be a list of numbers, got {type(value).__name__}')
    for k, v in enumerate(value):
        if not is_real(v):
            raise InvalidInputError(f'{name}[{k}] must be a number, got {v!r}')
    lo, hi, unit = _ARRAY_BOUNDS[name]
    arr = np.array(value, dtype=float)
    bad = np.flatnonzero(~np.isfinite(arr) | ((arr < lo) if lo is not None else False)
                         | ((arr > hi) if hi is not None else False))
    if bad.size:
        k = int(bad[0])
        real(value[k], f'{name}[{k}]', lo=lo, hi=hi, unit=unit)
    if n is not None and arr.size != n:
        raise InvalidInputError(f'{name} must have one value per sample of t_s ({n}), got '
                                f'{arr.size}')
    arr.setflags(write=False)
    return arr


def _json_scalar(value) -> bool:
    """Return True if ``value`` is a JSON null, boolean, string or finite number."""
    return (value is None or isinstance(value, (bool, str))
            or (is_real(value) and math.isfinite(value)))


@dataclass(frozen=True, eq=False)
class FlightRecord:
    """
    A recorded flight: the flight record file's content (see the module docstring).

    Parameters
    ----------
    autopilot
        'px4' or 'ardupilot' (the vehicle profile of the mission flown).
    t_s, lat_deg, lon_deg, alt_amsl_m, rel_alt_m : (n,) float
        The samples: time from the mission start [s] (non-decreasing, n >= 2), WGS84
        latitude and longitude [deg], altitude above mean sea level and above home [m].
    events
        ``(kind, seq, t_s)`` of the vehicle's mission events (kind 'reached': a
        MISSION_ITEM_REACHED).
    battery
        Free-form battery data (values: numbers, strings, booleans, nulls, lists of numbers
        or nulls).

    Raises
    ------
    InvalidInputError
        Naming the bad field (``flight record: lat_deg[3] must be a finite number in
        [-90, 90] deg, got 91.0``).

    """

    autopilot: str
    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_amsl_m: np.ndarray
    rel_alt_m: np.ndarray
    events: tuple = ()
    battery: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            self._check()
        except InvalidInputError as err:
            raise InvalidInputError(f'flight record: {err}') from err

    def _check(self) -> None:
        choice(self.autopilot, 'autopilot', PROFILES)
        t = _sample_array(self.t_s, 't_s', None)
        if t.size < 2:
            raise InvalidInputError(f't_s must have at least 2 samples, got {t.size}')
        back = np.flatnonzero(np.diff(t) < 0.0)
        if back.size:
            k = int(back[0]) + 1
            raise InvalidInputError(f't_s must not decrease: t_s[{k}] = {t[k]!r} s is before '
                                    f't_s[{k - 1}] = {t[k - 1]!r} s')
        object.__setattr__(self, 't_s', t)
        for name in _ARRAYS[1:]:
            object.__setattr__(self, name, _sample_array(getattr(self, name), name, t.size))
        if not isinstance(self.events, (list, tuple)):
            raise InvalidInputError(f'events must be a list of [kind, seq, t_s], got '
                                    f'{type(self.events).__name__}')
        events = []
        for k, event in enumerate(self.events):
            if isinstance(event, dict) and set(event) == {'kind', 'seq', 't_s'}:
                event = (event['kind'], event['seq'], event['t_s'])
            if not isinstance(event, (list, tuple)) or len(event) != 3:
                raise InvalidInputError(f'events[{k}] must be [kind, seq, t_s], got {event!r}')
            kind, seq, t_event = event
            if not isinstance(kind, str) or not kind:
                raise InvalidInputError(f'events[{k}] kind must be a non-empty string, got '
                                        f'{kind!r}')
            events.append((kind, integer(seq, f'events[{k}] seq', lo=-1, whole_float=True),
                           real(t_event, f'events[{k}] t_s', unit='s')))
        object.__setattr__(self, 'events', tuple(events))
        if not isinstance(self.battery, dict):
            raise InvalidInputError(f'battery must be an object, got '
                                    f'{type(self.battery).__name__}')
        for key, value in self.battery.items():
            if not isinstance(key, str):
                raise InvalidInputError(f'battery keys must be strings, got {key!r}')
            if isinstance(value, (list, tuple)):
                bad = [v for v in value if not (v is None or (is_real(v) and math.isfinite(v)))]
                if bad:
                    raise InvalidInputError(f'battery.{key} must hold finite numbers or nulls, '
                                            f'got {bad[0]!r}')
            elif not _json_scalar(value):
                raise InvalidInputError(f'battery.{key} must be a number, a string, a boolean, '
                                        f'null or a list of numbers, got {value!r}')
        object.__setattr__(self, 'battery', dict(self.battery))

    def reached_events(self) -> list:
        """Return ``(seq, t_s)`` of the MISSION_ITEM_REACHED events, in record order."""
        return [(seq, t) for kind, seq, t in self.events if kind == EVENT_REACHED]

    def track(self, origin: GeodeticOrigin, station_z_m: Optional[float] = None, *,
              altitude: str = 'relative') -> Track:
        """
        Return the track in the map frame of ``origin``.

        Parameters
        ----------
        origin
            The plan's origin.
        station_z_m
            The station's z in the map frame [m]; needed for ``altitude='relative'``.
        altitude
            'relative' (``rel_alt_m`` + station z: :meth:`Track.from_relative`, the
            recommended one) or 'amsl' (``alt_amsl_m`` - origin altitude:
            :meth:`Track.from_geodetic`).

        Raises
        ------
        InvalidInputError
            If ``altitude`` is unknown, or 'relative' without a station z.

        """
        choice(altitude, 'altitude', ALTITUDES)
        if altitude == 'amsl':
            return Track.from_geodetic(self.t_s, self.lat_deg, self.lon_deg, self.alt_amsl_m,
                                       origin)
        if station_z_m is None:
            raise InvalidInputError("altitude 'relative' needs the station's z (station_z_m)")
        return Track.from_relative(self.t_s, self.lat_deg, self.lon_deg, self.rel_alt_m,
                                   origin, station_z_m)

    def to_json_dict(self) -> dict:
        """Return the record as the flight record file's JSON structure."""
        out = {'format_version': FLIGHT_FORMAT_VERSION, 'autopilot': self.autopilot}
        out.update({name: getattr(self, name).tolist() for name in _ARRAYS})
        out['events'] = [list(event) for event in self.events]
        out['battery'] = {k: list(v) if isinstance(v, tuple) else v
                          for k, v in self.battery.items()}
        return out

    @classmethod
    def from_json_dict(cls, data) -> 'FlightRecord':
        """
        Read a record from its JSON structure.

        Raises
        ------
        InvalidInputError
            If it is not an object, a required key is missing, the format version is not
            1, or a field is malformed (the message names it).

        """
        if not isinstance(data, dict):
            raise InvalidInputError(f'flight record: expected an object, got '
                                    f'{type(data).__name__}')
        for key in ('format_version', 'autopilot') + _ARRAYS:
            if key not in data:
                raise InvalidInputError(f'flight record: missing key {key!r}')
        version = data['format_version']
        if not is_real(version) or version != FLIGHT_FORMAT_VERSION:
            raise InvalidInputError(f'flight record: format_version must be '
                                    f'{FLIGHT_FORMAT_VERSION}, got {version!r}')
        unknown = sorted(set(data) - {'format_version', 'autopilot', 'events', 'battery',
                                      *_ARRAYS})
        if unknown:
            raise InvalidInputError(f'flight record: unknown key {unknown[0]!r}')
        return cls(data['autopilot'], *(data[name] for name in _ARRAYS),
                   events=data.get('events', []), battery=data.get('battery', {}))


def read_flight_json(path) -> FlightRecord:
    """
    Read a flight record file (see the module docstring).

    Raises
    ------
    InvalidInputError
        If the file cannot be read, is not JSON, or a field is wrong; the message names the
        file and the field.

    """
    try:
        with open(path, encoding='utf-8') as src:
            data = json.load(src)
    except OSError as err:
        raise InvalidInputError(f'flight record {path}: cannot read: {err.strerror}') from err
    except json.JSONDecodeError as err:
        raise InvalidInputError(f'flight record {path}: not valid JSON: {err}') from err
    try:
        return FlightRecord.from_json_dict(data)
    except InvalidInputError as err:
        text = str(err).removeprefix('flight record: ')
        raise InvalidInputError(f'flight record {path}: {text}') from err


def write_flight_json(path, record: FlightRecord) -> None:
    """
    Write a flight record file (strict JSON: NaN-free).

    Parameters
    ----------
    path
        The file to write.
    record
        The record (checked when it was made).

    """
    with open(path, 'w', encoding='utf-8') as out:
        json.dump(record.to_json_dict(), out, indent=1, allow_nan=False)
        out.write('\n')
