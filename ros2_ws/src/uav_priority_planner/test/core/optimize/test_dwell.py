"""
Service dwell times in every optimizer, against a flight simulated step by step.

The truth here is one plain loop (:func:`fly`): leave the depot at time 0, fly to each point
at constant speed, start serving its user on arrival, hover for its dwell, fly on, and come
back. Brute force over orders (and candidates) with it is the reference of the exact
recursion, the order MILPs, the compiled kernels and the tour builder.
"""

import dataclasses
import itertools
import math
import types

from box_scenes import check, config, make, one_node_each, scene, settings
from latency_oracle import exact, min_weighted_latency_order, times_s
import numpy as np
from plan_oracle import check_plan
import pytest

from uav_priority_planner.core.config import METHODS
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.mission import MAV_CMD_NAV_WAYPOINT, mission_items_from_plan
from uav_priority_planner.core.optimize import kernels
from uav_priority_planner.core.optimize.default import ils_order
from uav_priority_planner.core.optimize.milp import solve_order_milp
from uav_priority_planner.core.optimize.problem import Problem, Vehicle
from uav_priority_planner.core.optimize.solve import solve
from uav_priority_planner.core.optimize.tour import build_tour
from uav_priority_planner.core.plan import Plan
from uav_priority_planner.core.planning import plan_mission
from uav_priority_planner.core.users import GroundUser

DEPOT = np.array([0.0, 0.0, 80.0])
SPEED = 5.0


def fly(order, points, w, dwell, start=DEPOT, speed=SPEED):
    """Return (sum w t, mission time) of serving points[k] in ``order``, hovering dwell[k]."""
    t, obj, pos = 0.0, 0.0, np.asarray(start, dtype=float)
    for k in order:
        t += np.linalg.norm(points[k] - pos) / speed
        obj += w[k] * t
        t += dwell[k]
        pos = points[k]
    return obj, t + np.linalg.norm(pos - start) / speed


def instance(seed, n, kmax=1):
    rng = np.random.default_rng(seed)
    cands = [np.column_stack([rng.uniform(-400, 400, (k, 2)), np.full(k, 80.0)])
             for k in rng.integers(1, kmax + 1, n)]
    w = rng.uniform(0.05, 1.0, n) ** 2
    # Some users without dwell, the others up to two minutes (a leg is ~0-160 s).
    dwell = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.0, 120.0, n))
    return cands, w, dwell


def brute(cands, w, dwell, t_max=math.inf, start=DEPOT, speed=SPEED):
    """Best (objective, mission, order, choice) over orders and candidates within t_max."""
    best = None
    n = len(cands)
    for choice in itertools.product(*[range(len(c)) for c in cands]):
        pts = [cands[i][choice[i]] for i in range(n)]
        for order in itertools.permutations(range(n)):
            obj, mission = fly(order, pts, w, dwell, start, speed)
            if mission <= t_max * (1 + 1e-12) and (best is None or obj < best[0]):
                best = (obj, mission, order, choice)
    return best


def test_fly_by_hand():
    # Depot (0, 0) -> A (30, 40) -> B (30, 0) -> depot at 5 m/s; A hovers 7 s, B 2 s.
    pts = [np.array([30.0, 40.0, 80.0]), np.array([30.0, 0.0, 80.0])]
    obj, mission = fly([0, 1], pts, [2.0, 1.0], [7.0, 2.0])
    assert obj == pytest.approx(2.0 * 10.0 + 1.0 * (10.0 + 7.0 + 8.0))
    assert mission == pytest.approx(10.0 + 7.0 + 8.0 + 2.0 + 6.0)


