"""
Mission files: QGroundControl ``.plan`` and ``QGC WPL 110``, against their documented format.

``data/qgc_plan_doc_example.plan`` is QGroundControl's documentation example, typed from the
"Plan File Format" page of the QGC developer guide (docs/en/qgc-dev-guide/file_formats/
plan.md in the qgroundcontrol repository): the page's top-level "near-minimal" plan with its
``mission`` object (one takeoff SimpleItem, planned home at 47.3977419 N, 8.545594 E,
487.989 m) in place of the empty one, values as on the page.
"""

import json
import math
import pathlib

from hypothesis import given, settings, strategies as st
import pymap3d
import pytest
from sample_plans import clear_map, dwell_plan, dwell_tour_plan, f32, make_plan, tiny_plan
from uav_priority_planner import cli
from uav_priority_planner.core import mission_files
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.mission import (
    home_position, HomePosition, items_to_dicts, mission_items_from_plan, MissionItem)
from uav_priority_planner.core.mission_files import (
    export_mission, from_qgc_plan, from_wpl, read_mission_file, to_qgc_plan, to_wpl)
from uav_priority_planner.core.plan import Plan, plan_summary, Waypoint

DOC_PLAN = pathlib.Path(__file__).resolve().parents[1] / 'data' / 'qgc_plan_doc_example.plan'
# The keys QGroundControl's MissionItem::save writes for a SimpleItem.
ITEM_KEYS = ('autoContinue', 'command', 'doJumpId', 'frame', 'params', 'type')
PROFILES = ('px4', 'ardupilot')


def same_items(a, b) -> bool:
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b))


def plan_dict(profile='px4', **kwargs) -> dict:
    items = mission_items_from_plan(tiny_plan(), profile=profile, **kwargs)
    return to_qgc_plan(items, profile, home_position(tiny_plan()), cruise_speed_mps=15.0,
                       hover_speed_mps=5.0)


def test_constants_are_mavlink_values():
    from pymavlink import mavutil
    m = mavutil.mavlink
    assert mission_files.FIRMWARE_TYPES == {'px4': m.MAV_AUTOPILOT_PX4,
                                            'ardupilot': m.MAV_AUTOPILOT_ARDUPILOTMEGA}
    assert mission_files.FIRMWARE_TYPES == {'px4': 12, 'ardupilot': 3}
    assert mission_files.MAV_TYPE_QUADROTOR == m.MAV_TYPE_QUADROTOR == 2


# --- QGroundControl's documentation example ------------------------------------------------

def test_doc_example_imports():
    got = read_mission_file(DOC_PLAN)
    assert got.profile == 'px4'  # firmwareType 12
    assert got.home == HomePosition(47.3977419, 8.545594, 487.989)
    assert (got.cruise_speed_mps, got.hover_speed_mps) == (15.0, 5.0)
    assert len(got.items) == 1
    item = got.items[0]
    # frame 3 (MAV_FRAME_GLOBAL_RELATIVE_ALT) is MISSION_ITEM_INT's 6; takeoff, min pitch 15,
    # yaw null = NaN, 47.3985099 N 8.5451002 E as degE7, 50 m.
    assert (item.seq, item.frame, item.command, item.current, item.autocontinue) == (
        0, 6, 22, 1, 1)
    assert (item.param1, item.param2, item.param3) == (15.0, 0.0, 0.0)
    assert math.isnan(item.param4)
    assert (item.x, item.y, item.z) == (473985099, 85451002, 50.0)


def test_doc_example_exports_unchanged():
    doc = json.loads(DOC_PLAN.read_text(encoding='utf-8'))
    got = read_mission_file(DOC_PLAN)
    out = json.loads(mission_files.qgc_plan_text(to_qgc_plan(
        got.items, got.profile, got.home, cruise_speed_mps=got.cruise_speed_mps,
        hover_speed_mps=got.hover_speed_mps)))
    # Everything but the items, as the documentation has it.
    assert {k: v for k, v in out.items() if k != 'mission'} == {
        k: v for k, v in doc.items() if k != 'mission'}
    assert {k: v for k, v in out['mission'].items() if k != 'items'} == {
        k: v for k, v in doc['mission'].items() if k != 'items'}
    # The items, key by key as QGC's MissionItem::save writes them (the display keys
    # Altitude, AltitudeMode, AMSLAltAboveTerrain are QGC's own, derived from the frame).
    assert len(out['mission']['items']) == len(doc['mission']['items']) == 1
    for mine, theirs in zip(out['mission']['items'], doc['mission']['items']):
        assert set(mine) == set(ITEM_KEYS)
        assert {k: mine[k] for k in ITEM_KEYS} == {k: theirs[k] for k in ITEM_KEYS}
    # And again: import of the export gives the same items.
    assert same_items(from_qgc_plan(out).items, got.items)


