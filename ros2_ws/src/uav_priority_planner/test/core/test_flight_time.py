"""
The autopilot time model against hand-computed legs and a simulated point mass.

Hand-computed: a 50 m take-off, two 100 m legs with a U-turn between them and the landing,
with ArduCopter's default parameters. Simulated: a point mass that accelerates at the leg's
acceleration up to the cruise speed and brakes at the last moment to the speed allowed at
the next waypoint, stepped at 1 ms (a second implementation of the trapezoid).
"""

import dataclasses
import math

import numpy as np
import pytest

from sample_plans import dwell_tour_plan
from uav_priority_planner.core.config import load_config
from uav_priority_planner.core.errors import ConfigError, InvalidInputError
from uav_priority_planner.core.flight_time import (
    AUTOPILOTS, FlightDynamics, retime_plan, waypoint_times)

OUT_AND_BACK = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 50.0], [100.0, 0.0, 50.0],
                         [0.0, 0.0, 50.0], [0.0, 0.0, 0.0]])


#: ArduCopter's default parameters without the fitted jerk limits and delays.
def _ardupilot(**changes) -> FlightDynamics:
    values = {'jerk_mps3': math.inf, 'jerk_z_mps3': math.inf, 'takeoff_extra_s': 0.0,
              'land_detect_s': 1.0}
    values.update(changes)
    return FlightDynamics.of('ardupilot', 5.0, **values)


def test_hand_computed_out_and_back_with_ardupilot_defaults():
    dyn = _ardupilot()
    t = waypoint_times(OUT_AND_BACK, np.zeros(5), dyn)
    # Take-off: 50 m at 2.5 m/s, 1 m/s^2 from and to rest: 20 s + 2 x 1.25 s.
    assert t[1] == pytest.approx(22.5)
    # 100 m at 5 m/s, 2.5 m/s^2, rest to rest (a U-turn): 20 s + 2 x 1 s, twice.
    assert t[2] - t[1] == pytest.approx(22.0) and t[3] - t[2] == pytest.approx(22.0)
    # Landing: 40 m at 1.5 m/s down to 0.5 m/s (26.667 + 0.75 + 0.333 s), 10 m at
    # 0.5 m/s (20 s), 1 s of land detection.
    assert t[4] - t[3] == pytest.approx(40 / 1.5 + 0.75 + 1 / 3 + 20.0 + 1.0)


def test_a_jerk_limit_lengthens_each_ramp():
    # 0 -> 5 m/s at 2.5 m/s^2 and 2 m/s^3: 5 / 2.5 + 2.5 / 2 = 3.25 s over 2.5 x 3.25 m,
    # twice; 100 - 16.25 m at cruise: 16.75 s.
    t = waypoint_times(OUT_AND_BACK, np.zeros(5), _ardupilot(jerk_mps3=2.0))
    assert t[2] - t[1] == pytest.approx(23.25)
    # At 1 m/s^3 the ramp never reaches 2.5 m/s^2 (a^2 / j = 6.25 > 5 m/s): 2 sqrt(5) s each,
    # over half as far as at cruise, so the leg takes 20 s + 2 sqrt(5) s.
    t = waypoint_times(OUT_AND_BACK, np.zeros(5), _ardupilot(jerk_mps3=1.0))
    assert t[2] - t[1] == pytest.approx(20.0 + 2.0 * math.sqrt(5.0))
    # 4 m never reaches 2.5 m/s^2 (a^2 / j = 6.25 m/s): each ramp to v takes 2 sqrt(v / j)
    # over v sqrt(v / j); the peak is 2^(2/3) m/s.
    short = np.array([[0, 0, 0], [0, 0, 50], [4, 0, 50], [0, 0, 50], [0, 0, 0]], dtype=float)
    t = waypoint_times(short, np.zeros(5), _ardupilot(jerk_mps3=1.0))
    assert t[2] - t[1] == pytest.approx(4.0 * math.sqrt(2.0 ** (2.0 / 3.0)), rel=1e-6)


def test_a_dwell_is_added_and_a_short_leg_is_a_triangle():
    dyn = _ardupilot()
    xyz = np.array([[0, 0, 0], [0, 0, 50], [4, 0, 50], [0, 0, 50], [0, 0, 0]], dtype=float)
    t = waypoint_times(xyz, np.array([0.0, 0.0, 7.0, 0.0, 0.0]), dyn)
    assert t[2] - t[1] == pytest.approx(2.0 * math.sqrt(4.0 / 2.5))  # never at cruise speed
    assert t[3] - t[2] == pytest.approx(7.0 + 2.0 * math.sqrt(4.0 / 2.5))


def test_a_point_on_a_straight_leg_costs_nothing_and_a_turn_costs_less_than_a_stop():
    dyn = FlightDynamics.of('px4', 5.0, jerk_mps3=math.inf)
    base = waypoint_times(OUT_AND_BACK, np.zeros(5), dyn)[-1]
    mid = np.insert(OUT_AND_BACK, 2, [37.0, 0.0, 50.0], axis=0)
    assert waypoint_times(mid, np.zeros(6), dyn)[-1] == pytest.approx(base)
    bent = np.array([[0, 0, 0], [0, 0, 30], [100, 0, 30], [150, 100, 30], [0, 100, 30],
                     [0, 0, 30], [0, 0, 0]], dtype=float)  # a turn of 63 degrees at 2
    ideal = (100.0 + np.hypot(50.0, 100.0)) / 5.0
    through = waypoint_times(bent, np.zeros(7), dyn)
    held = np.zeros(7)
    held[2] = 1e-9  # a hold: the vehicle stops there
    stopped = waypoint_times(bent, held, dyn)
    assert 0.0 < through[3] - through[1] - ideal < stopped[3] - stopped[1] - ideal
    # Stopped: four ramps of (v - 0)^2 / (2 a v) = 5 / 6 s each (3 m/s^2, 5 m/s).
    assert stopped[3] - stopped[1] - ideal == pytest.approx(4.0 * 5.0 / 6.0)


