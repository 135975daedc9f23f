"""
Benchmark planar transit paths: our visibility graph against extremitypathfinder and pyvisgraph.

On the Abu Dhabi downtown map (``../shared/data/abudhabi_downtown_osm.geojson``, skipped if
absent) and the synthetic downtown (``core.synthetic.synthetic_downtown()``, 3150 cuboids),
at flight levels h = 40, 60, 90, 120 m with a clearance of 5 m: the obstacles are the cuboids
with top > h - 5 m, their footprints grown by 5 m + 0.01 m on every side (same centre and
yaw). For each level it prints, for ``PlanarVisibility``: polygons, graph corners and edges,
the build time and the all-pairs ``distances`` time for ``--points`` random free points
(medians of ``--repeat`` runs).

Then the same for the libraries, on the same polygons, if installed
(``bash scripts/bench_deps.sh`` installs them into ``.bench/transit``, which this script
puts last on its path; they are not project dependencies). Both need
disjoint simple polygons, so they get the shapely union of the grown rectangles: its parts'
exterior rings (a courtyard, a hole of the union, becomes solid: the random points are drawn
outside every filled part, where this changes no path). extremitypathfinder gets the rings
as holes of a bounding rectangle 50 m larger than the map; pyvisgraph gets them as polygons,
with its ``angle2`` replaced by a copy that clamps the cosine into [-1, 1] before ``acos``
(the original raises "math domain error" on the union's nearly collinear vertices). All pairs
is one query per unordered pair (extremitypathfinder: ``find_shortest_path``; pyvisgraph:
``shortest_path``, which adds the two points' sight lines for that query only: after
``update`` with all the points it would miss the direct line between two of them). Each
library build and each all-pairs run stops after ``--budget`` seconds; the time is then
extrapolated (linearly in the points done for pyvisgraph's build and for the queries; for
extremitypathfinder's build, which cannot be interrupted and runs in a child process, from
its largest completed level on the same map as t ~ vertices^2, the growth of the number of
vertex pairs) and marked so. The last column is the largest relative difference of path
length from ours over ``--pairs`` random pairs (run first, within or beyond the budget).

Run from the repository root (the source tree is used, not the installed package)::

    . scripts/env.sh && python bench/bench_transit.py [--points 50] [--repeat 3] [--budget 60]

Figures depend on the machine and its load: only ratios measured in the same run mean much.
"""

import argparse
import math
import multiprocessing
import pathlib
import queue
import statistics
import sys
import time

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
import shapely
from timing import median_time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'ros2_ws' / 'src' / 'uav_priority_planner'))
sys.path.append(str(REPO / '.bench' / 'transit'))     # scripts/bench_deps.sh

from uav_priority_planner.core.config import BuildingsConfig  # noqa: E402
from uav_priority_planner.core.constants import TRANSIT_MARGIN_M  # noqa: E402
from uav_priority_planner.core.errors import MapLoadError  # noqa: E402
from uav_priority_planner.core.geometry.visibility import PlanarVisibility  # noqa: E402
from uav_priority_planner.core.maps import load_map  # noqa: E402
from uav_priority_planner.core.obstacles import CuboidSet  # noqa: E402
from uav_priority_planner.core.optimize.travel import TransitTravel  # noqa: E402
from uav_priority_planner.core.synthetic import synthetic_downtown  # noqa: E402
from uav_priority_planner.core.transit import grown_corners  # noqa: E402

#: The Abu Dhabi map, beside the repository.
ABU_DHABI = REPO.parent / 'shared' / 'data' / 'abudhabi_downtown_osm.geojson'
#: Flight levels [m] and clearance [m] (the footprints grow by it + TRANSIT_MARGIN_M).
LEVELS_M = (40.0, 60.0, 90.0, 120.0)
#: The levels of the travel-model timing: service at the first, transit up to the ceiling.
TRAVEL_LEVELS_M = (60.0, 90.0, 120.0)
CLEARANCE_M = 5.0
#: Margin of extremitypathfinder's boundary rectangle around the map [m].
BOUNDARY_MARGIN_M = 50.0
#: Random points keep at least this distance from every obstacle [m].
POINT_MARGIN_M = 0.05


