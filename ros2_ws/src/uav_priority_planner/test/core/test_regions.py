"""Exact service regions: hand shadows, brute force against LosIndex, rasterization, entry."""

import math

from hypothesis import example, given, settings, strategies as st
import numpy as np
import pytest
import shapely

from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.link import d_max_m
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.regions import (
    disk_polygon, DISK_SAGITTA_M, first_entry, RASTER_EPS_M, rasterize, service_region,
    service_region_stack, ServiceRegion)
from uav_priority_planner.core.scenario import random_users
from uav_priority_planner.core.service_area import service_area_grid
from uav_priority_planner.core.synthetic import synthetic_downtown
from uav_priority_planner.core.users import GroundUser

LINK = LinkConfig()
#: Brute-force samples per scene.
N_SAMPLES = 20_000
#: Brute force and region may disagree only this close to the region boundary [m].
BAND_M = 0.05
#: The rasterized region and Algorithm 3's grid may disagree only this close to it [m]:
#: LosIndex inflates the cuboids by LOS_TOLERANCE_M (a shadow edge moves by at most that
#: times the scale factor r / distance, < 1e-4 m here) and the disk polygon is inscribed
#: (DISK_SAGITTA_M = 1e-4 m).
GRID_BAND_M = 1e-3
#: Disagreement counts of the brute-force comparisons, by scene (printed at the end).
COUNTS = {}


def cuboids(*boxes) -> CuboidSet:
    """Return cuboids from (x0, y0, x1, y1, top[, base[, yaw]]) axis-aligned boxes."""
    rows = [tuple(b) + (0.0, 0.0)[len(b) - 5:] for b in boxes]
    return CuboidSet([[(r[0] + r[2]) / 2, (r[1] + r[3]) / 2] for r in rows],
                     [r[2] - r[0] for r in rows], [r[3] - r[1] for r in rows],
                     [r[6] for r in rows], [r[5] for r in rows], [r[4] for r in rows])


def ray_wedge(r: float, slope_lo: float, slope_hi: float, x_from: float) -> shapely.Polygon:
    """Return {x >= x_from, slope_lo x <= y <= slope_hi x}, cut well beyond radius r."""
    far = 4.0 * r
    return shapely.Polygon([(x_from, slope_lo * x_from), (far, slope_lo * far),
                            (far, slope_hi * far), (x_from, slope_hi * x_from)])


def sym_diff_ratio(a, b, ref) -> float:
    return a.symmetric_difference(b).area / ref.area


def hand_disk(r: float, cx: float = 0.0, cy: float = 0.0) -> shapely.Polygon:
    return shapely.Point(cx, cy).buffer(r, quad_segs=2048)


# --- (a) one box, by hand ------------------------------------------------------------------

def test_one_box_next_to_the_user_matches_the_hand_shadow():
    # User at the origin; box x in [10, 20], |y| <= 5, 40 m tall; UAV at 80 m: the segment is
    # at or below 40 m over its first half, so X is blocked iff the 2D segment [0, X / 2] meets
    # the footprint: x >= 20 and |y| <= x / 2.
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    d = d_max_m(0.5, LINK)
    reg = service_region(user, d, 80.0, cuboids((10, -5, 20, 5, 40)))
    r = math.sqrt(d ** 2 - 80.0 ** 2)
    assert reg.radius_m == pytest.approx(r, rel=1e-12) and reg.reason is None
    assert reg.user_id == 'u' and reg.altitude_m == 80.0 and reg.d_max_m == d
    disk = hand_disk(r)
    expected = disk.difference(ray_wedge(r, -0.5, 0.5, 20.0))
    assert sym_diff_ratio(reg.polygon, expected, disk) < 1e-6
    assert reg.area_m2 == pytest.approx(expected.area, rel=1e-6)
    assert disk.area - reg.area_m2 > 1000.0      # the shadow is real


