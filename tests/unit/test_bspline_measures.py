"""BSplineCurve.length() against scipy.integrate.quad of |P'(u)| (scipy's own BSpline derivative),
and BSplineCurve.curvature(u) against the formula on scipy BSpline derivatives."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import BSpline

from splinesynth import BSplineCurve
from splinesynth.geometry import bspline

CUSP = [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]  # a Bezier whose P'(1/2) = 0: a cusp


def random_curve(seed: int, order: int, n_control: int, dim: int) -> BSplineCurve:
    rng = np.random.default_rng(seed)
    inner = np.sort(rng.uniform(0.3, 4.7, n_control - order))
    knots = np.concatenate([np.zeros(order), inner, np.full(order, 5.0)])
    return BSplineCurve(rng.normal(scale=10.0, size=(n_control, dim)), order, knots)


def quad_length(curve: BSplineCurve) -> float:
    """The arc length by adaptive QUADPACK on each knot span of scipy's derivative spline."""
    speed = BSpline(curve.knots, curve.control_points, curve.degree).derivative(1)
    breaks = np.unique(curve.knots)
    return sum(
        quad(lambda u: float(np.linalg.norm(speed(u))), a, b, epsabs=0.0, epsrel=1e-13, limit=200)[0]
        for a, b in zip(breaks[:-1], breaks[1:])
    )


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("order,n_control", [(2, 5), (3, 3), (4, 4), (4, 9), (6, 12), (10, 14)])
def test_length_matches_quad(order, n_control, dim):
    curve = random_curve(order * 31 + n_control, order, n_control, dim)
    assert curve.length() == pytest.approx(quad_length(curve), rel=1e-11)


def test_length_of_a_straight_segment_and_of_a_cusp():
    line = BSplineCurve([[0.0, 0.0], [1.0, 2.0], [2.0, 4.0], [3.0, 6.0]], 4)
    assert line.length() == pytest.approx(np.hypot(3.0, 6.0), rel=1e-14)
    cusp = BSplineCurve(CUSP, 4, "bezier")  # |P'| has a kink at the stop: the halving finds it
    assert cusp.length() == pytest.approx(quad_length(cusp), rel=1e-11)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("order,n_control", [(3, 5), (4, 4), (4, 9), (7, 10)])
def test_curvature_matches_the_formula_on_scipy_derivatives(order, n_control, dim):
    curve = random_curve(order * 7 + n_control + dim, order, n_control, dim)
    spline = BSpline(curve.knots, curve.control_points, curve.degree)
    u = np.linspace(0.0, 5.0, 257)
    d1, d2 = spline.derivative(1)(u), spline.derivative(2)(u)
    if dim == 2:
        cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    else:
        cross = np.linalg.norm(np.cross(d1, d2), axis=1)
    expected = cross / np.linalg.norm(d1, axis=1) ** 3
    inside = ~np.isin(u, curve.knots)  # at a knot scipy and we may take different one-sided limits
    assert np.allclose(curve.curvature(u)[inside], expected[inside], rtol=1e-9, atol=0.0)
    assert curve.curvature(2.5) == pytest.approx(float(expected[128]), rel=1e-9)
    assert np.ndim(curve.curvature(2.5)) == 0 and curve.curvature(u).shape == u.shape


def test_curvature_of_a_line_is_zero_and_of_a_stop_is_infinite():
    line = BSplineCurve([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]], 3)
    assert np.array_equal(line.curvature([0.0, 0.5, 1.0]), np.zeros(3))
    stop = BSplineCurve(CUSP, 4, "bezier")
    assert stop.curvature(0.5) == np.inf and np.isfinite(stop.curvature(0.4))


@pytest.mark.parametrize(
    "order, knots",
    [
        (4, [0, 0, 0, 0, 1, 1, 1, 2, 3, 3, 3, 3]),  # a knot of multiplicity k-1: a corner at u = 1
        (3, [0, 0, 0, 1e-6, 2, 2, 5, 5, 5]),  # a span a millionth of the others, then a corner
        (5, [0, 0, 0, 0, 0, 0.5, 0.5000001, 4, 4, 4, 4, 4]),  # two knots 1e-7 apart
    ],
)
def test_length_matches_quad_across_corners_and_tiny_spans(order, knots, monkeypatch):
    """Spans of very different widths and knots of high multiplicity (|P'| jumps at a corner):
    each span is integrated on its own, against QUADPACK span by span, in a few thousand
    Gauss intervals (a span far shorter than the others once took millions: its share of rtol is
    below the rounding of its estimates)."""
    n_control = len(knots) - order
    points = np.random.default_rng(len(knots) * order).normal(scale=5.0, size=(n_control, 2))
    curve = BSplineCurve(points, order, np.asarray(knots, dtype=float))
    intervals = count_intervals(monkeypatch)
    assert curve.length() == pytest.approx(quad_length(curve), rel=1e-11)
    assert 0 < sum(intervals) < 5_000


def count_intervals(monkeypatch) -> list[int]:
    """The number of intervals of each Gauss quadrature length() asks for, as it asks."""
    counts: list[int] = []
    quadrature = bspline._DerivativePieces.gauss_length

    def counted(self, a, b, span):
        counts.append(len(a))
        return quadrature(self, a, b, span)

    monkeypatch.setattr(bspline._DerivativePieces, "gauss_length", counted)
    return counts


def test_length_refines_at_most_max_intervals_at_once(monkeypatch):
    """Without the rounding floor the tiny span never converges: the cap stops the refinement
    (at most MAX_INTERVALS intervals, halved into twice as many Gauss intervals) and the length
    is still the estimate it has."""
    curve = BSplineCurve(np.random.default_rng(27).normal(scale=5.0, size=(6, 2)), 3, [0, 0, 0, 1e-6, 2, 2, 5, 5, 5])
    monkeypatch.setattr(bspline, "ROUNDING", 0.0)
    monkeypatch.setattr(bspline, "MAX_INTERVALS", 64)
    intervals = count_intervals(monkeypatch)
    assert curve.length() == pytest.approx(quad_length(curve), rel=1e-11)
    assert max(intervals) <= 2 * 64 and len(intervals) < bspline.MAX_HALVINGS
