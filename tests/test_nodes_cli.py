"""Executables as a user runs them: map_server on bad input, bringup, uav-planner."""

import json
import os
import shutil
import signal
import subprocess

import pytest
import rclpy
from rclpy.context import Context

from uav_priority_planner.core.service_area import GroundUser
from uav_priority_planner.ros.client import PlannerClient


def _exe(name):
    path = shutil.which(name)
    assert path, f'{name} is not on PATH (source scripts/env.sh)'
    return path


def test_map_server_refuses_an_unreadable_map(tmp_path, ros_env):
    bad = tmp_path / 'broken.osm.pbf'
    bad.write_text('this is not a PBF file')
    proc = subprocess.run([_exe('map_server'), '--ros-args', '-p', f'map_file:={bad}'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert str(bad) in proc.stderr


@pytest.fixture(scope='module')
def users_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp('cli')
    subprocess.run([_exe('uav-planner'), 'scenario', '--n-users', '5', '--seed', '2',
                    '--users-out', str(d / 'users.csv'), '--config-out', str(d / 'cfg.yaml')],
                   check=True, capture_output=True, text=True, timeout=120)
    return d


def test_plan_command_writes_the_plan_contract(users_csv):
    d = users_csv
    out = d / 'plan.json'
    proc = subprocess.run([_exe('uav-planner'), 'plan', '--users', str(d / 'users.csv'),
                           '--config', str(d / 'cfg.yaml'), '--iw', '2', '--seed', '1',
                           '--iterations', '20', '--out', str(out), '--figure',
                           str(d / 'plan.png')], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert 'users served: 5/5' in proc.stdout
    plan = json.loads(out.read_text())
    for key in ('origin', 'altitude_m', 'speed_mps', 't_max_s', 'iw', 'station', 'link',
                'waypoints', 'users', 'objective', 'mission_time_s', 'feasible'):
        assert key in plan, key
    assert set(plan['origin']) == {'lat_deg', 'lon_deg', 'alt_m'}
    assert plan['iw'] == 2.0 and plan['seed'] == 1
    wps = plan['waypoints']
    assert wps[0]['serves'] == [] and wps[-1]['serves'] == []
    assert (wps[0]['x_m'], wps[0]['y_m']) == (plan['station']['x_m'], plan['station']['y_m'])
    for u in plan['users']:
        assert set(u) >= {'id', 'w', 'position', 'd_max_m', 'served', 't_s', 'x_m', 'y_m', 'z_m',
                          'reason'}
        assert u['served'] and u['reason'] is None
    assert os.path.getsize(d / 'plan.png') > 10_000


def test_plan_command_names_a_bad_users_file(users_csv, tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('id,x_m,y_m,w\nu1,0,0,7\n')
    proc = subprocess.run([_exe('uav-planner'), 'plan', '--users', str(bad), '--out',
                           str(tmp_path / 'p.json')], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert 'bad.csv, row 1' in proc.stderr and 'priority w' in proc.stderr
    assert not (tmp_path / 'p.json').exists()


def test_bringup_runs_the_graph_and_stops_on_sigint(ros_env):
    proc = subprocess.Popen([_exe('bringup')], env=ros_env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    try:
        client = PlannerClient(context, 'bringup_probe')
        client.wait_for_services(timeout_s=30.0)
        reply = client.register([GroundUser('probe', 1.0, 2.0, 0.0, 0.4)])
        assert reply.accepted == 1
        users = client.wait_for_users(1)
        assert users.users[0].id == 'probe'
        client.destroy()
    finally:
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    assert proc.returncode == 0, out
