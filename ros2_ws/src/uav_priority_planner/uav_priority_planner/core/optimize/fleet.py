"""
The fleet optimizer: K vehicles, each from its own station, serve the users together.

The objective keeps its meaning: sum over every served user of w^I_w times the time its
service starts, every vehicle leaving its station at time 0; each vehicle returns to its
station within its own T_max. This is the multi-vehicle weighted latency problem (k-TRP)
with a choice of service point per user and vehicle. The solver alternates

(a) assignment and order at fixed points (each vehicle's point of each user): when the K^n
    assignments are few (``EXHAUSTIVE_MAX``) every one is tried with the exact order of
    each route (the compiled Held-Karp, or the exact recursion with the T_max budget when
    that binds), which is the optimum for those points; else a greedy insertion by
    priority followed by the compiled descent of :mod:`fleet_kernels` (relocations and
    swaps between routes, the single-vehicle local search within each) and seeded kicks
    (a few users moved to random routes) while ``planner.iterations`` (at least
    ``FLEET_KICKS``) and time allow;
(b) points and order per route: the ``default`` optimizer (:func:`default.solve_default`)
    on each vehicle's users, warm-started from their current points (its continuous
    refinement, exact ordering and en-route service);

until the assignment no longer changes. Every leg comes from each vehicle's own travel
model. A fleet of one vehicle is the default optimizer's problem, and gives its plan.
"""

from dataclasses import dataclass, field, replace
import itertools
import time
from typing import Callable, Optional

import numpy as np
from scipy.spatial import cKDTree

from . import fleet_kernels, kernels
from .anytime import AnytimeBest, Clock, Progress, ProgressCallback, StopRequest
from .default import EXACT_MAX_N, solve_default, start_points
from .exact import solve_exact
from .problem import Problem
from .tour import build_tour, SolveResult
from ..config import PlannerConfig
from ..constants import EXCESS_TOL_M
from ..errors import InvalidInputError

#: Most assignments (K^n) tried one by one with each route's exact order.
EXHAUSTIVE_MAX = 4096

#: Least number of kicks of the iterated descent per assignment step (when the assignments
#: are too many); ``planner.iterations`` if more.
FLEET_KICKS = 30

#: Most rounds of (a) assignment and (b) per-route refinement.
MAX_ROUNDS = 6

#: Moves between routes evaluated per call of the compiled descent (the deadline is checked
#: between calls).
_DESCENT_CHUNK = 2_000_000


@dataclass(frozen=True, eq=False)
class FleetProblem:
    """
    One planning problem per vehicle, over the same users.

    Parameters
    ----------
    problems
        The :class:`problem.Problem` of each vehicle: its vehicle, its travel model and its
        service area of every user (a vehicle flying other altitudes has other areas),
        the users in the same order in each, the same I_w.

    Raises
    ------
    InvalidInputError
        If there is no vehicle, or the problems differ in their users or I_w.

    """

    problems: tuple

    def __post_init__(self) -> None:
        problems = tuple(self.problems)
        if not problems:
            raise InvalidInputError('a fleet needs at least one vehicle')
        for k, p in enumerate(problems):
            if not isinstance(p, Problem):
                raise InvalidInputError(f'vehicle {k}: expected a Problem, got {p!r}')
        ids = [a.user.user_id for a in problems[0].areas]
        for k, p in enumerate(problems[1:], start=1):
            if [a.user.user_id for a in p.areas] != ids:
                raise InvalidInputError(f"vehicle {k}: its areas are not of vehicle 0's users "
                                        'in the same order')
            if p.iw != problems[0].iw:
                raise InvalidInputError(f'vehicle {k}: iw {p.iw:g} differs from vehicle '
                                        f"0's {problems[0].iw:g}")
        object.__setattr__(self, 'problems', problems)

    @property
    def n(self) -> int:
        """Return the number of users."""
        return self.problems[0].n

    @property
    def k(self) -> int:
        """Return the number of vehicles."""
        return len(self.problems)


