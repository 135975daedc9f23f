"""
Benchmark: exact service regions (core.regions) against the Algorithm 3 grid.

Scene: synthetic_downtown() (3150 cuboids, 2 km x 2 km, up to 250 m), 14 seeded users on open
ground (core.scenario.random_users), UAV at 260 m (the paper's altitude), default LinkConfig().
Prints a table of median figures (and the max where it matters) and checks the issue's
targets: exact region median under 20 ms per user; Algorithm 3's grid at 1 m over the whole
area for 14 users under 5 s, obtained by rasterizing the exact regions. Exits 0 either way.

Run from the repo root, on the source tree:

    PYTHONPATH=ros2_ws/src/uav_priority_planner:$PYTHONPATH python bench/bench_regions.py
"""

import argparse
import math
import statistics
import time
from typing import List

import numpy as np
from timing import median_time

from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.link import d_max_m
from uav_priority_planner.core.regions import rasterize, service_region
from uav_priority_planner.core.scenario import random_users
from uav_priority_planner.core.service_area import service_area_grid
from uav_priority_planner.core.synthetic import synthetic_downtown

#: Target: median exact region per user [s].
TARGET_REGION_S = 0.020
#: Target: 1 m grid over the whole area, all users [s].
TARGET_WHOLE_AREA_S = 5.0


def bbox_grid(x: float, y: float, r: float, spacing_m: float) -> tuple:
    """
    Return the grid around a disk as service_area_grid builds it.

    Parameters
    ----------
    x, y
        Disk centre [m].
    r
        Disk radius [m].
    spacing_m
        Grid spacing [m].

    Returns
    -------
    tuple
        (grid_min_xy_m (2,) [m], shape (M_x, M_y)).

    """
    lo = np.floor((np.array([x, y]) - r) / spacing_m) * spacing_m
    hi = np.ceil((np.array([x, y]) + r) / spacing_m) * spacing_m
    return lo, tuple(int(v) for v in np.round((hi - lo) / spacing_m).astype(int) + 1)


