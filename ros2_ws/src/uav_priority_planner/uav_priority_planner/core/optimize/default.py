"""
The ``default`` optimizer: alternate exact ordering and per-user service-point refinement.

For a fixed order the objective sum_k W_k |p_k - p_(k-1)| / v (W_k = weight still unserved
while leg k is flown; the return leg has W = 0) is convex in the service points. Starting
from the valid grid node closest to the point above each user, the solver alternates

(a) points: coordinate descent over each user's valid grid nodes (for the user at visit k,
    the node minimizing W_k |p - p_(k-1)| + W_(k+1) |p_(k+1) - p|, vectorized over all its
    nodes), sweeping until no point changes;
(b) order: the exact dynamic programme (:func:`exact.solve_exact`, one candidate per user,
    the T_max budget as Algorithm 6 uses it) for N <= ``EXACT_MAX_N``, else greedy insertion
    plus a 2-opt / or-opt local search evaluated in batches with numpy;

until neither improves, then restarts (seeded) from randomly perturbed points while time
remains. Last, users served at a stop are tried, lowest weight first, as en-route users
(served where the path first enters their region) and kept so when that lowers the
objective. The best tour that respects T_max is reported (if none does, the best overall).
"""

import math
import time
from typing import Callable, Optional

import numpy as np

from .alg6 import _order, Alg6Result
from .tour import build_tour, Tour
from ..config import PlannerSettings
from ..geometry.los import LosIndex

#: Largest number of users ordered by the exact dynamic programme.
EXACT_MAX_N = 14

#: Relative improvement below which a step counts as no change.
_REL_TOL = 1e-12


def _latency(order, pts, above, w) -> float:
    """Return sum_k W_k |p_k - p_(k-1)| (distance-weighted, not divided by speed)."""
    if len(order) == 0:
        return 0.0
    path = np.vstack([above[None, :], pts[order]])
    legs = np.linalg.norm(np.diff(path, axis=0), axis=1)
    ws = w[order]
    remaining = ws.sum() - np.concatenate([[0.0], np.cumsum(ws)[:-1]])
    return float(np.dot(remaining, legs))


def _latency_batch(orders: np.ndarray, dist: np.ndarray, d0: np.ndarray, w: np.ndarray):
    """Return the weighted latency of every row of ``orders`` ((m, n) int)."""
    ws = w[orders]
    remaining = ws.sum(axis=1, keepdims=True) - np.cumsum(ws, axis=1) + ws
    legs = np.concatenate([d0[orders[:, :1]], dist[orders[:, :-1], orders[:, 1:]]], axis=1)
    return np.einsum('ij,ij->i', remaining, legs)


def _local_search_order(pts, above, w, order=None, deadline=math.inf) -> list:
    """Return an order by weighted greedy + best-improvement 2-opt / or-opt (any N)."""
    n = len(pts)
    if n <= 1:
        return list(range(n))
    dist = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    d0 = np.linalg.norm(pts - above, axis=1)
    if order is None:
        # Greedy: next the user with the least distance per unit of weight.
        left = set(range(n))
        cur = d0
        order = []
        while left:
            idx = np.array(sorted(left))
            k = int(idx[np.argmin(cur[idx] / np.maximum(w[idx], 1e-300))])
            order.append(k)
            left.remove(k)
            cur = dist[k]
    order = np.array(order, dtype=int)
    best = float(_latency_batch(order[None, :], dist, d0, w)[0])
    ii, jj = np.triu_indices(n, 1)
    ar = np.arange(n)
    while time.monotonic() < deadline:
        moves = []
        # 2-opt: reverse order[i..j].
        rev = np.tile(order, (ii.size, 1))
        for r, (i, j) in enumerate(zip(ii, jj)):
            rev[r, i:j + 1] = order[i:j + 1][::-1]
        moves.append(rev)
        # Or-opt (single relocation): take position i, insert it at position j.
        src, dst = np.meshgrid(ar, ar, indexing='ij')
        keep = src != dst
        src, dst = src[keep], dst[keep]
        rel = np.empty((src.size, n), dtype=int)
        for r, (i, j) in enumerate(zip(src, dst)):
            rest = np.delete(order, i)
            rel[r] = np.insert(rest, j, order[i])
        moves.append(rel)
        cand = np.vstack(moves)
        cost = _latency_batch(cand, dist, d0, w)
        k = int(np.argmin(cost))
        if cost[k] < best * (1.0 - 1e-12):
            best = float(cost[k])
            order = cand[k].copy()
        else:
            break
    return [int(k) for k in order]


