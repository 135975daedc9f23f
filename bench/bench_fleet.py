"""
Benchmark the fleet optimizer: against OR-Tools routing, and a whole city with five UAVs.

1. Fleet vs OR-Tools (``--sizes`` 30 100 300 users, K = ``--vehicles`` 3, ``--instances``
   seeds each): users of ``core.scenario.random_users`` on the synthetic downtown, served from
   the paper's 260 m (above every tower, straight legs), one fixed service point per user and
   vehicle (the valid grid node nearest above the user), three stations spread over the map
   (vehicle k at speed 5 + 2.5 k m/s), T_max not binding. Both get ``--budget-s`` seconds:
   ours is ``core.optimize.fleet.solve_fleet`` (no en-route service: the same problem as
   OR-Tools'); OR-Tools (``bench/ortools_fleet.py``, a subprocess with ``.bench/ortools``
   first on its path, from ``scripts/bench_deps.sh``) is the multi-vehicle routing model with
   a time dimension per vehicle and the weighted latency as soft-bound costs, guided local
   search. OR-Tools' routes are evaluated with our exact cost; the table prints both
   objectives, their ratio and our time to the best.
2. City scale (``--city-buildings`` 50,000 buildings of ``core.city.synthetic_city``,
   ``--city-users`` 1000 users on open ground, 5 UAVs from stations on the ground spread over
   the city, the defaults otherwise: service from the 120 m ceiling among the buildings with
   transit and the 5 m clearance, T_max ``--city-t-max-s``): ``core.fleet_plan.plan_fleet``
   with ``--city-time-limit-s``; printed: the map's construction, the service areas, the first
   plan after them, the best at the end, the routes' clearance check and the peak memory.

Run from the repository root (the source tree is used, not the installed package)::

    . scripts/env.sh && python bench/bench_fleet.py [--sizes 30 100 300] [--budget-s 10]
        [--skip-city] [--skip-ortools]

Figures depend on the machine and its load: compare rows of one run only.
"""

import argparse
import dataclasses
import json
import math
import os
import pathlib
import resource
import shlex
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'ros2_ws' / 'src' / 'uav_priority_planner'))

from bench_city import open_ground_users  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from uav_priority_planner.core.city import synthetic_city  # noqa: E402
from uav_priority_planner.core.config import load_config  # noqa: E402
from uav_priority_planner.core.fleet_plan import plan_fleet  # noqa: E402
from uav_priority_planner.core.geometry.los import LosIndex  # noqa: E402
from uav_priority_planner.core.optimize import fleet_kernels  # noqa: E402
from uav_priority_planner.core.optimize.default import start_points  # noqa: E402
from uav_priority_planner.core.optimize.fleet import FleetProblem, solve_fleet  # noqa: E402
from uav_priority_planner.core.optimize.problem import Problem, Vehicle  # noqa: E402
from uav_priority_planner.core.safety import check_plan, SafetyLimits  # noqa: E402
from uav_priority_planner.core.scenario import random_users  # noqa: E402
from uav_priority_planner.core.service_area import service_area_grid  # noqa: E402
from uav_priority_planner.core.synthetic import synthetic_downtown  # noqa: E402

ORTOOLS_PATH = REPO / '.bench' / 'ortools'
#: The paper's altitude over the downtown (above its 250 m towers).
ALTITUDE_M = 260.0


def fixed_point_fleet(downtown, los, n_users: int, n_vehicles: int, seed: int,
                      t_max_s: float) -> FleetProblem:
    """Return the fleet problem of one instance: one fixed point per user and vehicle."""
    cfg = load_config()
    users = random_users(downtown, n_users, seed)
    areas = [service_area_grid(u, cfg.link, ALTITUDE_M, 10.0, los) for u in users]
    areas = [a for a in areas if not a.empty]
    x0, y0, x1, y1 = downtown.bounds_xy_m()
    problems = []
    for k in range(n_vehicles):
        angle = 2.0 * math.pi * k / n_vehicles
        station = (0.35 * (x1 - x0) * math.cos(angle), 0.35 * (y1 - y0) * math.sin(angle), 0.0)
        vehicle = Vehicle(station, ALTITUDE_M, 5.0 + 2.5 * k, t_max_s)
        problem = Problem(areas, vehicle, 2.0, los)
        nodes = [np.asarray(a.points_xyz_m, dtype=float) for a in areas]
        start = start_points(problem, nodes)
        single = []
        for a, p in zip(areas, start):
            ij = np.argwhere(a.mask)
            pts = np.asarray(a.points_xyz_m, dtype=float)
            mask = np.zeros_like(a.mask)
            mask[tuple(ij[int(np.argmin(np.linalg.norm(pts - p, axis=1)))])] = True
            single.append(dataclasses.replace(a, mask=mask, region=None))
        problems.append(Problem(single, vehicle, 2.0, los))
    return FleetProblem(tuple(problems))