def test_doc_example_is_not_an_ardupilot_file():
    with pytest.raises(InvalidInputError,
                       match=r"firmwareType 12 does not match profile 'ardupilot' "
                             r'\(firmwareType 3\)'):
        read_mission_file(DOC_PLAN, 'ardupilot')


def test_mavlink_doc_wpl_example_imports():
    # mavlink.io "File Formats": its example, fields separated by tabs.
    text = ('QGC WPL 110\n'
            '0\t1\t0\t16\t0.149999999999999994\t0\t0\t0\t8.54800000000000004\t'
            '47.3759999999999977\t550\t1\n'
            '1\t0\t0\t16\t0.149999999999999994\t0\t0\t0\t8.54800000000000004\t'
            '47.3759999999999977\t550\t1\n'
            '2\t0\t0\t16\t0.149999999999999994\t0\t0\t0\t8.54800000000000004\t'
            '47.3759999999999977\t550\t1\n')
    ardu = from_wpl(text, 'ardupilot')
    assert [i.seq for i in ardu.items] == [0, 1, 2]
    assert ardu.home == HomePosition(8.548, 47.376, 550.0)
    px4 = from_wpl(text, 'px4')
    assert [i.seq for i in px4.items] == [0, 1]
    assert px4.home == ardu.home
    for item in ardu.items:
        assert (item.frame, item.command, item.autocontinue) == (5, 16, 1)
        assert (item.x, item.y, item.z) == (85480000, 473760000, 550.0)
        assert item.param1 == pytest.approx(0.15, rel=1e-7)  # float32
    assert [i.current for i in ardu.items] == [1, 0, 0]
    assert [i.current for i in px4.items] == [1, 0]
    # ... and exports back to the same values.
    back = from_wpl(to_wpl(ardu.items, 'ardupilot'), 'ardupilot')
    assert same_items(back.items, ardu.items)
    # The same with spaces for tabs, as the page renders it.
    assert same_items(from_wpl(text.replace('\t', ' '), 'ardupilot').items, ardu.items)


# --- Layout of each profile's files ---------------------------------------------------------

def test_px4_wpl_hand_written():
    text = to_wpl(mission_items_from_plan(tiny_plan(), 3.0), 'px4', home_position(tiny_plan()))
    # The tiny plan's mission (sample_plans.py, items in test_mission): line 0 the home
    # (station: 47 N, 8 E, 2.5 + 500 m AMSL, frame 0), then the items from index 1 in frame 3.
    expected = [
        'QGC WPL 110',
        '0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t502.5\t1',
        '1\t0\t3\t22\t0.0\t0.0\t0.0\tnan\t47.0000000\t8.0000000\t50.0\t1',
        '2\t0\t2\t178\t1.0\t12.5\t-1.0\t0.0\t0.0000000\t0.0000000\t0.0\t1',
        '3\t0\t3\t16\t0.0\t3.0\t0.0\tnan\t47.0000000\t8.0000000\t50.0\t1',
        '4\t0\t3\t16\t0.0\t3.0\t0.0\tnan\t47.0000000\t8.0013147\t50.0\t1',
        '5\t0\t3\t16\t0.0\t3.0\t0.0\tnan\t47.0017989\t8.0013147\t60.0\t1',
        '6\t0\t3\t21\t0.0\t0.0\t0.0\tnan\t47.0000000\t8.0000000\t0.0\t1',
    ]
    assert text == '\n'.join(expected) + '\n'


def test_ardupilot_wpl_line_0_is_the_home_item():
    items = mission_items_from_plan(tiny_plan(), profile='ardupilot', end='rtl')
    lines = to_wpl(items, 'ardupilot').splitlines()
    assert lines[0] == 'QGC WPL 110'
    assert lines[1] == '0\t1\t0\t16\t0.0\t0.0\t0.0\t0.0\t47.0000000\t8.0000000\t502.5\t1'
    assert lines[2].split('\t')[:4] == ['1', '0', '3', '22']
    assert lines[-1] == '6\t0\t3\t20\t0.0\t0.0\t0.0\t0.0\t0.0000000\t0.0000000\t0.0\t1'
    assert len(lines) == 1 + len(items)


