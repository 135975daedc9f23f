"""
Hand-made plans of the mission, mission-file and message-conversion tests.

:func:`tiny_plan` is the five-waypoint plan whose MAVLink items the mission tests compute by
hand; :func:`make_plan` builds a plan around other waypoints, :func:`dwell_plan` the tiny plan
with service dwell times; :func:`dwell_tour_plan` is the plan ``build_plan`` makes of a
hand-made tour with stops, en-route users and dwell times (its times worked out below);
:func:`clear_map` writes the map they fly over.
A helper of the tests (not a test file): import it by name, the package tests' conftest.py
puts this folder on sys.path.
"""

import dataclasses
import math
import struct
import types

import numpy as np
from uav_priority_planner.core.config import LinkConfig, load_config
from uav_priority_planner.core.frames import GeodeticOrigin
from uav_priority_planner.core.maps.cuboid_json import write_cuboid_json
from uav_priority_planner.core.obstacles import CuboidSet, ObstacleMap
from uav_priority_planner.core.optimize.problem import Problem, Vehicle
from uav_priority_planner.core.optimize.tour import Tour
from uav_priority_planner.core.plan import Plan, PlannedUser, Waypoint
from uav_priority_planner.core.planning import build_plan
from uav_priority_planner.core.users import GroundUser

ORIGIN = GeodeticOrigin(47.0, 8.0, 500.0)
STATION = (0.0, 0.0, 2.5)


def make_plan(waypoints, station=STATION, speed_mps=12.5, origin=ORIGIN) -> Plan:
    """Return a plan with these waypoints and one served user, u1."""
    user = PlannedUser(user_id='u1', w=0.8, position_m=(100.0, 0.0, 0.0), d_max_m=80.0,
                       served=True, t_s=13.0, service_xyz_m=(100.0, 0.0, 52.5))
    return Plan(origin=origin, altitude_m=50.0, speed_mps=speed_mps, t_max_s=600.0, iw=0.5,
                station_m=station, link=LinkConfig(), waypoints=tuple(waypoints),
                users=(user,), objective=0.8, mission_time_s=60.0, feasible=True)


def tiny_plan(**kwargs) -> Plan:
    """Return a five-waypoint plan serving u1 at (100, 0, 52.5) m, the items' hand example."""
    return make_plan([Waypoint(0.0, 0.0, 2.5, 0.0),
                      Waypoint(0.0, 0.0, 52.5, 5.0),
                      Waypoint(100.0, 0.0, 52.5, 13.0, ('u1',)),
                      Waypoint(100.0, 200.0, 62.5, 30.0),
                      Waypoint(0.0, 0.0, 2.5, 60.0)], **kwargs)


def clear_map(folder, origin: GeodeticOrigin = ORIGIN) -> str:
    """
    Write the map these plans fly over: two 1 m kerbs at (-150, -150) and (250, 250) m.

    A cuboid JSON file in ``origin``'s frame, for the commands that check a plan over
    its map before it leaves (``export``, ``upload``): every plan here keeps far more than
    the clearance from both, and lies within the map's extent.
    """
    cub = CuboidSet(np.array([(-150.0, -150.0), (250.0, 250.0)]), np.full(2, 2.0),
                    np.full(2, 2.0), np.zeros(2), np.zeros(2), np.ones(2), ('kerb/0', 'kerb/1'))
    return str(write_cuboid_json(ObstacleMap(origin, cub, 'kerbs'),
                                 f'{folder}/kerbs.cuboids.json'))


def f32(value: float) -> float:
    """Return ``value`` rounded to float32, as a MAVLink float field holds it."""
    return struct.unpack('<f', struct.pack('<f', value))[0]


def dwell_plan(*dwells) -> Plan:
    """Return the tiny plan with ``dwells`` at its airborne waypoints 1, 2, 3."""
    wps = list(tiny_plan().waypoints)
    for index, dwell in enumerate(dwells, start=1):
        wps[index] = dataclasses.replace(wps[index], dwell_s=dwell)
    return make_plan(wps)


# A hand-made tour: station (0, 0, 0), altitude 50 m, 10 m/s, so 5 s of climb. Stops at
# P1 = (100, 0, 50) for a (dwell 2.4 s) then c (3 s), and at P2 = (100, 100, 50) for d (no
# dwell) and e (1.5 s); b is served en route at (50, 0, 50), g en route at P1 as the UAV
# arrives there; f has no service area. Times by hand: b at 5 + 50/10 = 10 s, a and g at
# 5 + 100/10 = 15 s, c after a's dwell at 17.4 s, the UAV leaves P1 at 20.4 s, d and e at
# 20.4 + 10 = 30.4 s (d has no dwell: both start at once), it leaves P2 at 31.9 s and is
# above the station 100 sqrt(2) / 10 s later, on the ground 5 s after that.
P1, P2 = (100.0, 0.0, 50.0), (100.0, 100.0, 50.0)
BACK_S = 31.9 + 10.0 * math.sqrt(2.0)
DWELL_USERS = (GroundUser('a', 100.0, 0.0, 0.0, 0.9, 2.4),
               GroundUser('b', 50.0, 10.0, 0.0, 0.2),
               GroundUser('c', 100.0, 5.0, 0.0, 0.8, 3.0),
               GroundUser('d', 100.0, 100.0, 0.0, 0.7),
               GroundUser('e', 100.0, 105.0, 0.0, 0.6, 1.5),
               GroundUser('f', 900.0, 900.0, 0.0, 0.5, 4.0),
               GroundUser('g', 105.0, 0.0, 0.0, 0.1))


def dwell_tour_plan() -> Plan:
    """Return the plan that build_plan makes of the hand-made tour above."""
    areas = [types.SimpleNamespace(user=u, d_max_m=80.0, empty=u.user_id == 'f',
                                   reason='no service area' if u.user_id == 'f' else None)
             for u in DWELL_USERS]
    servable = [a for a in areas if a.user.user_id != 'f']    # indices 0..5: a b c d e g
    tour = Tour(path_m=np.array([(0.0, 0.0, 50.0), P1, P1, P2, P2, (0.0, 0.0, 50.0)]),
                stop_users=(0, 2, 3, 4),
                service={0: (15.0, P1, False), 1: (10.0, (50.0, 0.0, 50.0), True),
                         2: (17.4, P1, False), 3: (30.4, P2, False), 4: (30.4, P2, False),
                         5: (15.0, P1, True)},
                objective=1.0, mission_time_s=BACK_S + 5.0,
                vertex_t_s=np.array([5.0, 15.0, 17.4, 30.4, 30.4, BACK_S]),
                stop_vertices=(1, 2, 3, 4))
    config = load_config(None, {'uav.speed_mps': 10.0})
    problem = Problem(servable, Vehicle((0.0, 0.0, 0.0), 50.0, 10.0, config.uav.t_max_s),
                      config.planner.iw, None)
    return build_plan(types.SimpleNamespace(origin=ORIGIN), areas, problem,
                      types.SimpleNamespace(tour=tour, feasible=True), config)
