"""Model reduction (core/simplify.py): fewer cuboids that still contain every original."""

import numpy as np
import pytest
import shapely
from uav_priority_planner.core.config import BuildingsConfig
from uav_priority_planner.core.errors import InvalidInputError
from uav_priority_planner.core.maps import default_map_path, load_map
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.core.simplify import simplify, union_volume_m3
from uav_priority_planner.core.synthetic import synthetic_downtown


def _boxes(rows):
    """Return axis-aligned boxes (xmin, ymin, xmax, ymax, base, top) as a CuboidSet."""
    r = np.array(rows, dtype=float)
    center = np.column_stack([(r[:, 0] + r[:, 2]) / 2, (r[:, 1] + r[:, 3]) / 2])
    return CuboidSet(center, r[:, 2] - r[:, 0], r[:, 3] - r[:, 1], np.zeros(len(r)), r[:, 4],
                     r[:, 5], tuple(f'b{i}' for i in range(len(r))))


def _assert_contains_all(original: CuboidSet, result: CuboidSet, tol=1e-6):
    """Each original's corners lie in some result cuboid's footprint and height range."""
    corners = original.corners_xy()  # (n, 4, 2)
    found = np.zeros(len(original), dtype=bool)
    for j in range(len(result)):
        d = corners - result.center_xy_m[j]
        c, s = np.cos(result.yaw_rad[j]), np.sin(result.yaw_rad[j])
        a = d[..., 0] * c + d[..., 1] * s
        b = -d[..., 0] * s + d[..., 1] * c
        inside = ((np.abs(a) <= result.length_m[j] / 2 + tol)
                  & (np.abs(b) <= result.width_m[j] / 2 + tol)).all(axis=1)
        inside &= (result.base_m[j] <= original.base_m + tol) & (
            result.top_m[j] >= original.top_m - tol)
        found |= inside
    assert found.all(), np.flatnonzero(~found)[:10]


def _assert_report(original, result, report, height_tolerance_m):
    assert (report.count_before, report.count_after) == (len(original), len(result))
    vol = float(np.sum(original.length_m * original.width_m * (original.top_m - original.base_m)))
    assert report.volume_before_m3 == pytest.approx(vol)
    assert report.union_volume_before_m3 <= report.volume_before_m3 * (1 + 1e-9)
    assert report.union_volume_after_m3 <= report.volume_after_m3 * (1 + 1e-9)
    assert report.added_volume_m3 == pytest.approx(
        max(report.union_volume_after_m3 - report.union_volume_before_m3, 0.0))
    assert report.added_volume_m3 >= 0.0
    members = sorted(i for g in report.groups for i in g)
    assert members == list(range(len(original)))
    for j, group in enumerate(report.groups):
        g = np.array(group)
        assert np.ptp(original.top_m[g]) <= height_tolerance_m + 1e-9
        assert np.ptp(original.base_m[g]) <= height_tolerance_m + 1e-9
        assert result.top_m[j] == original.top_m[g].max()
        assert result.base_m[j] == original.base_m[g].min()
    _assert_contains_all(original, result)


def test_union_volume_by_hand():
    # A = 10 x 10 x 20 = 2000, B = 10 x 10 x 30 = 3000, overlapping on 5 x 10 x 20 = 1000.
    two = _boxes([(0, 0, 10, 10, 0, 20), (5, 0, 15, 10, 0, 30)])
    assert union_volume_m3(two) == pytest.approx(4000.0)
    # A box standing on another, same footprint: 10 x 10 x 30.
    stacked = _boxes([(0, 0, 10, 10, 0, 20), (0, 0, 10, 10, 20, 30)])
    assert union_volume_m3(stacked) == pytest.approx(3000.0)
    # A floating box over part of a lower one, and a separate box: 2000 + 5x10x10 + 1000.
    mixed = _boxes([(0, 0, 10, 10, 0, 20), (5, 0, 15, 10, 30, 40), (50, 50, 60, 60, 0, 10)])
    assert union_volume_m3(mixed) == pytest.approx(2000.0 + 1000.0 + 1000.0)
    assert union_volume_m3(CuboidSet.empty()) == 0.0


def test_touching_boxes_of_one_height_merge():
    boxes = _boxes([(0, 0, 10, 10, 0, 20), (10, 0, 20, 10, 0, 20)])
    out, report = simplify(boxes, height_tolerance_m=0.0)
    assert len(out) == 1
    assert sorted([out.length_m[0], out.width_m[0]]) == pytest.approx([10.0, 20.0])
    assert out.center_xy_m[0] == pytest.approx([10.0, 5.0])
    assert (out.base_m[0], out.top_m[0]) == (0.0, 20.0)
    assert out.building_ids == ('b0+1',)
    assert report.groups == ((0, 1),)
    assert report.volume_before_m3 == pytest.approx(4000.0)
    assert report.volume_after_m3 == pytest.approx(4000.0)
    assert report.added_volume_m3 == pytest.approx(0.0, abs=1e-6)
    _assert_report(boxes, out, report, 0.0)


def test_height_tolerance():
    boxes = _boxes([(0, 0, 10, 10, 0, 20), (10, 0, 20, 10, 0, 22)])
    out, _ = simplify(boxes, height_tolerance_m=1.9)
    assert len(out) == 2
    out, report = simplify(boxes, height_tolerance_m=2.0)
    assert len(out) == 1 and out.top_m[0] == 22.0
    # The lower box grows by 10 x 10 x 2.
    assert report.added_volume_m3 == pytest.approx(200.0)
    _assert_report(boxes, out, report, 2.0)


