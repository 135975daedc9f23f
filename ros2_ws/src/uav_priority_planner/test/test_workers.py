"""
uav_priority_planner.workers: the spec, the batching, and Ray runs equal to in-process runs.

The Ray tests share one local Ray (2 CPUs, loopback only) started once for this module, and
skip when Ray is not importable. Each compares a Ray ``map`` with the plain loop on the same
inputs: a seeded numpy function, the exact service regions of Helsinki users (polygons equal
as WKB), the numba line-of-sight kernel; and an exception in a task comes back as itself.
"""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
import shapely

from uav_priority_planner.core.config import (BuildingsConfig, LinkConfig, load_config,
                                              parse_workers)
from uav_priority_planner.core.errors import ConfigError, InvalidInputError
from uav_priority_planner.core.fleet_plan import plan_fleet
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.link import d_max_m
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.planning import plan_mission, resolve_altitude
from uav_priority_planner.core.regions import service_region
from uav_priority_planner.core.scenario import random_users
from uav_priority_planner.workers import batch_size_for, split, Workers

PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RAY_MISSING = 'ray is not importable (requirements.lock pins it): the Ray tests need it'


@pytest.mark.parametrize('spec, expected', [
    (0, ('inline', None, None)), ('0', ('inline', None, None)),
    ('local', ('local', None, None)), ('local:3', ('local', 3, None)),
    ('auto', ('auto', None, 'auto')),
    ('ray://head.example:10001', ('client', None, 'ray://head.example:10001')),
    ('ray://127.0.0.1:10001', ('client', None, 'ray://127.0.0.1:10001')),
])
def test_parse_workers_accepts(spec, expected):
    assert parse_workers(spec) == expected


@pytest.mark.parametrize('spec', [
    1, 2, -1, True, False, None, 1.5, '', 'locl', 'local:0', 'local:-2', 'local:x',
    'ray://head', 'ray://:10001', 'ray://head:0', 'ray://head:70000', 'http://head:10001',
    'head:6379', [0]])
def test_parse_workers_refuses_naming_the_value(spec):
    with pytest.raises(ConfigError) as info:
        Workers.of(spec)
    message = str(info.value)
    assert message.startswith('planner.workers: ') and repr(spec) in message, message
    assert "'local:N'" in message


