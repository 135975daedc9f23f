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
        Airborne polyline: station above, stops, station above [m].
    stop_users : tuple of int
        Area index served at each stop, in flight order.
    service : dict
        Area index -> (t_s, (x, y, z), en_route); t_s is when the service starts.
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
    gets there (the hovering at the stops before it included). Leg lengths come from the
    problem's travel model.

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
    path = np.vstack([above[None, :], chosen[stops], above[None, :]])
    legs = problem.travel.leg_m(path[:-1], path[1:])
    arc_at = np.concatenate([[0.0], np.cumsum(legs)])            # of every path vertex [m]
    # Hover before leaving each vertex: none above the station, the stop's user's dwell.
    hover = np.concatenate([[0.0], problem.dwell_s[stops], [0.0]])
    hovered = np.concatenate([[0.0], np.cumsum(hover)[:-1]])     # before reaching vertex i
    arrival = climb_s + arc_at / speed_mps + hovered
    service = {int(k): (float(arrival[i + 1]), tuple(map(float, chosen[k])), False)
               for i, k in enumerate(stops)}
    if len(excluded):
        samples, arc = sample_path(path, spacing_m)
        for k in excluded:
            if problem.dwell_s[k] > 0.0:
                raise ValueError(f'user {areas[k].user.user_id!r} has a dwell time and '
                                 'cannot be served on the way')
            hit = first_service_on_path(path, samples, arc, areas[k].user, areas[k].d_max_m,
                                        problem.los, areas[k].region)
            if hit is None:
                return None
            # Hovering counts at the vertices strictly before the entry point (an entry at a
            # stop is served on arrival there, with the stop's own user).
            before = int(np.searchsorted(arc_at, hit[0], side='left'))
            service[int(k)] = (climb_s + hit[0] / speed_mps + float(hover[:before].sum()),
                               tuple(map(float, hit[1])), True)
    weights = problem.weights
    objective = float(sum(weights[k] * t for k, (t, _, _) in service.items()))
    mission_time = float(arrival[-1] + climb_s)
    return Tour(path, tuple(int(k) for k in stops), service, objective, mission_time)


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