def test_px4_plan_items_and_home():
    data = plan_dict('px4')
    m = data['mission']
    assert (data['fileType'], data['version'], data['groundStation']) == (
        'Plan', 1, 'QGroundControl')
    assert (m['version'], m['firmwareType'], m['vehicleType']) == (2, 12, 2)
    assert (m['cruiseSpeed'], m['hoverSpeed'], m['globalPlanAltitudeMode']) == (15.0, 5.0, 1)
    assert m['plannedHomePosition'] == [47.0, 8.0, 502.5]
    assert [r['command'] for r in m['items']] == [22, 178, 16, 16, 16, 21]
    assert [r['doJumpId'] for r in m['items']] == [1, 2, 3, 4, 5, 6]
    # The positioned items in frame 3, the speed change in 2 (MAV_FRAME_MISSION).
    assert [r['frame'] for r in m['items']] == [3, 2, 3, 3, 3, 3]
    assert m['items'][0]['params'] == [0.0, 0.0, 0.0, None, 47.0, 8.0, 50.0]
    assert m['items'][4]['params'] == [0.0, 2.0, 0.0, None, 47.0017989, 8.0013147, 60.0]
    assert all(r['autoContinue'] is True and r['type'] == 'SimpleItem' for r in m['items'])
    json.dumps(data, allow_nan=False)  # strict JSON


def test_ardupilot_plan_has_no_home_item():
    data = plan_dict('ardupilot', frame='amsl')
    m = data['mission']
    assert m['firmwareType'] == 3
    assert m['plannedHomePosition'] == [47.0, 8.0, 502.5]
    assert [r['command'] for r in m['items']] == [22, 178, 16, 16, 16, 21]
    assert m['globalPlanAltitudeMode'] == 2
    assert [r['frame'] for r in m['items']] == [0, 2, 0, 0, 0, 0]
    # z + origin altitude 500 m.
    assert [r['params'][6] for r in m['items']] == [552.5, 0.0, 552.5, 552.5, 562.5, 502.5]
    back = from_qgc_plan(data)
    assert back.profile == 'ardupilot'
    assert same_items(back.items, mission_items_from_plan(tiny_plan(), profile='ardupilot',
                                                          frame='amsl'))


@pytest.mark.parametrize('fmt', mission_files.FORMATS)
@pytest.mark.parametrize('profile', PROFILES)
@pytest.mark.parametrize('frame', ['relative', 'amsl'])
@pytest.mark.parametrize('end', ['land', 'rtl'])
def test_export_import_round_trip(fmt, profile, frame, end, tmp_path):
    plan = tiny_plan()
    text = export_mission(plan, fmt, profile, frame=frame, end=end, acceptance_radius_m=2.5)
    path = tmp_path / f'mission.{"plan" if fmt == "plan" else "waypoints"}'
    path.write_text(text, encoding='utf-8')
    got = read_mission_file(path, profile)
    built = mission_items_from_plan(plan, 2.5, profile=profile, frame=frame, end=end)
    assert got.profile == profile
    assert same_items(got.items, built)
    assert got.home == home_position(plan)
    if fmt == 'plan':
        assert (got.cruise_speed_mps, got.hover_speed_mps) == (12.5, 12.5)
    else:
        assert (got.cruise_speed_mps, got.hover_speed_mps) == (None, None)


# --- Property: plan -> items -> file -> items is the identity ------------------------------

@st.composite
def random_plans(draw):
    origin = GeodeticOrigin(draw(st.floats(-80.0, 80.0)), draw(st.floats(-179.0, 179.0)),
                            draw(st.floats(-100.0, 3000.0)))
    coord = st.floats(-5000.0, 5000.0)
    station = (draw(coord), draw(coord), draw(st.floats(-50.0, 200.0)))
    up = st.floats(0.0, 300.0)
    dwell = st.one_of(st.just(0.0), st.floats(0.0, 600.0))
    airborne = [Waypoint(draw(coord), draw(coord), station[2] + draw(up), float(k), (),
                         draw(dwell))
                for k in range(1, draw(st.integers(1, 8)) + 1)]
    return make_plan([Waypoint(*station, 0.0)] + airborne + [Waypoint(*station, 99.0)],
                     station=station, origin=origin,
                     speed_mps=draw(st.floats(0.5, 30.0)))


@settings(max_examples=150, deadline=None)
@given(random_plans(), st.sampled_from(PROFILES), st.sampled_from(mission_files.FORMATS),
       st.sampled_from(['relative', 'amsl']), st.sampled_from(['land', 'rtl']),
       st.floats(0.0, 50.0))
