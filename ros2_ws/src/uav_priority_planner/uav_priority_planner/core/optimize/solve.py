"""
One entry point for every optimizer: ``solve(problem, settings, progress, stop)``.

Methods (``METHODS`` in :mod:`core.config`, chosen by ``settings.method``):

- ``default``: :func:`default.solve_default` (exact order for N <= 14, iterated local search
  beyond; continuous service points; en-route service);
- ``alg5`` / ``alg6``: the paper's Algorithms 5 and 6 (:func:`alg6.solve_alg6`);
- ``ga``: the paper's Algorithm 4 (:func:`ga.solve_ga`);
- ``exact``: the optimum over ``exact_candidates`` service points per user
  (:func:`exact.solve_exact_method`).

Every method takes the same four arguments: the :class:`problem.Problem`, the planner's
:class:`config.PlannerConfig` (method, seed, time limit and the method's own parameters,
validated there), a progress callback receiving :class:`anytime.Progress` records and a
stop request. Same problem, method and seed: same result, as long as no run stops at its
time limit.
"""

from typing import Optional

from .alg6 import solve_alg6
from .anytime import ProgressCallback, StopRequest
from .default import solve_default
from .exact import solve_exact_method
from .ga import solve_ga
from .problem import Problem
from .tour import SolveResult
from ..config import PlannerConfig

#: The optimizer of each method.
SOLVERS = {'default': solve_default, 'alg6': solve_alg6, 'alg5': solve_alg6, 'ga': solve_ga,
           'exact': solve_exact_method}


def solve(problem: Problem, settings: Optional[PlannerConfig] = None,
          progress: ProgressCallback = None, stop: StopRequest = None) -> SolveResult:
    """
    Plan the tour of ``problem`` with the method ``settings.method``.

    Parameters
    ----------
    problem
        The problem.
    settings
        Method, seed, time limit (the best tour so far is returned when it is reached) and
        the methods' parameters; default ``PlannerConfig()``.
    progress
        Called with an :class:`anytime.Progress` as the run goes (its best objective is NaN
        before a tour is found).
    stop
        Polled with the time limit; when it returns True the run ends with the best tour so
        far, status 'cancelled' (``exact`` is not interrupted).

    Returns
    -------
    SolveResult

    """
    settings = settings or PlannerConfig()
    return SOLVERS[settings.method](problem, settings, progress, stop)
