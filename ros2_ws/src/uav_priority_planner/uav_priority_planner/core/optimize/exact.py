"""
The ``exact`` reference: the optimal order and service points over finite candidate sets.

Every user i has k_i candidate points; the UAV leaves the depot at time 0, serves each user
once at one of its candidates at constant speed, and returns to the depot; the objective is
sum_i w_i t_i (t_i = arrival time at user i's chosen point). An arc flown while the users of
S are already served costs travel_time x (total weight not in S), so the objective is
additive over arcs and dynamic programming over (served set, last user, its candidate) is
exact (Held-Karp, vectorized per layer of equal set size with numpy). A user's dwell time
(hovering once served) is part of every arc leaving it, the way back included.

With a finite T_max (the return leg counts), the unconstrained optimum is tried first; if
its tour does not fit, labels (cost, elapsed time) are kept per state and only the Pareto
non-dominated ones survive (both extend by the same amounts, so a dominated label can never
become better). Labels that cannot reach their farthest unserved user and come back within
T_max are pruned (valid for any travel times that obey the triangle inequality, as
straight lines and shortest paths do).

The recursion takes the travel-time matrix over the depot and every candidate (from the
problem's travel model, :meth:`travel.StraightLineTravel.times_s`, the dwell times in its
rows), so it never measures a leg itself. :func:`solve_exact_method` is the ``exact``
method: candidates spread over each user's valid grid nodes, the optimum over them, the tour.
"""

from dataclasses import dataclass
import math

import numpy as np

from .anytime import Clock, Progress
from .tour import build_tour, SolveResult
from ..constants import TIME_REL_TOL
from ..errors import InvalidInputError
from ..validate import finite_array, integer, real

#: Largest number of users the recursion accepts (2^n states per candidate).
MAX_EXACT_USERS = 18


@dataclass(frozen=True)
class ExactResult:
    """
    Outcome of :func:`solve_exact`.

    Attributes
    ----------
    status : str
        'optimal', 'infeasible' (no order fits T_max) or 'label_limit' (the Pareto labels
        outgrew ``max_labels``; no answer).
    success : bool
        True when ``order`` is the proven optimum.
    message : str
        What happened, in words.
    order : list of int
        Users (0-based) in visiting order; empty without a solution.
    choice : list of int
        Index of the chosen candidate of each user (indexed by user, not by visit).
    objective : float
        sum_i w_i t_i [s]; inf without a solution.
    mission_time_s : float
        Tour time including the return to the depot [s]; inf without a solution.

    """

    status: str
    success: bool
    message: str
    order: list
    choice: list
    objective: float
    mission_time_s: float


def _validate(times_s, sizes, weights, t_max_s: float, max_labels: int) -> tuple:
    w = finite_array(np.asarray(weights, dtype=float).reshape(-1), 'weights', (None,), lo=0.0)
    n = w.size
    sizes = np.asarray(sizes).reshape(-1)
    if sizes.size != n:
        raise InvalidInputError(f'{sizes.size} candidate sets for {n} weights')
    if n > MAX_EXACT_USERS:
        raise InvalidInputError(f'exact needs at most {MAX_EXACT_USERS} users, got {n}')
    for i, k in enumerate(sizes):
        integer(k, f'sizes[{i}] (candidates of user {i})', lo=1)
    count = int(sizes.sum())
    c = finite_array(times_s, 'times_s', (count + 1, count + 1), unit='s', lo=0.0)
    real(t_max_s, 't_max_s', inf_ok=True, unit='s')
    integer(int(max_labels), 'max_labels', lo=1)
    return c, sizes.astype(np.int64), w, n