def union_rings(polygons):
    """
    Return the exterior rings of the union's parts, clockwise, and the filled union.

    Parameters
    ----------
    polygons : (k, 4, 2) float
        The grown footprints.

    Returns
    -------
    rings : list of (n, 2) float
        One ring per part, without the closing vertex.
    filled
        The union with its holes filled (a shapely geometry).
    holes : int
        Holes (courtyards) filled.

    """
    union = shapely.union_all(shapely.polygons(polygons))
    parts = list(getattr(union, 'geoms', [union]))
    rings, filled, holes = [], [], 0
    for part in parts:
        part = shapely.orient_polygons(shapely.remove_repeated_points(part), exterior_cw=True)
        holes += len(part.interiors)
        rings.append(np.asarray(part.exterior.coords)[:-1])
        filled.append(shapely.Polygon(part.exterior))
    return rings, shapely.union_all(filled), holes


def free_points(filled, bounds, n, seed):
    """Return n random points of the map's bounds at least POINT_MARGIN_M from the obstacles."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = bounds
    shapely.prepare(filled)
    out = np.zeros((0, 2))
    while len(out) < n:
        cand = np.column_stack([rng.uniform(x0, x1, 4 * n), rng.uniform(y0, y1, 4 * n)])
        ok = shapely.distance(filled, shapely.points(cand)) > POINT_MARGIN_M
        out = np.vstack([out, cand[ok]])
    return out[:n]


def polyline_length(xy):
    """Return the length of a polyline given as (j, 2) coordinates."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0


def rel_diff(lengths, ours, pairs):
    """Return the largest relative difference of the library lengths from ours, and failures."""
    diffs, failed = [], 0
    for (i, j), length in zip(pairs, lengths):
        if length is None or not math.isfinite(length):
            failed += 1
        else:
            diffs.append(abs(length - ours[i, j]) / ours[i, j])
    return (max(diffs) if diffs else math.nan), failed


def _clamped_angle2(point_a, point_b, point_c):
    """Return pyvisgraph's ``angle2`` with the cosine clamped into [-1, 1] before acos."""
    from pyvisgraph.visible_vertices import T, T2
    a = (point_c.x - point_b.x)**2 + (point_c.y - point_b.y)**2
    b = (point_c.x - point_a.x)**2 + (point_c.y - point_a.y)**2
    c = (point_b.x - point_a.x)**2 + (point_b.y - point_a.y)**2
    cos_value = (a + c - b) / (2 * math.sqrt(a) * math.sqrt(c))
    return math.acos(min(1.0, max(-1.0, int(cos_value * T) / T2)))


def run_pyvisgraph(rings, points, pairs, n_check, budget_s):
    """
    Build pyvisgraph's graph and run the pair queries, each within the budget.

    Returns
    -------
    dict
        build_s, build_extrapolated, edges, query_s, query_extrapolated (None if not run),
        lengths of the first n_check pairs.

    """
    import pyvisgraph
    from pyvisgraph import visible_vertices as vv
    from pyvisgraph.graph import Edge
    vv.angle2 = _clamped_angle2
    vg = pyvisgraph.VisGraph()
    start = time.perf_counter()
    vg.graph = pyvisgraph.Graph([[pyvisgraph.Point(*p) for p in ring] for ring in rings])
    vg.visgraph = pyvisgraph.Graph([])
    verts = vg.graph.get_points()
    done = 0
    for done, p1 in enumerate(verts, start=1):   # what VisGraph.build(workers=1) does
        for p2 in vv.visible_vertices(p1, vg.graph, scan='half'):
            vg.visgraph.add_edge(Edge(p1, p2))
        if time.perf_counter() - start > budget_s:
            break
    elapsed = time.perf_counter() - start
    out = {'build_s': elapsed * len(verts) / max(done, 1),
           'build_extrapolated': done < len(verts), 'edges': len(vg.visgraph.get_edges()),
           'query_s': None, 'query_extrapolated': False, 'lengths': []}
    if done < len(verts):
        return out
    pts = [pyvisgraph.Point(*p) for p in points]
    start = time.perf_counter()
    k = 0
    for k, (i, j) in enumerate(pairs, start=1):
        length = polyline_length([(p.x, p.y) for p in vg.shortest_path(pts[i], pts[j])])
        if k <= n_check:
            out['lengths'].append(length)
        if k >= n_check and time.perf_counter() - start > budget_s:
            break
    elapsed = time.perf_counter() - start
    out['query_s'] = elapsed * len(pairs) / k
    out['query_extrapolated'] = k < len(pairs)
    return out


