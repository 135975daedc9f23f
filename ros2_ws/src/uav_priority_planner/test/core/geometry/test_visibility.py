"""
Planar visibility graph: hand-computed cases and a brute-force shapely oracle.

The oracle knows nothing of the module's pruning: its graph has every corner of every polygon
and every query point as nodes, and an edge between every pair whose segment does not meet
the interior of any polygon, each pair checked on its own with shapely's DE-9IM relate
(interior of the segment against interior of the polygon), shortest paths by a heap Dijkstra
written here. Scenes are drawn half of the time on an integer lattice (axis-aligned
rectangles and 45-degree diamonds with integer corners: corners on edges, collinear edges,
touching and overlapping polygons, query points on boundaries, all exact) and otherwise from
any float in range.
"""

import heapq
import math

from hypothesis import event, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import shapely

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.geometry.visibility import PlanarVisibility

SETTINGS = settings(derandomize=True, deadline=None, max_examples=150)

#: The square [-1, 1] x [-1, 1], counter-clockwise.
SQUARE = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))


def rect(x0, y0, x1, y1):
    """Return the axis-aligned rectangle [x0, x1] x [y0, y1], counter-clockwise."""
    return ((x1, y1), (x0, y1), (x0, y0), (x1, y0))


def test_one_square_between_two_points():
    pv = PlanarVisibility(np.array([SQUARE]))
    assert pv.corners_xy.shape == (4, 2)
    # Around two corners: (-3, 0) -> (-1, -1) -> (1, -1) -> (3, 0), or the mirror image.
    d = pv.distances([[-3.0, 0.0], [3.0, 0.0]])
    expected = 2.0 * math.sqrt(5.0) + 2.0
    assert d[0, 1] == pytest.approx(expected, rel=1e-12)
    assert d[1, 0] == pytest.approx(expected, rel=1e-12)
    assert d[0, 0] == 0.0 and d[1, 1] == 0.0
    path = pv.path([-3.0, 0.0], [3.0, 0.0])
    assert path.shape == (4, 2)
    assert abs(path[1:3, 1]).tolist() == [1.0, 1.0]
    assert path[1:3, 0].tolist() == [-1.0, 1.0]
    # To a corner: one leg; from a corner to the opposite one: two edges (a zero-length
    # point-corner edge).
    assert pv.distances([[-3.0, 0.0]], [[1.0, 1.0]])[0, 0] == pytest.approx(math.sqrt(5) + 2)
    assert pv.distances([[1.0, 1.0]], [[-1.0, -1.0]])[0, 0] == pytest.approx(4.0, rel=1e-12)
    assert pv.path([1.0, 1.0], [-1.0, -1.0]).shape == (3, 2)


def test_point_inside_is_inf_and_boundary_is_free():
    pv = PlanarVisibility(np.array([SQUARE]))
    pts = [[0.0, 0.0], [5.0, 5.0], [1.0, 0.0], [0.999, 0.0]]
    assert pv.blocked_xy(pts).tolist() == [True, False, False, True]
    d = pv.distances(pts)
    assert np.isinf(d[0]).all() and np.isinf(d[:, 0]).all()
    assert np.isinf(d[3]).all()
    # From the middle of the edge x = 1 the point (5, 5) is in sight.
    assert d[2, 1] == pytest.approx(math.sqrt(41.0), rel=1e-12)
    # To (-3, 0): up the edge to (1, 1), along the top to (-1, 1), down to (-3, 0).
    assert pv.distances([[1.0, 0.0]], [[-3.0, 0.0]])[0, 0] == pytest.approx(3 + math.sqrt(5))
    assert pv.path([0.0, 0.0], [5.0, 5.0]).shape == (0, 2)


def test_no_polygons_is_the_straight_line():
    for pv in (PlanarVisibility(np.zeros((0, 4, 2))), PlanarVisibility([])):
        assert pv.polygons_xy.shape == (0, 4, 2)
        assert pv.corners_xy.shape == (0, 2) and pv.n_edges == 0
        pts = np.array([[0.0, 0.0], [3.0, 4.0], [-1.0, 1.0]])
        d = pv.distances(pts)
        np.testing.assert_allclose(d, np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1)))
        np.testing.assert_array_equal(pv.path(pts[0], pts[1]), pts[:2])
        assert not pv.blocked_xy(pts).any()
        assert pv.visible(pts, pts[::-1]).all()


