"""
The inner problem of the paper's Algorithm 5 as a MILP, solved with scipy.optimize.milp (HiGHS).

Given fixed service points, find the visiting order that minimizes sum_i w_i t_i
(t_i = arrival time at user i, the UAV leaving the depot at time 0) over tours that start
and end at the depot and whose total time, return leg included, is at most T_max.

The paper writes the time coupling as t_i = t_j + sum_j t_ji a_ji, which is not linear.
Two linear models are kept, both exact:

``'bigm'``
    The paper's model, linearized: binary arcs x_ij, the degree constraints
    (eqs. visit_each_position_once, start/end_at_starting_position) and time variables with
    t_j >= t_i + c_ij - M_ij (1 - x_ij) and a tight M_ij. The time rows also remove
    subtours, so the paper's MTZ rows u_i are only needed for zero-length arcs.
``'flow'``
    A single-commodity "remaining weight" flow: f_ij = total weight of the users not yet
    served while arc ij is flown. Then sum_ij c_ij f_ij = sum_i w_i t_i exactly, and the
    LP relaxation is far stronger than the big-M one.

Index 0 of the time matrix is the depot; users are 1..n in the matrix and 0..n-1 in the
returned order (as in :mod:`latency_dp`).
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from ..constants import NONMETRIC_TOL_S, TIME_REL_TOL, ZERO_ARC_REL_TOL, ZERO_WEIGHT_REL_TOL
from ..validate import choice, finite_array, real

#: Model names accepted by :func:`solve_order_milp`.
FORMS = ('flow', 'bigm')


@dataclass(frozen=True)
class OrderResult:
    """
    Outcome of an order MILP.

    Attributes
    ----------
    status : str
        'optimal', 'time_limit' (stopped at the limit; success says whether an incumbent
        exists), 'infeasible' (no tour fits T_max) or 'error'.
    success : bool
        True when ``order`` is a feasible tour.
    message : str
        What happened, in words (includes the solver's message).
    order : list of int
        Users (0-based) in visiting order; empty when there is no solution.
    objective : float
        sum_i w_i t_i of ``order``, recomputed from the matrix [s]; inf without a solution.
    mission_time_s : float
        Tour time including the return to the depot [s]; inf without a solution.
    mip_gap : float
        Relative gap reported by HiGHS (0 when proven optimal, nan when unknown).

    """

    status: str
    success: bool
    message: str
    order: list
    objective: float
    mission_time_s: float
    mip_gap: float


def _validate(times_s, weights, t_max_s: float, form: str, time_limit_s: float) -> tuple:
    w = finite_array(np.asarray(weights, dtype=float).reshape(-1), 'weights', (None,), lo=0.0)
    n = w.size
    c = finite_array(times_s, 'times_s', (n + 1, n + 1), unit='s', lo=0.0)
    real(t_max_s, 't_max_s', inf_ok=True, unit='s')
    choice(form, 'form', FORMS)
    real(time_limit_s, 'time_limit_s', lo=0.0, lo_open=True, inf_ok=True, unit='s')
    return c, w, n


def _tour(order: list, c: np.ndarray, w: np.ndarray) -> tuple:
    """Return (objective, mission time) of visiting ``order`` and flying back."""
    t = 0.0
    objective = 0.0
    prev = 0
    for k in order:
        t += c[prev, k + 1]
        objective += w[k] * t
        prev = k + 1
    return objective, t + c[prev, 0]


def _fits(mission_s: float, t_max_s: float) -> bool:
    return mission_s <= t_max_s + TIME_REL_TOL * max(1.0, abs(t_max_s))


def _no_solution(status: str, message: str, gap: float = math.nan) -> OrderResult:
    return OrderResult(status, False, message, [], math.inf, math.inf, gap)


def _shortest_paths(c: np.ndarray) -> np.ndarray:
    """All-pairs shortest travel times (Floyd-Warshall); equals c when c is metric."""
    d = c.copy()
    np.fill_diagonal(d, 0.0)
    for k in range(d.shape[0]):
        d = np.minimum(d, d[:, k, None] + d[None, k, :])
    return d


class _Rows:
    """Accumulate sparse constraint rows lb <= A z <= ub."""

    def __init__(self) -> None:
        self.r, self.c, self.v, self.lb, self.ub = [], [], [], [], []

    def add(self, cols, vals, lb: float, ub: float) -> None:
        row = len(self.lb)
        self.r.extend([row] * len(cols))
        self.c.extend(cols)
        self.v.extend(vals)
        self.lb.append(lb)
        self.ub.append(ub)

    def constraint(self, nvar: int) -> LinearConstraint:
        a = sparse.csr_array((self.v, (self.r, self.c)), shape=(len(self.lb), nvar))
        return LinearConstraint(a, np.array(self.lb), np.array(self.ub))


def _degree_rows(rows: _Rows, arcs: list, n: int) -> None:
    """Each node, depot included, has exactly one arc out and one arc in."""
    out_cols = [[] for _ in range(n + 1)]
    in_cols = [[] for _ in range(n + 1)]
    for a, (i, j) in enumerate(arcs):
        out_cols[i].append(a)
        in_cols[j].append(a)
    for cols in out_cols + in_cols:
        rows.add(cols, [1.0] * len(cols), 1.0, 1.0)


def _model_bigm(c: np.ndarray, w: np.ndarray, t_max_s: float, arcs: list):
    """
    Big-M time model; returns (objective, constraints, bounds, integrality) or None.

    None means the bounds alone prove that no tour fits T_max.
    """
    n = w.size
    na = len(arcs)
    sp = _shortest_paths(c)
    # Lower bound on each arrival time: the shortest way there from the depot.
    lo = sp[0, :].copy()
    # Upper bound: a finite horizon (each user is entered by one arc, so no arrival is later
    # than the sum of the longest arc into every user), and the return must fit T_max.
    off = c + np.diag(np.full(n + 1, -np.inf))
    horizon = float(np.sum(np.max(off[:, 1:], axis=0)))
    hi = np.full(n + 1, horizon)
    if math.isfinite(t_max_s):
        hi = np.minimum(hi, t_max_s - sp[:, 0])
    lo[0] = hi[0] = 0.0                                         # t_0 = 0
    if np.any(lo[1:] > hi[1:] + TIME_REL_TOL * max(1.0, horizon)):
        return None
    hi = np.maximum(hi, lo)
    nt = n
    uses_rank = []
    tol = ZERO_ARC_REL_TOL * max(1.0, float(c.max()))
    for a, (i, j) in enumerate(arcs):
        if i >= 1 and j >= 1 and c[i, j] <= tol:
            uses_rank.append(a)
    nu = n if uses_rank else 0
    nvar = na + nt + nu
    rows = _Rows()
    _degree_rows(rows, arcs, n)
    for a, (i, j) in enumerate(arcs):
        if j == 0:
            continue
        # t_j >= t_i + c_ij - M_ij (1 - x_ij). With x_ij = 0 the row must be implied by the
        # bounds, so M_ij = hi_i + c_ij - lo_j, which is the tight T_max - c_i0 + c_ij - c_0j
        # of a metric matrix with a finite T_max. Clipped at 0: a negative value (the arc
        # can never be flown in time) would make the arc-off row stricter than the arc-on
        # one; that row is then implied by the bounds anyway, so nothing is lost.
        m = max(0.0, hi[i] + c[i, j] - lo[j])
        cols = [na + j - 1, a]
        vals = [1.0, -m]
        if i >= 1:
            cols.append(na + i - 1)
            vals.append(-1.0)
        rows.add(cols, vals, c[i, j] - m, np.inf)
    # Why the time rows remove subtours: along a cycle of users that avoids the depot, the
    # active rows t_j >= t_i + c_ij add up to 0 >= (length of the cycle), impossible when the
    # cycle has a positive length. Cycles made only of zero-length arcs (coincident points)
    # would survive, so for those arcs the paper's MTZ rank rows are added:
    # u_j >= u_i + 1 - n (1 - x_ij), 1 <= u <= n.
    for a in uses_rank:
        i, j = arcs[a]
        rows.add([na + nt + j - 1, na + nt + i - 1, a], [1.0, -1.0, -float(n)],
                 1.0 - n, np.inf)
    if math.isfinite(t_max_s):
        # The last user's return: t_i + c_i0 <= T_max when x_i0 = 1. For a metric matrix
        # this is the bound t_i <= T_max - c_i0 already set; otherwise a row, relaxed by
        # (c_i0 - sp_i0) when another user is last.
        for a, (i, j) in enumerate(arcs):
            if j == 0 and c[i, 0] - sp[i, 0] > NONMETRIC_TOL_S:
                rows.add([na + i - 1, a], [1.0, c[i, 0] - sp[i, 0]], -np.inf,
                         t_max_s - sp[i, 0])
    obj = np.zeros(nvar)
    obj[na:na + nt] = w
    lb = np.concatenate([np.zeros(na), lo[1:], np.ones(nu)])
    ub = np.concatenate([np.ones(na), hi[1:], np.full(nu, float(n))])
    integrality = np.concatenate([np.ones(na), np.zeros(nt), np.zeros(nu)])
    return obj, rows.constraint(nvar), Bounds(lb, ub), integrality


def _model_flow(c: np.ndarray, w: np.ndarray, t_max_s: float, arcs: list):
    """Remaining-weight flow model; returns (objective, constraints, bounds, integrality)."""
    n = w.size
    na = len(arcs)
    total = float(w.sum())
    user_arcs = [a for a, (i, j) in enumerate(arcs) if j >= 1]   # no flow back to the depot
    fcol = {a: na + k for k, a in enumerate(user_arcs)}
    nf = len(user_arcs)
    # A subtour of users S with w(S) > 0 violates conservation (its net inflow, 0, must be
    # w(S)); zero-weight users could form subtours, so then a count flow (one unit per user)
    # is added as well.
    count = bool(np.any(w <= ZERO_WEIGHT_REL_TOL * max(total, 1e-300)))
    gcol = {a: na + nf + k for k, a in enumerate(user_arcs)} if count else {}
    nvar = na + nf * (2 if count else 1)
    rows = _Rows()
    _degree_rows(rows, arcs, n)
    for cols, demand, cap in ((fcol, w, total), (gcol, np.ones(n), float(n))):
        if not cols:
            continue
        # Conservation: inflow - outflow = demand_j at each user j.
        inflow = [[] for _ in range(n + 1)]
        outflow = [[] for _ in range(n + 1)]
        for a in user_arcs:
            i, j = arcs[a]
            inflow[j].append(cols[a])
            outflow[i].append(cols[a])
        for j in range(1, n + 1):
            rows.add(inflow[j] + outflow[j],
                     [1.0] * len(inflow[j]) + [-1.0] * len(outflow[j]), demand[j - 1],
                     demand[j - 1])
        for a in user_arcs:
            i, j = arcs[a]
            if i == 0:
                # The first arc carries everything: f_0j = W x_0j.
                rows.add([cols[a], a], [1.0, -cap], 0.0, 0.0)
            else:
                # demand_j x_ij <= f_ij <= (W - demand_i) x_ij: j still waits while ij is
                # flown, i is already served (the plain f_ij <= W x_ij, tightened).
                rows.add([cols[a], a], [1.0, -(cap - demand[i - 1])], -np.inf, 0.0)
                rows.add([cols[a], a], [1.0, -demand[j - 1]], 0.0, np.inf)
    if math.isfinite(t_max_s):
        rows.add(list(range(na)), [c[i, j] for i, j in arcs], -np.inf, t_max_s)
    obj = np.zeros(nvar)
    for a in user_arcs:
        i, j = arcs[a]
        obj[fcol[a]] = c[i, j]
    lb = np.zeros(nvar)
    ub = np.concatenate([np.ones(na), np.full(nf, total), np.full(nvar - na - nf, float(n))])
    integrality = np.concatenate([np.ones(na), np.zeros(nvar - na)])
    return obj, rows.constraint(nvar), Bounds(lb, ub), integrality


def _extract(x: np.ndarray, arcs: list, n: int) -> Optional[list]:
    """Follow the chosen arcs from the depot; None unless they form one tour of all users."""
    succ = {}
    for a, (i, j) in enumerate(arcs):
        if x[a] > 0.5:
            if i in succ:
                return None
            succ[i] = j
    order = []
    node = succ.get(0)
    while node is not None and node != 0 and len(order) <= n:
        order.append(node - 1)
        node = succ.get(node)
    if node != 0 or sorted(order) != list(range(n)):
        return None
    return order


def solve_order_milp(times_s, weights, t_max_s: float = math.inf, form: str = 'flow',
                     time_limit_s: float = 10.0, mip_rel_gap: float = 1e-9) -> OrderResult:
    """
    Return the order of fixed points minimizing sum_i w_i t_i within T_max, by a MILP.

    Parameters
    ----------
    times_s : (n + 1, n + 1) float
        Travel times, depot first (see :func:`latency_dp.travel_times_s`) [s]; finite, >= 0.
    weights : (n,) float
        Non-negative weight of each user (w^I_w in the paper).
    t_max_s
        Longest allowed tour, return to the depot included [s]; inf for no limit.
    form
        'flow' (remaining-weight flow, the stronger model) or 'bigm' (the paper's model with
        big-M time rows).
    time_limit_s
        Wall-clock limit handed to HiGHS [s], > 0.
    mip_rel_gap
        Relative gap at which HiGHS stops and reports optimal (its default, 1e-4, is too
        loose for a reference).

    Returns
    -------
    OrderResult
        Status, order and its recomputed objective and mission time.

    Raises
    ------
    InvalidInputError
        If the shapes disagree, a value is not finite or negative, or ``form`` is unknown.

    """
    c, w, n = _validate(times_s, weights, t_max_s, form, time_limit_s)
    t_max_s = float(t_max_s)
    if n <= 1:
        order = list(range(n))
        objective, mission = _tour(order, c, w)
        if not _fits(mission, t_max_s):
            return _no_solution('infeasible', f'the tour takes {mission:.6g} s > T_max '
                                f'{t_max_s:.6g} s')
        return OrderResult('optimal', True, f'trivial tour of {n} user(s)', order,
                           float(objective), float(mission), 0.0)
    arcs = [(i, j) for i in range(n + 1) for j in range(n + 1) if i != j]
    total = float(w.sum())
    # Scale weights to sum 1 for the solver's tolerances; the reported objective is
    # recomputed from the order in the original units.
    ws = w / total if total > 0.0 else w
    built = (_model_bigm if form == 'bigm' else _model_flow)(c, ws, t_max_s, arcs)
    if built is None:
        return _no_solution('infeasible', 'some user cannot be reached and left within T_max')
    obj, cons, bounds, integrality = built
    try:
        res = milp(obj, constraints=cons, bounds=bounds, integrality=integrality,
                   options={'time_limit': float(time_limit_s), 'disp': False,
                            'mip_rel_gap': float(mip_rel_gap)})
    except (ValueError, RuntimeError) as exc:   # HiGHS or scipy refusing the model
        return _no_solution('error', f'{form} MILP failed: {exc}')
    gap = getattr(res, 'mip_gap', None)
    gap = math.nan if gap is None else float(gap)
    if res.status == 2:
        return _no_solution('infeasible', f'no tour fits T_max {t_max_s:.6g} s '
                            f'({res.message})', gap)
    if res.x is None:
        status = 'time_limit' if res.status == 1 else 'error'
        return _no_solution(status, f'{form} MILP: no feasible tour found ({res.message})',
                            gap)
    order = _extract(res.x, arcs, n)
    if order is None:
        return _no_solution('error', f'{form} MILP returned arcs that are not one tour '
                            f'({res.message})', gap)
    objective, mission = _tour(order, c, w)
    if not _fits(mission, t_max_s):
        return _no_solution('error', f'{form} MILP tour takes {mission:.9g} s > T_max '
                            f'{t_max_s:.9g} s ({res.message})', gap)
    if res.status == 0:
        return OrderResult('optimal', True, f'{form} MILP optimal ({res.message})', order,
                           float(objective), float(mission), gap)
    if res.status == 1:
        return OrderResult('time_limit', True, f'{form} MILP stopped at the limit with a '
                           f'feasible tour, gap {gap:.3g} ({res.message})', order,
                           float(objective), float(mission), gap)
    return OrderResult('error', False, f'{form} MILP status {res.status}: {res.message}',
                       order, float(objective), float(mission), gap)
