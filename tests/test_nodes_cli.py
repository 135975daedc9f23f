"""Executables as a user runs them: map_server on bad input, bringup, uav-planner."""

import json
import os
import shutil
import signal
import subprocess

import pytest
import rclpy
from rclpy.context import Context
import shapely

from uav_priority_planner.core.config import BuildingsConfig
from uav_priority_planner.core.frames import enu_to_geodetic, GeodeticOrigin
from uav_priority_planner.core.maps import load_map
from uav_priority_planner.core.users import GroundUser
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


def _square_building_geojson(path, origin, half_m=10.0, height_m=20.0):
    """Write a GeoJSON with one square building centred on ``origin`` (lat, lon)."""
    o = GeodeticOrigin(*origin, 0.0)
    xs = [-half_m, half_m, half_m, -half_m, -half_m]
    ys = [-half_m, -half_m, half_m, half_m, -half_m]
    lat, lon, _ = enu_to_geodetic(xs, ys, [0.0] * 5, o)
    ring = [[float(a), float(b)] for a, b in zip(lon, lat)]
    path.write_text(json.dumps({'type': 'FeatureCollection', 'features': [{
        'type': 'Feature', 'properties': {'building': 'yes', 'height': str(height_m)},
        'geometry': {'type': 'Polygon', 'coordinates': [ring]}}]}))


def test_los_command_by_hand_with_a_given_origin(tmp_path):
    origin = (25.3, 51.5)
    _square_building_geojson(tmp_path / 'one.geojson', origin)
    seg = tmp_path / 'seg.csv'
    seg.write_text('x0,y0,z0,x1,y1,z1\n'
                   '-30,0,5,30,0,5\n'       # through the building
                   '-30,0,25,30,0,25\n'     # over its 20 m roof
                   '-30,15,5,30,15,5\n'     # beside it
                   '0,0,20,0,0,60\n')       # up from a point on the roof: touching, blocked
    out = tmp_path / 'los.csv'
    proc = subprocess.run([_exe('uav-planner'), 'los', '--map', str(tmp_path / 'one.geojson'),
                           '--segments', str(seg), '--out', str(out), '--origin', '25.3,51.5'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = out.read_text().splitlines()
    assert lines[0].startswith('# map frame ENU [m], origin lat_deg=25.3 lon_deg=51.5')
    assert [int(r.split(',')[-1]) for r in lines[2:]] == [1, 0, 0, 1]
    assert 'origin 25.3000000, 51.5000000' in proc.stderr


def test_los_command_names_a_bad_row(tmp_path):
    _square_building_geojson(tmp_path / 'one.geojson', (25.3, 51.5))
    seg = tmp_path / 'seg.csv'
    seg.write_text('0,0,0,1,1\n')
    proc = subprocess.run([_exe('uav-planner'), 'los', '--map', str(tmp_path / 'one.geojson'),
                           '--segments', str(seg), '--out', str(tmp_path / 'o.csv')],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert 'seg.csv, row 1: expected 6 numbers' in proc.stderr


def test_regions_command_writes_wgs84_regions_by_hand(tmp_path):
    origin = GeodeticOrigin(25.3, 51.5, 0.0)
    _square_building_geojson(tmp_path / 'one.geojson', (25.3, 51.5))
    users = tmp_path / 'users.csv'
    users.write_text('id,x_m,y_m,w\nu1,-30,0,0.5\ninside,0,0,0.5\n')
    out = tmp_path / 'regions.geojson'
    proc = subprocess.run([_exe('uav-planner'), 'regions', '--map', str(tmp_path / 'one.geojson'),
                           '--users', str(users), '--altitude-m', '60', '--origin', '25.3,51.5',
                           '--out', str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data['origin'] == origin.to_dict() and data['altitude_m'] == 60.0
    u1, inside = data['features']
    assert u1['properties']['id'] == 'u1' and u1['properties']['reason'] is None
    region = shapely.geometry.shape(u1['geometry'])

    def lonlat(x, y):
        lat, lon, _ = enu_to_geodetic(x, y, 0.0, origin)
        return shapely.Point(float(lon), float(lat))

    # User at (-30, 0) on the ground, 20 m tall box [-10, 10]^2, UAV at 60 m: the segment to
    # X is at or below 20 m over its first third, so X = (40, 0) is shadowed (the third ends
    # at x = -6.7, inside the box) and X = (-30, 0), straight above the user, is served.
    assert region.contains(lonlat(-30.0, 0.0))
    assert not region.contains(lonlat(40.0, 0.0))
    assert region.contains(lonlat(-30.0, 100.0))
    assert inside['geometry'] is None and 'inside obstacle' in inside['properties']['reason']


def test_simplify_command_writes_a_loadable_cuboid_map(tmp_path):
    _square_building_geojson(tmp_path / 'one.geojson', (25.3, 51.5))
    out = tmp_path / 'one.cuboids.json'
    proc = subprocess.run([_exe('uav-planner'), 'simplify', '--map', str(tmp_path / 'one.geojson'),
                           '--height-tolerance-m', '5', '--out', str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'cuboids: 1 -> 1' in proc.stdout and 'added 0 m3' in proc.stdout
    back = load_map(out, BuildingsConfig())
    assert len(back.cuboids) == 1
    assert back.cuboids.top_m[0] == 20.0
    assert abs(back.cuboids.length_m[0] * back.cuboids.width_m[0] - 400.0) < 0.01