def test_two_overlapping_squares():
    # [0, 2]^2 and [1, 3]^2: the corner (2, 2) is inside the second, (1, 1) inside the first.
    pv = PlanarVisibility(np.array([rect(0, 0, 2, 2), rect(1, 1, 3, 3)], dtype=float))
    corners = {tuple(c) for c in pv.corners_xy.tolist()}
    assert corners == {(0, 0), (2, 0), (0, 2), (3, 1), (3, 3), (1, 3)}
    # (4, 0) -> (0, 4): the line x + y = 4 passes (2, 2); around the corner (3, 3).
    assert pv.distances([[4.0, 0.0]], [[0.0, 4.0]])[0, 0] == pytest.approx(2 * math.sqrt(10))
    np.testing.assert_array_equal(pv.path([4.0, 0.0], [0.0, 4.0]), [[4, 0], [3, 3], [0, 4]])
    # The two intersections of the boundaries, (2, 1) and (1, 2), are free but not corners.
    assert not pv.blocked_xy([[2.0, 1.0], [1.0, 2.0]]).any()
    assert pv.blocked_xy([[1.5, 1.5], [2.5, 2.5], [0.5, 0.5]]).all()


def test_squares_touching_at_a_corner_leave_a_passage():
    pv = PlanarVisibility(np.array([rect(0, 0, 1, 1), rect(1, 1, 2, 2)], dtype=float))
    assert pv.visible([0.0, 2.0], [2.0, 0.0])[0]
    assert pv.distances([[0.0, 2.0]], [[2.0, 0.0]])[0, 0] == pytest.approx(2 * math.sqrt(2))
    assert not pv.visible([0.0, 0.0], [2.0, 2.0])[0]


SEGMENTS = [
    # (a, b, visible, what) against the square [-1, 1]^2
    ((-3, 1), (3, 1), True, 'exactly along the edge y = 1'),
    ((-1, -3), (-1, 3), True, 'exactly along the edge x = -1'),
    ((0, 2), (2, 0), True, 'through the corner (1, 1)'),
    ((-3, -3), (3, 3), False, 'the diagonal'),
    ((-3, 0), (-1, 0), True, 'ending on the boundary'),
    ((-3, 0), (-1 + 1e-6, 0), False, 'ending 1e-6 m inside'),
    ((-3, 1 - 1e-6), (3, 1 - 1e-6), False, '1e-6 m inside the edge y = 1'),
    ((-3, 1 + 1e-6), (3, 1 + 1e-6), True, '1e-6 m outside the edge y = 1'),
    ((0, 0), (0, 0), False, 'zero length, inside'),
    ((1, 0), (1, 0), True, 'zero length, on the boundary'),
    ((-1, 1), (1, -1), False, 'corner to corner, inside'),
    ((1, 1), (1, -1), True, 'corner to corner, along an edge'),
]


@pytest.mark.parametrize('a,b,expected,what', SEGMENTS, ids=[s[3] for s in SEGMENTS])
def test_visible_by_hand(a, b, expected, what):
    pv = PlanarVisibility(np.array([SQUARE]))
    assert bool(pv.visible(a, b)[0]) is expected, what
    assert bool(pv.visible(b, a)[0]) is expected, what + ' (reversed)'


def test_visible_batch_and_rotated_square():
    a = np.array([s[0] for s in SEGMENTS], dtype=float)
    b = np.array([s[1] for s in SEGMENTS], dtype=float)
    pv = PlanarVisibility(np.array([SQUARE]))
    assert pv.visible(a, b).tolist() == [s[2] for s in SEGMENTS]
    # The same scene rotated by 30 degrees and moved far away (city coordinates).
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    rot = np.array([[c, -s], [s, c]])
    off = np.array([35_000.0, -12_000.0])
    pv = PlanarVisibility(np.array([SQUARE]) @ rot.T + off)
    assert pv.visible(a @ rot.T + off, b @ rot.T + off).tolist() == [s[2] for s in SEGMENTS]


