"""
A tour over service points, its evaluation and the result of a run, shared by every optimizer.

The UAV climbs vertically from the station to the flight altitude, flies the stops in order
at constant speed, returns above the station and descends; times count from leaving the
station. Users excluded from the stops are served on the way, where the path first enters
their service region. At each stop the UAV hovers for the user's service time
(``GroundUser.dwell_s``) before it flies on, which delays every later service and the
return; only users without a dwell time can be served on the way.
"""

from dataclasses import dataclass, field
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
        Airborne polyline: station above, stops and the transit vertices between them
        (corners, climbs), station above [m].
    stop_users : tuple of int
        Area index served at each stop, in flight order.
    service : dict
        Area index -> (t_s, (x, y, z), en_route); t_s is when the service starts.
    objective : float
        sum w^I_w t_s over served users [s].
    mission_time_s : float
        Back on the station [s].
    vertex_t_s : (m,) float
        Arrival time at each vertex of ``path_m`` [s].
    stop_vertices : tuple of int
        The vertex of ``path_m`` of each stop, in flight order.

    """

    path_m: np.ndarray
    stop_users: tuple
    service: dict
    objective: float
    mission_time_s: float
    vertex_t_s: np.ndarray
    stop_vertices: tuple


@dataclass(frozen=True)
class SolveResult:
    """
    Outcome of an optimizer run (:func:`solve.solve` and every method behind it).

    Attributes
    ----------
    status : str
        'completed', 'time_limit', 'cancelled', 'optimal' (exact), 'infeasible', 'too_large',
        'label_limit' or 'no_solution'.
    success : bool
        Whether ``tour`` is set.
    message : str
        What happened, for people.
    tour : Tour or None
        The best tour (may exceed T_max: see ``feasible``).
    feasible : bool
        Whether ``tour`` respects T_max.
    iterations : int
        Iterations, generations or restarts done.
    elapsed_s : float
        Run time [s].
    time_to_best_s : float
        Time at which ``tour`` was found [s].
    method : str
        The method that ran.
    details : dict
        Counts of the method's own (the GA: ``evaluations``, ``best_fitness``); else empty.

    """

    status: str
    success: bool
    message: str
    tour: Optional[Tour]
    feasible: bool
    iterations: int
    elapsed_s: float
    time_to_best_s: float
    method: str
    details: dict = field(default_factory=dict)


def build_tour(problem, chosen, stops, excluded=(), spacing_m: float = 2.0) -> Optional[Tour]:
    """
    Fly the tour through ``stops``; return None if an excluded user is never served.

    Each stop's user is served on arrival and the UAV hovers there for its ``dwell_s``; an
    excluded user is served where the path first enters its region, at the time the UAV
    gets there (the hovering at the stops before it included). Each leg is the travel
    model's path (:meth:`travel.TravelModel.path_m`): horizontal segments at the cruise
    speed, vertical ones at the climb rate.

    Parameters
    ----------
    problem
        The :class:`problem.Problem` (areas, vehicle, weights, travel model, LoS index).
    chosen : (n, 3) float
        The service point of each user [m].
    stops : (k,) int
        Users served at a stop, in flight order.
    excluded : (m,) int
        Users to serve on the way (first entry into their region), or none; each with a
        zero dwell time.
    spacing_m
        Path sampling step of the en-route fallback [m].

    Raises
    ------
    ValueError
        If an excluded user has a dwell time (the optimizers never exclude one).

    """
    areas = problem.areas
    vehicle = problem.vehicle
    above = vehicle.above_m
    climb_s = vehicle.climb_s
    speed_mps = vehicle.speed_mps
    stops = np.asarray(stops, dtype=int)
    excluded = np.asarray(excluded, dtype=int)
    ends = np.vstack([above[None, :], chosen[stops], above[None, :]])
    pieces, at = [ends[:1]], [0]                   # the polyline; the vertex of each end
    for a, b in zip(ends[:-1], ends[1:]):
        leg = problem.travel.path_m(a, b)
        pieces.append(leg[1:])
        at.append(at[-1] + len(leg) - 1)
    path = np.vstack(pieces)
    at = np.asarray(at)
    seg = np.diff(path, axis=0)
    # Flight time of each segment: horizontal at the cruise speed, vertical at the climb rate.
    seg_s = np.hypot(seg[:, 0], seg[:, 1]) / speed_mps + np.abs(seg[:, 2]) / vehicle.climb_mps
    # Hover before leaving each vertex: the stop's user's dwell at a stop, else none.
    hover = np.zeros(len(path))
    hover[at[1:-1]] = problem.dwell_s[stops]
    arrival = climb_s + np.concatenate([[0.0], np.cumsum(seg_s + hover[:-1])])
    service = {int(k): (float(arrival[at[i + 1]]), tuple(map(float, chosen[k])), False)
               for i, k in enumerate(stops)}
    if len(excluded):
        samples, arc = sample_path(path, spacing_m)
        arc_at = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
        for k in excluded:
            if problem.dwell_s[k] > 0.0:
                raise ValueError(f'user {areas[k].user.user_id!r} has a dwell time and '
                                 'cannot be served on the way')
            hit = first_service_on_path(path, samples, arc, areas[k].user, areas[k].d_max_m,
                                        problem.los, areas[k].region)
            if hit is None:
                return None
            service[int(k)] = (_time_at(hit[0], arc_at, arrival, hover, seg_s),
                               tuple(map(float, hit[1])), True)
    weights = problem.weights
    objective = float(sum(weights[k] * t for k, (t, _, _) in service.items()))
    mission_time = float(arrival[-1] + climb_s)
    return Tour(path, tuple(int(k) for k in stops), service, objective, mission_time,
                arrival, tuple(int(i) for i in at[1:-1]))


def _time_at(arc_m: float, arc_at: np.ndarray, arrival: np.ndarray, hover: np.ndarray,
             seg_s: np.ndarray) -> float:
    """
    Return when the UAV is at arc length ``arc_m`` of its path [s].

    At a vertex: its arrival (an entry at a stop is served on arrival, with the stop's own
    user); on a segment: after the hover at the vertex before it, in proportion.
    """
    i = int(np.searchsorted(arc_at, arc_m, side='left'))
    if i < len(arc_at) and arc_at[i] == arc_m:
        return float(arrival[i])
    k = min(max(i - 1, 0), len(seg_s) - 1)
    span = arc_at[k + 1] - arc_at[k]
    frac = (arc_m - arc_at[k]) / span if span > 0.0 else 0.0
    return float(arrival[k] + hover[k] + frac * seg_s[k])


def result_of(best, status: str, method: str, iterations: int, clock, message: str,
              details: Optional[dict] = None) -> SolveResult:
    """
    Return the :class:`SolveResult` of a run whose best tour is ``best.item``.

    Parameters
    ----------
    best
        The run's :class:`anytime.AnytimeBest` (its item a :class:`Tour`).
    status
        The run's status when a tour was found.
    method
        The method that ran.
    iterations
        Iterations, generations or restarts done.
    clock
        The run's :class:`anytime.Clock`.
    message
        What happened when the best tour respects T_max (otherwise the message says by
        how much it does not).
    details
        The method's own counts.

    """
    tour = best.item
    feasible = best.feasible
    if not feasible:
        message = (f'best mission time {tour.mission_time_s:.1f} s exceeds t_max '
                   f'{best.t_max_s:.1f} s')
    return SolveResult(status, True, message, tour, feasible, iterations, clock.elapsed_s(),
                       best.time_to_best_s, method, dict(details or {}))
