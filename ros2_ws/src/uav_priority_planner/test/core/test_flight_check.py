"""
A flown track against its plan: hand-made tracks and times, a brute-force service oracle.

The scene: a 100 m tower (x in [20, 60], y in [10, 30]) north of an east-west path at 50 m
(y = 0); the station at the origin, on the ground. The plan climbs to 50 m, flies east to
(150, 0, 50), hovers there for two users' dwells and flies back. The tracks are made by hand
at 1 Hz: lift-off 1 s late, 10 m/s on the legs, so every flown time is known in closed form.
The first-service oracle of the tests samples the track every 5 ms and tests the line of
sight of each sample by points along the UAV-user segment against the box inequalities; it
shares no code with LosIndex or check_flight.
"""

import dataclasses
import json
import math

import numpy as np
import pytest
from sample_plans import make_plan, ORIGIN
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.flight_check import (
    check_flight, FlightRecord, read_flight_json, Track, waypoint_of_item, write_flight_json)
from uav_priority_planner.core.frames import enu_to_geodetic
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.mission import mission_items_from_plan
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.plan import PlannedUser, Waypoint

STATION = (0.0, 0.0, 0.0)
#: The tower: centre (40, 20), 40 m along x, 20 m along y, 0 .. 100 m.
TOWER = CuboidSet(np.array([[40.0, 20.0]]), np.array([40.0]), np.array([20.0]),
                  np.array([0.0]), np.array([0.0]), np.array([100.0]), ('tower',))
ACCEPT_M, TOL_M = 2.0, 1.0

# The users. u1 is behind the tower's north-east corner (60, 30): from the path its line of
# sight opens at x = 90 (the segment from (90, 0, 50) to (50, 40, 0) touches that edge at
# s = 0.75), and it is within 80 m up to x = 50 + sqrt(80^2 - 40^2 - 50^2) = 97.96: an 8 m
# window between the 1 Hz samples x = 90 and x = 100. u2 south of the path is first within
# 60 m at x = 120 - sqrt(60^2 - 30^2 - 50^2) = 120 - sqrt(200); u3 and u5, served at the
# far stop after each other, are within 60 m from x = 150 - sqrt(60^2 - 10^2 - 50^2) = 150 -
# sqrt(1000), before the stop; u4 next to the station is served on the ground; u6 is never
# within its 30 m.
X_U1 = 90.0
X_U2 = 120.0 - math.sqrt(200.0)
X_U35 = 150.0 - math.sqrt(1000.0)


def user(uid, w, xy, d_max, t_s=None, service=None, en_route=False, dwell=0.0):
    return PlannedUser(uid, w, (xy[0], xy[1], 0.0), d_max, t_s is not None, t_s, service,
                       None if t_s is not None else 'no service area', en_route, dwell)


USERS = (user('u1', 0.9, (50.0, 40.0), 80.0, 14.001, (90.01, 0.0, 50.0), True),
         user('u2', 0.7, (120.0, -30.0), 60.0, 15.587, (105.87, 0.0, 50.0), True),
         user('u3', 0.8, (150.0, 10.0), 60.0, 20.0, (150.0, 0.0, 50.0), dwell=2.0),
         user('u4', 0.2, (0.0, -20.0), 40.0),
         user('u5', 0.5, (150.0, -10.0), 60.0, 22.0, (150.0, 0.0, 50.0), dwell=1.0),
         user('u6', 0.4, (40.0, 60.0), 30.0))

WAYPOINTS = (Waypoint(0.0, 0.0, 0.0, 0.0),
             Waypoint(0.0, 0.0, 50.0, 5.0),
             Waypoint(90.01, 0.0, 50.0, 14.001, ('u1',)),
             Waypoint(105.87, 0.0, 50.0, 15.587, ('u2',)),
             Waypoint(150.0, 0.0, 50.0, 20.0, ('u3',), 2.0),
             Waypoint(150.0, 0.0, 50.0, 22.0, ('u5',), 1.0),
             Waypoint(0.0, 0.0, 50.0, 38.0),
             Waypoint(0.0, 0.0, 0.0, 43.0))