@dataclass(frozen=True)
class Route:
    """
    What one vehicle flies.

    Attributes
    ----------
    vehicle : int
        The vehicle's index in the fleet.
    users : tuple of int
        The users it serves (fleet indices), in the order of its sub-problem's areas.
    problem : Problem or None
        Its sub-problem (its areas of those users); None for a vehicle that stays home.
    result : SolveResult or None
        The default optimizer's result on the sub-problem (its tour is set); None when
        the vehicle stays home.

    """

    vehicle: int
    users: tuple
    problem: Optional[Problem]
    result: Optional[SolveResult]

    @property
    def mission_time_s(self) -> float:
        """Return the route's mission time [s] (0 for a vehicle that stays home)."""
        return 0.0 if self.result is None else self.result.tour.mission_time_s


@dataclass(frozen=True)
class FleetSolution:
    """
    The fleet's routes, one per vehicle, and their sums.

    Attributes
    ----------
    routes : tuple of Route
        Every vehicle's route, in fleet order.
    objective : float
        sum w^I_w t over every served user [s].
    excess_s : float
        Sum over the routes of their mission time beyond their T_max [s] (0: feasible).

    """

    routes: tuple
    objective: float
    excess_s: float

    def service(self) -> dict:
        """Return fleet user index -> (vehicle, t_s, (x, y, z), en_route)."""
        out = {}
        for route in self.routes:
            if route.result is None:
                continue
            for k, (t, xyz, en_route) in route.result.tour.service.items():
                out[route.users[k]] = (route.vehicle, t, xyz, en_route)
        return out


@dataclass(frozen=True)
class FleetResult:
    """
    Outcome of :func:`solve_fleet`.

    Attributes
    ----------
    status : str
        'completed', 'time_limit', 'cancelled' or 'no_solution'.
    success : bool
        Whether ``solution`` is set.
    message : str
        What happened, for people.
    solution : FleetSolution or None
        The best routes.
    feasible : bool
        Whether every route respects its vehicle's T_max.
    iterations : int
        Rounds of assignment and refinement done.
    elapsed_s : float
        Run time [s].
    time_to_best_s : float
        Time at which ``solution`` was found [s].
    details : dict
        'assignment': 'exhaustive' or 'descent'.

    """

    status: str
    success: bool
    message: str
    solution: Optional[FleetSolution]
    feasible: bool
    iterations: int
    elapsed_s: float
    time_to_best_s: float
    details: dict = field(default_factory=dict)


@dataclass
class _Fleet:
    """What the steps of one fleet run share."""

    fleet: FleetProblem
    settings: PlannerConfig
    clock: Clock
    rng: np.random.Generator
    weights: np.ndarray
    hover: np.ndarray
    climb: np.ndarray
    budget: np.ndarray
    points: list                    # per vehicle: (n, 3) its current point of each user
    legs_s: float = 0.0             # how long the last legs() took [s]

    def legs(self) -> np.ndarray:
        """Return every vehicle's travel times (K, n + 1, n + 1) [s], index 0 its depot."""
        t0 = time.monotonic()
        out = np.empty((self.fleet.k, self.fleet.n + 1, self.fleet.n + 1))
        for k, p in enumerate(self.fleet.problems):
            out[k] = p.travel.times_s(p.vehicle.above_m, self.points[k])
        self.legs_s = time.monotonic() - t0
        return out


def _route_exact(run: _Fleet, legs: np.ndarray, k: int, users: tuple) -> tuple:
    """Return (excess, latency, order) of the best order of ``users`` on vehicle k [s]."""
    if not users:
        return 0.0, 0.0, ()
    ix = np.array(users, dtype=np.int64)
    w = run.weights[ix]
    hover = run.hover[ix]
    d0 = np.ascontiguousarray(legs[k, 0, ix + 1])
    dist = np.ascontiguousarray(legs[k][np.ix_(ix + 1, ix + 1)])
    order, lat = kernels.latency_dp(d0, dist, w, hover)
    length = kernels.evaluate(order, dist, d0, w, hover)[1] + float(hover.sum())
    climb = float(run.climb[k])
    if length <= run.budget[k] + EXCESS_TOL_M:
        return 0.0, lat + climb * float(w.sum()), tuple(int(ix[q]) for q in order)
    # The unbounded optimum is too long: the exact recursion with the budget.
    depot = np.concatenate([[0], ix + 1])
    times = legs[k][np.ix_(depot, depot)].copy()
    times[1:, :] += hover[:, None]
    found = solve_exact(times, np.ones(len(ix), dtype=np.int64), w, float(run.budget[k]))
    if found.success:
        return 0.0, found.objective + climb * float(w.sum()), tuple(
            int(ix[q]) for q in found.order)
    return length - run.budget[k], lat + climb * float(w.sum()), tuple(int(ix[q]) for q in order)


