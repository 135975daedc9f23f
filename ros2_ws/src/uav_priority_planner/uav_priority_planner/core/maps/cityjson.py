"""
CityJSON reader (versions 1.0, 1.1 and 2.0): Building and BuildingPart objects -> prisms.

Each object of type ``Building`` or ``BuildingPart`` with a geometry is a building prism:

- its geometry is the one of highest LoD among its Solid, MultiSolid, CompositeSolid,
  MultiSurface and CompositeSurface geometries (templates, ``GeometryInstance``, are not
  read);
- vertices are ``vertices`` x ``transform.scale`` + ``transform.translate``, in the CRS of
  ``metadata.referenceSystem`` (an EPSG code or OGC URL/URN, read by pyproj, its horizontal
  part if compound); a file without one cannot be placed and is an error;
- the footprint is the 2D union of the projections of all its faces (every ring of every
  surface): it contains the ground surface and every overhang, so the prism never invents a
  line of sight; it is computed in the file's CRS and then transformed to lon/lat;
- the ground of a Building is the lowest z of its geometry (of its parts' if it has none);
  a BuildingPart stands on its parent Building's ground (its own lowest z without a parent);
  base = lowest z - ground (0 for a standing building), top = highest z - ground, in the
  CRS's vertical unit (metres).

Objects that cannot be used (bad vertex indices, no polygonal face, non-finite coordinates)
are skipped and counted; see :func:`uav_priority_planner.core.maps.load_map`.
"""

from collections import Counter
import os
from typing import Dict, List, Optional, Tuple

import numpy as np
import shapely

from .crs import parse_crs, to_lonlat
from .tags import Heights, LOGGER, SourceFeature
from ..errors import MapLoadError
from ..validate import is_integer

#: CityJSON versions read (major.minor).
VERSIONS = ('1.0', '1.1', '2.0')

#: Object types imported.
BUILDING_TYPES = ('Building', 'BuildingPart')

#: Geometry types read, with the nesting depth of their boundaries down to a surface.
_SURFACE_DEPTH = {'MultiSurface': 0, 'CompositeSurface': 0, 'Solid': 1, 'MultiSolid': 2,
                  'CompositeSolid': 2}


class _BadObject(Exception):
    """An object to skip; the message is the reason counted in ImportStats.skipped."""


def read_cityjson(path: os.PathLike, data) -> Tuple[List[SourceFeature], Counter]:
    """
    Read the buildings of a parsed CityJSON file.

    Parameters
    ----------
    path
        The file (for messages).
    data
        Its parsed JSON (a dict with ``"type": "CityJSON"``).

    Returns
    -------
    (list of SourceFeature, Counter)
        The buildings (lon/lat footprints, heights from the geometry) and the objects
        skipped, by reason.

    Raises
    ------
    MapLoadError
        If the file is not CityJSON of a known version, has no usable vertex list or
        transform, or no readable ``metadata.referenceSystem``.

    """
    if not isinstance(data, dict) or data.get('type') != 'CityJSON':
        raise MapLoadError(f'map {path}: not a CityJSON file (no "type": "CityJSON")')
    version = str(data.get('version', ''))
    if '.'.join(version.split('.')[:2]) not in VERSIONS:
        raise MapLoadError(f'map {path}: CityJSON version {version!r} is not supported '
                           f'(known: {", ".join(VERSIONS)})')
    vertices = _vertices(data, path)
    metadata = data.get('metadata') if isinstance(data.get('metadata'), dict) else {}
    if 'referenceSystem' not in metadata:
        raise MapLoadError(f'map {path}: CityJSON has no metadata.referenceSystem; the '
                           'buildings cannot be placed')
    crs = parse_crs(metadata['referenceSystem'], path)
    objects = data.get('CityObjects')
    if not isinstance(objects, dict):
        raise MapLoadError(f'map {path}: CityJSON has no "CityObjects" mapping')
    skipped: Counter = Counter()
    shapes: Dict[str, Tuple[shapely.Geometry, float, float]] = {}
    for key in sorted(objects, key=str):
        obj = objects[key]
        if not isinstance(obj, dict) or obj.get('type') not in BUILDING_TYPES:
            continue
        try:
            shape = _shape(obj, vertices)
        except _BadObject as err:
            _skip(skipped, key, str(err))
            continue
        if shape is not None:
            shapes[key] = shape
    features = []
    for key, (footprint, zmin, zmax) in shapes.items():
        ground = _ground(key, objects, shapes)
        heights = Heights(max(zmin - ground, 0.0), zmax - ground, 'geometry')
        geometry = to_lonlat(footprint, crs)
        parts = shapely.get_parts(geometry)
        if not np.all(np.isfinite(shapely.get_coordinates(geometry))):
            _skip(skipped, key, 'invalid coordinates')
            continue
        features.append(SourceFeature(str(key), geometry, {}, len(parts) > 1, heights))
    return features, skipped


