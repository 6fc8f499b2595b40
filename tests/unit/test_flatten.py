"""Conservative flattening: every point of the true curve (evaluated by ezdxf's construction
tools or scipy, never by our code) is inside or on the flattened obstacle, holes shrink instead of
growing, and the polygon stays within the chordal tolerance of the curve. Also the B-spline ->
Bézier split against scipy's B-spline evaluation."""

from __future__ import annotations

import math

import ezdxf
import numpy as np
import pytest
import shapely
from ezdxf.math import BSpline, ConstructionArc, ConstructionEllipse, bulge_to_arc, closed_uniform_bspline
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline as ScipyBSpline

from splinesynth.geometry.arrangement.flatten import FlatRing, conservative_ring
from splinesynth.geometry.arrangement.segments import bspline_beziers
from splinesynth.io.dxf.read import read_drawing

SLOW = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much],
)


def obstacle_shape(obstacle) -> shapely.Polygon:
    return shapely.Polygon(obstacle.outline, obstacle.holes)


def assert_covers(shape: shapely.Geometry, points: np.ndarray, scale: float) -> None:
    """All points inside or on the shape (up to rounding of coordinates)."""
    grown = shape.buffer(1e-9 * scale, join_style="mitre")
    inside = shapely.covers(grown, shapely.points(points))
    assert inside.all(), f"{(~inside).sum()} of {len(points)} true points outside, e.g. {points[~inside][:3]}"


def assert_close(shape: shapely.Geometry, points: np.ndarray, tol: float) -> None:
    """The shape's boundary stays within ~tol of the true curve (both ways)."""
    curve = shapely.LinearRing(points)
    ring = np.asarray(shape.exterior.coords)
    probes = np.concatenate([ring, 0.5 * (ring[1:] + ring[:-1])])  # vertices and edge midpoints
    assert shapely.distance(curve, shapely.points(probes)).max() <= 2.0 * tol
    assert shapely.distance(shape.exterior, shapely.points(points)).max() <= 2.0 * tol


def read_one(tmp_path, build, **options):
    doc = ezdxf.new("R2010")
    build(doc.modelspace())
    path = tmp_path / "case.dxf"
    doc.saveas(path)
    drawing = read_drawing(path, **options)
    return drawing


def test_circle(tmp_path):
    drawing = read_one(tmp_path, lambda msp: msp.add_circle((3, -2), 5.0), chord_tolerance=0.01)
    (obstacle,) = drawing.obstacles
    true = np.array([(v.x, v.y) for v in ConstructionArc((3, -2), 5.0, 0, 360).vertices(np.linspace(0, 360, 3601))])
    shape = obstacle_shape(obstacle)
    assert_covers(shape, true, 5.0)
    assert_close(shape, true[:-1], 0.01)
    assert len(obstacle.pieces) == 1


def test_circle_hole_shrinks(tmp_path):
    def build(msp):
        msp.add_lwpolyline([(-10, -10), (10, -10), (10, 10), (-10, 10)], close=True)
        msp.add_circle((1, 2), 4.0)

    drawing = read_one(tmp_path, build, chord_tolerance=0.02)
    (obstacle,) = drawing.obstacles
    assert len(obstacle.holes) == 1
    true = np.array([(v.x, v.y) for v in ConstructionArc((1, 2), 4.0, 0, 360).vertices(np.linspace(0, 360, 3601))])
    assert_covers(obstacle_shape(obstacle), true, 10.0)
    radius = np.hypot(obstacle.holes[0][:, 0] - 1, obstacle.holes[0][:, 1] - 2)
    assert radius.max() <= 4.0 * (1 + 1e-12), "a hole vertex lies outside the true hole"
    assert radius.min() >= 4.0 - 0.02 * 1.01


