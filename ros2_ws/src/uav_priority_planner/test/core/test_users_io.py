"""Users files: CSV and JSON, lat/lon or x/y, and clear errors naming file and row."""

import json

import numpy as np
import pytest

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import geodetic_to_enu, GeodeticOrigin
from uav_priority_planner.core.users import GroundUser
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
    ('a,nan,2,1\n', r'row 1: user a: x_m must be a finite number \[m\], got nan'),
    ('a,1,2,nan\n', r'row 1: user a: priority w must be a finite number in \(0, 1\], got nan'),
    ('a,1,2,1.5\n', r'row 1: user a: priority w must be a finite number in \(0, 1\], got 1.5'),
    ('a,1,2,0\n', r'row 1: user a: priority w must be a finite number in \(0, 1\], got 0.0'),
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


def test_optional_dwell_column_and_key(tmp_path):
    f = tmp_path / 'users.csv'
    f.write_text('id,x_m,y_m,w,dwell_s\na,1,2,0.5,30\nb,3,4,1,\nc,5,6,0.25,0.125\n')
    assert [(u.user_id, u.dwell_s) for u in read_users(f, ORIGIN)] == [
        ('a', 30.0), ('b', 0.0), ('c', 0.125)]
    j = tmp_path / 'users.json'
    j.write_text(json.dumps([{'id': 'p', 'x_m': 1, 'y_m': 2, 'w': 0.5, 'dwell_s': 12.5},
                             {'id': 'q', 'x_m': 1, 'y_m': 2, 'w': 0.5, 'dwell_s': None},
                             {'id': 'r', 'lat': 60.171, 'lon': 24.941, 'w': 0.5,
                              'dwell_s': '4'}]))
    assert [(u.user_id, u.dwell_s) for u in read_users(j, ORIGIN)] == [
        ('p', 12.5), ('q', 0.0), ('r', 4.0)]
    # A file without the column (as written before it existed): instantaneous service.
    old = tmp_path / 'old.csv'
    old.write_text('# map frame ENU [m]\nid,x_m,y_m,z_m,w\na,1.000,2.000,0.000,0.500000\n')
    (a,) = read_users(old, ORIGIN)
    assert (a.x_m, a.y_m, a.z_m, a.w, a.dwell_s) == (1.0, 2.0, 0.0, 0.5, 0.0)


@pytest.mark.parametrize('dwell,match', [
    ('-1', r'row 2: user b: dwell_s must be a finite number >= 0 s, got -1.0'),
    ('-0.001', r'row 2: user b: dwell_s must be a finite number >= 0 s, got -0.001'),
    ('nan', r'row 2: user b: dwell_s must be a finite number >= 0 s, got nan'),
    ('inf', r'row 2: user b: dwell_s must be a finite number >= 0 s, got inf'),
    ('10 s', r"row 2: dwell_s must be a number, got '10 s'"),
])
def test_bad_dwell_is_named_with_file_and_row(tmp_path, dwell, match):
    f = tmp_path / 'u.csv'
    f.write_text(f'id,x_m,y_m,w,dwell_s\na,1,2,0.5,5\nb,1,2,0.5,{dwell}\n')
    with pytest.raises(InvalidInputError, match=f'u.csv, {match}'):
        read_users(f, ORIGIN)


def test_bad_dwell_in_json_is_named(tmp_path):
    f = tmp_path / 'u.json'
    f.write_text(json.dumps({'users': [{'id': 'a', 'x_m': 0, 'y_m': 0, 'w': 1, 'dwell_s': [1]}]}))
    with pytest.raises(InvalidInputError,
                       match=r'u.json, row 1: user a: dwell_s must be a finite number >= 0 s, '
                             r'got \[1\]'):
        read_users(f, ORIGIN)


@pytest.mark.parametrize('row,match', [
    ({'lat': 95, 'lon': 8}, r'row 1: lat must be a finite number in \[-90, 90\] deg, got 95'),
    ({'lat': 60, 'lon': 'east'}, r"row 1: lon must be a number, got 'east'"),
    ({'lat': 60, 'lon': [8]}, r'row 1: lon must be a finite number in \[-180, 180\] deg'),
    ({'x_m': 0, 'y_m': True}, r'row 1: user a: y_m must be a finite number \[m\], got True'),
])
def test_bad_json_positions_are_named(tmp_path, row, match):
    f = tmp_path / 'u.json'
    f.write_text(json.dumps([{'id': 'a', 'w': 0.5, **row}]))
    with pytest.raises(InvalidInputError, match=f'u.json, {match}'):
        read_users(f, ORIGIN)


def test_json_numbers_may_be_quoted_but_not_booleans(tmp_path):
    f = tmp_path / 'u.json'
    f.write_text(json.dumps([{'id': 'a', 'x_m': '1.5', 'y_m': -2, 'w': '0.5'}]))
    assert read_users(f, ORIGIN) == [GroundUser('a', 1.5, -2.0, 0.0, 0.5)]
    f.write_text(json.dumps([{'id': 'a', 'x_m': 0, 'y_m': 0, 'w': True}]))
    with pytest.raises(InvalidInputError, match=r'user a: priority w must be a finite number'):
        read_users(f, ORIGIN)


def test_writer_writes_the_dwell_and_reads_it_back(tmp_path):
    users = [GroundUser('a', 1.0, 2.0, 0.0, 0.5, 30.25), GroundUser('b', -3.0, 4.5, 1.5, 1.0)]
    out = tmp_path / 'w.csv'
    write_users_csv(out, users, ORIGIN)
    lines = out.read_text().splitlines()
    assert lines[1:] == ['id,x_m,y_m,z_m,w,dwell_s', 'a,1.000,2.000,0.000,0.500000,30.250',
                         'b,-3.000,4.500,1.500,1.000000,0.000']
    assert read_users(out, ORIGIN) == users
