"""The exact reference over candidate points against brute force and the fixed-point DP."""

import itertools
import math

from latency_oracle import exact, min_weighted_latency_order, times_s
import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.optimize.exact import solve_exact
from uav_priority_planner.core.optimize.milp import solve_order_milp

DEPOT = np.array([0.0, 0.0, 0.0])
SPEED = 5.0


def _instance(rng, n, kmax):
    cands = [np.column_stack([rng.uniform(-500, 500, (k, 2)), np.full(k, 80.0)])
             for k in rng.integers(1, kmax + 1, n)]
    return cands, rng.uniform(0.01, 1.0, n) ** 2


def _tour(order, points, w):
    """(objective, mission time) of visiting ``points`` (one per user) in ``order``."""
    t, obj, prev = 0.0, 0.0, DEPOT
    for k in order:
        t += np.linalg.norm(points[k] - prev) / SPEED
        obj += w[k] * t
        prev = points[k]
    return obj, t + np.linalg.norm(prev - DEPOT) / SPEED


def _brute(cands, w, t_max=math.inf):
    """Best (objective, mission) over all orders and candidate choices that fit t_max."""
    best = None
    n = len(cands)
    for choice in itertools.product(*[range(len(c)) for c in cands]):
        points = [cands[i][choice[i]] for i in range(n)]
        for order in itertools.permutations(range(n)):
            obj, mission = _tour(order, points, w)
            if mission <= t_max * (1 + 1e-12) and (best is None or obj < best[0]):
                best = (obj, mission)
    return best


def _check(res, cands, w, expected, t_max=math.inf):
    assert res.success and res.status == 'optimal', res.message
    n = len(cands)
    assert sorted(res.order) == list(range(n))
    assert len(res.choice) == n
    assert all(0 <= res.choice[i] < len(cands[i]) for i in range(n))
    points = [cands[i][res.choice[i]] for i in range(n)]
    obj, mission = _tour(res.order, points, w)
    assert obj == pytest.approx(res.objective, rel=1e-9)
    assert mission == pytest.approx(res.mission_time_s, rel=1e-9)
    assert res.objective == pytest.approx(expected, rel=1e-9)
    assert res.mission_time_s <= t_max * (1 + 1e-9)


@pytest.mark.parametrize('n,kmax', [(1, 3), (2, 3), (3, 3), (4, 2), (5, 1), (4, 3), (5, 2)])
def test_matches_brute_force(n, kmax):
    rng = np.random.default_rng(10 * n + kmax)
    for _ in range(3):
        cands, w = _instance(rng, n, kmax)
        _check(exact(DEPOT, cands, w, SPEED), cands, w, _brute(cands, w)[0])


@pytest.mark.parametrize('n,kmax', [(2, 3), (3, 3), (4, 2), (5, 1), (4, 3), (5, 2)])
def test_binding_t_max_matches_brute_force(n, kmax):
    rng = np.random.default_rng(100 + 10 * n + kmax)
    binding = 0
    for _ in range(6):
        cands, w = _instance(rng, n, kmax)
        free_obj, free_mission = _brute(cands, w)
        # Shortest possible tour (any order, any choice) by brute force on mission time.
        tours = []
        for choice in itertools.product(*[range(len(c)) for c in cands]):
            points = [cands[i][choice[i]] for i in range(n)]
            tours += [_tour(o, points, w)[1] for o in itertools.permutations(range(n))]
        shortest = min(tours)
        if free_mission - shortest < 1e-6:
            continue
        t_max = shortest + 0.3 * (free_mission - shortest)
        expected = _brute(cands, w, t_max)
        res = exact(DEPOT, cands, w, SPEED, t_max)
        _check(res, cands, w, expected[0], t_max)
        assert res.objective >= free_obj * (1 - 1e-12)
        binding += 1
    assert binding >= 1


def test_infeasible():
    rng = np.random.default_rng(5)
    cands, w = _instance(rng, 4, 2)
    far = max(min(2 * np.linalg.norm(p - DEPOT) / SPEED for p in c) for c in cands)
    res = exact(DEPOT, cands, w, SPEED, 0.99 * far)
    assert res.status == 'infeasible' and not res.success and res.order == []
    # Every user reachable alone, but not all in one tour.
    res = exact(DEPOT, cands, w, SPEED, 1.01 * far)
    expected = _brute(cands, w, 1.01 * far)
    if expected is None:
        assert res.status == 'infeasible'
    else:
        _check(res, cands, w, expected[0], 1.01 * far)


@pytest.mark.parametrize('n', [8, 9, 10])
def test_one_candidate_equals_latency_dp(n):
    rng = np.random.default_rng(1000 + n)
    for _ in range(2):
        cands, w = _instance(rng, n, 1)
        pts = np.vstack(cands)
        _, expected = min_weighted_latency_order(times_s(DEPOT, pts, SPEED), w)
        res = exact(DEPOT, cands, w, SPEED)
        _check(res, cands, w, expected)
        assert res.choice == [0] * n


def test_binding_t_max_equals_flow_milp_at_n8():
    rng = np.random.default_rng(77)
    for _ in range(2):
        cands, w = _instance(rng, 8, 1)
        free = exact(DEPOT, cands, w, SPEED)
        t_max = 0.97 * free.mission_time_s
        tight = exact(DEPOT, cands, w, SPEED, t_max)
        times = times_s(DEPOT, np.vstack(cands), SPEED)
        milp = solve_order_milp(times, w, t_max, form='flow', time_limit_s=60.0)
        assert milp.status == tight.status
        if tight.success:
            _check(tight, cands, w, milp.objective, t_max)
            assert tight.objective >= free.objective


def test_label_limit_and_empty():
    rng = np.random.default_rng(3)
    cands, w = _instance(rng, 6, 2)
    free = exact(DEPOT, cands, w, SPEED)
    res = exact(DEPOT, cands, w, SPEED, 0.9 * free.mission_time_s, max_labels=1)
    assert res.status in ('label_limit', 'infeasible') and not res.success
    res = exact(DEPOT, [], [], SPEED)
    assert res.success and res.order == [] and res.objective == 0.0


def test_invalid_inputs():
    ok = times_s(DEPOT, np.zeros((1, 3)), SPEED)
    with pytest.raises(InvalidInputError, match='times_s'):
        solve_exact(ok[:1], [1], [1.0])                        # not (K + 1, K + 1)
    with pytest.raises(InvalidInputError, match='candidate sets'):
        solve_exact(ok, [1], [1.0, 2.0])
    with pytest.raises(InvalidInputError, match='sizes'):
        solve_exact(times_s(DEPOT, np.zeros((0, 3)), SPEED), [0], [1.0])
    with pytest.raises(InvalidInputError, match='weights'):
        solve_exact(ok, [1], [-1.0])
    with pytest.raises(InvalidInputError, match='times_s'):
        solve_exact(np.full((2, 2), math.nan), [1], [1.0])
    with pytest.raises(InvalidInputError, match='t_max_s'):
        solve_exact(ok, [1], [1.0], t_max_s=math.nan)
    with pytest.raises(InvalidInputError, match='speed_mps'):
        times_s(DEPOT, np.zeros((1, 3)), 0.0)