def _skip(skipped: Counter, key, reason: str) -> None:
    LOGGER.info('%s skipped: %s', key, reason)
    skipped[reason] += 1


def _vertices(data: dict, path) -> np.ndarray:
    raw = data.get('vertices')
    try:
        verts = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise MapLoadError(f'map {path}: CityJSON "vertices" is not a list of [x, y, z]') \
            from None
    if verts.ndim != 2 or verts.shape[1] != 3:
        if verts.size == 0:
            return np.zeros((0, 3))
        raise MapLoadError(f'map {path}: CityJSON "vertices" is not a list of [x, y, z]')
    transform = data.get('transform')
    if transform is not None:
        try:
            scale = np.asarray(transform['scale'], dtype=float).reshape(3)
            translate = np.asarray(transform['translate'], dtype=float).reshape(3)
        except (KeyError, TypeError, ValueError):
            raise MapLoadError(f'map {path}: CityJSON "transform" needs 3 scale and 3 '
                               'translate numbers') from None
        if not (np.all(np.isfinite(scale)) and np.all(np.isfinite(translate))):
            raise MapLoadError(f'map {path}: CityJSON "transform" is not finite')
        verts = verts * scale + translate
    return verts


def _lod(geometry: dict) -> float:
    try:
        return float(str(geometry.get('lod', 0)))
    except ValueError:
        return 0.0


def _shape(obj: dict, vertices: np.ndarray) -> Optional[Tuple[shapely.Geometry, float, float]]:
    """Return (footprint in the file's CRS, lowest z, highest z), or None without geometry."""
    geometries = [g for g in obj.get('geometry') or [] if isinstance(g, dict)
                  and g.get('type') in _SURFACE_DEPTH]
    if not geometries:
        if obj.get('geometry'):
            raise _BadObject('unsupported geometry')
        return None
    geometry = max(geometries, key=_lod)
    surfaces = _surfaces(geometry.get('boundaries'), _SURFACE_DEPTH[geometry['type']])
    polys, used = [], []
    for surface in surfaces:
        rings = []
        for ring in surface:
            idx = _indices(ring, len(vertices))
            used.append(idx)
            if len(idx) >= 3:
                rings.append(vertices[idx, :2])
        if rings:
            poly = shapely.Polygon(rings[0], rings[1:])
            if not poly.is_valid:
                poly = shapely.make_valid(poly)
            if poly.area > 0.0:
                polys.append(poly)
    if not used:
        raise _BadObject('invalid geometry')
    z = vertices[np.concatenate(used), 2]
    if not (np.all(np.isfinite(z)) and polys):
        raise _BadObject('invalid geometry' if polys else 'no polygonal face')
    footprint = shapely.union_all(polys)
    if not np.all(np.isfinite(shapely.get_coordinates(footprint))):
        raise _BadObject('invalid coordinates')
    return footprint, float(z.min()), float(z.max())


def _surfaces(boundaries, depth: int) -> list:
    """Flatten solid/shell nesting down to a list of surfaces (each a list of rings)."""
    items = boundaries if isinstance(boundaries, list) else []
    for _ in range(depth):
        items = [s for group in items if isinstance(group, list) for s in group]
    return [s for s in items if isinstance(s, list)]


def _indices(ring, n: int) -> np.ndarray:
    if not isinstance(ring, list) or not all(is_integer(i) for i in ring):
        raise _BadObject('invalid geometry')
    idx = np.asarray(ring, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise _BadObject('vertex index out of range')
    return idx


def _ground(key, objects: dict, shapes: dict) -> float:
    """Return the ground elevation a building or part stands on (see the module doc)."""
    obj = objects[key]
    if obj.get('type') == 'BuildingPart':
        for parent in obj.get('parents') or []:
            if parent in objects and objects[parent].get('type') == 'Building':
                return _building_ground(parent, objects, shapes, key)
        return shapes[key][1]
    return _building_ground(key, objects, shapes, key)


def _building_ground(key, objects: dict, shapes: dict, fallback) -> float:
    if key in shapes:
        return shapes[key][1]
    lows = [shapes[c][1] for c in objects[key].get('children') or [] if c in shapes]
    return min(lows) if lows else shapes[fallback][1]
