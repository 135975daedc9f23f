"""
Plans for a fleet: every vehicle's plan from one planning run, and the fleet plan file.

:func:`plan_fleet` is :func:`planning.plan_mission` for the vehicles of ``config.uavs``:
service areas at each vehicle's altitudes (shared by vehicles that fly the same ones), the
fleet optimizer (:mod:`optimize.fleet`), the same energy rule (the lowest priorities are
dropped until every route fits its T_max) and, for each vehicle, a :class:`plan.Plan` of
its own users, built, retimed and checked by the independent clearance check with its own
clearance and airspace as a single vehicle's is. A fleet plan with one unsafe route does
not leave.

The fleet plan file (JSON, ``fleet_format_version`` 1)::

    {"fleet_format_version": 1, "objective": ..., "feasible": ..., "method": ..., "seed": ...,
     "vehicles": [{"name": "uav1", "sysid": 1, "mavlink_url": "udpin:...", "plan": PLAN}, ...],
     "unserved": [USER, ...], "stats": {...}}

where PLAN is a plan file's object (null for a vehicle that stays at its station) and USER a
plan file's user object, for the users no vehicle serves (with the reason).
"""

from dataclasses import dataclass, field
import math
import time
from typing import Optional, Sequence

from .config import Config, VehicleConfig
from .errors import InvalidInputError
from .geometry.los import LosIndex
from .obstacles import ObstacleMap
from .optimize.anytime import ProgressCallback, StopRequest
from .optimize.fleet import FleetProblem, solve_fleet_runs
from .optimize.problem import Problem
from .plan import Plan, PlannedUser, user_from_json, user_to_json, write_json_file
from .planning import (build_plan, climbing_vehicle, drop_until_fits, relay, service_altitudes,
                       service_areas, travel_of, with_stats)
from .safety import check_plan, SafetyLimits
from .users import GroundUser

#: Version of the fleet plan file.
FLEET_FORMAT_VERSION = 1


@dataclass(frozen=True)
class VehiclePlan:
    """One vehicle of a fleet plan: its name, MAVLink identity and plan (None: stays home)."""

    name: str
    sysid: int
    mavlink_url: Optional[str]
    plan: Optional[Plan]


@dataclass(frozen=True)
class FleetPlan:
    """
    Every vehicle's plan and the users no vehicle serves.

    Attributes
    ----------
    vehicles : tuple of VehiclePlan
        In the config's order.
    unserved : tuple of PlannedUser
        Users no vehicle serves, each with its reason.
    objective : float
        sum w^I_w t over every served user, every vehicle starting at time 0 [s].
    feasible : bool
        Whether every user with a service area is served and every route fits its T_max.

    """

    vehicles: tuple
    unserved: tuple
    objective: float
    feasible: bool
    method: str = 'fleet'
    seed: int = 0
    stats: dict = field(default_factory=dict)

    def vehicle(self, name: str) -> VehiclePlan:
        """
        Return the vehicle called ``name``.

        Raises
        ------
        InvalidInputError
            If there is none (the message lists the names).

        """
        for v in self.vehicles:
            if v.name == name:
                return v
        raise InvalidInputError(f'fleet plan: no vehicle {name!r} (vehicles: '
                                f'{", ".join(v.name for v in self.vehicles)})')

    def to_json_dict(self) -> dict:
        """Return the fleet plan as the documented JSON structure."""
        return {
            'fleet_format_version': FLEET_FORMAT_VERSION,
            'objective': self.objective, 'feasible': self.feasible, 'method': self.method,
            'seed': self.seed,
            'vehicles': [{'name': v.name, 'sysid': v.sysid, 'mavlink_url': v.mavlink_url,
                          'plan': None if v.plan is None else v.plan.to_json_dict()}
                         for v in self.vehicles],
            'unserved': [user_to_json(u) for u in self.unserved],
            'stats': self.stats,
        }

    @classmethod
    def from_json_dict(cls, data: dict) -> 'FleetPlan':
        """
        Read a fleet plan from its JSON structure.

        Raises
        ------
        InvalidInputError
            If a key is missing or malformed (the message names the vehicle).

        """
        try:
            if data['fleet_format_version'] != FLEET_FORMAT_VERSION:
                raise InvalidInputError(f'fleet plan: fleet_format_version '
                                        f'{data["fleet_format_version"]!r} is not '
                                        f'{FLEET_FORMAT_VERSION}')
            vehicles = []
            for i, v in enumerate(data['vehicles']):
                try:
                    plan = None if v['plan'] is None else Plan.from_json_dict(v['plan'])
                except InvalidInputError as err:
                    raise InvalidInputError(f'fleet plan: vehicle {i} ({v.get("name")!r}): '
                                            f'{err}') from err
                vehicles.append(VehiclePlan(str(v['name']), int(v['sysid']), v['mavlink_url'],
                                            plan))
            return cls(tuple(vehicles), tuple(user_from_json(u) for u in data['unserved']),
                       float(data['objective']), bool(data['feasible']),
                       str(data.get('method', '')), int(data.get('seed', 0)),
                       dict(data.get('stats', {})))
        except KeyError as err:
            raise InvalidInputError(f'fleet plan: missing key {err}') from err
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f'fleet plan: malformed value: {err}') from err

    def write_json(self, path) -> None:
        """Write the fleet plan JSON file (NaN-free; unset values are null)."""
        write_json_file(path, self.to_json_dict())

    def summary(self) -> str:
        """Return a few lines: per vehicle its users in order and its mission time."""
        lines = []
        served = 0
        for v in self.vehicles:
            if v.plan is None:
                lines.append(f'{v.name}: stays at its station')
                continue
            users = v.plan.served_users()
            served += len(users)
            lines.append(f'{v.name}: {len(users)} users, mission {v.plan.mission_time_s:.1f} s '
                         f'(t_max {v.plan.t_max_s:.0f} s): ' + ' -> '.join(
                             f'{u.user_id}{"*" if u.en_route else ""}@{u.t_s:.0f}s'
                             for u in users))
        for u in self.unserved:
            lines.append(f'  not served: {u.user_id} (w={u.w:.2f}): {u.reason}')
        lines.append(f'users served: {served}/{served + len(self.unserved)}, objective '
                     f'{self.objective:.1f} s, feasible: {"yes" if self.feasible else "no"}, '
                     f'{len(self.vehicles)} vehicles, method fleet, seed {self.seed}')
        return '\n'.join(lines)