def test_build_tour_by_hand():
    # above (0, 0, 80) -> A (30, 40) -> B (30, 0) -> above, climb 16 s, dwell 7 s and 2 s.
    users = [GroundUser('a', 30.0, 40.0, 0.0, 1.0, 7.0), GroundUser('b', 30.0, 0.0, 0.0, 0.5, 2.0)]
    areas = [types.SimpleNamespace(user=u, empty=False) for u in users]
    chosen = np.array([[30.0, 40.0, 80.0], [30.0, 0.0, 80.0]])
    # The station 80 m below the flight plane: a 16 s climb at 5 m/s; I_w = 2.
    pb = Problem(areas, Vehicle((0.0, 0.0, 0.0), 80.0, SPEED, 1e4), 2.0, None)
    assert pb.vehicle.climb_s == 16.0 and np.allclose(pb.weights, [1.0, 0.25])
    tour = build_tour(pb, chosen, [0, 1], [], 1.0)
    assert tour.service[0][0] == pytest.approx(16.0 + 10.0)
    assert tour.service[1][0] == pytest.approx(16.0 + 10.0 + 7.0 + 8.0)
    assert tour.mission_time_s == pytest.approx(16.0 + 10.0 + 7.0 + 8.0 + 2.0 + 6.0 + 16.0)
    assert tour.objective == pytest.approx(1.0 * 26.0 + 0.25 * 41.0)
    with pytest.raises(ValueError, match="'b' has a dwell time"):
        build_tour(pb, chosen, [0], [1], 1.0)


def test_travel_times_carry_the_dwell_on_the_rows_leaving_a_point():
    pts = np.array([[30.0, 40.0, 80.0], [30.0, 0.0, 80.0]])
    plain = times_s(DEPOT, pts, SPEED)
    times = times_s(DEPOT, pts, SPEED, [7.0, 2.0])
    assert np.allclose(times[0], plain[0])
    assert np.allclose(times[1], plain[1] + 7.0) and np.allclose(times[2], plain[2] + 2.0)
    for bad in ([1.0], [1.0, -1.0], [1.0, math.nan], [math.inf, 0.0]):
        with pytest.raises(InvalidInputError, match='dwell_s'):
            times_s(DEPOT, pts, SPEED, bad)


@pytest.mark.parametrize('seed', range(5))
def test_exact_with_dwell_equals_brute_force_free_and_bounded(seed):
    cands, w, dwell = instance(seed, 5, kmax=2)
    obj, mission, _, _ = brute(cands, w, dwell)
    res = exact(DEPOT, cands, w, SPEED, dwell_s=dwell)
    assert res.status == 'optimal'
    assert res.objective == pytest.approx(obj, rel=1e-9)
    pts = [cands[i][res.choice[i]] for i in range(5)]
    assert fly(res.order, pts, w, dwell) == pytest.approx((res.objective, res.mission_time_s))
    # A budget that excludes the free optimum: the dwell counts against it.
    shortest = brute([c[:1] for c in cands], np.zeros(5), dwell)[1]
    t_max = 0.5 * (mission + min(shortest, mission))
    bounded = brute(cands, w, dwell, t_max)
    res = exact(DEPOT, cands, w, SPEED, t_max_s=t_max, dwell_s=dwell)
    if bounded is None:
        assert res.status == 'infeasible'
    else:
        assert res.status == 'optimal' and res.mission_time_s <= t_max * (1 + 1e-9)
        assert res.objective == pytest.approx(bounded[0], rel=1e-9)
    # Less than the dwell alone: nothing fits.
    res = exact(DEPOT, cands, w, SPEED, t_max_s=0.99 * dwell.sum(), dwell_s=dwell)
    assert res.status == 'infeasible'


