"""
GeoJSON reader: a FeatureCollection of building footprints in EPSG:4326 (lon, lat).

Each Polygon or MultiPolygon feature is a building, with OSM-style properties (``height``,
``building:levels``, ``min_height``, ``building:min_level``). A feature whose geometry is
missing or malformed is skipped and counted by reason. This module only reads; see
:func:`uav_priority_planner.core.maps.load_map`.
"""

from collections import Counter
import json
import os
import re
from typing import List, Optional, Tuple

import numpy as np
import shapely

from .tags import LOGGER, SourceFeature
from ..errors import MapLoadError

#: ``crs`` names accepted as lon/lat WGS84 (RFC 7946 has no ``crs``: its absence means this).
_LONLAT_CRS = re.compile(
    r'^(?:urn:ogc:def:crs:(?:OGC:1\.3:|OGC::)?CRS84|(?:OGC:)?CRS84|'
    r'urn:ogc:def:crs:EPSG:[\d.]*:4326|EPSG:+4326|'
    r'https?://www\.opengis\.net/def/crs/(?:OGC/1\.3/CRS84|EPSG/0/4326))$', re.IGNORECASE)


class _BadFeature(Exception):
    """A feature to skip; the message is the reason counted in ImportStats.skipped."""


def read_geojson(path: os.PathLike) -> Tuple[List[SourceFeature], Counter]:
    """
    Read the building footprints of a GeoJSON file.

    Parameters
    ----------
    path
        The file (UTF-8 JSON).

    Returns
    -------
    (list of SourceFeature, Counter)
        The buildings (lon/lat) and the features skipped, by reason.

    Raises
    ------
    MapLoadError
        If the file cannot be read, is not JSON, is not a FeatureCollection or names a CRS
        other than EPSG:4326 / CRS84.

    """
    try:
        with open(path, encoding='utf-8') as src:
            data = json.load(src)
    except OSError as err:
        raise MapLoadError(f'map {path}: cannot read: {err.strerror}') from err
    except UnicodeDecodeError as err:
        raise MapLoadError(f'map {path}: not a GeoJSON file (not UTF-8 text)') from err
    except json.JSONDecodeError as err:
        raise MapLoadError(f'map {path}: not valid JSON: {err}') from err
    if not isinstance(data, dict) or data.get('type') != 'FeatureCollection':
        raise MapLoadError(f'map {path}: not a GeoJSON FeatureCollection')
    _check_crs(data, path)
    raw = data.get('features')
    if not isinstance(raw, list):
        raise MapLoadError(f'map {path}: FeatureCollection has no "features" list')
    features: List[SourceFeature] = []
    skipped: Counter = Counter()
    for index, feature in enumerate(raw):
        feature_id = _feature_id(feature, index)
        try:
            features.append(_read_feature(feature, feature_id))
        except _BadFeature as err:
            reason = str(err)
            LOGGER.info('%s skipped: %s', feature_id, reason)
            skipped[reason] += 1
    return features, skipped


def _check_crs(data: dict, path) -> None:
    crs = data.get('crs')
    if crs is None:
        return
    name: Optional[str] = None
    if isinstance(crs, dict) and isinstance(crs.get('properties'), dict):
        name = crs['properties'].get('name')
    if not isinstance(name, str) or not _LONLAT_CRS.match(name.strip()):
        raise MapLoadError(
            f'map {path}: crs {name if isinstance(name, str) else crs!r} is not supported; '
            'give lon/lat coordinates in EPSG:4326 (CRS84)')


def _feature_id(feature, index: int) -> str:
    if isinstance(feature, dict):
        props = feature.get('properties')
        for value in (feature.get('id'), props.get('id') if isinstance(props, dict) else None):
            if isinstance(value, (str, int)) and not isinstance(value, bool):
                return str(value)
    return f'feature/{index}'


def _read_feature(feature, feature_id: str) -> SourceFeature:
    if not isinstance(feature, dict) or feature.get('type') != 'Feature':
        raise _BadFeature('not a feature')
    props = feature.get('properties')
    props = props if isinstance(props, dict) else {}
    if props.get('building') == 'no':
        raise _BadFeature('not a building')
    geometry = feature.get('geometry')
    if not isinstance(geometry, dict):
        raise _BadFeature('missing geometry')
    kind = geometry.get('type')
    coords = geometry.get('coordinates')
    if kind == 'Polygon':
        return SourceFeature(feature_id, _polygon(coords), props, False)
    if kind == 'MultiPolygon':
        if not isinstance(coords, list):
            raise _BadFeature('invalid geometry')
        return SourceFeature(feature_id, shapely.MultiPolygon([_polygon(p) for p in coords]),
                             props, True)
    raise _BadFeature('not a polygon')


def _polygon(rings) -> shapely.Polygon:
    """Build a lon/lat polygon from GeoJSON rings, rejecting malformed ones."""
    if not isinstance(rings, list) or not rings:
        raise _BadFeature('invalid geometry')
    arrays = [_ring(r) for r in rings]
    return shapely.Polygon(arrays[0], arrays[1:])


def _ring(ring) -> np.ndarray:
    try:
        arr = np.asarray(ring)
    except ValueError:  # ragged
        raise _BadFeature('invalid coordinates') from None
    if arr.ndim != 2 or arr.shape[1] < 2 or arr.dtype.kind not in 'iuf':
        raise _BadFeature('invalid coordinates')
    arr = arr[:, :2].astype(float)
    if not np.all(np.isfinite(arr)) or np.any(np.abs(arr[:, 0]) > 180.0) \
            or np.any(np.abs(arr[:, 1]) > 90.0):
        raise _BadFeature('invalid coordinates')
    if arr.shape[0] < 4:
        raise _BadFeature('invalid geometry')
    if not np.array_equal(arr[0], arr[-1]):
        raise _BadFeature('unclosed ring')
    return arr
