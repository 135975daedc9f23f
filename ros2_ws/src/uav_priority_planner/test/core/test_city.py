"""The synthetic city and the tiled extracts (core/city.py), checked with shapely as the truth."""

import math

from city_data import ABU_DHABI_MISSING, abu_dhabi_path
import numpy as np
import pytest
import shapely
from uav_priority_planner.core.city import (city_layout, CityStyle, MAX_BUILDINGS,
                                            synthetic_city, tile_buildings, tile_map)
from uav_priority_planner.core.config import BuildingsConfig
from uav_priority_planner.core.cover import cover_polygon, cover_polygons
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.maps import load_map
from uav_priority_planner.core.obstacles import CuboidSet, ObstacleMap
from uav_priority_planner.core.synthetic import synthetic_downtown


@pytest.fixture(scope='module')
def layout():
    """Return a city of 3000 buildings (its layout: buildings and grid, no cover)."""
    return city_layout(3000, seed=11)


@pytest.fixture(scope='module')
def small_map():
    """Return a covered city of 400 buildings."""
    return synthetic_city(400, seed=4)


def _footprints(buildings):
    return np.array([b.footprint for b in buildings], dtype=object)


def _pairs_within(geoms, distance):
    """Index pairs (i < j) of footprints closer than ``distance`` (0: that intersect)."""
    tree = shapely.STRtree(geoms)
    if distance == 0.0:
        i, j = tree.query(geoms, predicate='intersects')
    else:
        i, j = tree.query(geoms, predicate='dwithin', distance=distance)
    keep = i < j
    return i[keep], j[keep]


def test_same_seed_same_city_bit_for_bit():
    a, b = synthetic_city(500, seed=3), synthetic_city(500, seed=3)
    assert [x.building_id for x in a.buildings] == [x.building_id for x in b.buildings]
    for x, y in zip(a.buildings, b.buildings):
        assert np.array_equal(shapely.get_coordinates(x.footprint),
                              shapely.get_coordinates(y.footprint))
        assert (x.base_m, x.top_m) == (y.base_m, y.top_m)
    for name in ('center_xy_m', 'length_m', 'width_m', 'yaw_rad', 'base_m', 'top_m'):
        assert np.array_equal(getattr(a.cuboids, name), getattr(b.cuboids, name))
    assert np.array_equal(a.prisms.vertex_xy_m, b.prisms.vertex_xy_m)
    other = synthetic_city(500, seed=4)
    assert not np.array_equal(a.cuboids.center_xy_m[:10], other.cuboids.center_xy_m[:10])


@pytest.mark.parametrize('n', [1, 2, 7, 100, 1234])
def test_exact_count_and_unique_ids(n):
    layout = city_layout(n, seed=n)
    assert len(layout.buildings) == n
    assert len({b.building_id for b in layout.buildings}) == n
    assert layout.lots >= n
    assert sum(layout.shapes.values()) == n


def test_no_two_footprints_meet(layout):
    geoms = _footprints(layout.buildings)
    assert all(shapely.is_valid(geoms))
    i, _ = _pairs_within(geoms, 0.0)
    assert i.size == 0
    # Setbacks of at least 0.5 m on either side: neighbours are at least 1 m apart.
    i, _ = _pairs_within(geoms, 0.999)
    assert i.size == 0


def test_footprints_stand_in_blocks_not_on_streets_or_plazas(layout):
    geoms = _footprints(layout.buildings)
    assert np.all(shapely.within(geoms, shapely.box(*layout.extent_xy_m)))
    blocks = shapely.box(*layout.blocks_xy_m.T)
    _, held = shapely.STRtree(geoms).query(blocks, predicate='contains')
    # Each footprint is contained in exactly one block.
    assert np.array_equal(np.bincount(held, minlength=len(geoms)), np.ones(len(geoms)))
    assert len(layout.plazas_xy_m) > 0
    plazas = shapely.box(*layout.plazas_xy_m.T)
    hit, _ = shapely.STRtree(geoms).query(plazas, predicate='intersects')
    assert hit.size == 0
    # Blocks and plazas are disjoint and inside the extent: the streets are open.
    cells = np.concatenate([blocks, plazas])
    i, j = shapely.STRtree(cells).query(cells, predicate='overlaps')
    assert i.size == 0
    assert np.all(shapely.within(cells, shapely.box(*layout.extent_xy_m)))


