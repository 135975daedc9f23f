"""
Compiled loops of the fleet optimizer: K routes over fixed service points (numba, cached).

Routes are rows of ``routes`` (K, n) int, the first ``counts[k]`` entries of row k being the
users vehicle k serves in flight order (-1 beyond). Each vehicle has its own travel times
``legs`` (K, n + 1, n + 1) [s] between the point above its station (index 0) and its service
point of every user (index u + 1; each vehicle may serve a user from another point), its own
climb time ``climb`` (K,) [s] (service times count from the common start, so a user served
by vehicle k waits for its climb too) and its own airborne budget ``budget`` (K,) [s] (T_max
less climb and descent). ``hover`` (n,) [s] is each user's dwell at its stop.

A route's cost is (excess, latency): excess = max(0, airborne time with every hover - its
budget), latency = sum_u w_u t_u with t_u the time user u's service starts. The fleet's is
the sum over routes, compared lexicographically (:func:`kernels.better`). The descent
(:func:`fleet_descent`) moves users between routes (relocation to any position, swaps),
each move screened in O(1) from the routes' arrival times and suffix weights and then
re-evaluated exactly, and improves each route's own order by the single-vehicle local
search (:func:`kernels.local_search`).
"""

import numba
import numpy as np

from .kernels import better, local_search


@numba.njit(cache=True)
def route_cost(route, count, legs, climb, weights, hover, budget):
    """Return (excess, latency, airborne time with hovers) of one route [s]."""
    t = climb
    prev = 0
    latency = 0.0
    airborne = 0.0
    for q in range(count):
        u = route[q]
        leg = legs[prev, u + 1]
        t += leg
        latency += weights[u] * t
        t += hover[u]
        airborne += leg + hover[u]
        prev = u + 1
    if count:
        airborne += legs[prev, 0]
    return max(airborne - budget, 0.0), latency, airborne


@numba.njit(cache=True)
def _stats(route, count, legs, climb, weights, hover, arrival, suffix):
    """Fill each stop's service start ``arrival`` [s] and ``suffix`` weight (w from it on)."""
    t = climb
    prev = 0
    for q in range(count):
        u = route[q]
        t += legs[prev, u + 1]
        arrival[q] = t
        t += hover[u]
        prev = u + 1
    total = 0.0
    for q in range(count - 1, -1, -1):
        total += weights[route[q]]
        suffix[q] = total
    suffix[count] = 0.0


@numba.njit(cache=True)
def fleet_cost(routes, counts, legs, climb, weights, hover, budget):
    """Return the fleet's (excess, latency) [s]: the sums over its routes."""
    excess = 0.0
    latency = 0.0
    for k in range(counts.size):
        e, lat, _ = route_cost(routes[k], counts[k], legs[k], climb[k], weights, hover,
                               budget[k])
        excess += e
        latency += lat
    return excess, latency


@numba.njit(cache=True)
def _remove(route, count, i):
    for q in range(i, count - 1):
        route[q] = route[q + 1]
    route[count - 1] = -1


@numba.njit(cache=True)
def _insert(route, count, j, u):
    for q in range(count, j, -1):
        route[q] = route[q - 1]
    route[j] = u


@numba.njit(cache=True)
def _intra(route, count, legs, weights, hover, budget, max_evaluations):
    """Improve one route's order by the single-vehicle local search (in place)."""
    if count < 2:
        return
    order = route[:count].copy()
    dwell = 0.0
    for q in range(count):
        dwell += hover[order[q]]
    # The single-vehicle search flies out and back on the same legs (d0) and takes the
    # hovering off the budget, as the default optimizer does.
    dist = np.ascontiguousarray(legs[1:, 1:])
    d0 = np.ascontiguousarray(legs[0, 1:])
    local_search(order, dist, d0, weights, hover, budget - dwell, max_evaluations)
    route[:count] = order


@numba.njit(cache=True)
def _update(k, routes, counts, legs, climb, weights, hover, budget, arrival, suffix, length,
            excess, latency):
    """Recompute route k's arrival times, suffix weights and cost."""
    _stats(routes[k], counts[k], legs[k], climb[k], weights, hover, arrival[k], suffix[k])
    e, lat, air = route_cost(routes[k], counts[k], legs[k], climb[k], weights, hover,
                             budget[k])
    excess[k] = e
    latency[k] = lat
    length[k] = air


@numba.njit(cache=True)
def _exact_gain(a, b, routes, counts, legs, climb, weights, hover, budget, excess, latency):
    """Return True if routes a and b as they now are beat their costs in the arrays."""
    ea, la, _ = route_cost(routes[a], counts[a], legs[a], climb[a], weights, hover, budget[a])
    eb, lb, _ = route_cost(routes[b], counts[b], legs[b], climb[b], weights, hover, budget[b])
    tot_ex = excess.sum()
    tot_lat = latency.sum()
    return better(tot_lat - latency[a] - latency[b] + la + lb,
                  tot_ex - excess[a] - excess[b] + ea + eb, tot_lat, tot_ex, 0.0)


