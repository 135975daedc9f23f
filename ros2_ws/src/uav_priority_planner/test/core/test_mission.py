"""Plan -> MAVLink mission items: hand-computed items, MAVLink values, validation."""

import dataclasses
import json
import math
import struct

from hypothesis import given, settings, strategies as st
import numpy as np
from pymavlink import mavutil
import pytest
from sample_plans import (BACK_S, dwell_plan, dwell_tour_plan, f32, make_plan, ORIGIN, P1, P2,
                          tiny_plan)
from uav_priority_planner.core import mission
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.frames import enu_to_geodetic, geodetic_to_enu, GeodeticOrigin
from uav_priority_planner.core.mission import (
    hold_time_s, items_from_dicts, items_to_dicts, mission_items_from_plan, MissionItem)
from uav_priority_planner.core.plan import Plan, PlannedUser, Waypoint

# WGS84 defining constants, for an independent small-offset check of the coordinates.
A_M = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)


def small_offset_deg(x_m: float, y_m: float, lat0_deg: float, h_m: float) -> tuple:
    """Return (dlat, dlon) [deg] of a small ENU offset at height h, from WGS84's M and N."""
    s = math.sin(math.radians(lat0_deg))
    m_radius = A_M * (1.0 - E2) / (1.0 - E2 * s * s) ** 1.5 + h_m
    n_radius = A_M / math.sqrt(1.0 - E2 * s * s) + h_m
    return (math.degrees(y_m / m_radius),
            math.degrees(x_m / (n_radius * math.cos(math.radians(lat0_deg)))))


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_constants_are_mavlink_values():
    m = mavutil.mavlink
    assert mission.MAV_FRAME_GLOBAL_INT == m.MAV_FRAME_GLOBAL_INT == 5
    assert mission.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT == m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT == 6
    assert mission.MAV_CMD_NAV_WAYPOINT == m.MAV_CMD_NAV_WAYPOINT == 16
    assert mission.MAV_CMD_NAV_LAND == m.MAV_CMD_NAV_LAND == 21
    assert mission.MAV_CMD_NAV_TAKEOFF == m.MAV_CMD_NAV_TAKEOFF == 22
    assert mission.MAV_CMD_DO_CHANGE_SPEED == m.MAV_CMD_DO_CHANGE_SPEED == 178
    assert mission.SPEED_TYPE_GROUNDSPEED == m.SPEED_TYPE_GROUNDSPEED
    assert mission.MAV_MISSION_TYPE_MISSION == m.MAV_MISSION_TYPE_MISSION


def test_tiny_plan_hand_computed():
    items = mission_items_from_plan(tiny_plan(), acceptance_radius_m=3.0)
    nan = math.nan
    lat0, lon0 = 470000000, 80000000  # the station is the origin: exactly 47 N, 8 E
    # Heights above the ellipsoid: origin 500 m, waypoints 52.5 and 62.5 m above it.
    _, dlon_100 = small_offset_deg(100.0, 0.0, 47.0, 552.5)
    dlat_200, dlon_100_62 = small_offset_deg(100.0, 200.0, 47.0, 562.5)
    # (command, current, param1..4, x, y, z); frame 6 (the speed change 2: no position) and
    # autocontinue 1 throughout.
    expected = [
        (22, 1, 0.0, 0.0, 0.0, nan, lat0, lon0, 50.0),
        (178, 0, 1.0, 12.5, -1.0, 0.0, 0, 0, 0.0),
        (16, 0, 0.0, 3.0, 0.0, nan, lat0, lon0, 50.0),
        (16, 0, 0.0, 3.0, 0.0, nan, lat0, lon0 + dlon_100 * 1e7, 50.0),
        (16, 0, 0.0, 3.0, 0.0, nan, lat0 + dlat_200 * 1e7, lon0 + dlon_100_62 * 1e7, 60.0),
        (21, 0, 0.0, 0.0, 0.0, nan, lat0, lon0, 0.0),
    ]
    assert len(items) == len(expected)
    for seq, (item, row) in enumerate(zip(items, expected)):
        command, current, p1, p2, p3, p4, x, y, z = row
        assert item.seq == seq
        assert item.frame == (2 if command == 178 else 6)
        assert item.autocontinue == 1 and item.mission_type == 0
        assert (item.command, item.current) == (command, current)
        assert all(same(a, b) for a, b in zip(
            (item.param1, item.param2, item.param3, item.param4), (p1, p2, p3, p4)))
        assert item.z == z
        # 100-200 m offsets: the radius-of-curvature formula is good to ~1e-3 m here,
        # i.e. to ~0.1 degE7, plus 0.5 for the rounding.
        assert abs(item.x - x) <= 0.6 and abs(item.y - y) <= 0.6
        assert isinstance(item.x, int) and isinstance(item.y, int)
    # 100 m east at 47 N is 0.0013147 deg of longitude; 200 m north, 0.0017989 deg of latitude.
    assert items[3].y - lon0 == 13147
    assert items[4].x - lat0 == 17989


