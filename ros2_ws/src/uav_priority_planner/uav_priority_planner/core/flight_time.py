"""
When the autopilot gets where: the plan's times as a multicopter autopilot flies its mission.

The optimizers use the paper's model: constant speed on every leg, vertical climb and descent
at one speed. A real autopilot flying the mission of a plan does not (measured on ArduCopter
and PX4 SITL, see the README): it accelerates and brakes, slows down at corners and stops at
a waypoint with a hold, climbs and descends at its own vertical speeds, and lands slowly over
its last metres. :func:`retime_plan` recomputes the times of a plan's waypoints, of its users'
service and of the mission with :class:`FlightDynamics` of that autopilot, so that a planned
service time is what the flown mission shows:

- every leg between consecutive waypoints is flown with a trapezoidal speed profile:
  acceleration ``accel_mps2`` (``accel_z_mps2`` on a vertical leg) up to the cruise speed
  (the plan's speed; ``climb_mps``/``descent_mps`` vertically) and down to the speed at the
  next waypoint, or a triangle where the leg is too short;
- the speed through a waypoint is 0 where the vehicle holds (a dwell), where a horizontal
  leg meets a vertical one and at a turn of 90 degrees or more; otherwise the cruise speed
  times ``cos(turn)`` (straight on: no slowing, an en-route service point on a straight
  leg costs nothing); a forward and a backward pass keep every change of speed within the
  acceleration;
- the take-off climbs at ``takeoff_mps``; the landing descends at ``descent_mps`` down to
  ``land_slow_m`` above the station and at ``land_speed_mps`` below it, and the vehicle is
  on the ground ``land_detect_s`` after touching down (the autopilot's land detector).

``FlightDynamics.of('none', ...)`` is the paper's model itself; the plan's times are then
left as the optimizer computed them. The defaults of 'ardupilot' and 'px4' are those
autopilots' default parameters (named in :data:`AUTOPILOT_DEFAULTS`), with
``corner_exponent``, ``takeoff_extra_s`` and ``land_detect_s`` calibrated on SITL flights.
"""

from dataclasses import dataclass, replace
import math
from typing import Optional, TYPE_CHECKING

import numpy as np

from .errors import InvalidInputError
from .validate import choice, real

if TYPE_CHECKING:  # the config imports this module, and the plan imports the config
    from .plan import Plan

#: Time models: the paper's constant speed, or one of the autopilots.
AUTOPILOTS = ('none', 'ardupilot', 'px4')

#: Parameters of each autopilot's multicopter: its defaults (the parameter each comes from)
#: and, marked "fit", values fitted to the waypoint arrival times of four SITL flights at
#: speed-up 10 (two per autopilot, Helsinki, 5 m/s, 63 m climb; residuals in the README).
AUTOPILOT_DEFAULTS = {
    # ArduCopter 4.7: WPNAV_ACCEL 250 cm/s/s, WPNAV_ACCEL_Z 100 cm/s/s, WPNAV_SPEED_UP
    # 250 cm/s (also the AUTO take-off), WPNAV_SPEED_DN 150 cm/s, LAND_SPEED 50 cm/s below
    # LAND_ALT_LOW 1000 cm; fit: jerk 1.5 m/s^3 (WPNAV_JERK is 1), 0.6 s more to lift off,
    # 3.4 s from touch-down to landed.
    'ardupilot': {'accel_mps2': 2.5, 'accel_z_mps2': 1.0, 'jerk_mps3': 1.5,
                  'jerk_z_mps3': 1.5, 'climb_mps': 2.5, 'descent_mps': 1.5,
                  'takeoff_mps': 2.5, 'land_speed_mps': 0.5, 'land_slow_m': 10.0,
                  'corner_exponent': 1.0, 'takeoff_extra_s': 0.6, 'land_detect_s': 3.4},
    # PX4 1.17: MPC_ACC_HOR 3 m/s/s, MPC_ACC_UP_MAX 4 / MPC_ACC_DOWN_MAX 3 m/s/s,
    # MPC_Z_V_AUTO_UP 3 m/s, MPC_Z_V_AUTO_DN 1.5 m/s, MPC_LAND_SPEED 0.7 m/s; fit: jerk
    # 0.6 m/s^3 (MPC_JERK_AUTO is 4: its trajectory is smoother than a jerk limit), the
    # take-off at 2 m/s on average (MPC_TKO_SPEED 1.5 m/s, then faster), the landing slow
    # over its last 13 m (MPC_LAND_ALT1 10 m, ALT2 5 m), 3.2 s from touch-down to landed.
    'px4': {'accel_mps2': 3.0, 'accel_z_mps2': 3.0, 'jerk_mps3': 0.6,
            'jerk_z_mps3': math.inf, 'climb_mps': 3.0, 'descent_mps': 1.5,
            'takeoff_mps': 2.0, 'land_speed_mps': 0.7, 'land_slow_m': 13.0,
            'corner_exponent': 1.0, 'takeoff_extra_s': 0.0, 'land_detect_s': 3.2},
}