def test_property_round_trip_and_degE7_error(plan, profile, fmt, frame, end, radius):
    items = mission_items_from_plan(plan, radius, profile=profile, frame=frame, end=end)
    home = home_position(plan)
    if fmt == 'wpl':
        got = from_wpl(to_wpl(items, profile, home), profile)
    else:
        text = mission_files.qgc_plan_text(to_qgc_plan(
            items, profile, home, cruise_speed_mps=plan.speed_mps,
            hover_speed_mps=plan.speed_mps))
        got = from_qgc_plan(json.loads(text), profile)
    assert same_items(got.items, items)
    assert got.home == home
    # The holds are the waypoints' dwells (float32; ArduPilot: whole seconds, rounded up).
    waypoints = [i for i in got.items if i.command == 16 and not (profile == 'ardupilot'
                                                                  and i.seq == 0)]
    assert len(waypoints) == len(plan.waypoints) - 2
    for item, wp in zip(waypoints, plan.waypoints[1:-1]):
        if profile == 'px4':
            assert item.param1 == f32(wp.dwell_s)
        else:
            # Whole seconds, at least the dwell but for 1e-6 s of forgiven float noise.
            assert item.param1.is_integer()
            assert item.param1 - 1.0 < wp.dwell_s - 1e-6 <= item.param1
    # Latitude/longitude after the degE7 conversion, against pymap3d's own conversion of
    # each ENU position: the station for the home item, takeoff and landing, the plan's
    # airborne waypoints for the NAV_WAYPOINTs (DO_CHANGE_SPEED and RTL have none).
    station = plan.station_m
    enu = (([station] if profile == 'ardupilot' else []) + [station]
           + [wp.position() for wp in plan.waypoints[1:-1]] + ([station] if end == 'land' else []))
    positioned = [i for i in got.items if i.command not in (178, 20)]
    assert len(positioned) == len(enu)
    o = plan.origin
    for item, (x_m, y_m, z_m) in zip(positioned, enu):
        lat, lon, _ = pymap3d.enu2geodetic(x_m, y_m, z_m, o.lat_deg, o.lon_deg, o.alt_m,
                                           deg=True)
        assert abs(item.x / 1e7 - lat) <= 0.5e-7 + 1e-12
        assert abs(item.y / 1e7 - lon) <= 0.5e-7 + 1e-12


# --- Service dwell: the holds in the files ---------------------------------------------------

@pytest.mark.parametrize('fmt', mission_files.FORMATS)
@pytest.mark.parametrize('profile, want', [('px4', [0.0, f32(2.4), 3.0]),
                                           ('ardupilot', [0.0, 3.0, 3.0])])
def test_files_keep_a_non_zero_hold(fmt, profile, want, tmp_path):
    plan = dwell_plan(0.0, 2.4, 3.0)
    text = export_mission(plan, fmt, profile)
    path = tmp_path / f'mission.{"plan" if fmt == "plan" else "waypoints"}'
    path.write_text(text, encoding='utf-8')
    got = read_mission_file(path, profile)
    assert same_items(got.items, mission_items_from_plan(plan, profile=profile))
    assert [i.param1 for i in got.items if i.command == 16 and i.frame == 6] == want
    # In the file: param1 of the NAV_WAYPOINTs as the shortest decimal of the float32.
    if fmt == 'plan':
        written = [r['params'][0] for r in json.loads(text)['mission']['items']
                   if r['command'] == 16]
    else:
        written = [float(line.split('\t')[4]) for line in text.splitlines()[2:]
                   if line.split('\t')[3] == '16']
    assert written == ([0.0, 2.4, 3.0] if profile == 'px4' else [0.0, 3.0, 3.0])


def test_cli_export_carries_the_hold(tmp_path):
    plan_path = tmp_path / 'plan.json'
    dwell_tour_plan().write_json(plan_path)
    out = tmp_path / 'mission.waypoints'
    assert cli.main(['export', '--plan', str(plan_path), '--format', 'wpl', '--profile',
                     'ardupilot', '--out', str(out), '--map', clear_map(tmp_path)]) == 0
    got = read_mission_file(out, 'ardupilot')
    assert [i.param1 for i in got.items if i.command == 16 and i.frame == 6] == [
        0.0, 0.0, 3.0, 3.0, 2.0, 0.0]


# --- The plan JSON file: dwell times ----------------------------------------------------------

def test_plan_json_round_trip_keeps_the_dwell(tmp_path):
    plan = dwell_tour_plan()
    path = tmp_path / 'plan.json'
    plan.write_json(path)
    data = json.loads(path.read_text(encoding='utf-8'))
    # The keys of the format, plus dwell_s, for the waypoints and the users.
    assert set(data['waypoints'][3]) == {'x_m', 'y_m', 'z_m', 't_s', 'serves', 'dwell_s'}
    assert set(data['users'][0]) == {'id', 'w', 'position', 'd_max_m', 'served', 't_s', 'x_m',
                                     'y_m', 'z_m', 'en_route', 'reason', 'dwell_s'}
    assert [w['dwell_s'] for w in data['waypoints']] == [0.0, 0.0, 0.0, 2.4, 3.0, 1.5, 0.0, 0.0]
    assert [u['dwell_s'] for u in data['users']] == [2.4, 0.0, 3.0, 0.0, 1.5, 4.0, 0.0]
    back = Plan.read_json(path)
    assert back == plan
    assert back.to_json_dict() == plan.to_json_dict()


