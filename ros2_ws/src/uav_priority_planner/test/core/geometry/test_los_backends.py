"""The numba and STRtree LoS backends give identical answers, including on adversarial cases."""

import concurrent.futures
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from test_los import box, CASES

from uav_priority_planner.core.config import BuildingsConfig
from uav_priority_planner.core.constants import LOS_TOLERANCE_M
from uav_priority_planner.core.errors import InvalidInputError, MapLoadError
from uav_priority_planner.core.geometry import los_kernel
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.geometry.los_kernel import build_grid
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.synthetic import synthetic_downtown


def both(cuboids, tolerance_m=LOS_TOLERANCE_M):
    """Return the (numba, strtree) indexes of a scene."""
    return (LosIndex(cuboids, tolerance_m, backend='numba'),
            LosIndex(cuboids, tolerance_m, backend='strtree'))


def assert_same(indexes, a, b):
    """Assert both backends agree on the segments a_i b_i, both ways; return the answers."""
    fast, ref = indexes
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    expected = ref.blocked(a, b)
    got = fast.blocked(a, b)
    bad = np.flatnonzero(got != expected)
    assert bad.size == 0, (f'{bad.size} of {len(got)} differ, e.g. {a[bad[:3]].tolist()} -> '
                           f'{b[bad[:3]].tolist()}: numba {got[bad[:3]]}')
    back = fast.blocked(b, a)
    bad = np.flatnonzero(back != ref.blocked(b, a))
    assert bad.size == 0, f'{bad.size} reversed segments differ, e.g. {a[bad[:3]].tolist()}'
    return expected


def corners_3d(cuboids, tolerance_m=0.0):
    """Return every cuboid's eight corners, optionally inflated, (n, 8, 3)."""
    grown = CuboidSet(cuboids.center_xy_m, cuboids.length_m + 2 * tolerance_m,
                      cuboids.width_m + 2 * tolerance_m, cuboids.yaw_rad, cuboids.base_m,
                      cuboids.top_m, cuboids.building_ids)
    xy = grown.corners_xy()
    lo = np.repeat((cuboids.base_m - tolerance_m)[:, None], 4, axis=1)
    hi = np.repeat((cuboids.top_m + tolerance_m)[:, None], 4, axis=1)
    return np.concatenate([np.dstack([xy, lo]), np.dstack([xy, hi])], axis=1)


@pytest.fixture(scope='module')
def downtown():
    """Return the synthetic downtown's cuboids and both its indexes."""
    cub = synthetic_downtown().cuboids
    return cub, both(cub)


def test_hand_cases_of_test_los():
    idx = both(box(-5, -5, 5, 5, 20))
    a = np.array([c[0] for c in CASES], dtype=float)
    b = np.array([c[1] for c in CASES], dtype=float)
    assert assert_same(idx, a, b).tolist() == [c[2] for c in CASES]
    assert idx[0].blocked(b, a).tolist() == [c[2] for c in CASES]