# Below this horizontal (vertical) extent [m] a leg counts as vertical (horizontal).
_FLAT_M = 1e-6


@dataclass(frozen=True)
class FlightDynamics:
    """
    How an autopilot flies a mission (module docstring); speeds [m/s], accelerations [m/s^2].

    ``autopilot`` is 'none' (the paper's model: :func:`retime_plan` keeps the plan's times),
    'ardupilot' or 'px4'. ``corner_exponent`` p: the speed through a turn of angle theta < 90
    degrees is ``speed * cos(theta) ** p``. ``takeoff_extra_s`` [s] is added to the take-off
    (arming to climbing), ``land_detect_s`` [s] to the landing.

    Raises
    ------
    InvalidInputError
        If the autopilot is unknown or a value is not a finite number in its range (the
        message names the field).

    """

    autopilot: str
    speed_mps: float
    accel_mps2: float = math.inf
    accel_z_mps2: float = math.inf
    jerk_mps3: float = math.inf
    jerk_z_mps3: float = math.inf
    climb_mps: float = math.inf
    descent_mps: float = math.inf
    takeoff_mps: float = math.inf
    land_speed_mps: float = math.inf
    land_slow_m: float = 0.0
    corner_exponent: float = 0.0
    takeoff_extra_s: float = 0.0
    land_detect_s: float = 0.0

    def __post_init__(self) -> None:
        choice(self.autopilot, 'autopilot', AUTOPILOTS)
        for name in ('speed_mps', 'accel_mps2', 'accel_z_mps2', 'jerk_mps3', 'jerk_z_mps3',
                     'climb_mps', 'descent_mps', 'takeoff_mps', 'land_speed_mps'):
            value = getattr(self, name)
            if not (name != 'speed_mps' and value == math.inf):
                real(value, f'flight dynamics {name}', lo=0.0, lo_open=True,
                     unit=('m/s^2' if 'accel' in name else 'm/s^3' if 'jerk' in name
                           else 'm/s'))
        for name in ('land_slow_m', 'corner_exponent', 'takeoff_extra_s', 'land_detect_s'):
            real(getattr(self, name), f'flight dynamics {name}', lo=0.0)

    @classmethod
    def of(cls, autopilot: str, speed_mps: float, climb_mps: Optional[float] = None,
           **overrides) -> 'FlightDynamics':
        """
        Return the dynamics of ``autopilot`` flying at ``speed_mps``.

        Parameters
        ----------
        autopilot
            'none', 'ardupilot' or 'px4'.
        speed_mps
            The plan's horizontal speed [m/s] (the mission's DO_CHANGE_SPEED).
        climb_mps
            Climb and descent speed [m/s] that overrides the autopilot's (None: its
            defaults; for 'none', the horizontal speed).
        overrides
            Fields of :class:`FlightDynamics` that replace the autopilot's defaults.

        """
        choice(autopilot, 'autopilot', AUTOPILOTS)
        if autopilot == 'none':
            vertical = speed_mps if climb_mps is None else climb_mps
            values = {'climb_mps': vertical, 'descent_mps': vertical, 'takeoff_mps': vertical,
                      'land_speed_mps': vertical}
        else:
            values = dict(AUTOPILOT_DEFAULTS[autopilot])
            if climb_mps is not None:
                values.update({'climb_mps': climb_mps, 'descent_mps': climb_mps,
                               'takeoff_mps': climb_mps})
        values.update(overrides)
        return cls(autopilot, speed_mps, **values)


