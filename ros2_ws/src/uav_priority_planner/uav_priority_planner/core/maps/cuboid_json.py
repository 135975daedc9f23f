"""
The project's own cuboid file: an ObstacleMap's cuboids and origin as JSON, read and written.

Format (``version`` 1)::

    {"format": "uav-priority-planner/cuboids", "version": 1,
     "origin": {"lat_deg": 60.17, "lon_deg": 24.95, "alt_m": 0.0},
     "cuboids": [{"id": "way/123", "center_x_m": 1.5, "center_y_m": -2.0, "length_m": 20.0,
                  "width_m": 10.0, "yaw_rad": 0.3, "base_m": 0.0, "top_m": 25.0}, ...]}

Positions are in the ENU frame of ``origin`` [m]; ``yaw_rad`` turns the cuboid's length axis
from east, counter-clockwise. Numbers are written with Python's shortest round-trip repr, so
reading a written file gives the same cuboids bit for bit. A cuboid entry that is malformed
is skipped and counted (``ObstacleMap.stats.skipped``); a file with no usable cuboid is an
error.
"""

from collections import Counter
import json
import math
import os
import pathlib
from typing import Optional

import numpy as np
import shapely

from .tags import LOGGER
from ..constants import MIN_CUBOID_SIDE_M
from ..errors import InvalidInputError, MapLoadError
from ..frames import enu_to_geodetic, geodetic_to_enu, GeodeticOrigin
from ..obstacles import CuboidSet, ImportStats, ObstacleMap, valid_heights
from ..validate import is_integer, is_real

#: Value of the file's ``format`` member.
CUBOID_FORMAT = 'uav-priority-planner/cuboids'

#: The format version this module writes and reads.
CUBOID_VERSION = 1

#: Fields of one cuboid, in file order (besides ``id``).
FIELDS = ('center_x_m', 'center_y_m', 'length_m', 'width_m', 'yaw_rad', 'base_m', 'top_m')


def write_cuboid_json(obstacle_map: ObstacleMap, path: os.PathLike) -> pathlib.Path:
    """
    Write a map's cuboids and origin as a cuboid JSON file.

    Parameters
    ----------
    obstacle_map
        The map.
    path
        File to write (conventionally ``*.cuboids.json``).

    Returns
    -------
    pathlib.Path
        The path written.

    """
    c = obstacle_map.cuboids
    rows = []
    for i in range(len(c)):
        row = {'id': c.building_ids[i]}
        values = (c.center_xy_m[i, 0], c.center_xy_m[i, 1], c.length_m[i], c.width_m[i],
                  c.yaw_rad[i], c.base_m[i], c.top_m[i])
        row.update((k, float(v)) for k, v in zip(FIELDS, values))
        rows.append(row)
    data = {'format': CUBOID_FORMAT, 'version': CUBOID_VERSION,
            'origin': obstacle_map.origin.to_dict(), 'cuboids': rows}
    path = pathlib.Path(path)
    path.write_text(json.dumps(data, indent=1) + '\n', encoding='utf-8')
    return path


def is_cuboid_json(data) -> bool:
    """Return whether parsed JSON claims to be a cuboid file."""
    return isinstance(data, dict) and data.get('format') == CUBOID_FORMAT