def the_plan():
    plan = make_plan(WAYPOINTS, station=STATION, speed_mps=10.0)
    return dataclasses.replace(plan, users=USERS, mission_time_s=43.0)


def flown(turn=(150.0, 0.0), land=(0.0, 0.0), end_s=45.0):
    """
    Return the hand-made track, 1 Hz: the plan's path 1 s late.

    On the ground until 1 s, climb at 10 m/s to 50 m (6 s), east at 10 m/s to ``turn``,
    hover 3 s, back to above the station at 10 m/s, descend at 10 m/s to ``land``, stay.
    """
    turn = np.array([turn[0], turn[1], 50.0])
    top = np.array([0.0, 0.0, 50.0])
    legs = [(0.0, np.array([0.0, 0.0, 0.0])), (1.0, np.array([0.0, 0.0, 0.0])), (6.0, top)]
    out_s = np.linalg.norm(turn - top) / 10.0
    legs += [(6.0 + out_s, turn), (9.0 + out_s, turn), (9.0 + 2 * out_s, top)]
    down = np.array([land[0], land[1], 0.0])
    legs.append((legs[-1][0] + np.linalg.norm(down - top) / 10.0, down))
    legs.append((max(end_s, legs[-1][0]), down))
    times = np.array([t for t, _ in legs])
    points = np.array([p for _, p in legs])
    t = np.unique(np.concatenate([np.arange(0.0, end_s + 1e-9, 1.0), times]))
    t = t[t <= end_s]
    xyz = np.column_stack([np.interp(t, times, points[:, k]) for k in range(3)])
    return Track(t, xyz)


def check(track, **kwargs):
    kwargs.setdefault('acceptance_radius_m', ACCEPT_M)
    kwargs.setdefault('tolerance_m', TOL_M)
    return check_flight(the_plan(), track, LosIndex(TOWER), **kwargs)


@pytest.fixture(scope='module')
def report():
    return check(flown())


def by_id(report):
    return {u.user_id: u for u in report.users}


# -- Brute force ---------------------------------------------------------------------------


def sampled_los_blocked(a, b, cuboids, samples=2001):
    """
    Return, per UAV position a_i, whether a point of a_i-b (sampled) is inside a cuboid.

    Inside: the point satisfies the cuboid's inequalities |along| <= length / 2, |across|
    <= width / 2 (in its turned frame) and base <= z <= top.
    """
    s = np.linspace(0.0, 1.0, samples)[None, :, None]
    p = a[:, None, :] + s * (b - a[:, None, :])
    blocked = np.zeros(len(a), dtype=bool)
    for k in range(len(cuboids)):
        c, sn = math.cos(cuboids.yaw_rad[k]), math.sin(cuboids.yaw_rad[k])
        rx = p[..., 0] - cuboids.center_xy_m[k, 0]
        ry = p[..., 1] - cuboids.center_xy_m[k, 1]
        along, across = c * rx + sn * ry, -sn * rx + c * ry
        inside = ((np.abs(along) <= cuboids.length_m[k] / 2.0)
                  & (np.abs(across) <= cuboids.width_m[k] / 2.0)
                  & (p[..., 2] >= cuboids.base_m[k]) & (p[..., 2] <= cuboids.top_m[k]))
        blocked |= inside.any(axis=1)
    return blocked