def test_rounding_error_at_most_half_degE7():
    plan = make_plan([Waypoint(0.0, 0.0, 2.5, 0.0)]
                     + [Waypoint(37.3 * k, -91.7 * k, 40.0 + k, float(k)) for k in range(1, 30)]
                     + [Waypoint(0.0, 0.0, 2.5, 99.0)])
    items = mission_items_from_plan(plan)
    wps = plan.waypoints[1:-1]
    lat, lon, _ = enu_to_geodetic([w.x_m for w in wps], [w.y_m for w in wps],
                                  [w.z_m for w in wps], ORIGIN)
    for item, la, lo in zip(items[2:-1], lat, lon):
        assert abs(item.x * 1e-7 - la) <= 0.5e-7 + 1e-15
        assert abs(item.y * 1e-7 - lo) <= 0.5e-7 + 1e-15


@settings(max_examples=60, deadline=None)
@given(st.floats(-5000.0, 5000.0), st.floats(-5000.0, 5000.0), st.floats(0.0, 500.0),
       st.floats(-60.0, 60.0), st.floats(-179.0, 179.0))
def test_item_position_round_trips(x_m, y_m, z_m, lat0, lon0):
    origin = GeodeticOrigin(lat0, lon0, 0.0)
    plan = make_plan([Waypoint(0.0, 0.0, 0.0, 0.0), Waypoint(x_m, y_m, z_m, 1.0),
                      Waypoint(0.0, 0.0, 0.0, 2.0)], station=(0.0, 0.0, 0.0), origin=origin)
    wp = mission_items_from_plan(plan)[2]
    assert wp.z == pytest.approx(z_m, rel=1e-7, abs=1e-5)  # float32 on the wire
    lat, lon = wp.x * 1e-7, wp.y * 1e-7
    lat_true, lon_true, alt_true = enu_to_geodetic(x_m, y_m, z_m, origin)
    x2, y2, _ = geodetic_to_enu(lat, lon, float(alt_true), origin)
    # Half a degE7 is at most 5.6 mm of latitude or longitude.
    assert math.hypot(float(x2) - x_m, float(y2) - y_m) <= 8e-3


def test_station_altitude_is_home():
    items = mission_items_from_plan(tiny_plan())
    assert [i.z for i in items] == [50.0, 0.0, 50.0, 50.0, 60.0, 0.0]
    assert [i.current for i in items] == [1, 0, 0, 0, 0, 0]
    assert [i.seq for i in items] == list(range(6))


def test_float_fields_are_float32():
    item = MissionItem(0, 6, 16, 1, 1, 0.1, 2.0, 0.0, math.nan, 1, 2, 60.3)
    as_f32 = struct.unpack('<f', struct.pack('<f', 60.3))[0]
    assert item.z == as_f32 != 60.3
    assert item.param1 == struct.unpack('<f', struct.pack('<f', 0.1))[0]
    assert math.isnan(item.param4)


def test_dicts_round_trip_strict_json():
    items = mission_items_from_plan(tiny_plan())
    rows = items_to_dicts(items)
    text = json.dumps(rows, allow_nan=False)
    assert rows[0]['param4'] is None
    back = items_from_dicts(json.loads(text))
    assert items_to_dicts(back) == rows
    assert all(a.same_as(b) for a, b in zip(items, back))
    assert not items[0].same_as(items[2])
    # NaN written as NaN (non-strict JSON) reads back as NaN too; mission_type defaults to 0.
    rows[0]['param4'] = math.nan
    del rows[0]['mission_type']
    assert items_from_dicts(rows)[0].same_as(items[0])


def test_items_from_dicts_names_row_and_key():
    rows = items_to_dicts(mission_items_from_plan(tiny_plan()))
    del rows[2]['z']
    with pytest.raises(InvalidInputError, match=r"mission item 2: missing key 'z'"):
        items_from_dicts(rows)
    rows = items_to_dicts(mission_items_from_plan(tiny_plan()))
    rows[3]['x'] = 2 ** 31
    with pytest.raises(InvalidInputError, match=r'mission item 3: .*x'):
        items_from_dicts(rows)


