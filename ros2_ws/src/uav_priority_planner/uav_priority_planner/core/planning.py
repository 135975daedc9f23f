"""
The main job without ROS: obstacle map + users + config -> service areas -> plan.

Used by the ``uav-planner plan`` command and by the planner node, so both give the same
plan for the same inputs and seed.
"""

import dataclasses
from dataclasses import dataclass
import math
import time
from typing import Callable, Optional, Sequence

import numpy as np
import shapely

from .config import Config
from .constants import EVENT_MERGE_M, EVENT_MERGE_S
from .errors import InvalidInputError
from .flight_time import retime_plan
from .frames import geodetic_to_enu
from .geometry.los import LosIndex
from .obstacles import ObstacleMap
from .optimize.anytime import Progress, ProgressCallback, StopRequest
from .optimize.problem import Problem, Vehicle
from .optimize.solve import solve
from .optimize.travel import travel_model, TravelModel
from .plan import Plan, PlannedUser, Waypoint
from .safety import check_path, check_plan, SafetyLimits
from .service_area import service_area_grid, ServiceAreaStack
from .transit import flight_levels, keep_out, near_band, service_levels
from .users import GroundUser


#: Least time limit of one attempt of the energy loop [s]: an attempt that starts just before
#: the shared limit still gets this much (a positive limit, as the config requires).
MIN_ATTEMPT_S = 1e-3


@dataclass(frozen=True)
class PlanResult:
    """Outcome of :func:`plan_mission`: status, message, the plan and the service areas."""

    status: str
    success: bool
    message: str
    plan: Optional[Plan]
    areas: tuple = ()


def service_altitudes(config: Config, obstacle_map: ObstacleMap) -> tuple:
    """
    Return the altitudes the UAV serves from [m], increasing.

    ``uav.altitude_m`` if set; else by ``uav.altitude_rule``: 'ceiling': the automatic
    levels under ``uav.max_altitude_m`` (:func:`core.transit.service_levels`,
    ``uav.service_levels`` of them) that are above the station by more than the clearance
    (a station on a tall roof drops the levels under it); 'above_roofs': the tallest
    obstacle + ``uav.altitude_margin_m`` (the paper's rule), which must be under the ceiling.

    Raises
    ------
    InvalidInputError
        If the rule 'above_roofs' gives an altitude above the ceiling.

    """
    uav = config.uav
    if uav.altitude_m is not None:
        return (float(uav.altitude_m),)
    if uav.altitude_rule == 'ceiling':
        levels = service_levels(obstacle_map.cuboids, uav.max_altitude_m, uav.min_altitude_m,
                                uav.clearance_m, uav.service_levels)
        station_z = resolve_station(config, obstacle_map)[2]
        return tuple(h for h in levels if h > station_z + uav.clearance_m) or levels[-1:]
    altitude = obstacle_map.tallest_m() + uav.altitude_margin_m
    if altitude > uav.max_altitude_m:
        raise InvalidInputError(
            f'uav.altitude_rule above_roofs: the tallest obstacle '
            f'({obstacle_map.tallest_m():.1f} m) + altitude_margin_m '
            f'({uav.altitude_margin_m:g} m) = {altitude:.1f} m is above the ceiling '
            f'uav.max_altitude_m {uav.max_altitude_m:g} m; use altitude_rule ceiling to fly '
            'among the buildings, or raise the ceiling where the law allows it')
    return (max(altitude, uav.min_altitude_m),)


def resolve_altitude(config: Config, obstacle_map: ObstacleMap) -> float:
    """Return the altitude the UAV climbs to at the station: the lowest service altitude [m]."""
    return service_altitudes(config, obstacle_map)[0]


def resolve_station(config: Config, obstacle_map: ObstacleMap) -> np.ndarray:
    """
    Return the station position (3,) in the map frame [m].

    x/y come from the config (lat/lon converted with the map origin, or x/y directly);
    without either, the station is the map origin. z is the configured one, else the top
    of the highest obstacle under the station (it stands on that roof), else 0.
    """
    st = config.station
    if st.lat_deg is not None:
        x, y, _ = geodetic_to_enu(st.lat_deg, st.lon_deg, obstacle_map.origin.alt_m,
                                  obstacle_map.origin)
        x, y = float(x), float(y)
    elif st.x_m is not None:
        x, y = float(st.x_m), float(st.y_m)
    else:
        x, y = 0.0, 0.0
    if st.z_m is not None:
        z = float(st.z_m)
    else:
        z = roof_height_m(obstacle_map, x, y)
    return np.array([x, y, z])


