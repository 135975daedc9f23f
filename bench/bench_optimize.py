"""
Benchmark: the optimizers on the same instances, printed as tables (nothing is asserted).

    PYTHONPATH=ros2_ws/src/uav_priority_planner:$PYTHONPATH python bench/bench_optimize.py \
        [--instances 20] [--budget-s 10] [--exact-instances 100] [--sections 1234]

1. Exactness: random instances with one valid node per user (N = 10): the default solver
   (en-route service off) against the exact DP; at N = 8 both against brute force over all
   orders; exact's time at N = 8, 10, 12, 14.
2. Versus the paper: seeded instances (N = 10, I_w = 2) on the synthetic downtown at 260 m,
   the same wall-clock budget per method: ga (Alg. 4), alg5, alg6 and default.
3. Scale: N = 50, 100, 200 (T_max raised to 20000 s: at 2100 s no tour serves 200 users):
   time to the first plan, objective after 10 s and 60 s; with
   fixed points (the valid node nearest above each user), the default's order search
   against OR-Tools routing given the same time (if ``scripts/bench_deps.sh`` installed it).
4. The paper's trade-off: 12 users, I_w = 0, 2, 4: mission time (median over seeds).
"""

import argparse
import dataclasses
import itertools
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np

from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.optimize import kernels
from uav_priority_planner.core.optimize.default import ils_order, solve_default
from uav_priority_planner.core.optimize.default import legs_m
from uav_priority_planner.core.optimize.exact import solve_exact
from uav_priority_planner.core.optimize.problem import Problem
from uav_priority_planner.core.optimize.solve import solve
from uav_priority_planner.core.optimize.travel import StraightLineTravel
from uav_priority_planner.core.planning import vehicle_of
from uav_priority_planner.core.scenario import random_users, roof_station_xy
from uav_priority_planner.core.service_area import service_area_grid
from uav_priority_planner.core.synthetic import synthetic_downtown

ALTITUDE_M = 260.0
ROOT = pathlib.Path(__file__).resolve().parents[1]
ORTOOLS_PATH = ROOT / '.bench' / 'ortools'


def instance(downtown, los, n_users, seed, iw, budget_s, spacing_m=10.0, t_max_s=None):
    """Return (problem, config) for one seeded instance on the downtown."""
    sx, sy = roof_station_xy(downtown)
    # The paper's altitude, above every tower, under a ceiling set for it (not the law's).
    cfg = load_config(None, {'station.x_m': sx, 'station.y_m': sy, 'uav.altitude_m': ALTITUDE_M,
                             'uav.max_altitude_m': ALTITUDE_M, 'uav.t_max_s': t_max_s,
                             'planner.iw': iw, 'planner.seed': seed,
                             'planner.time_limit_s': budget_s, 'planner.iterations': 10**7,
                             'service_area.grid_spacing_m': spacing_m})
    users = random_users(downtown, n_users, seed)
    areas = [service_area_grid(u, cfg.link, ALTITUDE_M, spacing_m, los) for u in users]
    return Problem([a for a in areas if not a.empty], vehicle_of(cfg, downtown), iw, los), cfg


def run(method, problem, cfg, progress=None, **settings):
    """Run one method through the entry point ``solve``; return its result."""
    return solve(problem, dataclasses.replace(cfg.planner, method=method, **settings), progress)


def single_node(problem, seed):
    """Return the problem with one random valid node per area and no exact region."""
    rng = np.random.default_rng(seed)
    single = []
    for a in problem.areas:
        ij = np.argwhere(a.mask)
        mask = np.zeros_like(a.mask)
        mask[tuple(ij[rng.integers(len(ij))])] = True
        single.append(dataclasses.replace(a, mask=mask, region=None))
    return dataclasses.replace(problem, areas=tuple(single))


def exact_single(problem):
    """Return (exact optimum over the one node per user + the climb, weights)."""
    v = problem.vehicle
    pts = np.vstack([a.points_xyz_m for a in problem.areas])
    w = problem.weights
    ex = solve_exact(problem.travel.times_s(v.above_m, pts), np.ones(len(w), dtype=int), w,
                     t_max_s=v.tour_budget_s)
    return ex.objective + v.climb_s * w.sum(), w


