"""
Planning among the buildings under the ceiling: the two unsafe reproductions, now refused.

Reproduction 1 (Abu Dhabi extract, 14 users of ``uav-planner scenario --seed 3``): flown at
120 m in straight lines, a plan crossed the 381 m tower. Reproduction 2 (the synthetic
downtown, towers up to 250 m, 15 users): legs through several towers. Each is rebuilt the
way the planner used to plan (service areas without the clearance, straight legs) and must
be refused by the independent check, by the command line's ``export`` and ``upload`` (exit 2
naming the leg and the obstacle); the planner itself now serves every user there with every
leg clear.
"""

import dataclasses

from city_data import ABU_DHABI_MISSING, abu_dhabi_path
import numpy as np
import pytest

from uav_priority_planner import cli
from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.errors import ConfigError, InvalidInputError, UnsafePlanError
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.maps import load_map
from uav_priority_planner.core.optimize.problem import Problem
from uav_priority_planner.core.optimize.solve import solve
from uav_priority_planner.core.optimize.travel import StraightLineTravel
from uav_priority_planner.core.planning import build_plan, plan_mission, vehicle_of
from uav_priority_planner.core.safety import check_plan, require_safe, SafetyLimits
from uav_priority_planner.core.scenario import random_users, roof_station_xy
from uav_priority_planner.core.service_area import service_area_grid
from uav_priority_planner.core.synthetic import synthetic_downtown

ABU_DHABI = abu_dhabi_path()
#: Each plan's optimizer bound [s]: enough for these sizes, short for the suite.
TIME_LIMIT_S = 6.0
#: Algorithm 6 iterations of the straight-leg reproductions (deterministic, a few seconds).
STRAIGHT_ITERATIONS = 50


def _config(obstacle_map, seed):
    sx, sy = roof_station_xy(obstacle_map)
    return load_config(None, {'station.x_m': sx, 'station.y_m': sy, 'planner.seed': seed,
                              'planner.time_limit_s': TIME_LIMIT_S})


def straight_plan(obstacle_map, users, config):
    """
    Plan the way the planner did before the ceiling: no clearance, straight legs.

    Algorithm 6 with a fixed iteration count and no binding time limit, so that the plan
    (and so which legs cross a tower) is the same on a loaded machine: the anytime default
    under a time limit found a plan whose legs all missed the tower on one run of the CI.
    Line of sight against the cuboid cover, as it was then (with the exact prisms the
    service points move, and on Abu Dhabi the straight legs happen to miss the tower).
    """
    config = dataclasses.replace(config, planner=dataclasses.replace(
        config.planner, method='alg6', iterations=STRAIGHT_ITERATIONS, time_limit_s=600.0))
    vehicle = vehicle_of(config, obstacle_map)
    los = LosIndex(obstacle_map.cuboids)
    areas = [service_area_grid(u, config.link, vehicle.altitude_m,
                               config.service_area.grid_spacing_m, los) for u in users]
    servable = [a for a in areas if not a.empty]
    problem = Problem(servable, vehicle, config.planner.iw, los, (),
                      StraightLineTravel(vehicle.speed_mps))
    result = solve(problem, config.planner)
    return build_plan(obstacle_map, areas, problem, result, config)


@pytest.fixture(scope='module')
def abu_dhabi():
    if ABU_DHABI is None:
        pytest.skip(ABU_DHABI_MISSING)
    obstacle_map = load_map(ABU_DHABI, load_config().buildings)
    return obstacle_map, random_users(obstacle_map, 14, 3), _config(obstacle_map, 3)


@pytest.fixture(scope='module')
def downtown():
    obstacle_map = synthetic_downtown()
    return obstacle_map, random_users(obstacle_map, 15, 2), _config(obstacle_map, 2)