def brute_first_service(track, u, cuboids, dt=0.005, samples=2001, batch=100):
    """Return the first time on a ``dt`` grid at which the track serves ``u``, or None."""
    t = np.arange(track.t_s[0], track.t_s[-1] + dt / 2, dt)
    xyz = np.column_stack([np.interp(t, track.t_s, track.xyz_m[:, k]) for k in range(3)])
    target = np.array(u.position_m)
    near = np.flatnonzero(np.linalg.norm(xyz - target, axis=1) <= u.d_max_m)
    for start in range(0, near.size, batch):        # in time order, up to the first one
        idx = near[start:start + batch]
        clear = ~sampled_los_blocked(xyz[idx], target, cuboids, samples)
        if clear.any():
            return float(t[idx[np.argmax(clear)]])
    return None


# -- Users ---------------------------------------------------------------------------------


def test_line_of_sight_opens_at_the_hand_computed_time(report):
    u1 = by_id(report)['u1']
    # At x = 90 on the east leg, flown from x = 0 at 6 s at 10 m/s: 15 s.
    assert u1.served and u1.t_first_s == pytest.approx(6.0 + X_U1 / 10.0, abs=1e-3)
    assert np.allclose(u1.first_xyz_m, (X_U1, 0.0, 50.0), atol=2e-3)
    assert u1.lag_s == pytest.approx(15.0 - 14.001, abs=1e-3)
    assert u1.planned_t_s == 14.001 and u1.en_route


def test_distance_limited_service_times_by_hand(report):
    users = by_id(report)
    assert users['u2'].t_first_s == pytest.approx(6.0 + X_U2 / 10.0, abs=1e-3)
    # u3 and u5 come into range before the stop: the plan starts their service on arrival.
    for uid, planned in (('u3', 20.0), ('u5', 22.0)):
        assert users[uid].t_first_s == pytest.approx(6.0 + X_U35 / 10.0, abs=1e-3)
        assert users[uid].lag_s == pytest.approx(6.0 + X_U35 / 10.0 - planned, abs=1e-3)
        # In range from X_U35 east, over the 3 s hover, and back to X_U35 west.
        assert users[uid].longest_service_s == pytest.approx(
            3.0 + 2 * (150.0 - X_U35) / 10.0, abs=0.11)
    # u4 is served on the ground at the station, from the first sample; the plan does not.
    assert users['u4'].served and users['u4'].t_first_s == 0.0
    assert users['u4'].lag_s is None and not users['u4'].planned_served
    assert not users['u6'].served and users['u6'].t_first_s is None
    assert users['u6'].longest_service_s == 0.0
    # The arrival at each one's waypoint (3 m before it, 1 s late) is the comparable time.
    assert [users[uid].point_lag_s for uid in ('u1', 'u2', 'u3', 'u5')] == pytest.approx(
        [0.7] * 4, abs=1e-9)
    assert users['u5'].t_at_point_s == pytest.approx(22.7)
    assert users['u4'].t_at_point_s is None and users['u6'].point_lag_s is None


def test_first_service_matches_the_brute_force_oracle(report):
    track = flown()
    for u in USERS:
        truth = brute_first_service(track, u, TOWER)
        got = by_id(report)[u.user_id].t_first_s
        if truth is None:
            assert got is None, u.user_id
        else:
            # The oracle's 5 ms grid and its sampled segments: within 0.02 s.
            assert got == pytest.approx(truth, abs=0.02), u.user_id