@pytest.mark.parametrize('form', ['flow', 'bigm'])
@pytest.mark.parametrize('seed', range(3))
def test_order_milp_and_dp_with_dwell_equal_brute_force(form, seed):
    cands, w, dwell = instance(10 + seed, 5)
    pts = np.vstack(cands)
    obj, mission, _, _ = brute(cands, w, dwell)
    times = times_s(DEPOT, pts, SPEED, dwell)
    order, value = min_weighted_latency_order(times, w)
    assert value == pytest.approx(obj, rel=1e-9)
    res = solve_order_milp(times, w, form=form, time_limit_s=60.0)
    assert res.status == 'optimal'
    assert fly(res.order, pts, w, dwell)[0] == pytest.approx(obj, rel=1e-7)
    assert res.mission_time_s == pytest.approx(fly(res.order, pts, w, dwell)[1], rel=1e-9)
    t_max = 0.98 * mission
    bounded = brute(cands, w, dwell, t_max)
    res = solve_order_milp(times, w, t_max_s=t_max, form=form, time_limit_s=60.0)
    if bounded is None:
        assert not res.success
    else:
        assert fly(res.order, pts, w, dwell)[0] == pytest.approx(bounded[0], rel=1e-7)
        assert fly(res.order, pts, w, dwell)[1] <= t_max * (1 + 1e-9)


def _planar(seed, n):
    cands, w, dwell = instance(20 + seed, n)
    xy = np.vstack(cands)[:, :2]
    dist = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    d0 = np.linalg.norm(xy - DEPOT[:2], axis=1)
    return np.vstack(cands), w, dwell, dist, d0


@pytest.mark.parametrize('seed', range(4))
def test_kernels_with_hover_equal_the_simulated_flight(seed):
    pts, w, dwell, dist, d0 = _planar(seed, 7)
    hover = dwell * SPEED
    for order in itertools.islice(itertools.permutations(range(7)), 0, 5040, 97):
        lat, length = kernels.evaluate(np.array(order), dist, d0, w, hover)
        obj, mission = fly(order, pts, w, dwell)
        assert lat / SPEED == pytest.approx(obj, rel=1e-12)
        assert length / SPEED == pytest.approx(mission - dwell.sum(), rel=1e-12)
    best = brute([p[None] for p in pts], w, dwell)
    order, value = kernels.latency_dp(d0, dist, w, hover)
    assert value / SPEED == pytest.approx(best[0], rel=1e-12)
    assert fly(order, pts, w, dwell)[0] == pytest.approx(best[0], rel=1e-12)


@pytest.mark.parametrize('seed', range(4))
def test_iterated_local_search_with_hover_finds_the_brute_force_optimum(seed):
    pts, w, dwell, dist, d0 = _planar(40 + seed, 7)
    best = brute([p[None] for p in pts], w, dwell)
    order = ils_order(dist, d0, w, math.inf, np.random.default_rng(seed), 30,
                      hover=dwell * SPEED)
    assert fly(order, pts, w, dwell)[0] == pytest.approx(best[0], rel=1e-9)
    # With a flight budget (the dwell taken off) that the free optimum exceeds.
    t_max = 0.97 * best[1]
    bounded = brute([p[None] for p in pts], w, dwell, t_max)
    if bounded is None:
        pytest.skip('no order fits')
    order = ils_order(dist, d0, w, (t_max - dwell.sum()) * SPEED,
                      np.random.default_rng(seed), 40, hover=dwell * SPEED)
    obj, mission = fly(order, pts, w, dwell)
    assert mission <= t_max * (1 + 1e-9)
    assert obj == pytest.approx(bounded[0], rel=1e-9)


def with_dwell(pb: Problem, dwell) -> Problem:
    """Return ``pb`` with user k's dwell time set to dwell[k]."""
    areas = [dataclasses.replace(a, user=dataclasses.replace(a.user, dwell_s=float(d)))
             for a, d in zip(pb.areas, dwell)]
    return dataclasses.replace(pb, areas=tuple(areas))


