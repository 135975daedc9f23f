"""
Compiled inner loops of the default optimizer (numba, IEEE float64, cached on disk).

Two problems, both over a tour that leaves the point above the station, visits every user
once and returns, at one altitude (so everything is planar):

- Points for a fixed order (:func:`refine_points`). With W_k the weight still unserved
  while leg k is flown (the user served at the end of leg k included; W = 0 on the way
  back), the objective sum_k W_k |p_k - p_(k-1)| is convex in the points. Block coordinate
  descent moves one point at a time to its exact best position in its region R_k: the
  function f(p) = W_k |p - a| + W_(k+1) |p - b| (a, b the neighbouring points) is convex
  with |grad f| >= W_k - W_(k+1) >= 0, so a is a global minimizer when a lies in R_k;
  otherwise the minimum over the (possibly non-convex) polygon lies on its boundary and
  is found edge by edge (f is convex along each edge: golden-section search), starting
  with the edge nearest a and skipping every edge whose lower bound
  W_k dist(a, edge) + W_(k+1) dist(b, edge) cannot beat the best value so far. Sweeps
  stop when one lowers the objective by less than ``SWEEP_REL_TOL``.
- The order for fixed points (:func:`local_search`): first-improvement descent over 2-opt
  reversals, or-opt moves (segments of 1-3 users, either direction) and swaps, each move
  evaluated exactly in O(n), lexicographically on (excess of the tour length over the
  budget, weighted latency). :func:`double_bridge` is the kick of the iterated local
  search.

Users' dwell times enter the order kernels as ``hover`` (n,): the hover at each user's point
expressed as the distance flown in that time [m]. The UAV hovers at a user while the weight
of the users after it is still waiting, so the hover counts in the weighted latency as an
extra length of the leg that leaves the user; it does not count in the tour length (its
sum is the same for every order: callers take it off the length budget). The point
refinement does not need it (it adds a constant for a fixed order).

Regions are given as their boundary edges in CSR form: the edges of region i are rows
``edge_start[i]:edge_start[i + 1]`` of ``edges`` (x0, y0, x1, y1), exterior and hole rings
alike (even-odd rule for point in polygon).
"""

import math

import numba
import numpy as np

from ..constants import EXCESS_TOL_M, MOVE_REL_TOL, SWEEP_REL_TOL

#: Golden-section iterations per edge (interval shrinks to 0.618^60 ~ 3e-13 of the edge).
_GOLDEN_ITERATIONS = 60
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


@numba.njit(cache=True)
def point_in_region(x: float, y: float, edges: np.ndarray, lo: int, hi: int) -> bool:
    """Return True if (x, y) is inside the rings of edges[lo:hi] (even-odd rule)."""
    inside = False
    for e in range(lo, hi):
        x0 = edges[e, 0]
        y0 = edges[e, 1]
        x1 = edges[e, 2]
        y1 = edges[e, 3]
        if (y0 > y) != (y1 > y):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if x < xc:
                inside = not inside
    return inside


@numba.njit(cache=True)
def _segment_distance(px, py, x0, y0, x1, y1):
    dx = x1 - x0
    dy = y1 - y0
    length2 = dx * dx + dy * dy
    t = 0.0
    if length2 > 0.0:
        t = ((px - x0) * dx + (py - y0) * dy) / length2
        t = min(max(t, 0.0), 1.0)
    return math.hypot(px - (x0 + t * dx), py - (y0 + t * dy))


@numba.njit(cache=True)
def _f(x, y, ax, ay, wa, bx, by, wb):
    return wa * math.hypot(x - ax, y - ay) + wb * math.hypot(x - bx, y - by)