def test_brute_force_with_a_turned_box_and_a_zigzag_track():
    # A low zigzag south of the tower past a 25 m kiosk turned by 0.6 rad: a is first
    # served where the kiosk stops hiding it (34 m away, d_max 60 m), b and d at their
    # d_max, c (behind the tower) never.
    kiosk = CuboidSet(np.array([[40.0, 20.0], [100.0, -60.0]]), np.array([40.0, 16.0]),
                      np.array([20.0, 8.0]), np.array([0.0, 0.6]), np.array([0.0, 0.0]),
                      np.array([100.0, 25.0]), ('tower', 'kiosk'))
    t = np.arange(0.0, 61.0, 1.0)
    rng = np.random.default_rng(7)
    xy = np.column_stack([np.linspace(-20.0, 180.0, t.size),
                          np.cumsum(rng.uniform(-6.0, 6.0, t.size)) - 40.0])
    track = Track(t, np.column_stack([xy, 20.0 + 10.0 * np.sin(t / 5.0)]))
    users = (user('a', 0.5, (106.0, -70.0), 60.0, 1.0, (0, 0, 0)),
             user('b', 0.5, (92.0, -68.0), 50.0, 1.0, (0, 0, 0)),
             user('c', 0.5, (50.0, 40.0), 90.0, 1.0, (0, 0, 0)),
             user('d', 0.5, (110.0, -52.0), 50.0, 1.0, (0, 0, 0)))
    plan = dataclasses.replace(the_plan(), users=users)
    got = check_flight(plan, track, LosIndex(kiosk), acceptance_radius_m=2.0, tolerance_m=0.0)
    for u, check_u in zip(users, got.users):
        truth = brute_first_service(track, u, kiosk, dt=0.005, samples=1001)
        assert (truth is None) == (check_u.t_first_s is None), u.user_id
        if truth is not None:
            assert check_u.t_first_s == pytest.approx(truth, abs=0.02), u.user_id
    a = got.users[0]
    assert np.linalg.norm(np.array(a.first_xyz_m) - (106.0, -70.0, 0.0)) < 40.0
    assert got.users[2].t_first_s is None


def test_without_densification_the_8_m_window_is_skipped():
    # Only the 1 Hz samples: x = 90 is blocked (the segment touches the edge), x = 100 out
    # of range, on the way out and back: u1 looks never served.
    coarse = by_id(check(flown(), sample_step_m=1000.0))['u1']
    assert not coarse.served and coarse.t_first_s is None
    fine = by_id(check(flown(), sample_step_m=0.5))['u1']
    assert fine.t_first_s == pytest.approx(15.0, abs=1e-3)


# -- Waypoints -----------------------------------------------------------------------------


def test_waypoints_reached_at_the_hand_computed_times(report):
    # Each is first within 3 m 0.3 s before the track passes it (10 m/s), 1 s late: lag 0.7
    # s. The second waypoint at (150, 0, 50) is reached when the first's 2 s hold is over;
    # the point above the station the second time on the way back.
    assert [w.index for w in report.waypoints] == [1, 2, 3, 4, 5, 6]
    assert all(w.reached for w in report.waypoints)
    assert [w.lag_s for w in report.waypoints] == pytest.approx([0.7] * 6, abs=1e-9)
    assert [w.closest_m for w in report.waypoints] == pytest.approx(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], abs=1e-9)
    assert [w.t_closest_s for w in report.waypoints] == pytest.approx(
        [6.0, 15.001, 16.587, 21.0, 22.7, 39.0], abs=1e-9)
    assert report.waypoints[3].dwell_s == 2.0 and report.waypoints[3].t_reached_s == 20.7


def test_a_waypoint_missed_by_a_known_distance():
    # The track turns at (146, 3, 50): the far waypoint (150, 0, 50) is 5 m from it (the
    # projection onto the leg from (0, 0, 50) falls past its end).
    got = check(flown(turn=(146.0, 3.0)))
    far = [w for w in got.waypoints if w.xyz_m == (150.0, 0.0, 50.0)]
    assert [w.closest_m for w in far] == pytest.approx([5.0, 5.0], abs=1e-9)
    assert not any(w.reached for w in far)
    assert all(w.t_reached_s is None and w.lag_s is None for w in far)
    assert np.allclose(far[0].closest_xyz_m, (146.0, 3.0, 50.0))
    assert got.waypoints[-1].reached                  # above the station, on the way back
    assert '| NO |' in got.table()
    # With a 5 m tolerance they count as reached.
    loose = check(flown(turn=(146.0, 3.0)), tolerance_m=3.0)
    assert all(w.reached for w in loose.waypoints)


