"""Line of sight: hand-computed cases, the paper's Algorithm 1, and a sampling oracle."""

import math

import numpy as np
from plan_oracle import sampled_blocked
import pytest
import shapely

from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.geometry.los import LosIndex
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.paper.algorithm1 import paper_algorithm1_los


def box(x0, y0, x1, y1, top, base=0.0, yaw=0.0):
    """Return a one-cuboid set for the axis-aligned footprint [x0, x1] x [y0, y1]."""
    return CuboidSet([[(x0 + x1) / 2, (y0 + y1) / 2]], [x1 - x0], [y1 - y0], [yaw], [base],
                     [top])


UNIT = LosIndex(box(-5, -5, 5, 5, 20))

CASES = [
    # (a, b, blocked, what)
    ((-10, 0, 5), (10, 0, 5), True, 'through the middle'),
    ((-10, 0, 25), (10, 0, 25), False, 'over the roof'),
    ((-10, 6, 5), (10, 6, 5), False, 'beside the box'),
    ((-10, 5, 5), (10, 5, 5), True, 'along the face y = 5 (touching)'),
    ((-10, 0, 20), (10, 0, 20), True, 'grazing the roof plane'),
    ((-10, 0, 10), (-5, 0, 15), True, 'ending on the face x = -5'),
    ((-10, 0, 10), (-5.001, 0, 15), False, 'ending 1 mm before the face'),
    ((0, 0, 20), (0, 0, 60), True, 'from a point on the roof, up'),
    ((0, 0, 20.001), (0, 0, 60), False, 'from 1 mm above the roof, up'),
    ((-5, 0, 0), (-5, 0, 60), True, 'vertical, along the wall'),
    ((-6, 0, 0), (-6, 0, 60), False, 'vertical, beside the wall'),
    ((0, 0, 5), (0, 0, 5), True, 'zero length inside'),
    ((8, 8, 5), (8, 8, 5), False, 'zero length outside'),
    ((-10, -10, 10), (10, 10, 10), True, 'diagonal through the corners'),
    ((-10, 0, 0), (30, 0, 60), True, 'up from the ground: enters at x = -5, z = 7.5'),
    ((-40, 0, 0), (0, 0, 60), False, 'up from the ground: at x = -5 it is at z = 52.5'),
]


@pytest.mark.parametrize('a,b,expected,what', CASES, ids=[c[3] for c in CASES])
def test_hand_cases(a, b, expected, what):
    assert bool(UNIT.blocked([a], [b])[0]) is expected, what
    assert bool(UNIT.blocked([b], [a])[0]) is expected, what + ' (reversed)'


def test_rotated_box_by_hand():
    # A 10 x 2 box along the diagonal y = x: the point (3, 3) is inside, (3, -3) is not.
    idx = LosIndex(box(-5, -1, 5, 1, 10, yaw=math.pi / 4))
    assert idx.blocked([[3, 3, 0]], [[3, 3, 50]])[0]
    assert not idx.blocked([[3, -3, 0]], [[3, -3, 50]])[0]
    # Corner of the rotated footprint: (5 cos 45 - 1 sin 45 ...) ~ distance sqrt(26) from 0.
    far = math.sqrt(26) + 0.01
    assert not idx.blocked([[far, far, 5]], [[far + 1, far + 1, 5]])[0]


def test_batch_matches_single_and_raises_on_bad_input():
    a = np.array([c[0] for c in CASES], dtype=float)
    b = np.array([c[1] for c in CASES], dtype=float)
    assert UNIT.blocked(a, b).tolist() == [c[2] for c in CASES]
    with pytest.raises(InvalidInputError):
        UNIT.blocked([[0, 0, math.nan]], [[1, 1, 1]])
    with pytest.raises(InvalidInputError):
        UNIT.blocked([[0, 0]], [[1, 1]])


def _random_axis_aligned_scene(rng, n=25):
    lo = rng.uniform(-200, 200, (n, 2))
    size = rng.uniform(5, 40, (n, 2))
    tops = rng.uniform(5, 60, n)
    cub = CuboidSet(lo + size / 2, size[:, 0], size[:, 1], np.zeros(n), np.zeros(n), tops)
    upper = np.stack([np.column_stack([lo[:, 0], lo[:, 1], tops]),
                      np.column_stack([lo[:, 0] + size[:, 0], lo[:, 1], tops]),
                      np.column_stack([lo[:, 0] + size[:, 0], lo[:, 1] + size[:, 1], tops]),
                      np.column_stack([lo[:, 0], lo[:, 1] + size[:, 1], tops])], axis=1)
    return cub, upper


def test_agrees_with_paper_algorithm1_on_axis_aligned_scenes():
    rng = np.random.default_rng(7)
    disagreements = 0
    total = 0
    for _ in range(5):
        cub, upper = _random_axis_aligned_scene(rng)
        idx = LosIndex(cub)
        footprints = cub.footprints()
        users = []
        while len(users) < 40:
            p = rng.uniform(-220, 220, 2)
            if not any(f.buffer(0.5).contains(shapely.Point(*p))
                       for f in footprints):
                users.append([p[0], p[1], 0.0])
        uavs = np.column_stack([rng.uniform(-250, 250, (40, 2)), np.full(40, 70.0)])
        exact = idx.blocked(np.array(uavs), np.array(users))
        for uav, user, blocked in zip(uavs, users, exact):
            total += 1
            disagreements += (not paper_algorithm1_los(uav, user, upper)) != blocked
    assert total == 200
    assert disagreements == 0


def test_agrees_with_sampling_oracle_on_rotated_scenes():
    rng = np.random.default_rng(11)
    n = 20
    cub = CuboidSet(rng.uniform(-100, 100, (n, 2)), rng.uniform(5, 30, n),
                    rng.uniform(5, 30, n), rng.uniform(-3, 3, n), np.zeros(n),
                    rng.uniform(5, 50, n))
    idx = LosIndex(cub)
    a = np.column_stack([rng.uniform(-130, 130, (300, 2)), rng.uniform(0, 60, 300)])
    b = np.column_stack([rng.uniform(-130, 130, (300, 2)), rng.uniform(0, 60, 300)])
    exact = idx.blocked(a, b)
    for i in range(300):
        # Sampling finds blocks only where the segment dips well inside; it can miss grazes.
        if sampled_blocked(a[i], b[i], cub, shrink_m=0.05):
            assert exact[i], i
        if not sampled_blocked(a[i], b[i], cub, samples=20001):
            # No sample inside the full boxes: the exact test may only report a near-graze.
            if exact[i]:
                assert sampled_blocked(a[i], b[i], CuboidSet(
                    cub.center_xy_m, cub.length_m + 0.2, cub.width_m + 0.2, cub.yaw_rad,
                    cub.base_m, cub.top_m + 0.1), samples=20001), i
    assert 0.1 < exact.mean() < 0.9


def test_obstacle_containing():
    assert UNIT.obstacle_containing([0, 0, 10]) == '0'
    assert UNIT.obstacle_containing([0, 0, 20]) is None      # on the roof
    assert UNIT.obstacle_containing([5, 0, 0]) == '0'        # on the wall
    assert UNIT.obstacle_containing([6, 0, 0]) is None