def test_split_by_size_and_count():
    items = list(range(10))
    assert split(items, size=4) == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert split(items, count=3) == [[0, 1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert split(items, count=20) == [[i] for i in items]
    assert split([], size=3) == [] and split([], count=3) == []
    for size in range(1, 12):
        assert sum(split(items, size=size), []) == items
    for bad in ({}, {'size': 2, 'count': 2}, {'size': 0}, {'count': 0}):
        with pytest.raises(ValueError):
            split(items, **bad)


def test_batch_size_for_reaches_the_task_time():
    assert batch_size_for(0.004) == 25
    assert batch_size_for(0.004, task_seconds=0.2) == 50
    assert batch_size_for(0.5) == 1
    assert batch_size_for(0.0) == batch_size_for(-1.0) == 1_000_000


def _noisy(seed, scale):
    """Return three seeded normal numbers times ``scale`` (a pure numpy task)."""
    return np.random.default_rng(seed).normal(size=3) * scale


def test_in_process_map_is_a_loop_and_imports_no_ray():
    with Workers.of(0) as workers:
        assert not workers.uses_ray and workers.workers == 0
        got = workers.map(_noisy, range(5), 2.0, batch_size=2)
    assert all(np.array_equal(a, _noisy(i, 2.0)) for i, a in enumerate(got))
    code = ('import sys; from uav_priority_planner.workers import Workers; '
            'w = Workers.of(0); assert w.map(abs, [-1, 2]) == [1, 2]; '
            "print('ray' in sys.modules)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [PACKAGE_ROOT, *filter(None, [os.environ.get('PYTHONPATH')])]))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=env, timeout=120, check=True).stdout
    assert out.strip() == 'False'


@pytest.fixture(scope='module')
def ray_workers():
    """Start one local Ray (2 CPUs, loopback) for the module; shut it down after."""
    pytest.importorskip('ray', reason=RAY_MISSING)
    workers = Workers.of('local:2')
    yield workers
    workers.close()


@pytest.fixture(scope='module')
def helsinki():
    """Return the embedded Helsinki map and the planner's default service altitude."""
    obstacle_map = load_map(default_map_path(), BuildingsConfig())
    return obstacle_map, resolve_altitude(load_config(), obstacle_map)


def _tcp_listeners(pids):
    """Return the local (address, port) of the listening TCP sockets of the given pids."""
    inodes = set()
    for pid in pids:
        try:
            for fd in os.listdir(f'/proc/{pid}/fd'):
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
                if target.startswith('socket:['):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = []
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table, encoding='ascii') as fh:
            for line in fh.readlines()[1:]:
                fields = line.split()
                if fields[3] == '0A' and fields[9] in inodes:
                    address, port = fields[1].split(':')
                    found.append((address, int(port, 16)))
    return found


def _descendants(root):
    """Return the pids of ``root`` and of all its descendants."""
    parents = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat', encoding='ascii') as fh:
                    parents[int(entry)] = int(fh.read().rsplit(')', 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    tree, todo = {root}, [root]
    while todo:
        pid = todo.pop()
        children = [child for child, parent in parents.items() if parent == pid]
        tree.update(children)
        todo.extend(children)
    return tree


#: /proc/net/tcp{,6} spellings of 127.0.0.1 (IPv4, and IPv4-mapped IPv6) and of ::1.
LOOPBACK_HEX = {'0100007F', '0000000000000000FFFF00000100007F',
                '00000000000000000000000001000000'}


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='reads /proc (Linux)')
def test_local_ray_listens_on_loopback_only(ray_workers):
    import ray
    assert ray_workers.uses_ray and ray_workers.workers == 2
    assert {node['NodeManagerAddress'] for node in ray.nodes()} == {'127.0.0.1'}
    listeners = _tcp_listeners(_descendants(os.getpid()))
    ports = {node['NodeManagerPort'] for node in ray.nodes()}
    assert ports <= {port for _, port in listeners}, (ports, listeners)
    wide = [(address, port) for address, port in listeners if address not in LOOPBACK_HEX]
    assert not wide, f'Ray sockets listening beyond the loopback interface: {wide}'


def test_ray_map_equals_the_loop_numpy(ray_workers):
    expected = [_noisy(seed, 0.5) for seed in range(40)]
    for options in ({'batch_size': 7}, {'batches': 3}, {}):
        got = ray_workers.map(_noisy, range(40), 0.5, **options)
        assert len(got) == len(expected)
        assert all(a.dtype == b.dtype and np.array_equal(a, b) for a, b in zip(got, expected))
    assert ray_workers.map(_noisy, [], 1.0) == []


def _region(item, altitude_m, prisms):
    """Return the exact service region of one (user, d_max) pair."""
    user, d_max = item
    return service_region(user, d_max, altitude_m, prisms)


def test_ray_map_equals_the_loop_service_regions(ray_workers, helsinki):
    obstacle_map, altitude = helsinki
    link = LinkConfig()
    users = random_users(obstacle_map, 120, seed=7)
    items = [(user, float(d_max_m(user.w, link))) for user in users]
    expected = [_region(item, altitude, obstacle_map.prisms) for item in items]
    got = ray_workers.map(_region, items, altitude, obstacle_map.prisms, batches=4)
    assert [r.user_id for r in got] == [u.user_id for u in users]
    assert sum(not r.empty for r in expected) > 60, 'too few non-empty regions to compare'
    for a, b in zip(got, expected):
        assert (a.user_id, a.altitude_m, a.d_max_m, a.radius_m, a.reason) == (
            b.user_id, b.altitude_m, b.d_max_m, b.radius_m, b.reason)
        assert shapely.to_wkb(a.polygon) == shapely.to_wkb(b.polygon), a.user_id


def _blocked(segments, prisms):
    """Return the numba kernel's line-of-sight answer for one batch of segments."""
    a, b = segments
    return LosIndex(prisms).blocked(a, b)


def test_ray_map_runs_numba_kernels(ray_workers, helsinki):
    obstacle_map, altitude = helsinki
    rng = np.random.default_rng(3)
    xmin, ymin, xmax, ymax = obstacle_map.bounds_xy_m()
    batches = []
    for _ in range(4):
        a = np.column_stack([rng.uniform(xmin, xmax, 500), rng.uniform(ymin, ymax, 500),
                             np.full(500, 1.5)])
        b = np.column_stack([rng.uniform(xmin, xmax, 500), rng.uniform(ymin, ymax, 500),
                             np.full(500, altitude)])
        batches.append((a, b))
    expected = [_blocked(batch, obstacle_map.prisms) for batch in batches]
    got = ray_workers.map(_blocked, batches, obstacle_map.prisms, batch_size=1)
    assert 0 < sum(int(e.sum()) for e in expected) < 2000
    assert all(np.array_equal(g, e) for g, e in zip(got, expected))


def _fails_at_five(x):
    """Return x, but fail like the core does on item 5."""
    if x == 5:
        raise InvalidInputError(f'item {x} is out of range')
    return x


def test_ray_task_error_is_raised_as_itself(ray_workers):
    with pytest.raises(InvalidInputError, match='^item 5 is out of range$'):
        ray_workers.map(_fails_at_five, range(10), batches=2)
    with pytest.raises(InvalidInputError, match='d_max_m'):
        ray_workers.map(service_region, [None], -1.0, 50.0, None, batch_size=1)
    assert ray_workers.map(_fails_at_five, range(5), batch_size=2) == list(range(5))


def test_a_running_ray_is_joined_and_left_running(ray_workers):
    import ray
    with Workers.of('local') as joined:
        assert joined.uses_ray and joined.workers == 2
        assert joined.map(abs, [-3, 4], batch_size=1) == [3, 4]
    assert ray.is_initialized()


def _without_timings(plan_dict):
    """Return a plan's JSON object without the run's timings (they differ run to run)."""
    stats = {k: v for k, v in plan_dict['stats'].items()
             if k not in ('optimizer_s', 'time_to_best_s', 'total_s')}
    return {**plan_dict, 'stats': stats}


@pytest.mark.parametrize('fleet', [False, True])
def test_a_plan_with_ray_workers_is_the_in_process_plan(ray_workers, helsinki, fleet):
    # The service areas computed in Ray tasks (planner.workers), the rest as always: the
    # same plan, bit for bit, for the same seed (no time limit binds).
    obstacle_map, _ = helsinki
    users = random_users(obstacle_map, 8, 11)
    overrides = {'planner.seed': 11, 'planner.iterations': 2, 'planner.time_limit_s': 600.0}
    config = load_config(None, overrides)
    if fleet:
        # Two runs of the fleet optimizer (planner.fleet_runs): Ray tasks of their own.
        config = load_config(None, {**overrides, 'planner.fleet_runs': 2})
        config = dataclasses.replace(config, uavs=(
            {'name': 'a'}, {'name': 'b', 'station': {'x_m': -150.0, 'y_m': 100.0}}))
        here = plan_fleet(obstacle_map, users, config)
        there = plan_fleet(obstacle_map, users, config, workers=ray_workers)
        assert here.plan is not None and here.status == there.status == 'completed'
        assert here.plan.stats['runs'] == 2
        assert here.plan.stats['best_seed'] == there.plan.stats['best_seed']
        a, b = here.plan.to_json_dict(), there.plan.to_json_dict()
        for d in (a, b):
            d['stats'] = {}
            for v in d['vehicles']:
                if v['plan'] is not None:
                    v['plan'] = _without_timings(v['plan'])
        assert a == b
    else:
        here = plan_mission(obstacle_map, users, config)
        there = plan_mission(obstacle_map, users, config, workers=ray_workers)
        assert here.plan is not None and here.status == there.status == 'completed'
        assert (_without_timings(here.plan.to_json_dict())
                == _without_timings(there.plan.to_json_dict()))
        assert ([np.asarray(a.points_xyz_m).tobytes() for a in here.areas]
                == [np.asarray(a.points_xyz_m).tobytes() for a in there.areas])
