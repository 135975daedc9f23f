"""core/planning.plan_mission end to end: every method's plan checked independently."""

import dataclasses

from box_scenes import config, scene
from plan_oracle import check_plan
import pytest

from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.planning import plan_mission, service_altitudes
from uav_priority_planner.core.users import GroundUser


def test_alg6_plan_passes_the_independent_checker():
    obstacle_map, users = scene()
    result = plan_mission(obstacle_map, users, config())
    assert result.success and result.plan is not None
    plan = result.plan
    check_plan(plan, obstacle_map.prisms, users)
    assert plan.feasible and all(u.served for u in plan.users)
    assert plan.altitude_m == pytest.approx(obstacle_map.tallest_m() + 10.0)
    assert plan.waypoints[1].z_m == plan.altitude_m        # climbs vertically first


def test_the_default_altitudes_are_just_above_the_roofs_and_the_ceiling():
    obstacle_map, users = scene()
    cfg = config()
    cfg = dataclasses.replace(cfg, uav=dataclasses.replace(cfg.uav, altitude_rule='ceiling'))
    plan = plan_mission(obstacle_map, users, cfg).plan
    check_plan(plan, obstacle_map.prisms, users)
    # Every box is under the ceiling: the low level clears the tallest by 5 m + 2 cm.
    low = obstacle_map.tallest_m() + 5.02
    assert plan.altitude_m == pytest.approx(low)
    # Nothing comes near the low level, so no transit level is added between the two.
    assert plan.stats['levels_m'] == pytest.approx([low, 120.0])
    served = {round(u.service_xyz_m[2], 6) for u in plan.users if u.served}
    assert served <= {round(low, 6), 120.0}
    assert all(u.served for u in plan.users)
    # A replan warm-started from it (method default) keeps its points where they serve.
    cfg = dataclasses.replace(cfg, planner=dataclasses.replace(cfg.planner, method='default',
                                                               time_limit_s=5.0))
    again = plan_mission(obstacle_map, users, cfg, warm_start=plan).plan
    check_plan(again, obstacle_map.prisms, users)
    assert all(u.served for u in again.users)


def test_automatic_levels_under_a_high_station_are_dropped():
    obstacle_map, _ = scene()
    cfg = load_config(None)
    low = obstacle_map.tallest_m() + 5.02
    assert service_altitudes(cfg, obstacle_map) == pytest.approx((low, 120.0))
    high = load_config(None, {'station.x_m': 500.0, 'station.y_m': 500.0, 'station.z_m': 90.0})
    assert service_altitudes(high, obstacle_map) == (120.0,)