def ortools_routes(fleet: FleetProblem, time_limit_s: float):
    """Return (OR-Tools' (excess, latency) with our exact cost, status), or (None, reason)."""
    if not (ORTOOLS_PATH / 'ortools').is_dir():
        return None, f'OR-Tools not installed ({ORTOOLS_PATH}; run scripts/bench_deps.sh)'
    legs = np.stack([p.travel.times_s(p.vehicle.above_m,
                                      np.vstack([a.points_xyz_m for a in p.areas]))
                     for p in fleet.problems])
    climb = np.array([p.vehicle.climb_s for p in fleet.problems])
    budget = np.array([p.vehicle.tour_budget_s for p in fleet.problems])
    weights = fleet.problems[0].weights
    payload = json.dumps({'times_s': legs.tolist(), 'climb_s': climb.tolist(),
                          'budget_s': budget.tolist(), 'weights': weights.tolist(),
                          'time_limit_s': time_limit_s})
    env = dict(os.environ, PYTHONPATH=f'{ORTOOLS_PATH}{os.pathsep}'
               + os.environ.get('PYTHONPATH', ''))
    out = subprocess.run([sys.executable, str(REPO / 'bench' / 'ortools_fleet.py')],
                         input=payload, capture_output=True, text=True, env=env,
                         timeout=time_limit_s + 300, check=False)
    if out.returncode != 0:
        return None, out.stderr.strip().splitlines()[-1]
    answer = json.loads(out.stdout)
    if answer['routes'] is None:
        return None, answer['status']
    routes = np.full((fleet.k, fleet.n), -1, dtype=np.int64)
    counts = np.zeros(fleet.k, dtype=np.int64)
    for k, order in enumerate(answer['routes']):
        routes[k, :len(order)] = order
        counts[k] = len(order)
    assert sorted(routes[routes >= 0].tolist()) == list(range(fleet.n))
    cost = fleet_kernels.fleet_cost(routes, counts, legs, climb, np.ascontiguousarray(weights),
                                    np.zeros(fleet.n), budget)
    return cost, answer['status']


def versus_ortools(args) -> None:
    """Section 1."""
    downtown = synthetic_downtown()
    los = LosIndex(downtown.prisms)
    print(f'\n== 1. fleet vs OR-Tools: K = {args.vehicles}, N = {args.sizes}, '
          f'{args.instances} instance(s) each, {args.budget_s:g} s each, synthetic downtown, '
          f'{ALTITUDE_M:.0f} m, one fixed point per user and vehicle, I_w = 2 ==')
    print(f'{"N":>5s} {"seed":>5s} {"ours [s]":>12s} {"t_best":>7s} {"OR-Tools [s]":>13s} '
          f'{"ours/OR":>8s}  status')
    ratios = {}
    for n in args.sizes:
        for seed in range(args.instances):
            fleet = fixed_point_fleet(downtown, los, n, args.vehicles, 100 * n + seed, 1e6)
            settings = dataclasses.replace(load_config().planner, seed=seed, en_route=False,
                                           time_limit_s=args.budget_s, iterations=10**7)
            ours = solve_fleet(fleet, settings)
            if args.skip_ortools:
                cost, status = None, 'skipped'
            else:
                cost, status = ortools_routes(fleet, args.budget_s)
            theirs = '' if cost is None else f'{cost[1]:13.1f}'
            ratio = '' if cost is None else f'{ours.solution.objective / cost[1]:8.3f}'
            if cost is not None:
                ratios.setdefault(n, []).append(ours.solution.objective / cost[1])
            print(f'{fleet.n:5d} {seed:5d} {ours.solution.objective:12.1f} '
                  f'{ours.time_to_best_s:7.1f} {theirs:>13s} {ratio:>8s}  {status}; ours '
                  f'{ours.status}, {ours.iterations} rounds, {ours.details["assignment"]}')
    for n, r in ratios.items():
        print(f'N = {n}: ours / OR-Tools median {float(np.median(r)):.3f} over {len(r)}')