@numba.njit(cache=True)
def best_point(ax: float, ay: float, wa: float, bx: float, by: float, wb: float,
               edges: np.ndarray, lo: int, hi: int):
    """
    Return (x, y, f) minimizing wa |p - a| + wb |p - b| over the region (wa >= wb >= 0).

    The region is the polygon bounded by ``edges[lo:hi]``; the minimum is a when a lies in
    it, else on its boundary.
    """
    if point_in_region(ax, ay, edges, lo, hi):
        return ax, ay, _f(ax, ay, ax, ay, wa, bx, by, wb)
    # Seed the best value with the boundary point nearest a, then visit every edge whose
    # lower bound can still beat it.
    near = lo
    near_d = np.inf
    for e in range(lo, hi):
        d = _segment_distance(ax, ay, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3])
        if d < near_d:
            near_d = d
            near = e
    best = np.inf
    best_x = edges[lo, 0]
    best_y = edges[lo, 1]
    for r in range(lo - 1, hi):
        e = near if r < lo else r
        if r >= lo and e == near:
            continue
        x0 = edges[e, 0]
        y0 = edges[e, 1]
        x1 = edges[e, 2]
        y1 = edges[e, 3]
        if r >= lo:
            bound = (wa * _segment_distance(ax, ay, x0, y0, x1, y1)
                     + wb * _segment_distance(bx, by, x0, y0, x1, y1))
            if bound >= best:
                continue
        dx = x1 - x0
        dy = y1 - y0
        t_lo = 0.0
        t_hi = 1.0
        t1 = t_hi - _INV_PHI * (t_hi - t_lo)
        t2 = t_lo + _INV_PHI * (t_hi - t_lo)
        f1 = _f(x0 + t1 * dx, y0 + t1 * dy, ax, ay, wa, bx, by, wb)
        f2 = _f(x0 + t2 * dx, y0 + t2 * dy, ax, ay, wa, bx, by, wb)
        for _ in range(_GOLDEN_ITERATIONS):
            if f1 <= f2:
                t_hi = t2
                t2 = t1
                f2 = f1
                t1 = t_hi - _INV_PHI * (t_hi - t_lo)
                f1 = _f(x0 + t1 * dx, y0 + t1 * dy, ax, ay, wa, bx, by, wb)
            else:
                t_lo = t1
                t1 = t2
                f1 = f2
                t2 = t_lo + _INV_PHI * (t_hi - t_lo)
                f2 = _f(x0 + t2 * dx, y0 + t2 * dy, ax, ay, wa, bx, by, wb)
        # The ends of the edge are candidates too (the search converges inside).
        for t in (0.0, 1.0, 0.5 * (t_lo + t_hi)):
            ft = _f(x0 + t * dx, y0 + t * dy, ax, ay, wa, bx, by, wb)
            if ft < best:
                best = ft
                best_x = x0 + t * dx
                best_y = y0 + t * dy
    return best_x, best_y, best


@numba.njit(cache=True)
def weighted_length(order: np.ndarray, xy: np.ndarray, above_xy: np.ndarray,
                    weights: np.ndarray) -> float:
    """Return sum_k W_k |p_k - p_(k-1)| of the tour above -> order -> above."""
    remaining = 0.0
    for k in range(order.size):
        remaining += weights[order[k]]
    total = 0.0
    px = above_xy[0]
    py = above_xy[1]
    for k in range(order.size):
        u = order[k]
        total += remaining * math.hypot(xy[u, 0] - px, xy[u, 1] - py)
        remaining -= weights[u]
        px = xy[u, 0]
        py = xy[u, 1]
    return total


@numba.njit(cache=True)
def refine_points(order: np.ndarray, xy: np.ndarray, above_xy: np.ndarray,
                  weights: np.ndarray, edges: np.ndarray, edge_start: np.ndarray,
                  max_sweeps: int) -> int:
    """
    Move every visited user's point to its best position in its region, sweep after sweep.

    Parameters
    ----------
    order : (k,) int
        Users in visiting order.
    xy : (n, 2) float
        Current point of each user [m], updated in place.
    above_xy : (2,) float
        The point above the station [m].
    weights : (n,) float
        w^I_w of each user.
    edges, edge_start
        Region boundaries in CSR form (see the module docstring).
    max_sweeps
        Most sweeps over the order.

    Returns
    -------
    int
        Sweeps done.

    """
    n = order.size
    remaining = np.zeros(n + 1)
    acc = 0.0
    for k in range(n - 1, -1, -1):
        acc += weights[order[k]]
        remaining[k] = acc
    cost = weighted_length(order, xy, above_xy, weights)
    sweeps = 0
    for _ in range(max_sweeps):
        sweeps += 1
        for k in range(n):
            u = order[k]
            if k == 0:
                ax = above_xy[0]
                ay = above_xy[1]
            else:
                ax = xy[order[k - 1], 0]
                ay = xy[order[k - 1], 1]
            if k == n - 1:
                bx = above_xy[0]
                by = above_xy[1]
            else:
                bx = xy[order[k + 1], 0]
                by = xy[order[k + 1], 1]
            wa = remaining[k]
            wb = remaining[k + 1]
            now = _f(xy[u, 0], xy[u, 1], ax, ay, wa, bx, by, wb)
            x, y, f = best_point(ax, ay, wa, bx, by, wb, edges, edge_start[u],
                                 edge_start[u + 1])
            if f < now:
                xy[u, 0] = x
                xy[u, 1] = y
        new_cost = weighted_length(order, xy, above_xy, weights)
        if new_cost >= cost * (1.0 - SWEEP_REL_TOL):
            break
        cost = new_cost
    return sweeps


