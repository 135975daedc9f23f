"""Algorithm 5's order MILP (flow and big-M forms) against brute force and the exact DP."""

import itertools
import math

from latency_oracle import min_weighted_latency_order, times_s, weighted_latency
import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.optimize.milp import solve_order_milp

FORMS = ('flow', 'bigm')


def _instance(rng, n):
    pts = np.column_stack([rng.uniform(-500, 500, (n, 2)), np.full(n, 80.0)])
    times = times_s([0.0, 0.0, 0.0], pts, 5.0)
    return times, rng.uniform(0.01, 1.0, n) ** 2


def _mission(order, times):
    t, prev = 0.0, 0
    for k in order:
        t += times[prev, k + 1]
        prev = k + 1
    return t + times[prev, 0]


def _brute(times, w, t_max=math.inf):
    """Best (objective, mission) over all orders whose tour fits t_max; None if none fits."""
    best = None
    for p in itertools.permutations(range(w.size)):
        mission = _mission(p, times)
        if mission <= t_max * (1 + 1e-12):
            obj = weighted_latency(p, times, w)
            if best is None or obj < best[0]:
                best = (obj, mission)
    return best


def _check(res, times, w, expected, t_max=math.inf):
    assert res.success, res.message
    assert res.status == 'optimal'
    assert sorted(res.order) == list(range(w.size))
    assert res.objective == pytest.approx(expected, rel=1e-6, abs=1e-9)
    assert weighted_latency(res.order, times, w) == pytest.approx(res.objective, rel=1e-12)
    assert _mission(res.order, times) == pytest.approx(res.mission_time_s, rel=1e-12)
    assert res.mission_time_s <= t_max * (1 + 1e-9)


@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('n', [1, 2, 3, 4, 5, 6])
def test_unbounded_matches_brute_force_and_dp(form, n):
    rng = np.random.default_rng(100 + n)
    for _ in range(3):
        times, w = _instance(rng, n)
        brute = _brute(times, w)[0]
        _, dp = min_weighted_latency_order(times, w)
        assert dp == pytest.approx(brute, rel=1e-12)
        _check(solve_order_milp(times, w, form=form), times, w, brute)


@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('n', [2, 3, 4, 5, 6])
def test_binding_t_max_matches_restricted_brute_force(form, n):
    rng = np.random.default_rng(200 + n)
    for _ in range(3):
        times, w = _instance(rng, n)
        missions = np.unique(np.round([_mission(p, times)
                                       for p in itertools.permutations(range(n))], 6))
        if missions.size < 2:
            continue
        free_obj, free_mission = _brute(times, w)
        # Between two distinct tour lengths, so that no order sits on the limit.
        k = max(0, np.searchsorted(missions, free_mission) - 1)
        k = min(k, missions.size // 2)
        t_max = 0.5 * (missions[k] + missions[k + 1])
        expected = _brute(times, w, t_max)
        res = solve_order_milp(times, w, t_max, form=form)
        _check(res, times, w, expected[0], t_max)
        if free_mission > t_max:
            assert res.objective >= free_obj * (1 - 1e-9)


@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('n', [1, 3, 5])
def test_infeasible_t_max(form, n):
    rng = np.random.default_rng(300 + n)
    times, w = _instance(rng, n)
    shortest = min(_mission(p, times) for p in itertools.permutations(range(n)))
    res = solve_order_milp(times, w, 0.99 * shortest, form=form)
    assert res.status == 'infeasible'
    assert not res.success
    assert res.order == []


@pytest.mark.parametrize('form', FORMS)
def test_no_users(form):
    res = solve_order_milp(np.zeros((1, 1)), [], form=form)
    assert res.success and res.order == [] and res.objective == 0.0
    assert res.mission_time_s == 0.0


@pytest.mark.parametrize('form', FORMS)
def test_zero_weights_and_coincident_points(form):
    # Two coincident users (zero-length arcs) and zero weights: subtours must still be cut.
    pts = np.array([[300.0, 0, 0], [300.0, 0, 0], [0, 400.0, 0], [-200.0, -100.0, 0]])
    times = times_s([0.0, 0.0, 0.0], pts, 5.0)
    for w in (np.array([0.0, 0.0, 1.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(4)):
        expected = _brute(times, w)[0]
        _check(solve_order_milp(times, w, form=form), times, w, expected)
        t_max = 1.01 * min(_mission(p, times) for p in itertools.permutations(range(4)))
        expected = _brute(times, w, t_max)[0]
        _check(solve_order_milp(times, w, t_max, form=form), times, w, expected, t_max)


def test_time_limit_reports_incumbent_honestly():
    rng = np.random.default_rng(7)
    times, w = _instance(rng, 5)
    res = solve_order_milp(times, w, form='bigm', time_limit_s=1e-6)
    assert res.status in ('optimal', 'time_limit')
    if res.success:
        assert sorted(res.order) == list(range(5))
        assert weighted_latency(res.order, times, w) == pytest.approx(res.objective)
    else:
        assert res.order == []


def test_invalid_inputs():
    times = np.zeros((3, 3))
    with pytest.raises(InvalidInputError):
        solve_order_milp(np.zeros((3, 2)), [1.0, 1.0])
    with pytest.raises(InvalidInputError):
        solve_order_milp(times, [1.0])
    with pytest.raises(InvalidInputError):
        solve_order_milp(np.full((3, 3), np.nan), [1.0, 1.0])
    with pytest.raises(InvalidInputError):
        solve_order_milp(times, [1.0, -1.0])
    with pytest.raises(InvalidInputError):
        solve_order_milp(times, [1.0, 1.0], t_max_s=math.nan)
    with pytest.raises(InvalidInputError):
        solve_order_milp(times, [1.0, 1.0], form='mtz')
    with pytest.raises(InvalidInputError):
        solve_order_milp(times, [1.0, 1.0], time_limit_s=0.0)