def _unconstrained(c: np.ndarray, owner: np.ndarray, cols: list, w: np.ndarray) -> tuple:
    """Held-Karp over (mask, column); returns (objective, columns in visiting order)."""
    n = w.size
    ncol = owner.size
    full = (1 << n) - 1
    masks = np.arange(1 << n)
    bits = (masks[:, None] >> np.arange(n)[None, :]) & 1
    remaining = (1 - bits) @ w                         # weight waiting once mask is served
    popcount = bits.sum(axis=1)
    cost = np.full((1 << n, ncol), np.inf)
    parent = np.full((1 << n, ncol), -1, dtype=np.int64)
    cost[1 << owner, np.arange(ncol)] = c[0, :] * w.sum()
    for size in range(1, n):
        layer = masks[popcount == size]
        for k in range(n):
            src = layer[(layer & (1 << k)) == 0]
            if src.size == 0:
                continue
            sub = cost[src]                                          # (m, ncol)
            # (m, ncol, k_k): arrive at each candidate of k from every column.
            cand = sub[:, :, None] + c[1:, cols[k]][None, :, :] * remaining[src][:, None, None]
            best_j = np.argmin(cand, axis=1)                         # (m, k_k)
            best = np.take_along_axis(cand, best_j[:, None, :], axis=1)[:, 0, :]
            dst = src | (1 << k)
            cost[dst[:, None], cols[k][None, :]] = best
            parent[dst[:, None], cols[k][None, :]] = best_j
    last = int(np.argmin(cost[full]))
    objective = float(cost[full, last])
    seq = []
    mask = full
    while last >= 0:
        seq.append(last)
        prev = int(parent[mask, last])
        mask ^= 1 << int(owner[last])
        last = prev
    seq.reverse()
    return objective, seq


def _segmented_prefix_min(key: np.ndarray, val: np.ndarray) -> np.ndarray:
    """Inclusive running minimum of ``val`` within runs of equal ``key`` (sorted)."""
    m = val.copy()
    s = 1
    while s < m.size:
        same = key[s:] == key[:-s]
        if not same.any():
            break
        m[s:] = np.where(same, np.minimum(m[s:], m[:-s]), m[s:])
        s *= 2
    return m


