"""
The airspace among the buildings: flight levels and the footprints grown by the clearance.

At a flight level h the vehicle must keep ``clearance_m`` from every obstacle, horizontally
and vertically (:mod:`core.safety`). The obstacles that matter there are the cuboids whose
height range comes within the clearance of h; each one's footprint, grown by the clearance
(plus ``TRANSIT_MARGIN_M``) on every side, is a rectangle the vehicle stays out of. The grown
rectangle contains the round buffer of the footprint, so staying out of it keeps the
clearance; its corners are the convex vertices of the transit graph
(:class:`core.geometry.visibility.PlanarVisibility`).
"""

import numpy as np
import shapely

from .constants import TRANSIT_MARGIN_M
from .errors import InvalidInputError
from .obstacles import CuboidSet
from .validate import integer, real

#: Automatic service levels closer than this to the ceiling are dropped [m]: a level a few
#: metres below another changes no service region that matters.
MIN_LEVEL_GAP_M = 10.0


def near_band(cuboids: CuboidSet, z_lo_m: float, z_hi_m: float,
              clearance_m: float) -> np.ndarray:
    """
    Return the indices of the cuboids within the clearance of the height band [z_lo, z_hi].

    A cuboid matters when its range [base, top] comes closer than ``clearance_m`` (plus the
    margin) to the band: top > z_lo - c and base < z_hi + c.
    """
    pad = clearance_m + TRANSIT_MARGIN_M
    return np.flatnonzero((cuboids.top_m > z_lo_m - pad) & (cuboids.base_m < z_hi_m + pad))


def grown_corners(cuboids: CuboidSet, index: np.ndarray, clearance_m: float) -> np.ndarray:
    """
    Return the footprint corners of cuboids ``index`` grown by the clearance and the margin.

    Returns
    -------
    (k, 4, 2) float
        Counter-clockwise corners, map frame [m].

    """
    idx = np.asarray(index, dtype=int)
    g = 2.0 * (clearance_m + TRANSIT_MARGIN_M)
    grown = CuboidSet(cuboids.center_xy_m[idx], cuboids.length_m[idx] + g,
                      cuboids.width_m[idx] + g, cuboids.yaw_rad[idx], cuboids.base_m[idx],
                      cuboids.top_m[idx], tuple(cuboids.building_ids[i] for i in idx))
    return grown.corners_xy()


def keep_out(cuboids: CuboidSet, altitude_m: float, clearance_m: float) -> shapely.Geometry:
    """
    Return the union of the grown footprints the vehicle must stay out of at one altitude.

    Returns
    -------
    shapely.Geometry
        A (multi)polygon in the map frame [m]; empty when no obstacle is near the altitude.

    """
    corners = grown_corners(cuboids, near_band(cuboids, altitude_m, altitude_m, clearance_m),
                            clearance_m)
    if not len(corners):
        return shapely.Polygon()
    return shapely.union_all(shapely.polygons(corners))


def flight_levels(altitude_m: float, ceiling_m: float, count: int) -> tuple:
    """
    Return the transit levels: the service altitude, then evenly spaced up to the ceiling.

    A leg between two service points may climb to a higher level to fly over the blocks
    that are in the way at the service altitude (a higher level has no more obstacles).

    Parameters
    ----------
    altitude_m
        Service altitude [m], at most the ceiling.
    ceiling_m
        Highest level [m].
    count
        Levels wanted, >= 1 (one when the altitude is the ceiling).

    Raises
    ------
    InvalidInputError
        If the altitude is above the ceiling or the count is < 1.

    """
    altitude_m = real(altitude_m, 'altitude_m', unit='m')
    ceiling_m = real(ceiling_m, 'ceiling_m', unit='m')
    count = integer(count, 'transit_levels', lo=1)
    if altitude_m > ceiling_m:
        raise InvalidInputError(f'altitude_m {altitude_m:g} m is above the ceiling '
                                f'{ceiling_m:g} m')
    if count == 1 or altitude_m == ceiling_m:
        return (altitude_m,)
    return tuple(float(h) for h in np.linspace(altitude_m, ceiling_m, count))


def service_levels(cuboids: CuboidSet, ceiling_m: float, floor_m: float, clearance_m: float,
                   count: int) -> tuple:
    """
    Return the automatic service altitudes: the ceiling and up to ``count - 1`` below it.

    The lowest is just above every roof that stays under the ceiling's band (the tallest
    such roof + the clearance + the margin), and not below the floor: there only the towers
    that rise into the ceiling's band are obstacles, as at the ceiling, while the service
    disks are wider. The others are evenly spaced up to the ceiling. When the lowest is
    within ``MIN_LEVEL_GAP_M`` of the ceiling, the ceiling alone.

    Parameters
    ----------
    cuboids
        The obstacles.
    ceiling_m, floor_m
        The airspace [m].
    clearance_m
        The clearance [m].
    count
        Levels wanted, >= 1.

    Returns
    -------
    tuple of float
        Increasing altitudes [m], the ceiling last.

    """
    count = integer(count, 'service_levels', lo=1)
    pad = clearance_m + TRANSIT_MARGIN_M
    tops = np.asarray(cuboids.top_m, dtype=float)
    under = tops[tops <= ceiling_m - pad]
    low = max(float(floor_m), (float(under.max()) + pad + TRANSIT_MARGIN_M) if under.size
              else float(floor_m))
    if count == 1 or ceiling_m - low < MIN_LEVEL_GAP_M:
        return (float(ceiling_m),)
    return tuple(float(h) for h in np.linspace(low, ceiling_m, count))
