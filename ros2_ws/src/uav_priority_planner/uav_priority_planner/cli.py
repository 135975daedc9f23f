"""
``uav-planner``: the project's command line.

Subcommands: ``plan`` (the main job without ROS), ``scenario`` (seeded users and station
for a map), ``vehicle`` (a MAVSDK vehicle that receives missions) and ``demo`` (the whole
ROS pipeline on the embedded Helsinki map).
"""

import argparse
import sys
import time

from .core.config import load_config
from .core.errors import PlannerError
from .core.maps import default_map_path, load_map
from .core.plan import plan_summary
from .core.planning import plan_mission
from .core.users_io import read_users


def _add_plan_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('--map', help='map file (.osm.pbf, .osm, .geojson); default: embedded '
                   'Helsinki extract')
    p.add_argument('--users', required=True, help='users file (.csv or .json)')
    p.add_argument('--config', help='YAML config file (defaults: see README)')
    p.add_argument('--iw', type=float, help='priority exponent I_w (planner.iw)')
    p.add_argument('--altitude-m', type=float, help='flight altitude [m] (uav.altitude_m)')
    p.add_argument('--seed', type=int, help='random seed (planner.seed)')
    p.add_argument('--method', help='optimization method (planner.method)')
    p.add_argument('--time-limit-s', type=float, help='optimizer bound [s]')
    p.add_argument('--iterations', type=int, help='Algorithm 6 iterations (planner.iterations)')
    p.add_argument('--out', required=True, help='plan JSON to write')
    p.add_argument('--figure', help='PNG figure to write')


def _cmd_plan(ns) -> int:
    overrides = {'planner.iw': ns.iw, 'uav.altitude_m': ns.altitude_m, 'planner.seed': ns.seed,
                 'planner.method': ns.method, 'planner.time_limit_s': ns.time_limit_s,
                 'planner.iterations': ns.iterations}
    config = load_config(ns.config, overrides)
    origin = None
    if config.origin.lat_deg is not None:
        from .core.frames import GeodeticOrigin
        origin = GeodeticOrigin(config.origin.lat_deg, config.origin.lon_deg, config.origin.alt_m)
    t0 = time.monotonic()
    obstacle_map = load_map(ns.map or default_map_path(), config.buildings, origin)
    users = read_users(ns.users, obstacle_map.origin)
    result = plan_mission(obstacle_map, users, config)
    if result.plan is None:
        print(f'uav-planner plan: {result.status}: {result.message}', file=sys.stderr)
        return 1
    result.plan.write_json(ns.out)
    if ns.figure:
        from .viz import plot_plan
        plot_plan(result.plan, obstacle_map, result.areas, ns.figure)
    print(plan_summary(result.plan))
    print(f'origin {obstacle_map.origin.lat_deg:.6f}, {obstacle_map.origin.lon_deg:.6f}; '
          f'wrote {ns.out} in {time.monotonic() - t0:.1f} s')
    return 0 if result.plan.feasible else 3


def _cmd_scenario(ns) -> int:
    import yaml

    from .core.scenario import random_users, roof_station_xy
    from .core.users_io import write_users_csv
    config = load_config(ns.config)
    obstacle_map = load_map(ns.map or default_map_path(), config.buildings)
    users = random_users(obstacle_map, ns.n_users, ns.seed)
    write_users_csv(ns.users_out, users)
    x, y = roof_station_xy(obstacle_map)
    with open(ns.config_out, 'w', encoding='utf-8') as out:
        yaml.safe_dump({'station': {'x_m': round(x, 3), 'y_m': round(y, 3)},
                        'planner': {'seed': ns.seed}}, out)
    print(f'wrote {len(users)} users to {ns.users_out} and the station to {ns.config_out}')
    return 0


def main(argv=None) -> int:
    """Run the ``uav-planner`` command."""
    parser = argparse.ArgumentParser(prog='uav-planner', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('plan', help='plan a mission from a map and a users file (no ROS)')
    _add_plan_args(p)
    s = sub.add_parser('scenario', help='seeded users on open ground and a station on a roof')
    s.add_argument('--map', help='map file; default: embedded Helsinki extract')
    s.add_argument('--config', help='YAML config (for the building height rules)')
    s.add_argument('--n-users', type=int, default=12)
    s.add_argument('--seed', type=int, default=0)
    s.add_argument('--users-out', required=True, help='users CSV to write')
    s.add_argument('--config-out', required=True, help='YAML config with the station to write')
    sub.add_parser('vehicle', help='a MAVSDK vehicle that receives missions (see --help)',
                   add_help=False)
    d = sub.add_parser('demo', help='the whole pipeline through ROS on the embedded map')
    d.add_argument('--out-dir', default='out/demo')
    d.add_argument('--n-users', type=int, default=12)
    d.add_argument('--seed', type=int, default=0)
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ['vehicle']:
        from .mavlink.sim_vehicle import main as vehicle_main
        return vehicle_main(argv[1:])
    ns = parser.parse_args(argv)
    try:
        if ns.command == 'plan':
            return _cmd_plan(ns)
        if ns.command == 'scenario':
            return _cmd_scenario(ns)
        from .demo import run_demo
        return run_demo(ns.out_dir, ns.n_users, ns.seed)
    except PlannerError as err:
        print(f'uav-planner {ns.command}: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