def _exhaustive(run: _Fleet, legs: np.ndarray) -> tuple:
    """Return (routes, counts): the best of every assignment, each route in its exact order."""
    fleet = run.fleet
    memo = {}
    best = None
    for assignment in itertools.product(range(fleet.k), repeat=fleet.n):
        ex = lat = 0.0
        orders = []
        for k in range(fleet.k):
            users = tuple(u for u in range(fleet.n) if assignment[u] == k)
            if (k, users) not in memo:
                memo[k, users] = _route_exact(run, legs, k, users)
            e, la, order = memo[k, users]
            ex += e
            lat += la
            orders.append(order)
        if best is None or kernels.better(lat, ex, best[1], best[0], 0.0):
            best = (ex, lat, orders)
    routes = np.full((fleet.k, fleet.n), -1, dtype=np.int64)
    counts = np.zeros(fleet.k, dtype=np.int64)
    for k, order in enumerate(best[2]):
        routes[k, :len(order)] = order
        counts[k] = len(order)
    return routes, counts


def _kick(routes: np.ndarray, counts: np.ndarray, rng: np.random.Generator) -> None:
    """Move 1-3 random users to random positions of random routes (in place)."""
    n_routes = len(counts)
    for _ in range(int(rng.integers(1, 4))):
        a = int(rng.choice(np.flatnonzero(counts)))
        i = int(rng.integers(counts[a]))
        u = routes[a, i]
        routes[a, i:counts[a] - 1] = routes[a, i + 1:counts[a]].copy()
        counts[a] -= 1
        routes[a, counts[a]] = -1
        b = int(rng.integers(n_routes))
        j = int(rng.integers(counts[b] + 1))
        routes[b, j + 1:counts[b] + 1] = routes[b, j:counts[b]].copy()
        routes[b, j] = u
        counts[b] += 1


def _descend(run: _Fleet, routes: np.ndarray, counts: np.ndarray, args: tuple,
             deadline: float) -> tuple:
    """Run the compiled descent on the routes (in place) in chunks until it converges."""
    while True:
        ex, lat, converged = fleet_kernels.fleet_descent(routes, counts, *args,
                                                         _DESCENT_CHUNK)
        if converged or run.clock.over(deadline):
            return ex, lat


def _descent(run: _Fleet, legs: np.ndarray, start: Optional[tuple], deadline: float,
             offer: Callable) -> tuple:
    """
    Return (routes, counts): greedy insertion (or ``start``), descent and seeded kicks.

    ``offer(routes, counts)`` gets the greedy routes at once (the first plan of a large
    fleet) and the descent's.
    """
    args = (legs, run.climb, run.weights, run.hover, run.budget)
    if start is None:
        priority = np.lexsort((np.arange(run.fleet.n), -run.weights)).astype(np.int64)
        routes, counts = fleet_kernels.greedy_routes(priority, *args)
        offer(routes, counts)
    else:
        routes, counts = start[0].copy(), start[1].copy()
    ex, lat = _descend(run, routes, counts, args, deadline)
    offer(routes, counts)
    for _ in range(max(FLEET_KICKS, run.settings.iterations)):
        if run.clock.over(deadline) or run.fleet.n < 2:
            break
        cand_r, cand_c = routes.copy(), counts.copy()
        _kick(cand_r, cand_c, run.rng)
        c_ex, c_lat = _descend(run, cand_r, cand_c, args, deadline)
        if kernels.better(c_lat, c_ex, lat, ex, 0.0):
            routes, counts, ex, lat = cand_r, cand_c, c_ex, c_lat
    return routes, counts


