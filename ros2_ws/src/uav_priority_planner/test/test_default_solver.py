"""The default optimizer: tours checked independently, against Algorithm 6 and the exact DP."""

import dataclasses
import math

import numpy as np
from plan_oracle import sampled_blocked
import pytest
import shapely
from test_optimize import config, scene

from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.optimize.alg6 import solve_alg6
from uav_priority_planner.core.optimize.default import solve_default
from uav_priority_planner.core.optimize.exact import solve_exact
from uav_priority_planner.core.optimize.problem import Problem, Vehicle
from uav_priority_planner.core.optimize.travel import StraightLineTravel
from uav_priority_planner.core.planning import vehicle_of
from uav_priority_planner.core.service_area import service_area_grid


def problem(seed, n_users=8, **planner):
    """Return (problem, config) for a seeded test scene (the servable users only)."""
    obstacle_map, users = scene(seed=seed, n_users=n_users)
    cfg = config(seed=seed, **planner)
    vehicle = vehicle_of(cfg, obstacle_map)
    los = LosIndex(obstacle_map.cuboids)
    areas = [service_area_grid(u, cfg.link, vehicle.altitude_m, cfg.service_area.grid_spacing_m,
                               los) for u in users]
    return Problem([a for a in areas if not a.empty], vehicle, cfg.planner.iw, los), cfg


def with_areas(pb, areas=None, **vehicle):
    """Return ``pb`` with other areas and/or vehicle fields."""
    v = pb.vehicle
    fields = {'station_m': v.station_m, 'altitude_m': v.altitude_m, 'speed_mps': v.speed_mps,
              't_max_s': v.t_max_s}
    fields.update(vehicle)
    return Problem(pb.areas if areas is None else areas, Vehicle(**fields), pb.iw, pb.los)


def run(solver, pb, cfg, progress=None, **settings):
    return solver(pb, dataclasses.replace(cfg.planner, **settings), progress)


def check(tour, pb):
    """Run :func:`check_tour` with the problem's quantities."""
    v = pb.vehicle
    check_tour(tour, list(pb.areas), np.array(v.station_m), v.altitude_m, v.speed_mps, pb.iw,
               pb.los.cuboids)


def check_tour(tour, areas, station, altitude, speed, iw, cuboids):
    """
    Recompute every time, position and the objective of a tour from scratch.

    The UAV hovers at each stop for its user's dwell time; users served on the way have none.
    """
    above = np.array([station[0], station[1], altitude])
    climb = (altitude - station[2]) / speed
    path = tour.path_m
    assert np.allclose(path[0], above) and np.allclose(path[-1], above)
    assert np.allclose(path[:, 2], altitude)
    legs = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(legs)])
    # Hover before leaving each path vertex, and the total hovered before reaching it.
    hover = np.array([0.0] + [areas[k].user.dwell_s for k in tour.stop_users] + [0.0])
    before = np.concatenate([[0.0], np.cumsum(hover)[:-1]])
    assert math.isclose(tour.mission_time_s, 2 * climb + arc[-1] / speed + hover.sum(),
                        rel_tol=1e-9)
    assert sorted(tour.service) == list(range(len(areas)))          # everyone served once
    assert len(set(tour.stop_users)) == len(tour.stop_users)
    objective = 0.0
    for k, (t, xyz, en_route) in tour.service.items():
        area = areas[k]
        p = np.array(xyz)
        user = area.user.position()
        if not en_route:
            i = tour.stop_users.index(k)
            assert np.allclose(path[i + 1], p)
            # A stop lies in the user's exact region (refined points are not grid nodes),
            # or is a valid grid node when there is no region.
            if area.region is not None:
                assert area.region.polygon.contains(shapely.Point(p[0], p[1]))
            else:
                assert np.min(np.linalg.norm(area.points_xyz_m - p, axis=1)) < 1e-9
            assert math.isclose(t, climb + arc[i + 1] / speed + before[i + 1], rel_tol=1e-9)
        else:
            assert area.user.dwell_s == 0.0, 'a user with a dwell time served on the way'
            # On the path, at the time the UAV gets there.
            a, b = path[:-1], path[1:]
            s = np.clip(np.einsum('ij,ij->i', p - a, b - a) / np.maximum(legs ** 2, 1e-300),
                        0.0, 1.0)
            off = np.linalg.norm(a + s[:, None] * (b - a) - p, axis=1)
            # The path may pass the point more than once: one of the passes gives t. On leg
            # j the UAV has hovered at vertices 0..j (0..j-1 if the point is vertex j).
            on = np.flatnonzero(off < 1e-6)
            assert on.size
            flown = climb + (arc[on] + s[on] * legs[on]) / speed
            times = np.concatenate([flown + before[on] + hover[on], flown + before[on]])
            assert np.any(np.isclose(times, t, rtol=1e-9, atol=1e-6)), (t, times)
        assert np.linalg.norm(p - user) <= area.d_max_m + 1e-9
        assert not sampled_blocked(p, user, cuboids, shrink_m=0.01)
        objective += area.user.w ** iw * t
    assert math.isclose(objective, tour.objective, rel_tol=1e-9)