def test_closest_distances_match_a_fine_sampling():
    track = flown(turn=(146.0, 3.0))
    got = check(track)
    t = np.arange(0.0, track.t_s[-1], 0.001)
    xyz = np.column_stack([np.interp(t, track.t_s, track.xyz_m[:, k]) for k in range(3)])
    for w in got.waypoints:
        dist = np.linalg.norm(xyz - np.array(w.xyz_m), axis=1)
        assert w.closest_m <= dist.min() + 1e-9
        assert w.closest_m == pytest.approx(dist.min(), abs=0.01)


def test_reached_events_map_to_waypoints_by_the_mission_layout():
    plan = the_plan()
    n = len(plan.waypoints)
    assert waypoint_of_item(plan, 'px4') == {k + 1: k for k in range(1, n - 1)}
    assert waypoint_of_item(plan, 'ardupilot') == {k + 2: k for k in range(1, n - 1)}
    # The items themselves: those seqs are the NAV_WAYPOINTs at the waypoints' heights.
    items = mission_items_from_plan(plan, profile='ardupilot')
    for seq, index in waypoint_of_item(plan, 'ardupilot').items():
        assert items[seq].command == 16 and items[seq].z == pytest.approx(
            plan.waypoints[index].z_m)
    events = [(0, 5.9), (1, 6.0), (2, 6.05), (3, 14.8), (3, 30.0), (7, 38.8), (8, 44.0),
              (42, 50.0)]
    got = check(flown(), reached=events)
    assert [w.seq for w in got.waypoints] == [2, 3, 4, 5, 6, 7]
    assert [w.t_event_s for w in got.waypoints] == [6.05, 14.8, None, None, None, 38.8]
    assert got.waypoints[1].event_lag_s == pytest.approx(14.8 - 14.001)
    assert got.t_takeoff_event_s == 5.9 and got.t_end_event_s == 44.0
    assert got.unmatched_events == ((1, 6.0), (42, 50.0))
    # ArduPilot: the same events are one item later.
    ardu = check(flown(), reached={3: 6.05, 4: 14.8}, profile='ardupilot')
    assert [w.t_event_s for w in ardu.waypoints[:2]] == [6.05, 14.8]
    assert ardu.t_takeoff_event_s is None
    with pytest.raises(InvalidInputError, match='reached event 0: seq'):
        check(flown(), reached=[(-1, 3.0)])
    with pytest.raises(InvalidInputError, match='reached event 1: expected'):
        check(flown(), reached=[(2, 3.0), 5])


# -- Time and landing ----------------------------------------------------------------------


def test_mission_time_and_landing(report):
    assert report.planned_mission_time_s == 43.0
    assert report.t_liftoff_s == 2.0            # the first sample off the ground (10 m)
    assert report.t_landed_s == 44.0 and report.flown_time_source == 'landed'
    assert report.flown_mission_time_s == 44.0
    assert report.mission_time_ratio == pytest.approx(44.0 / 43.0)
    assert report.landing_offset_m == 0.0 and report.landing_height_m == 0.0
    assert report.landed_on_station


def test_landing_3_m_off_the_station():
    got = check(flown(land=(3.0, 0.0), end_s=48.0))
    assert got.landing_offset_m == pytest.approx(3.0)
    assert got.landing_height_m == pytest.approx(0.0)
    assert not got.landed_on_station
    assert check(flown(land=(3.0, 0.0)), landing_tolerance_m=3.5).landed_on_station
    assert 'NOT on the station' in got.table()


def test_a_track_that_ends_in_the_air():
    got = check(flown(end_s=30.0))
    assert got.t_landed_s is None and got.flown_time_source == 'last sample'
    assert got.flown_mission_time_s == 30.0
    assert got.landing_height_m == pytest.approx(50.0) and not got.landed_on_station


# -- Output --------------------------------------------------------------------------------