def exactness(downtown, los, count):
    """Section 1."""
    print(f'\n== 1. exactness: {count} instances, N = 10, one valid node per user ==')
    worst = 0.0
    for seed in range(count):
        problem, cfg = instance(downtown, los, 10, seed, 2.0, 600.0)
        single = single_node(problem, seed)
        d = solve_default(single, dataclasses.replace(cfg.planner, iterations=3, en_route=False))
        ref, _ = exact_single(single)
        worst = max(worst, abs(d.tour.objective - ref) / ref)
    print(f'largest relative difference default vs exact: {worst:.2e} (1e-9 means equal)')
    worst_bf = 0.0
    brute_count = min(count, 20)
    for seed in range(brute_count):
        problem, cfg = instance(downtown, los, 8, 500 + seed, 2.0, 600.0)
        single = single_node(problem, seed)
        v = single.vehicle
        pts = np.vstack([a.points_xyz_m for a in single.areas])
        dist, d0 = legs_m(single, pts)
        w = single.weights
        brute = math.inf
        for perm in itertools.permutations(range(single.n)):
            lat, length = kernels.evaluate(np.array(perm), dist, d0, w, np.zeros(len(w)))
            if length <= v.tour_budget_s * v.speed_mps:
                brute = min(brute, lat)
        brute = brute / v.speed_mps + v.climb_s * w.sum()
        d = solve_default(single, dataclasses.replace(cfg.planner, iterations=3, en_route=False))
        ex, _ = exact_single(single)
        worst_bf = max(worst_bf, abs(d.tour.objective - brute) / brute,
                       abs(ex - brute) / brute)
    print(f'N = 8, {brute_count} instances, brute force over all 40320 orders: largest relative '
          f'difference of default and exact from it {worst_bf:.2e}')
    rng = np.random.default_rng(0)
    print('exact DP time, one candidate per user, T_max not binding:')
    for n in (8, 10, 12, 14):
        pts = np.column_stack([rng.uniform(-1000, 1000, (n, 2)), np.full(n, ALTITUDE_M)])
        w = rng.uniform(0.05, 1.0, n) ** 2
        t0 = time.perf_counter()
        times = StraightLineTravel(5.0).times_s([0.0, 0.0, ALTITUDE_M], pts)
        solve_exact(times, np.ones(n, dtype=int), w)
        print(f'  N = {n:2d}: {time.perf_counter() - t0:.4f} s')


def versus_paper(downtown, los, count, budget_s):
    """Section 2."""
    methods = ('ga', 'alg5', 'alg6', 'default')
    print(f'\n== 2. versus the paper: {count} instances, N = 10, I_w = 2, synthetic downtown, '
          f'altitude {ALTITUDE_M:.0f} m, {budget_s:g} s per method ==')
    print('inst  ' + ''.join(f'{m:>22s}' for m in methods) + '   default <= best?')
    print('      ' + ''.join(f'{"obj/mission/t_best":>22s}' for _ in methods))
    wins, gains = 0, []
    for seed in range(count):
        problem, cfg = instance(downtown, los, 10, 1000 + seed, 2.0, budget_s)
        row, objs = [], {}
        for m in methods:
            r = run(m, problem, cfg)
            if r.tour is None or not r.feasible:
                row.append(f'{"none":>22s}')
                objs[m] = float('inf')
                continue
            objs[m] = r.tour.objective
            row.append(f'{r.tour.objective:9.0f}/{r.tour.mission_time_s:6.0f}/'
                       f'{r.time_to_best_s:5.1f}')
        best_paper = min(objs['ga'], objs['alg5'], objs['alg6'])
        ok = objs['default'] <= best_paper + 1e-9
        wins += ok
        if np.isfinite(best_paper):
            gains.append(1.0 - objs['default'] / best_paper)
        print(f'{seed:4d}  ' + ''.join(row) + f'   {"yes" if ok else "NO"}')
    print(f'default no worse than the best of ga/alg5/alg6 on {wins} of {count} instances; '
          f'median improvement {100 * statistics.median(gains):.1f} %')


def ortools_order(dist_all, weights, budget_m, time_limit_s):
    """Return OR-Tools' order (or None with the reason) for fixed points."""
    if not (ORTOOLS_PATH / 'ortools').is_dir():
        return None, f'OR-Tools not installed ({ORTOOLS_PATH}; run scripts/bench_deps.sh)'
    env = dict(os.environ, PYTHONPATH=f'{ORTOOLS_PATH}{os.pathsep}'
               + os.environ.get('PYTHONPATH', ''))
    payload = json.dumps({'dist_m': dist_all.tolist(), 'weights': list(map(float, weights)),
                          'budget_m': budget_m, 'time_limit_s': time_limit_s})
    out = subprocess.run([sys.executable, str(ROOT / 'bench' / 'ortools_order.py')],
                         input=payload, capture_output=True, text=True, env=env,
                         timeout=time_limit_s + 120, check=False)
    if out.returncode != 0:
        return None, out.stderr.strip().splitlines()[-1]
    answer = json.loads(out.stdout)
    return answer['order'], answer['status']