def roof_height_m(obstacle_map: ObstacleMap, x_m: float, y_m: float) -> float:
    """Return the top of the highest obstacle whose footprint contains (x, y), else 0 [m]."""
    cub = obstacle_map.cuboids
    if len(cub) == 0:
        return 0.0
    inside = shapely.contains_xy(cub.footprints(), x_m, y_m)
    return float(cub.top_m[inside].max()) if inside.any() else 0.0


def vehicle_of(config: Config, obstacle_map: ObstacleMap) -> Vehicle:
    """
    Return the vehicle of ``config`` over ``obstacle_map``: station, altitude, speed, T_max.

    Raises
    ------
    InvalidInputError
        If the station is not below the flight altitude.

    """
    uav = config.uav
    return Vehicle(tuple(resolve_station(config, obstacle_map)),
                   resolve_altitude(config, obstacle_map), uav.speed_mps, uav.t_max_s,
                   uav.vertical_mps)


def climbing_vehicle(config: Config, obstacle_map: ObstacleMap) -> Vehicle:
    """
    Return :func:`vehicle_of` once its climb from the station keeps the clearance.

    Raises
    ------
    InvalidInputError
        If the station is not below the flight altitude, or its climb passes within the
        clearance of a building (the message names it).

    """
    vehicle = vehicle_of(config, obstacle_map)
    climb = check_path([vehicle.station_m, vehicle.above_m], obstacle_map.cuboids,
                       SafetyLimits.of(config.uav))
    if not climb.safe:
        raise InvalidInputError(f'the climb from the station to {vehicle.altitude_m:g} m is '
                                f'unsafe: {climb.violations[0].message}; move the station')
    return vehicle


def travel_of(config: Config, obstacle_map: ObstacleMap, service: tuple) -> TravelModel:
    """
    Return the travel model: straight legs, or transit among the buildings over the levels.

    The levels: the service altitudes ``service`` (:func:`service_altitudes`, increasing)
    and, when an obstacle comes within the clearance of the lowest (something to fly around
    or over), ``uav.transit_levels`` evenly spaced from it up to the ceiling.
    """
    uav = config.uav
    levels = set(service)
    if near_band(obstacle_map.cuboids, service[0], math.inf, uav.clearance_m).size:
        levels |= set(flight_levels(service[0], uav.max_altitude_m, uav.transit_levels))
    return travel_model(obstacle_map.cuboids, sorted(levels), uav.speed_mps, uav.vertical_mps,
                        uav.clearance_m)


def area_of(user: GroundUser, config: Config, altitudes: tuple, no_go: list, los: LosIndex):
    """
    Return one user's service area (Algorithm 3) at the altitudes, a stack if several.

    Each level's area leaves out ``no_go`` at that level (where the vehicle cannot be: the
    footprints grown by ``uav.clearance_m``, :func:`core.transit.keep_out`) and keeps its
    points ``service_area.margin_m`` inside the exact region.
    """
    margin = config.service_area.point_margin_m(config.uav.autopilot)
    levels = [service_area_grid(user, config.link, h, config.service_area.grid_spacing_m, los,
                                keep_out=zone, margin_m=margin)
              for h, zone in zip(altitudes, no_go)]
    return levels[0] if len(levels) == 1 else ServiceAreaStack(levels)