def test_shapes_are_those_counted(layout):
    geoms = _footprints(layout.buildings)
    vertices = shapely.get_num_coordinates(geoms) - 1
    assert set(np.unique(vertices)) <= {4, 6, 8}
    assert np.all(shapely.get_num_interior_rings(geoms) == 0)
    concave = shapely.area(shapely.convex_hull(geoms)) > shapely.area(geoms) * (1 + 1e-9)
    # L-shapes have 6 vertices, T and U 8; all three are concave, the rest convex.
    assert int(np.sum(vertices == 6)) == layout.shapes['L']
    assert int(np.sum(vertices == 8)) == layout.shapes['T'] + layout.shapes['U']
    assert np.array_equal(concave, vertices > 4)
    # Turned rectangles: edges 8-40 degrees off the axes (|sin 2 angle| > sin 16 degrees).
    edge = np.array([np.diff(shapely.get_coordinates(g)[:2], axis=0)[0] for g in geoms])
    angle = np.arctan2(edge[:, 1], edge[:, 0])
    turned = np.abs(np.sin(2.0 * angle)) > math.sin(math.radians(15.0))
    assert np.all(vertices[turned] == 4)
    assert int(turned.sum()) == layout.shapes['rotated']
    share = {name: count / len(geoms) for name, count in layout.shapes.items()}
    assert share['rectangle'] > 0.6
    assert all(share[name] > 0.01 for name in ('L', 'T', 'U', 'rotated'))
    areas = shapely.area(geoms)
    assert 150.0 < float(np.median(areas)) < 1000.0


def test_heights_log_normal_with_a_few_towers(layout):
    style = CityStyle()
    top = np.array([b.top_m for b in layout.buildings])
    assert np.all([b.base_m == 0.0 for b in layout.buildings])
    assert top.min() >= style.min_height_m and top.max() <= style.tower_max_m
    towers = top >= style.tower_min_m
    assert int(towers.sum()) == layout.towers == round(style.tower_share * len(top))
    low = top[~towers]
    # Log-normal, median 15 m, sigma 0.55: quantiles of the fitted distribution.
    assert np.median(low) == pytest.approx(style.median_height_m, rel=0.05)
    p90 = style.median_height_m * math.exp(1.2816 * style.height_sigma)
    assert np.mean(low <= p90) == pytest.approx(0.9, abs=0.02)
    # The towers stand near the centre (weights exp(-(r / 0.15 side)^2)).
    side = layout.extent_xy_m[2] - layout.extent_xy_m[0]
    centres = shapely.get_coordinates(shapely.centroid(_footprints(layout.buildings)))
    r = np.hypot(centres[:, 0], centres[:, 1])
    assert np.median(r[towers]) < 0.5 * np.median(r)
    assert np.median(r[towers]) < 0.25 * side
    assert city_layout(50, seed=1).towers == 1
    assert city_layout(50, seed=1, style=CityStyle(tower_share=0.0)).towers == 0


def test_extent_grows_with_the_count_at_a_constant_density():
    small, large = city_layout(2000, seed=2), city_layout(20000, seed=2)
    assert large.area_km2 / small.area_km2 == pytest.approx(10.0, rel=0.2)
    for city in (small, large):
        assert 500.0 < city.density_per_km2 < 1000.0
        xmin, ymin, xmax, ymax = city.extent_xy_m
        assert (xmin, ymin) == (-xmax, -ymax)


def test_cover_is_conservative_and_prisms_tile(small_map):
    m = small_map
    assert m.stats.buildings == len(m.buildings) == 400 and m.stats.cuboids == len(m.cuboids)
    rects = m.cuboids.footprints()
    pieces = m.prisms.footprints()
    mine, pieces_of = {}, {}
    for k, bid in enumerate(m.cuboids.building_ids):
        mine.setdefault(bid, []).append(k)
    for k, bid in enumerate(m.prisms.building_ids):
        pieces_of.setdefault(bid, []).append(k)
    assert m.prisms.fallbacks == 0
    for b in m.buildings:
        union = shapely.union_all(rects[mine[b.building_id]])
        assert shapely.buffer(union, 1e-6).covers(b.footprint), b.building_id
        assert np.all(m.cuboids.top_m[mine[b.building_id]] == b.top_m)
        area = float(np.sum(shapely.area(pieces[pieces_of[b.building_id]])))
        assert area == pytest.approx(b.footprint.area, rel=1e-9)
    assert m.cover_stats.extra_area_m2 >= 0.0
    assert m.source == 'synthetic_city(n_buildings=400, seed=4)'


