"""
Geodetic <-> local ENU conversion, in one place.

The local frame is East-North-Up in metres (REP 103) on the WGS84 ellipsoid, tangent at a
geodetic origin. Conversions are exact (pymap3d's ellipsoidal formulas), vectorized.
"""

from dataclasses import dataclass

import numpy as np
import pymap3d

from .validate import finite_array, real

_WGS84 = pymap3d.Ellipsoid.from_name('wgs84')


@dataclass(frozen=True)
class GeodeticOrigin:
    """
    Geodetic origin of a local ENU frame (WGS84).

    Parameters
    ----------
    lat_deg
        Latitude [deg], in [-90, 90].
    lon_deg
        Longitude [deg], in [-180, 180].
    alt_m
        Ellipsoidal height [m] of the frame's z = 0.

    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name, lo, hi, unit in (('lat_deg', -90.0, 90.0, 'deg'),
                                   ('lon_deg', -180.0, 180.0, 'deg'), ('alt_m', -1e4, 1e5, 'm')):
            object.__setattr__(self, name, real(getattr(self, name), f'origin {name}', lo=lo,
                                                hi=hi, unit=unit))

    def to_dict(self) -> dict:
        """Return the origin as a plain dict (the plan file's ``origin``)."""
        return {'lat_deg': self.lat_deg, 'lon_deg': self.lon_deg, 'alt_m': self.alt_m}


def geodetic_to_enu(lat_deg, lon_deg, alt_m, origin: GeodeticOrigin):
    """
    Convert WGS84 geodetic coordinates to local ENU metres about ``origin``.

    Parameters
    ----------
    lat_deg, lon_deg
        Latitude and longitude [deg], scalars or arrays of one shape.
    alt_m
        Ellipsoidal height [m], scalar or the same shape.
    origin
        Origin of the local frame.

    Returns
    -------
    tuple of ndarray
        (x_m, y_m, z_m): east, north, up [m].

    Raises
    ------
    InvalidInputError
        If a coordinate is not finite or a latitude/longitude is out of range.

    """
    lat = finite_array(lat_deg, 'latitude', None, lo=-90.0, hi=90.0, unit='deg')
    lon = finite_array(lon_deg, 'longitude', None, lo=-180.0, hi=180.0, unit='deg')
    alt = finite_array(alt_m, 'ellipsoidal height', None, unit='m')
    x, y, z = pymap3d.geodetic2enu(lat, lon, alt, origin.lat_deg, origin.lon_deg, origin.alt_m,
                                   ell=_WGS84, deg=True)
    return np.asarray(x), np.asarray(y), np.asarray(z)


def enu_to_geodetic(x_m, y_m, z_m, origin: GeodeticOrigin):
    """
    Convert local ENU metres about ``origin`` to WGS84 geodetic coordinates.

    Parameters
    ----------
    x_m, y_m, z_m
        East, north, up [m], scalars or arrays of one shape.
    origin
        Origin of the local frame.

    Returns
    -------
    tuple of ndarray
        (lat_deg, lon_deg, alt_m).

    Raises
    ------
    InvalidInputError
        If a coordinate is not finite.

    """
    x, y, z = (finite_array(v, f'ENU {name}', None, unit='m')
               for v, name in ((x_m, 'x'), (y_m, 'y'), (z_m, 'z')))
    lat, lon, alt = pymap3d.enu2geodetic(x, y, z, origin.lat_deg, origin.lon_deg, origin.alt_m,
                                         ell=_WGS84, deg=True)
    return np.asarray(lat), np.asarray(lon), np.asarray(alt)


def mission_geodetic_to_enu(lat_deg, lon_deg, z_m, origin: GeodeticOrigin,
                            what: str = 'position') -> np.ndarray:
    """
    Return (n, 3) map-frame positions of points given as latitude, longitude and map z.

    The inverse of the mission's convention (:mod:`.mission`): latitude and longitude are
    those of the exact ENU point (:func:`enu_to_geodetic`), the altitude is the map z (no
    Earth curvature). The horizontal position is found at the point's ellipsoidal height,
    itself computed from a first estimate (one correction; the horizontal position depends on
    the height by the height times distance / Earth radius).

    Parameters
    ----------
    lat_deg, lon_deg
        Latitude and longitude [deg], (n,).
    z_m
        Height in the map frame [m], (n,).
    origin
        Origin of the map frame.
    what
        What the points are, for the error message.

    Raises
    ------
    InvalidInputError
        If a value is not finite or out of range (the message names ``what`` and the array).

    """
    z = finite_array(np.atleast_1d(z_m), f'{what} z_m', (None,), unit='m')
    n = z.shape[0]
    lat = finite_array(np.atleast_1d(lat_deg), f'{what} lat_deg', (n,), lo=-90.0, hi=90.0,
                       unit='deg')
    lon = finite_array(np.atleast_1d(lon_deg), f'{what} lon_deg', (n,), lo=-180.0, hi=180.0,
                       unit='deg')
    x, y, _ = geodetic_to_enu(lat, lon, z + origin.alt_m, origin)
    _, _, height = enu_to_geodetic(x, y, z, origin)
    x, y, _ = geodetic_to_enu(lat, lon, height, origin)
    return np.column_stack([np.reshape(x, -1), np.reshape(y, -1), z])