def city(args) -> None:
    """Section 2."""
    print(f'\n== 2. city scale: {args.city_buildings:,} buildings, {args.city_users} users, '
          f'5 UAVs, ceiling 120 m, T_max {args.city_t_max_s:g} s, time limit '
          f'{args.city_time_limit_s:g} s ==')
    t = time.perf_counter()
    m = synthetic_city(args.city_buildings, seed=args.seed)
    prisms = m.prisms
    map_s = time.perf_counter() - t
    print(f'map: {len(m.cuboids):,} cuboids, {len(prisms):,} prisms in {map_s:.1f} s')
    users = open_ground_users(m, args.city_users, args.seed, 50.0)
    x0, y0, x1, y1 = m.bounds_xy_m()
    tree = shapely.STRtree(m.cuboids.footprints())
    uavs = []
    for k in range(5):
        angle = 2.0 * math.pi * k / 5
        x = 0.3 * (x1 - x0) * math.cos(angle)
        y = 0.3 * (y1 - y0) * math.sin(angle)
        station = {'x_m': x, 'y_m': y, 'z_m': 0.0}
        # On open ground, twice the clearance from every building: the nearest such point
        # of a 2 m grid around the target (the climb must keep the clearance).
        for r in range(0, 400, 2):
            ring = [(x + dx, y + dy) for dx in range(-r, r + 1, 2) for dy in (-r, r)]
            ring += [(x + dx, y + dy) for dx in (-r, r) for dy in range(-r + 2, r - 1, 2)]
            free = [p for p in ring
                    if not len(tree.query(shapely.Point(p), predicate='dwithin',
                                          distance=10.0))]
            if free:
                station = {'x_m': float(free[0][0]), 'y_m': float(free[0][1]), 'z_m': 0.0}
                break
        uavs.append({'name': f'uav{k + 1}', 'station': station})
    config = load_config(None, {'uav.t_max_s': args.city_t_max_s, 'uav.speed_mps': 10.0,
                                'planner.time_limit_s': args.city_time_limit_s,
                                'planner.seed': args.seed})
    config = dataclasses.replace(config, uavs=tuple(uavs))
    marks = {}
    t0 = time.perf_counter()

    def progress(record) -> None:
        now = time.perf_counter() - t0
        if record.stage == 'service_areas' and record.iteration == record.iterations_total:
            marks.setdefault('areas', now)
        if record.stage == 'optimizing' and math.isfinite(record.best_objective_s):
            marks.setdefault('first', (now, record.best_objective_s, record.users_served))

    result = plan_fleet(m, users, config, progress)
    total = time.perf_counter() - t0
    print(f'service areas of {len(users)} users (5 vehicles, one set of altitudes): '
          f'{marks.get("areas", math.nan):.1f} s')
    if 'first' in marks:
        at, objective, served = marks['first']
        print(f'first fleet plan {at - marks.get("areas", 0.0):.1f} s after the areas '
              f'(objective {objective:.0f} s, {served} users)')
    print(f'{result.status}: {result.message[:200]}')
    if result.plan is not None:
        print(result.plan.summary().splitlines()[-1])
        for v in result.plan.vehicles:
            if v.plan is not None:
                safe = check_plan(v.plan, m.cuboids, SafetyLimits.of(config.uav)).safe
                print(f'  {v.name}: {len(v.plan.served_users())} users, mission '
                      f'{v.plan.mission_time_s:.0f} s, {len(v.plan.waypoints)} waypoints, '
                      f'clearance check {"passed" if safe else "FAILED"}')
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f'planning {total:.1f} s in all; peak memory {peak:.2f} GiB (target < 8 GiB)')


def main(argv=None) -> int:
    """Run the sections."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[30, 100, 300])
    parser.add_argument('--vehicles', type=int, default=3)
    parser.add_argument('--instances', type=int, default=2)
    parser.add_argument('--budget-s', type=float, default=10.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--skip-ortools', action='store_true')
    parser.add_argument('--skip-city', action='store_true')
    parser.add_argument('--skip-versus', action='store_true')
    parser.add_argument('--city-buildings', type=int, default=50_000)
    parser.add_argument('--city-users', type=int, default=1000)
    parser.add_argument('--city-t-max-s', type=float, default=14_400.0)
    parser.add_argument('--city-time-limit-s', type=float, default=120.0)
    args = parser.parse_args(argv)
    print('$ python ' + ' '.join(shlex.quote(a) for a in sys.argv))
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    if not args.skip_versus:
        versus_ortools(args)
    if not args.skip_city:
        city(args)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
