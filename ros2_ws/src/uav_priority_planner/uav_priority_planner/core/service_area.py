"""
Service areas: where the UAV, at a fixed altitude, meets a user's QoS (the paper's Alg. 2, 3).

A UAV position X serves user U (Algorithm 2) when |X - U| <= d_max(w_U) and the segment
X-U has line of sight. Algorithm 3 evaluates this on a grid at altitude z_u over the square
that bounds the user's service disk, giving the matrix S_u,i of valid points.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
import shapely

from .config import LinkConfig
from .constants import BOUNDARY_CHECK_M
from .errors import InvalidInputError
from .geometry.los import LosIndex
from .link import d_max_m
from .regions import polygonal, rasterize, service_region, ServiceRegion
from .users import GroundUser
from .validate import choice, real

#: How a grid is evaluated: the exact region rasterized, or Algorithm 2 at every node.
GRID_METHODS = ('region', 'paper')

#: Why an area is empty when every point with line of sight is too close to a building.
_CROWDED = ('every point with line of sight at the flight altitude is within the clearance '
            'of a building')


def valid_service_points(uav_xyz_m, user: GroundUser, d_max: float, los: LosIndex) -> np.ndarray:
    """
    Return which UAV positions serve ``user`` (the paper's Algorithm 2, batched).

    Parameters
    ----------
    uav_xyz_m : (n, 3) float
        Candidate UAV positions, ENU [m].
    user
        The user.
    d_max
        The user's largest service distance [m].
    los
        Line-of-sight index of the map.

    Returns
    -------
    (n,) bool
        True where the distance bound holds and the line of sight is clear.

    """
    pts = np.atleast_2d(np.asarray(uav_xyz_m, dtype=float))
    u = user.position()
    ok = np.linalg.norm(pts - u, axis=1) <= d_max
    idx = np.flatnonzero(ok)
    if idx.size:
        ok[idx] = ~los.blocked(pts[idx], np.broadcast_to(u, (idx.size, 3)))
    return ok


@dataclass(frozen=True)
class ServiceArea:
    """
    One user's service area at one altitude: the paper's matrix S_u,i and its valid points.

    Parameters
    ----------
    user
        The user.
    d_max_m
        Its largest service distance [m].
    altitude_m
        UAV altitude of the grid (map frame) [m].
    grid_min_xy_m : (2,) float
        Position of grid node (0, 0) [m].
    spacing_m
        Grid spacing, equal in x and y [m].
    mask : (M_x, M_y) bool
        s_u,i(m_x, m_y): whether node (m_x, m_y) is a valid service point.
    reason
        Why the area is empty (None when it is not).
    region
        The exact service region the grid rasterizes (None for the literal Algorithm 3).

    """

    user: GroundUser
    d_max_m: float
    altitude_m: float
    grid_min_xy_m: np.ndarray
    spacing_m: float
    mask: np.ndarray
    reason: Optional[str] = None
    region: Optional[ServiceRegion] = None

    @property
    def points_xyz_m(self) -> np.ndarray:
        """Return the valid service points, (k, 3) ENU [m]."""
        ij = np.argwhere(self.mask)
        xy = self.grid_min_xy_m + ij * self.spacing_m
        return np.column_stack([xy, np.full(len(xy), self.altitude_m)])

    @property
    def empty(self) -> bool:
        """Return True when no grid node is valid."""
        return not bool(self.mask.any())

    @property
    def altitudes_m(self) -> tuple:
        """Return the one altitude of the area [m], as :class:`ServiceAreaStack` does."""
        return (self.altitude_m,)

    def grid_nodes(self) -> tuple:
        """
        Return every grid node, valid or not, and which are valid (the GA's chromosome).

        Returns
        -------
        tuple
            (nodes (M_x M_y, 3) ENU [m] in row-major order of ``mask``, valid (M_x M_y,)
            bool).

        """
        ij = np.argwhere(np.ones(self.mask.shape, dtype=bool))      # row-major = mask.ravel()
        xy = np.asarray(self.grid_min_xy_m, dtype=float) + ij * self.spacing_m
        return (np.column_stack([xy, np.full(len(xy), self.altitude_m)]).reshape(-1, 3),
                self.mask.ravel().copy())


@dataclass(frozen=True)
class ServiceAreaStack:
    """
    One user's service areas at several altitudes: the UAV may serve it from any of them.

    It offers what the optimizers read of a :class:`ServiceArea` (``user``, ``d_max_m``,
    ``points_xyz_m``, ``empty``, ``reason``, ``grid_nodes``) over all the levels. Its
    ``region`` is None: a path that changes level is not at one region's altitude, so
    service on the way is found by sampling the path with Algorithm 2
    (:func:`core.optimize.en_route.first_service_on_path`).

    Parameters
    ----------
    levels
        The user's ServiceArea at each altitude, lowest first (same user).

    """

    levels: tuple

    def __post_init__(self) -> None:
        object.__setattr__(self, 'levels', tuple(self.levels))
        if not self.levels or len({id(a.user) for a in self.levels}) != 1:
            raise InvalidInputError("a ServiceAreaStack needs one user's areas, at least one")

    @property
    def user(self) -> GroundUser:
        """Return the user."""
        return self.levels[0].user

    @property
    def d_max_m(self) -> float:
        """Return the user's largest service distance [m]."""
        return self.levels[0].d_max_m

    @property
    def region(self) -> None:
        """Return None: a stack has no one region; see the class docstring."""
        return None

    @property
    def altitudes_m(self) -> tuple:
        """Return the altitude of each level [m]."""
        return tuple(a.altitude_m for a in self.levels)

    @property
    def points_xyz_m(self) -> np.ndarray:
        """Return the valid service points of every level, (k, 3) ENU [m]."""
        return np.vstack([a.points_xyz_m for a in self.levels]).reshape(-1, 3)

    @property
    def empty(self) -> bool:
        """Return True when no level has a valid node."""
        return all(a.empty for a in self.levels)

    @property
    def reason(self) -> Optional[str]:
        """Return why no level serves the user (None when one does)."""
        if not self.empty:
            return None
        return '; '.join(f'at {a.altitude_m:g} m: {a.reason}' for a in self.levels)

    def grid_nodes(self) -> tuple:
        """Return every level's grid nodes and their validity, concatenated."""
        parts = [a.grid_nodes() for a in self.levels]
        return (np.vstack([p[0] for p in parts]).reshape(-1, 3),
                np.concatenate([p[1] for p in parts]))


def horizontal_radius_m(d_max: float, height_above_user_m: float) -> float:
    """Return the radius of the service disk at a height above the user (0 if out of reach)."""
    if height_above_user_m > d_max:
        return 0.0
    return math.sqrt(d_max ** 2 - height_above_user_m ** 2)


def service_area_grid(user: GroundUser, link: LinkConfig, altitude_m: float, spacing_m: float,
                      los: LosIndex, method: str = 'region',
                      keep_out: Optional[shapely.Geometry] = None,
                      margin_m: float = 0.0) -> ServiceArea:
    """
    Evaluate a user's service area on a grid at ``altitude_m`` (the paper's Algorithm 3).

    The bounds are the square around the user's service disk, snapped to multiples of
    ``spacing_m``. With ``method='region'`` (default) the grid is the rasterization of the
    exact service region (:mod:`core.regions`); nodes within ``BOUNDARY_CHECK_M`` of the
    region's boundary are checked once more with Algorithm 2, so every node in the mask has
    line of sight by the one LoS rule of :class:`LosIndex`. With ``method='paper'`` every node
    is checked with Algorithm 2, as the paper's Algorithm 3 does.

    Parameters
    ----------
    user
        The user.
    link
        Link budget (gives d_max(w)).
    altitude_m
        UAV altitude in the map frame [m], above the user.
    spacing_m
        Grid spacing [m], > 0.
    los
        Line-of-sight index of the map.
    method
        'region' or 'paper'.
    keep_out
        Where the UAV may not be at this altitude (the footprints grown by the clearance:
        :func:`core.transit.keep_out`), or None: taken out of the region and the grid.
    margin_m
        With ``method='region'``: the region (and so the grid) is shrunk by this much [m],
        >= 0, so that a vehicle within ``margin_m`` of a service point still serves the user
        (an autopilot reaches a waypoint within its acceptance radius, not on it).

    Returns
    -------
    ServiceArea
        With ``reason`` set when no node is valid.

    """
    spacing_m = real(spacing_m, 'grid spacing_m', lo=0.0, lo_open=True, unit='m')
    margin_m = real(margin_m, 'service margin_m', lo=0.0, unit='m')
    choice(method, 'method', GRID_METHODS)
    d_max = float(d_max_m(user.w, link))
    center = np.array([user.x_m, user.y_m])
    empty_mask = np.zeros((0, 0), dtype=bool)
    region = None
    if keep_out is not None and keep_out.is_empty:
        keep_out = None
    if method == 'region':
        region = service_region(user, d_max, altitude_m, los.prisms)
        if keep_out is not None and not region.empty:
            region = dataclasses.replace(region, polygon=polygonal(
                region.polygon.difference(keep_out)))
            if region.empty:
                region = dataclasses.replace(region, reason=_CROWDED)
        if margin_m > 0.0 and not region.empty:
            region = dataclasses.replace(region, polygon=polygonal(
                region.polygon.buffer(-margin_m)))
            if region.empty:
                region = dataclasses.replace(region, reason=(
                    f'no point {margin_m:g} m inside the service region (service.margin_m): '
                    'only its edge serves the user'))
        if region.empty:
            return ServiceArea(user, d_max, altitude_m, center, spacing_m, empty_mask,
                               region.reason or 'empty service region', region)
        r = region.radius_m
    else:
        inside = los.obstacle_containing(user.position())
        if inside is not None:
            return ServiceArea(user, d_max, altitude_m, center, spacing_m, empty_mask,
                               f'user is inside obstacle {inside} (below its roof)')
        height = altitude_m - user.z_m
        if height <= 0.0:
            return ServiceArea(user, d_max, altitude_m, center, spacing_m, empty_mask,
                               f'user is at or above the flight altitude {altitude_m} m')
        r = horizontal_radius_m(d_max, height)
        if r <= 0.0:
            return ServiceArea(user, d_max, altitude_m, center, spacing_m, empty_mask,
                               f'out of range: d_max {d_max:.1f} m < {height:.1f} m height '
                               'above user')
    lo = np.floor((center - r) / spacing_m) * spacing_m
    hi = np.ceil((center + r) / spacing_m) * spacing_m
    shape = tuple(np.round((hi - lo) / spacing_m).astype(int) + 1)
    if method == 'region':
        mask = rasterize(region, lo, spacing_m, shape)
        inner = rasterize(region.polygon.buffer(-BOUNDARY_CHECK_M), lo, spacing_m, shape)
        near = np.argwhere(mask & ~inner)
        if near.size:
            pts = np.column_stack([lo + near * spacing_m, np.full(len(near), altitude_m)])
            mask[tuple(near.T)] = valid_service_points(pts, user, d_max, los)
    else:
        gx = lo[0] + np.arange(shape[0]) * spacing_m
        gy = lo[1] + np.arange(shape[1]) * spacing_m
        xx, yy = np.meshgrid(gx, gy, indexing='ij')
        pts = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, altitude_m)])
        mask = valid_service_points(pts, user, d_max, los).reshape(shape)
    if keep_out is not None and mask.any():
        ij = np.argwhere(mask)
        xy = lo + ij * spacing_m
        mask[tuple(ij[shapely.intersects_xy(keep_out, xy[:, 0], xy[:, 1])].T)] = False
        if not mask.any():
            return ServiceArea(user, d_max, altitude_m, lo, spacing_m, mask, _CROWDED, region)
    reason = None if mask.any() else 'no grid point at the flight altitude has line of sight'
    return ServiceArea(user, d_max, altitude_m, lo, spacing_m, mask, reason, region)
