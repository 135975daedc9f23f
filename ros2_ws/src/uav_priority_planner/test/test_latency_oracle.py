"""
The order oracle itself (latency_oracle.py): its recursion against brute force and by hand.

The exact solver, the compiled kernels and the MILPs are tested against
:func:`latency_oracle.min_weighted_latency_order`; these tests check that oracle, with
:func:`latency_oracle.weighted_latency` recomputing an order's objective arc by arc.
"""

import itertools

from latency_oracle import min_weighted_latency_order, times_s, weighted_latency
import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError


@pytest.mark.parametrize('n', [1, 2, 3, 5, 7])
def test_dp_matches_brute_force(n):
    rng = np.random.default_rng(n)
    for _ in range(8):
        pts = np.column_stack([rng.uniform(-500, 500, (n, 2)), np.full(n, 80.0)])
        times = times_s([0.0, 0.0, 80.0], pts, 5.0)
        w = rng.uniform(0.01, 1.0, n) ** 2
        order, objective = min_weighted_latency_order(times, w)
        brute = min(weighted_latency(p, times, w) for p in itertools.permutations(range(n)))
        assert sorted(order) == list(range(n))
        assert objective == pytest.approx(brute, rel=1e-12)
        assert weighted_latency(order, times, w) == pytest.approx(objective, rel=1e-12)


def test_weighted_latency_by_hand():
    # Depot at 0, points at x = 10 and x = 30 (speed 1): order (0, 1) -> t = 10, 30.
    pts = np.array([[10.0, 0, 0], [30.0, 0, 0]])
    times = times_s([0, 0, 0], pts, 1.0)
    assert weighted_latency([0, 1], times, [1.0, 2.0]) == pytest.approx(10 + 60)
    assert weighted_latency([1, 0], times, [1.0, 2.0]) == pytest.approx(50 + 60)
    assert min_weighted_latency_order(times, [1.0, 2.0]) == ([0, 1], pytest.approx(70.0))
    with pytest.raises(InvalidInputError):
        times_s([0, 0, 0], pts, 0.0)


def test_objective_trades_time_for_priority():
    # For fixed points, the I_w = 0 order minimizes the plain sum of service times, and the
    # I_w = 4 order serves the weights earlier: each is optimal for its own objective.
    rng = np.random.default_rng(21)
    for _ in range(20):
        pts = np.column_stack([rng.uniform(-500, 500, (7, 2)), np.full(7, 80.0)])
        times = times_s([0.0, 0.0, 80.0], pts, 5.0)
        w = rng.uniform(0.05, 1.0, 7)
        o0, _ = min_weighted_latency_order(times, w ** 0)
        o4, _ = min_weighted_latency_order(times, w ** 4)
        assert weighted_latency(o0, times, w ** 0) <= weighted_latency(o4, times, w ** 0) + 1e-9
        assert weighted_latency(o4, times, w ** 4) <= weighted_latency(o0, times, w ** 4) + 1e-9