def main(argv: List[str] = None) -> int:
    """
    Run the benchmark and print its table.

    Parameters
    ----------
    argv
        Command-line arguments (None: sys.argv).

    Returns
    -------
    int
        0.

    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--users', type=int, default=14, help='number of users')
    parser.add_argument('--seed', type=int, default=1, help='seed of random_users')
    parser.add_argument('--altitude', type=float, default=260.0, help='UAV altitude [m]')
    parser.add_argument('--repeats', type=int, default=5, help='runs per timing (median)')
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    om = synthetic_downtown()
    cub = om.cuboids
    users = random_users(om, args.users, args.seed)
    link = LinkConfig()
    d_max = [float(d_max_m(u.w, link)) for u in users]
    build_s = time.perf_counter() - t0
    print(f'scene: {len(cub)} cuboids, {len(users)} users (seed {args.seed}), '
          f'altitude {args.altitude:g} m, built in {build_s:.2f} s')

    # First call builds and caches the footprints' STRtree: timed on its own.
    t0 = time.perf_counter()
    service_region(users[0], d_max[0], args.altitude, cub)
    index_s = time.perf_counter() - t0

    region_s, regions = [], []
    for u, d in zip(users, d_max):
        s, reg = median_time(lambda: service_region(u, d, args.altitude, cub), args.repeats)
        region_s.append(s)
        regions.append(reg)

    grids = [bbox_grid(u.x_m, u.y_m, reg.radius_m, 1.0) for u, reg in zip(users, regions)]
    bbox_nodes = sum(math.prod(g[1]) for g in grids)

    def raster_bbox():
        return [rasterize(reg, lo, 1.0, shape) for reg, (lo, shape) in zip(regions, grids)]

    bbox_s, masks = median_time(raster_bbox, args.repeats)
    valid_bbox = sum(int(m.sum()) for m in masks)
    del masks

    xmin, ymin, xmax, ymax = om.bounds_xy_m()
    whole_lo = np.floor(np.array([xmin, ymin]))
    whole_shape = tuple(int(v) for v in np.ceil(np.array([xmax, ymax]) - whole_lo) + 1)

    def raster_whole():
        return sum(int(rasterize(reg, whole_lo, 1.0, whole_shape).sum()) for reg in regions)

    whole_s, valid_whole = median_time(raster_whole, max(1, args.repeats // 2))

    # Algorithm 3 as the planner runs it: LoS per node (LosIndex), 5 m. Warm the LoS index
    # (and its compiled kernel) first.
    t0 = time.perf_counter()
    los = LosIndex(cub)
    los.blocked(users[0].position() + [0, 0, 1.0], users[0].position() + [50.0, 0, 100.0])
    los_s = time.perf_counter() - t0
    alg3_s, alg3 = [], []
    for u in users:
        s, area = median_time(lambda: service_area_grid(u, link, args.altitude, 5.0, los,
                                                        method='paper'), 1)
        alg3_s.append(s)
        alg3.append(area)
    differ = 0
    nodes5 = 0
    for reg, area in zip(regions, alg3):
        if area.mask.size:
            mask = rasterize(reg, area.grid_min_xy_m, 5.0, area.mask.shape)
            differ += int((mask != area.mask).sum())
            nodes5 += area.mask.size
    # One user's Algorithm 3 grid at 1 m, for the per-node cost at the finer spacing.
    alg3_1m_s, area1 = median_time(lambda: service_area_grid(users[0], link, args.altitude, 1.0,
                                                             los, method='paper'), 1)
    mask1 = rasterize(regions[0], area1.grid_min_xy_m, 1.0, area1.mask.shape)
    differ1 = int((mask1 != area1.mask).sum())

    rows = [
        ('STRtree over footprints (once per map)', f'{index_s * 1e3:9.1f} ms', ''),
        ('exact region per user: median', f'{statistics.median(region_s) * 1e3:9.2f} ms',
         f'target < {TARGET_REGION_S * 1e3:.0f} ms'),
        ('exact region per user: max', f'{max(region_s) * 1e3:9.2f} ms', ''),
        ('rasterize all users at 1 m, disk boxes', f'{bbox_s * 1e3:9.1f} ms',
         f'{bbox_nodes / 1e6:.2f} M nodes, {valid_bbox / 1e6:.2f} M valid'),
        ('rasterize all users at 1 m, whole area', f'{whole_s * 1e3:9.1f} ms',
         f'{len(users)} x {whole_shape[0]} x {whole_shape[1]} nodes, target '
         f'< {TARGET_WHOLE_AREA_S:.0f} s'),
        ('LosIndex build + first query', f'{los_s * 1e3:9.1f} ms', 'includes JIT, if any'),
        ('literal Algorithm 3 grid at 5 m, all users', f'{sum(alg3_s) * 1e3:9.1f} ms',
         f'{nodes5 / 1e6:.3f} M nodes; median {statistics.median(alg3_s) * 1e3:.1f} ms/user'),
        ('  nodes where it differs from rasterize', f'{differ:9d}', 'at 5 m, all users'),
        (f'literal Algorithm 3 at 1 m, user {users[0].user_id}', f'{alg3_1m_s * 1e3:9.1f} ms',
         f'{area1.mask.size / 1e6:.3f} M nodes, {differ1} differ from rasterize'),
        ('  same via exact region + rasterize', f'{(region_s[0] + bbox_s / len(users)) * 1e3:9.1f}'
         ' ms', 'region + mean rasterize time'),
    ]
    width = max(len(r[0]) for r in rows)
    print(f'{"what":{width}s}  {"time (median)":>13s}  notes')
    print('-' * (width + 2 + 13 + 2 + 40))
    for name, value, note in rows:
        print(f'{name:{width}s}  {value:>13s}  {note}')
    ok_region = statistics.median(region_s) < TARGET_REGION_S
    ok_whole = whole_s < TARGET_WHOLE_AREA_S
    print(f'targets: region median {"met" if ok_region else "MISSED"}, '
          f'whole area at 1 m {"met" if ok_whole else "MISSED"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
