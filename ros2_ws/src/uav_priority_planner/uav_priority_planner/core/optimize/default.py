"""
The ``default`` optimizer: alternate exact ordering and continuous service-point refinement.

For a fixed order the objective sum_k W_k |p_k - p_(k-1)| / v (W_k = weight still unserved
while leg k is flown; the return leg has W = 0) is convex in the service points. Starting
from the valid grid node closest to the point above each user, the solver alternates

(a) points: block coordinate descent over each user's exact service region (shrunk by
    ``POINT_MARGIN_M`` so that every point keeps line of sight with room to spare): each
    point in turn moves to the exact minimizer of W_k |p - p_(k-1)| + W_(k+1) |p_(k+1) - p|
    over the region (:func:`kernels.refine_points`); without exact regions (the literal
    Algorithm 3 grid) the same descent runs over the valid grid nodes;
(b) order: the exact dynamic programme for N <= ``EXACT_MAX_N`` (a compiled Held-Karp,
    :func:`kernels.latency_dp`; when its tour exceeds the T_max budget,
    :func:`exact.solve_exact` with the budget, as Algorithm 6 uses it), else an iterated
    local search (2-opt, or-opt, swap descent with double-bridge kicks, :mod:`kernels`),
    lexicographic on (excess over the T_max budget, weighted latency);

until neither improves, then restarts (seeded) from randomly perturbed points while time
remains. (Restarts that instead pick the best joint order and points among each user's
point and random valid nodes, by an exact candidate DP, were tried: on the bench's
instances they reached the same objectives with fewer restarts, so they are not used.) The
search is anytime: every round of (a)-(b) offers its tour, and for N > 14 the weighted greedy tour
is offered first. Every refined point is checked once more with the LoS rule (Algorithm 2)
and replaced by the nearest valid grid node if it fails. Last, users served at a stop are
tried, lowest weight first, as en-route users (served where the path first enters their
region) and kept so when that lowers the objective (users with a dwell time keep their
stop). The best tour that respects T_max is reported (if none does, the best overall).

Dwell times (the UAV hovers at a stop for its user's ``dwell_s``) do not move the best
points for a fixed order; in the order search they lengthen the leg leaving each user in
the weighted latency (:mod:`kernels`), and their sum comes off the T_max budget.

Every leg length comes from the problem's travel model (:mod:`travel`) as matrices handed
to the kernels. The continuous refinement (a) is the closed form of straight legs: with a
travel model whose legs are not straight (``straight_line`` False) the descent runs over
the valid grid nodes with that model's legs.

The run is a sequence of module-level steps over one :class:`_Search` state:
:func:`start_points`, then per restart :func:`alternate` (:func:`order_of` and
:func:`refine` in turn, every round offered by :func:`offer_round`), and last
:func:`en_route_pass`.
"""


from dataclasses import dataclass
import math
import time
from typing import Callable, Optional

import numpy as np
import shapely

from . import kernels
from .alg6 import order_points
from .anytime import AnytimeBest, Clock, ProgressCallback, StopRequest
from .problem import Problem
from .tour import build_tour, result_of, SolveResult, Tour
from ..config import PlannerConfig
from ..constants import MOVE_ABS_TOL, MOVE_REL_TOL, POINT_MARGIN_M
from ..service_area import valid_service_points

#: Largest number of users ordered by the exact dynamic programme.
EXACT_MAX_N = 14

#: Most sweeps of one point refinement.
_MAX_SWEEPS = 200
#: Grid nodes whose legs the grid descent evaluates at a time, best lower bound first.
_NODE_BATCH = 64

#: Double-bridge kicks per order search of the iterated local search (more if time allows
#: is not useful: the outer restarts perturb the points too).
_ILS_KICKS = 30

#: Moves evaluated per call of the compiled local search (the deadline is checked between).
_LS_CHUNK = 200_000

#: Most rounds of one alternation of ordering and refinement.
_MAX_ROUNDS = 100


def _better_key(a: tuple, b: tuple) -> bool:
    """Return True if (excess_s, latency) ``a`` beats ``b``: the local search's own rule."""
    return kernels.better(a[1], a[0], b[1], b[0], 0.0)