def is_fleet_plan(data: dict) -> bool:
    """Return True if a plan file's JSON object is a fleet plan."""
    return isinstance(data, dict) and 'fleet_format_version' in data


@dataclass(frozen=True)
class FleetPlanResult:
    """Outcome of :func:`plan_fleet`: status, message, the fleet plan (as PlanResult's)."""

    status: str
    success: bool
    message: str
    plan: Optional[FleetPlan]


@dataclass(frozen=True)
class _Vehicle:
    """One vehicle ready to plan: its config, problem quantities and service areas."""

    spec: VehicleConfig
    config: Config
    vehicle: object
    travel: object
    areas: list


def _vehicles(obstacle_map: ObstacleMap, users, config: Config, los: LosIndex,
              progress: ProgressCallback, t0: float, workers) -> list:
    """Return every vehicle with its service areas (computed once per set of altitudes)."""
    out = []
    cache = {}
    for spec in config.vehicles():
        cfg = config.for_vehicle(spec)
        try:
            vehicle = climbing_vehicle(cfg, obstacle_map)
        except InvalidInputError as err:
            raise InvalidInputError(f'vehicle {spec.name}: {err}') from err
        altitudes = service_altitudes(cfg, obstacle_map)
        key = (altitudes, cfg.uav.clearance_m, cfg.service_area.point_margin_m(
            cfg.uav.autopilot))
        if key not in cache:
            cache[key] = service_areas(obstacle_map, users, cfg, altitudes, los, progress, t0,
                                       workers)
        out.append(_Vehicle(spec, cfg, vehicle, travel_of(cfg, obstacle_map, altitudes),
                            cache[key]))
    return out


