"""
Benchmark planning among the buildings under the ceiling against the paper's rule above them.

On the Abu Dhabi extract (``../shared/data``, skipped with a message when absent) and the
synthetic downtown (3150 cuboids, towers up to 250 m), for ``--users`` users
(``core.scenario.random_users``, seed ``--seed``) and the station on the roof nearest the
map centre, plans with the default method twice:

- ``ceiling``: the defaults, service at the ceiling (120 m) with transit among the buildings
  and clearance 5 m;
- ``tallest+10``: the paper's rule (``uav.altitude_rule: above_roofs``, the ceiling raised to
  1000 m for it), every leg straight.

and prints users served, objective, mission time, flight levels, transit corners, the closest
leg's clearance (from the independent check) and the planning time (service areas included).
Every plan is checked with ``core.safety.check_plan``; the table says whether it passed.

Run from the repository root (the source tree is used, not the installed package)::

    . scripts/env.sh && python bench/bench_among_buildings.py [--users 14 50]
        [--time-limit-s 60] [--seed 3]

Figures depend on the machine and its load: compare rows of one run only.
"""

import argparse
import pathlib
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'ros2_ws' / 'src' / 'uav_priority_planner'))

from uav_priority_planner.core.config import load_config  # noqa: E402
from uav_priority_planner.core.maps import load_map  # noqa: E402
from uav_priority_planner.core.planning import plan_mission  # noqa: E402
from uav_priority_planner.core.safety import check_plan, SafetyLimits  # noqa: E402
from uav_priority_planner.core.scenario import random_users, roof_station_xy  # noqa: E402
from uav_priority_planner.core.synthetic import synthetic_downtown  # noqa: E402

ABU_DHABI = REPO.parent / 'shared' / 'data' / 'abudhabi_downtown_osm.geojson'

RULES = {'ceiling': {},
         'tallest+10': {'uav.altitude_rule': 'above_roofs', 'uav.max_altitude_m': 1000.0}}


def maps() -> list:
    """Return (name, map) of the benchmark's cities."""
    out = []
    if ABU_DHABI.is_file():
        out.append(('Abu Dhabi', load_map(ABU_DHABI, load_config().buildings)))
    else:
        print(f'(Abu Dhabi skipped: {ABU_DHABI} not found)')
    out.append(('synthetic downtown', synthetic_downtown()))
    return out


def run(obstacle_map, n_users: int, seed: int, rule: str, time_limit_s: float) -> dict:
    """Plan once; return the table row's values."""
    sx, sy = roof_station_xy(obstacle_map)
    config = load_config(None, {'station.x_m': sx, 'station.y_m': sy, 'planner.seed': seed,
                                'planner.time_limit_s': time_limit_s, **RULES[rule]})
    users = random_users(obstacle_map, n_users, seed)
    t0 = time.perf_counter()
    result = plan_mission(obstacle_map, users, config)
    wall = time.perf_counter() - t0
    plan = result.plan
    if plan is None:
        return {'status': result.status, 'wall_s': wall, 'message': result.message}
    report = check_plan(plan, obstacle_map.cuboids, SafetyLimits.of(config.uav))
    return {'status': result.status, 'wall_s': wall, 'served': len(plan.served_users()),
            'n': len(plan.users), 'objective': plan.objective, 'mission_s': plan.mission_time_s,
            'feasible': plan.feasible, 'levels': plan.stats['levels_m'],
            'corners': plan.stats['transit_corners'], 'closest_m': report.closest_m,
            'safe': report.safe, 'altitude_m': plan.altitude_m}


def main() -> int:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--users', type=int, nargs='+', default=[14, 50])
    parser.add_argument('--seed', type=int, default=3)
    parser.add_argument('--time-limit-s', type=float, default=60.0,
                        help='planner.time_limit_s of each plan (default: the default 60 s)')
    args = parser.parse_args()
    print(f'== planning among the buildings: seed {args.seed}, default method, time limit '
          f'{args.time_limit_s:g} s, clearance 5 m ==')
    print('| map | users | rule | altitude | served | objective [s] | mission [s] | levels | '
          'corners | closest leg [m] | check | planning [s] |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    for name, obstacle_map in maps():
        for n in args.users:
            for rule in RULES:
                r = run(obstacle_map, n, args.seed, rule, args.time_limit_s)
                if 'served' not in r:
                    print(f'| {name} | {n} | {rule} | - | {r["status"]}: {r["message"][:60]} | '
                          f'| | | | | | {r["wall_s"]:.1f} |')
                    continue
                levels = '/'.join(f'{h:g}' for h in r['levels'])
                print(f'| {name} | {n} | {rule} | {r["altitude_m"]:.0f} m | {r["served"]}/'
                      f'{r["n"]}{"" if r["feasible"] else " (infeasible)"} | '
                      f'{r["objective"]:.1f} | {r["mission_s"]:.1f} | {levels} | '
                      f'{r["corners"]} | {r["closest_m"]:.2f} | '
                      f'{"clear" if r["safe"] else "UNSAFE"} | {r["wall_s"]:.1f} |',
                      flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