def _ramp_s(delta: float, accel: float, jerk: float) -> float:
    """Return the duration [s] of a jerk-limited change of speed by ``delta`` (S-curve)."""
    if delta <= 0.0:
        return 0.0
    if jerk == math.inf:
        return delta / accel
    if delta >= accel * accel / jerk:
        return delta / accel + accel / jerk
    return 2.0 * math.sqrt(delta / jerk)


def _leg_time(length: float, v_in: float, v_out: float, cruise: float, accel: float,
              jerk: float = math.inf) -> float:
    """
    Return the time [s] of a leg flown from ``v_in`` to ``v_out``, cruise and accel capped.

    Speeding up from v to V (and slowing down) takes :func:`_ramp_s` over the distance
    (v + V) / 2 times that time (a symmetric S-curve; with ``jerk`` inf a constant
    acceleration); a leg too short for the cruise speed peaks at the highest speed whose
    two ramps fit in it (bisection).
    """
    if length <= 0.0:
        return 0.0
    if accel == math.inf:
        return length / cruise

    def ramps(peak: float) -> tuple:
        up, down = _ramp_s(peak - v_in, accel, jerk), _ramp_s(peak - v_out, accel, jerk)
        return up + down, 0.5 * (peak + v_in) * up + 0.5 * (peak + v_out) * down

    duration, covered = ramps(cruise)
    if covered <= length:
        return duration + (length - covered) / cruise
    low, high = max(v_in, v_out), cruise
    for _ in range(60):
        mid = 0.5 * (low + high)
        if ramps(mid)[1] <= length:
            low = mid
        else:
            high = mid
    duration, covered = ramps(low)
    return duration + max(length - covered, 0.0) / max(low, 1e-9)


def waypoint_times(xyz_m, dwell_s, dynamics: FlightDynamics) -> np.ndarray:
    """
    Return the arrival time [s] at each waypoint of a mission, 0 at the first (the station).

    The vehicle leaves waypoint k at ``t[k] + dwell_s[k]``. The first leg is the take-off,
    the last the landing (both vertical at the station); every other leg as in the module
    docstring.

    Parameters
    ----------
    xyz_m
        (N, 3) waypoints, N >= 2, in the map frame [m].
    dwell_s
        (N,) hold at each waypoint [s].
    dynamics
        The autopilot's dynamics.

    Raises
    ------
    InvalidInputError
        If the shapes differ or a value is not finite.

    """
    xyz = np.asarray(xyz_m, dtype=float)
    dwell = np.asarray(dwell_s, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) < 2 or dwell.shape != (len(xyz),):
        raise InvalidInputError(f'waypoint_times: expected (N, 3) waypoints, N >= 2, and N '
                                f'dwells, got {xyz.shape} and {dwell.shape}')
    if not (np.isfinite(xyz).all() and np.isfinite(dwell).all()):
        raise InvalidInputError('waypoint_times: waypoints and dwells must be finite')
    d = dynamics
    n = len(xyz)
    seg = np.diff(xyz, axis=0)
    horizontal = np.hypot(seg[:, 0], seg[:, 1])
    vertical = seg[:, 2]
    flat = np.abs(vertical) <= _FLAT_M
    upright = horizontal <= _FLAT_M
    # Cruise speed and acceleration of each leg, and the speed through each waypoint.
    cruise = np.where(upright, np.where(vertical > 0.0, d.climb_mps, d.descent_mps),
                      d.speed_mps)
    accel = np.where(upright, d.accel_z_mps2, d.accel_mps2)
    jerk = np.where(upright, d.jerk_z_mps3, d.jerk_mps3)
    length = np.where(upright, np.abs(vertical), np.hypot(horizontal, vertical))
    through = np.zeros(n)
    for k in range(1, n - 1):
        a, b = seg[k - 1], seg[k]
        if dwell[k] > 0.0 or length[k - 1] == 0.0 or length[k] == 0.0:
            continue
        if upright[k - 1] != upright[k] or not (flat[k - 1] or upright[k - 1]):
            continue  # a climb meets a horizontal leg (or a slanted one): stop there
        cos_turn = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
        if cos_turn <= 0.0:
            continue
        through[k] = min(cruise[k - 1], cruise[k]) * (
            1.0 if d.corner_exponent == 0.0 else cos_turn ** d.corner_exponent)
    # Keep each change of speed within the leg's acceleration (forward, then backward).
    for k in range(1, n - 1):
        through[k] = min(through[k], math.sqrt(through[k - 1] ** 2
                                               + 2.0 * accel[k - 1] * length[k - 1]))
    for k in range(n - 2, 0, -1):
        through[k] = min(through[k], math.sqrt(through[k + 1] ** 2 + 2.0 * accel[k] * length[k]))
    t = np.zeros(n)
    for k in range(n - 1):
        if k == 0 and upright[0] and vertical[0] > 0.0:
            leg = _leg_time(length[0], 0.0, through[1], d.takeoff_mps, accel[0], jerk[0])
            leg += d.takeoff_extra_s
        elif k == n - 2 and upright[k] and vertical[k] < 0.0:
            leg = _landing_time(length[k], d)
        else:
            leg = _leg_time(length[k], through[k], through[k + 1], cruise[k], accel[k],
                            jerk[k])
        t[k + 1] = t[k] + dwell[k] + leg
    return t


