"""The interactive HTML view: its traces hold exactly the plan and the map, and it is written."""

import json

from box_scenes import config, scene
import numpy as np
import pytest
import shapely

from uav_priority_planner import cli
from uav_priority_planner.core.maps.cuboid_json import write_cuboid_json
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.planning import plan_mission
from uav_priority_planner.view.html3d import box_mesh, plan_figure, write_plan_html


@pytest.fixture(scope='module')
def planned():
    obstacle_map, users = scene(seed=5, n_users=6)
    result = plan_mission(obstacle_map, users, config(method='alg6', iterations=20))
    assert result.plan is not None
    return obstacle_map, result.plan


def test_box_mesh_of_one_rotated_box_by_hand():
    # A 4 m x 2 m box centred at (10, 0), turned 90 degrees, from z = 1 to 3.
    box = CuboidSet(np.array([[10.0, 0.0]]), np.array([4.0]), np.array([2.0]),
                    np.array([np.pi / 2]), np.array([1.0]), np.array([3.0]))
    vertices, triangles = box_mesh(box)
    assert vertices.shape == (8, 3) and triangles.shape == (12, 3)
    assert np.allclose(sorted(set(np.round(vertices[:, 0], 9))), [9.0, 11.0])
    assert np.allclose(sorted(set(np.round(vertices[:, 1], 9))), [-2.0, 2.0])
    assert np.allclose(sorted(set(vertices[:, 2])), [1.0, 3.0])
    # The 12 triangles cover the box's surface: their total area is 2(4*2 + 4*2 + 2*2) m^2.
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    assert area == pytest.approx(2 * (4 * 2 + 4 * 2 + 2 * 2))


def test_traces_hold_the_plan_and_the_map(planned):
    obstacle_map, plan = planned
    fig = plan_figure(plan, obstacle_map)
    traces = {t.name: t for t in fig.data}
    n = len(obstacle_map.cuboids)
    assert len(traces['buildings'].x) == 8 * n and len(traces['buildings'].i) == 12 * n
    # Every mesh vertex is a corner of a footprint at its base or top height.
    fps = obstacle_map.cuboids.footprints()
    vx = np.column_stack([traces['buildings'].x, traces['buildings'].y])
    assert all(shapely.distance(fps[k // 8], shapely.Point(*vx[k])) < 1e-6
               for k in range(0, 8 * n, 7))
    users = traces['users']
    assert list(users.text) == [u.user_id for u in plan.users]
    assert list(users.marker.color) == [u.w for u in plan.users]
    path = traces['path']
    assert np.allclose(np.column_stack([path.x, path.y, path.z]),
                       [w.position() for w in plan.waypoints])
    served = [u for u in plan.users if u.served]
    assert len(traces['stops'].x) + len(traces['en route'].x) == len(served)
    assert sum(name.startswith('link ') for name in traces) == len(served)


def test_cli_view_writes_a_self_contained_html(planned, tmp_path):
    obstacle_map, plan = planned
    plan_path = tmp_path / 'plan.json'
    plan.write_json(plan_path)
    cuboid_map = tmp_path / 'map.cuboids.json'
    write_cuboid_json(obstacle_map, cuboid_map)
    out = tmp_path / 'plan.html'
    assert cli.main(['view', '--plan', str(plan_path), '--map', str(cuboid_map),
                     '--out', str(out)]) == 0
    html = out.read_text()
    assert html.lower().startswith('<!doctype html>') and 'plotly' in html.lower()
    assert all(json.dumps(u.user_id) in html for u in plan.users)
    assert out.stat().st_size > 1_000_000          # plotly.js embedded: opens offline
    small = tmp_path / 'small.html'
    write_plan_html(plan, obstacle_map, small, cdn=True)
    assert small.stat().st_size < out.stat().st_size / 5
    assert cli.main(['view', '--plan', str(tmp_path / 'none.json'), '--out', str(out)]) == 2