def test_plan_json_without_dwell_loads_with_zero():
    # A plan file written before dwell times: no dwell_s anywhere.
    data = dwell_tour_plan().to_json_dict()
    for row in data['waypoints'] + data['users']:
        del row['dwell_s']
    plan = Plan.from_json_dict(json.loads(json.dumps(data)))
    assert all(w.dwell_s == 0.0 for w in plan.waypoints)
    assert all(u.dwell_s == 0.0 for u in plan.users)
    assert [w.serves for w in plan.waypoints] == [w.serves for w in dwell_tour_plan().waypoints]
    assert {i.param1 for i in mission_items_from_plan(plan, profile='ardupilot')
            if i.command == 16 and i.frame == 6} == {0.0}


@pytest.mark.parametrize('value, match', [
    (-1.0, r'dwell_s must be a finite number >= 0 s, got -1.0'),
    (math.nan, r'dwell_s must be a finite number >= 0 s, got nan'),
    (math.inf, r'dwell_s must be a finite number >= 0 s, got inf'),
    (None, r'dwell_s must be a finite number >= 0 s, got None'),
    ('3 s', r"dwell_s must be a finite number >= 0 s, got '3 s'"),
    ('3', r"dwell_s must be a finite number >= 0 s, got '3'"),
    (True, r'dwell_s must be a finite number >= 0 s, got True'),
])
def test_plan_json_bad_dwell_names_the_waypoint_or_user(value, match):
    data = dwell_tour_plan().to_json_dict()
    data['waypoints'][4]['dwell_s'] = value
    with pytest.raises(InvalidInputError, match=r'plan: waypoint 4: ' + match):
        Plan.from_json_dict(data)
    data = dwell_tour_plan().to_json_dict()
    data['users'][2]['dwell_s'] = value
    with pytest.raises(InvalidInputError, match=r'plan: user c: ' + match):
        Plan.from_json_dict(data)


def test_plan_json_file_with_a_negative_dwell_is_refused_by_the_cli(tmp_path, capsys):
    data = dwell_tour_plan().to_json_dict()
    data['waypoints'][3]['dwell_s'] = -2.0
    path = tmp_path / 'plan.json'
    path.write_text(json.dumps(data), encoding='utf-8')
    assert cli.main(['export', '--plan', str(path), '--format', 'plan', '--profile', 'px4',
                     '--out', str(tmp_path / 'm.plan')]) == 2
    assert 'plan: waypoint 3: dwell_s must be a finite number >= 0 s, got -2.0' in \
        capsys.readouterr().err


def test_plan_summary_mentions_dwell_only_when_there_is_some():
    text = plan_summary(dwell_tour_plan())
    assert 'order: b*@10s -> a@15s+2.4s -> g*@15s -> c@17s+3s -> d@30s -> e@30s+1.5s' in text
    assert '(* = served en route, +Ns = service dwell)' in text
    assert 'hovering for service: 6.9 s of the mission time' in text
    plain = plan_summary(tiny_plan())
    assert 'dwell' not in plain and 'hover' not in plain and '+' not in plain


# --- Bad files --------------------------------------------------------------------------------