def region_edges(areas: list, margin_m: float = POINT_MARGIN_M) -> Optional[tuple]:
    """
    Return the boundary edges of every area's exact region shrunk by ``margin_m`` (CSR).

    Parameters
    ----------
    areas
        ServiceArea of each user.
    margin_m
        Inward offset of the boundaries [m].

    Returns
    -------
    (edges (E, 4) float, edge_start (n + 1,) int) or None
        None if an area has no exact region (the literal Algorithm 3 grid) or a shrunk
        region is empty.

    """
    rows = []
    starts = [0]
    for area in areas:
        if area.region is None or area.region.empty:
            return None
        # Shrink, then drop vertices (moving the boundary by at most margin / 2): the result
        # stays inside the region, with far fewer edges along the disk's arcs.
        shrunk = area.region.polygon.buffer(-margin_m, quad_segs=2).simplify(
            0.5 * margin_m, preserve_topology=True)
        if shrunk.is_empty:
            return None
        parts = shapely.get_parts(shrunk)
        count = 0
        for part in parts:
            for ring in shapely.get_rings(part):
                xy = shapely.get_coordinates(ring)
                if len(xy) >= 2:
                    rows.append(np.hstack([xy[:-1], xy[1:]]))
                    count += len(xy) - 1
        starts.append(starts[-1] + count)
    edges = np.vstack(rows) if rows else np.zeros((0, 4))
    return np.ascontiguousarray(edges, dtype=float), np.asarray(starts, dtype=np.int64)


def legs_m(problem: Problem, pts: np.ndarray) -> tuple:
    """
    Return (dist (n, n), d0 (n,)): the legs between points and from above the station [m].

    Both come from the problem's travel model; they are what the kernels take.
    """
    travel = problem.travel
    return travel.matrix_m(pts), travel.leg_m(pts, problem.vehicle.above_m)


def greedy_order(dist, d0, w) -> np.ndarray:
    """Return the order that always flies next to the least distance per unit of weight."""
    n = len(w)
    left = np.ones(n, dtype=bool)
    cur = d0
    order = []
    for _ in range(n):
        score = np.where(left, cur / np.maximum(w, 1e-300), np.inf)
        k = int(np.argmin(score))
        order.append(k)
        left[k] = False
        cur = dist[k]
    return np.array(order, dtype=np.int64)


def ils_order(dist, d0, w, budget_m: float, rng: np.random.Generator, kicks: int,
              order=None, deadline: float = math.inf,
              stop: Optional[Callable] = None, hover=None) -> list:
    """
    Return an order of fixed points by iterated local search (any N).

    Parameters
    ----------
    dist : (n, n) float
        Legs between the users' points [m] (:func:`legs_m`).
    d0 : (n,) float
        Legs from the point above the station [m].
    w : (n,) float
        w^I_w of each user.
    budget_m
        Largest tour length [m] (inf for none), hovering excluded; tours over it lose to
        tours within it.
    rng
        Random generator of the kicks.
    kicks
        Double-bridge kicks after the first descent.
    order
        Start order (default: weighted greedy).
    deadline
        time.monotonic() after which the best order so far is returned.
    stop
        Polled with the deadline; True also returns the best order so far.
    hover : (n,) float, optional
        Each user's dwell time as a distance [m] (:mod:`kernels`); default none.

    """
    n = len(d0)
    if n <= 1:
        return list(range(n))
    hover = np.zeros(n) if hover is None else np.asarray(hover, dtype=float)
    dist = np.ascontiguousarray(dist, dtype=float)
    d0 = np.ascontiguousarray(d0, dtype=float)
    start = (greedy_order(dist + hover[:, None], d0, w) if order is None
             else np.array(order, dtype=np.int64))

    def over() -> bool:
        return time.monotonic() > deadline or (stop is not None and stop())

    def descend(cur):
        while True:
            lat, length, done = kernels.local_search(cur, dist, d0, w, hover, budget_m,
                                                     _LS_CHUNK)
            if done or over():
                return cur, lat, length

    best, lat, length = descend(start.copy())
    for _ in range(kicks):
        if over():
            break
        cand, c_lat, c_len = descend(kernels.double_bridge(best, rng))
        if kernels.better(c_lat, c_len, lat, length, budget_m):
            best, lat, length = cand, c_lat, c_len
    return [int(k) for k in best]