def _refine_points(order, choice, nodes, above, w) -> bool:
    """Coordinate descent of each visited user's node for a fixed order; True if changed."""
    n = len(order)
    if n == 0:
        return False
    ws = w[np.asarray(order)]
    remaining = np.append(ws.sum() - np.concatenate([[0.0], np.cumsum(ws)[:-1]]), 0.0)
    changed = False
    for _sweep in range(1000):
        moved = False
        for k, u in enumerate(order):
            prev = above if k == 0 else nodes[order[k - 1]][choice[order[k - 1]]]
            nxt = above if k == n - 1 else nodes[order[k + 1]][choice[order[k + 1]]]
            cand = nodes[u]
            cost = (remaining[k] * np.linalg.norm(cand - prev, axis=1)
                    + remaining[k + 1] * np.linalg.norm(cand - nxt, axis=1))
            j = int(np.argmin(cost))
            if cost[j] < cost[choice[u]] * (1.0 - 1e-12) - 1e-12:
                choice[u] = j
                moved = True
        if not moved:
            break
        changed = True
    return changed


def solve_default(areas: list, station_m, altitude_m: float, speed_mps: float, t_max_s: float,
                  iw: float, los: LosIndex, params: PlannerSettings,
                  on_progress: Optional[Callable] = None, en_route: bool = True) -> Alg6Result:
    """
    Plan with the default optimizer (same inputs and result as :func:`alg6.solve_alg6`).

    Parameters
    ----------
    areas
        ServiceArea of each user to serve (all non-empty).
    station_m : (3,) float
        Charging station [m]; the UAV climbs from it to ``altitude_m``.
    altitude_m
        Flight altitude [m].
    speed_mps
        Constant speed [m/s].
    t_max_s
        Largest mission time [s].
    iw
        Priority exponent I_w.
    los
        Line-of-sight index (for the exact en-route checks).
    params
        Seed, time limit, nominal iterations (restarts), en-route sampling step.
    on_progress
        Called as on_progress(iteration, iterations_total, best_objective, elapsed_s).
    en_route
        Whether to try serving users on the way instead of at a stop (step 3).

    Returns
    -------
    Alg6Result
        ``status`` is 'completed', 'time_limit' or 'no_solution'.

    """
    t0 = time.monotonic()
    # The search stops at 90 % of the limit; the en-route step gets the rest.
    deadline = t0 + 0.9 * params.time_limit_s
    hard_deadline = t0 + params.time_limit_s
    areas = list(areas)
    n = len(areas)
    station = np.asarray(station_m, dtype=float)
    above = np.array([station[0], station[1], altitude_m])
    climb_s = (altitude_m - station[2]) / speed_mps
    weights = np.array([a.user.w for a in areas], dtype=float) ** iw
    nodes = [np.asarray(a.points_xyz_m, dtype=float) for a in areas]
    budget_s = t_max_s - 2.0 * climb_s
    rng = np.random.default_rng(params.seed)
    total = int(params.iterations)

    best: Optional[Tour] = None
    best_key = (True, math.inf)
    time_to_best = 0.0
    status = 'completed'

    def tour_of(choice, stops, excluded=()) -> Optional[Tour]:
        chosen = np.array([nodes[i][choice[i]] for i in range(n)]).reshape(n, 3)
        return build_tour(areas, chosen, np.asarray(stops, dtype=int),
                          np.asarray(excluded, dtype=int), above, climb_s, weights, speed_mps,
                          los, params.en_route_spacing_m)

    def offer(tour: Optional[Tour]) -> None:
        nonlocal best, best_key, time_to_best
        if tour is None:
            return
        key = (tour.mission_time_s > t_max_s, tour.objective)
        if key < best_key:
            best, best_key = tour, key
            time_to_best = time.monotonic() - t0

    def order_of(choice, current) -> list:
        pts = np.array([nodes[i][choice[i]] for i in range(n)]).reshape(n, 3)
        if n <= EXACT_MAX_N:
            left = deadline - time.monotonic()
            found = (_order(above, pts, weights, speed_mps, budget_s, 'dp', left)
                     or _order(above, pts, weights, speed_mps, math.inf, 'dp', left))
            if found is not None:
                return found
        return _local_search_order(pts, above, weights, current, deadline)

    def alternate(choice) -> tuple:
        order = order_of(choice, None)
        pts = np.array([nodes[i][choice[i]] for i in range(n)]).reshape(n, 3)
        cost = _latency(order, pts, above, weights)
        for _round in range(100):
            if time.monotonic() > deadline:
                break
            _refine_points(order, choice, nodes, above, weights)
            pts = np.array([nodes[i][choice[i]] for i in range(n)]).reshape(n, 3)
            new_order = order_of(choice, order)
            new_cost = _latency(new_order, pts, above, weights)
            # The exact order respects the T_max budget: keep it even when it costs more.
            if n <= EXACT_MAX_N or new_cost < _latency(order, pts, above, weights):
                order = new_order
            else:
                new_cost = _latency(order, pts, above, weights)
            if new_cost >= cost * (1.0 - _REL_TOL):
                break
            cost = new_cost
        return order, choice

    # Start: the node closest to the point above each user.
    start = [int(np.argmin(np.linalg.norm(nodes[i][:, :2] - [a.user.x_m, a.user.y_m], axis=1)))
             for i, a in enumerate(areas)]
    done = 0
    best_choice = None
    for it in range(max(total, 1)):
        if it > 0 and time.monotonic() > deadline:
            status = 'time_limit'
            break
        if it == 0 or best_choice is None:
            choice = list(start)
        else:
            # Perturb the best points: each user keeps its node or gets a random valid one.
            choice = [int(rng.integers(len(nodes[i]))) if rng.random() < 0.5 else best_choice[i]
                      for i in range(n)]
        order, choice = alternate(choice)
        before = best
        offer(tour_of(choice, order))
        if best is not before or best_choice is None:
            best_choice = list(choice)
        done = it + 1
        if on_progress is not None:
            on_progress(done, total, best.objective if best else math.nan,
                        time.monotonic() - t0)

    # En-route service: drop stops, lowest weight first, while that lowers the objective.
    if en_route and best is not None and best_choice is not None:
        stops = list(best.stop_users)
        excluded = []
        for u in sorted(stops, key=lambda i: (areas[i].user.w, areas[i].user.user_id)):
            if time.monotonic() > hard_deadline:
                break
            trial_stops = [s for s in stops if s != u]
            tour = tour_of(best_choice, trial_stops, excluded + [u])
            if tour is None:
                continue
            key = (tour.mission_time_s > t_max_s, tour.objective)
            if key < best_key:
                best, best_key = tour, key
                time_to_best = time.monotonic() - t0
                stops, excluded = trial_stops, excluded + [u]
        if on_progress is not None:
            on_progress(done, total, best.objective, time.monotonic() - t0)

    elapsed = time.monotonic() - t0
    if best is None:
        return Alg6Result('no_solution', False, 'no tour found', None, False, done, elapsed, 0.0)
    feasible = best.mission_time_s <= t_max_s
    message = (f'{done} restarts, best objective {best.objective:.1f} s' if feasible else
               f'best mission time {best.mission_time_s:.1f} s exceeds t_max {t_max_s:.1f} s')
    return Alg6Result(status, True, message, best, feasible, done, elapsed, time_to_best)