def plan_fleet(obstacle_map: ObstacleMap, users: Sequence[GroundUser], config: Config,
               progress: ProgressCallback = None, stop: StopRequest = None,
               workers=None) -> FleetPlanResult:
    """
    Plan every vehicle of ``config.vehicles()`` together (see the module docstring).

    ``workers``: where the service areas are computed (:func:`planning.service_areas`) and
    the ``planner.fleet_runs`` runs of the optimizer run (:func:`optimize.fleet.solve_fleet_runs`);
    None: here.

    A user is planned for when every vehicle has a service area for it (vehicles flying
    other altitudes may not); the others are reported unserved with the reason.

    Returns
    -------
    FleetPlanResult
        ``status``: 'completed', 'time_limit', 'cancelled', 'infeasible', 'energy_limited',
        'no_users', 'no_service_area', 'no_solution' or 'unsafe' (a route failed the
        clearance check: the message names the vehicle, leg and obstacle; no plan).

    Raises
    ------
    InvalidInputError
        If a station is not below its vehicle's altitude or its climb is unsafe, or
        ``planner.method`` is not 'default'.

    """
    t0 = time.monotonic()
    if config.planner.method != 'default':
        raise InvalidInputError(f'planner.method {config.planner.method} plans one vehicle; a '
                                'fleet (uavs) plans with the fleet optimizer, which refines '
                                'each route with method default: set planner.method default')
    if not users:
        return FleetPlanResult('no_users', False, 'no users to serve', None)
    los = LosIndex(obstacle_map.prisms)
    fleet = _vehicles(obstacle_map, users, config, los, progress, t0, workers)
    unserved = []
    servable = []
    for i, user in enumerate(users):
        empty = [v.spec.name for v in fleet if v.areas[i].empty]
        if not empty:
            servable.append(i)
        elif len(empty) == len(fleet):
            unserved.append((i, fleet[0].areas[i].reason or 'no service area'))
        else:
            unserved.append((i, 'no service area for vehicle(s) ' + ', '.join(empty)
                             + ' (a user is planned for when every vehicle can serve it)'))
    if not servable:
        return FleetPlanResult('no_service_area', False, 'no user has a service area', None)

    def attempt(kept: list, settings):
        problem = FleetProblem(tuple(
            Problem([v.areas[i] for i in kept], v.vehicle, config.planner.iw, los,
                    travel=v.travel) for v in fleet))
        return solve_fleet_runs(problem, settings, config.planner.fleet_runs, workers,
                                relay(progress, t0), stop), problem

    (result, _), dropped, fits = drop_until_fits(
        servable, lambda i: users[i], attempt, config, t0 + config.planner.time_limit_s)
    cancelled = result.status == 'cancelled' or (stop is not None and stop())
    if result.solution is None:
        return FleetPlanResult('cancelled' if cancelled else 'no_solution', False,
                               result.message, None)
    plans = []
    for v, route in zip(fleet, result.solution.routes):
        if route.result is None:
            plans.append(VehiclePlan(v.spec.name, v.spec.sysid, v.spec.mavlink_url, None))
            continue
        plan = build_plan(obstacle_map, route.problem.areas, route.problem, route.result,
                          v.config)
        safety = check_plan(plan, obstacle_map.cuboids, SafetyLimits.of(v.config.uav))
        if not safety.safe:
            return FleetPlanResult('unsafe', False, f'plan refused: vehicle {v.spec.name}: '
                                   + safety.summary(), None)
        plan = with_stats(plan, route.result, time.monotonic() - t0, v.travel, safety)
        plans.append(VehiclePlan(v.spec.name, v.spec.sysid, v.spec.mavlink_url, plan))
    t_max = {v.spec.name: v.vehicle.t_max_s for v in fleet}
    limits = ', '.join(f'{t:.0f}' for t in t_max.values())
    left = list(unserved) + [
        (i, f"energy: not reachable within the vehicles' t_max ({limits} s) after the higher "
            'priorities') for i in dropped]
    unserved_users = tuple(
        PlannedUser(users[i].user_id, users[i].w, (users[i].x_m, users[i].y_m, users[i].z_m),
                    fleet[0].areas[i].d_max_m, False, None, None, reason,
                    dwell_s=users[i].dwell_s)
        for i, reason in sorted(left, key=lambda e: users[e[0]].user_id))
    flying = [p.plan for p in plans if p.plan is not None]
    routes_fit = all(p.feasible for p in flying)
    feasible = routes_fit and not dropped
    status = (result.status if feasible else
              'energy_limited' if dropped and fits else 'infeasible')
    message = result.message
    if cancelled:
        status, message = 'cancelled', 'cancelled: the best plan so far; ' + message
    if unserved_users:
        message += f'; {len(unserved_users)} user(s) not served: ' + ', '.join(
            f'{u.user_id} ({u.reason})' for u in unserved_users)
    objective = math.fsum(p.objective for p in flying)
    stats = {'optimizer_s': result.elapsed_s, 'time_to_best_s': result.time_to_best_s,
             'total_s': time.monotonic() - t0, 'rounds': result.iterations,
             'optimizer_status': result.status, **result.details}
    return FleetPlanResult(status, True, message, FleetPlan(
        tuple(plans), unserved_users, objective, feasible, 'fleet', config.planner.seed, stats))
