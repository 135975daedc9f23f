"""
GeoJSON reader: a FeatureCollection of building footprints, lon/lat or in a named CRS.

Each Polygon or MultiPolygon feature is a building, with OSM-style properties (``height``,
``building:levels``, ``min_height``, ``building:min_level``); a feature tagged
``building=no`` is not, nor one tagged only ``building:part`` when BuildingsConfig.building_parts
is off. Coordinates are lon/lat (RFC 7946) unless the file has a ``crs`` member (the 2008
GeoJSON spec, as GDAL writes it: ``{"type": "name", "properties": {"name":
"urn:ogc:def:crs:EPSG::3067"}}``, or ``{"type": "EPSG", "properties": {"code": 3067}}``):
then they are easting/northing (x first) of that CRS and pyproj transforms them to lon/lat
(:mod:`.crs`). A CRS that pyproj cannot read is an error naming the file and the CRS. A
feature whose geometry is missing or malformed is skipped and counted by reason. This module
only reads; see :func:`uav_priority_planner.core.maps.load_map`.
"""

from collections import Counter
import json
import os
import re
from typing import List, Optional, Tuple

import numpy as np
import pyproj
import shapely

from .crs import is_lonlat, lonlat_transform, parse_crs
from .tags import is_building, LOGGER, SourceFeature
from ..errors import MapLoadError
from ..validate import is_integer

#: ``crs`` names accepted as lon/lat WGS84 (RFC 7946 has no ``crs``: its absence means this).
_LONLAT_CRS = re.compile(
    r'^(?:urn:ogc:def:crs:(?:OGC:1\.3:|OGC::)?CRS84|(?:OGC:)?CRS84|'
    r'urn:ogc:def:crs:EPSG:[\d.]*:4326|EPSG:+4326|'
    r'https?://www\.opengis\.net/def/crs/(?:OGC/1\.3/CRS84|EPSG/0/4326))$', re.IGNORECASE)


class _BadFeature(Exception):
    """A feature to skip; the message is the reason counted in ImportStats.skipped."""


def read_json_file(path: os.PathLike, what: str = 'GeoJSON'):
    """
    Parse a JSON map file.

    Raises
    ------
    MapLoadError
        If the file cannot be read, is not UTF-8 text or not JSON (the message names it).

    """
    try:
        with open(path, encoding='utf-8') as src:
            return json.load(src)
    except OSError as err:
        raise MapLoadError(f'map {path}: cannot read: {err.strerror}') from err
    except UnicodeDecodeError as err:
        raise MapLoadError(f'map {path}: not a {what} file (not UTF-8 text)') from err
    except (json.JSONDecodeError, RecursionError) as err:
        raise MapLoadError(f'map {path}: not valid JSON: {err}') from err


def read_geojson(path: os.PathLike, data=None,
                 parts: bool = True) -> Tuple[List[SourceFeature], Counter]:
    """
    Read the building footprints of a GeoJSON file.

    Parameters
    ----------
    path
        The file (UTF-8 JSON).
    data
        The file's parsed JSON, if the caller has it already.
    parts
        Whether features tagged only ``building:part`` are buildings.

    Returns
    -------
    (list of SourceFeature, Counter)
        The buildings (lon/lat) and the features skipped, by reason.

    Raises
    ------
    MapLoadError
        If the file cannot be read, is not JSON, is not a FeatureCollection or names a CRS
        pyproj cannot read.

    """
    if data is None:
        data = read_json_file(path)
    if not isinstance(data, dict) or data.get('type') != 'FeatureCollection':
        kind = data.get('type') if isinstance(data, dict) else None
        hint = ' (it is CityJSON: name it .city.json or .json)' if kind == 'CityJSON' else ''
        raise MapLoadError(f'map {path}: not a GeoJSON FeatureCollection{hint}')
    crs = _read_crs(data, path)
    transform = None if crs is None else lonlat_transform(crs)
    raw = data.get('features')
    if not isinstance(raw, list):
        raise MapLoadError(f'map {path}: FeatureCollection has no "features" list')
    features: List[SourceFeature] = []
    skipped: Counter = Counter()
    for index, feature in enumerate(raw):
        feature_id = _feature_id(feature, index)
        try:
            features.append(_read_feature(feature, feature_id, transform, parts))
        except _BadFeature as err:
            reason = str(err)
            LOGGER.info('%s skipped: %s', feature_id, reason)
            skipped[reason] += 1
    return features, skipped


