"""
The plan: the planner's output and the stable contract of the plan JSON file.

Positions are in the map frame (ENU, metres); times in seconds from the moment the UAV
leaves the station. ``Plan.to_json_dict`` / ``Plan.from_json_dict`` read and write the
documented file format (README, "Plan file").
"""

from dataclasses import dataclass, field
import json
import math
from typing import Optional

import numpy as np

from .config import LinkConfig
from .errors import InvalidInputError
from .frames import GeodeticOrigin
from .settings import to_mapping
from .validate import real

#: Version of the plan file format.
PLAN_FORMAT_VERSION = 1


def _dwell(value) -> float:
    """Return a dwell time [s], checked: a finite number >= 0 (:func:`.validate.real`)."""
    return real(value, 'dwell_s', lo=0.0, unit='s')


@dataclass(frozen=True)
class Waypoint:
    """
    A point of the flight path: position (ENU) [m], arrival time [s], users served there.

    ``dwell_s`` is how long the UAV hovers at the waypoint after arriving at ``t_s`` [s],
    >= 0: the sum of the dwell times of the users whose service starts there at a stop
    (0 elsewhere, and on the way). It leaves at ``t_s + dwell_s``.

    Raises
    ------
    InvalidInputError
        If ``dwell_s`` is not a finite number >= 0.

    """

    x_m: float
    y_m: float
    z_m: float
    t_s: float
    serves: tuple = ()
    dwell_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'dwell_s', _dwell(self.dwell_s))

    def position(self) -> np.ndarray:
        """Return the position as a (3,) array [m]."""
        return np.array([self.x_m, self.y_m, self.z_m])


@dataclass(frozen=True)
class PlannedUser:
    """
    One user in a plan.

    ``t_s`` and ``service_xyz_m`` are None when the user is not served; ``reason`` says why.
    ``en_route`` is True when the user is served while the UAV passes through its service
    area on the way between two stops (the paper's reinserted low-priority users).
    ``dwell_s`` is the user's service time [s], >= 0: how long the UAV hovers at the service
    point from ``t_s`` (0, the default, is an instantaneous service; only such users are
    served en route). It is the user's own, also when it is not served.

    Raises
    ------
    InvalidInputError
        If ``dwell_s`` is not a finite number >= 0.

    """

    user_id: str
    w: float
    position_m: tuple
    d_max_m: float
    served: bool
    t_s: Optional[float] = None
    service_xyz_m: Optional[tuple] = None
    reason: Optional[str] = None
    en_route: bool = False
    dwell_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'dwell_s', _dwell(self.dwell_s))


@dataclass(frozen=True)
class Plan:
    """A complete plan (see the module docstring)."""

    origin: GeodeticOrigin
    altitude_m: float
    speed_mps: float
    t_max_s: float
    iw: float
    station_m: tuple
    link: LinkConfig
    waypoints: tuple
    users: tuple
    objective: float
    mission_time_s: float
    feasible: bool
    method: str = 'alg6'
    seed: int = 0
    stats: dict = field(default_factory=dict)

    def served_users(self) -> list:
        """Return the served users, in order of service time."""
        return sorted((u for u in self.users if u.served), key=lambda u: u.t_s)

    def to_json_dict(self) -> dict:
        """Return the plan as the documented JSON structure."""
        return {
            'format_version': PLAN_FORMAT_VERSION,
            'origin': self.origin.to_dict(),
            'altitude_m': self.altitude_m,
            'speed_mps': self.speed_mps,
            't_max_s': self.t_max_s,
            'iw': self.iw,
            'station': dict(zip(('x_m', 'y_m', 'z_m'), map(float, self.station_m))),
            'link': to_mapping(self.link),
            'method': self.method,
            'seed': self.seed,
            'waypoints': [{'x_m': w.x_m, 'y_m': w.y_m, 'z_m': w.z_m, 't_s': w.t_s,
                           'serves': list(w.serves), 'dwell_s': w.dwell_s}
                          for w in self.waypoints],
            'users': [user_to_json(u) for u in self.users],
            'objective': self.objective,
            'mission_time_s': self.mission_time_s,
            'feasible': self.feasible,
            'stats': self.stats,
        }

    @classmethod
    def from_json_dict(cls, data: dict) -> 'Plan':
        """
        Read a plan from its JSON structure.

        ``dwell_s`` of a waypoint or a user may be absent (files written before it): 0.

        Raises
        ------
        InvalidInputError
            If a required key is missing or malformed (the message names it), or a dwell
            time is not finite or negative (the message names the waypoint or user).

        """
        try:
            station = data['station']
            return cls(
                origin=GeodeticOrigin(**data['origin']),
                altitude_m=float(data['altitude_m']),
                speed_mps=float(data['speed_mps']),
                t_max_s=float(data['t_max_s']),
                iw=float(data['iw']),
                station_m=(float(station['x_m']), float(station['y_m']), float(station['z_m'])),
                link=LinkConfig(**data['link']),
                waypoints=tuple(_waypoint_from_json(i, w)
                                for i, w in enumerate(data['waypoints'])),
                users=tuple(user_from_json(u) for u in data['users']),
                objective=float(data['objective']),
                mission_time_s=float(data['mission_time_s']),
                feasible=bool(data['feasible']),
                method=str(data.get('method', '')),
                seed=int(data.get('seed', 0)),
                stats=dict(data.get('stats', {})),
            )
        except KeyError as err:
            raise InvalidInputError(f'plan: missing key {err}') from err
        except InvalidInputError as err:    # a checked field: its message names it
            text = str(err)
            raise InvalidInputError(text if text.startswith('plan: ') else f'plan: {text}') \
                from err
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f'plan: malformed value: {err}') from err

    def write_json(self, path) -> None:
        """Write the plan JSON file (NaN-free; unset values are null)."""
        write_json_file(path, self.to_json_dict())

    @classmethod
    def read_json(cls, path) -> 'Plan':
        """Read a plan JSON file."""
        with open(path, encoding='utf-8') as src:
            return cls.from_json_dict(json.load(src))


