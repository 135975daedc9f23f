"""
Property tests of exact line of sight (both backends), with hypothesis.

Scenes are 1 to 5 oriented cuboids, drawn half of the time on a half-metre lattice (so faces,
edges and segment endpoints often coincide exactly) and otherwise from any float in range.

The tolerance band. A cuboid is inflated by ``LOS_TOLERANCE_M`` = 1e-6 m along each of its
own axes, so it blocks a segment exactly when the segment's clearance to it is at most 1e-6 m,
where the clearance is the least, over the points of the segment, of max(|x| - l/2,
|y| - w/2, |z - z_mid| - h/2) in the cuboid's frame (the signed Chebyshev distance to the
uninflated box: negative inside, 0 on it). float64 rounding moves that threshold by about
1e-12 m at these coordinates, so a property that computes the segment differently (reversed,
translated, rotated) may flip on a segment whose clearance to some box is within rounding of
1e-6 m. Such segments are excluded, generously: every segment whose clearance to some box
lies in [0.5e-6, 1.5e-6] m (for the comparison with the paper's Algorithm 1, which has no
tolerance, in [-1e-6, 2e-6] m). The clearance is computed here independently (a
golden-section search: the quantity is convex along the segment), not with the code under
test. Segments that touch a box (clearance 0) are NOT excluded, except from the comparison
with the paper.
"""

import math

from hypothesis import assume, event, example, given, settings
from hypothesis import strategies as st
import numpy as np

from uav_priority_planner.core.constants import LOS_TOLERANCE_M
from uav_priority_planner.core.geometry.los import BACKENDS, LosIndex
from uav_priority_planner.core.obstacles import CuboidSet
from uav_priority_planner.paper.algorithm1 import paper_algorithm1_los

TOL = LOS_TOLERANCE_M
SETTINGS = settings(derandomize=True, deadline=None, max_examples=200)

# A box is (cx, cy, length, width, yaw, base, top) [m, rad].
TOWER = ((0.0, 0.0, 10.0, 10.0, 0.0, 0.0, 20.0),)
#: Two 80 m towers 0.8 m apart: faces at x = -0.4 and x = 0.4.
TWIN = ((-5.4, 0.0, 10.0, 10.0, 0.0, 0.0, 80.0), (5.4, 0.0, 10.0, 10.0, 0.0, 0.0, 80.0))

#: (scene, a, b, what) pinned in every property that takes a segment.
PINS = (
    (TOWER, (-10.0, 5.0, 5.0), (10.0, 5.0, 5.0), 'grazing the face y = 5'),
    (TOWER, (-10.0, 0.0, 20.0), (10.0, 0.0, 20.0), 'grazing the roof'),
    (TOWER, (0.0, 10.0, 5.0), (10.0, 0.0, 5.0), 'grazing the vertical edge x = y = 5'),
    (TOWER, (-5.0, 0.0, 0.0), (-5.0, 0.0, 60.0), 'vertical, along the wall x = -5'),
    (TOWER, (-5.0, -8.0, 3.0), (-5.0, 8.0, 9.0), 'sloped, in the wall plane x = -5'),
    (TOWER, (0.0, 0.0, 20.0), (30.0, 10.0, 60.0), 'an endpoint on the roof'),
    (TOWER, (0.0, 0.0, 5.0), (0.0, 0.0, 5.0), 'zero length, inside'),
    (TOWER, (5.0, 0.0, 3.0), (5.0, 0.0, 3.0), 'zero length, on a wall'),
    (TOWER, (8.0, 8.0, 3.0), (8.0, 8.0, 3.0), 'zero length, outside'),
    (TWIN, (0.0, -20.0, 10.0), (0.0, 20.0, 50.0), 'through the 0.8 m gap'),
    (TWIN, (-0.39, -20.0, 10.0), (0.39, 20.0, 10.0), 'diagonally through the gap'),
    (TWIN, (-3.0, -20.0, 10.0), (3.0, 20.0, 10.0), 'across the gap, into a tower'),
)


def pinned(**extra):
    """Return a decorator adding every pin of PINS as an @example (with extra arguments)."""
    def decorate(test):
        for scene, a, b, _ in PINS:
            test = example(case=(scene, a, b), **extra)(test)
        return test
    return decorate