def _assign(run: _Fleet, start: Optional[tuple], deadline: float, offer: Callable) -> tuple:
    """Return (routes, counts) for the current points: exhaustive when few, else descent."""
    legs = run.legs()
    fleet = run.fleet
    if fleet.k ** fleet.n <= EXHAUSTIVE_MAX and fleet.n <= EXACT_MAX_N:
        return _exhaustive(run, legs)
    return _descent(run, legs, start, deadline, offer)


def _per_route(run: _Fleet, routes: np.ndarray, counts: np.ndarray,
               solve: Callable) -> FleetSolution:
    """Return the solution whose vehicle k flies ``solve(k, users, its sub-problem)``."""
    out = []
    for k in range(run.fleet.k):
        users = tuple(int(u) for u in routes[k, :counts[k]])
        if not users:
            out.append(Route(k, (), None, None))
            continue
        sub = _sub_problem(run, k, users)
        out.append(Route(k, users, sub, solve(k, users, sub)))
    return _solution(run.fleet, out)


def _flown(run: _Fleet, routes: np.ndarray, counts: np.ndarray) -> FleetSolution:
    """Return the solution that flies the routes as they are, at the current points."""
    def fly(k: int, users: tuple, sub: Problem) -> SolveResult:
        pts = np.array([run.points[k][u] for u in users], dtype=float).reshape(-1, 3)
        tour = build_tour(sub, pts, np.arange(len(users)))
        return SolveResult('completed', True, "the assignment step's order at its points",
                           tour, tour.mission_time_s <= sub.vehicle.t_max_s, 0, 0.0, 0.0,
                           'default')
    return _per_route(run, routes, counts, fly)


def _sub_problem(run: _Fleet, k: int, users: tuple) -> Problem:
    """Return vehicle k's problem of ``users``, warm-started from its current points."""
    base = run.fleet.problems[k]
    return Problem(tuple(base.areas[u] for u in users), base.vehicle, base.iw, base.los,
                   tuple(tuple(run.points[k][u]) for u in users), base.travel)


def _solution(fleet: FleetProblem, routes: list) -> FleetSolution:
    """Return the FleetSolution of the routes: the sums of their objectives and excesses."""
    objective = sum(r.result.tour.objective for r in routes if r.result is not None)
    excess = sum(max(r.mission_time_s - fleet.problems[r.vehicle].vehicle.t_max_s, 0.0)
                 for r in routes)
    return FleetSolution(tuple(routes), float(objective), float(excess))


def _refine(run: _Fleet, routes: np.ndarray, counts: np.ndarray, deadline: float,
            stop: StopRequest) -> FleetSolution:
    """Return the solution of the default optimizer on each vehicle's users."""
    busy = [k for k in range(run.fleet.k) if counts[k]]

    def refined(k: int, users: tuple, sub: Problem) -> SolveResult:
        # The time left, shared by this route and the busy ones after it.
        left = max(deadline - time.monotonic(), 0.0)
        share = left / max(len([b for b in busy if b >= k]), 1)
        settings = replace(run.settings, time_limit_s=max(share, 1e-3),
                           seed=run.settings.seed + k)
        return solve_default(sub, settings, None, stop)
    return _per_route(run, routes, counts, refined)


def _points_of(run: _Fleet, solution: FleetSolution) -> None:
    """
    Set every vehicle's point of every user from a solution.

    A user's point on the vehicle that serves it is where the solution serves it; on every
    other vehicle, where it would join that vehicle's route: the node of its area (that
    vehicle's) nearest to the route's point nearest to the user (the point above the station
    or a served user's point).
    """
    for route in solution.routes:
        k = route.vehicle
        mine = set()
        anchors = [run.fleet.problems[k].vehicle.above_m]
        if route.result is not None:
            for q, (_, xyz, _) in route.result.tour.service.items():
                run.points[k][route.users[q]] = xyz
                mine.add(route.users[q])
                anchors.append(np.asarray(xyz, dtype=float))
        tree = cKDTree(np.vstack(anchors)[:, :2])
        areas = run.fleet.problems[k].areas
        others = [u for u in range(len(areas)) if u not in mine]
        if not others:
            continue
        _, near = tree.query([[areas[u].user.x_m, areas[u].user.y_m] for u in others])
        for u, anchor in zip(others, tree.data[near]):
            nodes = np.asarray(areas[u].points_xyz_m, dtype=float).reshape(-1, 3)
            gap = np.hypot(nodes[:, 0] - anchor[0], nodes[:, 1] - anchor[1])
            run.points[k][u] = nodes[int(np.argmin(gap))]