@pytest.mark.slow
@SLOW
@given(
    center=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    major=st.floats(0.01, 100),
    ratio=st.floats(0.02, 1.0),
    angle=st.floats(0, 2 * math.pi),
    tol=st.sampled_from([1e-4, 1e-3, 1e-2]),
)
def test_ellipse(tmp_path, center, major, ratio, angle, tol):
    tol *= major
    axis = (major * math.cos(angle), major * math.sin(angle), 0.0)
    drawing = read_one(tmp_path, lambda msp: msp.add_ellipse(center, axis, ratio), chord_tolerance=tol)
    (obstacle,) = drawing.obstacles
    tool = ConstructionEllipse(center=center, major_axis=axis, ratio=ratio)
    true = np.array([(v.x, v.y) for v in tool.vertices(np.linspace(0, 2 * math.pi, 4001))])
    shape = obstacle_shape(obstacle)
    assert_covers(shape, true, major + max(map(abs, center)))
    assert_close(shape, true[:-1], tol)


@pytest.mark.slow
@SLOW
@given(
    bulges=st.lists(st.floats(-2.5, 2.5).filter(lambda b: abs(b) > 1e-3 or b == 0), min_size=4, max_size=4),
    tol=st.sampled_from([1e-3, 1e-2, 5e-2]),
)
def test_bulge_polyline(tmp_path, bulges, tol):
    corners = [(0, 0), (10, 0), (10, 6), (0, 6)]
    true = []
    for i, b in enumerate(bulges):
        p, q = corners[i], corners[(i + 1) % 4]
        if b == 0:
            true += [np.linspace(p, q, 50)]
            continue
        center, start, end, radius = bulge_to_arc(p, q, b)
        arc = ConstructionArc(center, radius, math.degrees(start), math.degrees(end))
        pts = np.array([(v.x, v.y) for v in arc.vertices(arc.angles(400))])
        true.append(pts if b > 0 else pts[::-1])
    true = np.concatenate(true)
    assume(shapely.Polygon(true).is_valid)  # a self-crossing outline is refused by the reader
    drawing = read_one(
        tmp_path,
        lambda msp: msp.add_lwpolyline(
            [(x, y, 0, 0, b) for (x, y), b in zip(corners, bulges)], format="xyseb", close=True
        ),
        chord_tolerance=tol,
    )
    union = shapely.union_all([obstacle_shape(o) for o in drawing.obstacles])
    assert_covers(union, true, 20.0)


@pytest.mark.slow
@SLOW
@given(
    n=st.integers(7, 12),
    noise=st.floats(0.0, 0.45),
    seed=st.integers(0, 2**31),
    degree=st.integers(2, 5),
    rational=st.booleans(),
)
def test_closed_spline(tmp_path, n, noise, seed, degree, rational):
    rng = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 10 * (1 + noise * rng.uniform(-1, 1, n))
    ctrl = [(x, y, 0.0) for x, y in zip(r * np.cos(a), r * np.sin(a))]
    weights = rng.uniform(0.3, 3.0, n).tolist() if rational else None
    tool = closed_uniform_bspline(ctrl, order=degree + 1, weights=weights)

    def build(msp):
        spline = msp.add_open_spline(tool.control_points, degree=degree, knots=tool.knots())
        if rational:
            spline.weights = tool.weights()
        spline.closed = True

    true = np.array(
        [(v.x, v.y) for v in tool.points(np.linspace(tool.knots()[degree], tool.knots()[-degree - 1], 4001))]
    )
    assume(shapely.Polygon(true).is_valid)
    drawing = read_one(tmp_path, build, chord_tolerance=0.01)
    (obstacle,) = drawing.obstacles
    shape = obstacle_shape(obstacle)
    assert_covers(shape, true, 20.0)
    assert_close(shape, true[:-1], 0.01)


def test_insert_non_uniform_scale_turns_circle_into_ellipse(tmp_path):
    def build(msp):
        block = msp.doc.blocks.new("B")
        block.add_circle((1, 0), 2.0)
        msp.add_blockref("B", (5, 5), dxfattribs={"xscale": 3.0, "yscale": -0.5, "rotation": 30.0})

    drawing = read_one(tmp_path, build, chord_tolerance=1e-3)
    (obstacle,) = drawing.obstacles
    insert = None
    doc = ezdxf.readfile(tmp_path / "case.dxf")
    insert = doc.modelspace().query("INSERT")[0]
    m = insert.matrix44()
    circle = [(1 + 2 * math.cos(t), 2 * math.sin(t), 0.0) for t in np.linspace(0, 2 * math.pi, 4001)]
    true = np.array([(v.x, v.y) for v in m.transform_vertices(circle)])
    shape = obstacle_shape(obstacle)
    assert_covers(shape, true, 10.0)
    assert_close(shape, true[:-1], 1e-3)
    assert shape.area == pytest.approx(math.pi * 2 * 2 * 3.0 * 0.5, rel=1e-3)


