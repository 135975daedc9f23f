"""The exact obstacle model: PrismSet's checks, its views, and how an ObstacleMap makes it."""

import dataclasses

import numpy as np
import pytest
import shapely

from uav_priority_planner.core import obstacles
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.obstacles import (as_prisms, Building, CuboidSet, ObstacleMap,
                                                 PrismSet)

ORIGIN = GeodeticOrigin(60.0, 25.0, 0.0)

#: A unit square and a triangle, counter-clockwise.
SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
TRIANGLE = [(2.0, 0.0), (4.0, 0.0), (3.0, 2.0)]


def two_pieces(**changes):
    """Return PrismSet arguments for SQUARE (0-10 m) and TRIANGLE (2-30 m), with changes."""
    args = {'vertex_xy_m': np.array(SQUARE + TRIANGLE), 'piece_start': [0, 4, 7],
            'base_m': [0.0, 2.0], 'top_m': [10.0, 30.0], 'building_ids': ('a', 'b')}
    args.update(changes)
    return args


def test_views_of_a_prism_set():
    p = PrismSet(**two_pieces())
    assert len(p) == 2
    assert p.vertex_counts().tolist() == [4, 3]
    assert p.owner().tolist() == [0, 0, 0, 0, 1, 1, 1]
    fp = p.footprints()
    assert [f.area for f in fp] == [1.0, 2.0]
    assert shapely.equals(fp[1], shapely.Polygon(TRIANGLE))
    assert p.bounds_xy_m().tolist() == [[0.0, 0.0, 1.0, 1.0], [2.0, 0.0, 4.0, 2.0]]
    assert not p.vertex_xy_m.flags.writeable
    assert len(PrismSet.empty()) == 0 and PrismSet.empty().footprints().size == 0


@pytest.mark.parametrize('changes, message', [
    ({'vertex_xy_m': np.array(SQUARE[::-1] + TRIANGLE)}, 'prism 0: footprint is not convex'),
    ({'vertex_xy_m': np.array([(0, 0), (1, 0), (0.2, 0.2), (0, 1)] + TRIANGLE)},
     'prism 0: footprint is not convex'),
    ({'vertex_xy_m': np.array(SQUARE + [(2, 0), (2, 0), (3, 2)])},
     'prism 1: footprint repeats a vertex'),
    ({'piece_start': [0, 5, 7]}, 'prism 1: a footprint needs >= 3 vertices'),
    ({'piece_start': [0, 4, 6]}, 'piece_start must run from 0 to 7'),
    ({'base_m': [0.0, 40.0]}, r'prism 1: heights must satisfy 0 <= base < top'),
    ({'top_m': [np.nan, 30.0]}, r'prism 0: heights must satisfy'),
    ({'top_m': [10.0]}, 'base_m and top_m must have 2 entries'),
    ({'building_ids': ('a',)}, 'building_ids must have 2 entries'),
    ({'vertex_xy_m': np.array(SQUARE + [(2, 0), (np.inf, 0), (3, 2)])}, 'vertex_xy_m'),
])
def test_bad_prisms_are_refused_by_name(changes, message):
    with pytest.raises(InvalidInputError, match=message):
        PrismSet(**two_pieces(**changes))


def test_collinear_vertices_are_convex_enough():
    # A vertex on an edge (as OSM footprints have) turns by 0, to rounding.
    p = PrismSet([(0.0, 0.0), (0.1, 0.0), (0.3, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)],
                 [0, 6], [0.0], [5.0])
    assert len(p) == 1


def test_cuboids_as_prisms_keep_their_corners_and_ids():
    cub = CuboidSet([[0.0, 0.0], [30.0, 5.0]], [10.0, 4.0], [6.0, 2.0], [0.0, 0.7],
                    [0.0, 3.0], [20.0, 9.0], ('x', 'y'))
    p = as_prisms(cub)
    assert p is cub.prisms is as_prisms(cub)          # made once
    assert np.array_equal(p.vertex_xy_m.reshape(-1, 4, 2), cub.corners_xy())
    assert p.building_ids == ('x', 'y')
    assert p.base_m.tolist() == [0.0, 3.0] and p.top_m.tolist() == [20.0, 9.0]
    assert as_prisms(p) is p
    with pytest.raises(InvalidInputError, match='PrismSet or a CuboidSet, got list'):
        as_prisms([1, 2])


def l_building(bid='L', top=25.0):
    """Return an L-shaped building (not convex: at least two pieces)."""
    return Building(bid, shapely.Polygon([(0, 0), (20, 0), (20, 5), (5, 5), (5, 20), (0, 20)]),
                    0.0, top)


def test_a_map_makes_its_prisms_from_its_buildings_once():
    b = l_building()
    cub = CuboidSet.from_buildings([b])
    m = ObstacleMap(ORIGIN, cub, 'test', (b,))
    p = m.prisms
    assert m.prisms is p
    assert len(p) >= 2 and set(p.building_ids) == {'L'}
    assert shapely.union_all(p.footprints()).symmetric_difference(b.footprint).area < 1e-9
    # Without buildings, the cuboids are the prisms.
    only = ObstacleMap(ORIGIN, cub, 'cuboids')
    assert only.prisms is cub.prisms
    # dataclasses.replace makes them anew (the given exact model does not outlive a change).
    bare = dataclasses.replace(m, buildings=())
    assert bare.prisms is cub.prisms
    given = ObstacleMap(ORIGIN, cub, 'msg', exact_prisms=p)
    assert given.prisms is p
    with pytest.raises(InvalidInputError, match='exact_prisms must be a PrismSet'):
        ObstacleMap(ORIGIN, cub, 'msg', exact_prisms=cub)


def test_a_footprint_that_cannot_be_split_falls_back_to_its_cover(monkeypatch):
    good, bad = l_building('good'), l_building('bad', 40.0)
    bad = Building('bad', shapely.affinity.translate(bad.footprint, 100.0), 0.0, 40.0)
    cub = CuboidSet.from_buildings([good, bad])
    real = obstacles.convex_pieces
    monkeypatch.setattr(obstacles, 'convex_pieces',
                        lambda fp: None if fp.bounds[0] >= 100.0 else real(fp))
    p = PrismSet.from_buildings([good, bad], cub)
    assert p.fallbacks == 1
    mine = np.flatnonzero(np.array(p.building_ids) == 'bad')
    theirs = np.flatnonzero(np.array(cub.building_ids) == 'bad')
    assert np.array_equal(p.vertex_xy_m[np.concatenate([np.arange(p.piece_start[i],
                                                                  p.piece_start[i + 1])
                                                        for i in mine])].reshape(-1, 4, 2),
                          cub.corners_xy()[theirs])
    assert np.all(p.top_m[mine] == 40.0)
    # Without the map's cover, the building's own cover (the same defaults) stands in.
    alone = PrismSet.from_buildings([good, bad])
    assert alone.fallbacks == 1
    assert np.array_equal(alone.vertex_xy_m, p.vertex_xy_m)