def service_areas(obstacle_map: ObstacleMap, users: Sequence[GroundUser], config: Config,
                  altitudes: tuple, los: LosIndex, progress: ProgressCallback = None,
                  t0: Optional[float] = None, workers=None) -> list:
    """
    Return every user's service area (:func:`area_of`), in the users' order.

    ``progress`` gets a 'service_areas' record per user (with ``workers``, one when all are
    done), its ``elapsed_s`` counted from ``t0`` (default: now). ``workers``: None (this
    process) or an object whose ``map(fn, items, *shared)`` returns ``[fn(item, *shared)
    ...]`` in order, e.g. :class:`uav_priority_planner.workers.Workers` on Ray (the areas are
    the same, bit for bit).
    """
    t0 = time.monotonic() if t0 is None else t0
    no_go = [keep_out(obstacle_map.cuboids, h, config.uav.clearance_m) for h in altitudes]
    if workers is not None:
        areas = list(workers.map(area_of, list(users), config, tuple(altitudes), no_go, los))
        if progress is not None:
            progress(Progress('service_areas', len(users), len(users), math.nan,
                              time.monotonic() - t0, 0))
        return areas
    areas = []
    for i, user in enumerate(users):
        areas.append(area_of(user, config, altitudes, no_go, los))
        if progress is not None:
            progress(Progress('service_areas', i + 1, len(users), math.nan,
                              time.monotonic() - t0, 0))
    return areas


def relay(progress: ProgressCallback, t0: float) -> ProgressCallback:
    """Return a callback passing each optimizer record on with ``elapsed_s`` from ``t0``."""
    def optimizing(record: Progress) -> None:
        if progress is not None:
            progress(dataclasses.replace(record, elapsed_s=time.monotonic() - t0))
    return optimizing


def drop_until_fits(servable: list, user_of: Callable, attempt: Callable, config: Config,
                    deadline: float) -> tuple:
    """
    Plan the servable users, dropping the lowest priorities until the plan fits T_max.

    The energy rule: if no solution serves everyone within T_max, the lowest priority (ties
    by id) is dropped and the rest planned again, until it fits; all attempts share the time
    until ``deadline``. If not even the highest priority fits (or time runs out), the first
    attempt, over every servable user, is the answer (infeasible, nobody dropped).

    Parameters
    ----------
    servable
        The users' entries (areas or indices) to plan for.
    user_of
        Returns the :class:`GroundUser` of an entry.
    attempt
        ``attempt(entries, settings) -> (result, problem)``: one optimizer run with
        ``config.planner`` and the time left; the result has ``success``, ``feasible`` and
        ``status``.
    config
        The config (its planner settings).
    deadline
        ``time.monotonic()`` at which planning ends.

    Returns
    -------
    ((result, problem), dropped entries, fits)

    """
    kept = list(servable)
    dropped = []
    first = None
    while True:
        settings = dataclasses.replace(config.planner, time_limit_s=max(
            deadline - time.monotonic(), MIN_ATTEMPT_S))
        result, problem = attempt(kept, settings)
        first = first or (result, problem)
        fits = result.success and result.feasible
        if (fits or result.status in ('too_large', 'cancelled') or len(kept) == 1
                or time.monotonic() >= deadline):
            break
        victim = min(kept, key=lambda e: (user_of(e).w, user_of(e).user_id))
        kept = [e for e in kept if e is not victim]
        dropped.append(victim)
    if not fits:
        return first, [], False
    return (result, problem), dropped, True