@dataclass
class _Search:
    """What the steps of one run of the default optimizer share."""

    problem: Problem
    settings: PlannerConfig
    clock: Clock
    best: AnytimeBest
    rng: np.random.Generator
    deadline: float                 # of the search; the en-route pass may run to the limit
    nodes: list                     # each user's valid grid nodes, (k_i, 3) [m]
    regions: Optional[tuple]        # shrunk region boundaries (CSR), or None: grid descent
    hover_m: np.ndarray             # each user's dwell as a distance [m]
    flight_budget_s: float          # T_max less climb, descent and every dwell [s]
    progress: ProgressCallback = None
    done: int = 0                   # restarts done

    def report(self) -> None:
        """Send the progress record of the run so far."""
        if self.progress is not None:
            self.progress(self.best.progress(self.done, self.settings.iterations,
                                             self.problem.n))

    def tour(self, pts, stops, excluded=()) -> Optional[Tour]:
        """Return the tour through ``stops`` at the points ``pts`` (see :func:`build_tour`)."""
        return build_tour(self.problem, pts, stops, excluded,
                          self.settings.en_route_spacing_m)


def start_points(problem: Problem, nodes: list) -> np.ndarray:
    """
    Return the start point of each user (n, 3) [m].

    The valid grid node closest to the point above the user, or the problem's warm-start
    point where it is at one of the area's altitudes and still serves its user (Algorithm 2).
    """
    n = problem.n
    start = np.array([nodes[i][np.argmin(np.linalg.norm(nodes[i][:, :2]
                                                        - [a.user.x_m, a.user.y_m], axis=1))]
                      for i, a in enumerate(problem.areas)]).reshape(n, 3)
    for i, point in enumerate(problem.warm_start):
        if point is None:
            continue
        area = problem.areas[i]
        p = np.array(point, dtype=float)
        # Only at one of the area's altitudes (a previous plan may have flown elsewhere).
        if not np.any(np.abs(np.asarray(area.altitudes_m) - p[2]) <= 1e-6):
            continue
        if valid_service_points(p[None, :], area.user, area.d_max_m, problem.los)[0]:
            start[i] = p
    return start


def checked(search: _Search, pts: np.ndarray) -> np.ndarray:
    """Replace every point that fails Algorithm 2 by the nearest valid grid node (in place)."""
    problem = search.problem
    for i, area in enumerate(problem.areas):
        if not valid_service_points(pts[i:i + 1], area.user, area.d_max_m, problem.los)[0]:
            nodes = search.nodes[i]
            pts[i] = nodes[np.argmin(np.linalg.norm(nodes - pts[i], axis=1))]
    return pts


def order_of(search: _Search, pts: np.ndarray, current) -> list:
    """
    Return the best order of the fixed points ``pts``.

    N <= ``EXACT_MAX_N``: the compiled Held-Karp, or, when its tour is too long for the
    T_max budget, the exact recursion with the budget; else the iterated local search from
    ``current`` (None: the weighted greedy order).
    """
    problem = search.problem
    weights = problem.weights
    speed = problem.vehicle.speed_mps
    dist, d0 = legs_m(problem, pts)
    if problem.n <= EXACT_MAX_N:
        order, _ = kernels.latency_dp(d0, dist, weights, search.hover_m)
        if (kernels.evaluate(order, dist, d0, weights, search.hover_m)[1]
                <= search.flight_budget_s * speed):
            return [int(k) for k in order]
        # The unbounded optimum is too long: the exact recursion with the budget.
        users = np.arange(problem.n)
        left = search.deadline - time.monotonic()
        found = (order_points(problem, users, pts, problem.vehicle.tour_budget_s, 'dp', left)
                 or order_points(problem, users, pts, math.inf, 'dp', left))
        if found is not None:
            return found
    return ils_order(dist, d0, weights, search.flight_budget_s * speed, search.rng, _ILS_KICKS,
                     current, search.deadline, search.clock.stopped, search.hover_m)


