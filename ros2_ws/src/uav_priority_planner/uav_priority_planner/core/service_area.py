"""
Service areas: where the UAV, at a fixed altitude, meets a user's QoS (the paper's Alg. 2, 3).

A UAV position X serves user U (Algorithm 2) when |X - U| <= d_max(w_U) and the segment
X-U has line of sight. Algorithm 3 evaluates this on a grid at altitude z_u over the square
that bounds the user's service disk, giving the matrix S_u,i of valid points.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from .errors import InvalidInputError
from .geometry.los import LosIndex
from .link import d_max_m, LinkBudget


@dataclass(frozen=True)
class GroundUser:
    """
    A user: id, position in the map frame (ENU) [m], priority w in (0, 1].

    Raises
    ------
    InvalidInputError
        On an empty id, a non-finite position, or w outside (0, 1].

    """

    user_id: str
    x_m: float
    y_m: float
    z_m: float
    w: float

    def __post_init__(self) -> None:
        if not isinstance(self.user_id, str) or not self.user_id.strip():
            raise InvalidInputError('user id must be a non-empty string')
        for name in ('x_m', 'y_m', 'z_m', 'w'):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError) as err:
                raise InvalidInputError(
                    f'user {self.user_id}: {name} must be a number, got {value!r}') from err
            if not math.isfinite(value):
                raise InvalidInputError(f'user {self.user_id}: {name} must be finite, got {value}')
            object.__setattr__(self, name, value)
        if not 0.0 < self.w <= 1.0:
            raise InvalidInputError(f'user {self.user_id}: priority w must be in (0, 1], '
                                    f'got {self.w}')

    def position(self) -> np.ndarray:
        """Return the position as a (3,) array [m]."""
        return np.array([self.x_m, self.y_m, self.z_m])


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

    """

    user: GroundUser
    d_max_m: float
    altitude_m: float
    grid_min_xy_m: np.ndarray
    spacing_m: float
    mask: np.ndarray
    reason: Optional[str] = None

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


def horizontal_radius_m(d_max: float, height_above_user_m: float) -> float:
    """Return the radius of the service disk at a height above the user (0 if out of reach)."""
    if height_above_user_m > d_max:
        return 0.0
    return math.sqrt(d_max ** 2 - height_above_user_m ** 2)


def service_area_grid(user: GroundUser, link: LinkBudget, altitude_m: float, spacing_m: float,
                      los: LosIndex) -> ServiceArea:
    """
    Evaluate a user's service area on a grid at ``altitude_m`` (the paper's Algorithm 3).

    The bounds are the square around the user's service disk, snapped to multiples of
    ``spacing_m``; every node is checked with Algorithm 2 (distance and line of sight).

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

    Returns
    -------
    ServiceArea
        With ``reason`` set when no node is valid.

    """
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise InvalidInputError(f'grid spacing_m must be > 0, got {spacing_m}')
    d_max = float(d_max_m(user.w, link))
    empty_mask = np.zeros((0, 0), dtype=bool)
    inside = los.obstacle_containing(user.position())
    if inside is not None:
        return ServiceArea(user, d_max, altitude_m, np.array([user.x_m, user.y_m]), spacing_m,
                           empty_mask, f'user is inside obstacle {inside} (below its roof)')
    height = altitude_m - user.z_m
    if height <= 0.0:
        return ServiceArea(user, d_max, altitude_m, np.array([user.x_m, user.y_m]), spacing_m,
                           empty_mask, f'user is at or above the flight altitude {altitude_m} m')
    r = horizontal_radius_m(d_max, height)
    if r <= 0.0:
        return ServiceArea(user, d_max, altitude_m, np.array([user.x_m, user.y_m]), spacing_m,
                           empty_mask,
                           f'out of range: d_max {d_max:.1f} m < {height:.1f} m height above user')
    lo = np.floor((np.array([user.x_m, user.y_m]) - r) / spacing_m) * spacing_m
    hi = np.ceil((np.array([user.x_m, user.y_m]) + r) / spacing_m) * spacing_m
    shape = (np.round((hi - lo) / spacing_m).astype(int) + 1)
    gx = lo[0] + np.arange(shape[0]) * spacing_m
    gy = lo[1] + np.arange(shape[1]) * spacing_m
    xx, yy = np.meshgrid(gx, gy, indexing='ij')
    pts = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, altitude_m)])
    mask = valid_service_points(pts, user, d_max, los).reshape(shape)
    reason = None if mask.any() else 'no grid point at the flight altitude has line of sight'
    return ServiceArea(user, d_max, altitude_m, lo, spacing_m, mask, reason)