def plan_mission(obstacle_map: ObstacleMap, users: Sequence[GroundUser], config: Config,
                 progress: ProgressCallback = None, stop: StopRequest = None,
                 warm_start: Optional[Plan] = None, workers=None) -> PlanResult:
    """
    Compute every user's service area (Alg. 3) and plan the tour (``planner.method``).

    Parameters
    ----------
    obstacle_map
        Obstacles and origin.
    users
        Users in the map frame, with unique ids (checked where users enter: users files,
        the registry, the planner node's ``users`` input).
    config
        Every parameter of the problem.
    progress
        Called with an :class:`optimize.anytime.Progress`: stage 'service_areas' (one
        iteration per user) then 'optimizing'; its ``elapsed_s`` counts from the start of
        this call.
    stop
        Polled while optimizing; when it returns True the best plan so far is returned with
        status 'cancelled' (no plan if none was found yet).
    warm_start
        A previous plan: method ``default`` starts from its service points for the users it
        served (same ids), where they still serve them at this altitude.
    workers
        Where the service areas are computed (:func:`service_areas`); None: here.

    Returns
    -------
    PlanResult
        ``status``: 'completed', 'time_limit', 'optimal' (method exact), 'infeasible',
        'energy_limited', 'cancelled', 'no_users', 'no_service_area', 'too_large' (exact
        with too many users), 'no_solution' or 'unsafe' (the plan failed the independent
        clearance check, :mod:`core.safety`: the message names the leg and the obstacle, and
        no plan is returned); ``plan`` is set whenever a safe tour was found.

    Raises
    ------
    InvalidInputError
        If the station is not below the flight altitude, or its climb passes within the
        clearance of a building.

    """
    t0 = time.monotonic()
    if not users:
        return PlanResult('no_users', False, 'no users to serve', None)
    vehicle = climbing_vehicle(config, obstacle_map)
    uav = config.uav
    altitudes = service_altitudes(config, obstacle_map)
    travel = travel_of(config, obstacle_map, altitudes)
    los = LosIndex(obstacle_map.prisms)
    areas = service_areas(obstacle_map, users, config, altitudes, los, progress, t0, workers)
    servable = [a for a in areas if not a.empty]
    if not servable:
        return PlanResult('no_service_area', False, 'no user has a service area', None,
                          tuple(areas))

    def attempt(kept: list, settings):
        problem = Problem(kept, vehicle, config.planner.iw, los, _warm_points(warm_start, kept),
                          travel)
        return solve(problem, settings, relay(progress, t0), stop), problem

    (result, problem), dropped, fits = drop_until_fits(
        servable, lambda a: a.user, attempt, config, t0 + config.planner.time_limit_s)
    cancelled = result.status == 'cancelled' or (stop is not None and stop())
    if result.tour is None:
        status = ('cancelled' if cancelled else
                  'too_large' if result.status == 'too_large' else 'no_solution')
        return PlanResult(status, False, result.message, None, tuple(areas))
    plan = build_plan(obstacle_map, areas, problem, result, config,
                      frozenset(id(a) for a in dropped))
    # The independent check decides: no plan that breaks the clearance or the airspace leaves.
    safety = check_plan(plan, obstacle_map.cuboids, SafetyLimits.of(uav))
    if not safety.safe:
        return PlanResult('unsafe', False, 'plan refused: ' + safety.summary(), None,
                          tuple(areas))
    unserved = [u for u in plan.users if not u.served]
    status = result.status if plan.feasible else ('energy_limited' if dropped and fits
                                                  else 'infeasible')
    message = result.message
    if cancelled:
        status = 'cancelled'
        message = 'cancelled: the best plan so far; ' + message
    if unserved:
        message += f'; {len(unserved)} user(s) not served: ' + ', '.join(
            f'{u.user_id} ({u.reason})' for u in unserved)
    plan = with_stats(plan, result, time.monotonic() - t0, travel, safety)
    return PlanResult(status, True, message, plan, tuple(areas))


def _warm_points(plan: Optional[Plan], servable) -> tuple:
    """Return the previous plan's service point of each servable user (None each), or ()."""
    if plan is None:
        return ()
    known = {u.user_id: u.service_xyz_m for u in plan.users if u.served}
    return tuple(known.get(a.user.user_id) for a in servable)


def with_stats(plan: Plan, result, total_s: float, travel, safety) -> Plan:
    """Return ``plan`` with the run's statistics (optimizer, transit, closest clearance)."""
    stats = {**plan.stats, 'iterations': result.iterations, 'optimizer_s': result.elapsed_s,
             'time_to_best_s': result.time_to_best_s, 'total_s': total_s,
             'optimizer_status': result.status,
             'levels_m': list(getattr(travel, 'levels_m', (plan.altitude_m,))),
             'transit_corners': sum(1 for w in plan.waypoints[2:-2] if not w.serves),
             'closest_clearance_m': (None if math.isinf(safety.closest_m)
                                     else safety.closest_m),
             'closest_obstacle': safety.closest_obstacle}
    return dataclasses.replace(plan, stats=stats)