def test_default_backend_is_numba_and_bad_arguments_raise():
    cub = box(-5, -5, 5, 5, 20)
    assert LosIndex(cub).backend == 'numba'
    assert LosIndex(cub).grid is not None
    assert LosIndex(cub, backend='strtree').grid is None
    with pytest.raises(InvalidInputError):
        LosIndex(cub, backend='embree')
    for tol in (-1e-6, math.inf, math.nan):
        with pytest.raises(InvalidInputError):
            LosIndex(cub, tolerance_m=tol)
    fast = LosIndex(cub)
    with pytest.raises(InvalidInputError):
        fast.blocked([[0, 0, math.inf]], [[1, 1, 1]])
    with pytest.raises(InvalidInputError):
        fast.blocked([[0, 0]], [[1, 1]])
    # A single point broadcasts against many, and an empty batch gives an empty answer.
    assert fast.blocked([0, 0, 5], [[10, 0, 5], [0, 0, 50], [0, 0, 5]]).tolist() == [
        True, True, True]
    assert fast.blocked(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


def test_obstacle_containing_is_the_same_for_both():
    for idx in both(box(-5, -5, 5, 5, 20)):
        assert idx.obstacle_containing([0, 0, 10]) == '0'
        assert idx.obstacle_containing([0, 0, 20]) is None
        assert idx.obstacle_containing([6, 0, 0]) is None


def test_random_segments_on_synthetic_downtown(downtown):
    cub, idx = downtown
    rng = np.random.default_rng(2024)
    n = 7000

    def xy(k):
        return rng.uniform(-1100.0, 1100.0, (k, 2))

    # UAV plane (above every roof) to the ground.
    uav = np.column_stack([xy(n), np.full(n, cub.top_m.max() + 10.0)])
    ground = np.column_stack([xy(n), np.zeros(n)])
    plane = assert_same(idx, uav, ground)
    # Ground to ground, at a user's height, and a random short hop at z = 0.
    m = n // 2
    g1 = np.column_stack([xy(m), np.full(m, 1.5)])
    g2 = np.column_stack([xy(m), np.full(m, 1.5)])
    hop = np.column_stack([rng.uniform(-40.0, 40.0, (m, 2)), np.zeros(m)])
    assert_same(idx, g1, g2)
    assert_same(idx, ground[:m], ground[:m] + hop)
    # Random 3D segments, long and short.
    a = np.column_stack([xy(n), rng.uniform(0.0, 300.0, n)])
    b = np.column_stack([xy(n), rng.uniform(0.0, 300.0, n)])
    assert_same(idx, a, b)
    assert_same(idx, a, a + rng.normal(0.0, 30.0, (n, 3)))
    assert 0.5 < plane.mean() < 0.99


def test_other_tolerances_agree(downtown):
    cub, _ = downtown
    rng = np.random.default_rng(5)
    n = 3000
    a = np.column_stack([rng.uniform(-1000.0, 1000.0, (n, 2)), np.full(n, 260.0)])
    b = np.column_stack([rng.uniform(-1000.0, 1000.0, (n, 2)), np.zeros(n)])
    for tol in (0.0, 0.25, 3.0):
        assert_same(both(cub, tol), a, b)


def test_random_segments_on_the_helsinki_map():
    try:
        cub = load_map(default_map_path(), BuildingsConfig()).cuboids
    except MapLoadError as err:
        pytest.skip(str(err))
    rng = np.random.default_rng(3)
    n = 4000
    lo, hi = cub.center_xy_m.min(axis=0) - 50.0, cub.center_xy_m.max(axis=0) + 50.0
    a = np.column_stack([rng.uniform(lo, hi, (n, 2)), np.full(n, cub.top_m.max() + 10.0)])
    b = np.column_stack([rng.uniform(lo, hi, (n, 2)), rng.uniform(0.0, 3.0, n)])
    assert_same(both(cub), a, b)


def _grid_lines(grid, k=None):
    """Return the x and y coordinates of the grid's cell edges (every one, or k of each)."""
    xs = grid.origin_xy_m[0] + np.arange(grid.nx + 1) * grid.cell_m
    ys = grid.origin_xy_m[1] + np.arange(grid.ny + 1) * grid.cell_m
    if k is not None:
        xs = xs[np.linspace(0, grid.nx, k).astype(int)]
        ys = ys[np.linspace(0, grid.ny, k).astype(int)]
    return xs, ys


def _along_grid_lines(grid, heights):
    """Segments exactly on cell edges: along rows and columns, and through cell corners."""
    xs, ys = _grid_lines(grid, 40)
    x_lo, x_hi = grid.origin_xy_m[0] - 5.0, xs[-1] + 5.0
    y_lo, y_hi = grid.origin_xy_m[1] - 5.0, ys[-1] + 5.0
    a, b = [], []
    for z in heights:
        for x in xs:
            a.append((x, y_lo, z))
            b.append((x, y_hi, z))
        for y in ys:
            a.append((x_lo, y, z))
            b.append((x_hi, y, z))
        # Diagonals through cell corners (a DDA may jump from cell to diagonal cell there).
        for i in range(len(xs) - 4):
            a.append((xs[i], ys[i], z))
            b.append((xs[i + 3], ys[i + 3], z + 1.0))
            a.append((xs[i], ys[i + 3], z))
            b.append((xs[i + 3], ys[i], z))
        # Short segments ending exactly on an edge, and zero-length ones on a corner.
        for x, y in zip(xs, ys):
            a.append((x - 0.3 * grid.cell_m, y + 0.1, z))
            b.append((x, y + 0.1, z))
            a.append((x, y, z))
            b.append((x, y, z))
    return np.array(a), np.array(b)


def test_segments_along_numba_grid_edges(downtown):
    cub, idx = downtown
    a, b = _along_grid_lines(idx[0].grid, [0.0, 1.5, 12.0, 40.0, 120.0])
    blocked = assert_same(idx, a, b)
    assert 0.2 < blocked.mean() < 1.0


def test_fine_grid_cuboids_larger_than_many_cells():
    # Cells of 1 m: every cuboid covers hundreds of cells. Axis-aligned faces on integer
    # coordinates, and cell edges forced onto them by the grid's origin.
    cub = CuboidSet([[0.0, 0.0], [30.0, 0.5], [15.0, 40.0], [-20.0, 30.0]],
                    [40.0, 10.0, 60.0, 7.0], [20.0, 9.0, 4.0, 7.0], [0.0, 0.0, 0.0, 0.6],
                    [0.0, 0.0, 5.0, 0.0], [30.0, 45.0, 10.0, 80.0])
    for cell_m in (1.0, 0.37, 250.0):
        idx = both(cub)
        fast = idx[0]
        fast.grid = build_grid(fast._bounds, fast._zlo, fast._zhi, cell_m=cell_m)
        assert fast.grid.cell_m == cell_m
        a, b = _along_grid_lines(fast.grid, [0.0, 5.0, 10.0, 29.5, 30.0, 45.0])
        assert_same(idx, a, b)
        corners = corners_3d(cub).reshape(-1, 3)
        inflated = corners_3d(cub, LOS_TOLERANCE_M).reshape(-1, 3)
        rng = np.random.default_rng(int(cell_m * 100))
        far = rng.uniform(-80.0, 80.0, (corners.shape[0], 3)) * [1, 1, 0.5] + [0, 0, 40]
        assert_same(idx, corners, far)
        assert_same(idx, inflated, far)
        assert_same(idx, corners, corners[::-1])


def test_inflated_faces_exactly_on_cell_edges():
    # Boxes placed so that their inflated faces (what the exact test sees) fall exactly on
    # the numba grid's cell edges, and segments run along those edges, touching the faces.
    # Which cell a face and a segment fall in is then down to the last bit.
    tol = LOS_TOLERANCE_M
    anchor = box(-200, -200, -190, -190, 10)      # leftmost and lowest: fixes the origin
    grid = LosIndex(anchor).grid
    c = anchor.center_xy_m[0]
    probe = build_grid(np.array([[c[0] - 5.0 - tol, c[1] - 5.0 - tol, c[0] + 5.0 + tol,
                                  c[1] + 5.0 + tol]]), np.array([-tol]),
                       np.array([10.0 + tol]), cell_m=1.0)
    assert np.array_equal(probe.origin_xy_m, grid.origin_xy_m)
    ox, oy = probe.origin_xy_m
    ks = np.arange(150, 350, 2)
    size = 1.5
    half = size / 2.0 + tol
    # Box k: its inflated west face on x = ox + k (rows of boxes stepping north), and box k'
    # of a second row with its inflated south face on y = oy + k.
    x_edge = ox + ks * 1.0
    y_edge = oy + ks * 1.0
    west = np.column_stack([x_edge + half, oy + ks * 1.0 - 100.0])
    south = np.column_stack([ox + ks * 1.0 - 100.0, y_edge + half])
    n = ks.size
    cub = CuboidSet(np.concatenate([anchor.center_xy_m, west, south]),
                    np.concatenate([[10.0], np.full(2 * n, size)]),
                    np.concatenate([[10.0], np.full(2 * n, size)]), np.zeros(2 * n + 1),
                    np.zeros(2 * n + 1), np.concatenate([[10.0], np.full(2 * n, 30.0)]))
    idx = both(cub)
    fast = idx[0]
    fast.grid = build_grid(fast._bounds, fast._zlo, fast._zhi, cell_m=1.0)
    assert np.array_equal(fast.grid.origin_xy_m, probe.origin_xy_m)
    a, b = [], []
    for z in (0.0, 15.0, 30.0 + tol):
        # Along each west face, north and south; then along each south face, east and west.
        a.append(np.column_stack([x_edge, west[:, 1] - 3.0, np.full(n, z)]))
        b.append(np.column_stack([x_edge, west[:, 1] + 3.0, np.full(n, z + 1e-3)]))
        a.append(np.column_stack([south[:, 0] + 3.0, y_edge, np.full(n, z)]))
        b.append(np.column_stack([south[:, 0] - 3.0, y_edge, np.full(n, z)]))
        # Ending exactly on the face, coming from the west / the south.
        a.append(np.column_stack([x_edge - 2.0, west[:, 1], np.full(n, z)]))
        b.append(np.column_stack([x_edge, west[:, 1], np.full(n, z)]))
        a.append(np.column_stack([south[:, 0], y_edge - 2.0, np.full(n, z)]))
        b.append(np.column_stack([south[:, 0], y_edge, np.full(n, z)]))
    a = np.concatenate(a)
    b = np.concatenate(b)
    blocked = assert_same(idx, a, b)
    assert blocked.mean() > 0.5


def test_through_cuboid_corners(downtown):
    cub, idx = downtown
    pick = np.arange(0, len(cub), 7)
    c3 = corners_3d(cub)[pick]
    ci = corners_3d(cub, LOS_TOLERANCE_M)[pick]
    # Each segment runs from one corner through the opposite corner of the same face and
    # beyond; corner to corner across the box; and the same on the inflated boxes.
    a, b = [], []
    for cs in (c3, ci):
        for i, j in ((0, 2), (1, 3), (4, 6), (5, 7), (0, 6), (1, 7), (0, 4), (3, 5)):
            d = cs[:, j] - cs[:, i]
            a += [cs[:, i] - 0.5 * d, cs[:, i]]
            b += [cs[:, j] + 0.5 * d, cs[:, j]]
        # Horizontal segments through one vertical edge, tangent to the box.
        out = cs[:, 0] - cs[:, 2]
        side = np.stack([-out[:, 1], out[:, 0], np.zeros(len(out))], axis=1)
        mid = cs[:, 0] + [0, 0, 1.0]
        a.append(mid - side)
        b.append(mid + side)
    assert_same(idx, np.concatenate(a), np.concatenate(b))


def test_axis_parallel_vertical_and_endpoints_on_faces(downtown):
    cub, idx = downtown
    pick = np.arange(0, len(cub), 5)
    sub = CuboidSet(cub.center_xy_m[pick], cub.length_m[pick], cub.width_m[pick],
                    cub.yaw_rad[pick], cub.base_m[pick], cub.top_m[pick])
    c3 = corners_3d(sub)
    mid_edge = (c3[:, 0] + c3[:, 1]) / 2.0      # middle of a vertical wall's bottom
    top = sub.top_m[:, None]
    centre = np.column_stack([sub.center_xy_m, sub.top_m])
    n = len(pick)
    up = np.array([0.0, 0.0, 1.0])
    a = np.concatenate([
        mid_edge, mid_edge + [0.0, 0.0, 3.0],          # vertical on a wall, full and short
        centre, centre,                                 # from a roof point: up, sideways
        mid_edge + [0.0, 0.0, 2.0],                     # from a wall point outwards
        np.column_stack([mid_edge[:, :2], top[:, 0]]),  # roof edge, horizontal along x
        mid_edge + [0.0, 0.0, 2.0],                     # zero length on a wall
        centre,                                         # zero length on a roof
    ])
    b = np.concatenate([
        mid_edge + 300.0 * up, mid_edge + [0.0, 0.0, 7.0],
        centre + 200.0 * up, centre + [60.0, 0.0, 0.0],
        mid_edge + [13.0, -50.0, 20.0],
        np.column_stack([mid_edge[:, :2], top[:, 0]]) + [80.0, 0.0, 0.0],
        mid_edge + [0.0, 0.0, 2.0],
        centre,
    ])
    blocked = assert_same(idx, a, b)
    assert blocked[:2 * n].all()            # on a wall is touching
    assert blocked[-2 * n:].all()           # a point on a wall or a roof touches
    # Axis-parallel lines across the whole map at many offsets and heights.
    rng = np.random.default_rng(9)
    k = 3000
    off = rng.uniform(-1000.0, 1000.0, k)
    z = rng.choice([0.0, 1.5, 4.0, 20.0, 35.0, 100.0, 250.0], k)
    span = np.full(k, 1050.0)
    along_x = (np.column_stack([-span, off, z]), np.column_stack([span, off, z]))
    along_y = (np.column_stack([off, -span, z]), np.column_stack([off, span, z]))
    vertical = (np.column_stack([off, off[::-1], np.zeros(k)]),
                np.column_stack([off, off[::-1], np.full(k, 300.0)]))
    for seg in (along_x, along_y, vertical):
        assert_same(idx, *seg)


def test_degenerate_and_out_of_grid_segments(downtown):
    cub, idx = downtown
    rng = np.random.default_rng(4)
    n = 2000
    p = np.column_stack([rng.uniform(-1000.0, 1000.0, (n, 2)), rng.uniform(0.0, 260.0, n)])
    assert_same(idx, p, p)                                            # zero length
    far = p + [5000.0, 0.0, 0.0]
    assert_same(idx, far, far + [0.0, 3000.0, 10.0])                  # outside the grid
    assert not idx[0].blocked(far, far + [0.0, 3000.0, 10.0]).any()
    assert_same(idx, p * [1, 1, 0] + [0, 0, 400.0], p * [1, 1, 0] + [0, 0, 300.0])  # above
    assert_same(idx, p * 100.0, -p * 100.0)                           # huge, across it
    assert_same(idx, p, p + rng.normal(0.0, 1e-9, (n, 3)))            # nano segments


def test_one_cuboid_and_empty_scenes():
    rng = np.random.default_rng(8)
    n = 3000
    a = rng.uniform(-30.0, 30.0, (n, 3)) + [0, 0, 30]
    b = rng.uniform(-30.0, 30.0, (n, 3)) + [0, 0, 30]
    for yaw in (0.0, 0.3, math.pi / 2):
        one = both(box(-5, -2, 5, 2, 20, yaw=yaw))
        blocked = assert_same(one, a, b)
        assert 0.05 < blocked.mean() < 0.95
        assert_same(one, *_along_grid_lines(one[0].grid, [0.0, 10.0, 20.0]))
    for idx in both(CuboidSet.empty()):
        assert not idx.blocked(a, b).any()
        assert idx.obstacle_containing([0, 0, 0]) is None


def test_concurrent_callers_get_the_same_answers(downtown):
    cub, idx = downtown
    rng = np.random.default_rng(12)
    n = 30000
    a = np.column_stack([rng.uniform(-1000.0, 1000.0, (n, 2)), np.full(n, 260.0)])
    b = np.column_stack([rng.uniform(-1000.0, 1000.0, (n, 2)), np.zeros(n)])
    expected = idx[0].blocked(a, b)
    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        futures = [pool.submit(idx[0].blocked, a, b) for _ in range(8)]
        futures += [pool.submit(idx[0].blocked, a[:100], b[:100]) for _ in range(8)]
        results = [f.result() for f in futures]
    for got in results:
        assert np.array_equal(got, expected[:got.size])
    assert np.array_equal(expected[:2000], idx[1].blocked(a[:2000], b[:2000]))


#: Run in a fresh interpreter: use both kernels, print their cache hits and misses.
_CACHE_PROBE = """
import numpy as np
from uav_priority_planner.core.geometry import los_kernel
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.obstacles import CuboidSet
idx = LosIndex(CuboidSet([[0, 0]], [10], [10], [0], [0], [20]))
idx.blocked([[-10, 0, 5]], [[10, 0, 5]])
idx.blocked(np.zeros((5000, 3)), np.ones((5000, 3)))
for f in (los_kernel._blocked_range, los_kernel._blocked_parallel):
    print(sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))
"""


def test_kernels_are_exact_parallel_and_cached_for_later_processes():
    for kernel in (los_kernel._blocked_range, los_kernel._blocked_parallel):
        assert not kernel.targetoptions.get('fastmath')
        assert type(kernel._cache).__name__ == 'FunctionCache'
    assert los_kernel._blocked_parallel.targetoptions.get('parallel')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    for run in range(2):   # the first run compiles if no process did before; the second loads
        done = subprocess.run([sys.executable, '-c', _CACHE_PROBE], env=env, check=True,
                              capture_output=True, text=True, timeout=120)
    hits_misses = [tuple(int(v) for v in line.split()) for line in done.stdout.split('\n')
                   if line.strip()]
    assert hits_misses == [(1, 0), (1, 0)], done.stdout + done.stderr