def _epf_worker(boundary, rings, points, pairs, n_check, budget_s, results):
    """Child process: build extremitypathfinder's environment, then run the pair queries."""
    from extremitypathfinder import PolygonEnvironment
    env = PolygonEnvironment()
    start = time.perf_counter()
    env.store(boundary, rings)
    results.put(('build', time.perf_counter() - start, len(env.all_extremities),
                 env.graph.number_of_edges()))
    lengths = []
    start = time.perf_counter()
    k = 0
    for k, (i, j) in enumerate(pairs, start=1):
        try:
            _, length = env.find_shortest_path(tuple(points[i]), tuple(points[j]))
        except ValueError:
            length = None
        if k <= n_check:
            lengths.append(length)
        if k >= n_check and time.perf_counter() - start > budget_s:
            break
    results.put(('queries', time.perf_counter() - start, k, lengths))


def run_extremitypathfinder(rings, bounds, points, pairs, n_check, budget_s):
    """
    Build extremitypathfinder's environment in a child process and run the pair queries.

    The build is stopped (the child killed) after budget_s.

    Returns
    -------
    dict
        build_s (None if stopped), extremities, edges, query_s, query_extrapolated, lengths.

    """
    x0, y0, x1, y1 = bounds
    m = BOUNDARY_MARGIN_M
    boundary = np.array([[x0 - m, y0 - m], [x1 + m, y0 - m], [x1 + m, y1 + m],
                         [x0 - m, y1 + m]])
    ctx = multiprocessing.get_context('fork')
    results = ctx.Queue()
    child = ctx.Process(target=_epf_worker,
                        args=(boundary, rings, points, pairs, n_check, budget_s, results))
    child.start()
    out = {'build_s': None, 'extremities': None, 'edges': None, 'query_s': None,
           'query_extrapolated': False, 'lengths': []}
    try:
        _, out['build_s'], out['extremities'], out['edges'] = results.get(timeout=budget_s)
    except queue.Empty:
        child.kill()
        child.join()
        return out
    _, elapsed, k, out['lengths'] = results.get(timeout=budget_s + 600.0)
    child.join()
    out['query_s'] = elapsed * len(pairs) / k
    out['query_extrapolated'] = k < len(pairs)
    return out


def _available(module):
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def bench_map(name, obstacle_map, args):
    """
    Time ours and the libraries on every flight level of one map; print the tables.

    Parameters
    ----------
    name
        Title of the map.
    obstacle_map
        The map.
    args
        The parsed command line.

    """
    cuboids = obstacle_map.cuboids
    corners = grown_corners(cuboids, np.arange(len(cuboids)), CLEARANCE_M)
    bounds = obstacle_map.bounds_xy_m()
    print(f'\n== {name}: {len(cuboids)} cuboids; levels {", ".join(f"{h:.0f}" for h in LEVELS_M)}'
          f' m; obstacles: top > h - {CLEARANCE_M:g} m, footprints grown by '
          f'{CLEARANCE_M:g} + {TRANSIT_MARGIN_M:g} m; {args.points} random free points')
    n_pairs = args.points * (args.points - 1) // 2
    rows, lib_rows = {}, {}
    epf_done = []   # (vertices, build_s) of the completed extremitypathfinder builds
    # Highest (smallest) level first: a stopped build extrapolates from the completed ones.
    for h in sorted(LEVELS_M, reverse=True):
        lib_rows[h] = []
        polys = corners[cuboids.top_m > h - CLEARANCE_M]
        rings, filled, holes = union_rings(polys)
        points = free_points(filled, bounds, args.points, args.seed)
        build_s, pv = median_time(lambda polys=polys: PlanarVisibility(polys), args.repeat)
        dist_s, dist = median_time(lambda pv=pv, points=points: pv.distances(points),
                                   args.repeat)
        unreachable = int(np.isinf(dist).sum())
        rows[h] = (f'{h:5.0f} {len(polys):9d} {len(pv.corners_xy):8d} {pv.n_edges:8d} '
                   f'{build_s:10.4f} {dist_s:12.4f} {unreachable:12d}')
        rng = np.random.default_rng(args.seed + int(h))
        i, j = np.triu_indices(args.points, 1)
        order = rng.permutation(len(i))
        pairs = list(zip(i[order].tolist(), j[order].tolist()))
        n_check = min(args.pairs, len(pairs))
        n_verts = sum(len(r) for r in rings)
        header = (f'{h:5.0f} {len(rings):6d} {n_verts:8d} {holes:6d}')
        if args.libraries and _available('extremitypathfinder'):
            res = run_extremitypathfinder(rings, bounds, points, pairs, n_check, args.budget)
            if res['build_s'] is None:
                n2, t2 = epf_done[-1] if epf_done else (None, None)
                est = (f'{t2 * (n_verts / n2) ** 2:.0f}x  (stopped after {args.budget:g} s; '
                       f'extrapolated as t ~ vertices^2 from the {n2}-vertex level; '
                       'queries not run)' if n2 else
                       f'> {args.budget:g}  (stopped; queries not run)')
                lib_rows[h].append(f'{header}  {"extremitypathfinder":20s} {"-":>8s} '
                                   f'{est}')
            else:
                epf_done.append((n_verts, res['build_s']))
                lib_rows[h].append(_lib_row(header, 'extremitypathfinder', res['edges'],
                                            res['build_s'], False, res, dist, pairs))
        elif args.libraries:
            lib_rows[h].append(f'{header}  extremitypathfinder: not installed '
                               '(bash scripts/bench_deps.sh)')
        if args.libraries and _available('pyvisgraph'):
            res = run_pyvisgraph(rings, points, pairs, n_check, args.budget)
            lib_rows[h].append(_lib_row(header, 'pyvisgraph', res['edges'], res['build_s'],
                                        res['build_extrapolated'], res, dist, pairs))
        elif args.libraries:
            lib_rows[h].append(f'{header}  pyvisgraph: not installed '
                               '(bash scripts/bench_deps.sh)')
    print(f'\nPlanarVisibility (median of {args.repeat}; all pairs = distances() on the '
          f'{args.points} x {args.points} matrix)')
    print(f'{"level":>5s} {"polygons":>9s} {"corners":>8s} {"edges":>8s} {"build [s]":>10s} '
          f'{"all pairs [s]":>12s} {"inf entries":>12s}')
    for h in LEVELS_M:
        print(rows[h])
    travel_matrix(obstacle_map, bounds, corners, args)
    if args.libraries:
        print(f'\nLibraries on the union of the same polygons (parts, their exterior vertices, '
              f'holes filled); all pairs = {n_pairs} queries; budget {args.budget:g} s per '
              f'run, "x" = extrapolated; max rel. diff = vs ours on {args.pairs} random pairs '
              f'(failed queries in brackets)')
        print(f'{"level":>5s} {"parts":>6s} {"vertices":>8s} {"holes":>6s}  {"library":20s} '
              f'{"edges":>8s} {"build [s]":>10s} {"all pairs [s]":>14s} {"max rel. diff":>14s}')
        for h in LEVELS_M:
            for row in lib_rows[h]:
                print(row)


