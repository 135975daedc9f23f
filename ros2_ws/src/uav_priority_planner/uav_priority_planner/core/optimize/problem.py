"""
The planning problem every optimizer takes, with the quantities derived from it once.

:class:`Vehicle` is the UAV and its station (checked before any service area is computed);
:class:`Problem` adds the users' service areas and the objective, and derives the weights
w^I_w, the dwell times and the travel model (:mod:`travel`) that every optimizer uses.
"""

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .travel import StraightLineTravel, TravelModel
from ..errors import InvalidInputError
from ..geometry.los import LosIndex
from ..validate import finite_array, real


def _array(values) -> np.ndarray:
    """
    Return a new float64 array of ``values``.

    It stays writable although nothing may write to it: the compiled kernels take these
    arrays as they are, and numba compiles a read-only array as another type (a second
    compilation, seconds long, at the first plan, outside :func:`kernels.warm_up`'s).
    """
    return np.array(values, dtype=float)


@dataclass(frozen=True, eq=False)
class Vehicle:
    """
    The UAV and its charging station.

    The UAV climbs vertically from the station to the service altitude, flies its tour
    (at that altitude, or over higher transit levels: the problem's travel model) at
    constant speed and descends back onto the station; times count from leaving the
    station.

    Parameters
    ----------
    station_m : (3,) float
        Charging station, map frame [m]; below ``altitude_m``.
    altitude_m
        Flight altitude [m].
    speed_mps
        Constant cruise speed [m/s], > 0.
    t_max_s
        Largest mission time (battery) [s], > 0.
    climb_mps
        Vertical speed of climbs and descents [m/s], > 0; None: ``speed_mps``.

    Attributes
    ----------
    above_m : (3,) float
        The point above the station at the flight altitude [m] (not to be modified).
    climb_s : float
        Time of the climb from the station to the flight altitude (and of the descent) [s].
    tour_budget_s : float
        What T_max leaves for the airborne tour from above the station back to it [s].

    Raises
    ------
    InvalidInputError
        If a value is out of range or the station is not below the flight altitude.

    """

    station_m: tuple
    altitude_m: float
    speed_mps: float
    t_max_s: float
    climb_mps: Optional[float] = None
    above_m: np.ndarray = field(init=False, repr=False)
    climb_s: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        station = finite_array(np.asarray(self.station_m, dtype=float).reshape(-1),
                               'station_m', (3,), unit='m')
        setattr_ = object.__setattr__
        setattr_(self, 'station_m', tuple(map(float, station)))
        setattr_(self, 'altitude_m', real(self.altitude_m, 'altitude_m', unit='m'))
        setattr_(self, 'speed_mps', real(self.speed_mps, 'speed_mps', lo=0.0, lo_open=True,
                                         unit='m/s'))
        setattr_(self, 't_max_s', real(self.t_max_s, 't_max_s', lo=0.0, lo_open=True,
                                       unit='s'))
        setattr_(self, 'climb_mps', self.speed_mps if self.climb_mps is None else real(
            self.climb_mps, 'climb_mps', lo=0.0, lo_open=True, unit='m/s'))
        if station[2] >= self.altitude_m:
            raise InvalidInputError(f'station height {station[2]:.1f} m is not below the '
                                    f'flight altitude {self.altitude_m:.1f} m')
        setattr_(self, 'above_m', _array([station[0], station[1], self.altitude_m]))
        setattr_(self, 'climb_s', (self.altitude_m - station[2]) / self.climb_mps)

    @property
    def tour_budget_s(self) -> float:
        """Return T_max less the climb and the descent [s]."""
        return self.t_max_s - 2.0 * self.climb_s


@dataclass(frozen=True, eq=False)
class Problem:
    """
    One planning problem: the users' service areas, the vehicle and the objective.

    Parameters
    ----------
    areas
        ServiceArea of each user to serve (each non-empty).
    vehicle
        The UAV and its station.
    iw
        Priority exponent I_w >= 0 of the objective sum w^I_w t.
    los
        Line-of-sight index of the map (en-route checks, Algorithm 2).
    warm_start
        Optional: per area a service point (3,) [m] to start from (e.g. the last plan's), or
        None; empty for none. Only the ``default`` method uses it.
    travel
        The travel model; default :class:`travel.StraightLineTravel` at the vehicle's speed.

    Attributes
    ----------
    weights : (n,) float
        w^I_w of each user (not to be modified).
    dwell_s : (n,) float
        Each user's service (hover) time [s] (not to be modified).

    Raises
    ------
    InvalidInputError
        If a value is out of range, an area is empty or a warm-start point is malformed
        (the message names it).

    """

    areas: tuple
    vehicle: Vehicle
    iw: float
    los: LosIndex
    warm_start: tuple = ()
    travel: Optional[TravelModel] = None
    weights: np.ndarray = field(init=False, repr=False)
    dwell_s: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        setattr_ = object.__setattr__
        setattr_(self, 'areas', tuple(self.areas))
        if not isinstance(self.vehicle, Vehicle):
            raise InvalidInputError(f'vehicle must be a Vehicle, got {self.vehicle!r}')
        setattr_(self, 'iw', real(self.iw, 'iw', lo=0.0))
        for area in self.areas:
            if area.empty:
                raise InvalidInputError(f'user {area.user.user_id!r} has no service area')
        warm = tuple(self.warm_start or ())
        if warm and len(warm) != len(self.areas):
            raise InvalidInputError(f'warm_start must hold one entry per area '
                                    f'({len(self.areas)}), got {len(warm)}')
        setattr_(self, 'warm_start', tuple(
            None if p is None else tuple(finite_array(np.asarray(p, dtype=float).reshape(-1),
                                                      f'warm_start[{i}]', (3,), unit='m'))
            for i, p in enumerate(warm)))
        if self.travel is None:
            setattr_(self, 'travel', StraightLineTravel(self.vehicle.speed_mps))
        setattr_(self, 'weights', _array([a.user.w for a in self.areas]) ** self.iw)
        setattr_(self, 'dwell_s', _array([a.user.dwell_s for a in self.areas]))

    @property
    def n(self) -> int:
        """Return the number of users."""
        return len(self.areas)
