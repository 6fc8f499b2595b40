"""The certified clearance stays a true lower bound when the curve enters an obstacle: it is the
penetration depth below the obstacle's boundary, however the obstacle was cut into convex pieces.

Reference: shapely on the obstacle's polygon (outline and holes), minus the distance to its
boundary inside, at 20001 parameters of the curve evaluated by scipy.interpolate.BSpline. Sampling
can only miss the true minimum from above, so the certified value must lie below the reference and
within the sampling gap of it."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.interpolate import BSpline

from splinesynth.errors import InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import _certify, bezier_segments, certified_clearance
from splinesynth.geometry.obstacles import Obstacle, pack_obstacles
from splinesynth.geometry.penetration import union_boundaries

SAMPLES = 20001
L_SHAPE = [(0, 0), (6, 0), (6, 2), (2, 2), (2, 6), (0, 6)]
CUP = [(0, 0), (10, 0), (10, 6), (8, 6), (8, 2), (2, 2), (2, 6), (0, 6)]
FRAME = ([(0, 0), (8, 0), (8, 8), (0, 8)], [(2, 2), (2, 6), (6, 6), (6, 2)])  # a square ring


def reference(curve: BSplineCurve, polygons: list[shapely.Polygon]) -> tuple[float, float]:
    """(min signed distance over the samples, its parameter): shapely, scipy evaluation."""
    a, b = curve.domain
    u = np.linspace(a, b, SAMPLES)
    points = shapely.points(BSpline(curve.knots, curve.control_points, curve.degree)(u))
    signed = np.full(u.size, np.inf)
    for polygon in polygons:
        inside = shapely.contains(polygon, points) | shapely.touches(polygon, points)
        depth = shapely.distance(polygon.boundary, points)
        signed = np.minimum(signed, np.where(inside, -depth, depth))
    k = int(np.argmin(signed))
    return float(signed[k]), float(u[k])


def per_piece(curve: BSplineCurve, packed) -> float:
    """What the search over the convex pieces alone certifies (the clearance before this fix)."""
    segments, lo, hi = bezier_segments(curve)
    return float(_certify(segments, lo, hi, packed.vertices, packed.normals, packed.piece_start, 1e-9, 60)[0])


def test_a_start_0_77_inside_a_nonconvex_obstacle_reports_minus_0_77_at_u_0():
    # the start lies on the seam of the L's two convex pieces, 0.77 below the outline: 0 deep in
    # each piece, so the per-piece search reported a shallower -0.383 somewhere along the curve
    obstacle = Obstacle.from_polygon(L_SHAPE)
    assert len(obstacle.pieces) == 2
    packed = pack_obstacles([obstacle], 0.5)
    curve = BSplineCurve([(0.77, 0.77), (-1, 1.5), (-3, 2), (-5, 2)], 4)
    assert per_piece(curve, packed) > -0.4  # the old answer: no lower bound of -0.77
    depth, at = reference(curve, [shapely.Polygon(L_SHAPE)])
    assert depth == pytest.approx(-0.77, abs=1e-12) and at == 0.0
    c = certified_clearance(curve, packed)
    assert c.distance == pytest.approx(-0.77, abs=1e-8)
    assert c.distance <= depth + 1e-12
    assert c.parameter == pytest.approx(0.0, abs=1e-6)
    assert c.obstacle == 0


def test_a_start_0_77_inside_a_box_is_0_77_deep():
    packed = pack_obstacles([Obstacle.from_polygon([(0, 0), (4, 0), (4, 4), (0, 4)])], 1.0)
    c = certified_clearance(BSplineCurve([(0.77, 2), (-2, 2), (-4, 3), (-6, 5)], 4), packed)
    assert (c.distance, c.parameter, c.obstacle) == (pytest.approx(-0.77, abs=1e-12), 0.0, 0)


@pytest.mark.parametrize(
    ("outline", "holes"), [(L_SHAPE, ()), (CUP, ()), FRAME], ids=["L shape", "cup", "ring with a hole"]
)
@pytest.mark.parametrize("seed", range(6))
def test_curves_through_a_nonconvex_obstacle_match_shapely_from_below(outline, holes, seed):
    rng = np.random.default_rng(seed)
    obstacle = Obstacle.from_polygon(outline, [holes] if holes else ())
    packed = pack_obstacles([obstacle], 0.5)
    polygon = shapely.Polygon(outline, [holes] if holes else None)
    order = int(rng.integers(2, 6))
    points = rng.uniform(-1, 11, size=(order + int(rng.integers(0, 4)), 2))
    curve = BSplineCurve(points, order)
    depth, _ = reference(curve, [polygon])
    c = certified_clearance(curve, packed)
    # the true minimum lies in [distance, upper_bound]; the samples see it from above
    assert c.distance <= c.upper_bound + 1e-12
    assert c.distance <= depth + 1e-9
    speed = float(np.abs(np.diff(curve.evaluate(np.linspace(*curve.domain, SAMPLES)), axis=0)).max())
    assert depth - c.distance <= 2 * speed + 1e-8  # within the samples' spacing along the curve


def test_two_obstacles_each_is_measured_whole():
    cup, box = Obstacle.from_polygon(CUP), Obstacle.from_polygon([(20, 0), (24, 0), (24, 4), (20, 4)])
    packed = pack_obstacles([box, cup], 0.5)
    # a polyline through the box 0.5 below its top, then 1 deep along the cup's base
    curve = BSplineCurve([(30, 3.5), (18, 3.5), (12, 1), (5, 1)], 2)
    depth, _ = reference(curve, [shapely.Polygon(CUP), shapely.Polygon([(20, 0), (24, 0), (24, 4), (20, 4)])])
    assert depth == pytest.approx(-1.0, abs=1e-12)
    c = certified_clearance(curve, packed)
    assert c.distance <= depth + 1e-12 and c.distance == pytest.approx(depth, abs=1e-8)
    assert c.obstacle == 1


def test_a_curve_outside_every_piece_keeps_the_per_piece_answer_bit_for_bit():
    packed = pack_obstacles([Obstacle.from_polygon(CUP)], 0.5)
    curve = BSplineCurve([(3, 5), (4, 3), (6, 3), (7, 5)], 4)  # inside the cup's hollow, clear of it
    c = certified_clearance(curve, packed)
    assert c.distance > 0.0 and c.distance == per_piece(curve, packed)


def test_the_union_boundary_drops_the_seams_and_keeps_the_outline():
    packed = pack_obstacles([Obstacle.from_polygon(FRAME[0], [FRAME[1]])], 0.5)
    segments, start = union_boundaries(packed, 1e-9)
    assert start.tolist() == [0, len(segments)]
    lines = shapely.MultiLineString([s.reshape(2, 2) for s in segments])
    boundary = shapely.Polygon(FRAME[0], [FRAME[1]]).boundary
    assert lines.length == pytest.approx(boundary.length, rel=1e-12)  # 32 + 16: nothing missing, no seam
    assert shapely.hausdorff_distance(lines, boundary) < 1e-9


def _box_corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], float)


def test_3d_a_start_on_the_seam_of_a_box_cut_in_two_is_as_deep_as_in_the_box():
    from splinesynth.geometry.clearance3d import certified_clearance_3d

    halves = [_box_corners((0, 0, 0), (2, 4, 4)), _box_corners((2, 0, 0), (4, 4, 4))]
    obstacle = Obstacle.from_mesh(_box_corners((0, 0, 0), (4, 4, 4)), np.zeros((0, 3), dtype=int), halves)
    packed = pack_obstacles([obstacle], 0.5, 3)
    curve = BSplineCurve([(2, 1.5, 2), (-2, 1.5, 2), (-4, 3, 2), (-6, 5, 2)], 4)  # 0 deep in each half
    u = np.linspace(0, 1, SAMPLES)
    x = BSpline(curve.knots, curve.control_points, curve.degree)(u)
    inside = np.all((x > 0) & (x < 4), axis=1)
    depth = np.where(inside, np.minimum(x, 4 - x).min(axis=1), -np.inf).max()  # the box's own depth, analytic
    c = certified_clearance_3d(curve, packed)
    assert c.distance <= -depth + 1e-12 and c.distance == pytest.approx(-depth, abs=1e-4)  # the samples: a V-shaped min
    assert c.upper_bound >= c.distance


def test_pieces_given_by_hand_are_cleaned_or_refused():
    """A piece given with its ring's closing copy had a zero-length edge, whose NaN normal made
    the piece's lower bound +inf: the search passed over it and certified +0.3 for a line through
    a 0.4-wide box (true: -0.2). The repeated vertex is now dropped; a clockwise, self-crossing
    or non-finite piece is refused, and so is a self-crossing outline."""
    box = np.array([(0, -1), (0.4, -1), (0.4, 1), (0, 1)], dtype=float)
    line = BSplineCurve([(-1, 0), (0.2, 0.0), (1.4, 0)], 2)
    closed = Obstacle(box, (), (np.vstack([box, box[:1]]),))
    c = certified_clearance(line, pack_obstacles([closed], 0.1))
    depth, _ = reference(line, [shapely.Polygon(box)])
    assert depth == pytest.approx(-0.2, abs=1e-9) and c.distance <= depth + 1e-12
    assert c.distance == pytest.approx(-0.2, abs=1e-8)
    star = 10 * np.column_stack(
        [np.cos(np.pi / 2 + 4 * np.pi * np.arange(5) / 5), np.sin(np.pi / 2 + 4 * np.pi * np.arange(5) / 5)]
    )
    for piece in (box[::-1], star, np.array([(0, 0), (1, 0), (np.nan, 1)])):
        with pytest.raises(InputError, match="convex piece 1 is not a convex counter-clockwise polygon"):
            pack_obstacles([Obstacle(box, (), (piece,), source="hand")], 0.1)
    with pytest.raises(InputError, match=r"its outline crosses itself \(it turns 2 times around\)"):
        Obstacle.from_polygon(star)


def test_cleaning_keeps_a_small_tip_far_from_the_origin():
    """Collinearity is judged against the ring's own size (and a few ulps), not against |x|: a tip
    0.9e-6 high on a 10-wide ring at x = 1e6 was cut off, and the certified clearance was 9e-7
    too high."""
    ring = np.array([(1e6, 0), (1e6 + 5, 0.9e-6), (1e6 + 10, 0), (1e6 + 10, -5), (1e6, -5)])
    obstacle = Obstacle.from_polygon(ring)
    assert len(obstacle.outline) == 5
    line = BSplineCurve([(1e6 - 1, 1e-6), (1e6 + 11, 1e-6)], 2)
    c = certified_clearance(line, pack_obstacles([obstacle], 0.1))
    assert c.distance == pytest.approx(1e-7, abs=1e-9)