def test_alg6_serves_some_low_priority_users_en_route_and_is_deterministic():
    obstacle_map, users = scene(seed=5, n_users=10)
    a = plan_mission(obstacle_map, users, config(seed=4, iterations=60)).plan
    b = plan_mission(obstacle_map, users, config(seed=4, iterations=60)).plan
    assert a.to_json_dict()['waypoints'] == b.to_json_dict()['waypoints']
    assert a.objective == b.objective
    check_plan(a, obstacle_map.prisms, users)
    en_route = [u for u in a.users if u.en_route]
    # En-route users are drawn only from the lower-priority half.
    median = sorted(u.w for u in users)[len(users) // 2 - 1]
    assert all(u.w <= median for u in en_route)


def test_users_without_service_area_are_reported_not_planned():
    obstacle_map, users = scene()
    c = obstacle_map.cuboids
    inside = GroundUser('indoor', float(c.center_xy_m[0, 0]), float(c.center_xy_m[0, 1]), 1.0,
                        0.9)
    result = plan_mission(obstacle_map, users + [inside], config())
    plan = result.plan
    (pu,) = [u for u in plan.users if u.user_id == 'indoor']
    assert not pu.served and 'inside obstacle' in pu.reason
    assert all('indoor' not in w.serves for w in plan.waypoints)
    assert plan.feasible                        # every user that can be served is served
    assert 'indoor' in result.message
    check_plan(plan, obstacle_map.prisms, users + [inside])


def test_energy_budget_too_small_is_reported_infeasible():
    # Less than the climb and the descent: no user can ever be served.
    obstacle_map, users = scene()
    cfg = config()
    cfg = dataclasses.replace(cfg, uav=dataclasses.replace(cfg.uav, t_max_s=20.0))
    result = plan_mission(obstacle_map, users, cfg)
    assert result.status == 'infeasible'
    assert not result.plan.feasible
    assert result.plan.mission_time_s > 20.0
    assert 'exceeds t_max' in result.message


def test_energy_drops_the_lowest_priorities_until_the_rest_fits():
    obstacle_map, users = scene(seed=3, n_users=8)
    full = plan_mission(obstacle_map, users, config(seed=1)).plan
    t_max = 0.6 * full.mission_time_s
    cfg = config(seed=1)
    cfg = dataclasses.replace(cfg, uav=dataclasses.replace(cfg.uav, t_max_s=t_max))
    result = plan_mission(obstacle_map, users, cfg)
    plan = result.plan
    assert result.status == 'energy_limited' and not plan.feasible
    assert plan.mission_time_s <= t_max
    check_plan(plan, obstacle_map.prisms, users)
    served = [u for u in plan.users if u.served]
    dropped = [u for u in plan.users if not u.served]
    assert served and dropped
    assert all(u.reason.startswith('energy') for u in dropped)
    # The dropped ones are the lowest priorities.
    assert max(u.w for u in dropped) <= min(u.w for u in served)


def test_station_above_altitude_is_rejected_before_any_service_area():
    # (Duplicate user ids are refused where users enter: test_users_io, the registry store
    # and the planner node's users input.)
    obstacle_map, users = scene()
    cfg = load_config(None, {'station.z_m': 500.0, 'uav.altitude_m': 100.0})
    seen = []
    with pytest.raises(InvalidInputError, match='not below the flight altitude'):
        plan_mission(obstacle_map, users, cfg, seen.append)
    assert seen == []


def test_ga_method_through_plan_mission_passes_the_checker():
    obstacle_map, users = scene(seed=3, n_users=6)
    cfg = load_config(None, {'planner.method': 'ga', 'planner.ga.population': 40,
                             'planner.ga.generations': 40, 'service_area.grid_spacing_m': 10.0,
                             'planner.seed': 2})
    result = plan_mission(obstacle_map, users, cfg)
    assert result.success and result.plan.method == 'ga'
    check_plan(result.plan, obstacle_map.prisms, users)
    assert result.plan.feasible and all(u.served for u in result.plan.users)


def test_alg5_with_the_paper_milp_equals_alg5_with_the_exact_dp():
    obstacle_map, users = scene(seed=4, n_users=5)
    plans = {}
    for solver in ('dp', 'milp_flow', 'milp_bigm'):
        cfg = config(method='alg5', order_solver=solver, iterations=4, seed=6)
        plans[solver] = plan_mission(obstacle_map, users, cfg).plan
        check_plan(plans[solver], obstacle_map.prisms, users)
        assert not any(u.en_route for u in plans[solver].users)   # Alg. 5 excludes no one
    for solver in ('milp_flow', 'milp_bigm'):
        assert plans[solver].objective == pytest.approx(plans['dp'].objective, rel=1e-6)


def test_default_method_through_plan_mission_passes_the_checker_and_beats_alg6():
    obstacle_map, users = scene(seed=5, n_users=8)
    default = plan_mission(obstacle_map, users, config(method='default', iterations=20)).plan
    alg6 = plan_mission(obstacle_map, users, config(method='alg6', iterations=40)).plan
    assert default.method == 'default'
    check_plan(default, obstacle_map.prisms, users)
    assert default.feasible and all(u.served for u in default.users)
    assert default.objective <= alg6.objective