def lattice_or_float(lo, hi):
    """Return a strategy of floats in [lo, hi], half of them on the half-metre lattice."""
    return st.one_of(st.integers(int(2 * lo), int(2 * hi)).map(lambda v: v / 2.0),
                     st.floats(lo, hi, allow_nan=False, allow_infinity=False))


@st.composite
def boxes(draw, max_yaw=math.pi):
    """Return a strategy of one box (cx, cy, length, width, yaw, base, top)."""
    cx = draw(lattice_or_float(-30.0, 30.0))
    cy = draw(lattice_or_float(-30.0, 30.0))
    length = draw(lattice_or_float(0.5, 25.0))
    width = draw(lattice_or_float(0.5, 25.0))
    if max_yaw:
        yaw = draw(st.one_of(st.sampled_from([0.0, math.pi / 2, math.pi / 4, -math.pi / 6]),
                             st.floats(-max_yaw, max_yaw)))
    else:
        yaw = 0.0
    base = draw(st.one_of(st.just(0.0), lattice_or_float(0.0, 10.0)))
    top = base + draw(lattice_or_float(0.5, 60.0))
    return (cx, cy, length, width, yaw, base, top)


def scenes(max_yaw=math.pi, grounded=False):
    """Return a strategy of 1 to 5 boxes (standing on z = 0 when grounded)."""
    box = boxes(max_yaw)
    if grounded:
        box = box.map(lambda b: b[:5] + (0.0, b[6] - b[5]))
    return st.lists(box, min_size=1, max_size=5).map(tuple)


POINTS = st.tuples(lattice_or_float(-60.0, 60.0), lattice_or_float(-60.0, 60.0),
                   lattice_or_float(0.0, 90.0))


def _near_box(draw, box):
    """Draw a point in, on or near a box (local fractions of its size in [-0.6, 0.6])."""
    cx, cy, ln, wd, yaw, base, top = box
    frac = st.one_of(st.sampled_from([-0.5, 0.5, 0.0]), st.floats(-0.6, 0.6))
    fx, fy, fz = draw(frac), draw(frac), draw(frac)
    c, s = math.cos(yaw), math.sin(yaw)
    return (cx + c * fx * ln - s * fy * wd, cy + s * fx * ln + c * fy * wd,
            max((base + top) / 2.0 + fz * (top - base), 0.0))


@st.composite
def aimed_segments(draw):
    """Return (scene, k, a, b): a anywhere, b in, on or near box k."""
    scene = draw(scenes())
    k = draw(st.integers(0, len(scene) - 1))
    return scene, k, draw(POINTS), _near_box(draw, scene[k])


@st.composite
def segments(draw):
    """Return (scene, a, b): b anywhere, or (half of the time) in, on or near a box."""
    scene = draw(scenes())
    a = draw(POINTS)
    if draw(st.booleans()):
        return scene, a, draw(POINTS)
    return scene, a, _near_box(draw, draw(st.sampled_from(scene)))


def cuboids(scene):
    """Return the CuboidSet of a scene."""
    arr = np.array(scene, dtype=float).reshape(-1, 7)
    return CuboidSet(arr[:, :2], arr[:, 2], arr[:, 3], arr[:, 4], arr[:, 5], arr[:, 6])


def blocked(scene, a, b):
    """Return whether a-b is blocked, asserting that both backends agree."""
    cub = cuboids(scene)
    answers = {bool(LosIndex(cub, backend=name).blocked([a], [b])[0]) for name in BACKENDS}
    assert len(answers) == 1, f'backends disagree on {a} -> {b}'
    return answers.pop()


def _excess(x, y, z, hx, hy, zc, hz):
    """Return max(|x| - hx, |y| - hy, |z - zc| - hz): the signed Chebyshev distance to a box."""
    return max(abs(x) - hx, abs(y) - hy, abs(z - zc) - hz)


