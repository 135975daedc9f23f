"""
OpenStreetMap reader (XML ``.osm`` and ``.osm.pbf``), via pyosmium.

Buildings are closed ways and multipolygon relations tagged ``building`` or
``building:part`` (the parts of a Simple 3D Buildings model, each with its own heights;
BuildingsConfig.building_parts turns them off) with any value but ``no``. A building and its parts
overlap: both are kept, the union of their cuboids is the obstacle. Relations are assembled by
osmium's area handler (the ``area`` callback); closed ways are read directly from their node
locations (the ``way`` callback), because osmium's area assembler silently drops a
self-intersecting ring (``load_map`` repairs it with shapely.make_valid instead) and a way
with nodes missing from the file. Ways with missing nodes (typically cut by the extract's
boundary) and relations osmium cannot assemble are skipped and counted, and so is a way
tagged as a building that does not close and is no member of a multipolygon. This module
only reads: it returns the footprints in lon/lat with their tags;
:func:`uav_priority_planner.core.maps.load_map` turns them into an ObstacleMap.
"""

from collections import Counter
import os
from typing import List, Set, Tuple

import osmium
import shapely

from .tags import BUILDING_KEYS, is_building, LOGGER, SourceFeature
from ..errors import MapLoadError

#: Relation types osmium assembles into areas.
_AREA_RELATIONS = ('multipolygon', 'boundary')


class _BuildingHandler(osmium.SimpleHandler):
    """Collect building footprints as lon/lat shapely geometries."""

    def __init__(self, parts: bool) -> None:
        super().__init__()
        self.parts = parts
        self.features: List[SourceFeature] = []
        self.skipped: Counter = Counter()
        self.relations: Set[int] = set()  # building multipolygon relations in the file
        self.assembled: Set[int] = set()  # those osmium turned into an area
        self.open_ways: Set[int] = set()  # building ways that do not close
        self.members: Set[int] = set()  # ways of any multipolygon relation
        self._wkb = osmium.geom.WKBFactory()

    def way(self, way) -> None:
        if not is_building(way.tags, self.parts):
            return
        if not way.is_closed():
            self.open_ways.add(way.id)
            return
        feature_id = f'way/{way.id}'
        try:
            ring = [(node.lon, node.lat) for node in way.nodes]
        except osmium.InvalidLocationError:
            # Typically a building cut by the extract's boundary: its footprint is unknown.
            self._skip(feature_id, 'missing node locations', 'a node is not in the file')
            return
        if len(ring) < 4:
            self._skip(feature_id, 'invalid geometry', f'{len(ring)} nodes')
            return
        self.features.append(SourceFeature(feature_id, shapely.Polygon(ring), _tags(way), False))

    def relation(self, relation) -> None:
        if relation.tags.get('type') not in _AREA_RELATIONS:
            return
        self.members.update(m.ref for m in relation.members if m.type == 'w')
        if is_building(relation.tags, self.parts):
            self.relations.add(relation.id)

    def area(self, area) -> None:
        if area.from_way() or not is_building(area.tags, self.parts):
            return
        self.assembled.add(area.orig_id())
        feature_id = f'relation/{area.orig_id()}'
        try:
            geometry = shapely.from_wkb(self._wkb.create_multipolygon(area))
        except (RuntimeError, shapely.errors.GEOSException) as err:
            self._skip(feature_id, 'invalid geometry', str(err))
            return
        self.features.append(SourceFeature(feature_id, geometry, _tags(area), True))

    def _skip(self, feature_id: str, reason: str, detail: str) -> None:
        LOGGER.info('%s skipped: %s (%s)', feature_id, reason, detail)
        self.skipped[reason] += 1


def _tags(obj) -> dict:
    return {k: obj.tags[k] for k in BUILDING_KEYS if k in obj.tags}


def read_osm(path: os.PathLike, file_format: str,
             parts: bool = True) -> Tuple[List[SourceFeature], Counter]:
    """
    Read the building footprints of an OSM file.

    Parameters
    ----------
    path
        The file.
    file_format
        ``pbf`` or ``osm`` (XML), as given by the file name.
    parts
        Whether ``building:part`` features are buildings too.

    Returns
    -------
    (list of SourceFeature, Counter)
        The buildings (lon/lat) and the features skipped, by reason.

    Raises
    ------
    MapLoadError
        If the file cannot be read or is not a valid file of that format.

    """
    handler = _BuildingHandler(parts)
    try:
        handler.apply_file(osmium.io.File(str(path), file_format), locations=True)
    except RuntimeError as err:
        what = 'OSM PBF' if file_format == 'pbf' else 'OSM XML'
        raise MapLoadError(f'map {path}: cannot read as {what}: {err}') from err
    for rel_id in sorted(handler.relations - handler.assembled):
        handler._skip(f'relation/{rel_id}', 'incomplete multipolygon',
                      'members missing from the file or rings that do not close')
    for way_id in sorted(handler.open_ways - handler.members):
        handler._skip(f'way/{way_id}', 'unclosed ring', 'the way does not close')
    return handler.features, handler.skipped
