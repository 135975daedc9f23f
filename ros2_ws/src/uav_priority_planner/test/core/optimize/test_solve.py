"""The one entry point ``solve``: every method checked independently; ``exact`` by brute force."""

import dataclasses
import itertools
import math

from box_scenes import check, config, make, scene, settings, with_areas
import numpy as np
from plan_oracle import check_plan
import pytest

from uav_priority_planner.core.config import METHODS
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.optimize.anytime import Progress
from uav_priority_planner.core.optimize.exact import spread_candidates
from uav_priority_planner.core.optimize.solve import solve
from uav_priority_planner.core.planning import plan_mission


@pytest.mark.parametrize('method', METHODS)
def test_every_method_gives_a_checked_tour_and_is_deterministic(method):
    pb, cfg = make(5, n_users=6, iterations=6, time_limit_s=600.0, **{'ga.generations': 15})
    seen = []
    a = solve(pb, settings(cfg, method, 3), seen.append)
    b = solve(pb, settings(cfg, method, 3))
    assert a.success and a.method == method and a.feasible
    check(a.tour, pb)
    assert a.tour.objective == b.tour.objective and a.tour.service == b.tour.service
    # Progress: one record type; the best never gets worse.
    assert seen and all(isinstance(p, Progress) and p.stage == 'optimizing' for p in seen)
    best = [p.best_objective_s for p in seen if math.isfinite(p.best_objective_s)]
    assert best and all(x >= y - 1e-9 for x, y in zip(best, best[1:]))
    assert best[-1] == pytest.approx(a.tour.objective)


def test_exact_equals_brute_force_over_orders_and_candidates():
    pb, cfg = make(7, n_users=4, exact_candidates=2)
    res = solve(pb, settings(cfg, 'exact'))
    assert res.status == 'optimal'
    station = np.array(pb.vehicle.station_m)
    altitude, speed = pb.vehicle.altitude_m, pb.vehicle.speed_mps
    above = np.array([station[0], station[1], altitude])
    climb = (altitude - station[2]) / speed
    cands = [spread_candidates(a.points_xyz_m, (a.user.x_m, a.user.y_m), 2) for a in pb.areas]
    w = np.array([a.user.w for a in pb.areas]) ** pb.iw
    best = math.inf
    for perm in itertools.permutations(range(4)):
        for pick in itertools.product(range(2), repeat=4):
            t, pos, total = climb, above, 0.0
            for u in perm:
                p = cands[u][pick[u]]
                t += np.linalg.norm(p - pos) / speed
                total += w[u] * t
                pos = p
            best = min(best, total)
    assert res.tour.objective == pytest.approx(best, rel=1e-9)
    assert all(not en_route for _, _, en_route in res.tour.service.values())


def test_spread_candidates_starts_above_the_user_and_spreads():
    pts = np.array([[0.0, 0, 50], [1.0, 0, 50], [10.0, 0, 50], [5.0, 0, 50]])
    out = spread_candidates(pts, (0.9, 0.1), 3)
    assert np.array_equal(out, pts[[1, 2, 3]])
    assert len(spread_candidates(pts[:1], (0, 0), 5)) == 1


def test_exact_beyond_its_size_is_a_result_not_an_exception():
    pb, cfg = make(3, n_users=20)
    assert len(pb.areas) > 18
    res = solve(pb, settings(cfg, 'exact', time_limit_s=5.0))
    assert res.status == 'too_large' and not res.success and res.tour is None
    assert '18' in res.message


def test_exact_through_plan_mission_passes_the_plan_checker():
    obstacle_map, users = scene(seed=3, n_users=6)
    cfg = config(method='exact', exact_candidates=2)
    res = plan_mission(obstacle_map, users, cfg)
    assert res.status == 'optimal' and res.plan.method == 'exact' and res.plan.feasible
    check_plan(res.plan, obstacle_map.prisms, users)


def test_bad_arguments_are_named():
    pb, cfg = make(5, n_users=3)
    with pytest.raises(InvalidInputError, match='method must be one of'):
        settings(cfg, 'tabu')
    with pytest.raises(InvalidInputError, match='time_limit_s'):
        settings(cfg, 'default', time_limit_s=0.0)
    with pytest.raises(InvalidInputError, match='seed'):
        settings(cfg, 'default', seed=-1)
    with pytest.raises(InvalidInputError, match='speed_mps'):
        with_areas(pb, speed_mps=0.0)
    with pytest.raises(InvalidInputError, match='station height'):
        with_areas(pb, altitude_m=pb.vehicle.station_m[2])
    with pytest.raises(InvalidInputError, match='iw'):
        dataclasses.replace(pb, iw=-1.0)
    with pytest.raises(InvalidInputError, match='warm_start'):
        dataclasses.replace(pb, warm_start=[None])


@pytest.mark.parametrize('method', ['default', 'alg6', 'alg5', 'ga'])
def test_stop_request_ends_the_run_with_the_best_tour_so_far(method):
    pb, cfg = make(5, n_users=6, iterations=10**7, **{'ga.generations': 10**6})
    seen = []

    def stop():
        return len(seen) >= 3

    res = solve(pb, settings(cfg, method, 1), seen.append, stop)
    assert res.status == 'cancelled' and res.success
    assert res.elapsed_s < 600.0 and len(seen) < 50
    check(res.tour, pb)
    best = [p.best_objective_s for p in seen if math.isfinite(p.best_objective_s)]
    assert res.tour.objective <= best[-1] + 1e-9


def test_plan_mission_cancelled_before_any_tour_has_no_plan():
    obstacle_map, users = scene(seed=3, n_users=5)
    res = plan_mission(obstacle_map, users, config(method='alg6'), None, lambda: True)
    assert res.status == 'cancelled' and res.plan is None and not res.success


def test_warm_start_from_the_last_plan_is_never_worse_and_ignores_unknown_users():
    obstacle_map, users = scene(seed=5, n_users=8)
    first = plan_mission(obstacle_map, users[:7], config(method='default', iterations=30))
    assert first.plan.feasible
    # Replan with one restart only: starting from the last plan's points, it can only keep
    # or lower the objective; the eighth user (not in the last plan) starts as usual.
    again = plan_mission(obstacle_map, users[:7], config(method='default', iterations=1),
                         warm_start=first.plan)
    assert again.plan.objective <= first.plan.objective * (1 + 1e-9)
    check_plan(again.plan, obstacle_map.prisms, users[:7])
    more = plan_mission(obstacle_map, users, config(method='default', iterations=1),
                        warm_start=first.plan)
    assert more.plan.feasible and all(u.served for u in more.plan.users)
    check_plan(more.plan, obstacle_map.prisms, users)