@pytest.mark.parametrize('kwargs, what', [
    ({'seq': -1}, 'seq'), ({'x': 2 ** 31}, 'x'), ({'y': 1.5}, 'y'),
    ({'z': math.nan}, 'z'), ({'param2': math.inf}, 'param2'), ({'param1': 1e39}, 'param1'),
    ({'command': 70000}, 'command'), ({'z': '1'}, 'z'),
    ({'current': True}, r'^mission item current must be an integer in \[0, 255\], got True$'),
    ({'param3': False}, r'^mission item param3 must be a finite number or NaN, got False$'),
])
def test_mission_item_rejects(kwargs, what):
    fields = {'seq': 0, 'frame': 6, 'command': 16, 'current': 1, 'autocontinue': 1,
              'param1': 0.0, 'param2': 2.0, 'param3': 0.0, 'param4': math.nan, 'x': 0, 'y': 0,
              'z': 10.0}
    fields.update(kwargs)
    with pytest.raises(InvalidInputError, match=what):
        MissionItem(**fields)


def test_nan_waypoint_names_index():
    wps = list(tiny_plan().waypoints)
    wps[2] = Waypoint(math.nan, 0.0, 52.5, 13.0)
    with pytest.raises(InvalidInputError,
                       match=r'waypoint 2: x_m must be a finite number \[m\], got nan'):
        mission_items_from_plan(make_plan(wps))
    wps[2] = Waypoint(100.0, 0.0, math.inf, 13.0)
    with pytest.raises(InvalidInputError,
                       match=r'waypoint 2: z_m must be a finite number \[m\], got inf'):
        mission_items_from_plan(make_plan(wps))


@pytest.mark.parametrize('column, value, what', [
    (0, 91.0, 'latitude'), (0, -90.5, 'latitude'), (1, 180.5, 'longitude'),
    (0, math.nan, 'latitude')])
def test_out_of_range_geodetic_names_index(monkeypatch, column, value, what):
    # The ENU -> geodetic conversion itself never leaves [-90, 90] x [-180, 180]; this
    # checks that the mission does not trust it blindly.
    real = mission.enu_to_geodetic

    def broken(x, y, z, origin):
        out = [arr.copy() for arr in real(x, y, z, origin)]
        out[column][3] = value
        return tuple(out)

    monkeypatch.setattr(mission, 'enu_to_geodetic', broken)
    with pytest.raises(InvalidInputError, match=rf'waypoint 3: {what}'):
        mission_items_from_plan(tiny_plan())


def test_below_station_names_index():
    wps = list(tiny_plan().waypoints)
    wps[3] = Waypoint(100.0, 200.0, 1.0, 30.0)
    with pytest.raises(InvalidInputError, match=r'waypoint 3: altitude relative to the station'):
        mission_items_from_plan(make_plan(wps))


def test_bad_plans():
    wps = list(tiny_plan().waypoints)
    with pytest.raises(InvalidInputError, match='at least one airborne waypoint'):
        mission_items_from_plan(make_plan([wps[0], wps[-1]]))
    with pytest.raises(InvalidInputError, match='waypoint 0: expected the station'):
        mission_items_from_plan(make_plan([Waypoint(5.0, 0.0, 2.5, 0.0)] + wps[1:]))
    with pytest.raises(InvalidInputError, match='waypoint 4: expected the station'):
        mission_items_from_plan(make_plan(wps[:-1] + [Waypoint(0.0, 9.0, 2.5, 60.0)]))
    with pytest.raises(InvalidInputError, match='speed_mps'):
        mission_items_from_plan(tiny_plan(speed_mps=math.nan))
    with pytest.raises(InvalidInputError, match='acceptance_radius_m'):
        mission_items_from_plan(tiny_plan(), acceptance_radius_m=-1.0)


# --- Vehicle profiles, frames and endings -------------------------------------------------

FIELDS = ('seq', 'frame', 'command', 'current', 'autocontinue', 'param1', 'param2', 'param3',
          'param4', 'x', 'y', 'z', 'mission_type')


def test_more_constants_are_mavlink_values():
    m = mavutil.mavlink
    assert mission.MAV_FRAME_GLOBAL == m.MAV_FRAME_GLOBAL == 0
    assert mission.MAV_FRAME_MISSION == m.MAV_FRAME_MISSION == 2
    assert mission.MAV_FRAME_GLOBAL_RELATIVE_ALT == m.MAV_FRAME_GLOBAL_RELATIVE_ALT == 3
    assert mission.MAV_CMD_NAV_RETURN_TO_LAUNCH == m.MAV_CMD_NAV_RETURN_TO_LAUNCH == 20