def _reproduction_is_refused(scene, tmp_path, map_arg):
    obstacle_map, users, config = scene
    plan = straight_plan(obstacle_map, users, config)
    assert plan.altitude_m == 120.0 and plan.feasible
    limits = SafetyLimits.of(config.uav)
    report = check_plan(plan, obstacle_map.cuboids, limits)
    assert not report.safe
    tops = dict(zip(obstacle_map.cuboids.building_ids, obstacle_map.cuboids.top_m))
    assert all(v.kind == 'obstacle' and tops[v.obstacle] > 115.0 for v in report.violations)
    with pytest.raises(UnsafePlanError, match=r'^unsafe: leg \d+ \(waypoint'):
        require_safe(plan, obstacle_map, limits)
    if map_arg is None:
        return report
    path = tmp_path / 'plan.json'
    plan.write_json(path)
    first = report.violations[0]
    for argv in (['export', '--plan', str(path), '--format', 'plan', '--profile', 'px4',
                  '--out', str(tmp_path / 'mission.plan')],
                 ['upload', '--plan', str(path), '--url', 'udpout:127.0.0.1:9',
                  '--profile', 'px4', '--timeout-s', '1']):
        assert cli.main(argv + ['--map', map_arg]) == 2
    assert not (tmp_path / 'mission.plan').exists()
    return first


@pytest.mark.skipif(ABU_DHABI is None, reason=ABU_DHABI_MISSING)
def test_abu_dhabi_straight_legs_at_120_m_are_refused(abu_dhabi, tmp_path, capsys):
    first = _reproduction_is_refused(abu_dhabi, tmp_path, str(ABU_DHABI))
    err = capsys.readouterr().err
    assert f'leg {first.leg} ' in err and first.obstacle in err


@pytest.mark.skipif(ABU_DHABI is None, reason=ABU_DHABI_MISSING)
def test_abu_dhabi_every_user_is_served_at_the_ceiling_with_every_leg_clear(abu_dhabi):
    obstacle_map, users, config = abu_dhabi
    result = plan_mission(obstacle_map, users, config)
    plan = result.plan
    assert plan is not None, result.message
    assert len(plan.served_users()) == 14 and plan.feasible
    assert plan.altitude_m == 120.0
    assert max(w.z_m for w in plan.waypoints) <= 120.0
    report = check_plan(plan, obstacle_map.cuboids, SafetyLimits.of(config.uav))
    assert report.safe and report.closest_m >= config.uav.clearance_m - 1e-6
    assert plan.stats['levels_m'] == [120.0]
    assert plan.stats['closest_clearance_m'] == pytest.approx(report.closest_m)


def test_downtown_straight_legs_at_120_m_are_refused(downtown, tmp_path):
    report = _reproduction_is_refused(downtown, tmp_path, None)
    assert len({v.leg for v in report.violations}) >= 2


def test_downtown_is_planned_among_the_towers(downtown):
    obstacle_map, users, config = downtown
    result = plan_mission(obstacle_map, users, config)
    plan = result.plan
    assert plan is not None, result.message
    report = check_plan(plan, obstacle_map.cuboids, SafetyLimits.of(config.uav))
    assert report.safe
    assert plan.stats['transit_corners'] > 0
    served = plan.served_users()
    assert len(served) >= 12
    # Users not served have a reason, none of them "unsafe".
    assert all(u.reason for u in plan.users if not u.served)


def test_lower_service_altitude_climbs_over_low_blocks(downtown):
    obstacle_map, users, config = downtown
    config = dataclasses.replace(config, uav=dataclasses.replace(config.uav, altitude_m=80.0))
    result = plan_mission(obstacle_map, users[:6], config)
    plan = result.plan
    assert plan is not None, result.message
    assert plan.stats['levels_m'] == [80.0, 100.0, 120.0]
    assert check_plan(plan, obstacle_map.cuboids, SafetyLimits.of(config.uav)).safe
    z = np.array([w.z_m for w in plan.waypoints[1:-1]])
    assert set(np.unique(z)) <= {80.0, 100.0, 120.0}


def test_an_altitude_above_the_ceiling_is_an_error(tmp_path, capsys):
    with pytest.raises(ConfigError, match='above the ceiling'):
        load_config(None, {'uav.altitude_m': 391.0})
    users = tmp_path / 'users.csv'
    users.write_text('id,x_m,y_m,z_m,w\na,10,10,0,0.5\n')
    code = cli.main(['plan', '--users', str(users), '--altitude-m', '391',
                     '--out', str(tmp_path / 'p.json')])
    assert code == 2
    assert 'above the ceiling' in capsys.readouterr().err
    assert not (tmp_path / 'p.json').exists()
    # The paper's rule over a map taller than the ceiling is an error too, naming the rule.
    tall = synthetic_downtown()
    config = load_config(None, {'uav.altitude_rule': 'above_roofs'})
    with pytest.raises(InvalidInputError, match='above_roofs'):
        vehicle_of(config, tall)