def test_box_reaching_the_plane_casts_the_cone_of_its_footprint():
    # Top 300 m >= UAV plane 80 m: k -> 1, the shadow starts at the footprint itself.
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    d = d_max_m(0.5, LINK)
    reg = service_region(user, d, 80.0, cuboids((10, -5, 20, 5, 300)))
    disk = hand_disk(reg.radius_m)
    expected = disk.difference(ray_wedge(reg.radius_m, -0.5, 0.5, 10.0))
    assert sym_diff_ratio(reg.polygon, expected, disk) < 1e-6


def test_raised_box_casts_a_finite_slab_shadow():
    # Base 20 m, top 40 m, UAV at 80 m: blocked part of the segment s in [1/4, 1/2], so the
    # shadow is the hull of F scaled by k_top = 2 and by k_base = 4 (a hexagon).
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    d = d_max_m(0.5, LINK)
    cub = cuboids((10, -5, 20, 5, 40, 20))
    reg = service_region(user, d, 80.0, cub)
    disk = hand_disk(reg.radius_m)
    hexagon = shapely.Polygon([(20, -10), (40, -20), (80, -20), (80, 20), (40, 20), (20, 10)])
    assert sym_diff_ratio(reg.polygon, disk.difference(hexagon), disk) < 1e-6
    # Check the hexagon against LoS itself: behind it (x = 85) the view is clear again.
    los = LosIndex(cub)
    probe = np.array([[30.0, 0.0, 80.0], [79.0, 19.0, 80.0], [85.0, 0.0, 80.0],
                      [15.0, 0.0, 80.0], [50.0, 26.0, 80.0]])
    assert los.blocked(probe, user.position()).tolist() == [True, True, False, False, False]
    # A box whose base is above the plane never blocks.
    high = service_region(user, d, 80.0, cuboids((10, -5, 20, 5, 140, 90)))
    assert sym_diff_ratio(high.polygon, disk, disk) < 1e-6


def test_user_under_a_raised_box_sees_out_past_its_scaled_footprint():
    # User at the centre of a canopy 5 m up (base 5, top 8), UAV at 50 m: blocked iff X is in
    # F scaled by k_base = 10 (the hull of F scaled by 50/8 and by 10 is the larger one).
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    d = d_max_m(0.5, LINK)
    reg = service_region(user, d, 50.0, cuboids((-4, -3, 4, 3, 8, 5)))
    disk = hand_disk(reg.radius_m)
    expected = disk.difference(shapely.box(-40, -30, 40, 30))
    assert sym_diff_ratio(reg.polygon, expected, disk) < 1e-6
    assert not reg.polygon.contains(shapely.Point(0, 0))


# --- (b) brute force -----------------------------------------------------------------------

def brute_force_disagreements(user: GroundUser, d_max: float, altitude_m: float,
                              cub: CuboidSet, los: LosIndex, seed: int) -> tuple:
    """
    Compare region membership with LosIndex + distance on N_SAMPLES random plane points.

    Returns
    -------
    tuple
        (region, number of disagreements, largest distance of one to the boundary [m]).

    """
    reg = service_region(user, d_max, altitude_m, cub)
    r = reg.radius_m if reg.radius_m > 0 else 100.0
    rng = np.random.default_rng(seed)
    rad = 1.02 * r * np.sqrt(rng.random(N_SAMPLES))      # a little beyond the disk too
    ang = 2.0 * np.pi * rng.random(N_SAMPLES)
    pts = np.column_stack([user.x_m + rad * np.cos(ang), user.y_m + rad * np.sin(ang),
                           np.full(N_SAMPLES, altitude_m)])
    u = user.position()
    served = np.linalg.norm(pts - u, axis=1) <= d_max
    served[served] = ~los.blocked(pts[served], u)
    inside = shapely.contains_xy(reg.polygon, pts[:, 0], pts[:, 1])
    bad = np.flatnonzero(inside != served)
    worst = 0.0
    if bad.size:
        worst = math.inf if reg.empty else float(
            shapely.distance(reg.polygon.boundary, shapely.points(pts[bad, :2])).max())
    return reg, int(bad.size), worst


