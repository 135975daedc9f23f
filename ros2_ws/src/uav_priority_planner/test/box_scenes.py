"""
Seeded box scenes of the optimizer, planning and view tests, and an independent tour checker.

A scene is random oriented boxes with users on open ground around them (:func:`scene`);
:func:`config` is the small configuration the tests plan with; :func:`problem` and
:func:`make` give the optimizer's problem of a scene's servable users. :func:`check_tour`
recomputes a tour from scratch (every time and position, the objective, line of sight by
sampling) and :func:`check` calls it with a problem's quantities. A helper of the tests (not
a test file): import it by name, the package tests' conftest.py puts this folder on sys.path.
"""

import dataclasses
import math

import numpy as np
from plan_oracle import sampled_blocked
import shapely

from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.obstacles import CuboidSet, ObstacleMap
from uav_priority_planner.core.optimize.problem import Problem, Vehicle
from uav_priority_planner.core.planning import vehicle_of
from uav_priority_planner.core.service_area import service_area_grid
from uav_priority_planner.core.users import GroundUser


def scene(seed=3, n_boxes=60, n_users=8):
    """Return (map, users): random boxes and users on open ground."""
    rng = np.random.default_rng(seed)
    cub = CuboidSet(rng.uniform(-400, 400, (n_boxes, 2)), rng.uniform(10, 40, n_boxes),
                    rng.uniform(10, 40, n_boxes), rng.uniform(-1, 1, n_boxes),
                    np.zeros(n_boxes), rng.uniform(5, 60, n_boxes))
    fps = cub.footprints()
    users = []
    while len(users) < n_users:
        x, y = rng.uniform(-380, 380, 2)
        if not any(f.buffer(2.0).contains_properly(shapely.Point(x, y))
                   for f in fps):
            users.append(GroundUser(f'u{len(users)}', float(x), float(y), 0.0,
                                    float(1 - rng.random())))
    return ObstacleMap(GeodeticOrigin(25.32, 51.53, 0.0), cub, 'synthetic'), users


def config(**planner):
    """
    Return the test configuration: Algorithm 6 by default, 40 iterations, a 10 m grid.

    The scenes fly the paper's rule, 10 m above the tallest box (70 m, under the ceiling):
    these tests are about the optimizers, over a plane that no obstacle comes near.
    """
    planner.setdefault('method', 'alg6')
    return load_config(None, {'planner.iterations': 40, 'service_area.grid_spacing_m': 10.0,
                              'uav.altitude_rule': 'above_roofs',
                              **{f'planner.{k}': v for k, v in planner.items()}})


def problem(seed, n_users=8, **planner):
    """Return (problem, config) for a seeded test scene (the servable users only)."""
    obstacle_map, users = scene(seed=seed, n_users=n_users)
    cfg = config(seed=seed, **planner)
    vehicle = vehicle_of(cfg, obstacle_map)
    los = LosIndex(obstacle_map.prisms)
    areas = [service_area_grid(u, cfg.link, vehicle.altitude_m, cfg.service_area.grid_spacing_m,
                               los) for u in users]
    return Problem([a for a in areas if not a.empty], vehicle, cfg.planner.iw, los), cfg


def make(seed=5, n_users=6, **planner):
    """Return (problem, config) of a seeded scene (6 users by default)."""
    return problem(seed, n_users=n_users, **planner)


def with_areas(pb, areas=None, **vehicle):
    """Return ``pb`` with other areas and/or vehicle fields."""
    v = pb.vehicle
    fields = {'station_m': v.station_m, 'altitude_m': v.altitude_m, 'speed_mps': v.speed_mps,
              't_max_s': v.t_max_s}
    fields.update(vehicle)
    return Problem(pb.areas if areas is None else areas, Vehicle(**fields), pb.iw, pb.los)


def settings(cfg, method, seed=0, time_limit_s=600.0):
    """Return the config's planner settings with this method, seed and time limit."""
    return dataclasses.replace(cfg.planner, method=method, seed=seed, time_limit_s=time_limit_s)


def run(solver, pb, cfg, progress=None, **settings):
    """Run one optimizer on ``pb`` with the config's planner settings, some replaced."""
    return solver(pb, dataclasses.replace(cfg.planner, **settings), progress)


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


def check(tour, pb):
    """Run :func:`check_tour` with the problem's quantities."""
    v = pb.vehicle
    check_tour(tour, list(pb.areas), np.array(v.station_m), v.altitude_m, v.speed_mps, pb.iw,
               pb.los.prisms)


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