def _edit(path_and_value):
    data = plan_dict('px4')
    path, value = path_and_value
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize('path, value, match', [
    (('fileType',), 'Mission', r"fileType must be 'Plan', got 'Mission'"),
    (('version',), 2, r'version must be 1'),
    (('mission',), [], r'mission must be an object'),
    (('mission', 'version'), 1, r'mission.version must be 2, got 1'),
    (('mission', 'firmwareType'), KeyError, r'mission.firmwareType is missing'),
    (('mission', 'firmwareType'), 0, r'firmwareType 0 is neither PX4 \(12\) nor ArduPilot'),
    (('mission', 'firmwareType'), 'px4', r'mission.firmwareType must be an integer'),
    (('mission', 'plannedHomePosition'), [47.0, 8.0], r'plannedHomePosition must be \[lat'),
    (('mission', 'plannedHomePosition'), [97.0, 8.0, 0.0], r'plannedHomePosition: home lat_deg'),
    (('mission', 'plannedHomePosition'), [47.0, None, 0.0],
     r'plannedHomePosition: home lon_deg must be a finite number in \[-180, 180\] deg, '
     r'got None'),
    (('mission', 'hoverSpeed'), 'fast', r'mission.hoverSpeed must be a finite number \[m/s\], '
                                        r"got 'fast'"),
    (('mission', 'items'), [], r'mission.items must be a non-empty list'),
    (('mission', 'items', 2), 'x', r'mission.items\[2\] must be an object'),
    (('mission', 'items', 2, 'type'), 'ComplexItem',
     r"mission.items\[2\]: type 'ComplexItem' is not supported"),
    (('mission', 'items', 2, 'command'), KeyError, r"mission.items\[2\]: key 'command' is"),
    (('mission', 'items', 2, 'command'), 16.5, r'mission.items\[2\].command must be an int'),
    (('mission', 'items', 2, 'command'), 70000,
     r'mission.items\[2\]: mission item command must be an integer in \[0, 65535\], got 70000'),
    (('mission', 'items', 2, 'command'), True, r'mission.items\[2\].command must be an int'),
    (('mission', 'items', 2, 'frame'), 1, r'mission.items\[2\]: frame 1 is not supported'),
    (('mission', 'items', 2, 'frame'), 10, r'mission.items\[2\]: frame 10 is not supported'),
    (('mission', 'items', 2, 'autoContinue'), 1, r'mission.items\[2\].autoContinue must be'),
    (('mission', 'items', 2, 'doJumpId'), 'one', r'mission.items\[2\].doJumpId must be an'),
    (('mission', 'items', 2, 'params'), [0, 0, 0, 0, 47, 8], r'params must be a list of 7'),
    (('mission', 'items', 3, 'params', 4), None,
     r'items\[3\]: params\[4\] \(latitude\) must be a finite number in \[-90, 90\] deg, '
     r'got None'),
    (('mission', 'items', 3, 'params', 4), 91.0,
     r'items\[3\]: params\[4\] \(latitude\) must be a finite number in \[-90, 90\] deg, '
     r'got 91.0'),
    (('mission', 'items', 3, 'params', 5), -181.0,
     r'params\[5\] \(longitude\) must be a finite number in \[-180, 180\] deg, got -181.0'),
    (('mission', 'items', 3, 'params', 6), None,
     r'items\[3\]: mission item z must be a finite number, got None'),
    (('mission', 'items', 3, 'params', 1), 'r',
     r"items\[3\]: mission item param2 must be a finite number or NaN, got 'r'"),
    (('mission', 'items', 3, 'params', 0), 1e39, r'items\[3\]: mission item param1 must be'),
])
def test_bad_plan_names_the_field(path, value, match):
    with pytest.raises(InvalidInputError, match=match):
        from_qgc_plan(_edit((path, value)))


def test_plan_integers_may_be_whole_floats_but_not_text():
    # JSON has one number type: 12.0 is the integer 12; '12' is text, not a number.
    data = plan_dict('px4')
    want = from_qgc_plan(data).items
    data['mission']['firmwareType'] = 12.0
    for row in data['mission']['items']:
        row['command'], row['frame'] = float(row['command']), float(row['frame'])
    assert [i.same_as(j) for i, j in zip(from_qgc_plan(data).items, want)] == [True] * len(want)
    data['mission']['firmwareType'] = '12'
    with pytest.raises(InvalidInputError, match=r'mission.firmwareType must be an integer in '
                                                r"\[0, 255\], got '12'"):
        from_qgc_plan(data)


def test_bad_plan_files(tmp_path):
    path = tmp_path / 'bad.plan'
    path.write_text('{"fileType": "Plan",\n "version": 1,,}', encoding='utf-8')
    with pytest.raises(InvalidInputError, match=rf'{path}: neither QGC WPL nor JSON: line 2'):
        read_mission_file(path)
    with pytest.raises(InvalidInputError, match=r'cannot read'):
        read_mission_file(tmp_path / 'missing.plan')
    with pytest.raises(InvalidInputError, match=r'a .plan file is a JSON object'):
        from_qgc_plan([1, 2])
    with pytest.raises(InvalidInputError, match=r"vehicle profile must be one of .*, got 'apm'"):
        from_qgc_plan(plan_dict(), 'apm')


GOOD_WPL = to_wpl(mission_items_from_plan(tiny_plan()), 'px4', home_position(tiny_plan()))


def _wpl_with(line: int, field: int, value: str) -> str:
    lines = GOOD_WPL.splitlines()
    fields = lines[line - 1].split('\t')
    fields[field] = value
    lines[line - 1] = '\t'.join(fields)
    return '\n'.join(lines) + '\n'