@numba.njit(cache=True)
def evaluate(order: np.ndarray, dist: np.ndarray, d0: np.ndarray, weights: np.ndarray,
             hover: np.ndarray):
    """Return (weighted latency sum_k W_k (leg_k + hover), tour length with the way back)."""
    n = order.size
    remaining = 0.0
    for k in range(n):
        remaining += weights[order[k]]
    latency = 0.0
    length = 0.0
    for k in range(n):
        u = order[k]
        if k == 0:
            leg = d0[u]
            latency += remaining * leg
        else:
            leg = dist[order[k - 1], u]
            latency += remaining * (leg + hover[order[k - 1]])
        length += leg
        remaining -= weights[u]
    if n:
        length += d0[order[n - 1]]
    return latency, length


@numba.njit(cache=True)
def better(lat_a, len_a, lat_b, len_b, budget):
    """
    Return True if tour a beats tour b: less excess over the budget, then less latency.

    Lengths, budget and the excess tolerance ``EXCESS_TOL_M`` share one unit (metres in the
    local search; the default solver's rounds pass excess seconds with a budget of 0).
    """
    ex_a = max(len_a - budget, 0.0)
    ex_b = max(len_b - budget, 0.0)
    if ex_a < ex_b - EXCESS_TOL_M:
        return True
    if ex_a > ex_b + EXCESS_TOL_M:
        return False
    return lat_a < lat_b * (1.0 - MOVE_REL_TOL)


@numba.njit(cache=True)
def local_search(order: np.ndarray, dist: np.ndarray, d0: np.ndarray, weights: np.ndarray,
                 hover: np.ndarray, budget: float, max_evaluations: int):
    """
    Improve ``order`` in place by 2-opt, or-opt (1-3 users, both directions) and swaps.

    Parameters
    ----------
    order : (n,) int
        Start order, updated in place.
    dist : (n, n) float
        Distances between the users' points [m].
    d0 : (n,) float
        Distances from the point above the station [m].
    weights : (n,) float
        w^I_w of each user.
    hover : (n,) float
        Each user's dwell time as a distance [m] (see the module docstring).
    budget
        Largest tour length [m] (inf for none), hovering excluded.
    max_evaluations
        Most moves evaluated before returning.

    Returns
    -------
    (latency, length, converged)
        ``converged`` is False when the evaluation budget ran out first.

    """
    n = order.size
    lat, length = evaluate(order, dist, d0, weights, hover)
    if n < 2:
        return lat, length, True
    cand = np.empty_like(order)
    evaluations = 0
    improved = True
    while improved:
        improved = False
        # 2-opt: reverse order[i..j].
        for i in range(n - 1):
            for j in range(i + 1, n):
                for q in range(n):
                    cand[q] = order[q]
                for q in range(j - i + 1):
                    cand[i + q] = order[j - q]
                c_lat, c_len = evaluate(cand, dist, d0, weights, hover)
                evaluations += 1
                if better(c_lat, c_len, lat, length, budget):
                    order[:] = cand
                    lat, length = c_lat, c_len
                    improved = True
                if evaluations >= max_evaluations:
                    return lat, length, False
        # Or-opt: move order[i:i+seg] to position p of the rest, forwards or reversed.
        for seg in range(1, 4):
            for i in range(n - seg + 1):
                for p in range(n - seg + 1):
                    if p == i:
                        continue
                    for flip in range(2):
                        w = 0
                        for q in range(n):
                            if w == p:
                                for s in range(seg):
                                    cand[w] = order[i + (seg - 1 - s if flip else s)]
                                    w += 1
                            if i <= q < i + seg:
                                continue
                            cand[w] = order[q]
                            w += 1
                        if w == p:
                            for s in range(seg):
                                cand[w] = order[i + (seg - 1 - s if flip else s)]
                                w += 1
                        c_lat, c_len = evaluate(cand, dist, d0, weights, hover)
                        evaluations += 1
                        if better(c_lat, c_len, lat, length, budget):
                            order[:] = cand
                            lat, length = c_lat, c_len
                            improved = True
                        if evaluations >= max_evaluations:
                            return lat, length, False
        # Swap order[i] and order[j].
        for i in range(n - 1):
            for j in range(i + 1, n):
                a = order[i]
                order[i] = order[j]
                order[j] = a
                c_lat, c_len = evaluate(order, dist, d0, weights, hover)
                evaluations += 1
                if better(c_lat, c_len, lat, length, budget):
                    lat, length = c_lat, c_len
                    improved = True
                else:
                    order[j] = order[i]
                    order[i] = a
                if evaluations >= max_evaluations:
                    return lat, length, False
    return lat, length, True


