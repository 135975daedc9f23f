"""
Benchmark the map side at city scale (issue 15): a synthetic city and a tiled extract.

Two maps of about ``--buildings`` (50,000) buildings: the synthetic city
(``core.city.city_layout``, seed ``--seed``) and the Abu Dhabi extract of ``../shared/data``
tiled to that size (``core.city.tile_buildings``: the smallest near-square grid of copies
with at least that many buildings; skipped, with the reason, if the extract is absent). For
each, in one process, one run each (no repeats: the figures are what one import costs):

- making the buildings: the city's layout, or the extract's import (``load_map``: read,
  project, its own cover) and the copies;
- the cuboid cover (``CuboidSet.from_buildings``, default tolerances) and the exact convex
  prisms (``PrismSet.from_buildings``), times and counts; their sum with the buildings' time
  is "map import + cover", against the issue's 60 s;
- ``LosIndex`` on the prisms (build, then the first ``blocked`` call: loading the kernel);
- ``--users`` (1000) users on open ground, seeded: outside every cuboid footprint by 3 m and
  ``--margin`` (50 m) inside the map's bounding box, priorities uniform in (0, 1], as
  ``core.scenario.random_users`` places them but with one STRtree query per batch instead
  of a union of all footprints grown by 3 m (``--random-users``: that function itself, about
  40 s at 50,000 buildings);
- the exact service region (``core.regions.service_region`` on the prisms, d_max from the
  default ``LinkConfig`` and the user's priority) of every user at each of ``--altitudes``
  (60 and 120 m), against the issue's 60 s for all users; the first call builds the
  footprint index and is counted;
- the planner's grid (``core.service_area.service_area_grid``, method 'region', spacing
  ``--grid-spacing`` (5 m, ``PlannerConfig.grid_spacing_m``)) at the first altitude for the
  first ``--grid-users`` (all by default) users, extrapolated to all users if fewer;
- the process's peak resident memory so far (``resource.getrusage``: ``ru_maxrss``), against
  the issue's 8 GiB.

It prints the command line, the load average and the CPU count first. Run from the repository
root (the source tree is used, not the installed package)::

    . scripts/env.sh && python bench/bench_city.py [--buildings 50000] [--users 1000]

Figures depend on the machine and its load; nothing here asserts a time.
"""

import argparse
import math
import os
import pathlib
import resource
import shlex
import statistics
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'ros2_ws' / 'src' / 'uav_priority_planner'
sys.path.insert(0, str(PACKAGE))
sys.path.insert(0, str(PACKAGE / 'test'))

from city_data import ABU_DHABI_MISSING, abu_dhabi_path  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from uav_priority_planner.core.city import city_layout, tile_buildings  # noqa: E402
from uav_priority_planner.core.config import BuildingsConfig, LinkConfig  # noqa: E402
from uav_priority_planner.core.geometry.los import LosIndex  # noqa: E402
from uav_priority_planner.core.link import d_max_m  # noqa: E402
from uav_priority_planner.core.maps import load_map  # noqa: E402
from uav_priority_planner.core.obstacles import CuboidSet, ObstacleMap, PrismSet  # noqa: E402
from uav_priority_planner.core.regions import service_region  # noqa: E402
from uav_priority_planner.core.scenario import CLEARANCE_M, random_users  # noqa: E402
from uav_priority_planner.core.service_area import service_area_grid  # noqa: E402
from uav_priority_planner.core.synthetic import WEST_BAY_ORIGIN  # noqa: E402
from uav_priority_planner.core.users import GroundUser  # noqa: E402

#: The issue's targets: map import + cover [s], service regions of all users [s], memory [GiB].
TARGET_IMPORT_S = 60.0
TARGET_REGIONS_S = 60.0
TARGET_MEMORY_GIB = 8.0