def _pareto(key: np.ndarray, cost: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Return the indices of the labels not dominated in (cost, time) within their key."""
    idx = np.lexsort((cost, time, key))
    k, cst = key[idx], cost[idx]
    run_min = _segmented_prefix_min(k, cst)
    prev_min = np.full(idx.size, np.inf)
    if idx.size > 1:
        same = k[1:] == k[:-1]
        prev_min[1:] = np.where(same, run_min[:-1], np.inf)
    return idx[cst < prev_min]


def _labels(c: np.ndarray, back: np.ndarray, owner: np.ndarray, cols: list, w: np.ndarray,
            t_max_s: float, max_labels: int):
    """Pareto-label DP under T_max; returns (objective, columns) or None, or 'limit'."""
    n = w.size
    ncol = owner.size
    tol = TIME_REL_TOL * max(1.0, abs(t_max_s))
    masks_all = np.arange(1 << n)
    bits = (masks_all[:, None] >> np.arange(n)[None, :]) & 1
    remaining = (1 - bits) @ w
    # reach[q, u]: least time from column q via some candidate of user u back to the depot.
    reach = np.stack([np.min(c[1:, cols[u]] + back[cols[u]][None, :], axis=1)
                      for u in range(n)], axis=1)                    # (ncol, n)

    def lower_bound(mask, col):
        # Time still needed: the farthest unserved user and back, or just the way back.
        need = np.where(bits[mask] == 0, reach[col], -np.inf).max(axis=1)
        return np.maximum(need, back[col])

    mask = (1 << owner).astype(np.int64)
    col = np.arange(ncol)
    time = c[0, :].copy()
    cost = time * w.sum()
    ok = time + lower_bound(mask, col) <= t_max_s + tol
    layers = [(mask[ok], col[ok], cost[ok], time[ok], np.full(int(ok.sum()), -1))]
    for _ in range(1, n):
        lm, lc, lcost, ltime, _par = layers[-1]
        if lm.size == 0:
            return None
        parts = []
        for k in range(n):
            src = np.nonzero((lm & (1 << k)) == 0)[0]
            if src.size == 0:
                continue
            q = cols[k]
            nm = np.repeat(lm[src] | (1 << k), q.size)
            nc = np.tile(q, src.size)
            par = np.repeat(src, q.size)
            leg = c[lc[src] + 1][:, q].reshape(-1)
            nt = ltime[par] + leg
            ncost = lcost[par] + leg * remaining[lm[par]]
            keep = nt + lower_bound(nm, nc) <= t_max_s + tol
            nm, nc, par, nt, ncost = nm[keep], nc[keep], par[keep], nt[keep], ncost[keep]
            sel = _pareto(nm * ncol + nc, ncost, nt)
            parts.append((nm[sel], nc[sel], ncost[sel], nt[sel], par[sel]))
        if not parts:
            return None
        layer = tuple(np.concatenate([p[f] for p in parts]) for f in range(5))
        if layer[0].size > max_labels:
            return 'limit'
        layers.append(layer)
    lm, lc, lcost, ltime, _par = layers[-1]
    fits = ltime + back[lc] <= t_max_s + tol
    if not fits.any():
        return None
    cand = np.where(fits, lcost, np.inf)
    best = int(np.argmin(cand))
    objective = float(cand[best])
    seq = []
    for layer in reversed(layers):
        seq.append(int(layer[1][best]))
        best = int(layer[4][best])
    seq.reverse()
    return objective, seq


def solve_exact(times_s, sizes, weights, t_max_s: float = math.inf,
                max_labels: int = 2_000_000) -> ExactResult:
    """
    Return the optimal order and candidate choice minimizing sum_i w_i t_i within T_max.

    Parameters
    ----------
    times_s : (K + 1, K + 1) float
        Travel times [s], index 0 the depot (the tour starts and ends there), then the
        K = sum(sizes) candidates, user 0's first; each row leaving a candidate includes its
        user's dwell time (:meth:`travel.StraightLineTravel.times_s`). Finite, >= 0.
    sizes : (n,) int
        Candidates of each user, >= 1.
    weights : (n,) float
        Non-negative weight of each user (w^I_w in the paper).
    t_max_s
        Longest allowed tour, return to the depot included [s]; inf for no limit.
    max_labels
        Most Pareto labels one layer (set size) may hold when T_max binds; beyond it the
        run stops with status 'label_limit'.

    Returns
    -------
    ExactResult
        Status, order, candidate choice, objective and mission time.

    Raises
    ------
    InvalidInputError
        If an input is malformed, or there are more than MAX_EXACT_USERS users.

    """
    c, sizes, w, n = _validate(times_s, sizes, weights, t_max_s, max_labels)
    t_max_s = float(t_max_s)
    if n == 0:
        if t_max_s < 0.0:
            return ExactResult('infeasible', False, 'T_max < 0', [], [], math.inf, math.inf)
        return ExactResult('optimal', True, 'no users', [], [], 0.0, 0.0)
    owner = np.repeat(np.arange(n), sizes)
    # c[0, q] depot -> column q; c[q + 1, r] column q -> column r; back[q] column q -> depot.
    c_from = c[:, 1:]
    back = c[1:, 0].copy()
    starts = np.concatenate([[0], np.cumsum(sizes)])
    cols = [np.arange(starts[i], starts[i + 1]) for i in range(n)]
    tol = TIME_REL_TOL * max(1.0, abs(t_max_s))

    def result(status: str, message: str, objective: float, seq: list) -> ExactResult:
        order = [int(owner[q]) for q in seq]
        choice = [0] * n
        for q in seq:
            choice[int(owner[q])] = int(q - starts[owner[q]])
        prev = 0
        elapsed = 0.0
        for q in seq:
            elapsed += c[prev, q + 1]
            prev = q + 1
        return ExactResult(status, True, message, order, choice, objective,
                           float(elapsed + c[prev, 0]))

    objective, seq = _unconstrained(c_from, owner, cols, w)
    res = result('optimal', 'optimal (T_max not binding)', objective, seq)
    if res.mission_time_s <= t_max_s + tol:
        return res
    # Quick proof of infeasibility: some user cannot be reached and left within T_max.
    solo = max(float(np.min(c[0, cols[u] + 1] + back[cols[u]])) for u in range(n))
    if solo > t_max_s + tol:
        return ExactResult('infeasible', False, f'a user needs {solo:.6g} s there and back '
                           f'> T_max {t_max_s:.6g} s', [], [], math.inf, math.inf)
    found = _labels(c_from, back, owner, cols, w, t_max_s, int(max_labels))
    if found is None:
        return ExactResult('infeasible', False, f'no order fits T_max {t_max_s:.6g} s', [], [],
                           math.inf, math.inf)
    if isinstance(found, str):
        return ExactResult('label_limit', False, f'more than {max_labels} Pareto labels in a '
                           'layer; no proven optimum', [], [], math.inf, math.inf)
    objective, seq = found
    return result('optimal', 'optimal (T_max binding, Pareto labels)', objective, seq)


def spread_candidates(points_m: np.ndarray, start_xy_m, count: int) -> np.ndarray:
    """
    Return up to ``count`` of ``points_m`` by farthest-point sampling from near ``start_xy_m``.

    Parameters
    ----------
    points_m : (k, 3) float
        Valid service points [m], k >= 1.
    start_xy_m : (2,) float
        The first candidate is the point nearest this position [m].
    count
        Candidates wanted, >= 1.

    """
    pts = np.asarray(points_m, dtype=float)
    first = int(np.argmin(np.linalg.norm(pts[:, :2] - np.asarray(start_xy_m), axis=1)))
    chosen = [first]
    gap = np.linalg.norm(pts - pts[first], axis=1)
    while len(chosen) < min(count, len(pts)):
        k = int(np.argmax(gap))
        if gap[k] <= 0.0:
            break
        chosen.append(k)
        gap = np.minimum(gap, np.linalg.norm(pts - pts[k], axis=1))
    return pts[chosen]


def solve_exact_method(problem, settings, progress=None, stop=None) -> SolveResult:
    """
    Run the ``exact`` method: the optimum over ``settings.exact_candidates`` points per user.

    The candidates are spread over each user's valid grid nodes by farthest-point
    sampling, starting with the node nearest the point above the user; every user is served
    at a stop, T_max respected. It needs N <= ``MAX_EXACT_USERS``; beyond, the result is
    status 'too_large' without a tour. The recursion is not interrupted by the time limit
    or ``stop``.

    Parameters
    ----------
    problem
        The :class:`problem.Problem`.
    settings
        The planner's :class:`config.PlannerConfig` (``exact_candidates``).
    progress
        Called with one :class:`anytime.Progress` once the tour is known.
    stop
        Not polled (see above); accepted like every optimizer's.

    Returns
    -------
    SolveResult
        Status 'optimal', 'too_large', 'infeasible' or 'label_limit'.

    """
    clock = Clock(settings.time_limit_s, stop)
    n = problem.n
    if n > MAX_EXACT_USERS:
        return SolveResult('too_large', False, f'exact handles at most {MAX_EXACT_USERS} users, '
                           f'got {n}', None, False, 0, 0.0, 0.0, 'exact')
    candidates = [spread_candidates(a.points_xyz_m, (a.user.x_m, a.user.y_m),
                                    settings.exact_candidates) for a in problem.areas]
    sizes = [len(c) for c in candidates]
    times = problem.travel.times_s(problem.vehicle.above_m, np.vstack(candidates),
                                   np.repeat(problem.dwell_s, sizes))
    res = solve_exact(times, sizes, problem.weights, t_max_s=problem.vehicle.tour_budget_s)
    elapsed = clock.elapsed_s()
    if not res.success:
        return SolveResult(res.status, False, res.message, None, False, 1, elapsed, 0.0,
                           'exact')
    chosen = np.array([candidates[i][res.choice[i]] for i in range(n)]).reshape(n, 3)
    tour = build_tour(problem, chosen, res.order, (), settings.en_route_spacing_m)
    if progress is not None:
        progress(Progress('optimizing', 1, 1, tour.objective, elapsed, len(tour.service)))
    return SolveResult('optimal', True, f'optimal over {settings.exact_candidates} candidate(s) '
                       f'per user, objective {tour.objective:.1f} s', tour,
                       tour.mission_time_s <= problem.vehicle.t_max_s, 1, elapsed, elapsed,
                       'exact')