def _check_brute(name, user, altitude_m, cub, los, seed):
    d = d_max_m(user.w, LINK)
    reg, n_bad, worst = brute_force_disagreements(user, d, altitude_m, cub, los, seed)
    COUNTS[name] = (n_bad, worst, reg.reason)
    if reg.reason is not None and 'within' in reg.reason:
        return reg          # refused by the wall clearance, on purpose: nothing to compare
    if reg.reason is None:      # a real test: some of the disk is shadowed, some is not
        assert 0.05 < reg.area_m2 / (math.pi * reg.radius_m ** 2) < 0.99, name
    assert worst < BAND_M, f'{name}: a disagreement {worst} m from the boundary'
    assert n_bad <= N_SAMPLES // 1000, f'{name}: {n_bad} disagreements'
    return reg


@pytest.fixture(scope='module')
def downtown():
    om = synthetic_downtown()
    return om, LosIndex(om.cuboids)


def _roof_user(om, los, lo_m, hi_m, uid):
    """Return a user 1 cm above the roof centre of the first cuboid with top in [lo, hi)."""
    c = om.cuboids
    for i in np.argsort(c.top_m):
        if lo_m <= c.top_m[i] < hi_m:
            p = np.array([*c.center_xy_m[i], c.top_m[i] + 0.01])
            if los.obstacle_containing(p) is None and not los.blocked(p, p + [0, 0, 1])[0]:
                return GroundUser(uid, p[0], p[1], p[2], 0.4)
    raise AssertionError('no roof found')


@pytest.mark.parametrize('altitude_m', [260.0, 120.0])
def test_brute_force_on_the_synthetic_downtown(downtown, altitude_m):
    om, los = downtown
    # At 120 m many towers reach above the plane (h >= z_u); roofs at 60-100 m and 200 m.
    users = random_users(om, 3, seed=11) + [_roof_user(om, los, 60.0, 100.0, 'roof'),
                                            _roof_user(om, los, 200.0, 250.0, 'tower')]
    shadowed = 0
    for k, user in enumerate(users):
        if user.z_m >= altitude_m:
            continue
        reg = _check_brute(f'downtown@{altitude_m:.0f}/{user.user_id}', user, altitude_m,
                           om.cuboids, los, seed=k)
        assert reg.reason is None
        shadowed += reg.area_m2 < 0.99 * math.pi * reg.radius_m ** 2
    assert shadowed >= 3


def random_scene(seed: int, altitude_m: float) -> tuple:
    """
    Return (cuboids, users) of a random scene around the origin.

    40 boxes with random yaw; a third reach above the plane; a quarter have a raised base
    (some above the user, some above the plane). Users: one on open ground, one 1 cm above a
    roof, one under a raised box.

    """
    rng = np.random.default_rng(seed)
    n = 40
    center = rng.uniform(-150, 150, (n, 2))
    length, width = rng.uniform(4, 40, n), rng.uniform(4, 40, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    top = np.where(rng.random(n) < 0.33, rng.uniform(altitude_m, 2.5 * altitude_m, n),
                   rng.uniform(5, altitude_m, n))
    base = np.where(rng.random(n) < 0.25, rng.uniform(0.0, 0.9, n) * top, 0.0)
    canopy = int(np.argmax(base))
    base[canopy], top[canopy] = 6.0, max(top[canopy], 12.0)
    cub = CuboidSet(center, length, width, yaw, base, top, tuple(f'b{i}' for i in range(n)))
    fp = shapely.union_all(cub.footprints()).buffer(2.0)
    while True:
        x, y = rng.uniform(-120, 120, 2)
        if not shapely.contains_xy(fp, x, y):
            break
    roof = int(np.argmin(np.where(base == 0.0, top, np.inf)))
    users = [GroundUser('ground', x, y, 0.0, 0.5),
             GroundUser('roof', *center[roof], top[roof] + 0.01, 0.5),
             GroundUser('canopy', *center[canopy], 0.0, 0.5)]
    return cub, users


@pytest.mark.parametrize('seed', range(6))
def test_brute_force_on_random_scenes(seed):
    altitude_m = 100.0
    cub, users = random_scene(seed, altitude_m)
    los = LosIndex(cub)
    for k, user in enumerate(users):
        reg = _check_brute(f'random{seed}/{user.user_id}', user, altitude_m, cub, los,
                           seed=100 * seed + k)
        if reg.reason is not None:
            # Only an enclosing box may make a roof or canopy user unserviceable.
            assert 'inside obstacle' in reg.reason or 'within' in reg.reason, reg.reason


@settings(max_examples=60, deadline=None, derandomize=True)
@given(box=st.tuples(st.floats(-30, 30), st.floats(-30, 30), st.floats(1, 30), st.floats(1, 30),
                     st.floats(-math.pi, math.pi), st.floats(0, 80), st.floats(1, 150)),
       user=st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(0, 40)),
       above=st.floats(5, 80), seed=st.integers(0, 2 ** 31))
