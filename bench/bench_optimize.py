"""
Benchmark: the optimizers on the same instances, printed as tables (nothing is asserted).

    PYTHONPATH=ros2_ws/src/uav_priority_planner:$PYTHONPATH python bench/bench_optimize.py \
        [--instances 20] [--budget-s 3] [--exact-instances 100]

1. Exactness: random instances with one valid node per user (N = 10): the default solver
   (en-route service off) against the exact DP; exact's time at N = 8, 10, 12, 14.
2. Versus the paper: seeded instances (N = 10, I_w = 2) on the synthetic downtown at 260 m,
   the same wall-clock budget per method: ga (Alg. 4), alg5, alg6 and default.
3. The paper's trade-off: 12 users, I_w = 0, 2, 4: mission time (median over seeds).
"""

import argparse
import dataclasses
import statistics
import time

import numpy as np

from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.optimize.alg6 import solve_alg6
from uav_priority_planner.core.optimize.default import solve_default
from uav_priority_planner.core.optimize.exact import solve_exact
from uav_priority_planner.core.optimize.ga import solve_ga
from uav_priority_planner.core.planning import resolve_station
from uav_priority_planner.core.scenario import random_users, roof_station_xy
from uav_priority_planner.core.service_area import service_area_grid
from uav_priority_planner.core.synthetic import synthetic_downtown

ALTITUDE_M = 260.0


def instance(downtown, los, n_users, seed, iw, budget_s, spacing_m=10.0):
    """Return (areas, station, config) for one seeded instance on the downtown."""
    sx, sy = roof_station_xy(downtown)
    cfg = load_config(None, {'station.x_m': sx, 'station.y_m': sy, 'uav.altitude_m': ALTITUDE_M,
                             'planner.iw': iw, 'planner.seed': seed,
                             'planner.time_limit_s': budget_s, 'planner.iterations': 10**7,
                             'service_area.grid_spacing_m': spacing_m})
    users = random_users(downtown, n_users, seed)
    areas = [service_area_grid(u, cfg.link, ALTITUDE_M, spacing_m, los) for u in users]
    return [a for a in areas if not a.empty], resolve_station(cfg, downtown), cfg


def run(method, areas, station, cfg, los):
    """Run one method; return its result."""
    p, u = cfg.planner, cfg.uav
    if method == 'ga':
        return solve_ga(areas, station, ALTITUDE_M, u.speed_mps, u.t_max_s, p.iw, p.ga,
                        seed=p.seed, time_limit_s=p.time_limit_s)
    if method == 'default':
        return solve_default(areas, station, ALTITUDE_M, u.speed_mps, u.t_max_s, p.iw, los, p)
    params = dataclasses.replace(p, method=method)
    return solve_alg6(areas, station, ALTITUDE_M, u.speed_mps, u.t_max_s, p.iw, los, params)


def exactness(downtown, los, count):
    """Section 1."""
    print(f'\n== 1. exactness: {count} instances, N = 10, one valid node per user ==')
    worst = 0.0
    for seed in range(count):
        areas, station, cfg = instance(downtown, los, 10, seed, 2.0, 600.0)
        rng = np.random.default_rng(seed)
        single = []
        for a in areas:
            ij = np.argwhere(a.mask)
            mask = np.zeros_like(a.mask)
            mask[tuple(ij[rng.integers(len(ij))])] = True
            single.append(dataclasses.replace(a, mask=mask))
        params = dataclasses.replace(cfg.planner, iterations=3)
        u = cfg.uav
        d = solve_default(single, station, ALTITUDE_M, u.speed_mps, u.t_max_s, 2.0, los, params,
                          en_route=False)
        climb = (ALTITUDE_M - station[2]) / u.speed_mps
        w = np.array([a.user.w for a in single]) ** 2.0
        ex = solve_exact([station[0], station[1], ALTITUDE_M], [a.points_xyz_m for a in single],
                         w, u.speed_mps, t_max_s=u.t_max_s - 2 * climb)
        ref = ex.objective + climb * w.sum()
        worst = max(worst, abs(d.tour.objective - ref) / ref)
    print(f'largest relative difference default vs exact: {worst:.2e} (1e-9 means equal)')
    rng = np.random.default_rng(0)
    print('exact DP time, one candidate per user, T_max not binding:')
    for n in (8, 10, 12, 14):
        pts = [np.array([[*rng.uniform(-1000, 1000, 2), ALTITUDE_M]]) for _ in range(n)]
        w = rng.uniform(0.05, 1.0, n) ** 2
        t0 = time.perf_counter()
        solve_exact([0.0, 0.0, ALTITUDE_M], pts, w, 5.0)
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
        areas, station, cfg = instance(downtown, los, 10, 1000 + seed, 2.0, budget_s)
        row, objs = [], {}
        for m in methods:
            r = run(m, areas, station, cfg, los)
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


def trade_off(downtown, los, seeds, budget_s):
    """Section 3."""
    print(f'\n== 3. trade-off: 12 users, default solver, {seeds} seeds, {budget_s:g} s each ==')
    for iw in (0.0, 2.0, 4.0):
        times = []
        for seed in range(seeds):
            areas, station, cfg = instance(downtown, los, 12, 2000 + seed, iw, budget_s)
            times.append(run('default', areas, station, cfg, los).tour.mission_time_s)
        print(f'I_w = {iw:g}: median mission time {statistics.median(times):7.1f} s '
              f'(min {min(times):.1f}, max {max(times):.1f})')


def main() -> int:
    """Run the three sections and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--instances', type=int, default=20)
    parser.add_argument('--budget-s', type=float, default=3.0)
    parser.add_argument('--exact-instances', type=int, default=100)
    parser.add_argument('--tradeoff-seeds', type=int, default=7)
    args = parser.parse_args()
    downtown = synthetic_downtown()
    los = LosIndex(downtown.cuboids)
    exactness(downtown, los, args.exact_instances)
    versus_paper(downtown, los, args.instances, args.budget_s)
    trade_off(downtown, los, args.tradeoff_seeds, args.budget_s)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
