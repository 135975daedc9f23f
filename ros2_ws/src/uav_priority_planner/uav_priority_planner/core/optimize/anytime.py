"""
What the anytime optimizers share: the progress record, the best-so-far tracker, the clock.

Every optimizer reports a :class:`Progress` to its ``progress`` callback; the planner passes
the same record on (with ``stage`` and the plan's clock) up to the ``plan_mission`` action's
feedback.
"""

from dataclasses import dataclass
import math
import time
from typing import Any, Callable, Optional


@dataclass(frozen=True)
class Progress:
    """
    How far a plan has come.

    Attributes
    ----------
    stage : str
        'service_areas' (computing them, one iteration per user) or 'optimizing'.
    iteration : int
        Iterations done (restarts, Algorithm 5/6 iterations, generations).
    iterations_total : int
        Nominal iterations (the run may stop earlier at its time limit).
    best_objective_s : float
        sum w^I_w t of the best tour so far [s]; NaN before one is found.
    elapsed_s : float
        Time since the run started [s].
    users_served : int
        Users the best tour so far serves (0 before it exists).

    """

    stage: str
    iteration: int
    iterations_total: int
    best_objective_s: float
    elapsed_s: float
    users_served: int


#: A progress callback.
ProgressCallback = Optional[Callable[[Progress], None]]
#: A stop request, polled by the optimizers: True ends the run with the best so far.
StopRequest = Optional[Callable[[], bool]]


class Clock:
    """
    A run's start, its deadline and the stop request, polled together.

    Parameters
    ----------
    time_limit_s
        Wall-clock bound of the run [s].
    stop
        The caller's stop request, or None.

    """

    def __init__(self, time_limit_s: float, stop: StopRequest = None) -> None:
        self.t0 = time.monotonic()
        self.deadline = self.t0 + time_limit_s
        self._stop = stop

    def elapsed_s(self) -> float:
        """Return the time since the start [s]."""
        return time.monotonic() - self.t0

    def stopped(self) -> bool:
        """Return True if the caller asked to stop."""
        return self._stop is not None and bool(self._stop())

    def over(self, deadline: Optional[float] = None) -> bool:
        """Return True past ``deadline`` (default: the run's) or when asked to stop."""
        limit = self.deadline if deadline is None else deadline
        return time.monotonic() > limit or self.stopped()


class AnytimeBest:
    """
    The best solution so far: within T_max beats beyond it, then the lower objective.

    Parameters
    ----------
    t_max_s
        The battery bound [s].
    clock
        The run's clock (for ``time_to_best_s``).

    """

    def __init__(self, t_max_s: float, clock: Clock) -> None:
        self.t_max_s = t_max_s
        self.clock = clock
        self.item: Any = None
        self.objective = math.inf
        self.mission_time_s = math.inf
        self.time_to_best_s = 0.0
        self._key = (True, math.inf)

    def key(self, objective: float, mission_time_s: float) -> tuple:
        """Return the ranking key of a solution: (beyond T_max, objective)."""
        return (mission_time_s > self.t_max_s, objective)

    def offer(self, objective: float, mission_time_s: float, item: Any) -> bool:
        """Keep ``item`` if it beats the best so far; return whether it did."""
        key = self.key(objective, mission_time_s)
        if key < self._key:
            self._key = key
            self.item, self.objective, self.mission_time_s = item, objective, mission_time_s
            self.time_to_best_s = self.clock.elapsed_s()
            return True
        return False

    def offer_tour(self, tour) -> bool:
        """Offer a :class:`tour.Tour` (None is ignored); return whether it was kept."""
        if tour is None:
            return False
        return self.offer(tour.objective, tour.mission_time_s, tour)

    @property
    def found(self) -> bool:
        """Return True once a solution was kept."""
        return self.item is not None

    @property
    def feasible(self) -> bool:
        """Return True if the best solution respects T_max."""
        return self.found and self.mission_time_s <= self.t_max_s

    def best_objective_s(self) -> float:
        """Return the best objective so far [s], NaN before one is found."""
        return self.objective if self.found else math.nan

    def progress(self, iteration: int, total: int, served: int) -> Progress:
        """Return the 'optimizing' progress record of the run at ``iteration``."""
        return Progress('optimizing', iteration, total, self.best_objective_s(),
                        self.clock.elapsed_s(), served if self.found else 0)