def travel_matrix(obstacle_map, bounds, corners, args) -> None:
    """
    Print the time of the planner's travel model over three levels: build and 50 x 50 matrix.

    ``TransitTravel`` at levels 60, 90 and 120 m (service at 60 m, legs may climb), the
    points free at 60 m: the matrix every optimizer asks for.
    """
    cuboids = obstacle_map.cuboids
    _, filled, _ = union_rings(corners[cuboids.top_m > TRAVEL_LEVELS_M[0] - CLEARANCE_M])
    xy = free_points(filled, bounds, args.points, args.seed)
    points = np.column_stack([xy, np.full(len(xy), TRAVEL_LEVELS_M[0])])
    builds, firsts = [], []
    for _ in range(args.repeat):      # a fresh model each time: its leg cache starts empty
        start = time.perf_counter()
        travel = TransitTravel(cuboids, TRAVEL_LEVELS_M, 5.0, 5.0, CLEARANCE_M)
        built = time.perf_counter()
        matrix = travel.matrix_m(points)
        builds.append(built - start)
        firsts.append(time.perf_counter() - built)
    build_s, matrix_s = statistics.median(builds), statistics.median(firsts)
    again_s, _ = median_time(lambda: travel.matrix_m(points), args.repeat)
    climbs = int(np.sum(matrix > travel.graphs[0].distances(xy) + 1e-9))
    print(f'\nTransitTravel, levels {"/".join(f"{h:g}" for h in TRAVEL_LEVELS_M)} m, '
          f'{args.points} points at {TRAVEL_LEVELS_M[0]:g} m (median of {args.repeat}): build '
          f'{build_s:.3f} s, all-pairs matrix_m {matrix_s:.3f} s (asked again: {again_s:.3f} s, '
          f'from its leg cache); {climbs} of '
          f'{matrix.size} legs are longer than at 60 m alone (cannot be: must be 0), '
          f'{int(np.sum(matrix < travel.graphs[0].distances(xy) - 1e-9))} shorter (over a block)')


