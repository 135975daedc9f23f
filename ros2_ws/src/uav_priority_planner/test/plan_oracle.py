"""
Independent checks for tests: a brute-force LoS oracle and a plan checker.

The LoS oracle samples the segment densely and tests each sample against every obstacle (a
cuboid, or a convex piece of a footprint) with shapely's point-in-polygon and the height
range: it shares no code with the exact test.
"""

import math

import numpy as np
import shapely


def sampled_blocked(a, b, obstacles, samples: int = 4001, shrink_m: float = 0.0) -> bool:
    """Return True if a sample of segment a-b lies inside an obstacle (shrunk by shrink_m)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    s = np.linspace(0.0, 1.0, samples)
    pts = a + s[:, None] * (b - a)
    for poly, z0, z1 in zip(obstacles.footprints(), obstacles.base_m, obstacles.top_m):
        if shrink_m:
            poly = poly.buffer(-shrink_m)
            z0, z1 = z0 + shrink_m, z1 - shrink_m
            if poly.is_empty:
                continue
        zin = (pts[:, 2] >= z0) & (pts[:, 2] <= z1)
        if zin.any() and shapely.intersects_xy(poly, pts[zin, 0], pts[zin, 1]).any():
            return True
    return False


def check_plan(plan, obstacles, users, speed_tol_s: float = 1e-6) -> None:
    """
    Assert that a plan is self-consistent and physically valid, recomputing everything.

    - station first and last, times non-decreasing and equal to distance / speed plus the
      hovering at the waypoints before; each waypoint hovers for the dwell times of the
      users served there at a stop, and a user with a dwell time is never served en route;
    - each served user: its service point is a waypoint (or on the path), within d_max of
      the user, with no sample of the UAV-user segment inside an obstacle (a CuboidSet or
      the exact PrismSet) shrunk by 1 cm;
    - objective = sum w^iw t over served users; mission_time = last waypoint time;
      feasible implies mission_time <= t_max.
    """
    wps = plan.waypoints
    st = np.array(plan.station_m)
    assert np.allclose(wps[0].position(), st) and np.allclose(wps[-1].position(), st)
    assert wps[0].t_s == 0.0
    t = 0.0
    for prev, cur in zip(wps[:-1], wps[1:]):
        t += prev.dwell_s + np.linalg.norm(cur.position() - prev.position()) / plan.speed_mps
        assert math.isclose(cur.t_s, t, rel_tol=1e-9, abs_tol=speed_tol_s), (cur, t)
    assert math.isclose(plan.mission_time_s, wps[-1].t_s, rel_tol=1e-9)
    by_id = {u.user_id: u for u in users}
    en_route = {pu.user_id for pu in plan.users if pu.served and pu.en_route}
    for w in wps:
        at_stop = sum(by_id[uid].dwell_s for uid in w.serves if uid not in en_route)
        assert math.isclose(w.dwell_s, at_stop, abs_tol=1e-9), (w, at_stop)
    assert all(by_id[uid].dwell_s == 0.0 for uid in en_route), 'a dwell served en route'
    served_at = {}
    for w in wps:
        for uid in w.serves:
            assert uid not in served_at, f'{uid} served twice'
            served_at[uid] = w
    objective = 0.0
    for pu in plan.users:
        user = by_id[pu.user_id]
        if not pu.served:
            assert pu.reason, f'{pu.user_id}: unserved without a reason'
            assert pu.user_id not in served_at
            continue
        w = served_at[pu.user_id]
        assert math.isclose(w.t_s, pu.t_s, rel_tol=1e-9, abs_tol=1e-9)
        assert np.allclose(w.position(), pu.service_xyz_m, atol=1e-9)
        d = np.linalg.norm(w.position() - user.position())
        assert d <= pu.d_max_m + 1e-9, f'{pu.user_id}: {d} m > d_max {pu.d_max_m} m'
        assert not sampled_blocked(w.position(), user.position(), obstacles, shrink_m=0.01), \
            f'{pu.user_id}: no line of sight from its service point'
        objective += pu.w ** plan.iw * pu.t_s
    assert math.isclose(objective, plan.objective, rel_tol=1e-9, abs_tol=1e-9)
    if plan.feasible:
        assert plan.mission_time_s <= plan.t_max_s