@pytest.mark.parametrize('text, match', [
    ('QGC WPL 120\n' + GOOD_WPL.split('\n', 1)[1],
     r"line 1: expected the header 'QGC WPL 110', got 'QGC WPL 120'"),
    ('', r'line 1: expected the header'),
    ('QGC WPL 110\n', r'line 2: no home line'),
    (GOOD_WPL.splitlines()[0] + '\n' + GOOD_WPL.splitlines()[1] + '\n',
     r'no mission item after the home'),
    (GOOD_WPL.replace('\t1\n2\t', '\n2\t', 1), r'line 3: expected 12 fields \(index, current'),
    (_wpl_with(4, 2, '3.0'), r"line 4: field 'frame' must be an integer, got '3.0'"),
    (_wpl_with(4, 0, '7'), r"line 4: field 'index' is 7, expected 2"),
    (_wpl_with(5, 8, 'north'), r"line 5: field 'lat' must be a number, got 'north'"),
    (_wpl_with(5, 8, 'nan'), r"line 5: field 'lat' must be a finite number in \[-90, 90\] deg, "
                             r'got nan'),
    (_wpl_with(5, 10, 'inf'), r'line 5: mission item z must be a finite number, got inf'),
    (_wpl_with(5, 4, 'inf'), r'line 5: mission item param1 must be a finite number or NaN, '
                             r'got inf'),
    (_wpl_with(5, 8, '90.5'), r"line 5: field 'lat' must be a finite number in \[-90, 90\] deg, "
                              r'got 90.5'),
    (_wpl_with(5, 9, '-180.5'), r"line 5: field 'lon' must be a finite number in \[-180, 180\] "
                                r'deg, got -180.5'),
    (_wpl_with(5, 1, '2'), r"line 5: field 'current' must be one of 0, 1, got 2"),
    (_wpl_with(5, 11, '-1'), r"line 5: field 'autocontinue' must be one of 0, 1, got -1"),
    (_wpl_with(5, 2, '1'), r'line 5: frame 1 is not supported'),
    (_wpl_with(5, 3, '65536'), r'line 5: mission item command must be an integer in'),
    (_wpl_with(2, 3, '22'), r'line 2: index 0 is the home position: expected command 16 '
                            r'\(NAV_WAYPOINT\) in frame 0 \(AMSL\), got command 22'),
    (_wpl_with(2, 2, '3'), r'line 2: index 0 is the home position: .* in frame 3'),
    (_wpl_with(2, 8, '-91'), r'line 2: home lat_deg must be a finite number in'),
])
def test_bad_wpl_names_the_line_and_field(text, match):
    with pytest.raises(InvalidInputError, match=match):
        from_wpl(text, 'px4')


def test_wpl_needs_the_profile(tmp_path):
    path = tmp_path / 'm.waypoints'
    path.write_text(GOOD_WPL, encoding='utf-8')
    with pytest.raises(InvalidInputError, match=r'does not say its firmware: give the profile'):
        read_mission_file(path)
    with pytest.raises(InvalidInputError, match=r"vehicle profile must be one of .*, got 'Px4'"):
        from_wpl(GOOD_WPL, 'Px4')
    # An ArduPilot file needs an item after the home item.
    with pytest.raises(InvalidInputError, match=r'no mission item after the home'):
        from_wpl('\n'.join(GOOD_WPL.splitlines()[:2]) + '\n', 'ardupilot')


# --- Export refuses what a file cannot hold ---------------------------------------------------

def _replace(item: MissionItem, **changes) -> MissionItem:
    row = items_to_dicts([item])[0]
    row.update(changes)
    return MissionItem(**{k: (math.nan if v is None else v) for k, v in row.items()})


@pytest.mark.parametrize('to_file', [
    lambda items, profile, home: to_wpl(items, profile, home),
    lambda items, profile, home: to_qgc_plan(items, profile, home, cruise_speed_mps=5.0,
                                             hover_speed_mps=5.0)])
def test_export_refuses(to_file):
    px4 = mission_items_from_plan(tiny_plan())
    ardu = mission_items_from_plan(tiny_plan(), profile='ardupilot')
    home = home_position(tiny_plan())
    cases = [
        ([], 'px4', home, r'at least one mission item'),
        (px4[1:], 'px4', home, r'mission item 0: seq is 1, expected 0'),
        (px4[:2] + [_replace(px4[2], current=1)] + px4[3:], 'px4', home,
         r'mission item 2: current is 1; files do not carry it'),
        (px4[:2] + [_replace(px4[2], mission_type=1)] + px4[3:], 'px4', home,
         r'mission item 2: mission_type 1'),
        (px4[:2] + [_replace(px4[2], frame=1)] + px4[3:], 'px4', home,
         r'mission item 2: frame 1 is not one files are written in'),
        (px4, 'px4', None, r'a PX4 mission file needs the home position'),
        (px4, 'ardupilot', None, r'mission item 0: an ArduPilot mission starts with the home'
                                 r' item \(NAV_WAYPOINT 16 in frame 5\), got command 22'),
        (ardu[:1], 'ardupilot', None, r'an ArduPilot mission needs an item after the home'),
        (ardu, 'ardupilot', HomePosition(47.0, 8.0, 500.0),
         r'is not the position of the ArduPilot home item 0'),
        (px4, 'px5', home, r"vehicle profile must be one of .*, got 'px5'"),
        (px4, 'px4', (47.0, 8.0, 0.0), r'home must be a HomePosition'),
        ([items_to_dicts(px4[:1])[0]], 'px4', home, r'mission item 0: expected a MissionItem'),
    ]
    for items, profile, home_arg, match in cases:
        with pytest.raises(InvalidInputError, match=match):
            to_file(items, profile, home_arg)
    # The home item's position and home agree: accepted.
    to_file(ardu, 'ardupilot', home)


