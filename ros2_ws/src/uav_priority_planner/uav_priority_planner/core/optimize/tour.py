"""
A tour over service points and its evaluation, shared by every optimizer.

The UAV climbs vertically from the station to the flight altitude, flies the stops in order
at constant speed, returns above the station and descends; times count from leaving the
station. Users excluded from the stops are served on the way, where the path first enters
their service region.
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .en_route import first_service_on_path, sample_path


@dataclass(frozen=True)
class Tour:
    """
    A solution: stops in flight order and every served user's time and position.

    Attributes
    ----------
    path_m : (m, 3) float
        Airborne polyline: station above, stops, station above [m].
    stop_users : tuple of int
        Area index served at each stop, in flight order.
    service : dict
        Area index -> (t_s, (x, y, z), en_route).
    objective : float
        sum w^I_w t_s over served users [s].
    mission_time_s : float
        Back on the station [s].

    """

    path_m: np.ndarray
    stop_users: tuple
    service: dict
    objective: float
    mission_time_s: float


def build_tour(areas, chosen, stops, excluded, above, climb_s, weights, speed_mps, los,
               spacing_m) -> Optional[Tour]:
    """
    Fly the tour through ``stops``; return None if an excluded user is never served.

    Parameters
    ----------
    areas
        Service areas, indexed like ``chosen``.
    chosen : (n, 3) float
        The service point of each user [m].
    stops : (k,) int
        Users served at a stop, in flight order.
    excluded : (m,) int
        Users to serve on the way (first entry into their region), or none.
    above : (3,) float
        The point above the station at the flight altitude [m].
    climb_s
        Climb (and descent) time at the station [s].
    weights : (n,) float
        w^I_w of each user.
    speed_mps
        Constant speed [m/s].
    los
        Line-of-sight index (for the en-route checks).
    spacing_m
        Path sampling step of the en-route fallback [m].

    """
    path = np.vstack([above[None, :], chosen[stops], above[None, :]])
    legs = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arrival = climb_s + np.concatenate([[0.0], np.cumsum(legs)]) / speed_mps
    service = {int(k): (float(arrival[i + 1]), tuple(map(float, chosen[k])), False)
               for i, k in enumerate(stops)}
    if len(excluded):
        samples, arc = sample_path(path, spacing_m)
        for k in excluded:
            hit = first_service_on_path(path, samples, arc, areas[k].user, areas[k].d_max_m, los,
                                        areas[k].region)
            if hit is None:
                return None
            service[int(k)] = (climb_s + hit[0] / speed_mps, tuple(map(float, hit[1])), True)
    objective = float(sum(weights[k] * t for k, (t, _, _) in service.items()))
    mission_time = float(arrival[-1] + climb_s)
    return Tour(path, tuple(int(k) for k in stops), service, objective, mission_time)
