"""BSplineCurve against scipy.interpolate.BSpline, and knot validation messages."""

import re

import numpy as np
import pytest
from scipy.interpolate import BSpline

from splinesynth import BSplineCurve, InputError
from splinesynth.geometry.bspline import clamped_uniform_knots


def random_knots(rng, n_control, order):
    """Clamped knots on [0, 5] with random interior values, one of them repeated order-1 times."""
    n_inner = n_control - order
    inner = np.sort(rng.uniform(0.2, 4.8, n_inner))
    if n_inner:
        m = min(order - 1, n_inner)
        inner[:m] = inner[0]
        inner = np.sort(inner)
    return np.concatenate([np.zeros(order), inner, np.full(order, 5.0)])


def knot_cases():
    rng = np.random.default_rng(7)
    for order in range(2, 11):
        for n_control in (order, order + 1, order + 4, order + 9):
            yield order, n_control, "clamped"
            if n_control > order:
                yield order, n_control, random_knots(rng, n_control, order)
        yield order, order, "bezier"


@pytest.mark.parametrize("order,n_control,knots", list(knot_cases()))
@pytest.mark.parametrize("dim", [2, 3])
def test_matches_scipy(order, n_control, knots, dim):
    rng = np.random.default_rng(order * 100 + n_control)
    points = rng.normal(scale=10.0, size=(n_control, dim))
    curve = BSplineCurve(points, order, knots)
    reference = BSpline(curve.knots, points, order - 1)
    a, b = curve.domain
    u = np.concatenate([np.linspace(a, b, 257), curve.knots[order:-order], rng.uniform(a, b, 50)])
    for m in (0, 1, 2):
        ours = curve.derivative(u, m) if m else curve.evaluate(u)
        ref = reference(u, nu=m)
        scale = max(1.0, np.abs(ref).max())
        assert np.abs(ours - ref).max() <= 1e-12 * scale


def test_clamped_uniform_example_from_the_paper():
    assert clamped_uniform_knots(7, 4).tolist() == [0, 0, 0, 0, 1, 2, 3, 4, 4, 4, 4]


def test_ends_are_interpolated_and_scalar_shape():
    points = [[0, 0], [1, 3], [4, 3], [5, 0], [7, 1]]
    curve = BSplineCurve(points, 3)
    assert curve.evaluate(curve.domain[0]).shape == (2,)
    assert np.allclose(curve.evaluate(curve.domain[0]), points[0])
    assert np.allclose(curve.evaluate(curve.domain[1]), points[-1])


def test_repeated_knot_makes_a_slope_discontinuity():
    points = [[0, 0], [1, 2], [2, 2], [3, 0], [4, 2], [5, 2], [6, 0]]
    curve = BSplineCurve(points, 4, [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2])
    assert np.allclose(curve.evaluate(1.0), points[3])  # C0 there: the curve passes its control point
    left = curve.derivative(1.0 - 1e-9)
    right = curve.derivative(1.0)
    assert not np.allclose(left / np.linalg.norm(left), right / np.linalg.norm(right), atol=1e-3)


def test_basis_matrix_rows_sum_to_one():
    curve = BSplineCurve(np.zeros((9, 2)), 5)
    u = curve.sample_parameters(31)
    assert np.allclose(curve.basis_matrix(u).sum(axis=1), 1.0, atol=1e-14)
    assert np.allclose(curve.basis_matrix(u, 1).sum(axis=1), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "knots,order,n_control,message",
    [
        ([0, 0, 0, 1, 1, 1], 3, 4, "n+k+1"),
        ([0, 0, 0, 0, 2, 1, 3, 3, 3, 3], 4, 6, "non-decreasing"),
        ([0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2], 4, 8, "multiplicity"),
        ([0, 0, 0, 0.5, 1, 2, 3, 3, 3, 3], 4, 6, "clamped"),
        ([0, 0, 0, 0, 1, 2, 3, 3, 3, 4], 4, 6, "clamped"),
        ([0, 0, 0, 0, 0, 1, 1, 1, 1, 1], 4, 6, "more than order"),
        ([1, 1, 1, 1, 1, 1, 1, 1], 4, 4, "empty domain"),
        ([0, 0, 0, np.nan, 1, 1, 1], 3, 4, "NaN"),
    ],
)
def test_knot_validation_says_what_is_wrong(knots, order, n_control, message):
    with pytest.raises(InputError, match=re.escape(message)):
        BSplineCurve(np.zeros((n_control, 2)), order, knots)


@pytest.mark.parametrize(
    "order,n_control,message",
    [(1, 4, "order must be in 2..10"), (11, 12, "order must be in 2..10"), (5, 4, "at least 5 control points")],
)
def test_order_validation(order, n_control, message):
    with pytest.raises(InputError, match=message):
        BSplineCurve(np.zeros((n_control, 2)), order)


def test_bezier_needs_order_equal_to_count():
    with pytest.raises(InputError, match="bezier"):
        BSplineCurve(np.zeros((5, 2)), 4, "bezier")


def test_bad_control_points():
    with pytest.raises(InputError, match="shape"):
        BSplineCurve(np.zeros((5, 4)), 4)
    with pytest.raises(InputError, match="NaN"):
        BSplineCurve([[0, 0], [np.inf, 1], [2, 2]], 2)


def test_parameters_outside_the_domain_are_refused():
    curve = BSplineCurve(np.zeros((4, 2)), 4)
    with pytest.raises(InputError, match="domain"):
        curve.evaluate(1.5)