def test_table_and_json(report):
    text = report.table()
    assert '### Waypoints' in text and '### Users' in text
    assert '| u1 | 0.90 | yes | 14.0 | 15.0 | +1.0 | 14.7 | +0.7 | 0 | 0.7 |' in text
    assert '| u6 | 0.40 | no | not planned | never | - | - | - | 0 | 0.0 |' in text
    assert 'mission time: planned 43.0 s, flown 44.0 s (landed, x1.023)' in text
    assert '0.00 m from the station' in text
    data = json.loads(json.dumps(report.to_json_dict(), allow_nan=False))
    assert data['flown_mission_time_s'] == 44.0
    assert data['users'][0]['user_id'] == 'u1' and data['users'][0]['served'] is True
    assert data['waypoints'][3]['t_reached_s'] == 20.7
    assert data['waypoints'][0]['xyz_m'] == [0.0, 0.0, 50.0]


def test_invalid_arguments_are_named():
    with pytest.raises(InvalidInputError, match='acceptance_radius_m'):
        check(flown(), acceptance_radius_m=-1.0)
    with pytest.raises(InvalidInputError, match='sample_step_m'):
        check(flown(), sample_step_m=0.0)
    with pytest.raises(InvalidInputError, match='vehicle profile'):
        check(flown(), profile='apm')


# -- Track ---------------------------------------------------------------------------------


def test_track_validation():
    with pytest.raises(InvalidInputError, match='at least 2 samples'):
        Track([0.0], [[0.0, 0.0, 0.0]])
    with pytest.raises(InvalidInputError, match='must not decrease: sample 2'):
        Track([0.0, 1.0, 0.5], np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match='track xyz_m must hold finite'):
        Track([0.0, 1.0], [[0.0, 0.0, 0.0], [math.nan, 0.0, 0.0]])
    with pytest.raises(InvalidInputError, match='one row per sample'):
        Track([0.0, 1.0, 2.0], np.zeros((2, 3)))
    with pytest.raises(InvalidInputError, match=r'track xyz_m must be a \(n, 3\) array'):
        Track([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match='track lat_deg'):
        Track.from_geodetic([0.0, 1.0], [47.0, 95.0], [8.0, 8.0], [500.0, 500.0], ORIGIN)
    with pytest.raises(InvalidInputError, match='track rel_alt_m'):
        Track.from_relative([0.0, 1.0], [47.0, 47.0], [8.0, 8.0], [1.0], ORIGIN, 0.0)
    track = Track([0.0, 1.0, 1.0], np.zeros((3, 3)))             # equal times are fine
    assert not track.t_s.flags.writeable


def enu_track():
    """Return a 2 km square's worth of ENU samples, 0 .. 120 m high."""
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(-2000.0, 2000.0, 200), rng.uniform(-2000.0, 2000.0, 200),
                           rng.uniform(0.0, 120.0, 200)])
    return np.arange(200.0), xyz


def test_geodetic_round_trip_within_1_mm():
    t, xyz = enu_track()
    lat, lon, _ = enu_to_geodetic(xyz[:, 0], xyz[:, 1], xyz[:, 2], ORIGIN)
    # The mission's convention (MAV_FRAME_GLOBAL_INT): altitude = map z + origin altitude.
    back = Track.from_geodetic(t, lat, lon, xyz[:, 2] + ORIGIN.alt_m, ORIGIN)
    assert np.abs(back.xyz_m - xyz).max() < 1e-3
    station_z = 2.5
    rel = Track.from_relative(t, lat, lon, xyz[:, 2] - station_z, ORIGIN, station_z)
    assert np.abs(rel.xyz_m - xyz).max() < 1e-3


