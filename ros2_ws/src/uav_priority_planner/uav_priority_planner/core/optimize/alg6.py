"""
The paper's Algorithm 6 ("advanced heuristic"), with Algorithm 5 inside it (and Algorithm 5 alone).

Each iteration: pick a random valid grid point of every user's service area (Alg. 5, eq.
p1); exclude N'_p random users among the floor(N/2) lowest-priority ones, N'_p drawn
uniformly from {0, ..., floor(N/2)} (users with a dwell time are never excluded: they need
a stop, so the pool is the others among those floor(N/2), and N'_p is drawn up to its size);
find the order of the remaining users' points that minimizes sum w^I_w t exactly
(:func:`exact.solve_exact`, the same optimum as the paper's MILP, which
``planner.order_solver`` selects instead);
fly that tour and check, exactly at samples along it, whether every excluded user is
served on the way (its first valid sample gives its service time). Iterations where an
excluded user is not reached are dropped, as in the paper. The best tour that respects
T_max is kept (if none does, the best overall, reported infeasible). Every travel time
comes from the problem's travel model (:mod:`travel`).

The UAV climbs vertically from the station to the flight altitude, flies the tour in that
plane, and descends back; every time counts from leaving the station.
"""

import math
from typing import Optional

import numpy as np

from .anytime import AnytimeBest, Clock, ProgressCallback, StopRequest
from .exact import solve_exact
from .milp import solve_order_milp
from .problem import Problem
from .tour import build_tour, result_of, SolveResult
from ..config import PlannerConfig


def solve_alg6(problem: Problem, settings: PlannerConfig, progress: ProgressCallback = None,
               stop: StopRequest = None) -> SolveResult:
    """
    Run Algorithm 6 (``settings.method`` 'alg6') or Algorithm 5 alone ('alg5').

    Parameters
    ----------
    problem
        The problem (every area non-empty).
    settings
        Method, iterations, time limit, seed, order solver, en-route sampling step.
    progress
        Called with an :class:`anytime.Progress` after every iteration.
    stop
        Polled once per iteration; when it returns True the run ends with the best tour so
        far (status 'cancelled').

    Returns
    -------
    SolveResult
        ``status`` is 'completed', 'time_limit', 'cancelled' or 'no_solution'; ``method``
        is ``settings.method`` ('alg5' or 'alg6').

    """
    clock = Clock(settings.time_limit_s, stop)
    areas = problem.areas
    n = problem.n
    dwell = problem.dwell_s
    budget_s = problem.vehicle.tour_budget_s
    points = [a.points_xyz_m for a in areas]
    # The floor(N/2) lowest-priority users may be excluded (ties broken by id), unless they
    # need a stop for their dwell time.
    by_priority = sorted(range(n), key=lambda i: (areas[i].user.w, areas[i].user.user_id))
    low_pool = np.array([i for i in by_priority[:n // 2] if dwell[i] == 0.0], dtype=int)
    rng = np.random.default_rng(settings.seed)
    best = AnytimeBest(problem.vehicle.t_max_s, clock)
    status = 'completed'
    done = 0
    for it in range(settings.iterations):
        if clock.elapsed_s() > settings.time_limit_s:
            status = 'time_limit'
            break
        if clock.stopped():
            status = 'cancelled'
            break
        chosen = np.array([p[rng.integers(len(p))] for p in points]).reshape(n, 3)
        n_ex = int(rng.integers(0, low_pool.size + 1)) if settings.method == 'alg6' else 0
        excluded = rng.choice(low_pool, size=n_ex, replace=False) if n_ex else np.zeros(0, int)
        kept = np.setdiff1d(np.arange(n), excluded)
        left_s = settings.time_limit_s - clock.elapsed_s()
        # The best order that fits the battery (climb and descent excluded); if none fits,
        # the best order regardless, so that the answer can say by how much it does not fit.
        order = (order_points(problem, kept, chosen[kept], budget_s, settings.order_solver,
                              left_s)
                 or order_points(problem, kept, chosen[kept], math.inf, settings.order_solver,
                                 left_s))
        if order is None:
            continue
        stops = kept[np.asarray(order, dtype=int)]
        best.offer_tour(build_tour(problem, chosen, stops, excluded,
                                   settings.en_route_spacing_m))
        done = it + 1
        if progress is not None:
            progress(best.progress(done, settings.iterations, n))
    if not best.found:
        why = ('cancelled before the first tour' if status == 'cancelled'
               else 'no iteration reached every excluded user')
        return SolveResult('no_solution', False, why, None, False, done, clock.elapsed_s(), 0.0,
                           settings.method)
    return result_of(best, status, settings.method, done, clock,
                     f'{done} iterations, best objective {best.objective:.1f} s')


def order_points(problem: Problem, users, points_m, budget_s: float, solver: str,
                 time_left_s: float) -> Optional[list]:
    """
    Return the visiting order of fixed points minimizing sum w t within ``budget_s``, or None.

    Parameters
    ----------
    problem
        The problem (weights, dwell times, travel model; the depot is above the station).
    users : (k,) int
        The users to order (indices into the problem's areas).
    points_m : (k, 3) float
        Their service points [m].
    budget_s
        Largest tour time from above the station back to it [s], hovering included; inf
        for none.
    solver
        'dp': the exact dynamic programme (:func:`exact.solve_exact`, one candidate per
        point); 'milp_flow' and 'milp_bigm': the paper's Algorithm 5 MILP in its two linear
        forms (:func:`milp.solve_order_milp`), stopped after ``time_left_s`` with their
        incumbent.
    time_left_s
        Time the MILP may take [s].

    Returns
    -------
    list of int or None
        Positions into ``users`` in visiting order.

    """
    users = np.asarray(users, dtype=int)
    if len(users) == 0:
        return []
    times = problem.travel.times_s(problem.vehicle.above_m, points_m, problem.dwell_s[users])
    weights = problem.weights[users]
    if solver == 'dp':
        result = solve_exact(times, np.ones(len(users), dtype=int), weights, t_max_s=budget_s)
    else:
        result = solve_order_milp(times, weights, t_max_s=budget_s, form=solver[len('milp_'):],
                                  time_limit_s=max(time_left_s, 0.1))
    return list(result.order) if result.success and result.order else None
