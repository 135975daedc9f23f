"""The default optimizer's compiled loops against brute force, shapely and a convex solver."""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize
import shapely

from uav_priority_planner.core.optimize import kernels
from uav_priority_planner.core.optimize.default import ils_order


def brute_force(d0, dist, w, budget=math.inf):
    """Return (latency, order) of the best order over all permutations within the budget."""
    best = (math.inf, None)
    for perm in itertools.permutations(range(len(w))):
        order = np.array(perm)
        lat, length = kernels.evaluate(order, dist, d0, w, np.zeros(len(w)))
        if length <= budget + 1e-9 and lat < best[0]:
            best = (lat, perm)
    return best


def instance(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-300.0, 300.0, (n, 2))
    above = rng.uniform(-50.0, 50.0, 2)
    w = rng.uniform(0.05, 1.0, n) ** 2
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    d0 = np.linalg.norm(pts - above, axis=1)
    return pts, above, w, dist, d0


def edges_of(geom):
    rows = []
    for part in shapely.get_parts(geom):
        for ring in shapely.get_rings(part):
            xy = shapely.get_coordinates(ring)
            rows.append(np.hstack([xy[:-1], xy[1:]]))
    return np.ascontiguousarray(np.vstack(rows))


def test_evaluate_by_hand():
    # above (0, 0) -> A (3, 4) -> B (3, 0) -> above; weights 2 and 1.
    d0 = np.array([5.0, 3.0])
    dist = np.array([[0.0, 4.0], [4.0, 0.0]])
    lat, length = kernels.evaluate(np.array([0, 1]), dist, d0, np.array([2.0, 1.0]),
                                   np.zeros(2))
    assert lat == pytest.approx(3.0 * 5.0 + 1.0 * 4.0)
    assert length == pytest.approx(5.0 + 4.0 + 3.0)


@pytest.mark.parametrize('seed', range(6))
def test_latency_dp_equals_brute_force(seed):
    _, _, w, dist, d0 = instance(seed, 7)
    order, value = kernels.latency_dp(d0, dist, w, np.zeros(len(w)))
    best, _ = brute_force(d0, dist, w)
    assert sorted(order) == list(range(7))
    assert value == pytest.approx(best, rel=1e-12)
    lat = kernels.evaluate(order, dist, d0, w, np.zeros(len(w)))[0]
    assert lat == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize('seed', range(8))
def test_iterated_local_search_finds_the_brute_force_optimum_at_n8(seed):
    pts, above, w, dist, d0 = instance(100 + seed, 8)
    order = ils_order(dist, d0, w, math.inf, np.random.default_rng(seed), kicks=30)
    best, _ = brute_force(d0, dist, w)
    lat = kernels.evaluate(np.array(order), dist, d0, w, np.zeros(len(w)))[0]
    assert lat == pytest.approx(best, rel=1e-9)


@pytest.mark.parametrize('seed', range(4))
def test_iterated_local_search_respects_a_binding_budget(seed):
    pts, above, w, dist, d0 = instance(200 + seed, 7)
    free, free_order = brute_force(d0, dist, w)
    shortest = min(kernels.evaluate(np.array(p), dist, d0, w, np.zeros(len(w)))[1]
                   for p in itertools.permutations(range(7)))
    free_len = kernels.evaluate(np.array(free_order), dist, d0, w, np.zeros(len(w)))[1]
    budget = 0.5 * (shortest + free_len)
    if free_len <= shortest * (1 + 1e-9):
        pytest.skip('the free optimum is already the shortest tour')
    bounded, _ = brute_force(d0, dist, w, budget)
    order = np.array(ils_order(dist, d0, w, budget, np.random.default_rng(seed), kicks=40))
    lat, length = kernels.evaluate(order, dist, d0, w, np.zeros(len(w)))
    assert length <= budget + 1e-9
    assert lat == pytest.approx(bounded, rel=1e-9)