def _read_crs(data: dict, path) -> Optional[pyproj.CRS]:
    """Return the file's CRS, or None for lon/lat."""
    crs = data.get('crs')
    if crs is None:
        return None
    name = None
    if isinstance(crs, dict) and isinstance(crs.get('properties'), dict):
        props = crs['properties']
        if crs.get('type') == 'name':
            name = props.get('name')
        elif crs.get('type') == 'EPSG' and isinstance(props.get('code'), (int, str)):
            name = f'EPSG:{props["code"]}'
    if not isinstance(name, str):
        raise MapLoadError(f'map {path}: crs {crs!r} cannot be read; give a named CRS '
                           '({"type": "name", "properties": {"name": "EPSG:3067"}}) or lon/lat '
                           'coordinates without a crs member')
    if _LONLAT_CRS.match(name.strip()):
        return None
    parsed = parse_crs(name.strip(), path)
    return None if is_lonlat(parsed) else parsed


def _feature_id(feature, index: int) -> str:
    if isinstance(feature, dict):
        props = feature.get('properties')
        for value in (feature.get('id'), props.get('id') if isinstance(props, dict) else None):
            if isinstance(value, str) or is_integer(value):
                return str(value)
    return f'feature/{index}'


def _read_feature(feature, feature_id: str, transform, parts: bool) -> SourceFeature:
    if not isinstance(feature, dict) or feature.get('type') != 'Feature':
        raise _BadFeature('not a feature')
    props = feature.get('properties')
    props = props if isinstance(props, dict) else {}
    tagged = 'building' in props or 'building:part' in props
    if props.get('building') == 'no' or (tagged and not is_building(props, parts)):
        raise _BadFeature('not a building')
    geometry = feature.get('geometry')
    if not isinstance(geometry, dict):
        raise _BadFeature('missing geometry')
    kind = geometry.get('type')
    coords = geometry.get('coordinates')
    if kind == 'Polygon':
        return SourceFeature(feature_id, _polygon(coords, transform), props, False)
    if kind == 'MultiPolygon':
        if not isinstance(coords, list):
            raise _BadFeature('invalid geometry')
        return SourceFeature(feature_id, shapely.MultiPolygon(
            [_polygon(p, transform) for p in coords]), props, True)
    raise _BadFeature('not a polygon')


def _polygon(rings, transform) -> shapely.Polygon:
    """Build a lon/lat polygon from GeoJSON rings, rejecting malformed ones."""
    if not isinstance(rings, list) or not rings:
        raise _BadFeature('invalid geometry')
    arrays = [_ring(r, transform) for r in rings]
    return shapely.Polygon(arrays[0], arrays[1:])


def _ring(ring, transform) -> np.ndarray:
    try:
        arr = np.asarray(ring)
    except ValueError:  # ragged
        raise _BadFeature('invalid coordinates') from None
    if arr.ndim != 2 or arr.shape[1] < 2 or arr.dtype.kind not in 'iuf':
        raise _BadFeature('invalid coordinates')
    arr = arr[:, :2].astype(float)
    if not np.all(np.isfinite(arr)):
        raise _BadFeature('invalid coordinates')
    if arr.shape[0] < 4:
        raise _BadFeature('invalid geometry')
    if not np.array_equal(arr[0], arr[-1]):
        raise _BadFeature('unclosed ring')
    if transform is not None:
        arr = transform(arr)
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr[:, 0]) > 180.0) \
            or np.any(np.abs(arr[:, 1]) > 90.0):
        raise _BadFeature('invalid coordinates')
    return arr
