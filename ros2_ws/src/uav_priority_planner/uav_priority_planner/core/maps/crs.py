"""
Coordinate reference systems of map files (pyproj): any CRS -> lon/lat WGS84.

The importers bring every footprint to lon/lat (EPSG:4326, x = lon, y = lat) and leave the
projection to the local ENU frame to :mod:`..frames`, the one geodetic module. A compound
CRS (horizontal + vertical, e.g. EPSG:7415) is reduced to its horizontal part: heights are
taken as metres above the file's own ground, never transformed.
"""

import os
from typing import Callable

import numpy as np
import pyproj
import shapely

from ..errors import MapLoadError
from ..validate import is_integer

_WGS84 = pyproj.CRS.from_epsg(4326)


def parse_crs(text, path: os.PathLike) -> pyproj.CRS:
    """
    Read a CRS name as pyproj does (``EPSG:3067``, ``urn:ogc:def:crs:EPSG::32640``, OGC URLs).

    Parameters
    ----------
    text
        The CRS as written in the file.
    path
        The file (for the error message).

    Returns
    -------
    pyproj.CRS
        The CRS (its horizontal part if compound).

    Raises
    ------
    MapLoadError
        If pyproj cannot read it; the message names the file and the CRS.

    """
    if not (isinstance(text, str) or is_integer(text)):
        raise MapLoadError(f'map {path}: CRS {text!r} is not a CRS name')
    try:
        crs = pyproj.CRS.from_user_input(text)
    except pyproj.exceptions.CRSError as err:
        raise MapLoadError(f'map {path}: CRS {text!r} cannot be read by pyproj: {err}') from err
    if crs.is_compound and crs.sub_crs_list:
        crs = crs.sub_crs_list[0]
    if crs.is_vertical:
        raise MapLoadError(f'map {path}: CRS {text!r} is vertical only; a horizontal CRS is '
                           'needed')
    return crs


def is_lonlat(crs: pyproj.CRS) -> bool:
    """Return whether ``crs`` is WGS84 lon/lat already (EPSG:4326 or OGC CRS84)."""
    return crs.is_geographic and crs.equals(_WGS84, ignore_axis_order=True)


def lonlat_transform(crs: pyproj.CRS) -> Callable[[np.ndarray], np.ndarray]:
    """
    Return a function mapping (n, 2) coordinates of ``crs`` (x/easting first) to lon/lat.

    Points the transformation cannot map come out as inf or NaN; the caller rejects them.
    """
    transformer = pyproj.Transformer.from_crs(crs, _WGS84, always_xy=True)

    def apply(xy: np.ndarray) -> np.ndarray:
        lon, lat = transformer.transform(xy[:, 0], xy[:, 1], errcheck=False)
        return np.column_stack([np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)])

    return apply


def to_lonlat(geometry, crs: pyproj.CRS):
    """Return ``geometry`` (shapely, in ``crs``) in lon/lat; unchanged if already lon/lat."""
    if is_lonlat(crs):
        return geometry
    return shapely.transform(geometry, lonlat_transform(crs))
