"""Algorithm 4 (genetic algorithm): checked independently, against brute force, per seed."""

import itertools
import math

from box_scenes import scene
import numpy as np
from plan_oracle import sampled_blocked
import pytest

from uav_priority_planner.core.config import GAConfig, LinkConfig, PlannerConfig
from uav_priority_planner.core.errors import ConfigError
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.optimize.ga import _order_crossover, solve_ga
from uav_priority_planner.core.optimize.problem import Problem, Vehicle
from uav_priority_planner.core.service_area import service_area_grid, ServiceArea
from uav_priority_planner.core.users import GroundUser

SPEED = 5.0


def ga(areas, station, altitude, t_max, iw, params, progress=None, seed=0):
    """Run :func:`solve_ga` on the areas with a problem and settings of these values."""
    problem = Problem(areas, Vehicle(tuple(station), altitude, SPEED, t_max), iw, None)
    return solve_ga(problem, PlannerConfig(method='ga', iw=iw, seed=seed, ga=params), progress)


def real_areas(seed=3, n_users=6):
    """Return (cuboids, users, areas, station, altitude) of a random box scene."""
    obstacle_map, users = scene(seed=seed, n_users=n_users)
    los = LosIndex(obstacle_map.prisms)
    altitude = obstacle_map.tallest_m() + 10.0
    areas = [service_area_grid(u, LinkConfig(), altitude, 10.0, los) for u in users]
    areas = [a for a in areas if not a.empty]
    return obstacle_map.cuboids, users, areas, np.array([0.0, 0.0, 0.0]), altitude


def grid_area(uid, w, center_xy, valid_ij, shape=(3, 3), spacing=10.0, altitude=50.0):
    """Return a synthetic ServiceArea whose grid has only the nodes ``valid_ij`` valid."""
    mask = np.zeros(shape, dtype=bool)
    for ij in valid_ij:
        mask[ij] = True
    lo = np.asarray(center_xy, dtype=float) - spacing * (np.array(shape) - 1) / 2
    user = GroundUser(uid, float(center_xy[0]), float(center_xy[1]), 0.0, w)
    return ServiceArea(user, 1000.0, altitude, lo, spacing, mask)


def check_tour(tour, areas, station, altitude, iw, t_max, cuboids=None):
    """Assert the tour is valid and self-consistent, recomputing everything from scratch."""
    n = len(areas)
    assert sorted(tour.stop_users) == list(range(n))
    assert sorted(tour.service) == list(range(n))
    above = np.array([station[0], station[1], altitude])
    assert np.allclose(tour.path_m[0], above) and np.allclose(tour.path_m[-1], above)
    climb = (altitude - station[2]) / SPEED
    t = climb
    objective = 0.0
    for stop, (prev, cur) in zip(tour.stop_users, zip(tour.path_m[:-2], tour.path_m[1:-1])):
        t += np.linalg.norm(cur - prev) / SPEED
        t_s, xyz, en_route = tour.service[stop]
        assert not en_route
        assert math.isclose(t_s, t, rel_tol=1e-9)
        assert np.allclose(xyz, cur, atol=1e-9)
        a = areas[stop]
        ij = (np.asarray(xyz[:2]) - a.grid_min_xy_m) / a.spacing_m
        assert np.allclose(ij, np.round(ij), atol=1e-6), 'not a grid node'
        ij = tuple(np.round(ij).astype(int))
        assert all(0 <= k < s for k, s in zip(ij, a.mask.shape)) and a.mask[ij]
        assert xyz[2] == pytest.approx(altitude)
        if cuboids is not None:
            u = a.user.position()
            assert np.linalg.norm(np.asarray(xyz) - u) <= a.d_max_m + 1e-9
            assert not sampled_blocked(xyz, u, cuboids, shrink_m=0.01)
        objective += a.user.w ** iw * t_s
    t += np.linalg.norm(tour.path_m[-1] - tour.path_m[-2]) / SPEED + climb
    assert math.isclose(tour.objective, objective, rel_tol=1e-9)
    assert math.isclose(tour.mission_time_s, t, rel_tol=1e-9)
    assert tour.mission_time_s <= t_max


def test_ga_plan_passes_the_independent_checks_and_is_deterministic():
    cuboids, _, areas, station, altitude = real_areas()
    params = GAConfig(population=60, generations=80)
    seen = []
    a = ga(areas, station, altitude, 2100.0, 2.0, params, seen.append, seed=7)
    b = ga(areas, station, altitude, 2100.0, 2.0, params, seed=7)
    assert a.status == 'completed' and a.success and a.feasible
    assert a.iterations == 80 and a.details['evaluations'] == 60 + 80 * 58
    check_tour(a.tour, areas, station, altitude, 2.0, 2100.0, cuboids)
    assert np.array_equal(a.tour.path_m, b.tour.path_m)
    assert a.tour.stop_users == b.tour.stop_users and a.tour.objective == b.tour.objective
    assert [s.iteration for s in seen] == list(range(1, 81))
    assert all(s.iterations_total == 80 for s in seen)
    best = [s.best_objective_s for s in seen if not math.isnan(s.best_objective_s)]
    assert best and best[-1] == pytest.approx(a.tour.objective)
    assert all(x >= y for x, y in zip(best[:-1], best[1:]))      # never worsens


def brute_force(areas, station, altitude, iw, t_max):
    """Return the best objective over all orders (one valid node per area), T_max respected."""
    above = np.array([station[0], station[1], altitude])
    climb = (altitude - station[2]) / SPEED
    pts = [a.points_xyz_m[0] for a in areas]
    best = math.inf
    for perm in itertools.permutations(range(len(areas))):
        path = [above] + [pts[k] for k in perm] + [above]
        legs = np.linalg.norm(np.diff(path, axis=0), axis=1) / SPEED
        times = climb + np.cumsum(legs)
        if times[-1] + climb > t_max:
            continue
        best = min(best, sum(areas[k].user.w ** iw * times[i] for i, k in enumerate(perm)))
    return best