def double_bridge(order: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """
    Return the double-bridge kick of ``order``: A B C D -> A C B D (three random cuts).

    Orders of fewer than 4 users are returned with two random users swapped.
    """
    n = order.size
    out = order.copy()
    if n < 4:
        if n >= 2:
            i, j = rng.choice(n, size=2, replace=False)
            out[i], out[j] = out[j], out[i]
        return out
    a, b, c = np.sort(rng.choice(np.arange(1, n), size=3, replace=False))
    return np.concatenate([order[:a], order[b:c], order[a:b], order[c:]])


@numba.njit(cache=True)
def latency_dp(d0: np.ndarray, dist: np.ndarray, weights: np.ndarray, hover: np.ndarray):
    """
    Return the order of fixed points minimizing sum_k W_k (leg_k + hover) exactly (Held-Karp).

    Parameters
    ----------
    d0 : (n,) float
        Legs from the point above the station [m].
    dist : (n, n) float
        Legs between the points [m].
    weights : (n,) float
        w^I_w of each user.
    hover : (n,) float
        Each user's dwell time as a distance [m] (see the module docstring).

    Returns
    -------
    (order (n,) int, weighted latency)
        Without a bound on the tour length (the way back has weight 0 and is not chosen).

    """
    n = weights.size
    order = np.empty(n, dtype=np.int64)
    if n == 0:
        return order, 0.0
    full = (1 << n) - 1
    served = np.zeros(full + 1)
    for mask in range(1, full + 1):
        low = mask & -mask
        k = 0
        while (1 << k) != low:
            k += 1
        served[mask] = served[mask ^ low] + weights[k]
    total = served[full]
    cost = np.full((full + 1, n), np.inf)
    parent = np.full((full + 1, n), -1, dtype=np.int8)
    for k in range(n):
        cost[1 << k, k] = total * d0[k]
    for mask in range(1, full + 1):
        left = total - served[mask]
        for j in range(n):
            here = cost[mask, j]
            if here == np.inf:
                continue
            for k in range(n):
                if mask & (1 << k):
                    continue
                nxt = mask | (1 << k)
                value = here + left * (dist[j, k] + hover[j])
                if value < cost[nxt, k]:
                    cost[nxt, k] = value
                    parent[nxt, k] = j
    last = 0
    for j in range(1, n):
        if cost[full, j] < cost[full, last]:
            last = j
    best = cost[full, last]
    mask = full
    for pos in range(n - 1, -1, -1):
        order[pos] = last
        prev = parent[mask, last]
        mask ^= 1 << last
        last = prev
    return order, best


def warm_up() -> None:
    """
    Compile (or load from numba's cache) every kernel on a tiny instance.

    The default optimizer calls it before its clock starts, so that compilation (a few
    seconds, once per change of this file) or loading (a fraction of a second, once per
    process) does not eat the time limit.
    """
    xy = np.array([[0.0, 1.0], [1.0, 1.0]])
    above = np.zeros(2)
    w = np.ones(2)
    order = np.arange(2, dtype=np.int64)
    square = np.array([[-1.0, -1, 1, -1], [1, -1, 1, 1], [1, 1, -1, 1], [-1, 1, -1, -1]])
    edges = np.vstack([square + [0, 1, 0, 1], square + [1, 1, 1, 1]])
    refine_points(order, xy.copy(), above, w, edges, np.array([0, 4, 8], dtype=np.int64), 2)
    dist = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    d0 = np.linalg.norm(xy, axis=1)
    local_search(order.copy(), dist, d0, w, w, np.inf, 10)
    latency_dp(d0, dist, w, w)
    # Called from Python too (the default solver ranks its rounds with them), not only from
    # inside the kernels above: compiled for those calls as well.
    lat, length = evaluate(order, dist, d0, w, w)
    better(lat, length, lat, length, 0.0)