def test_geodetic_round_trip_of_ellipsoidal_heights_near_the_origin():
    # enu_to_geodetic's own (ellipsoidal) height: the same within 1 mm near the origin; far
    # away it is above the map z by the Earth's curvature, d^2 / 2R (0.31 m at 2 km), which
    # the mission's altitudes do not have (core/mission.py).
    t, xyz = enu_track()
    near = xyz * np.array([0.02, 0.02, 1.0])               # within 40 m
    lat, lon, alt = enu_to_geodetic(near[:, 0], near[:, 1], near[:, 2], ORIGIN)
    assert np.abs(Track.from_geodetic(t, lat, lon, alt, ORIGIN).xyz_m - near).max() < 1e-3
    lat, lon, alt = enu_to_geodetic(xyz[:, 0], xyz[:, 1], xyz[:, 2], ORIGIN)
    back = Track.from_geodetic(t, lat, lon, alt, ORIGIN)
    curvature = np.hypot(xyz[:, 0], xyz[:, 1]) ** 2 / (2 * 6.371e6)
    assert np.allclose(back.xyz_m[:, 2] - xyz[:, 2], curvature, rtol=0.01, atol=1e-3)
    assert np.abs(back.xyz_m[:, :2] - xyz[:, :2]).max() < 1e-3


def test_mission_items_read_back_as_the_plan_waypoints():
    plan = the_plan()
    items = mission_items_from_plan(plan)
    wp = [item for item in items if item.command == 16]
    track = Track.from_relative(np.arange(len(wp), dtype=float), [i.x / 1e7 for i in wp],
                                [i.y / 1e7 for i in wp], [i.z for i in wp], plan.origin,
                                plan.station_m[2])
    want = np.array([w.position() for w in plan.waypoints[1:-1]])
    assert np.abs(track.xyz_m - want).max() < 0.01       # degE7 rounding: 5.6 mm


# -- Flight record file --------------------------------------------------------------------


def record_of(track, **fields):
    lat, lon, _ = enu_to_geodetic(track.xyz_m[:, 0], track.xyz_m[:, 1], track.xyz_m[:, 2],
                                  ORIGIN)
    values = {'autopilot': 'px4', 't_s': track.t_s, 'lat_deg': lat, 'lon_deg': lon,
              'alt_amsl_m': track.xyz_m[:, 2] + ORIGIN.alt_m, 'rel_alt_m': track.xyz_m[:, 2],
              'events': [('current', 0, 1.0), ('reached', 2, 6.0), ('reached', 3, 14.8),
                         ('end', -1, 45.0)],
              'battery': {'voltage_v': [16.8, 16.1], 'remaining_pct': [100, None],
                          'model': 'sitl'}}
    values.update(fields)
    return FlightRecord(**values)


def test_flight_record_round_trip(tmp_path):
    track = flown()
    path = tmp_path / 'flight.json'
    write_flight_json(path, record_of(track))
    data = json.loads(path.read_text())
    assert data['format_version'] == 1 and data['autopilot'] == 'px4'
    assert data['events'][1] == ['reached', 2, 6.0]
    back = read_flight_json(path)
    assert np.array_equal(back.t_s, track.t_s)
    assert back.reached_events() == [(2, 6.0), (3, 14.8)]
    assert back.battery['remaining_pct'] == [100, None]
    assert np.abs(back.track(ORIGIN, 0.0).xyz_m - track.xyz_m).max() < 1e-3
    assert np.abs(back.track(ORIGIN, altitude='amsl').xyz_m - track.xyz_m).max() < 1e-3
    got = check(back.track(ORIGIN, 0.0), reached=back.reached_events(),
                profile=back.autopilot)
    assert got.waypoints[1].t_event_s == 14.8
    with pytest.raises(InvalidInputError, match='needs the station'):
        back.track(ORIGIN)


def _write(tmp_path, data):
    path = tmp_path / 'bad.json'
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