def test_double_bridge_is_a_permutation_and_seeded():
    order = np.arange(12)
    a = kernels.double_bridge(order, np.random.default_rng(1))
    b = kernels.double_bridge(order, np.random.default_rng(1))
    assert sorted(a) == list(range(12)) and np.array_equal(a, b)
    assert not np.array_equal(a, order)


def test_point_in_region_matches_shapely():
    geom = shapely.Point(0, 0).buffer(50.0).difference(shapely.box(-10, -10, 30, 5))
    edges = edges_of(geom)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-60, 60, (2000, 2))
    ours = [kernels.point_in_region(x, y, edges, 0, len(edges)) for x, y in pts]
    assert np.array_equal(ours, shapely.contains_xy(geom, pts[:, 0], pts[:, 1]))


@pytest.mark.parametrize('seed', range(5))
def test_best_point_beats_dense_sampling_of_a_nonconvex_region(seed):
    rng = np.random.default_rng(seed)
    # A disk minus a box: not convex.
    geom = shapely.Point(0, 0).buffer(40.0, quad_segs=32).difference(
        shapely.box(-15, -5, 45, 8))
    edges = edges_of(geom)
    a = rng.uniform(-80, 80, 2)
    b = rng.uniform(-80, 80, 2)
    wa = rng.uniform(1.0, 3.0)
    wb = rng.uniform(0.0, wa)
    x, y, f = kernels.best_point(a[0], a[1], wa, b[0], b[1], wb, edges, 0, len(edges))
    assert geom.buffer(1e-9).contains(shapely.Point(x, y))
    assert f == pytest.approx(wa * math.dist((x, y), a) + wb * math.dist((x, y), b))
    # Sampled truth: a 0.25 m grid inside, and the boundary every 1 cm.
    g = np.mgrid[-40:40:0.25, -40:40:0.25].reshape(2, -1).T
    g = g[shapely.contains_xy(geom, g[:, 0], g[:, 1])]
    ring = geom.boundary
    s = np.linspace(0.0, ring.length, int(ring.length / 0.01))
    bd = shapely.get_coordinates(shapely.line_interpolate_point(ring, s))
    cand = np.vstack([g, bd])
    sampled = wa * np.linalg.norm(cand - a, axis=1) + wb * np.linalg.norm(cand - b, axis=1)
    assert f <= sampled.min() + 1e-6
    assert f >= sampled.min() - (wa + wb) * 0.01


@pytest.mark.parametrize('seed', range(4))
def test_refine_points_on_disks_matches_a_convex_solver(seed):
    # Disks are convex, so for a fixed order the problem is convex: compare with SLSQP.
    rng = np.random.default_rng(seed)
    n = 5
    centers = rng.uniform(-200, 200, (n, 2))
    radii = rng.uniform(20, 60, n)
    above = np.zeros(2)
    w = rng.uniform(0.1, 1.0, n)
    order = np.arange(n)
    geoms = [shapely.Point(*c).buffer(r, quad_segs=256) for c, r in zip(centers, radii)]
    edges = [edges_of(g) for g in geoms]
    starts = np.cumsum([0] + [len(e) for e in edges])
    xy = centers.copy()
    kernels.refine_points(order, xy, above, w, np.vstack(edges), starts, 1000)
    ours = kernels.weighted_length(order, xy, above, w)

    def objective(z):
        p = z.reshape(n, 2)
        return kernels.weighted_length(order, np.ascontiguousarray(p), above, w)

    # The polygons are inscribed in the circles: give the solver the same polygons' inner
    # circles (radius * cos(pi / vertices)), a slightly smaller feasible set.
    inner = radii * math.cos(math.pi / 1024)
    cons = [{'type': 'ineq', 'fun': lambda z, i=i: inner[i] ** 2
             - np.sum((z.reshape(n, 2)[i] - centers[i]) ** 2)} for i in range(n)]
    ref = minimize(objective, centers.ravel(), constraints=cons, method='SLSQP',
                   options={'maxiter': 2000, 'ftol': 1e-12})
    assert all(g.buffer(1e-9).contains(shapely.Point(p)) for g, p in zip(geoms, xy))
    assert ours <= ref.fun * (1 + 1e-4)