@pytest.mark.parametrize('seed', [3, 5, 7])
def test_default_passes_the_checker_and_beats_alg6_with_the_same_budget(seed):
    pb, cfg = problem(seed, iterations=100000, time_limit_s=1.0)
    r6 = run(solve_alg6, pb, cfg)
    seen = []
    rd = run(solve_default, pb, cfg, seen.append)
    assert rd.success and rd.feasible and rd.tour is not None
    check(rd.tour, pb)
    assert rd.tour.mission_time_s <= cfg.uav.t_max_s
    assert rd.tour.objective <= r6.tour.objective + 1e-9
    assert seen and all(p.iterations_total == 100000 and p.stage == 'optimizing' for p in seen)
    bests = [p.best_objective_s for p in seen]
    assert all(y <= x + 1e-9 for x, y in zip(bests, bests[1:]))      # best so far only falls
    assert bests[-1] == pytest.approx(rd.tour.objective)


def test_deterministic_per_seed_when_the_time_limit_does_not_bind():
    pb, cfg = problem(5, n_users=6, iterations=4, time_limit_s=600.0)
    a = run(solve_default, pb, cfg)
    b = run(solve_default, pb, cfg)
    assert a.status == b.status == 'completed' and a.iterations == 4
    assert a.tour.objective == b.tour.objective
    assert np.array_equal(a.tour.path_m, b.tour.path_m)
    assert a.tour.service == b.tour.service


def one_node_each(areas, rng):
    """
    Return the areas with one random valid node each and no exact region.

    Without the exact region the points stay on the grid: one node, one candidate.
    """
    single = []
    for a in areas:
        ij = np.argwhere(a.mask)
        mask = np.zeros_like(a.mask)
        mask[tuple(ij[rng.integers(len(ij))])] = True
        single.append(dataclasses.replace(a, mask=mask, region=None))
    return single


@pytest.mark.parametrize('seed', [2, 4])
def test_one_valid_node_per_user_gives_the_exact_optimum(seed):
    pb, cfg = problem(seed, n_users=7, iterations=3, time_limit_s=600.0)
    single = with_areas(pb, one_node_each(pb.areas, np.random.default_rng(seed)))
    rd = run(solve_default, single, cfg, en_route=False)
    station, altitude = single.vehicle.station_m, single.vehicle.altitude_m
    speed = cfg.uav.speed_mps
    climb = (altitude - station[2]) / speed
    w = np.array([a.user.w for a in single.areas]) ** cfg.planner.iw
    above = [station[0], station[1], altitude]
    pts = np.vstack([a.points_xyz_m for a in single.areas])
    ex = solve_exact(StraightLineTravel(speed).times_s(above, pts), np.ones(len(w), int), w,
                     t_max_s=cfg.uav.t_max_s - 2 * climb)
    assert ex.success
    assert rd.tour.objective == pytest.approx(ex.objective + climb * w.sum(), rel=1e-9)
    check(rd.tour, single)
    # With en-route service allowed the objective can only fall.
    full = run(solve_default, single, cfg)
    assert full.tour.objective <= rd.tour.objective + 1e-9
    check(full.tour, single)


def test_tight_energy_budget_is_respected_or_reported():
    pb, cfg = problem(3, n_users=6, iterations=3, time_limit_s=600.0)
    free = run(solve_default, pb, cfg)
    tight = with_areas(pb, t_max_s=free.tour.mission_time_s * 0.999)
    r = run(solve_default, tight, cfg)
    assert r.success and r.tour is not None
    assert r.feasible == (r.tour.mission_time_s <= tight.vehicle.t_max_s)
    r = run(solve_default, with_areas(pb, t_max_s=20.0), cfg)
    assert r.success and not r.feasible and 'exceeds t_max' in r.message


def test_local_search_orders_many_users():
    pb, cfg = problem(6, n_users=20, iterations=2, time_limit_s=600.0)
    assert pb.n > 14                                             # beyond the exact DP
    r = run(solve_default, pb, cfg)
    assert r.success and r.tour is not None
    check(r.tour, pb)