def _routes_of(solution: FleetSolution, n: int) -> tuple:
    """Return (routes, counts) of a solution, each route's users by service time."""
    routes = np.full((len(solution.routes), n), -1, dtype=np.int64)
    counts = np.zeros(len(solution.routes), dtype=np.int64)
    for route in solution.routes:
        if route.result is None:
            continue
        service = route.result.tour.service
        order = sorted(service, key=lambda k: (service[k][0], k))
        routes[route.vehicle, :len(order)] = [route.users[k] for k in order]
        counts[route.vehicle] = len(order)
    return routes, counts


def solve_fleet(fleet: FleetProblem, settings: PlannerConfig,
                progress: ProgressCallback = None, stop: StopRequest = None) -> FleetResult:
    """
    Plan every vehicle's route.

    Parameters
    ----------
    fleet
        The vehicles' problems.
    settings
        Seed, time limit (shared by the whole run), the default optimizer's restarts per
        route (``iterations``) and en-route service.
    progress
        Called with an :class:`anytime.Progress` after every round.
    stop
        Polled with the time limit; True ends the run with the best routes so far.

    Returns
    -------
    FleetResult

    """
    kernels.warm_up()
    fleet_kernels.warm_up()
    clock = Clock(settings.time_limit_s, stop)
    base = fleet.problems[0]
    run = _Fleet(fleet, settings, clock, np.random.default_rng(settings.seed),
                 np.ascontiguousarray(base.weights), np.ascontiguousarray(base.dwell_s),
                 np.array([p.vehicle.climb_s for p in fleet.problems]),
                 np.array([p.vehicle.tour_budget_s for p in fleet.problems]),
                 [start_points(p, [np.asarray(a.points_xyz_m, dtype=float) for a in p.areas])
                  for p in fleet.problems])
    # The best solution: within every T_max first (excess 0), then the lower objective.
    best = AnytimeBest(0.0, clock)
    end = clock.t0 + 0.95 * settings.time_limit_s
    exhaustive = fleet.k ** fleet.n <= EXHAUSTIVE_MAX and fleet.n <= EXACT_MAX_N
    status = 'completed'
    routes = counts = None
    rounds = 0

    def report() -> None:
        if progress is not None:
            progress(Progress('optimizing', rounds, MAX_ROUNDS, best.best_objective_s(),
                              clock.elapsed_s(), len(best.item.service())))

    def offer(found_routes: np.ndarray, found_counts: np.ndarray) -> None:
        # Only the first round's: later assignments start from the best's own routes.
        if routes is None:
            solution = _flown(run, found_routes, found_counts)
            if best.offer(solution.objective, solution.excess_s, solution):
                report()

    for rounds in range(1, MAX_ROUNDS + 1):
        first = routes is None
        now = time.monotonic()
        if not first and end - now < run.legs_s:
            # Not even the legs of another assignment fit in the time left.
            rounds -= 1
            status = 'time_limit'
            break
        # The first assignment gets a quarter of the time; later ones a share of what is left.
        deadline = now + (0.25 if first else 0.1) * max(end - now, 0.0)
        new_routes, new_counts = _assign(run, None if first else (routes, counts), deadline,
                                         offer)
        if not first and _same_sets(new_routes, new_counts, routes, counts):
            break
        if first:
            offer(new_routes, new_counts)
        routes, counts = new_routes, new_counts
        solution = _refine(run, routes, counts, end, stop)
        best.offer(solution.objective, solution.excess_s, solution)
        _points_of(run, best.item)
        routes, counts = _routes_of(best.item, fleet.n)
        report()
        if clock.over(end):
            status = 'cancelled' if clock.stopped() else 'time_limit'
            break
    if clock.stopped():
        status = 'cancelled'
    if not best.found:
        return FleetResult('no_solution', False, 'no routes found', None, False, rounds,
                           clock.elapsed_s(), 0.0)
    solution = best.item
    feasible = solution.excess_s <= 0.0
    busy = sum(1 for r in solution.routes if r.result is not None)
    message = (f'{fleet.k} vehicles ({busy} flying), {rounds} rounds, objective '
               f'{solution.objective:.1f} s')
    if not feasible:
        message += f"; {solution.excess_s:.1f} s beyond the vehicles' t_max in all"
    return FleetResult(status, True, message, solution, feasible, rounds, clock.elapsed_s(),
                       best.time_to_best_s,
                       {'assignment': 'exhaustive' if exhaustive else 'descent'})


