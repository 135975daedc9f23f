"""``uav-planner los`` and ``regions`` in process: exact prisms, the index's answers, the rows."""

import csv
import json

import numpy as np
import pytest
import shapely

from uav_priority_planner import cli
from uav_priority_planner.core.config import BuildingsConfig
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.maps import default_map_path, load_map


@pytest.fixture(scope='module')
def helsinki():
    return load_map(default_map_path(), BuildingsConfig())


def test_los_command_answers_as_the_exact_index_and_echoes_the_rows(helsinki, tmp_path, capsys):
    rng = np.random.default_rng(5)
    x0, y0, x1, y1 = helsinki.bounds_xy_m()
    n = 20000
    ground = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), np.zeros(n)])
    uav = ground + np.column_stack([rng.uniform(-200, 200, (n, 2)), rng.uniform(20, 120, n)])
    rows = [','.join(repr(float(v)) for v in r) for r in np.hstack([uav, ground])]
    seg = tmp_path / 'seg.csv'
    seg.write_text('# my segments\nx0,y0,z0,x1,y1,z1\n' + '\n'.join(rows) + '\n')
    out = tmp_path / 'out.csv'
    assert cli.main(['los', '--segments', str(seg), '--out', str(out)]) == 0
    with open(out, newline='') as src:
        comment = src.readline()
        back = list(csv.reader(src))
    o = helsinki.origin
    assert comment.startswith(f'# map frame ENU [m], origin lat_deg={o.lat_deg!r} '
                              f'lon_deg={o.lon_deg!r} alt_m={o.alt_m!r}; map ')
    assert back[0] == ['x0', 'y0', 'z0', 'x1', 'y1', 'z1', 'blocked']
    assert [','.join(r[:6]) for r in back[1:]] == rows
    expected = LosIndex(helsinki.prisms).blocked(uav, ground)
    assert [r[6] == '1' for r in back[1:]] == expected.tolist()
    # The exact model, not the cover: some lines of sight the cover would lose are kept.
    assert np.any(LosIndex(helsinki.cuboids).blocked(uav, ground) & ~expected)
    printed = capsys.readouterr()
    assert f'{n} segments, {int(expected.sum())} blocked, against {len(helsinki.prisms)} ' \
           'prisms' in printed.out
    assert 'convex prisms' in printed.err


def test_los_command_reports_a_bad_segments_file_before_a_bad_map(tmp_path, capsys):
    seg = tmp_path / 'seg.csv'
    seg.write_text('1,2,3,4,5,6\n1,2,3\n')
    assert cli.main(['los', '--map', str(tmp_path / 'missing.osm.pbf'), '--segments', str(seg),
                     '--out', str(tmp_path / 'o.csv')]) == 2
    assert 'seg.csv, row 2: expected 6 numbers x0,y0,z0,x1,y1,z1, got 3' in \
        capsys.readouterr().err
    seg.write_text('1,2,3,4,5,6\n')
    assert cli.main(['los', '--map', str(tmp_path / 'missing.osm.pbf'), '--segments', str(seg),
                     '--out', str(tmp_path / 'o.csv')]) == 2
    assert 'missing.osm.pbf: file not found' in capsys.readouterr().err
    assert not (tmp_path / 'o.csv').exists()


def test_regions_command_writes_the_exact_regions(helsinki, tmp_path):
    from uav_priority_planner.core.frames import geodetic_to_enu
    from uav_priority_planner.core.link import d_max_m
    from uav_priority_planner.core.regions import service_region
    from uav_priority_planner.core.scenario import random_users
    from uav_priority_planner.core.config import load_config
    from uav_priority_planner.core.users_io import read_users, write_users_csv
    path = tmp_path / 'users.csv'
    write_users_csv(path, random_users(helsinki, 12, 4), helsinki.origin)
    users = read_users(path, helsinki.origin)        # as the command reads them
    out = tmp_path / 'regions.geojson'
    assert cli.main(['regions', '--users', str(path), '--altitude-m', '40',
                     '--out', str(out)]) == 0
    data = json.loads(out.read_text())
    link = load_config().link
    for user, feature in zip(users, data['features']):
        region = service_region(user, float(d_max_m(user.w, link)), 40.0, helsinki.prisms)
        assert feature['properties']['id'] == user.user_id
        assert feature['properties']['area_m2'] == pytest.approx(region.area_m2, rel=1e-9)
        if region.empty:
            assert feature['geometry'] is None
            continue

        def to_enu(lonlat):
            x, y, _ = geodetic_to_enu(lonlat[:, 1], lonlat[:, 0], 0.0, helsinki.origin)
            return np.column_stack([x, y])

        back = shapely.transform(shapely.geometry.shape(feature['geometry']), to_enu)
        assert back.symmetric_difference(region.polygon).area < 1e-6 * region.area_m2