def clearances(scene, a, b):
    """
    Return the clearance of segment a-b to each box of a scene [m] (see the module docstring).

    A golden-section search along the segment: the signed Chebyshev distance to a box, a
    maximum of convex functions, is convex along a segment.

    """
    out = []
    for cx, cy, length, width, yaw, base, top in scene:
        c, s = math.cos(yaw), math.sin(yaw)

        def local(p, c=c, s=s, cx=cx, cy=cy):
            return (c * (p[0] - cx) + s * (p[1] - cy), -s * (p[0] - cx) + c * (p[1] - cy),
                    p[2])

        pa, pb = local(a), local(b)
        shape = (length / 2.0, width / 2.0, (base + top) / 2.0, (top - base) / 2.0)

        def f(t, pa=pa, pb=pb, shape=shape):
            return _excess(*(u + t * (v - u) for u, v in zip(pa, pb)), *shape)

        lo, hi = 0.0, 1.0
        g = (math.sqrt(5.0) - 1.0) / 2.0
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = f(m1), f(m2)
        for _ in range(90):
            if f1 <= f2:
                hi, m2, f2 = m2, m1, f1
                m1 = hi - g * (hi - lo)
                f1 = f(m1)
            else:
                lo, m1, f1 = m1, m2, f2
                m2 = lo + g * (hi - lo)
                f2 = f(m2)
        out.append(min(f(0.0), f(1.0), f1, f2))
    return out


def away_from_band(scene, a, b, lo=0.5 * TOL, hi=1.5 * TOL):
    """Return True if no box's clearance to a-b lies in [lo, hi]."""
    return not any(lo <= d <= hi for d in clearances(scene, a, b))


def test_pins_by_hand():
    assert blocked(TWIN, (0.0, -20.0, 10.0), (0.0, 20.0, 50.0)) is False
    assert blocked(TWIN, (-0.39, -20.0, 10.0), (0.39, 20.0, 10.0)) is False
    assert blocked(TWIN, (-3.0, -20.0, 10.0), (3.0, 20.0, 10.0)) is True
    for scene, a, b, what in PINS[:8]:
        assert blocked(scene, a, b), what
    assert not blocked(*PINS[8][:3])
    assert clearances(TOWER, (-10.0, 6.0, 5.0), (10.0, 6.0, 5.0)) == [1.0]
    assert abs(clearances(TWIN, (0.0, -20.0, 10.0), (0.0, 20.0, 50.0))[0] - 0.4) < 1e-12


@SETTINGS
@given(case=segments())
@pinned()
def test_symmetric_in_its_endpoints(case):
    scene, a, b = case
    assume(away_from_band(scene, a, b))
    forward = blocked(scene, a, b)
    event(f'blocked: {forward}')
    assert forward == blocked(scene, b, a)


@SETTINGS
@given(case=segments())
@pinned()
def test_blocked_exactly_when_the_clearance_is_within_the_tolerance(case):
    # The independent oracle of the module docstring, away from the band.
    scene, a, b = case
    near = clearances(scene, a, b)
    assume(not any(0.5 * TOL <= d <= 1.5 * TOL for d in near))
    assert blocked(scene, a, b) == any(d <= TOL for d in near)


@SETTINGS
@given(case=segments(), shift=st.tuples(st.floats(-5000.0, 5000.0),
                                        st.floats(-5000.0, 5000.0), st.floats(0.0, 100.0)))
@pinned(shift=(1234.5, -987.25, 3.0))
@pinned(shift=(0.1, 0.2, 0.3))
def test_invariant_under_translation(case, shift):
    scene, a, b = case
    assume(away_from_band(scene, a, b))
    tx, ty, tz = shift
    moved = tuple((cx + tx, cy + ty, ln, wd, yaw, base + tz, top + tz)
                  for cx, cy, ln, wd, yaw, base, top in scene)
    a2 = (a[0] + tx, a[1] + ty, a[2] + tz)
    b2 = (b[0] + tx, b[1] + ty, b[2] + tz)
    assert blocked(scene, a, b) == blocked(moved, a2, b2)


@SETTINGS
@given(case=segments(), angle=st.floats(-math.pi, math.pi))
@pinned(angle=0.7)
@pinned(angle=math.pi / 2)
def test_invariant_under_rotation_about_z(case, angle):
    scene, a, b = case
    assume(away_from_band(scene, a, b))
    c, s = math.cos(angle), math.sin(angle)

    def turn(x, y):
        return c * x - s * y, s * x + c * y

    turned = tuple(turn(cx, cy) + (ln, wd, yaw + angle, base, top)
                   for cx, cy, ln, wd, yaw, base, top in scene)
    assert blocked(scene, a, b) == blocked(turned, turn(*a[:2]) + (a[2],),
                                           turn(*b[:2]) + (b[2],))