def _waypoint_from_json(index: int, w: dict) -> Waypoint:
    xyz_t = (float(w['x_m']), float(w['y_m']), float(w['z_m']), float(w['t_s']))
    try:
        return Waypoint(*xyz_t, tuple(w['serves']), w.get('dwell_s', 0.0))
    except InvalidInputError as err:
        raise InvalidInputError(f'plan: waypoint {index}: {err}') from err


def write_json_file(path, data: dict) -> None:
    """Write a plan file's JSON object: indented, NaN-free (unset values are null)."""
    with open(path, 'w', encoding='utf-8') as out:
        json.dump(data, out, indent=2, allow_nan=False)
        out.write('\n')


def user_to_json(u: PlannedUser) -> dict:
    """Return a planned user as the plan file's user object."""
    sx = u.service_xyz_m if u.service_xyz_m is not None else (None, None, None)
    return {
        'id': u.user_id, 'w': u.w,
        'position': dict(zip(('x_m', 'y_m', 'z_m'), map(float, u.position_m))),
        'd_max_m': u.d_max_m, 'served': u.served, 't_s': u.t_s,
        'x_m': sx[0], 'y_m': sx[1], 'z_m': sx[2],
        'en_route': u.en_route, 'reason': u.reason, 'dwell_s': u.dwell_s,
    }


def user_from_json(d: dict) -> PlannedUser:
    """Return the planned user of a plan file's user object (InvalidInputError names it)."""
    pos = d['position']
    served = bool(d['served'])
    service = (float(d['x_m']), float(d['y_m']), float(d['z_m'])) if served else None
    t_s = float(d['t_s']) if served else None
    if served and not math.isfinite(t_s):
        raise InvalidInputError(f'plan: user {d["id"]}: served but t_s is not finite')
    position = (float(pos['x_m']), float(pos['y_m']), float(pos['z_m']))
    try:
        # PlannedUser checks the dwell (the only field it checks itself).
        return PlannedUser(user_id=str(d['id']), w=float(d['w']), position_m=position,
                           d_max_m=float(d['d_max_m']), served=served, t_s=t_s,
                           service_xyz_m=service, reason=d.get('reason'),
                           en_route=bool(d.get('en_route', False)),
                           dwell_s=d.get('dwell_s', 0.0))
    except InvalidInputError as err:
        raise InvalidInputError(f'plan: user {d["id"]}: {err}') from err


def plan_summary(plan: Plan) -> str:
    """Return a short human-readable summary: users served, order, mission time, objective."""
    served = plan.served_users()
    lines = [f'users served: {len(served)}/{len(plan.users)}']
    for u in plan.users:
        if not u.served:
            lines.append(f'  not served: {u.user_id} (w={u.w:.2f}): {u.reason}')
    dwells = any(u.dwell_s > 0.0 for u in served)
    notes = (['* = served en route'] if any(u.en_route for u in served) else []) + (
        ['+Ns = service dwell'] if dwells else [])
    lines.append('order: ' + ' -> '.join(
        f'{u.user_id}{"*" if u.en_route else ""}@{u.t_s:.0f}s'
        + (f'+{round(u.dwell_s, 1):g}s' if u.dwell_s > 0.0 else '') for u in served)
        + (f'   ({", ".join(notes)})' if notes else ''))
    lines.append(f'mission time: {plan.mission_time_s:.1f} s (t_max {plan.t_max_s:.0f} s), '
                 f'objective sum(w^{plan.iw:g} t): {plan.objective:.1f} s, '
                 f'feasible: {"yes" if plan.feasible else "no"}')
    lines.append(f'altitude {plan.altitude_m:.1f} m, speed {plan.speed_mps:g} m/s, '
                 f'{len(plan.waypoints)} waypoints, method {plan.method}, seed {plan.seed}')
    if dwells:
        lines.append(f'hovering for service: '
                     f'{sum(w.dwell_s for w in plan.waypoints):.1f} s of the mission time')
    return '\n'.join(lines)