@example(box=(0, 0, 10, 10, 0, 0, 30), user=(0, 0, 30.01), above=50, seed=0)   # on the roof
@example(box=(15, 0, 10, 10, 0, 0, 80), user=(0, 0, 0), above=80, seed=1)      # top = plane
@example(box=(15, 0, 10, 10, 0, 20, 20), user=(0, 0, 0), above=80, seed=2)     # base > user
@example(box=(0, 0, 10, 10, 0.3, 5, 10), user=(1, 1, 0), above=60, seed=3)     # canopy
@example(box=(15, 0, 10, 10, 0, 80, 10), user=(0, 0, 0), above=80, seed=4)     # base = plane
def test_one_random_box_against_brute_force(box, user, above, seed):
    cx, cy, length, width, yaw, base, rise = box
    cub = CuboidSet([[cx, cy]], [length], [width], [yaw], [base], [base + rise])
    u = GroundUser('u', *user, 0.5)
    alt = u.z_m + above
    d = 300.0
    reg = service_region(u, d, alt, cub)
    rng = np.random.default_rng(seed)
    r = math.sqrt(d ** 2 - above ** 2)
    rad = 1.02 * r * np.sqrt(rng.random(3000))
    ang = 2.0 * np.pi * rng.random(3000)
    pts = np.column_stack([u.x_m + rad * np.cos(ang), u.y_m + rad * np.sin(ang),
                           np.full(3000, alt)])
    served = np.linalg.norm(pts - u.position(), axis=1) <= d
    served[served] = ~LosIndex(cub).blocked(pts[served], u.position())
    if reg.reason is not None:
        assert reg.empty
        if 'inside' in reg.reason:
            assert not served.any()
        return
    inside = shapely.contains_xy(reg.polygon, pts[:, 0], pts[:, 1])
    bad = np.flatnonzero(inside != served)
    if bad.size:
        dist = shapely.distance(reg.polygon.boundary, shapely.points(pts[bad, :2]))
        assert dist.max() < BAND_M


def test_zz_print_brute_force_counts():
    # Runs after the comparisons above (file order); shown with pytest -s.
    if not COUNTS:
        pytest.skip('no brute-force comparison ran in this session')
    for name, (n_bad, worst, reason) in sorted(COUNTS.items()):
        print(f'{name:28s} disagreements {n_bad:3d} / {N_SAMPLES}, farthest from the '
              f'boundary {worst:.2e} m{"  (" + reason + ")" if reason else ""}')
    assert COUNTS


# --- (c) rasterization ---------------------------------------------------------------------

def _bbox_grid(user: GroundUser, r: float, spacing_m: float) -> tuple:
    lo = np.floor((np.array([user.x_m, user.y_m]) - r) / spacing_m) * spacing_m
    hi = np.ceil((np.array([user.x_m, user.y_m]) + r) / spacing_m) * spacing_m
    return lo, tuple(np.round((hi - lo) / spacing_m).astype(int) + 1)


def _nodes(lo, spacing_m, shape):
    gx = lo[0] + np.arange(shape[0]) * spacing_m
    gy = lo[1] + np.arange(shape[1]) * spacing_m
    return np.meshgrid(gx, gy, indexing='ij')


