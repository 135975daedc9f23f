"""
Brute force of the fleet problem at fixed service points: every assignment, every order.

For tiny instances (n <= 7 users, a few vehicles) with one service point per user and
vehicle: each vehicle climbs from its station, flies straight legs at its speed between the
points (all at its altitude), hovers each user's dwell, returns and descends. The optimum
of sum w t over every assignment of users to vehicles and every order of each route, with
every route within its vehicle's T_max. A helper of the tests, written apart from the
solver (no kernel, no travel model).
"""

import itertools
import math

import numpy as np


def route_time(order, points, weights, dwell, station, altitude, speed, climb_mps):
    """Return (sum w t, mission time) of one route flying ``order`` [s]."""
    climb = (altitude - station[2]) / climb_mps
    above = np.array([station[0], station[1], altitude])
    t = climb
    prev = above
    latency = 0.0
    for u in order:
        t += float(np.linalg.norm(points[u] - prev)) / speed
        latency += weights[u] * t
        t += dwell[u]
        prev = points[u]
    if order:
        t += float(np.linalg.norm(above - prev)) / speed
    return latency, (t + climb if order else 0.0)


def brute_force(vehicles, points, weights, dwell):
    """
    Return (objective, routes) of the best fleet plan, or (inf, None) if none fits.

    Parameters
    ----------
    vehicles
        Per vehicle a dict: station (3,), altitude, speed, climb_mps, t_max.
    points
        Per vehicle an (n, 3) array: its point of each user.
    weights, dwell
        Per user: w^I_w and the dwell time [s].

    """
    n = len(weights)
    best, best_routes = math.inf, None
    cache = {}
    for assignment in itertools.product(range(len(vehicles)), repeat=n):
        total = 0.0
        routes = []
        for k, v in enumerate(vehicles):
            users = tuple(u for u in range(n) if assignment[u] == k)
            if (k, users) not in cache:
                found = (math.inf, None)
                for order in itertools.permutations(users):
                    lat, mission = route_time(order, points[k], weights, dwell, v['station'],
                                              v['altitude'], v['speed'], v['climb_mps'])
                    if mission <= v['t_max'] and lat < found[0]:
                        found = (lat, order)
                cache[k, users] = found
            lat, order = cache[k, users]
            total += lat
            routes.append(order)
        if total < best:
            best, best_routes = total, routes
    return best, best_routes