@pytest.mark.parametrize('tolerance, most', [(0.15, 8), (0.02, 16), (0.15, 1), (math.inf, 8)])
def test_batched_cover_is_the_one_by_one_cover_bit_for_bit(small_map, tolerance, most):
    odd = [shapely.box(0, 0, 40, 40).difference(shapely.box(10, 10, 30, 30)),  # a courtyard
           shapely.Polygon([(0, 0), (1e-4, 0), (1e-4, 30), (0, 30)]),  # thin
           shapely.Polygon([(5e5, 5e5), (5e5 + 0.01, 5e5), (5e5, 5e5 + 0.01)]),  # tiny, far
           shapely.Point(0, 0).buffer(20.0)]
    polygons = [b.footprint for b in small_map.buildings] + odd
    batched = cover_polygons(polygons, tolerance, most)
    for polygon, rects in zip(polygons, batched):
        alone = cover_polygon(polygon, tolerance, most).rects
        assert rects.shape == alone.shape
        assert np.array_equal(rects.view(np.uint64), alone.view(np.uint64))
    assert cover_polygons([], tolerance, most) == []
    with pytest.raises(ValueError, match='cover_polygon needs a non-empty polygon'):
        cover_polygons([odd[0], shapely.Polygon()])
    with pytest.raises(ValueError, match='cover_polygon: tolerance must be a number >= 0'):
        cover_polygons(odd, -1.0)


def test_tile_buildings_copies_offset_with_unique_ids(small_map):
    original = small_map.buildings
    tiled = tile_buildings(original, 3, 2, gap_m=40.0)
    assert len(tiled) == 6 * len(original)
    ids = [b.building_id for b in tiled]
    assert len(set(ids)) == len(ids)
    assert ids[0] == f'{original[0].building_id}@0,0'
    assert ids[-1] == f'{original[-1].building_id}@2,1'
    xmin, ymin, xmax, ymax = shapely.total_bounds(_footprints(original))
    n = len(original)
    for k in range(6):
        i, j = k % 3, k // 3
        offset = ((i - 1) * (xmax - xmin + 40.0), (j - 0.5) * (ymax - ymin + 40.0))
        copy = tiled[k * n:(k + 1) * n]
        assert copy[5].building_id == f'{original[5].building_id}@{i},{j}'
        for b, c in zip(original[::37], copy[::37]):
            np.testing.assert_allclose(shapely.get_coordinates(c.footprint),
                                       shapely.get_coordinates(b.footprint) + offset,
                                       atol=1e-9)
            assert (c.base_m, c.top_m, c.height_source) == (b.base_m, b.top_m, b.height_source)
    i, _ = _pairs_within(_footprints(tiled), 0.0)
    assert i.size == 0
    # Odd counts: the middle copy is the original, bit for bit.
    middle = tile_buildings(original, 3, 1)[n:2 * n]
    assert all(np.array_equal(shapely.get_coordinates(a.footprint),
                              shapely.get_coordinates(b.footprint))
               for a, b in zip(original, middle))


def test_tile_map_covers_the_copies(small_map):
    one = tile_map(small_map, 1, 1)
    assert np.array_equal(one.cuboids.center_xy_m, small_map.cuboids.center_xy_m)
    assert one.cuboids.building_ids[0] == f'{small_map.cuboids.building_ids[0]}@0,0'
    two = tile_map(small_map, 2, 1, gap_m=10.0)
    assert len(two.buildings) == 800 and two.stats.cuboids == len(two.cuboids)
    assert two.origin == small_map.origin
    assert two.source == f'{small_map.source} tiled 2 x 1'
    assert {bid.split('@')[1] for bid in two.cuboids.building_ids} == {'0,0', '1,0'}
    width = small_map.bounds_xy_m()[2] - small_map.bounds_xy_m()[0]
    xmin, _, xmax, _ = two.bounds_xy_m()
    assert xmax - xmin == pytest.approx(2 * width + 10.0, abs=1e-6)