def scale(downtown, los, sizes, budgets, t_max_s):
    """Section 3."""
    print(f'\n== 3. scale: N = {sizes}, I_w = 2, default solver, budgets {budgets} s, '
          f'T_max {t_max_s:g} s ==')
    heads = ''.join(f'obj@{b:g}s/mission/feasible  ' for b in budgets)
    print('   N  areas_s  first_plan_s  ' + heads)
    fixed = []
    for n in sizes:
        t0 = time.perf_counter()
        problem, cfg = instance(downtown, los, n, 3000 + n, 2.0, 1.0, t_max_s=t_max_s)
        areas_s = time.perf_counter() - t0
        cols, first = [], math.nan
        for budget in budgets:
            trace = []
            res = run('default', problem, cfg, trace.append, time_limit_s=budget)
            if budget == budgets[0]:
                first = next((p.elapsed_s for p in trace if math.isfinite(p.best_objective_s)),
                             math.nan)
            cols.append(f'{res.tour.objective:11.0f}/{res.tour.mission_time_s:6.0f}/'
                        f'{"yes" if res.feasible else "no ":3s}  ')
        print(f'{problem.n:4d}  {areas_s:7.1f}  {first:12.2f}  ' + ''.join(cols))
        fixed.append(problem)
    budget_s = budgets[0]
    print(f'\nfixed points (valid node nearest above each user), order only, no T_max, '
          f'{budget_s:g} s each; objective sum w^2 t [s]:')
    print('   N     default_ILS        OR-Tools   default/OR-Tools  (OR-Tools status)')
    for problem in fixed:
        v = problem.vehicle
        pts = np.array([a.points_xyz_m[np.argmin(np.linalg.norm(
            a.points_xyz_m[:, :2] - [a.user.x_m, a.user.y_m], axis=1))] for a in problem.areas])
        w = problem.weights
        dist, d0 = legs_m(problem, pts)

        def objective(order):
            lat, _ = kernels.evaluate(np.asarray(order, dtype=np.int64), dist, d0, w,
                                      np.zeros(len(w)))
            return lat / v.speed_mps + v.climb_s * w.sum()

        ours = ils_order(dist, d0, w, math.inf, np.random.default_rng(0), 10**9,
                         deadline=time.monotonic() + budget_s)
        ours_obj = objective(ours)
        dist_all = problem.travel.matrix_m(np.vstack([v.above_m, pts]))
        ort, status = ortools_order(dist_all, w, None, budget_s)
        if ort is None:
            print(f'{problem.n:4d}  {ours_obj:14.0f}   OR-Tools: {status}')
            continue
        ort_obj = objective(ort)
        print(f'{problem.n:4d}  {ours_obj:14.0f}  {ort_obj:14.0f}  {ours_obj / ort_obj:16.3f}'
              f'  ({status})')


def trade_off(downtown, los, seeds, budget_s):
    """Section 4."""
    print(f'\n== 4. trade-off: 12 users, default solver, {seeds} seeds, {budget_s:g} s each ==')
    for iw in (0.0, 2.0, 4.0):
        times = []
        for seed in range(seeds):
            problem, cfg = instance(downtown, los, 12, 2000 + seed, iw, budget_s)
            times.append(run('default', problem, cfg).tour.mission_time_s)
        print(f'I_w = {iw:g}: median mission time {statistics.median(times):7.1f} s '
              f'(min {min(times):.1f}, max {max(times):.1f})')


def main() -> int:
    """Run the sections and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--instances', type=int, default=20)
    parser.add_argument('--budget-s', type=float, default=10.0)
    parser.add_argument('--exact-instances', type=int, default=100)
    parser.add_argument('--tradeoff-seeds', type=int, default=7)
    parser.add_argument('--scale-sizes', default='50,100,200')
    parser.add_argument('--scale-budgets-s', default='10,60')
    parser.add_argument('--scale-t-max-s', type=float, default=20000.0,
                        help='battery bound of section 3 (2100 s cannot serve 200 users)')
    parser.add_argument('--sections', default='1234', help='which sections to run')
    args = parser.parse_args()
    downtown = synthetic_downtown()
    los = LosIndex(downtown.cuboids)
    if '1' in args.sections:
        exactness(downtown, los, args.exact_instances)
    if '2' in args.sections:
        versus_paper(downtown, los, args.instances, args.budget_s)
    if '3' in args.sections:
        scale(downtown, los, [int(v) for v in args.scale_sizes.split(',')],
              [float(v) for v in args.scale_budgets_s.split(',')], args.scale_t_max_s)
    if '4' in args.sections:
        trade_off(downtown, los, args.tradeoff_seeds, min(args.budget_s, 3.0))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