def _assert_raster_matches_contains(geom, lo, spacing_m, shape):
    mask = rasterize(geom, lo, spacing_m, shape)
    xx, yy = _nodes(lo, spacing_m, shape)
    ref = shapely.contains_xy(geom, xx, yy)
    bad = np.argwhere(mask != ref)
    if bad.size:
        pts = shapely.points(xx[tuple(bad.T)], yy[tuple(bad.T)])
        assert shapely.distance(geom.boundary, pts).max() < 1e-9
    return mask, len(bad)


def test_rasterize_equals_contains_xy_on_the_downtown(downtown):
    om, _ = downtown
    for user in random_users(om, 2, seed=4):
        reg = service_region(user, d_max_m(user.w, LINK), 260.0, om.cuboids)
        lo, shape = _bbox_grid(user, reg.radius_m, 1.0)
        mask, n_bad = _assert_raster_matches_contains(reg.polygon, lo, 1.0, shape)
        assert mask.sum() > 10_000 and n_bad <= 10
        # An offset, non-round grid too.
        _assert_raster_matches_contains(reg.polygon, lo + [0.3183, -0.2718], 0.7071,
                                        (shape[0] * 10 // 7, shape[1] * 10 // 7))


def test_rasterize_boundary_nodes_are_outside():
    # Lattice nodes exactly on the boundary (edges along and across scanlines, vertices).
    square = shapely.box(0.0, 0.0, 4.0, 4.0)
    mask = rasterize(square, [-1.0, -1.0], 1.0, (7, 7))
    expected = np.zeros((7, 7), dtype=bool)
    expected[2:5, 2:5] = True           # x, y in {1, 2, 3}
    assert np.array_equal(mask, expected)
    holed = shapely.Polygon([(0, 0), (6, 0), (6, 6), (0, 6)], [[(2, 2), (4, 2), (4, 4), (2, 4)]])
    mask = rasterize(holed, [0.0, 0.0], 1.0, (7, 7))
    xx, yy = _nodes([0.0, 0.0], 1.0, (7, 7))
    assert np.array_equal(mask, shapely.contains_xy(holed, xx, yy))
    assert mask[1, 1] and not mask[3, 3] and not mask[2, 3] and not mask[0, 3]
    # A triangle with a slanted edge through nodes, and a MultiPolygon.
    tri = shapely.Polygon([(0, 0), (10, 0), (0, 5)])
    multi = shapely.MultiPolygon([tri, shapely.box(20, 20, 23, 23)])
    mask = rasterize(multi, [0.0, 0.0], 1.0, (25, 25))
    xx, yy = _nodes([0.0, 0.0], 1.0, (25, 25))
    ref = shapely.contains_xy(multi, xx, yy)
    assert np.array_equal(mask, ref) and mask.sum() == 16 + 4
    assert not mask[2, 4] and mask[2, 3]     # (2, 4) lies on the edge x + 2 y = 10
    assert not rasterize(ServiceRegion('e', 1, 1, 0, shapely.Polygon(), 'x'), [0, 0], 1,
                         (3, 3)).any()


def test_rasterize_equals_algorithm3_grid_away_from_the_boundary(downtown):
    # The paper's S_u,i (service_area_grid, LoS per node) is the rasterization of the exact
    # region: they agree at every node except within GRID_BAND_M of the region boundary.
    om, los = downtown
    cases = [(u, 260.0, om.cuboids, los) for u in random_users(om, 2, seed=7)]
    cases.append((_roof_user(om, los, 60.0, 100.0, 'roof'), 120.0, om.cuboids, los))
    cub, users = random_scene(3, 100.0)
    cases += [(u, 100.0, cub, LosIndex(cub)) for u in users]
    compared = 0
    for user, alt, cub, index in cases:
        grid = service_area_grid(user, LINK, alt, 5.0, index)
        reg = service_region(user, grid.d_max_m, alt, cub)
        if reg.reason is not None:      # inside a box (the grid agrees) or at a wall
            assert reg.empty and ('inside' in reg.reason or 'within' in reg.reason)
            assert 'within' in reg.reason or grid.empty
            continue
        compared += 1
        mask = rasterize(reg, grid.grid_min_xy_m, 5.0, grid.mask.shape)
        bad = np.argwhere(mask != grid.mask)
        if bad.size:
            xy = grid.grid_min_xy_m + bad * 5.0
            dist = shapely.distance(reg.polygon.boundary, shapely.points(xy))
            assert dist.max() < GRID_BAND_M, (user.user_id, dist.max())
        assert grid.mask.sum() > 100
    assert compared >= 5


def test_rasterize_equals_algorithm3_grid_exactly_with_lattice_boundary_nodes():
    # The one-box scene puts nodes exactly on the shadow boundary (x = 20, y = +-x/2):
    # touching is blocked for both.
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    cub = cuboids((10, -5, 20, 5, 40))
    for spacing in (5.0, 1.0):
        grid = service_area_grid(user, LINK, 80.0, spacing, LosIndex(cub))
        reg = service_region(user, grid.d_max_m, 80.0, cub)
        mask = rasterize(reg, grid.grid_min_xy_m, spacing, grid.mask.shape)
        assert np.array_equal(mask, grid.mask)
        i, j = np.round((np.array([20.0, 10.0]) - grid.grid_min_xy_m) / spacing).astype(int)
        assert not mask[i, j] and not grid.mask[i, j]


# --- (d) the narrow gap --------------------------------------------------------------------

def test_narrow_gap_wedge_is_in_the_exact_region_but_not_on_a_5m_grid():
    # Two towers taller than the plane, x in [20, 40], with a 0.6 m gap centred at y = c.
    # Rays through the whole gap have slopes in ((c - 0.3) / 20, (c + 0.3) / 40): a wedge of
    # 5e-5 rad, which no node of a 5 m lattice falls in within the disk.
    c = 0.898
    cub = cuboids((20, c + 0.3, 40, c + 60, 300), (20, c - 60, 40, c - 0.3, 300))
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    alt = 100.0
    reg = service_region(user, d_max_m(0.5, LINK), alt, cub)
    m_lo, m_hi = (c - 0.3) / 20.0, (c + 0.3) / 40.0
    behind = ray_wedge(reg.radius_m, -2.5, 2.5, 40.0)
    wedge = ray_wedge(reg.radius_m, m_lo, m_hi, 40.0).intersection(
        disk_polygon((0, 0), reg.radius_m))
    seen = reg.polygon.intersection(behind)
    assert wedge.area > 2.0
    assert seen.symmetric_difference(wedge).area < 1e-6 * wedge.area
    # LosIndex agrees: the middle of the wedge at x = 300 is clear, just outside it is not.
    x = 300.0
    probe = np.array([[x, x * (m_lo + m_hi) / 2, alt], [x, x * m_lo - 1e-3, alt],
                      [x, x * m_hi + 1e-3, alt]])
    assert los_blocked(cub, probe, user).tolist() == [False, True, True]
    # Algorithm 3 at 5 m: no valid node behind the towers.
    grid = service_area_grid(user, LINK, alt, 5.0, LosIndex(cub))
    pts = grid.points_xyz_m
    assert not shapely.contains_xy(behind, pts[:, 0], pts[:, 1]).any()
    assert grid.mask.sum() > 1000
    # Crossing the wedge at x = 300, the first entry is exact (a 1 m sampling would miss it).
    hit = first_entry([[x, -50.0, alt], [x, 50.0, alt]], reg, step_inside_m=1e-3)
    assert hit is not None
    assert hit[0] == pytest.approx(50.0 + x * m_lo + 1e-3, abs=1e-6)
    assert not los_blocked(cub, hit[1][None], user)[0]


def los_blocked(cub, pts, user):
    return LosIndex(cub).blocked(pts, user.position())


# --- (e) first entry -----------------------------------------------------------------------

@pytest.fixture(scope='module')
def courtyard():
    # Four walls higher than the plane around a 20 m x 20 m courtyard: the region is the
    # open square (-10, 10)^2.
    cub = cuboids((-12, -12, -10, 12, 300), (10, -12, 12, 12, 300), (-12, -12, 12, -10, 300),
                  (-12, 10, 12, 12, 300))
    reg = service_region(GroundUser('c', 0.0, 0.0, 0.0, 0.5), d_max_m(0.5, LINK), 100.0, cub)
    square = shapely.box(-10, -10, 10, 10)
    assert sym_diff_ratio(reg.polygon, square, square) < 1e-9
    return reg, cub


def test_first_entry_of_a_path_into_a_square_region(courtyard):
    reg, cub = courtyard
    path = np.array([[-50, -50, 100], [-50, 3, 100], [50, 3, 100]], dtype=float)
    arc, point = first_entry(path, reg)
    assert arc == pytest.approx(53.0 + 40.0, abs=1e-9)
    assert point == pytest.approx([-10.0, 3.0, 100.0], abs=1e-9)
    # The entry point is on the boundary (its LoS grazes the wall: blocked); step inside.
    los = LosIndex(cub)
    assert los.blocked(point, [0, 0, 0])[0]
    arc2, inner = first_entry(path, reg, step_inside_m=0.01)
    assert arc2 == pytest.approx(93.01, abs=1e-9) and not los.blocked(inner, [0, 0, 0])[0]
    # 3D arc length: a climbing first segment counts its length, membership ignores z.
    climb = np.array([[-30, 3, 0], [-20, 3, 100], [50, 3, 100]], dtype=float)
    arc, point = first_entry(climb, reg)
    assert arc == pytest.approx(math.hypot(10, 100) + 10.0)


def test_first_entry_none_start_inside_and_touching(courtyard):
    reg, _ = courtyard
    assert first_entry([[-50, 15, 100], [50, 15, 100]], reg) is None
    assert first_entry([[-50, 15, 100]], reg) is None
    arc, point = first_entry([[0, 0, 100], [50, 0, 100]], reg)
    assert arc == 0.0 and point.tolist() == [0.0, 0.0, 100.0]
    # Touching the corner only, running along an edge only: not an entry.
    assert first_entry([[-20, 0, 100], [0, -20, 100]], reg) is None
    assert first_entry([[-10, -30, 100], [-10, 30, 100]], reg) is None
    # Along the edge, then inward: enters where it leaves the edge.
    arc, point = first_entry([[-10, -30, 100], [-10, 5, 100], [0, 5, 100]], reg)
    assert arc == pytest.approx(35.0) and point == pytest.approx([-10, 5, 100])
    empty = ServiceRegion('e', 100.0, 1.0, 0.0, shapely.Polygon(), 'x')
    assert first_entry([[0, 0, 100], [1, 0, 100]], empty) is None
    with pytest.raises(InvalidInputError):
        first_entry([[0, 0], [1, 0]], reg)


def test_first_entry_into_the_disk_from_outside():
    user = GroundUser('u', 5.0, -7.0, 0.0, 0.5)
    reg = service_region(user, d_max_m(0.5, LINK), 80.0, CuboidSet.empty())
    r = reg.radius_m
    arc, point = first_entry([[5 - 2 * r, -7, 80], [5 + 2 * r, -7, 80]], reg)
    assert arc == pytest.approx(r, abs=1e-6) and point[0] == pytest.approx(5 - r, abs=1e-6)
    # Tangent to the polygon at its vertex (-r, 0): touching only.
    assert first_entry([[5 - r, -7 - r, 80], [5 - r, -7 + r, 80]], reg) is None


# --- (f) the altitude stack ----------------------------------------------------------------

def test_stack_over_altitudes_follows_the_geometry():
    # One box, top 40 m: at altitude z the shadow is {x >= 10 k, |y| <= x / 2}, k = z / 40;
    # higher: smaller disk, the shadow starts farther out (and is nested in the lower one).
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    d = d_max_m(0.5, LINK)
    alts = [60.0, 80.0, 120.0, 160.0, 400.0, -5.0]
    stack = service_region_stack(user, d, alts, cuboids((10, -5, 20, 5, 40)))
    assert [s.altitude_m for s in stack] == alts
    shadows = []
    for z, reg in zip(alts[:4], stack[:4]):
        r = math.sqrt(d ** 2 - z ** 2)
        assert reg.radius_m == pytest.approx(r)
        disk = hand_disk(r)
        expected = disk.difference(ray_wedge(r, -0.5, 0.5, 10.0 * z / 40.0))
        assert sym_diff_ratio(reg.polygon, expected, disk) < 1e-6
        shadows.append(disk_polygon((0, 0), r).difference(reg.polygon))
    radii = [s.radius_m for s in stack[:4]]
    assert radii == sorted(radii, reverse=True)
    areas = [s.area for s in shadows]
    assert areas == sorted(areas, reverse=True) and areas[-1] > 0
    for hi, lo in zip(shadows[1:], shadows[:-1]):
        assert hi.difference(lo).area < 1e-6 * lo.area
    assert stack[4].empty and stack[4].reason.startswith('out of range')
    assert stack[5].empty and 'at or above the flight altitude' in stack[5].reason


# --- (g) users that cannot be served -------------------------------------------------------

def test_users_inside_or_next_to_a_building():
    cub = CuboidSet([[0.0, 0.0]], [10.0], [10.0], [0.0], [0.0], [30.0], ('way/7',))
    d = d_max_m(1.0, LINK)
    inside = service_region(GroundUser('in', 1, 2, 5, 1.0), d, 80.0, cub)
    assert inside.empty and inside.reason == 'user is inside obstacle way/7'
    assert inside.area_m2 == 0.0
    wall = service_region(GroundUser('w', 5.3, 0, 0, 1.0), d, 80.0, cub)
    assert wall.empty and wall.reason == 'user is within 0.5 m of obstacle way/7'
    assert not service_region(GroundUser('w', 5.3, 0, 0, 1.0), d, 80.0, cub, 0.2).empty
    corner = service_region(GroundUser('w', 5.3, 5.3, 0, 1.0), d, 80.0, cub, 0.5)
    assert corner.empty and 'within 0.5 m' in corner.reason      # 0.42 m from the corner
    # Exactly on the roof touches it; 1 cm above sees the whole disk.
    on = service_region(GroundUser('on', 0, 0, 30, 1.0), d, 80.0, cub)
    assert on.empty and 'obstacle way/7' in on.reason
    roof = service_region(GroundUser('roof', 4.9, 0, 30.01, 1.0), d, 80.0, cub)
    r = math.sqrt(d ** 2 - (80 - 30.01) ** 2)
    assert roof.reason is None
    assert roof.area_m2 == pytest.approx(math.pi * r ** 2, rel=2 * DISK_SAGITTA_M / r)
    # Under a canopy 0.3 m above the head: within the clearance as well.
    low = CuboidSet([[0.0, 0.0]], [10.0], [10.0], [0.0], [2.0], [3.0], ('canopy',))
    assert 'within 0.5 m' in service_region(GroundUser('c', 0, 0, 1.7, 1.0), d, 80.0,
                                            low).reason


def test_bad_arguments_are_rejected():
    user = GroundUser('u', 0, 0, 0, 0.5)
    cub = CuboidSet.empty()
    for kwargs in ({'d_max_m': 0.0}, {'d_max_m': math.nan}, {'altitude_m': math.inf},
                   {'wall_clearance_m': -1.0}, {'obstacles': [1, 2]}):
        args = {'user': user, 'd_max_m': 300.0, 'altitude_m': 80.0, 'obstacles': cub, **kwargs}
        with pytest.raises(InvalidInputError):
            service_region(**args)
    reg = service_region(user, 300.0, 80.0, cub)
    assert reg.reason is None and reg.radius_m == pytest.approx(math.sqrt(300 ** 2 - 80 ** 2))
    for args in (([0, 0, 0], 1.0, (3, 3)), ([0, 0], 0.0, (3, 3)), ([0, 0], 1.0, (-1, 3)),
                 ([0, math.nan], 1.0, (3, 3))):
        with pytest.raises(InvalidInputError):
            rasterize(reg, *args)
    assert RASTER_EPS_M < 1e-9