def test_tile_map_of_cuboids_only():
    downtown = synthetic_downtown(n_cuboids=200, extent_m=600.0)
    tiled = tile_map(downtown, 2, 3, gap_m=0.0)
    assert len(tiled.cuboids) == 1200 and len(tiled.prisms) == 1200
    assert not tiled.buildings
    assert tiled.cuboids.building_ids[200] == f'{downtown.cuboids.building_ids[0]}@1,0'
    xmin, ymin, xmax, ymax = downtown.bounds_xy_m()
    shift = np.array([xmax - xmin, ymax - ymin])
    np.testing.assert_allclose(tiled.cuboids.center_xy_m[:200],
                               downtown.cuboids.center_xy_m - shift * (0.5, 1.0), atol=1e-9)
    np.testing.assert_allclose(tiled.prisms.vertex_xy_m[-800:],
                               downtown.prisms.vertex_xy_m + shift * (0.5, 1.0), atol=1e-9)
    # Exact prisms given apart are tiled too.
    given = ObstacleMap(downtown.origin, downtown.cuboids, 'given',
                        exact_prisms=downtown.prisms)
    assert len(tile_map(given, 2, 1).prisms) == 400


@pytest.mark.skipif(abu_dhabi_path() is None, reason=ABU_DHABI_MISSING)
def test_tile_map_of_the_abu_dhabi_extract():
    extract = load_map(abu_dhabi_path(), BuildingsConfig())
    tiled = tile_map(extract, 2, 1)
    n = len(extract.buildings)
    assert len(tiled.buildings) == 2 * n
    assert len({b.building_id for b in tiled.buildings}) == 2 * n
    assert abs(len(tiled.cuboids) - 2 * len(extract.cuboids)) <= 0.01 * len(extract.cuboids)
    counts = (tiled.stats.height_from_tag, tiled.stats.height_from_levels,
              tiled.stats.height_defaulted)
    assert counts == tuple(2 * c for c in (extract.stats.height_from_tag,
                                           extract.stats.height_from_levels,
                                           extract.stats.height_defaulted))


@pytest.mark.parametrize('args, message', [
    ((0,), r'n_buildings must be an integer in \[1, 2000000\], got 0'),
    ((MAX_BUILDINGS + 1,), r'n_buildings must be an integer in \[1, 2000000\]'),
    ((10.0,), r'n_buildings must be an integer'),
    ((True,), r'n_buildings must be an integer'),
    ((10, -1), r'seed must be an integer >= 0, got -1'),
    ((10, 0, 'dense'), r'style must be a CityStyle, got str'),
])
def test_bad_city_arguments(args, message):
    with pytest.raises(InvalidInputError, match=message):
        city_layout(*args)


@pytest.mark.parametrize('changes, message', [
    ({'block_m': (10.0, 100.0)}, r'city block_m low must be a finite number in \[20, 2000\] m'),
    ({'block_m': (100.0, 50.0)}, r'city block_m must have low <= high'),
    ({'block_m': 80.0}, r'city block_m must be a \(low, high\) pair of numbers \[m\]'),
    ({'lot_m': (60.0, 70.0)}, r'city lot_m low \(60 m\) must be <= block_m low \(50 m\)'),
    ({'street_m': 0.0}, r'city street_m must be a finite number in \(0, 200\] m'),
    ({'avenue_every': 0}, r'city avenue_every must be an integer >= 1'),
    ({'plaza_share': 1.0}, r'city plaza_share must be a finite number in \[0, 0.9\]'),
    ({'tower_max_m': 50.0}, r'city tower_max_m must be a finite number in \[100, 1000\] m'),
    ({'median_height_m': 150.0}, r'city median_height_m must be a finite number in \[3, 100\]'),
    ({'height_sigma': math.nan}, r'city height_sigma must be a finite number'),
])
def test_bad_styles(changes, message):
    with pytest.raises(InvalidInputError, match=message):
        CityStyle(**changes)


def test_bad_tile_arguments(small_map):
    for args, message in (((0, 1), r'tile nx must be an integer >= 1, got 0'),
                          ((1, 2.0), r'tile ny must be an integer >= 1'),
                          ((1, 1, -1.0), r'tile gap_m must be a finite number >= 0 m'),
                          ((2000, 2000), r'tiles: 2000 x 2000 copies of 400 obstacles exceed')):
        with pytest.raises(InvalidInputError, match=message):
            tile_map(small_map, *args)
    with pytest.raises(InvalidInputError, match='tile_map needs an ObstacleMap, got list'):
        tile_map([], 1, 1)
    with pytest.raises(InvalidInputError, match='tile_buildings needs at least one building'):
        tile_buildings((), 1, 1)
    empty = ObstacleMap(small_map.origin, CuboidSet.empty(), 'empty')
    with pytest.raises(InvalidInputError, match="map 'empty' has no obstacle"):
        tile_map(empty, 2, 2)