def test_defaults_are_px4_relative_land():
    plan = tiny_plan()
    default = items_to_dicts(mission_items_from_plan(plan, 3.0))
    explicit = items_to_dicts(mission_items_from_plan(
        plan, 3.0, profile='px4', frame=mission.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, end='land'))
    by_name = items_to_dicts(mission_items_from_plan(plan, 3.0, frame='relative'))
    assert default == explicit == by_name


def test_ardupilot_adds_the_home_item_at_seq_0():
    px4 = mission_items_from_plan(tiny_plan())
    ardu = mission_items_from_plan(tiny_plan(), profile='ardupilot')
    assert len(ardu) == len(px4) + 1
    home = ardu[0]
    # Station (0, 0, 2.5) m about 47 N, 8 E, 500 m: exactly the origin, 2.5 + 500 m AMSL.
    assert (home.seq, home.frame, home.command, home.current, home.autocontinue) == (
        0, 5, 16, 1, 1)
    assert (home.param1, home.param2, home.param3, home.param4) == (0.0, 0.0, 0.0, 0.0)
    assert (home.x, home.y, home.z) == (470000000, 80000000, 502.5)
    # Then the PX4 mission, one seq later, the takeoff no longer current.
    assert [i.seq for i in ardu] == list(range(len(ardu)))
    assert [i.current for i in ardu] == [1] + [0] * len(px4)
    for a, p in zip(ardu[1:], px4):
        for name in FIELDS:
            if name not in ('seq', 'current'):
                assert same(getattr(a, name), getattr(p, name)), name
    assert ardu[1].command == mission.MAV_CMD_NAV_TAKEOFF


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_hold_is_zero_without_dwell(profile):
    # The tiny plan has no dwell: every hold is 0 s (a whole number for ArduPilot too).
    waypoints = [i for i in mission_items_from_plan(tiny_plan(), profile=profile)
                 if i.command == mission.MAV_CMD_NAV_WAYPOINT and i.frame == 6]
    assert len(waypoints) == 3
    assert all(i.param1 == 0.0 and float(i.param1).is_integer() for i in waypoints)


def test_amsl_frame_adds_the_origin_altitude():
    origin = GeodeticOrigin(47.0, 8.0, 123.25)
    plan = make_plan(tiny_plan().waypoints, origin=origin)
    items = mission_items_from_plan(plan, frame=mission.MAV_FRAME_GLOBAL_INT)
    assert {i.frame for i in items if i.command != 178} == {5}   # the speed change: frame 2
    # z + 123.25: takeoff to 52.5, speed (no altitude), waypoints 52.5, 52.5, 62.5, land at the
    # station's 2.5 m.
    assert [i.z for i in items] == [175.75, 0.0, 175.75, 175.75, 185.75, 125.75]
    relative = mission_items_from_plan(plan)
    assert [(i.command, i.x, i.y) for i in items] == [(i.command, i.x, i.y) for i in relative]
    assert items_to_dicts(mission_items_from_plan(plan, frame='amsl')) == items_to_dicts(items)


def test_amsl_ardupilot_home_item_is_amsl_too():
    origin = GeodeticOrigin(47.0, 8.0, 123.25)
    plan = make_plan(tiny_plan().waypoints, origin=origin)
    for frame in ('relative', 'amsl'):
        home = mission_items_from_plan(plan, profile='ardupilot', frame=frame)[0]
        assert (home.frame, home.z) == (5, 125.75)


@pytest.mark.parametrize('profile', ['px4', 'ardupilot'])
def test_rtl_ending_replaces_the_landing(profile):
    land = mission_items_from_plan(tiny_plan(), profile=profile)
    rtl = mission_items_from_plan(tiny_plan(), profile=profile, end='rtl')
    assert len(rtl) == len(land)
    assert items_to_dicts(rtl[:-1]) == items_to_dicts(land[:-1])
    last = rtl[-1]
    assert (last.command, last.frame, last.current, last.autocontinue) == (20, 6, 0, 1)
    assert (last.param1, last.param2, last.param3, last.param4) == (0.0, 0.0, 0.0, 0.0)
    assert (last.x, last.y, last.z) == (0, 0, 0.0)
    # The last plan waypoint (100 m E, 200 m N, 60 m up) stays a waypoint before it.
    assert (rtl[-2].command, rtl[-2].x, rtl[-2].y, rtl[-2].z) == (16, 470017989, 80013147, 60.0)