def _growth_pins():
    """Return the PINS as (scene, k, a, b) for the growth property."""
    return [(scene, 0, a, b) for scene, a, b, _ in PINS]


@SETTINGS
@given(case=aimed_segments(), grow=st.tuples(*[lattice_or_float(0.0, 10.0)] * 4))
@example(case=_growth_pins()[0], grow=(0.0, 0.0, 0.0, 0.0))
@example(case=_growth_pins()[1], grow=(1e-300, 5e-324, 1e-9, 0.5))
@example(case=_growth_pins()[3], grow=(0.0, 1e-12, 0.0, 0.0))
@example(case=_growth_pins()[5], grow=(0.0, 0.0, 5e-324, 0.0))
@example(case=_growth_pins()[11], grow=(0.0, 0.0, 0.0, 0.0))
def test_a_blocked_segment_stays_blocked_when_a_box_grows(case, grow):
    # Growing about the same centre and yaw: every slab only widens, even in float, so this
    # holds exactly with no band excluded.
    scene, k, a, b = case
    assume(blocked(scene, a, b))
    dl, dw, dtop, dbase = grow
    cx, cy, ln, wd, yaw, base, top = scene[k]
    bigger = (cx, cy, ln + dl, wd + dw, yaw, max(base - dbase, 0.0), top + dtop)
    assert blocked(scene[:k] + (bigger,) + scene[k + 1:], a, b)


def _upper_vertices(scene):
    """Return the paper's four upper vertices of each axis-aligned box, (n, 4, 3)."""
    out = []
    for cx, cy, ln, wd, _, _, top in scene:
        x0, x1, y0, y1 = cx - ln / 2.0, cx + ln / 2.0, cy - wd / 2.0, cy + wd / 2.0
        out.append([(x0, y0, top), (x1, y0, top), (x1, y1, top), (x0, y1, top)])
    return np.array(out)


@st.composite
def paper_cases(draw):
    """
    Return (scene, user, uav): axis-aligned boxes on the ground, a user on the ground, a UAV.

    Half of the time the UAV is placed so that the segment passes through, on or near a box.

    """
    scene = draw(scenes(max_yaw=0.0, grounded=True))
    user = (draw(lattice_or_float(-60.0, 60.0)), draw(lattice_or_float(-60.0, 60.0)), 0.0)
    z_uav = max(b[6] for b in scene) + draw(lattice_or_float(0.5, 40.0))
    if draw(st.booleans()):
        aim = _near_box(draw, draw(st.sampled_from(scene)))
        assume(aim[2] > 0.0)
        k = z_uav / aim[2]
        uav = (user[0] + k * (aim[0] - user[0]), user[1] + k * (aim[1] - user[1]), z_uav)
    else:
        uav = (draw(lattice_or_float(-60.0, 60.0)), draw(lattice_or_float(-60.0, 60.0)), z_uav)
    return scene, user, uav


@SETTINGS
@given(case=paper_cases())
@example(case=(TWIN, (0.0, 3.0, 0.0), (0.0, 40.0, 81.0)))
@example(case=(TWIN, (0.0, 3.0, 0.0), (0.0, 3.0, 81.0)))
@example(case=(TWIN, (-0.2, -8.0, 0.0), (0.3, 9.0, 100.0)))
@example(case=(TOWER, (5.01, 0.0, 0.0), (0.0, 0.0, 20.5)))
@example(case=(TOWER, (-7.5, 0.0, 0.0), (30.0, 0.0, 30.0)))
def test_equals_paper_algorithm1_on_axis_aligned_scenes(case):
    # Users on the ground outside every footprint, the UAV above every roof; the paper's
    # corners are computed from the same centres and sizes as the cuboids.
    scene, u, v = case
    assume(all(abs(u[0] - cx) > ln / 2.0 or abs(u[1] - cy) > wd / 2.0
               for cx, cy, ln, wd, *_ in scene))
    assume(away_from_band(scene, v, u, -TOL, 2.0 * TOL))
    with np.errstate(over='ignore'):   # the paper's b = (y_face - y_u) / (y_i - y_u)
        paper_blocked = not paper_algorithm1_los(v, u, _upper_vertices(scene))
    event(f'blocked: {paper_blocked}')
    assert blocked(scene, v, u) == paper_blocked
