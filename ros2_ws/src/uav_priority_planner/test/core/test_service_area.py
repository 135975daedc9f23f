"""Algorithm 3's grid next to one tall box, against the shadow computed by hand."""

import math

import numpy as np
import pytest

from uav_priority_planner.core.config import LinkConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.link import d_max_m
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.scenario import random_users
from uav_priority_planner.core.service_area import service_area_grid, valid_service_points
from uav_priority_planner.core.synthetic import synthetic_downtown
from uav_priority_planner.core.users import GroundUser

LINK = LinkConfig()


def test_grid_next_to_one_tall_box_matches_the_hand_shadow():
    # User at the origin on the ground; box x in [10, 20], y in [-5, 5], 40 m tall; UAV at 80 m.
    # The segment user -> X = (x, y, 80) is at or below 40 m over its first half, so it is
    # blocked iff the 2D segment [0, X/2] meets the footprint. Rays with |y/x| <= 1/2 enter
    # through the face x = 10, hence: blocked <=> x >= 20 and |y| <= x / 2 (touching included).
    cub = CuboidSet([[15.0, 0.0]], [10.0], [10.0], [0.0], [0.0], [40.0])
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    area = service_area_grid(user, LINK, 80.0, 5.0, LosIndex(cub))
    d_max = d_max_m(0.5, LINK)
    r = math.sqrt(d_max ** 2 - 80.0 ** 2)
    # Bounds: the square around the disk snapped to the 5 m lattice (Alg. 3's M_x, M_y).
    assert area.grid_min_xy_m.tolist() == [math.floor(-r / 5) * 5, math.floor(-r / 5) * 5]
    m = int(round((math.ceil(r / 5) * 5 - math.floor(-r / 5) * 5) / 5)) + 1
    assert area.mask.shape == (m, m)
    gx = area.grid_min_xy_m[0] + 5.0 * np.arange(m)
    xx, yy = np.meshgrid(gx, gx, indexing='ij')
    in_range = xx ** 2 + yy ** 2 + 80.0 ** 2 <= d_max ** 2
    shadow = (xx >= 20.0) & (np.abs(yy) <= xx / 2.0)
    expected = in_range & ~shadow
    assert np.array_equal(area.mask, expected)
    assert shadow[in_range].sum() > 100     # the box really casts a shadow here
    assert area.reason is None
    pts = area.points_xyz_m
    assert pts.shape == (expected.sum(), 3) and np.all(pts[:, 2] == 80.0)


def test_a_roof_user_sees_the_sky_and_an_indoor_user_nothing():
    cub = CuboidSet([[0.0, 0.0]], [10.0], [10.0], [0.0], [0.0], [30.0])
    los = LosIndex(cub)
    indoor = service_area_grid(GroundUser('in', 0, 0, 5, 1.0), LINK, 80.0, 5.0, los)
    assert indoor.empty and 'inside obstacle' in indoor.reason
    # 1 cm above the roof (on it counts as touching): the whole disk is valid.
    roof = service_area_grid(GroundUser('roof', 0, 0, 30.01, 1.0), LINK, 80.0, 10.0, los)
    assert not roof.empty
    pts = roof.points_xyz_m
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) ** 2 + (80 - 30.01) ** 2
                  <= d_max_m(1.0, LINK) ** 2 + 1e-9)


def test_out_of_range_user_is_reported():
    los = LosIndex(CuboidSet.empty())
    area = service_area_grid(GroundUser('far', 0, 0, 0, 1.0), LINK, 400.0, 5.0, los)
    assert area.empty and area.reason.startswith('out of range')


@pytest.mark.parametrize('kwargs,match', [
    ({'x_m': math.nan}, r'user u: x_m must be a finite number \[m\], got nan'),
    ({'w': 0.0}, r'user u: priority w must be a finite number in \(0, 1\], got 0.0'),
    ({'w': 1.2}, r'user u: priority w must be a finite number in \(0, 1\], got 1.2'),
    ({'w': True}, r'user u: priority w must be a finite number in \(0, 1\], got True'),
    ({'dwell_s': '3'}, r"user u: dwell_s must be a finite number >= 0 s, got '3'"),
    ({'user_id': ''}, 'non-empty'),
])
def test_bad_users_are_rejected(kwargs, match):
    base = {'user_id': 'u', 'x_m': 0.0, 'y_m': 0.0, 'z_m': 0.0, 'w': 0.5}
    with pytest.raises(InvalidInputError, match=match):
        GroundUser(**{**base, **kwargs})


def test_region_rasterization_equals_the_literal_algorithm_3():
    downtown = synthetic_downtown(n_cuboids=800, extent_m=1000.0, seed=2)
    los = LosIndex(downtown.cuboids)
    for user in random_users(downtown, 4, seed=5):
        for altitude in (60.0, 260.0):
            exact = service_area_grid(user, LINK, altitude, 5.0, los)
            paper = service_area_grid(user, LINK, altitude, 5.0, los, method='paper')
            assert exact.region is not None and paper.region is None
            assert np.array_equal(exact.mask, paper.mask), (user.user_id, altitude)
            assert np.array_equal(exact.grid_min_xy_m, paper.grid_min_xy_m)


def test_a_margin_keeps_every_node_that_far_inside_the_service_region():
    # The hand shadow of the tall box above: with a 3 m margin, every node still serves the
    # user from anywhere within 3 m of it (checked with Algorithm 2 on a circle around each
    # node), and the nodes are those of the plain grid that are that far inside.
    cub = CuboidSet([[15.0, 0.0]], [10.0], [10.0], [0.0], [0.0], [40.0])
    user = GroundUser('u', 0.0, 0.0, 0.0, 0.5)
    los = LosIndex(cub)
    plain = service_area_grid(user, LINK, 80.0, 5.0, los)
    kept = service_area_grid(user, LINK, 80.0, 5.0, los, margin_m=3.0)
    assert 0 < kept.mask.sum() < plain.mask.sum()
    assert not (kept.mask & ~plain.mask).any()
    d_max = d_max_m(0.5, LINK)
    angle = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    ring = 2.99 * np.column_stack([np.cos(angle), np.sin(angle), np.zeros(16)])
    nodes = kept.points_xyz_m
    around = (nodes[:, None, :] + ring[None, :, :]).reshape(-1, 3)
    assert valid_service_points(around, user, d_max, los).all()
    tiny = service_area_grid(user, LINK, 80.0, 5.0, los, margin_m=500.0)
    assert tiny.empty and 'service.margin_m' in tiny.reason
    with pytest.raises(InvalidInputError, match='margin_m'):
        service_area_grid(user, LINK, 80.0, 5.0, los, margin_m=-1.0)