@pytest.mark.parametrize('change, message', [
    ({'format_version': 2}, 'format_version must be 1'),
    ({'autopilot': 'apm'}, "autopilot must be one of 'px4', 'ardupilot'"),
    ({'lat_deg': 'north'}, 'lat_deg must be a list of numbers'),
    ({'t_s': [0.0, 2.0, 1.0]}, r't_s must not decrease: t_s\[2\]'),
    ({'t_s': [0.0]}, 't_s must have at least 2 samples'),
    ({'rel_alt_m': [0.0, 1.0, 2.0]}, r'rel_alt_m must have one value per sample of t_s \(2\)'),
    ({'lon_deg': [8.0, 190.0]}, r'lon_deg\[1\] must be a finite number in \[-180, 180\] deg'),
    ({'alt_amsl_m': [500.0, True]}, r'alt_amsl_m\[1\] must be a number, got True'),
    ({'alt_amsl_m': [500.0, '501']}, r"alt_amsl_m\[1\] must be a number, got '501'"),
    ({'events': [['reached', 2]]}, r'events\[0\] must be \[kind, seq, t_s\]'),
    ({'events': [['', 2, 1.0]]}, r'events\[0\] kind must be a non-empty string'),
    ({'events': [['reached', 2.5, 1.0]]}, r'events\[0\] seq must be an integer'),
    ({'events': [['reached', 2, None]]}, r'events\[0\] t_s must be a finite number'),
    ({'events': {}}, 'events must be a list'),
    ({'battery': []}, 'battery must be an object'),
    ({'battery': {'v': [1.0, 'x']}}, 'battery.v must hold finite numbers or nulls'),
    ({'battery': {'v': {'a': 1}}}, 'battery.v must be a number'),
    ({'extra': 1}, "unknown key 'extra'"),
    ({'t_s': None}, 't_s must be a list of numbers'),
])
def test_flight_record_errors_name_the_field(tmp_path, change, message):
    data = {'format_version': 1, 'autopilot': 'ardupilot', 't_s': [0.0, 1.0],
            'lat_deg': [47.0, 47.0], 'lon_deg': [8.0, 8.0], 'alt_amsl_m': [500.0, 510.0],
            'rel_alt_m': [0.0, 10.0], 'events': [['reached', 1, 0.5]], 'battery': {}}
    read_flight_json(_write(tmp_path, data))                  # the unchanged one is fine
    data.update(change)
    path = _write(tmp_path, data)
    with pytest.raises(InvalidInputError, match=f'flight record {path}: {message}'):
        read_flight_json(path)


def test_flight_record_file_errors(tmp_path):
    with pytest.raises(InvalidInputError, match='cannot read'):
        read_flight_json(tmp_path / 'none.json')
    with pytest.raises(InvalidInputError, match='not valid JSON'):
        read_flight_json(_write(tmp_path, '{"t_s": [0, '))
    with pytest.raises(InvalidInputError, match='expected an object'):
        read_flight_json(_write(tmp_path, [1, 2]))
    with pytest.raises(InvalidInputError, match="missing key 'rel_alt_m'"):
        read_flight_json(_write(tmp_path, {'format_version': 1, 'autopilot': 'px4',
                                           't_s': [0, 1], 'lat_deg': [0, 0], 'lon_deg': [0, 0],
                                           'alt_amsl_m': [0, 0]}))
    minimal = {'format_version': 1, 'autopilot': 'px4', 't_s': [0, 1], 'lat_deg': [0, 0],
               'lon_deg': [0, 0], 'alt_amsl_m': [0, 0], 'rel_alt_m': [0, 0]}
    got = read_flight_json(_write(tmp_path, minimal))        # events and battery optional
    assert got.events == () and got.battery == {}
    # Events as objects, as the flight helper's FlightResult.to_json_dict writes them.
    minimal['events'] = [{'kind': 'reached', 'seq': 2, 't_s': 0.5}, ['current', 3, 0.6]]
    got = read_flight_json(_write(tmp_path, minimal))
    assert got.events == (('reached', 2, 0.5), ('current', 3, 0.6))
    assert json.loads(json.dumps(got.to_json_dict()))['events'][0] == ['reached', 2, 0.5]