def test_clockwise_input_is_reversed_and_arrays_are_read_only():
    cw = PlanarVisibility(np.array([SQUARE[::-1], rect(3, -1, 4, 1)], dtype=float))
    ccw = PlanarVisibility(np.array([SQUARE, rect(3, -1, 4, 1)], dtype=float))
    pts = np.array([[-3.0, 0.0], [2.0, 0.0], [6.0, 0.5]])
    np.testing.assert_array_equal(cw.distances(pts), ccw.distances(pts))
    with pytest.raises(ValueError):
        cw.polygons_xy[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        cw.corners_xy[0, 0] = 1.0


def test_targets_either_way_round():
    pv = PlanarVisibility(np.array([SQUARE, rect(2, -3, 3, 0)], dtype=float))
    rng = np.random.default_rng(4)
    pts = rng.uniform(-5, 5, (9, 2))
    full = pv.distances(pts)
    np.testing.assert_allclose(full, full.T, rtol=1e-12)
    np.testing.assert_allclose(pv.distances(pts[:3], pts[3:]), full[:3, 3:], rtol=1e-12)
    np.testing.assert_allclose(pv.distances(pts[3:], pts[:3]), full[3:, :3], rtol=1e-12)
    assert pv.distances(pts[:0], pts).shape == (0, 9)


@pytest.mark.parametrize('polygons,what', [
    (np.zeros((2, 3, 2)), 'shape'),
    (np.zeros((4, 2)), 'shape'),
    (np.array([[[0, 0], [1, 0], [1, math.nan], [0, 1]]]), 'finite'),
    (np.array([[[0, 0], [2, 0], [0.5, 0.5], [0, 2]]]), 'convex'),
    (np.array([[[0, 0], [1, 1], [1, 0], [0, 1]]]), 'convex'),
    ('abc', 'numbers'),
])
def test_bad_polygons(polygons, what):
    with pytest.raises(InvalidInputError, match=what):
        PlanarVisibility(polygons)


def test_bad_points():
    pv = PlanarVisibility(np.array([SQUARE]))
    with pytest.raises(InvalidInputError, match='finite'):
        pv.distances([[0.0, math.inf]])
    with pytest.raises(InvalidInputError, match='shape'):
        pv.blocked_xy([[0.0, 1.0, 2.0]])
    with pytest.raises(InvalidInputError):
        pv.visible([[0.0, 3.0]], [[0.0, 3.0], [1.0, 3.0]])
    with pytest.raises(InvalidInputError):
        pv.path([[0.0, 3.0], [1.0, 3.0]], [0.0, 4.0])


# -- the brute-force oracle ------------------------------------------------------------------


#: Depth [m] below which a crossing found by the exact oracle is left undecided: the module
#: counts a segment as crossing only beyond its 1e-9 m tolerance, so a segment at most that
#: deep (a corner on another polygon's edge up to float rounding, which hypothesis finds) may
#: go either way. Lattice scenes are exact and never fall in the band.
BAND_M = 1e-8


def classify(a, b, polygons):
    """
    Classify segments against the polygons with shapely, independently of the module.

    Parameters
    ----------
    a, b : (n, 2) float
        Segment ends (a zero-length segment is a point).
    polygons : (k, 4, 2) float
        The obstacles.

    Returns
    -------
    (n,) int
        0: meets no interior (exact DE-9IM relate); 2: gets at least ``BAND_M`` deep into
        some polygon (meets the polygon shrunk by it); 1: in between (undecided).

    """
    out = np.zeros(len(a), dtype=int)
    if not len(polygons) or not len(a):
        return out
    point = np.all(a == b, axis=1)
    geoms = np.where(point, shapely.points(a),
                     shapely.linestrings(np.stack([a, b], axis=1)))
    for poly in shapely.polygons(polygons):
        shrunk = shapely.buffer(poly, -BAND_M, join_style='mitre')
        exact = shapely.relate_pattern(geoms, poly, 'T********')
        deep = shapely.intersects(geoms, shrunk)
        out = np.maximum(out, np.where(deep, 2, np.where(exact, 1, 0)))
    return out


def oracle_distances(polygons, points):
    """
    Return all-pairs shortest path lengths among the points on the full visibility graph.

    Parameters
    ----------
    polygons : (k, 4, 2) float
        The obstacles.
    points : (p, 2) float
        Query points.

    Returns
    -------
    lo, hi : (p, p) float
        Lengths with the undecided segments and points (see :func:`classify`) taken as
        clear (lo) and as blocked (hi); inf where a point is blocked or no path exists.
        Equal unless some segment or point is undecided.

    """
    nodes = np.vstack([points, np.asarray(polygons, dtype=float).reshape(-1, 2)])
    n, p = len(nodes), len(points)
    inside = classify(nodes, nodes, polygons)
    i, j = np.triu_indices(n, 1)
    cls = classify(nodes[i], nodes[j], polygons)
    cls = np.maximum(cls, np.maximum(inside[i], inside[j]))
    return tuple(_all_pairs(n, p, i[cls <= worst], j[cls <= worst], nodes, inside <= worst)
                 for worst in (1, 0))


def _all_pairs(n, p, i, j, nodes, free):
    """Heap Dijkstra from each of the first p nodes over the undirected edges i-j."""
    adj = [[] for _ in range(n)]
    for u, v in zip(i.tolist(), j.tolist()):
        w = math.dist(nodes[u], nodes[v])
        adj[u].append((v, w))
        adj[v].append((u, w))
    out = np.full((p, p), np.inf)
    for s in range(p):
        if not free[s]:
            continue
        dist = np.full(n, np.inf)
        dist[s] = 0.0
        heap = [(0.0, s)]
        while heap:
            d, u = heapq.heappop(heap)
            if d > dist[u]:
                continue
            for v, w in adj[u]:
                if d + w < dist[v]:
                    dist[v] = d + w
                    heapq.heappush(heap, (d + w, v))
        out[s] = np.where(free[:p], dist[:p], np.inf)
    return out


def interior_length(a, b, polygons):
    """Return the length of segment a-b inside the interiors of the polygons, summed."""
    if math.dist(a, b) == 0.0 or not len(polygons):
        return 0.0
    line = shapely.LineString([a, b])
    polys = shapely.polygons(polygons)
    closed = shapely.length(shapely.intersection(line, polys))
    edges = shapely.length(shapely.intersection(line, shapely.boundary(polys)))
    return float(np.sum(closed - edges))


lattice = st.integers(-7, 7)


@st.composite
def lattice_polygon(draw):
    """Return an axis-aligned rectangle or a 45-degree diamond with integer corners."""
    x, y = draw(lattice), draw(lattice)
    if draw(st.booleans()):
        return rect(x, y, x + draw(st.integers(1, 6)), y + draw(st.integers(1, 6)))
    r = draw(st.integers(1, 3))
    return ((x + r, y), (x, y + r), (x - r, y), (x, y - r))


coord = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@st.composite
def float_polygon(draw):
    """Return a rotated rectangle with float centre, sides and yaw, counter-clockwise."""
    cx, cy = draw(coord), draw(coord)
    hl = draw(st.floats(0.25, 4.0))
    hw = draw(st.floats(0.25, 4.0))
    yaw = draw(st.floats(0.0, math.pi))
    c, s = math.cos(yaw), math.sin(yaw)
    return tuple((cx + c * lx * hl - s * ly * hw, cy + s * lx * hl + c * ly * hw)
                 for lx, ly in ((1, 1), (-1, 1), (-1, -1), (1, -1)))


@st.composite
def scenes(draw):
    """Return (polygons (k, 4, 2), points (p, 2)) on the lattice or from floats."""
    if draw(st.booleans()):
        polygons = draw(st.lists(lattice_polygon(), min_size=0, max_size=6))
        point = st.tuples(st.integers(-9, 9), st.integers(-9, 9))
    else:
        polygons = draw(st.lists(float_polygon(), min_size=0, max_size=6))
        point = st.tuples(st.floats(-12, 12), st.floats(-12, 12))
    points = draw(st.lists(point, min_size=2, max_size=5))
    return (np.array(polygons, dtype=float).reshape(-1, 4, 2),
            np.array(points, dtype=float).reshape(-1, 2))


@SETTINGS
@given(scenes())
def test_distances_match_the_full_visibility_graph(scene):
    polygons, points = scene
    pv = PlanarVisibility(polygons)
    got = pv.distances(points)
    lo, hi = oracle_distances(polygons, points)
    event('undecided' if not np.array_equal(lo, hi) else 'decided')
    # lo <= got <= hi, inf included; lo == hi in all but near-degenerate float scenes.
    assert np.all(np.isinf(got) <= np.isinf(hi)) and np.all(np.isinf(lo) <= np.isinf(got))
    finite = np.isfinite(got)
    assert np.all(got[finite] >= lo[finite] * (1 - 1e-6) - 1e-9)
    assert np.all(got[finite & np.isfinite(hi)] <= hi[finite & np.isfinite(hi)] * (1 + 1e-6)
                  + 1e-9)
    exact = np.isfinite(lo) & (lo == hi)
    np.testing.assert_allclose(got[exact], lo[exact], rtol=1e-6, atol=1e-9)


@SETTINGS
@given(scenes())
def test_paths_are_clear_and_as_long_as_the_distance(scene):
    polygons, points = scene
    pv = PlanarVisibility(polygons)
    dist = pv.distances(points)
    corners = {tuple(c) for c in pv.corners_xy.tolist()}
    for i in range(len(points)):
        for j in range(len(points)):
            path = pv.path(points[i], points[j])
            if not np.isfinite(dist[i, j]):
                assert path.shape == (0, 2)
                continue
            assert len(path) >= 2
            np.testing.assert_array_equal(path[0], points[i])
            np.testing.assert_array_equal(path[-1], points[j])
            assert all(tuple(v) in corners for v in path[1:-1].tolist())
            length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
            assert length == pytest.approx(dist[i, j], rel=1e-9, abs=1e-12)
            for a, b in zip(path[:-1], path[1:]):
                assert interior_length(a, b, polygons) <= 1e-7


@SETTINGS
@given(scenes())
def test_visible_matches_shapely(scene):
    polygons, points = scene
    pv = PlanarVisibility(polygons)
    nodes = np.vstack([points, polygons.reshape(-1, 2)])
    i, j = np.triu_indices(len(nodes), 1)
    cls = classify(nodes[i], nodes[j], polygons)
    got = pv.visible(nodes[i], nodes[j])
    decided = cls != 1
    np.testing.assert_array_equal(got[decided], cls[decided] == 0)
    cls = classify(nodes, nodes, polygons)
    np.testing.assert_array_equal(pv.blocked_xy(nodes)[cls != 1], cls[cls != 1] == 2)