def solve_fleet_runs(fleet: FleetProblem, settings: PlannerConfig, runs: int = 1, workers=None,
                     progress: ProgressCallback = None,
                     stop: StopRequest = None) -> FleetResult:
    """
    Run :func:`solve_fleet` ``runs`` times, seeds ``settings.seed`` + 0, 1, ...; keep the best.

    The best: a solution first, then within every T_max, then the lower objective, then the
    lower seed. With ``workers`` (an object whose ``map(fn, items, *shared, batch_size=1)``
    runs ``fn`` on each item, e.g. :class:`uav_priority_planner.workers.Workers` on Ray) the
    runs are its tasks, in parallel; else they run here one after another (``progress`` and
    ``stop`` reach only these). Each run has the whole time limit; the result is the same
    either way as long as no run stops at it.
    """
    seeds = [settings.seed + i for i in range(max(int(runs), 1))]
    if workers is None or len(seeds) == 1:
        outcomes = [_seeded_run(seed, fleet, settings, progress, stop) for seed in seeds]
    else:
        outcomes = workers.map(_seeded_run, seeds, fleet, settings, batch_size=1)
    results = [_expanded(fleet, outcome) for outcome in outcomes]

    def rank(i: int) -> tuple:
        r = results[i]
        return (not r.success, not r.feasible,
                r.solution.objective if r.success else float('inf'), i)

    best = results[min(range(len(results)), key=rank)]
    if len(seeds) == 1:
        return best
    chosen = seeds[results.index(best)]
    return replace(best, message=f'best of {len(seeds)} runs (seed {chosen}): {best.message}',
                   details={**best.details, 'runs': len(seeds), 'best_seed': chosen})


def _seeded_run(seed: int, fleet: FleetProblem, settings: PlannerConfig,
                progress: ProgressCallback = None, stop: StopRequest = None) -> FleetResult:
    """Return :func:`solve_fleet` with ``seed``, each route's problem left out (to send)."""
    result = solve_fleet(fleet, replace(settings, seed=seed), progress, stop)
    if result.solution is None:
        return result
    routes = tuple(replace(r, problem=None) for r in result.solution.routes)
    return replace(result, solution=replace(result.solution, routes=routes))


def _expanded(fleet: FleetProblem, result: FleetResult) -> FleetResult:
    """Return a result of :func:`_seeded_run` with each flying route's problem again."""
    if result.solution is None:
        return result
    routes = []
    for r in result.solution.routes:
        if r.result is not None:
            base = fleet.problems[r.vehicle]
            r = replace(r, problem=Problem(tuple(base.areas[u] for u in r.users), base.vehicle,
                                           base.iw, base.los, travel=base.travel))
        routes.append(r)
    return replace(result, solution=replace(result.solution, routes=tuple(routes)))


def _same_sets(routes_a, counts_a, routes_b, counts_b) -> bool:
    """Return True if every vehicle serves the same users in both (in any order)."""
    return all(set(routes_a[k, :counts_a[k]].tolist()) == set(routes_b[k, :counts_b[k]].tolist())
               for k in range(len(counts_a)))