def read_cuboid_json(path: os.PathLike, data,
                     origin: Optional[GeodeticOrigin] = None) -> ObstacleMap:
    """
    Build an ObstacleMap from a parsed cuboid JSON file.

    Parameters
    ----------
    path
        The file (for messages and ``ObstacleMap.source``).
    data
        Its parsed JSON.
    origin
        Map origin wanted; None: the file's. If it differs from the file's, each cuboid's
        corners are carried to the new frame through geodetic coordinates and covered by
        their minimum rotated rectangle (conservative).

    Returns
    -------
    ObstacleMap
        The cuboids (no buildings); ``stats`` counts the cuboids and the entries skipped.

    Raises
    ------
    MapLoadError
        If the format, version or origin is wrong, or no cuboid is usable.

    """
    if not is_cuboid_json(data):
        raise MapLoadError(f'map {path}: not a {CUBOID_FORMAT} file')
    if data.get('version') != CUBOID_VERSION:
        raise MapLoadError(f'map {path}: {CUBOID_FORMAT} version {data.get("version")!r} is '
                           f'not supported (this reader knows version {CUBOID_VERSION})')
    raw_origin = data.get('origin')
    try:
        file_origin = GeodeticOrigin(raw_origin['lat_deg'], raw_origin['lon_deg'],
                                     raw_origin.get('alt_m', 0.0))
    except (TypeError, KeyError, AttributeError, InvalidInputError) as err:
        raise MapLoadError(f'map {path}: bad "origin" {raw_origin!r}: need lat_deg, lon_deg '
                           f'(and alt_m): {err}') from err
    raw = data.get('cuboids')
    if not isinstance(raw, list):
        raise MapLoadError(f'map {path}: no "cuboids" list')
    rows, ids = [], []
    skipped: Counter = Counter()
    for index, entry in enumerate(raw):
        name = entry.get('id') if isinstance(entry, dict) else None
        name = str(name) if isinstance(name, str) or is_integer(name) else f'cuboid/{index}'
        try:
            rows.append(_row(entry))
            ids.append(name)
        except ValueError as err:
            LOGGER.info('map %s: %s skipped: %s', path, name, err)
            skipped[str(err)] += 1
    if not rows:
        detail = ', '.join(f'{n} {r}' for r, n in sorted(skipped.items())) or 'none in the file'
        raise MapLoadError(f'map {path}: no usable cuboid (skipped: {detail})')
    r = np.array(rows, dtype=float)
    map_origin = file_origin if origin is None else origin
    if map_origin != file_origin:
        r = _reframe(r, file_origin, map_origin)
    cuboids = CuboidSet(r[:, :2], r[:, 2], r[:, 3], r[:, 4], r[:, 5], r[:, 6], tuple(ids))
    if skipped:
        LOGGER.warning('map %s: %d cuboids read, skipped %s', path, len(rows), dict(skipped))
    return ObstacleMap(map_origin, cuboids, str(path), (),
                       ImportStats(skipped=dict(skipped), cuboids=len(rows)))


def _row(entry) -> list:
    if not isinstance(entry, dict):
        raise ValueError('not an object')
    values = []
    for key in FIELDS:
        value = entry.get(key)
        if not is_real(value):
            raise ValueError(f'missing or non-numeric {key}')
        if not math.isfinite(value):
            raise ValueError(f'non-finite {key}')
        values.append(float(value))
    if values[2] <= 0.0 or values[3] <= 0.0:
        raise ValueError('length_m and width_m must be > 0')
    if not valid_heights(values[5], values[6]):
        raise ValueError('invalid height')
    return values


def _reframe(r: np.ndarray, src: GeodeticOrigin, dst: GeodeticOrigin) -> np.ndarray:
    """Carry cuboid rows from the ENU frame of ``src`` to that of ``dst``."""
    c = CuboidSet(r[:, :2], r[:, 2], r[:, 3], r[:, 4], r[:, 5], r[:, 6])
    corners = c.corners_xy()
    lat, lon, _ = enu_to_geodetic(corners[..., 0], corners[..., 1], 0.0, src)
    x, y, _ = geodetic_to_enu(lat, lon, 0.0, dst)
    rects = shapely.minimum_rotated_rectangle(shapely.multipoints(np.stack([x, y], -1)))
    out = r.copy()
    for i, rect in enumerate(rects):
        ring = np.asarray(rect.exterior.coords)[:4]
        e1, e2 = ring[1] - ring[0], ring[2] - ring[1]
        out[i, 0:2] = ring.mean(axis=0)
        out[i, 2] = max(float(np.hypot(*e1)), MIN_CUBOID_SIDE_M)
        out[i, 3] = max(float(np.hypot(*e2)), MIN_CUBOID_SIDE_M)
        out[i, 4] = math.atan2(e1[1], e1[0])
    return out