def _landing_time(height: float, d: FlightDynamics) -> float:
    """Return the time [s] of the final descent of ``height`` onto the station."""
    slow = min(height, d.land_slow_m)
    fast = height - slow
    return (_leg_time(fast, 0.0, min(d.land_speed_mps, d.descent_mps), d.descent_mps,
                      d.accel_z_mps2, d.jerk_z_mps3)
            + (slow / d.land_speed_mps if slow > 0.0 else 0.0) + d.land_detect_s)


def retime_plan(plan: 'Plan', dynamics: FlightDynamics) -> 'Plan':
    """
    Return ``plan`` with its times as ``dynamics`` fly its waypoints (module docstring).

    Waypoint ``t_s``, every served user's ``t_s`` (the arrival at the waypoint that serves
    it), the mission time, the objective sum(w^I_w t) and feasibility (the mission within
    ``t_max_s``) are recomputed; the path is unchanged. ``stats['constant_speed_mission_s']``
    keeps the optimizer's mission time and ``stats['time_model']`` names the autopilot. With
    ``dynamics.autopilot == 'none'`` the plan is returned unchanged.

    Parameters
    ----------
    plan
        A plan (its first and last waypoints are the station on the ground).
    dynamics
        The autopilot's dynamics, at the plan's speed.

    """
    if dynamics.autopilot == 'none':
        return plan
    waypoints = plan.waypoints
    t = waypoint_times([w.position() for w in waypoints], [w.dwell_s for w in waypoints],
                       dynamics)
    new_wps = tuple(replace(w, t_s=float(tk)) for w, tk in zip(waypoints, t))
    served_at = {}
    for w in new_wps:
        for uid in w.serves:
            served_at.setdefault(uid, w.t_s)
    users = tuple(replace(u, t_s=served_at[u.user_id]) if u.served and u.user_id in served_at
                  else u for u in plan.users)
    objective = float(sum(u.w ** plan.iw * u.t_s for u in users if u.served))
    mission = float(t[-1])
    stats = dict(plan.stats, time_model=dynamics.autopilot,
                 constant_speed_mission_s=plan.mission_time_s)
    return replace(plan, waypoints=new_wps, users=users, objective=objective,
                   mission_time_s=mission, feasible=plan.feasible and mission <= plan.t_max_s,
                   stats=stats)