@pytest.mark.parametrize('method', METHODS)
def test_every_method_with_dwell_passes_the_checker_and_is_deterministic(method):
    pb, cfg = make(iterations=6, time_limit_s=600.0, **{'ga.generations': 15})
    # The lowest priorities (those Algorithm 6 and the default would serve on the way) and
    # one more get a dwell time.
    rank = np.argsort([a.user.w for a in pb.areas])
    dwell = np.zeros(len(pb.areas))
    dwell[rank[:2]] = [30.0, 12.5]
    dwell[rank[-1]] = 45.0
    dpb = with_dwell(pb, dwell)
    seen = []
    a = solve(dpb, settings(cfg, method, 3), seen.append)
    b = solve(dpb, settings(cfg, method, 3))
    assert a.success and a.feasible
    # The best objective the method reported while searching is the tour's (with dwell).
    assert [p.best_objective_s for p in seen
            if math.isfinite(p.best_objective_s)][-1] == pytest.approx(a.tour.objective)
    check(a.tour, dpb)
    assert a.tour.objective == b.tour.objective and a.tour.service == b.tour.service
    assert a.tour.mission_time_s > sum(dwell)
    if method == 'exact':
        # Hovering only delays: the optimum without it is at least as good.
        plain = solve(pb, settings(cfg, method, 3))
        assert plain.tour.objective <= a.tour.objective


def test_default_with_dwell_is_optimal_for_one_node_per_user():
    # One random valid node per user, every user with a dwell time (so none can be served
    # on the way): the default's tour must be the brute-force optimum of the simulated
    # flight (its points cannot move).
    pb, cfg = make(seed=7, n_users=5)
    station = np.array(pb.vehicle.station_m)
    altitude, speed = pb.vehicle.altitude_m, pb.vehicle.speed_mps
    above = np.array([station[0], station[1], altitude])
    climb = (altitude - station[2]) / speed
    single = one_node_each(pb.areas, np.random.default_rng(7))
    # A long service of the second most urgent user changes the best order.
    dwell = np.array([600.0, 1.0, 1.0, 1.0, 1.0])
    dpb = with_dwell(dataclasses.replace(pb, areas=tuple(single)), dwell)
    res = solve(dpb, settings(cfg, 'default', 0, 60.0))
    assert res.success
    pts = [a.points_xyz_m[0] for a in dpb.areas]
    w = np.array([a.user.w for a in dpb.areas]) ** dpb.iw
    best = brute([p[None] for p in pts], w, dwell, start=above, speed=speed)
    without = brute([p[None] for p in pts], w, np.zeros(5), start=above, speed=speed)
    assert best[2] != without[2], 'the instance must tell dwell from no dwell'
    assert res.tour.stop_users == best[2]
    # Times count from leaving the station: the climb comes first for everyone.
    assert res.tour.objective == pytest.approx(best[0] + climb * w.sum(), rel=1e-9)
    assert res.tour.mission_time_s == pytest.approx(best[1] + 2 * climb, rel=1e-9)


@pytest.mark.parametrize('method', ['default', 'alg6'])
def test_plan_with_dwell_passes_the_plan_checker_and_holds_in_the_mission(method):
    obstacle_map, users = scene(seed=3, n_users=7)
    # Half of the users need a service time, the lowest priorities among them.
    rank = sorted(users, key=lambda u: u.w)
    dwell = {u.user_id: d for u, d in zip(rank, [20.0, 0.0, 7.5, 0.0, 12.0, 0.0, 3.2])}
    users = [dataclasses.replace(u, dwell_s=dwell[u.user_id]) for u in users]
    res = plan_mission(obstacle_map, users, config(method=method))
    assert res.success and res.plan.feasible
    check_plan(res.plan, obstacle_map.prisms, users)
    plan = res.plan
    assert {u.user_id: u.dwell_s for u in plan.users} == dwell
    assert plan.mission_time_s > sum(dwell.values())
    assert Plan.from_json_dict(plan.to_json_dict()) == plan
    stops = [w for w in plan.waypoints if w.dwell_s > 0.0]
    assert sorted(w.dwell_s for w in stops) == sorted(d for d in dwell.values() if d > 0.0)
    for profile, expected in (('px4', [w.dwell_s for w in stops]),
                              ('ardupilot', [math.ceil(w.dwell_s) for w in stops])):
        items = mission_items_from_plan(plan, profile=profile)
        holds = [it.param1 for it in items if it.command == MAV_CMD_NAV_WAYPOINT
                 and it.param1 > 0.0]
        assert holds == pytest.approx(expected, abs=1e-6), profile