def test_home_position_is_the_station():
    # A station 200 m east and 100 m north of the origin, 7.5 m up; origin 300 m.
    origin = GeodeticOrigin(47.0, 8.0, 300.0)
    station = (200.0, 100.0, 7.5)
    plan = make_plan([Waypoint(*station, 0.0), Waypoint(200.0, 100.0, 57.5, 5.0),
                      Waypoint(*station, 10.0)], station=station, origin=origin)
    home = mission.home_position(plan)
    dlat, dlon = small_offset_deg(200.0, 100.0, 47.0, 307.5)
    # First order in the offset: the second-order term x^2 tan(lat) / (2 N^2) is 0.3e-7 deg
    # of latitude here; plus 0.5e-7 deg of rounding to degE7.
    assert abs(home.lat_deg - (47.0 + dlat)) <= 1e-7
    assert abs(home.lon_deg - (8.0 + dlon)) <= 1e-7
    assert home.alt_amsl_m == 307.5
    items = mission_items_from_plan(plan)
    assert (round(home.lat_deg * 1e7), round(home.lon_deg * 1e7)) == (items[0].x, items[0].y)


@pytest.mark.parametrize('kwargs, match', [
    ({'profile': 'apm'}, r"vehicle profile must be one of 'px4', 'ardupilot', got 'apm'"),
    ({'profile': None}, r'vehicle profile must be one of .*, got None'),
    ({'frame': 3}, r"frame 3; expected one of 6 \('relative'\), 5 \('amsl'\)"),
    ({'frame': 'agl'}, r"frame 'agl'"),
    ({'frame': True}, r'frame True'),
    ({'end': 'loiter'}, r"mission end must be one of 'land', 'rtl', got 'loiter'"),
])
def test_unknown_profile_frame_end(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        mission_items_from_plan(tiny_plan(), **kwargs)


@pytest.mark.parametrize('args, what', [
    ((91.0, 8.0, 0.0), 'lat_deg'), ((0.0, -180.5, 0.0), 'lon_deg'),
    ((0.0, 8.0, math.nan), 'alt_amsl_m'), ((math.inf, 8.0, 0.0), 'lat_deg'),
    ((0.0, '8', 0.0), 'lon_deg'), ((True, 8.0, 0.0), 'lat_deg')])
def test_home_position_rejects(args, what):
    with pytest.raises(InvalidInputError, match=rf'home {what} must be a finite number'):
        mission.HomePosition(*args)


# --- Service dwell: the plan's waypoints and the holds -------------------------------------


def holds(plan: Plan, profile: str) -> list:
    return [i.param1 for i in mission_items_from_plan(plan, profile=profile)
            if i.command == mission.MAV_CMD_NAV_WAYPOINT and i.frame == 6]


@pytest.mark.parametrize('dwell, px4, ardupilot', [
    (0.0, 0.0, 0.0),
    (2.4, f32(2.4), 3.0),            # PX4: float seconds; ArduPilot: whole, rounded up
    (3.0, 3.0, 3.0),
    (3.0000000001, 3.0, 3.0),        # float noise on 3 s is 3 s, not 4
    (3.01, f32(3.01), 4.0),
    (0.2, f32(0.2), 1.0),
    (59.5, 59.5, 60.0),
    (65535.0, 65535.0, 65535.0),     # ArduPilot's longest (uint16)
])
def test_hold_is_the_waypoint_dwell(dwell, px4, ardupilot):
    plan = dwell_plan(0.0, dwell, 0.0)
    assert holds(plan, 'px4') == [0.0, px4, 0.0]
    assert holds(plan, 'ardupilot') == [0.0, ardupilot, 0.0]
    assert float(ardupilot).is_integer()


def test_hold_time_by_hand():
    assert hold_time_s(2.4, 'px4') == 2.4
    assert hold_time_s(2.4, 'ardupilot') == 3.0
    assert hold_time_s(3.0000000001, 'ardupilot') == 3.0
    assert hold_time_s(3.00001, 'ardupilot') == 4.0   # beyond the 1e-6 s of float noise
    assert hold_time_s(0.0, 'ardupilot') == 0.0 and hold_time_s(1e-9, 'ardupilot') == 0.0
    assert hold_time_s(7, 'ardupilot') == 7.0
    for bad in (-0.5, math.nan, math.inf, '1', None, True):
        with pytest.raises(InvalidInputError, match=r'dwell_s must be a finite number >= 0 s'):
            hold_time_s(bad, 'px4')
    with pytest.raises(InvalidInputError, match=r"vehicle profile must be one of .*, got 'apm'"):
        hold_time_s(1.0, 'apm')


def test_dwell_is_validated_and_named():
    for bad in (-1.0, math.nan, -math.inf, math.inf):
        with pytest.raises(InvalidInputError, match=r'dwell_s must be a finite number >= 0 s'):
            Waypoint(0.0, 0.0, 50.0, 1.0, (), bad)
        with pytest.raises(InvalidInputError, match=r'dwell_s must be a finite number >= 0 s'):
            PlannedUser('u1', 0.5, (0.0, 0.0, 0.0), 80.0, False, dwell_s=bad)
    with pytest.raises(InvalidInputError,
                       match=r"dwell_s must be a finite number >= 0 s, got 'x'"):
        Waypoint(0.0, 0.0, 50.0, 1.0, (), 'x')
    assert Waypoint(0.0, 0.0, 50.0, 1.0).dwell_s == 0.0
    assert Waypoint(0.0, 0.0, 50.0, 1.0, (), 2).dwell_s == 2.0
    # A waypoint that slipped past its checks is still refused by the mission, by index.
    plan = dwell_plan(0.0, 1.0, 0.0)
    object.__setattr__(plan.waypoints[2], 'dwell_s', math.nan)
    with pytest.raises(InvalidInputError,
                       match=r'waypoint 2: dwell_s must be a finite number >= 0 s, got nan'):
        mission_items_from_plan(plan)


def test_dwell_on_the_ground_or_too_long_for_ardupilot_is_refused():
    wps = list(tiny_plan().waypoints)
    for index in (0, 4):
        ground = list(wps)
        ground[index] = dataclasses.replace(wps[index], dwell_s=1.0)
        with pytest.raises(InvalidInputError,
                           match=rf'waypoint {index}: dwell_s 1.0 s at the station'):
            mission_items_from_plan(make_plan(ground))
    long = dwell_plan(0.0, 65535.5, 0.0)
    with pytest.raises(InvalidInputError,
                       match=r'waypoint 2: dwell_s 65535.5 s is longer than the longest '
                             r'ArduPilot hold, 65535 s'):
        mission_items_from_plan(long, profile='ardupilot')
    assert holds(long, 'px4') == [0.0, 65535.5, 0.0]


def test_build_plan_puts_each_stops_dwell_on_its_waypoint():
    plan = dwell_tour_plan()
    got = [(w.x_m, w.y_m, w.z_m, w.t_s, w.serves, w.dwell_s) for w in plan.waypoints]
    assert got == [
        (0.0, 0.0, 0.0, 0.0, (), 0.0),
        (0.0, 0.0, 50.0, 5.0, (), 0.0),
        (50.0, 0.0, 50.0, 10.0, ('b',), 0.0),
        (*P1, 15.0, ('a', 'g'), 2.4),        # g en route at the stop: no dwell of its own
        (*P1, 17.4, ('c',), 3.0),            # same point, later: a waypoint of its own
        (*P2, 30.4, ('d', 'e'), 1.5),        # same point, same time: one waypoint, 0 + 1.5
        (0.0, 0.0, 50.0, BACK_S, (), 0.0),
        (0.0, 0.0, 0.0, BACK_S + 5.0, (), 0.0),
    ]
    # The flight: each waypoint is reached after the previous one's hover plus the leg.
    for prev, cur in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        leg_s = float(np.linalg.norm(cur.position() - prev.position())) / 10.0
        assert cur.t_s == pytest.approx(prev.t_s + prev.dwell_s + leg_s, abs=1e-9)
    assert {u.user_id: u.dwell_s for u in plan.users} == {
        'a': 2.4, 'b': 0.0, 'c': 3.0, 'd': 0.0, 'e': 1.5, 'f': 4.0, 'g': 0.0}
    assert [u.user_id for u in plan.users if not u.served] == ['f']


def test_build_plan_dwell_becomes_the_mission_holds():
    plan = dwell_tour_plan()
    # NAV_WAYPOINTs for plan waypoints 1..6.
    assert holds(plan, 'px4') == [0.0, 0.0, f32(2.4), 3.0, 1.5, 0.0]
    assert holds(plan, 'ardupilot') == [0.0, 0.0, 3.0, 3.0, 2.0, 0.0]