def test_height_spread_does_not_drift_along_a_chain():
    # Tops 10, 12, 14, 16, each box touching the next: with 3 m of tolerance no group may
    # hold tops more than 3 m apart, even though each neighbour pair is within 2 m.
    boxes = _boxes([(10 * i, 0, 10 * i + 10, 10, 0, 10 + 2 * i) for i in range(4)])
    out, report = simplify(boxes, height_tolerance_m=3.0)
    assert len(out) == 2
    assert sorted(out.top_m.tolist()) == [12.0, 16.0]
    _assert_report(boxes, out, report, 3.0)


def test_gap_tolerance():
    boxes = _boxes([(0, 0, 10, 10, 0, 20), (13, 0, 23, 10, 0, 20)])
    assert len(simplify(boxes, 0.0)[0]) == 1 + 1
    assert len(simplify(boxes, 0.0, gap_tolerance_m=2.9)[0]) == 2
    out, report = simplify(boxes, 0.0, gap_tolerance_m=3.0)
    assert len(out) == 1
    # The 3 m street between them is filled: 3 x 10 x 20.
    assert report.added_volume_m3 == pytest.approx(600.0)
    _assert_report(boxes, out, report, 0.0)


def test_area_growth_limit():
    # An L of a 20 x 10 and a 10 x 10 box (300 m^2): its rectangle, 20 x 20 = 400 m^2, is
    # 33 % larger.
    boxes = _boxes([(0, 0, 20, 10, 0, 10), (0, 10, 10, 20, 0, 10)])
    assert len(simplify(boxes, 0.0)[0]) == 1
    assert len(simplify(boxes, 0.0, max_area_growth=0.33)[0]) == 2
    out, report = simplify(boxes, 0.0, max_area_growth=0.34)
    assert len(out) == 1 and report.added_volume_m3 == pytest.approx(1000.0)
    _assert_report(boxes, out, report, 0.0)


def test_trivial_inputs_and_bad_arguments():
    out, report = simplify(CuboidSet.empty(), 1.0)
    assert len(out) == 0 and report.count_after == 0 and report.added_volume_m3 == 0.0
    one = _boxes([(0, 0, 1, 2, 0, 3)])
    out, report = simplify(one, 1.0)
    assert len(out) == 1 and report.groups == ((0,),) and out.building_ids == ('b0',)
    for kwargs in ({'height_tolerance_m': -1.0}, {'height_tolerance_m': float('nan')},
                   {'height_tolerance_m': 1.0, 'gap_tolerance_m': -0.5},
                   {'height_tolerance_m': 1.0, 'max_area_growth': -0.1}):
        with pytest.raises(InvalidInputError, match='simplify'):
            simplify(one, **kwargs)


def test_synthetic_downtown():
    m = synthetic_downtown()
    assert len(m.cuboids) == 3150
    rows = []
    for height, gap in ((5.0, 0.0), (20.0, 0.0), (1000.0, 0.0)):
        out, report = simplify(m.cuboids, height, gap)
        _assert_report(m.cuboids, out, report, height)
        rows.append((height, gap, report.count_after, round(report.added_volume_m3 / 1e6, 2),
                     round(100 * report.added_volume_m3 / report.union_volume_before_m3, 1)))
    print(f'\nsynthetic downtown: 3150 cuboids, volume {report.volume_before_m3 / 1e6:.2f} Mm^3 '
          f'(union {report.union_volume_before_m3 / 1e6:.2f}); (height tol, gap, cuboids, '
          f'added Mm^3, added %): {rows}')
    counts = [r[2] for r in rows]
    assert counts == sorted(counts, reverse=True) and counts[0] < 3150
    # Measured (pinned shapely 2.2 / GEOS 3.14.1): 2576, 1718, 437 cuboids.
    assert counts == [pytest.approx(2576, rel=0.02), pytest.approx(1718, rel=0.02),
                      pytest.approx(437, rel=0.02)]


def test_union_volume_clusters_agree_with_one_global_sweep():
    """The cluster decomposition gives the volume of a plain slab sweep over everything."""
    c = synthetic_downtown().cuboids
    box = shapely.box(-300, -300, 0, 0)
    keep = shapely.intersects(box, c.footprints())
    sub = CuboidSet(c.center_xy_m[keep], c.length_m[keep], c.width_m[keep], c.yaw_rad[keep],
                    c.base_m[keep], c.top_m[keep])
    fps = sub.footprints()
    levels = np.unique(np.concatenate([sub.base_m, sub.top_m]))
    sweep = 0.0
    for lo, hi in zip(levels[:-1], levels[1:]):
        active = (sub.base_m <= lo) & (sub.top_m >= hi)
        if active.any():
            union = fps[active][0]
            for p in fps[active][1:]:
                union = union.union(p)
            sweep += union.area * (hi - lo)
    assert len(sub) > 50
    assert union_volume_m3(sub) == pytest.approx(sweep, rel=1e-9)


def test_helsinki():
    m = load_map(default_map_path(), BuildingsConfig())
    rows = []
    for height, gap, growth in ((3.0, 0.0, None), (3.0, 0.0, 0.2)):
        out, report = simplify(m.cuboids, height, gap, growth)
        _assert_report(m.cuboids, out, report, height)
        rows.append((height, gap, growth, report.count_after,
                     round(100 * report.added_volume_m3 / report.union_volume_before_m3, 1)))
    print(f'\nHelsinki: {len(m.cuboids)} cuboids, union {report.union_volume_before_m3 / 1e6:.2f}'
          f' Mm^3; (height tol, gap, area growth, cuboids, added volume %): {rows}')
    # The growth limit keeps most of the cover's precision.
    assert rows[1][3] > rows[0][3] and rows[1][4] < rows[0][4]
