"""The fleet optimizer against brute force, against the single-vehicle optimizer, and its data."""

import dataclasses
import math

from box_scenes import check_tour, one_node_each, problem
from fleet_oracle import brute_force, route_time
import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.optimize import fleet as fleet_module
from uav_priority_planner.core.optimize.default import solve_default
from uav_priority_planner.core.optimize.fleet import FleetProblem, solve_fleet, solve_fleet_runs
from uav_priority_planner.core.optimize.problem import Problem, Vehicle


def _fleet(seed, n_users, stations, speeds=None, t_max_s=None, one_node=True):
    """Return (fleet, planner settings): the seeded scene's users, a vehicle per station."""
    pb, cfg = problem(seed, n_users=n_users)
    v = pb.vehicle
    problems = []
    for k, station in enumerate(stations):
        speed = v.speed_mps if speeds is None else speeds[k]
        vehicle = Vehicle(station, v.altitude_m, speed, t_max_s or v.t_max_s)
        areas = (one_node_each(pb.areas, np.random.default_rng(100 * seed + k)) if one_node
                 else pb.areas)
        problems.append(Problem(areas, vehicle, pb.iw, pb.los))
    settings = dataclasses.replace(cfg.planner, method='default', iterations=2,
                                   time_limit_s=600.0, en_route=False, seed=seed)
    return FleetProblem(tuple(problems)), settings


def _oracle(fleet):
    """Return brute_force of a fleet whose areas hold one node each."""
    vehicles = [{'station': np.array(p.vehicle.station_m), 'altitude': p.vehicle.altitude_m,
                 'speed': p.vehicle.speed_mps, 'climb_mps': p.vehicle.climb_mps,
                 't_max': p.vehicle.t_max_s} for p in fleet.problems]
    points = [np.vstack([a.points_xyz_m for a in p.areas]) for p in fleet.problems]
    base = fleet.problems[0]
    return brute_force(vehicles, points, base.weights, base.dwell_s)


def _mission(fleet, order):
    """Return the mission time of vehicle 0 flying ``order`` (the oracle's own model)."""
    p = fleet.problems[0]
    points = np.vstack([a.points_xyz_m for a in p.areas])
    return route_time(order, points, p.weights, p.dwell_s, p.vehicle.station_m,
                      p.vehicle.altitude_m, p.vehicle.speed_mps, p.vehicle.climb_mps)[1]


def _check_routes(result, fleet):
    """Check every route from scratch and that every user is served once."""
    served = []
    for route in result.solution.routes:
        if route.result is None:
            assert route.users == ()
            continue
        v = route.problem.vehicle
        check_tour(route.result.tour, list(route.problem.areas), np.array(v.station_m),
                   v.altitude_m, v.speed_mps, route.problem.iw, route.problem.los.prisms)
        served += list(route.users)
    assert sorted(served) == list(range(fleet.n))
    assert result.solution.objective == pytest.approx(
        sum(r.result.tour.objective for r in result.solution.routes if r.result), rel=1e-12)


@pytest.mark.parametrize('seed, n_users, stations', [
    (2, 6, [(0.0, 0.0, 0.0), (300.0, -200.0, 0.0)]),
    (4, 7, [(0.0, 0.0, 0.0), (-250.0, 250.0, 0.0)]),
    (6, 7, [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]),
    (8, 5, [(0.0, 0.0, 0.0), (350.0, 0.0, 0.0), (-350.0, 0.0, 0.0)]),
])
def test_the_default_equals_brute_force_at_one_point_per_user(seed, n_users, stations):
    fleet, settings = _fleet(seed, n_users, stations)
    result = solve_fleet(fleet, settings)
    best, routes = _oracle(fleet)
    assert result.success and result.feasible and result.status == 'completed'
    assert result.details['assignment'] == 'exhaustive'
    assert result.solution.objective == pytest.approx(best, rel=1e-9)
    _check_routes(result, fleet)