def test_reversed_ring_keeps_bounds_on_their_chords():
    pts = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], dtype=float)
    ring = FlatRing(pts, np.array([0.0, 0.1, 0.0, 0.0]), np.array([0.2, 0.0, 0.0, 0.3]))
    back = ring.reversed()
    # chord (4,0)->(4,3) had 0.1 on its left; run backwards it is (4,3)->(4,0) with 0.1 on its right
    for i in range(4):
        a, b = back.points[i], back.points[(i + 1) % 4]
        j = [k for k in range(4) if np.all(pts[k] == b) and np.all(pts[(k + 1) % 4] == a)][0]
        assert back.left[i] == ring.right[j] and back.right[i] == ring.left[j]


def test_conservative_ring_keeps_straight_polygons():
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float)
    ring = FlatRing(square, np.zeros(4), np.zeros(4))
    np.testing.assert_array_equal(conservative_ring(ring, material_left=True), square)


def scipy_curve(ctrl, knots, degree, weights):
    w = np.ones(len(ctrl)) if weights is None else weights
    h = ScipyBSpline(knots, np.column_stack([ctrl * w[:, None], w]), degree)
    return lambda u: h(u)[:, :2] / h(u)[:, 2:]


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(2, 12),
    degree=st.integers(1, 5),
    clamped=st.booleans(),
    rational=st.booleans(),
    repeat=st.booleans(),
    seed=st.integers(0, 2**31),
)
def test_bspline_to_bezier_matches_scipy(n, degree, clamped, rational, repeat, seed):
    assume(n > degree)
    rng = np.random.default_rng(seed)
    ctrl = rng.uniform(-5, 5, (n, 2))
    inner = np.sort(rng.uniform(0, 1, n - degree - 1))
    if repeat and len(inner):
        k = len(inner) // 2
        inner[k : k + degree] = inner[k]  # an interior knot repeated up to p times
    if clamped:
        knots = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    else:
        knots = np.sort(rng.uniform(-1, 2, n + degree + 1))
        assume(np.all(np.diff(knots) > 1e-3))
    weights = rng.uniform(0.2, 4.0, n) if rational else None
    pieces = bspline_beziers(ctrl, knots, degree, weights)
    lo, hi = knots[degree], knots[n]
    spans = [(a, b) for a, b in zip(np.unique(knots), np.unique(knots)[1:]) if a >= lo and b <= hi]
    assert len(pieces) == len(spans)
    curve = scipy_curve(ctrl, knots, degree, weights)
    t = np.linspace(0, 1, 21)
    for piece, (a, b) in zip(pieces, spans):
        expected = curve(a + t * (b - a))
        atol = 1e-9 * (1 + np.abs(ctrl).max())
        if hasattr(piece, "point"):
            np.testing.assert_allclose(piece.point(t), expected, atol=atol)
        else:  # a straight span: same ends, and the (rationally paced) curve stays on it
            np.testing.assert_allclose([piece.a, piece.b], expected[[0, -1]], atol=atol)
            d = piece.b - piece.a
            off = (expected - piece.a) @ np.array([-d[1], d[0]]) / np.hypot(*d)
            assert np.abs(off).max() <= atol


def test_ezdxf_bspline_agrees_for_a_fit_point_spline(tmp_path):
    fit = [(0, 0), (4, 3), (8, 0), (4, -3), (0, 0)]
    drawing = read_one(tmp_path, lambda msp: msp.add_spline(fit), chord_tolerance=0.005)
    tool = ezdxf.readfile(tmp_path / "case.dxf").modelspace().query("SPLINE")[0].construction_tool()
    true = np.array([(v.x, v.y) for v in tool.points(np.linspace(0, tool.max_t, 3001))])
    (obstacle,) = drawing.obstacles
    assert_covers(obstacle_shape(obstacle), true, 10.0)
    assert isinstance(tool, BSpline)
