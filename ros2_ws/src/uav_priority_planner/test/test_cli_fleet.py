"""A fleet end to end without ROS: plan three vehicles, upload each route to its own vehicle."""

import json

import pytest
from uav_priority_planner.cli import main as cli_main
from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.fleet_plan import FleetPlan
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.link import d_max_m
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.mission import mission_items_from_plan
from uav_priority_planner.core.safety import check_plan, SafetyLimits
from uav_priority_planner.core.service_area import valid_service_points
from uav_priority_planner.core.users import GroundUser
from uav_priority_planner.mavlink.sim_vehicle import VehicleProcess
import yaml


@pytest.fixture(scope='module')
def fleet_files(tmp_path_factory):
    """Return (dir, config path, users path): six users, three vehicles, the second faster."""
    work = tmp_path_factory.mktemp('fleet')
    assert cli_main(['scenario', '--n-users', '6', '--seed', '4', '--users-out',
                     str(work / 'users.csv'), '--config-out', str(work / 'scenario.yaml')]) == 0
    data = yaml.safe_load((work / 'scenario.yaml').read_text())
    data['uavs'] = [
        {'name': 'alpha', 'station': data['station'], 'sysid': 1},
        {'name': 'bravo', 'station': {'x_m': -250.0, 'y_m': 150.0}, 'speed_mps': 8.0,
         'sysid': 2},
        {'name': 'charlie', 'station': {'x_m': 250.0, 'y_m': -150.0}, 't_max_s': 900.0,
         'sysid': 3}]
    data['planner'] = {'seed': 4, 'time_limit_s': 20.0, 'iterations': 2}
    config = work / 'fleet.yaml'
    config.write_text(yaml.safe_dump(data))
    return work, config, work / 'users.csv'


@pytest.fixture(scope='module')
def fleet_plan(fleet_files):
    """Return (path, FleetPlan) of the planned fleet."""
    work, config, users = fleet_files
    path = work / 'fleet_plan.json'
    assert cli_main(['plan', '--config', str(config), '--users', str(users), '--out',
                     str(path)]) == 0
    return path, FleetPlan.from_json_dict(json.loads(path.read_text()))


def test_every_user_is_served_once_within_each_vehicles_limits(fleet_files, fleet_plan):
    _, config_path, _ = fleet_files
    _, fleet = fleet_plan
    config = load_config(config_path)
    m = load_map(default_map_path(), config.buildings, fleet.vehicles[0].plan.origin)
    los = LosIndex(m.prisms)
    assert [v.name for v in fleet.vehicles] == ['alpha', 'bravo', 'charlie']
    assert [v.sysid for v in fleet.vehicles] == [1, 2, 3]
    served = []
    total = 0.0
    for spec, v in zip(config.vehicles(), fleet.vehicles):
        if v.plan is None:
            continue
        # Each route: its own speed and T_max, the independent clearance check, and every
        # service point sees its user within d_max (Algorithm 2, from scratch).
        assert v.plan.speed_mps == spec.uav.speed_mps and v.plan.t_max_s == spec.uav.t_max_s
        assert v.plan.mission_time_s <= spec.uav.t_max_s
        assert check_plan(v.plan, m.cuboids, SafetyLimits.of(spec.uav)).safe
        for u in v.plan.served_users():
            assert valid_service_points([u.service_xyz_m], _ground(u),
                                        float(d_max_m(u.w, config.link)), los)[0]
            served.append(u.user_id)
            total += u.w ** v.plan.iw * u.t_s
    assert sorted(served) == [f'u{i:02d}' for i in range(1, 7)]
    assert fleet.unserved == () and fleet.feasible
    assert fleet.objective == pytest.approx(total, rel=1e-9)


def _ground(planned):
    """Return the ground user of a planned user."""
    return GroundUser(planned.user_id, *planned.position_m, planned.w)


def test_each_route_goes_to_its_own_vehicle(tmp_path, fleet_files, fleet_plan, capsys):
    _, config, _ = fleet_files
    path, fleet = fleet_plan
    flying = [v for v in fleet.vehicles if v.plan is not None]
    assert len(flying) >= 2
    sims = [VehicleProcess(tmp_path / f'{v.name}.json', duration_s=60.0, missions=0,
                           sysid=v.sysid) for v in flying]
    try:
        urls = [f'--url={v.name}={sim.url}' for v, sim in zip(flying, sims)]
        code = cli_main(['upload', '--plan', str(path), '--config', str(config),
                         '--profile', 'px4', '--timeout-s', '30'] + urls)
        out = capsys.readouterr().out
        assert code == 0, out
        for v, sim in zip(flying, sims):
            assert f'{v.name} (system {v.sysid}) px4' in out
            assert sim.holds(mission_items_from_plan(v.plan, 2.0, profile='px4'))
        # A vehicle that answers with another system id is not taken for this one.
        wrong = flying[0]
        code = cli_main(['upload', '--plan', str(path), '--config', str(config), '--profile',
                         'px4', '--timeout-s', '4', '--vehicle', flying[1].name,
                         f'--url={flying[1].name}={sims[0].url}'])
        err = capsys.readouterr().err
        assert code == 1
        assert (f'{flying[1].name} (system {flying[1].sysid}) failed (no_vehicle): no '
                f'heartbeat of system {flying[1].sysid}') in err
        assert sims[0].holds(mission_items_from_plan(wrong.plan, 2.0, profile='px4'))
    finally:
        for sim in sims:
            sim.stop()


def test_a_fleet_plan_names_what_is_missing(fleet_files, fleet_plan, capsys):
    _, config, _ = fleet_files
    path, fleet = fleet_plan
    code = cli_main(['export', '--plan', str(path), '--format', 'plan', '--profile', 'px4',
                     '--out', 'unused.plan'])
    assert code == 2
    err = capsys.readouterr().err
    assert 'is a fleet plan (alpha, bravo, charlie): give --vehicle NAME' in err
    code = cli_main(['upload', '--plan', str(path), '--profile', 'px4'])
    assert code == 2
    assert 'no MAVLink URL: give --url' in capsys.readouterr().err
    code = cli_main(['upload', '--plan', str(path), '--profile', 'px4', '--url', 'x=udp:1'])
    assert code == 2
    assert "--url 'x=udp:1': a fleet plan takes --url NAME=URL" in capsys.readouterr().err
    code = cli_main(['export', '--plan', str(path), '--vehicle', 'delta', '--format', 'plan',
                     '--profile', 'px4', '--out', 'unused.plan'])
    assert code == 2
    assert "no vehicle 'delta' (vehicles: alpha, bravo, charlie)" in capsys.readouterr().err