@pytest.mark.parametrize('seed', [3, 5, 7])
def test_the_descent_reaches_brute_force_too(seed, monkeypatch):
    # Without the enumeration: greedy insertion, the compiled descent and the kicks.
    monkeypatch.setattr(fleet_module, 'EXHAUSTIVE_MAX', 0)
    fleet, settings = _fleet(seed, 7, [(0.0, 0.0, 0.0), (300.0, 150.0, 0.0)],
                             speeds=[5.0, 8.0])
    result = solve_fleet(fleet, settings)
    assert result.details['assignment'] == 'descent'
    assert result.solution.objective == pytest.approx(_oracle(fleet)[0], rel=1e-9)
    _check_routes(result, fleet)


def test_a_tight_battery_splits_the_users_and_every_route_fits():
    one, _ = _fleet(2, 6, [(0.0, 0.0, 0.0)])
    # A T_max under the single vehicle's mission time of its best plan for everyone.
    mission = _mission(one, _oracle(one)[1][0])
    fleet, settings = _fleet(2, 6, [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)], t_max_s=0.8 * mission)
    best, routes = _oracle(fleet)
    assert math.isfinite(best) and all(routes)           # both vehicles fly
    result = solve_fleet(fleet, settings)
    assert result.feasible
    assert result.solution.objective == pytest.approx(best, rel=1e-9)
    for route in result.solution.routes:
        assert route.mission_time_s <= 0.8 * mission
    _check_routes(result, fleet)


def test_a_fleet_of_one_is_the_default_optimizer():
    pb, cfg = problem(4, n_users=8)
    settings = dataclasses.replace(cfg.planner, method='default', iterations=3,
                                   time_limit_s=600.0)
    fleet = solve_fleet(FleetProblem((pb,)), settings)
    single = solve_default(pb, settings)
    tour = fleet.solution.routes[0].result.tour
    assert fleet.solution.objective == single.tour.objective
    assert np.array_equal(tour.path_m, single.tour.path_m)


def test_same_seed_same_routes():
    fleet, settings = _fleet(5, 8, [(0.0, 0.0, 0.0), (200.0, 200.0, 0.0)], one_node=False)
    a = solve_fleet(fleet, settings)
    b = solve_fleet(fleet, settings)
    assert a.solution.objective == b.solution.objective
    assert [r.users for r in a.solution.routes] == [r.users for r in b.solution.routes]
    _check_routes(a, fleet)


def test_problems_of_other_users_are_refused():
    pb, _ = problem(2, n_users=6)
    other = Problem(pb.areas[::-1], pb.vehicle, pb.iw, pb.los)
    with pytest.raises(InvalidInputError, match="vehicle 1: its areas are not of vehicle 0's"):
        FleetProblem((pb, other))
    with pytest.raises(InvalidInputError, match='vehicle 1: iw 1 differs'):
        FleetProblem((pb, Problem(pb.areas, pb.vehicle, 1.0, pb.los)))
    with pytest.raises(InvalidInputError, match='at least one vehicle'):
        FleetProblem(())


def test_several_runs_keep_the_best_seed():
    fleet, settings = _fleet(9, 8, [(0.0, 0.0, 0.0), (250.0, -150.0, 0.0)], one_node=False)
    settings = dataclasses.replace(settings, seed=20)
    alone = [solve_fleet(fleet, dataclasses.replace(settings, seed=20 + i)) for i in range(3)]
    best = solve_fleet_runs(fleet, settings, 3)
    objectives = [r.solution.objective for r in alone]
    assert best.solution.objective == min(objectives)
    assert best.details['best_seed'] == 20 + objectives.index(min(objectives))
    assert best.message.startswith('best of 3 runs')
    _check_routes(best, fleet)
    # One run is solve_fleet itself.
    assert solve_fleet_runs(fleet, settings, 1).solution.objective == objectives[0]