def test_plan_export_refuses_home_item_params_and_bad_speeds():
    ardu = mission_items_from_plan(tiny_plan(), profile='ardupilot')
    odd = [_replace(ardu[0], param1=2.0)] + ardu[1:]
    with pytest.raises(InvalidInputError, match=r'the home item has params \[2.0, 0.0, 0.0, '
                                                r'0.0\]; a .plan keeps only its position'):
        to_qgc_plan(odd, 'ardupilot', cruise_speed_mps=5.0, hover_speed_mps=5.0)
    # A WPL line 0 keeps the params.
    assert same_items(from_wpl(to_wpl(odd, 'ardupilot'), 'ardupilot').items, odd)
    for bad in (0.0, math.nan, -1.0, True):
        with pytest.raises(InvalidInputError, match=r'hover_speed_mps must be a finite number'):
            to_qgc_plan(ardu, 'ardupilot', cruise_speed_mps=5.0, hover_speed_mps=bad)
    with pytest.raises(InvalidInputError, match=r"file format must be one of 'plan', 'wpl', "
                                                r"got 'kml'"):
        export_mission(tiny_plan(), 'kml')


# --- The command line -------------------------------------------------------------------------

@pytest.mark.parametrize('fmt, profile, frame, end', [
    ('plan', 'px4', 'relative', 'land'), ('wpl', 'ardupilot', 'amsl', 'rtl'),
    ('wpl', 'px4', 'amsl', 'land'), ('plan', 'ardupilot', 'relative', 'rtl')])
def test_cli_export(tmp_path, capsys, fmt, profile, frame, end):
    plan = tiny_plan()
    plan_path = tmp_path / 'plan.json'
    plan.write_json(plan_path)
    out = tmp_path / f'mission.{fmt}'
    argv = ['export', '--plan', str(plan_path), '--format', fmt, '--profile', profile,
            '--frame', frame, '--end', end, '--acceptance-radius-m', '4', '--out', str(out),
            '--map', clear_map(tmp_path)]
    assert cli.main(argv) == 0
    assert f'wrote the {profile} mission' in capsys.readouterr().out
    got = read_mission_file(out, profile)
    assert same_items(got.items, mission_items_from_plan(plan, 4.0, profile=profile,
                                                         frame=frame, end=end))
    assert got.items[-1].command == (21 if end == 'land' else 20)
    assert {i.z for i in got.items if i.command == 16 and i.seq > 0} >= (
        {50.0} if frame == 'relative' else {552.5})


def test_cli_export_errors(tmp_path, capsys):
    out = tmp_path / 'm.plan'
    assert cli.main(['export', '--plan', str(tmp_path / 'none.json'), '--format', 'plan',
                     '--profile', 'px4', '--out', str(out)]) == 2
    assert 'cannot read' in capsys.readouterr().err
    bad = tmp_path / 'bad.json'
    bad.write_text('{"format_version": 1}', encoding='utf-8')
    assert cli.main(['export', '--plan', str(bad), '--format', 'wpl', '--profile', 'px4',
                     '--out', str(out)]) == 2
    assert 'missing key' in capsys.readouterr().err
    wps = list(tiny_plan().waypoints)
    wps[2] = Waypoint(100.0, 0.0, 1.0, 13.0)
    plan_path = tmp_path / 'below.json'
    make_plan(wps).write_json(plan_path)
    # The clearance check refuses it before the mission is built (below the 10 m floor).
    assert cli.main(['export', '--plan', str(plan_path), '--format', 'wpl', '--profile',
                     'ardupilot', '--out', str(out), '--map', clear_map(tmp_path)]) == 2
    assert 'waypoint 2 (100.0, 0.0, 1.0) is at 1.00 m, below the floor 10 m' in \
        capsys.readouterr().err
    assert not out.exists()
    # Without --map the embedded Helsinki map is used, and this plan is not over Helsinki.
    tiny_path = tmp_path / 'tiny.json'
    tiny_plan().write_json(tiny_path)
    assert cli.main(['export', '--plan', str(tiny_path), '--format', 'wpl', '--profile',
                     'px4', '--out', str(out)]) == 2
    assert 'outside the map' in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(SystemExit):
        cli.main(['export', '--plan', str(plan_path), '--format', 'kml', '--profile', 'px4',
                  '--out', str(out)])
