"""
Test oracles of the order problem for fixed points, and a convenience over the exact solver.

:func:`min_weighted_latency_order` is the one-candidate, unconstrained Held-Karp recursion,
written independently of :mod:`core.optimize.exact` and :mod:`core.optimize.kernels`: the
tests check the exact solver, the compiled kernels and both MILPs against it (it was
``core/optimize/latency_dp.py``; only tests use it). :func:`times_s` and :func:`exact` build
their travel-time matrices with the planner's one travel model.

From a depot at time 0, visit points p_1..p_n once each at constant speed; the objective is
sum_k c_k t_k (c_k = w_k^I_w, t_k = arrival time at p_k). An arc flown while the set S is
already served costs travel_time * (total weight not in S), so the objective is additive
over arcs and the Held-Karp recursion over (served set, last point) is exact.
"""

import math

import numpy as np

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.optimize.exact import solve_exact
from uav_priority_planner.core.optimize.travel import StraightLineTravel

#: Largest number of points the recursion accepts (2^n * n^2 work).
MAX_DP_POINTS = 16


def times_s(depot_m, points_m, speed_mps, dwell_s=None):
    """Return the depot-first travel-time matrix of straight legs (the planner's model)."""
    return StraightLineTravel(speed_mps).times_s(depot_m, points_m, dwell_s)


def exact(depot_m, candidates, weights, speed_mps, t_max_s=math.inf, dwell_s=None, **kw):
    """Return :func:`solve_exact` over candidate sets (one (k_i, 3) array per user)."""
    sizes = [len(np.asarray(c).reshape(-1, 3)) for c in candidates]
    pts = np.vstack([np.asarray(c, dtype=float).reshape(-1, 3) for c in candidates]
                    or [np.zeros((0, 3))])
    dwell = None if dwell_s is None else np.repeat(np.asarray(dwell_s, dtype=float), sizes)
    return solve_exact(times_s(depot_m, pts, speed_mps, dwell), sizes, weights, t_max_s, **kw)


def weighted_latency(order, times_s: np.ndarray, weights) -> float:
    """
    Return sum_k weights[k] * t_k for visiting points in ``order`` (indices 0..n-1).

    Parameters
    ----------
    order
        Visiting order of the points (0-based point indices, excluding the depot).
    times_s : (n + 1, n + 1) float
        Travel times, depot first.
    weights : (n,) float
        Weight of each point.

    """
    t = 0.0
    total = 0.0
    prev = 0
    for k in order:
        t += times_s[prev, k + 1]
        total += weights[k] * t
        prev = k + 1
    return total


def min_weighted_latency_order(times_s: np.ndarray, weights) -> tuple:
    """
    Return (order, objective) minimizing sum_k w_k t_k over all visiting orders, exactly.

    Parameters
    ----------
    times_s : (n + 1, n + 1) float
        Travel times, depot first (see :func:`travel_times_s`).
    weights : (n,) float
        Non-negative weight of each point.

    Returns
    -------
    tuple
        (order as a list of point indices 0..n-1, objective [s]).

    Raises
    ------
    InvalidInputError
        If n exceeds MAX_DP_POINTS or the shapes disagree.

    """
    w = np.asarray(weights, dtype=float).reshape(-1)
    n = w.size
    if times_s.shape != (n + 1, n + 1):
        raise InvalidInputError(f'times_s must be ({n + 1}, {n + 1}), got {times_s.shape}')
    if n > MAX_DP_POINTS:
        raise InvalidInputError(f'exact order needs at most {MAX_DP_POINTS} points, got {n}')
    if n == 0:
        return [], 0.0
    full = (1 << n) - 1
    masks = np.arange(1 << n)
    # Weight still waiting once the points of a mask are served.
    bits = (masks[:, None] >> np.arange(n)[None, :]) & 1
    remaining = (1 - bits) @ w
    cost = np.full((1 << n, n), np.inf)
    parent = np.full((1 << n, n), -1, dtype=np.int64)
    total = w.sum()
    for k in range(n):
        cost[1 << k, k] = times_s[0, k + 1] * total
    leg = times_s[1:, 1:]
    popcount = bits.sum(axis=1)
    for size in range(1, n):
        layer = masks[popcount == size]
        sub = cost[layer]                                   # (m, n): last point j
        for k in range(n):
            free = (layer & (1 << k)) == 0
            if not free.any():
                continue
            src = layer[free]
            cand = sub[free] + leg[:, k][None, :] * remaining[src][:, None]
            best_j = np.argmin(cand, axis=1)
            best = cand[np.arange(src.size), best_j]
            dst = src | (1 << k)
            better = best < cost[dst, k]
            cost[dst[better], k] = best[better]
            parent[dst[better], k] = best_j[better]
    last = int(np.argmin(cost[full]))
    objective = float(cost[full, last])
    order = []
    mask = full
    while last >= 0:
        order.append(last)
        prev = int(parent[mask, last])
        mask ^= 1 << last
        last = prev
    order.reverse()
    return order, objective