def tiny_instance(rng, n):
    areas = []
    for i in range(n):
        ij = tuple(rng.integers(0, 3, 2))
        areas.append(grid_area(f'u{i}', float(1 - rng.random()), rng.uniform(-400, 400, 2),
                               [ij]))
    return areas


@pytest.mark.parametrize('n', [1, 2, 3, 4, 5])
def test_ga_finds_the_brute_force_optimum_on_tiny_instances(n):
    rng = np.random.default_rng(100 + n)
    station = np.array([30.0, -20.0, 0.0])
    for k in range(3):
        areas = tiny_instance(rng, n)
        params = GAConfig(population=40, generations=60)
        result = ga(areas, station, 50.0, 5000.0, 2.0, params, seed=k)
        assert result.success
        check_tour(result.tour, areas, station, 50.0, 2.0, 5000.0)
        assert result.tour.objective == pytest.approx(
            brute_force(areas, station, 50.0, 2.0, 5000.0), rel=1e-9)


def test_ga_respects_a_binding_energy_budget():
    rng = np.random.default_rng(8)
    station = np.array([0.0, 0.0, 0.0])
    areas = tiny_instance(rng, 5)
    free = brute_force(areas, station, 50.0, 4.0, math.inf)
    # The shortest closed tour is below the latency-optimal one's length: pick T_max between.
    lengths = []
    for perm in itertools.permutations(range(5)):
        path = [np.array([0.0, 0.0, 50.0])] + [areas[k].points_xyz_m[0] for k in perm] + \
            [np.array([0.0, 0.0, 50.0])]
        lengths.append(np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / SPEED + 20.0)
    t_max = min(lengths) + 1.0
    bound = brute_force(areas, station, 50.0, 4.0, t_max)
    assert bound > free                       # the budget binds on this instance
    result = ga(areas, station, 50.0, t_max, 4.0,
                GAConfig(population=40, generations=80), seed=1)
    assert result.success
    check_tour(result.tour, areas, station, 50.0, 4.0, t_max)
    assert result.tour.objective == pytest.approx(bound, rel=1e-9)


def sparse_instance(n=6):
    """Return areas on 15 x 15 grids with 3 valid nodes each (1.3 % of the grid)."""
    rng = np.random.default_rng(11)
    areas = []
    for i in range(n):
        valid = [tuple(ij) for ij in rng.integers(0, 15, (3, 2))]
        areas.append(grid_area(f'u{i}', float(1 - rng.random()), rng.uniform(-400, 400, 2),
                               valid, shape=(15, 15)))
    return areas


def test_the_mu_reward_drives_the_population_into_the_service_areas():
    areas = sparse_instance()
    station = np.array([0.0, 0.0, 0.0])
    params = GAConfig(population=60, generations=150)
    result = ga(areas, station, 50.0, 2100.0, 2.0, params, seed=3)
    assert result.success and result.status == 'completed'
    check_tour(result.tour, areas, station, 50.0, 2.0, 2100.0)
    # Without the reward, nothing pushes the points into the 1.3 % of valid nodes.
    blind = ga(areas, station, 50.0, 2100.0, 2.0,
               GAConfig(population=60, generations=150, mu=0.0), seed=3)
    assert blind.status == 'no_solution' and not blind.success and blind.tour is None
    assert 'no feasible individual' in blind.message


def test_no_feasible_tour_within_t_max_is_no_solution():
    areas = sparse_instance(3)
    result = ga(areas, [0.0, 0.0, 0.0], 50.0, 30.0, 2.0,
                GAConfig(population=10, generations=5))
    assert result.status == 'no_solution' and result.tour is None and not result.feasible


def test_order_crossover_keeps_permutations():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 6, 11):
        p1 = np.argsort(rng.random((200, n)), axis=1)
        p2 = np.argsort(rng.random((200, n)), axis=1)
        child = _order_crossover(rng, p1, p2)
        assert np.array_equal(np.sort(child, axis=1), np.broadcast_to(np.arange(n), (200, n)))


def test_order_crossover_matches_the_textbook_example():
    # Cut [3, 6) of p1 kept; the rest in p2's order from position 6 on, wrapping.

    class FixedCuts:
        def integers(self, *_args):
            return np.array([[3, 6]])

    p1 = np.array([[0, 1, 2, 3, 4, 5, 6, 7]])
    p2 = np.array([[7, 5, 3, 1, 0, 2, 4, 6]])
    child = _order_crossover(FixedCuts(), p1, p2)
    # p2 from 6 on: 4 6 7 5 3 1 0 2 -> without 3 4 5: 6 7 1 0 2 into positions 6 7 0 1 2.
    assert child.tolist() == [[1, 0, 2, 3, 4, 5, 6, 7]]


@pytest.mark.parametrize('field, value', [
    ('population', 1), ('generations', 0), ('crossover_rate', 1.5), ('mutation_rate', -0.1),
    ('elite', -1), ('tournament', 0), ('lambda_', -1.0), ('mu', -1.0), ('population', 2.5),
    ('mu', math.nan)])
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        GAConfig(**{field: value})


def test_cross_field_parameter_checks_name_the_field():
    with pytest.raises(ConfigError, match='elite'):
        GAConfig(population=10, elite=10)
    with pytest.raises(ConfigError, match='tournament'):
        GAConfig(population=10, tournament=11)