@numba.njit(cache=True)
def _move_user(a, i, routes, counts, legs, climb, weights, hover, budget, arrival, suffix,
               length, excess, latency):
    """
    Apply the first move of the user at (a, i) to another route that lowers the cost.

    The moves: relocation to any position of another route, swap with a user there.
    Returns (the other route, or -1 if none, moves evaluated).
    """
    n_routes = counts.size
    tot_ex = excess.sum()
    tot_lat = latency.sum()
    la = legs[a]
    u = routes[a, i]
    p = 0 if i == 0 else routes[a, i - 1] + 1
    s = 0 if i == counts[a] - 1 else routes[a, i + 1] + 1
    t_prev = climb[a] if i == 0 else arrival[a, i - 1] + hover[routes[a, i - 1]]
    cut = la[p, u + 1] + la[u + 1, s] - la[p, s]
    # Route a without u: the users after it are served earlier.
    lat_a = latency[a] - weights[u] * arrival[a, i] - (cut + hover[u]) * suffix[a, i + 1]
    ex_a = max(length[a] - cut - hover[u] - budget[a], 0.0)
    evaluations = 0
    for b in range(n_routes):
        if b == a:
            continue
        lb = legs[b]
        cb = counts[b]
        # Relocation of u to position j of route b.
        for j in range(cb + 1):
            p2 = 0 if j == 0 else routes[b, j - 1] + 1
            s2 = 0 if j == cb else routes[b, j] + 1
            t0 = climb[b] if j == 0 else arrival[b, j - 1] + hover[routes[b, j - 1]]
            add = lb[p2, u + 1] + lb[u + 1, s2] - lb[p2, s2]
            lat_b = (latency[b] + weights[u] * (t0 + lb[p2, u + 1])
                     + (add + hover[u]) * suffix[b, j])
            ex_b = max(length[b] + add + hover[u] - budget[b], 0.0)
            evaluations += 1
            if better(tot_lat - latency[a] - latency[b] + lat_a + lat_b,
                      tot_ex - excess[a] - excess[b] + ex_a + ex_b, tot_lat, tot_ex, 0.0):
                # Screened in O(1): apply it, and keep it if it is better evaluated exactly.
                _remove(routes[a], counts[a], i)
                counts[a] -= 1
                _insert(routes[b], cb, j, u)
                counts[b] += 1
                if _exact_gain(a, b, routes, counts, legs, climb, weights, hover, budget,
                               excess, latency):
                    return b, evaluations
                _remove(routes[b], counts[b], j)
                counts[b] -= 1
                _insert(routes[a], counts[a], i, u)
                counts[a] += 1
        # Swap of u with v at position j of route b: v in u's place, u in v's.
        for j in range(cb):
            v = routes[b, j]
            p2 = 0 if j == 0 else routes[b, j - 1] + 1
            s2 = 0 if j == cb - 1 else routes[b, j + 1] + 1
            t0 = climb[b] if j == 0 else arrival[b, j - 1] + hover[routes[b, j - 1]]
            d_a = (la[p, v + 1] + la[v + 1, s]) - (la[p, u + 1] + la[u + 1, s])
            lat_a2 = (latency[a] - weights[u] * arrival[a, i]
                      + weights[v] * (t_prev + la[p, v + 1])
                      + (d_a + hover[v] - hover[u]) * suffix[a, i + 1])
            d_b = (lb[p2, u + 1] + lb[u + 1, s2]) - (lb[p2, v + 1] + lb[v + 1, s2])
            lat_b2 = (latency[b] - weights[v] * arrival[b, j]
                      + weights[u] * (t0 + lb[p2, u + 1])
                      + (d_b + hover[u] - hover[v]) * suffix[b, j + 1])
            ex_a2 = max(length[a] + d_a + hover[v] - hover[u] - budget[a], 0.0)
            ex_b2 = max(length[b] + d_b + hover[u] - hover[v] - budget[b], 0.0)
            evaluations += 1
            if better(tot_lat - latency[a] - latency[b] + lat_a2 + lat_b2,
                      tot_ex - excess[a] - excess[b] + ex_a2 + ex_b2, tot_lat, tot_ex, 0.0):
                routes[a, i] = v
                routes[b, j] = u
                if _exact_gain(a, b, routes, counts, legs, climb, weights, hover, budget,
                               excess, latency):
                    return b, evaluations
                routes[a, i] = u
                routes[b, j] = v
    return -1, evaluations


