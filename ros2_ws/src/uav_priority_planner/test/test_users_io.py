"""Users files: CSV and JSON, lat/lon or x/y, and clear errors naming file and row."""

import json

import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import geodetic_to_enu, GeodeticOrigin
from uav_priority_planner.core.users_io import read_users, write_users_csv

ORIGIN = GeodeticOrigin(60.17, 24.94, 0.0)


def test_csv_with_lat_lon_and_x_y(tmp_path):
    f = tmp_path / 'users.csv'
    f.write_text('id,lat,lon,x_m,y_m,z_m,w\na,60.171,24.941,,,,0.5\nb,,,10,-20,1.5,1\n')
    a, b = read_users(f, ORIGIN)
    x, y, _ = geodetic_to_enu(60.171, 24.941, 0.0, ORIGIN)
    assert (a.user_id, a.z_m, a.w) == ('a', 0.0, 0.5)
    assert np.allclose([a.x_m, a.y_m], [x, y])
    assert (b.x_m, b.y_m, b.z_m, b.w) == (10.0, -20.0, 1.5, 1.0)


def test_json_round_trip_through_csv(tmp_path):
    f = tmp_path / 'users.json'
    f.write_text(json.dumps({'users': [{'id': 'p', 'x_m': 1, 'y_m': 2, 'w': 0.25}]}))
    users = read_users(f, ORIGIN)
    out = tmp_path / 'again.csv'
    write_users_csv(out, users, ORIGIN)
    assert read_users(out, ORIGIN) == users


@pytest.mark.parametrize('rows,match', [
    ('a,nan,2,1\n', 'row 1: user a: x_m must be finite'),
    ('a,1,2,nan\n', 'row 1: user a: w must be finite'),
    ('a,1,2,1.5\n', r'row 1: user a: priority w must be in \(0, 1\]'),
    ('a,1,2,0\n', r'row 1: user a: priority w must be in \(0, 1\]'),
    (',1,2,0.5\n', 'row 1: missing id'),
    ('a,1,2,0.5\na,3,4,0.5\n', "row 2: duplicate id 'a'"),
    ('a,x,2,0.5\n', 'row 1: x_m must be a number'),
])
def test_bad_rows_are_named(tmp_path, rows, match):
    f = tmp_path / 'u.csv'
    f.write_text('id,x_m,y_m,w\n' + rows)
    with pytest.raises(InvalidInputError, match=f'u.csv, {match}'):
        read_users(f, ORIGIN)


def test_unreadable_and_empty_files(tmp_path):
    with pytest.raises(InvalidInputError, match='missing.csv: cannot read'):
        read_users(tmp_path / 'missing.csv', ORIGIN)
    f = tmp_path / 'e.csv'
    f.write_text('id,x_m,y_m,w\n')
    with pytest.raises(InvalidInputError, match='no users'):
        read_users(f, ORIGIN)