def _lib_row(header, name, edges, build_s, build_x, res, dist, pairs):
    """Format one library row."""
    build = f'{build_s:.3f}{"x" if build_x else ""}'
    if res['query_s'] is None:
        return (f'{header}  {name:20s} {"-":>8s} {build:>10s}  (build stopped after the '
                'budget: queries not run)')
    query = f'{res["query_s"]:.3f}{"x" if res["query_extrapolated"] else ""}'
    worst, failed = rel_diff(res['lengths'], dist, pairs[:len(res['lengths'])])
    return (f'{header}  {name:20s} {edges:8d} {build:>10s} {query:>14s} '
            f'{worst:14.2e}{f" ({failed})" if failed else ""}')


def brute_force_distance(polygons: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """
    Return the shortest path a -> b among ``polygons`` by the full visibility graph.

    Every corner and both ends are nodes; an edge joins two nodes whose segment does not
    cross any polygon's interior by more than 1e-7 m, decided by shapely (no tangent rule,
    no grid): independent of ``PlanarVisibility``. scipy's Dijkstra on that graph.
    """
    polys = [shapely.Polygon(p) for p in polygons]
    interiors = shapely.union_all(polys)
    nodes = np.vstack([a[None, :], b[None, :], polygons.reshape(-1, 2)])
    n = len(nodes)
    rows, cols, weights = [], [], []
    for i in range(n):
        for j in range(i + 1, n):
            seg = shapely.LineString([nodes[i], nodes[j]])
            if seg.length == 0.0:
                continue
            if shapely.intersection(seg, interiors).length - shapely.intersection(
                    seg, interiors.boundary).length > 1e-7:
                continue
            rows.append(i)
            cols.append(j)
            weights.append(seg.length)
    graph = csr_matrix((weights, (rows, cols)), shape=(n, n))
    return float(dijkstra(graph, directed=False, indices=0)[1])


def optimality(scenes: int, seed: int) -> None:
    """Print the largest relative difference from the brute force on small random scenes."""
    rng = np.random.default_rng(seed)
    worst, compared, unreachable = 0.0, 0, 0
    for _ in range(scenes):
        k = int(rng.integers(2, 7))
        cub = CuboidSet(rng.uniform(-60, 60, (k, 2)), rng.uniform(5, 30, k),
                        rng.uniform(5, 30, k), rng.uniform(-np.pi, np.pi, k), np.zeros(k),
                        np.full(k, 100.0))
        polygons = grown_corners(cub, np.arange(k), CLEARANCE_M)
        graph = PlanarVisibility(polygons)
        ends = rng.uniform(-90, 90, (2, 2))
        if graph.blocked_xy(ends).any():
            continue
        ours = float(graph.distances(ends[:1], ends[1:])[0, 0])
        ref = brute_force_distance(polygons, ends[0], ends[1])
        if not (np.isfinite(ours) and np.isfinite(ref)):
            unreachable += int(np.isfinite(ours) != np.isfinite(ref))
            continue
        worst = max(worst, abs(ours - ref) / ref)
        compared += 1
    print(f'\n== path optimality: {compared} random scenes of 2-6 grown boxes (seed {seed}): '
          f'largest relative difference from the brute-force visibility graph of all corners '
          f'(shapely edges, scipy Dijkstra) {worst:.2e} (target <= 1e-6); '
          f'{unreachable} reachability disagreements')


def main(argv=None):
    """
    Run the benchmark and print its tables; return the exit code (0).

    Parameters
    ----------
    argv
        Command-line arguments (None: sys.argv).

    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--points', type=int, default=50)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--pairs', type=int, default=20)
    parser.add_argument('--budget', type=float, default=60.0,
                        help='seconds per library build and per library all-pairs run')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--no-libraries', dest='libraries', action='store_false')
    parser.add_argument('--scenes', type=int, default=200,
                        help='small random scenes of the path-optimality check')
    args = parser.parse_args(argv)
    start = time.perf_counter()
    PlanarVisibility(np.array([[[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]]))
    print(f'numba kernels compiled or loaded from the cache in '
          f'{time.perf_counter() - start:.2f} s')
    if ABU_DHABI.is_file():
        try:
            bench_map(f'Abu Dhabi downtown ({ABU_DHABI.name})',
                      load_map(ABU_DHABI, BuildingsConfig(), None), args)
        except MapLoadError as err:
            print(f'\nAbu Dhabi map skipped: {err}')
    else:
        print(f'\nAbu Dhabi map skipped: {ABU_DHABI} not found')
    bench_map('synthetic downtown (synthetic_downtown())', synthetic_downtown(), args)
    optimality(args.scenes, args.seed)
    return 0


if __name__ == '__main__':
    sys.exit(main())