@numba.njit(cache=True)
def fleet_descent(routes, counts, legs, climb, weights, hover, budget, max_evaluations):
    """
    Improve the routes in place until no move lowers the fleet's cost.

    The moves: relocation of a user to any position of another route and swaps of two users
    of two routes (each screened in O(1) from the routes' arrival times and suffix weights,
    then evaluated exactly), and within every route that changed, the single-vehicle local
    search (:func:`kernels.local_search`: 2-opt, or-opt, swaps).

    Parameters
    ----------
    routes : (K, n) int
        Each vehicle's users in flight order, -1 beyond ``counts``; updated in place.
    counts : (K,) int
        Users of each route; updated in place.
    legs : (K, n + 1, n + 1) float
        Each vehicle's travel times [s] (index 0: above its station; u + 1: its point of
        user u), hovering excluded; symmetric.
    climb : (K,) float
        Each vehicle's climb time [s].
    weights : (n,) float
        w^I_w of each user.
    hover : (n,) float
        Each user's dwell time [s].
    budget : (K,) float
        Each vehicle's airborne budget [s] (T_max less climb and descent).
    max_evaluations
        Most moves between routes evaluated (each route's own search gets the same bound
        per call) before returning.

    Returns
    -------
    (excess, latency, converged)
        The fleet's cost; ``converged`` is False when the evaluation budget ran out first.

    """
    n_routes, n = routes.shape
    arrival = np.zeros((n_routes, n + 1))
    suffix = np.zeros((n_routes, n + 1))
    length = np.zeros(n_routes)
    excess = np.zeros(n_routes)
    latency = np.zeros(n_routes)
    dirty = np.ones(n_routes, dtype=np.bool_)
    evaluations = 0
    while True:
        for k in range(n_routes):
            if dirty[k]:
                _intra(routes[k], counts[k], legs[k], weights, hover, budget[k],
                       max_evaluations)
                dirty[k] = False
            _update(k, routes, counts, legs, climb, weights, hover, budget, arrival, suffix,
                    length, excess, latency)
        moved = False
        for a in range(n_routes):
            i = 0
            while i < counts[a]:
                b, used = _move_user(a, i, routes, counts, legs, climb, weights, hover, budget,
                                     arrival, suffix, length, excess, latency)
                evaluations += used
                if b < 0:
                    i += 1
                    continue
                moved = True
                dirty[a] = True
                dirty[b] = True
                _update(a, routes, counts, legs, climb, weights, hover, budget, arrival,
                        suffix, length, excess, latency)
                _update(b, routes, counts, legs, climb, weights, hover, budget, arrival,
                        suffix, length, excess, latency)
                if evaluations >= max_evaluations:
                    ex, lat = fleet_cost(routes, counts, legs, climb, weights, hover, budget)
                    return ex, lat, False
        if not moved:
            break
    ex, lat = fleet_cost(routes, counts, legs, climb, weights, hover, budget)
    return ex, lat, True


@numba.njit(cache=True)
def greedy_routes(priority, legs, climb, weights, hover, budget):
    """
    Return (routes, counts): users inserted in ``priority`` order, each where it costs least.

    Each user goes to the route and position that raise the fleet's (excess, latency) least
    (every insertion evaluated exactly).
    """
    n_routes = legs.shape[0]
    n = priority.size
    routes = np.full((n_routes, n), -1, dtype=np.int64)
    counts = np.zeros(n_routes, dtype=np.int64)
    for q in range(n):
        u = priority[q]
        best_k = -1
        best_j = -1
        best_ex = np.inf
        best_lat = np.inf
        for k in range(n_routes):
            c = counts[k]
            base_ex, base_lat, _ = route_cost(routes[k], c, legs[k], climb[k], weights, hover,
                                              budget[k])
            for j in range(c + 1):
                _insert(routes[k], c, j, u)
                ex, lat, _ = route_cost(routes[k], c + 1, legs[k], climb[k], weights, hover,
                                        budget[k])
                _remove(routes[k], c + 1, j)
                d_ex = ex - base_ex
                d_lat = lat - base_lat
                if best_k < 0 or better(d_lat, d_ex, best_lat, best_ex, 0.0):
                    best_k, best_j, best_ex, best_lat = k, j, d_ex, d_lat
        _insert(routes[best_k], counts[best_k], best_j, u)
        counts[best_k] += 1
    return routes, counts


def warm_up() -> None:
    """Compile (or load from the disk cache) the fleet kernels at the types they are used."""
    legs = np.ones((2, 3, 3))
    w = np.ones(2)
    hover = np.zeros(2)
    climb = np.zeros(2)
    budget = np.full(2, 100.0)
    routes, counts = greedy_routes(np.arange(2), legs, climb, w, hover, budget)
    fleet_descent(routes, counts, legs, climb, w, hover, budget, 1000)
