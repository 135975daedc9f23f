"""Geodetic <-> ENU conversion against the WGS84 radii of curvature."""

import math

import numpy as np
import pytest
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import enu_to_geodetic, geodetic_to_enu, GeodeticOrigin

# WGS84 defining constants.
A_M = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)


def meridian_radius_m(lat_deg: float) -> float:
    """Return M(phi) = a (1 - e^2) / (1 - e^2 sin^2 phi)^1.5 [m]."""
    s = math.sin(math.radians(lat_deg))
    return A_M * (1.0 - E2) / (1.0 - E2 * s * s) ** 1.5


def normal_radius_m(lat_deg: float) -> float:
    """Return N(phi) = a / sqrt(1 - e^2 sin^2 phi) [m]."""
    s = math.sin(math.radians(lat_deg))
    return A_M / math.sqrt(1.0 - E2 * s * s)


ORIGINS = [GeodeticOrigin(60.1716, 24.9443, 0.0), GeodeticOrigin(24.4914, 54.3628, 12.0),
           GeodeticOrigin(-33.86, 151.21, 50.0), GeodeticOrigin(0.0, -179.99, 0.0)]


@pytest.mark.parametrize('origin', ORIGINS)
def test_round_trip(origin):
    rng = np.random.default_rng(7)
    lat = origin.lat_deg + rng.uniform(-0.05, 0.05, 500)
    lon = origin.lon_deg + rng.uniform(-0.05, 0.05, 500)
    lon = (lon + 180.0) % 360.0 - 180.0
    alt = rng.uniform(-50.0, 500.0, 500)
    x, y, z = geodetic_to_enu(lat, lon, alt, origin)
    lat2, lon2, alt2 = enu_to_geodetic(x, y, z, origin)
    assert np.max(np.abs(lat2 - lat)) < 1e-9
    dlon = (lon2 - lon + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(dlon)) < 1e-9
    assert np.max(np.abs(alt2 - alt)) < 1e-6


def test_origin_maps_to_zero():
    o = ORIGINS[0]
    x, y, z = geodetic_to_enu(o.lat_deg, o.lon_deg, o.alt_m, o)
    assert abs(float(x)) < 1e-9 and abs(float(y)) < 1e-9 and abs(float(z)) < 1e-9


@pytest.mark.parametrize('lat0', [0.0, 24.49, 45.0, 60.17, -70.0])
def test_100_m_north_matches_meridian_radius(lat0):
    origin = GeodeticOrigin(lat0, 10.0, 0.0)
    dlat_deg = math.degrees(100.0 / meridian_radius_m(lat0))
    x, y, _ = geodetic_to_enu(lat0 + dlat_deg, 10.0, 0.0, origin)
    # A 100 m meridian arc: its chord differs from the arc by s^3 / (24 M^2) ~ 1e-9 m and M
    # varies by < 1e-6 over it, far below 1 mm.
    assert abs(float(y) - 100.0) < 1e-3
    assert abs(float(x)) < 1e-6


@pytest.mark.parametrize('lat0', [0.0, 24.49, 45.0, 60.17, -70.0])
def test_100_m_east_matches_normal_radius(lat0):
    origin = GeodeticOrigin(lat0, 10.0, 0.0)
    n = normal_radius_m(lat0)
    p = n * math.cos(math.radians(lat0))  # radius of the parallel
    dlon = 100.0 / p
    x, y, _ = geodetic_to_enu(lat0, 10.0 + math.degrees(dlon), 0.0, origin)
    assert abs(float(x) - 100.0) < 1e-3
    # The parallel curves away from the tangent plane's east axis toward the pole:
    # north = sin(phi) p (1 - cos(dlon)) (exact for points on one parallel), ~1.4 mm at 60 N.
    expected_north = math.sin(math.radians(lat0)) * p * (1.0 - math.cos(dlon))
    assert abs(float(y) - expected_north) < 1e-6


@pytest.mark.parametrize('lat, lon, alt', [
    (math.nan, 24.9, 0.0), (60.0, math.nan, 0.0), (60.0, 24.9, math.inf),
    (91.0, 24.9, 0.0), (-90.5, 24.9, 0.0), (60.0, 181.0, 0.0)])
def test_bad_geodetic_input_raises(lat, lon, alt):
    with pytest.raises(InvalidInputError):
        geodetic_to_enu(lat, lon, alt, ORIGINS[0])
    with pytest.raises(InvalidInputError):
        geodetic_to_enu(np.array([60.0, lat]), np.array([24.9, lon]), np.array([0.0, alt]),
                        ORIGINS[0])


@pytest.mark.parametrize('lat, lon', [(91.0, 0.0), (math.nan, 0.0), (0.0, -180.5),
                                      (0.0, math.inf)])
def test_bad_origin_raises(lat, lon):
    with pytest.raises(InvalidInputError):
        GeodeticOrigin(lat, lon, 0.0)


def test_bad_values_are_named_with_their_range():
    with pytest.raises(InvalidInputError, match=r'^origin lat_deg must be a finite number in '
                                                r'\[-90, 90\] deg, got True$'):
        GeodeticOrigin(True, 0.0)
    with pytest.raises(InvalidInputError, match=r'^latitude must hold numbers in \[-90, 90\] deg'):
        geodetic_to_enu([60.0, 91.0], [24.9, 24.9], 0.0, ORIGINS[0])
    with pytest.raises(InvalidInputError, match=r'^longitude must be an array of finite numbers '
                                                r"\[deg\], got 'east'$"):
        geodetic_to_enu(60.0, 'east', 0.0, ORIGINS[0])
    with pytest.raises(InvalidInputError, match=r'^ENU z must hold finite numbers \[m\]'):
        enu_to_geodetic(0.0, 0.0, [0.0, math.inf], ORIGINS[0])


def test_bad_enu_input_raises():
    with pytest.raises(InvalidInputError):
        enu_to_geodetic(math.nan, 0.0, 0.0, ORIGINS[0])