def _simulate(xyz, dwell, dyn, dt=1e-3):
    """Fly the waypoints as a point mass, leg by leg (a second implementation)."""
    t_all = [0.0]
    # The speed allowed through each waypoint: as the model's (same rule), recomputed here.
    seg = np.diff(xyz, axis=0)
    n = len(xyz)
    through = np.zeros(n)
    for k in range(1, n - 1):
        a, b = seg[k - 1], seg[k]
        both_flat = abs(a[2]) < 1e-9 and abs(b[2]) < 1e-9
        if dwell[k] == 0 and both_flat:
            c = np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b)
            through[k] = dyn.speed_mps * max(c, 0.0) ** dyn.corner_exponent if c > 0 else 0.0
    through[-1] = min(dyn.land_speed_mps, dyn.descent_mps)  # touch-down speed
    t = 0.0
    for k in range(n - 1):
        length = float(np.linalg.norm(seg[k]))
        vertical = abs(seg[k, 2]) > 1e-9
        cruise = (dyn.climb_mps if seg[k, 2] > 0 else dyn.descent_mps) if vertical \
            else dyn.speed_mps
        accel = dyn.accel_z_mps2 if vertical else dyn.accel_mps2
        v, s, v_end = through[k], 0.0, through[k + 1]
        t += dwell[k]
        while s < length:
            # On the braking curve to v_end at the end of the leg, else speeding up.
            braking = math.sqrt(v_end * v_end + 2.0 * accel * (length - s))
            v = max(min(v + accel * dt, cruise, braking), accel * dt)
            s += v * dt
            t += dt
        t_all.append(t)
    return np.array(t_all)


def test_legs_agree_with_a_simulated_point_mass():
    dyn = FlightDynamics.of('px4', 6.0, takeoff_mps=3.0, land_speed_mps=1.5, land_slow_m=0.0,
                            land_detect_s=0.0, jerk_mps3=math.inf)
    xyz = np.array([[0, 0, 0], [0, 0, 40], [80, 0, 40], [160, 30, 40], [160, 200, 40],
                    [150, 200, 40], [0, 0, 40], [0, 0, 0]], dtype=float)
    dwell = np.array([0, 0, 0, 0, 4.0, 0, 0, 0])
    model = waypoint_times(xyz, dwell, dyn)
    # The model's take-off climbs at takeoff_mps: the simulation's climb speed here.
    simulated = _simulate(xyz, dwell, dataclasses.replace(dyn, climb_mps=dyn.takeoff_mps))
    assert model == pytest.approx(simulated, abs=0.02)


def test_none_keeps_the_plan_and_autopilots_retime_it():
    plan = dwell_tour_plan()
    assert retime_plan(plan, FlightDynamics.of('none', plan.speed_mps)) is plan
    ardu = retime_plan(plan, FlightDynamics.of('ardupilot', plan.speed_mps))
    assert ardu.mission_time_s > plan.mission_time_s
    assert ardu.stats['constant_speed_mission_s'] == plan.mission_time_s
    assert ardu.stats['time_model'] == 'ardupilot'
    assert [w.position().tolist() for w in ardu.waypoints] == [
        w.position().tolist() for w in plan.waypoints]
    times = [w.t_s for w in ardu.waypoints]
    assert times == sorted(times) and times[-1] == ardu.mission_time_s
    for u in ardu.users:
        if u.served:
            wp = next(w for w in ardu.waypoints if u.user_id in w.serves)
            assert u.t_s == wp.t_s
    assert ardu.objective == pytest.approx(sum(u.w ** plan.iw * u.t_s
                                               for u in ardu.users if u.served))
    short = dataclasses.replace(plan, t_max_s=ardu.mission_time_s - 1.0)
    assert not retime_plan(short, FlightDynamics.of('ardupilot', plan.speed_mps)).feasible


def test_config_names_the_autopilot():
    assert AUTOPILOTS == ('none', 'ardupilot', 'px4')
    assert load_config().uav.dynamics().autopilot == 'none'
    uav = load_config(None, {'uav.autopilot': 'px4'}).uav
    assert uav.dynamics().takeoff_mps == 2.0 and uav.vertical_mps == 3.0
    assert load_config(None, {'uav.autopilot': 'px4', 'uav.climb_mps': 2.0}).uav.vertical_mps \
        == 2.0
    assert load_config().uav.vertical_mps == load_config().uav.speed_mps
    with pytest.raises(ConfigError, match='uav.autopilot'):
        load_config(None, {'uav.autopilot': 'apm'})
    with pytest.raises(InvalidInputError, match='accel_mps2'):
        FlightDynamics.of('px4', 5.0, accel_mps2=-1.0)
    with pytest.raises(InvalidInputError, match='waypoint_times'):
        waypoint_times(np.zeros((3, 2)), np.zeros(3), FlightDynamics.of('px4', 5.0))