def build_plan(obstacle_map: ObstacleMap, areas, problem: Problem, result, config: Config,
               dropped: frozenset = frozenset()) -> Plan:
    """
    Return the plan of an optimizer's result (its tour is set).

    Parameters
    ----------
    obstacle_map
        The map (its origin goes into the plan).
    areas
        Every user's service area, empty ones included (users without one are reported
        unserved with their reason).
    problem
        The problem the optimizer solved (its areas are the servable users planned for).
    result
        The optimizer's :class:`optimize.tour.SolveResult`.
    config
        The config planned with (method, seed, I_w, link).
    dropped
        ``id()`` of the areas left out for energy (reported with that reason).

    """
    tour = result.tour
    vehicle = problem.vehicle
    station = vehicle.station_m
    altitude = vehicle.altitude_m
    climb_s = vehicle.climb_s
    speed = vehicle.speed_mps
    servable = problem.areas
    index_of = {id(a): i for i, a in enumerate(servable)}
    # Every service event as a waypoint: stops, and en-route points (on a segment, so they do
    # not change the path), and every other vertex of the path (transit corners and climbs,
    # serving no one), merged by time and position. A waypoint's dwell is the sum of the
    # dwell times of the users whose service starts there at a stop (en-route users have
    # none); a user whose service starts after another's dwell at the same point starts
    # later, so it gets a waypoint of its own there.
    events = [(t, xyz, servable[k].user.user_id, 0.0 if en_route else servable[k].user.dwell_s)
              for k, (t, xyz, en_route) in tour.service.items()]
    stop_vertices = set(tour.stop_vertices)
    events += [(float(tour.vertex_t_s[i]), tuple(map(float, tour.path_m[i])), None, 0.0)
               for i in range(1, len(tour.path_m) - 1) if i not in stop_vertices]
    events.sort(key=lambda e: (e[0], e[2] is not None, e[2] or ''))
    waypoints = [Waypoint(*map(float, station), 0.0, ()),
                 Waypoint(float(station[0]), float(station[1]), float(altitude),
                          float(climb_s), ())]
    for t, xyz, uid, dwell in events:
        last = waypoints[-1]
        serves = () if uid is None else (uid,)
        if (abs(last.t_s - t) <= EVENT_MERGE_S
                and np.allclose(last.position(), xyz, atol=EVENT_MERGE_M)):
            waypoints[-1] = dataclasses.replace(last, serves=last.serves + serves,
                                                dwell_s=last.dwell_s + dwell)
        else:
            waypoints.append(Waypoint(*map(float, xyz), float(t), serves, dwell))
    back = tour.mission_time_s - climb_s
    waypoints.append(Waypoint(float(station[0]), float(station[1]), float(altitude),
                              float(back), ()))
    waypoints.append(Waypoint(*map(float, station), tour.mission_time_s, ()))
    users = []
    for a in areas:
        u = a.user
        k = index_of.get(id(a))
        served = k is not None and k in tour.service
        if served:
            t, xyz, en_route = tour.service[k]
            users.append(PlannedUser(u.user_id, u.w, (u.x_m, u.y_m, u.z_m), a.d_max_m, True,
                                     t, xyz, None, en_route, u.dwell_s))
        else:
            reason = a.reason or 'not reached'
            if id(a) in dropped:
                reason = (f'energy: not reachable within t_max {vehicle.t_max_s:.0f} s '
                          'after the higher priorities')
            users.append(PlannedUser(u.user_id, u.w, (u.x_m, u.y_m, u.z_m), a.d_max_m, False,
                                     None, None, reason, dwell_s=u.dwell_s))
    # Users without a service area cannot be served by any plan: they are reported with
    # their reason and do not make the plan infeasible; users dropped for energy do.
    feasible = result.feasible and len(tour.service) == len(servable) and not dropped
    plan = Plan(origin=obstacle_map.origin, altitude_m=float(altitude), speed_mps=speed,
                t_max_s=vehicle.t_max_s, iw=problem.iw,
                station_m=tuple(map(float, station)), link=config.link,
                waypoints=tuple(waypoints), users=tuple(users), objective=tour.objective,
                mission_time_s=tour.mission_time_s, feasible=feasible,
                method=config.planner.method, seed=config.planner.seed)
    # The optimizer's times are the paper's model; the autopilot's flight decides the plan's.
    return retime_plan(plan, config.uav.dynamics())