def peak_gib() -> float:
    """Return the process's peak resident memory so far [GiB] (ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2.0 ** 20


def verdict(value: float, target: float) -> str:
    """Return 'met' or 'NOT met' for a figure that must stay below its target."""
    return 'met' if value < target else 'NOT met'


def open_ground_users(obstacle_map, n_users, seed, margin_m):
    """
    Place users uniformly on open ground, as ``core.scenario.random_users`` does, in batches.

    Parameters
    ----------
    obstacle_map
        The map.
    n_users
        Number of users.
    seed
        Random seed.
    margin_m
        Keep users this far inside the map's bounding box [m].

    Returns
    -------
    list of GroundUser
        Farther than ``CLEARANCE_M`` from every cuboid footprint, priorities in (0, 1].

    """
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = obstacle_map.bounds_xy_m()
    tree = shapely.STRtree(obstacle_map.cuboids.footprints())
    users = []
    while len(users) < n_users:
        xy = rng.uniform([xmin + margin_m, ymin + margin_m], [xmax - margin_m, ymax - margin_m],
                         (2 * n_users, 2))
        w = 1.0 - rng.random(2 * n_users)
        near, _ = tree.query(shapely.points(xy), predicate='dwithin', distance=CLEARANCE_M)
        free = np.ones(len(xy), dtype=bool)
        free[near] = False
        for (x, y), wi in zip(xy[free], w[free]):
            if len(users) < n_users:
                users.append(GroundUser(f'u{len(users) + 1:04d}', float(x), float(y), 0.0,
                                        float(wi)))
    return users


def timed(fn):
    """Return (wall time of one call of ``fn`` [s], its result)."""
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def bench_map(title, buildings, build_s, build_what, origin, args, seed):
    """
    Cover one map's buildings, make its prisms, and time the service regions on it.

    Parameters
    ----------
    title
        Title of the map.
    buildings
        Its buildings.
    build_s
        Time it took to make them [s].
    build_what
        What that time was spent on (printed).
    origin
        Geodetic origin of the map frame.
    args
        The parsed command line.
    seed
        Random seed of the users.

    Returns
    -------
    dict
        The map's figures: import_s, regions_s (per altitude), peak_gib.

    """
    print(f'\n== {title}: {len(buildings):,} buildings ==')
    print(f'{build_what}: {build_s:.2f} s')
    cover_s, cuboids = timed(lambda: CuboidSet.from_buildings(buildings))
    per = len(cuboids) / len(buildings)
    print(f'cover (cuboids):      {cover_s:7.2f} s, {len(cuboids):,} cuboids ({per:.2f} per '
          'building)')
    prisms_s, prisms = timed(lambda: PrismSet.from_buildings(buildings, cuboids))
    print(f'exact prisms:         {prisms_s:7.2f} s, {len(prisms):,} convex pieces, '
          f'{prisms.fallbacks} fallbacks')
    import_s = build_s + cover_s + prisms_s
    print(f'map import + cover:   {import_s:7.2f} s (buildings + cover + prisms; target < '
          f'{TARGET_IMPORT_S:g} s: {verdict(import_s, TARGET_IMPORT_S)})')
    m = ObstacleMap(origin, cuboids, title, tuple(buildings), exact_prisms=prisms)
    xmin, ymin, xmax, ymax = m.bounds_xy_m()
    area = (xmax - xmin) * (ymax - ymin) / 1e6
    tops = m.cuboids.top_m
    print(f'extent {xmax - xmin:,.0f} m x {ymax - ymin:,.0f} m ({area:.1f} km^2, '
          f'{len(buildings) / area:.0f} buildings/km^2); heights median '
          f'{float(np.median([b.top_m for b in buildings])):.1f} m, tallest {tops.max():.1f} m')

    los_s, los = timed(lambda: LosIndex(prisms))
    first_s, _ = timed(lambda: los.blocked(np.array([[xmin, ymin, 200.0]]),
                                           np.array([[xmax, ymax, 1.0]])))
    print(f'LosIndex build:       {los_s:7.2f} s (first blocked() call {first_s:.2f} s)')

    if args.random_users:
        users_s, users = timed(lambda: random_users(m, args.users, seed, args.margin))
        how = 'core.scenario.random_users'
    else:
        users_s, users = timed(lambda: open_ground_users(m, args.users, seed, args.margin))
        how = 'batched STRtree sampler'
    print(f'{len(users)} users on open ground: {users_s:.2f} s ({how})')

    link = LinkConfig()
    d_max = [float(d_max_m(u.w, link)) for u in users]
    regions_s = {}
    for alt in args.altitudes:
        def run(alt=alt):
            return [service_region(u, d, alt, prisms) for u, d in zip(users, d_max)]
        regions_s[alt], regions = timed(run)
        served = sum(not r.empty for r in regions)
        area = statistics.median(r.area_m2 for r in regions)
        print(f'service regions at {alt:g} m: {regions_s[alt]:7.2f} s for {len(users)} users '
              f'({1e3 * regions_s[alt] / len(users):.1f} ms each; {served} non-empty, median '
              f'area {area:,.0f} m^2; target < {TARGET_REGIONS_S:g} s: '
              f'{verdict(regions_s[alt], TARGET_REGIONS_S)})')
    total = sum(regions_s.values())
    print(f'service regions, all altitudes: {total:.2f} s')

    grid_users = users if args.grid_users is None else users[:args.grid_users]
    alt = args.altitudes[0]
    grid_s, grids = timed(lambda: [service_area_grid(u, link, alt, args.grid_spacing, los)
                                   for u in grid_users])
    nodes = sum(int(g.mask.sum()) for g in grids)
    if len(grid_users) == len(users):
        print(f'planner grids (service_area_grid, region, {args.grid_spacing:g} m) at '
              f'{alt:g} m: {grid_s:.2f} s for all {len(users)} users ({nodes:,} valid nodes)')
    else:
        print(f'planner grids (service_area_grid, region, {args.grid_spacing:g} m) at '
              f'{alt:g} m: {grid_s:.2f} s for {len(grid_users)} users, about '
              f'{grid_s * len(users) / len(grid_users):.1f} s for all {len(users)} '
              '(extrapolated)')
    peak = peak_gib()
    print(f'peak memory so far:   {peak:.2f} GiB (target < {TARGET_MEMORY_GIB:g} GiB: '
          f'{verdict(peak, TARGET_MEMORY_GIB)})')
    return {'import_s': import_s, 'regions_s': regions_s, 'peak_gib': peak}


def main(argv=None):
    """
    Run the benchmark and print its figures; return the exit code (0).

    Parameters
    ----------
    argv
        Command-line arguments (None: sys.argv).

    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--buildings', type=int, default=50_000,
                        help='buildings of the synthetic city and of the tiled extract')
    parser.add_argument('--users', type=int, default=1000)
    parser.add_argument('--altitudes', type=float, nargs='+', default=[60.0, 120.0],
                        help='UAV altitudes of the service regions [m]')
    parser.add_argument('--grid-users', type=int, default=None,
                        help='users of the planner-grid timing (default: all)')
    parser.add_argument('--grid-spacing', type=float, default=5.0, help='grid spacing [m]')
    parser.add_argument('--margin', type=float, default=50.0,
                        help="users' margin inside the map's bounding box [m]")
    parser.add_argument('--random-users', action='store_true',
                        help='place the users with core.scenario.random_users')
    parser.add_argument('--no-tiled', action='store_true', help='skip the tiled extract')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    print('command: ' + ' '.join(shlex.quote(a) for a in [sys.executable, *sys.argv]))
    load = ', '.join(f'{v:.2f}' for v in os.getloadavg())
    print(f'load average (1, 5, 15 min): {load}; {os.cpu_count()} CPUs')

    figures = {}
    build_s, layout = timed(lambda: city_layout(args.buildings, args.seed))
    figures['synthetic city'] = bench_map(
        f'synthetic city (seed {args.seed})', layout.buildings, build_s,
        f'city layout (grid, lots, footprints, heights; {layout.towers} towers, '
        f'{len(layout.plazas_xy_m)} plazas of {len(layout.plazas_xy_m) + len(layout.blocks_xy_m)}'
        f' blocks)', WEST_BAY_ORIGIN, args, args.seed)
    del layout

    path = abu_dhabi_path()
    if args.no_tiled:
        print('\nAbu Dhabi tiled: skipped (--no-tiled)')
    elif path is None:
        print(f'\nAbu Dhabi tiled: skipped: {ABU_DHABI_MISSING}')
    else:
        load_s, extract = timed(lambda: load_map(path, BuildingsConfig()))
        copies = math.ceil(args.buildings / len(extract.buildings))
        nx = math.ceil(math.sqrt(copies))
        ny = math.ceil(copies / nx)
        tile_s, tiled = timed(lambda: tile_buildings(extract.buildings, nx, ny))
        figures['Abu Dhabi tiled'] = bench_map(
            f'Abu Dhabi extract tiled {nx} x {ny}', tiled, load_s + tile_s,
            f'import of the extract ({len(extract.buildings):,} buildings, its own cover '
            f'included) {load_s:.2f} s + {nx * ny} copies {tile_s:.2f} s', extract.origin,
            args, args.seed + 1)

    print('\n== targets (issue 15) ==')
    for name, f in figures.items():
        regions = ', '.join(f'{alt:g} m {s:.1f} s ({verdict(s, TARGET_REGIONS_S)})'
                            for alt, s in f['regions_s'].items())
        print(f'{name}: map import + cover {f["import_s"]:.1f} s '
              f'({verdict(f["import_s"], TARGET_IMPORT_S)}); service regions of all users: '
              f'{regions}')
    peak = peak_gib()
    print(f'peak memory of the whole run: {peak:.2f} GiB ({verdict(peak, TARGET_MEMORY_GIB)})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