def refine_on_grid(problem: Problem, order, pts: np.ndarray, nodes: list) -> None:
    """
    Coordinate descent of each visited user's point over its valid grid nodes (in place).

    A node's cost is evaluated in the order of its lower bound (the travel model's
    :meth:`travel.TravelModel.lower_bound_m`), in batches, until the bound of the next
    node is no better than the best cost found: the same argmin as evaluating every node.
    """
    travel = problem.travel
    above = problem.vehicle.above_m
    n = len(order)
    ws = problem.weights[np.asarray(order)]
    remaining = np.append(ws.sum() - np.concatenate([[0.0], np.cumsum(ws)[:-1]]), 0.0)
    for _sweep in range(_MAX_SWEEPS):
        moved = False
        for k, u in enumerate(order):
            prev = above if k == 0 else pts[order[k - 1]]
            nxt = above if k == n - 1 else pts[order[k + 1]]
            j, cost = _best_node(travel, nodes[u], prev, nxt, remaining[k], remaining[k + 1])
            now = (remaining[k] * travel.leg_m(pts[u], prev)
                   + remaining[k + 1] * travel.leg_m(pts[u], nxt))
            if cost < now * (1.0 - MOVE_REL_TOL) - MOVE_ABS_TOL:
                pts[u] = nodes[u][j]
                moved = True
        if not moved:
            break


def _best_node(travel, cand: np.ndarray, prev: np.ndarray, nxt: np.ndarray, w_in: float,
               w_out: float) -> tuple:
    """Return (index, cost) of the node minimizing w_in |prev, c| + w_out |c, next|."""
    bound = w_in * travel.lower_bound_m(cand, prev) + w_out * travel.lower_bound_m(cand, nxt)
    ranked = np.argsort(bound, kind='stable')
    best, best_j = np.inf, -1
    for start in range(0, len(ranked), _NODE_BATCH):
        idx = ranked[start:start + _NODE_BATCH]
        if bound[idx[0]] >= best:
            break
        cost = (w_in * travel.leg_m(cand[idx], prev) + w_out * travel.leg_m(cand[idx], nxt))
        i = int(np.argmin(cost))
        if cost[i] < best:
            best, best_j = float(cost[i]), int(idx[i])
    return best_j, best


def refine(search: _Search, order, pts: np.ndarray) -> None:
    """Move the points to their best positions for ``order`` (in place), step (a)."""
    problem = search.problem
    if search.regions is None:
        refine_on_grid(problem, order, pts, search.nodes)
        return
    xy = np.ascontiguousarray(pts[:, :2])
    kernels.refine_points(np.asarray(order, dtype=np.int64), xy, problem.vehicle.above_m[:2],
                          problem.weights, search.regions[0], search.regions[1], _MAX_SWEEPS)
    pts[:, :2] = xy


def order_keys(search: _Search, pts: np.ndarray, *orders) -> list:
    """Return (excess over the flight budget [s], weighted latency [m]) of each order."""
    problem = search.problem
    dist, d0 = legs_m(problem, pts)
    keys = []
    for order in orders:
        lat, length = kernels.evaluate(np.asarray(order, dtype=np.int64), dist, d0,
                                       problem.weights, search.hover_m)
        keys.append((max(length / problem.vehicle.speed_mps - search.flight_budget_s, 0.0),
                     lat))
    return keys


def offer_round(search: _Search, order, pts: np.ndarray) -> None:
    """Offer the tour of the current order and points (anytime: every round)."""
    if search.best.offer_tour(search.tour(checked(search, pts.copy()), order)):
        search.report()


def alternate(search: _Search, pts: np.ndarray) -> None:
    """Alternate ordering and refinement from ``pts`` until a round does not improve."""
    order = order_of(search, pts, None)
    (key,) = order_keys(search, pts, order)
    offer_round(search, order, pts)
    for _round in range(_MAX_ROUNDS):
        if search.clock.over(search.deadline):
            break
        trial = pts.copy()
        refine(search, order, trial)
        new_order = order_of(search, trial, order)
        new_key, old_key = order_keys(search, trial, new_order, order)
        if old_key <= new_key:
            new_order, new_key = order, old_key
        # A round that does not lower (excess over the budget, latency) ends the descent.
        if not _better_key(new_key, key):
            break
        pts, order, key = trial, new_order, new_key
        offer_round(search, order, pts)


