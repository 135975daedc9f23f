"""The flight figure: a flown track over its plan is drawn to a PNG of the expected size."""

from box_scenes import config, scene
import matplotlib.image
import numpy as np
import pytest

from uav_priority_planner.core.flight_check import check_flight, Track
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.planning import plan_mission
from uav_priority_planner.view.png import plot_flight

#: Resolution of the test figures [pixels per inch] (small: fast).
DPI = 40
#: The figure's size [inches]: the top view over the altitude panel.
SIZE_IN = (9, 11)


@pytest.fixture(scope='module')
def planned():
    obstacle_map, users = scene(seed=5, n_users=6)
    result = plan_mission(obstacle_map, users, config(method='alg6', iterations=20))
    assert result.plan is not None
    return obstacle_map, result.plan


def flown_like(plan, delay_s=1.0, offset_m=(1.5, -1.0, 0.5)):
    """Return the plan's path flown ``delay_s`` late and ``offset_m`` off, at 2 Hz."""
    times, points = [0.0], [plan.waypoints[0].position()]
    for w in plan.waypoints:
        for t in (w.t_s, w.t_s + w.dwell_s):
            times.append(t + delay_s)
            points.append(w.position())
    times, points = np.array(times), np.array(points)
    t = np.arange(0.0, times[-1] + 2.0, 0.5)
    xyz = np.column_stack([np.interp(t, times, points[:, k]) for k in range(3)])
    airborne = xyz[:, 2] > plan.station_m[2] + 1.0
    return Track(t, xyz + np.where(airborne[:, None], offset_m, 0.0))


def read_png(path):
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    img = matplotlib.image.imread(str(path))
    assert img.shape[:2] == (SIZE_IN[1] * DPI, SIZE_IN[0] * DPI)
    assert float(img[..., :3].std()) > 0.01, 'the figure is blank'
    return img


def test_plot_flight_writes_a_png(planned, tmp_path):
    obstacle_map, plan = planned
    track = flown_like(plan)
    report = check_flight(plan, track, LosIndex(obstacle_map.prisms), acceptance_radius_m=2.0,
                          tolerance_m=1.0)
    assert all(w.reached for w in report.waypoints)
    assert any(u.served for u in report.users)
    out = tmp_path / 'flight.png'
    plot_flight(plan, obstacle_map, track, report, out, dpi=DPI)
    read_png(out)


def test_plot_flight_of_a_vehicle_that_never_leaves(planned, tmp_path):
    # The vehicle stays on the station: every waypoint missed.
    obstacle_map, plan = planned
    st = np.array(plan.station_m)
    track = Track([0.0, 10.0], [st, st])
    report = check_flight(plan, track, LosIndex(obstacle_map.prisms), acceptance_radius_m=2.0,
                          tolerance_m=1.0)
    assert not any(w.reached for w in report.waypoints)
    out = tmp_path / 'grounded.png'
    plot_flight(plan, obstacle_map, track, report, out, dpi=DPI)
    read_png(out)