def perturbed(search: _Search, pts: np.ndarray) -> np.ndarray:
    """Return a copy of ``pts`` where each user keeps its point or gets a random valid node."""
    out = pts.copy()
    for i, nodes in enumerate(search.nodes):
        if search.rng.random() < 0.5:
            out[i] = nodes[search.rng.integers(len(nodes))]
    return out


def en_route_pass(search: _Search, best_pts: np.ndarray) -> None:
    """Drop stops, lowest weight first, while serving that user on the way lowers the objective."""
    problem = search.problem
    best = search.best
    stops = list(best.item.stop_users)
    excluded = []
    areas = problem.areas
    for u in sorted(stops, key=lambda i: (areas[i].user.w, areas[i].user.user_id)):
        if problem.dwell_s[u] > 0.0:
            continue
        if search.clock.over():
            break
        trial_stops = [s for s in stops if s != u]
        if best.offer_tour(search.tour(best_pts, trial_stops, excluded + [u])):
            stops, excluded = trial_stops, excluded + [u]
    search.report()


def solve_default(problem: Problem, settings: PlannerConfig, progress: ProgressCallback = None,
                  stop: StopRequest = None) -> SolveResult:
    """
    Plan with the default optimizer.

    Parameters
    ----------
    problem
        The problem (every area non-empty); its ``warm_start`` points, where they still
        serve their users (Algorithm 2), are where the first restart starts.
    settings
        Seed, time limit, nominal iterations (restarts), en-route service and its sampling
        step.
    progress
        Called with an :class:`anytime.Progress` whenever the best tour improves and after
        every restart.
    stop
        Polled with the time limit; when it returns True the run ends with the best tour so
        far (status 'cancelled'; the en-route step is skipped).

    Returns
    -------
    SolveResult
        ``status`` is 'completed', 'time_limit', 'cancelled' or 'no_solution'.

    """
    kernels.warm_up()
    clock = Clock(settings.time_limit_s, stop)
    n = problem.n
    vehicle = problem.vehicle
    nodes = [np.asarray(a.points_xyz_m, dtype=float) for a in problem.areas]
    search = _Search(
        problem, settings, clock, AnytimeBest(vehicle.t_max_s, clock),
        np.random.default_rng(settings.seed),
        # The search stops at 90 % of the limit; the en-route step gets the rest.
        clock.t0 + 0.9 * settings.time_limit_s, nodes,
        region_edges(problem.areas) if problem.travel.straight_line else None,
        problem.dwell_s * vehicle.speed_mps,
        # What is left for flying once every user's dwell is taken off [s].
        vehicle.tour_budget_s - float(problem.dwell_s.sum()), progress)
    best = search.best
    total = int(settings.iterations)
    start = start_points(problem, nodes)
    status = 'completed'
    best_pts = None
    if n > EXACT_MAX_N:
        # A first plan at once: the weighted greedy order over the start points.
        dist, d0 = legs_m(problem, start)
        offer_round(search, list(greedy_order(dist + search.hover_m[:, None], d0,
                                              problem.weights)), start)
    for it in range(max(total, 1)):
        if it > 0 and clock.over(search.deadline):
            status = 'cancelled' if clock.stopped() else 'time_limit'
            break
        pts = start.copy() if it == 0 or best_pts is None else perturbed(search, best_pts)
        before = best.item
        # alternate() has offered every tour it went through, its last one included.
        alternate(search, pts)
        if best.item is not before or best_pts is None:
            best_pts = np.array([best.item.service[i][1] for i in range(n)]).reshape(n, 3)
        search.done = it + 1
        search.report()
    if settings.en_route and best.found and best_pts is not None and not clock.stopped():
        en_route_pass(search, best_pts)
    if clock.stopped():
        status = 'cancelled'
    if not best.found:
        return SolveResult('no_solution', False, 'no tour found', None, False, search.done,
                           clock.elapsed_s(), 0.0, 'default')
    return result_of(best, status, 'default', search.done, clock,
                     f'{search.done} restarts, best objective {best.objective:.1f} s')
