"""The numba cost kernel against a slow, readable reference built on scipy and shapely."""

import numpy as np
import pytest
from scipy.interpolate import BSpline
from shapely.geometry import Point, Polygon

from splinesynth import make_problem
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.pipeline.curve import kernel_inputs
from splinesynth.pipeline.kernels.curve_cost import curve_cost
from splinesynth.pipeline.kernels.types import Scratch


def signed_distance(polygon: Polygon, xy) -> float:
    p = Point(xy)
    d = polygon.exterior.distance(p)
    return -d if polygon.covers(p) and not polygon.exterior.covers(p) else d


def reference_cost(P, problem):
    """PAPER section 3, term by term, with independent libraries."""
    curve, c = problem.initial_curve, problem.cost
    u = np.linspace(*curve.domain, c.samples)
    spline = BSpline(curve.knots, P, curve.order - 1)
    S = spline(u)
    obstacle = 0.0
    for s in S:
        for ob in problem.obstacles:
            d = min(signed_distance(Polygon(piece), s) for piece in ob.pieces)
            if d <= 0:
                obstacle += c.K2 * c.tolerance + c.K1 * abs(d) if c.inside == "depth" else c.K1
            elif d < c.tolerance:
                obstacle += c.K2 * (c.tolerance - d)
    seg = np.linalg.norm(np.diff(S, axis=0), axis=1)
    length_total = seg.sum()
    chord = np.linalg.norm(P[-1] - P[0])
    length = c.K3 * (length_total - chord)
    parametric = c.K4 * np.sum((seg - length_total / (c.samples - 1)) ** 2)
    d1, d2 = spline(u, nu=1), spline(u, nu=2)
    kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3
    if c.curvature == "bound":
        kappa = np.maximum(kappa - c.curvature_max, 0.0)
    curvature = c.K5 * kappa.sum()
    total = obstacle + length + parametric + curvature
    return np.array([total, obstacle, length, parametric, curvature])


def l_shape():
    """A nonconvex obstacle given as two convex pieces: it must be charged once per sample."""
    a = np.array([[4.0, -1.0], [6.0, -1.0], [6.0, 4.0], [4.0, 4.0]])
    b = np.array([[6.0, -1.0], [9.0, -1.0], [9.0, 1.0], [6.0, 1.0]])
    outline = np.array([[4, -1], [9, -1], [9, 1], [6, 1], [6, 4], [4, 4]], dtype=float)
    return Obstacle(outline, (), (a, b), "L")


@pytest.mark.parametrize("inside", ["constant", "depth"])
@pytest.mark.parametrize(
    "order,n_control,K5,bound",
    [(4, 4, 0.0, None), (4, 7, 1.5, None), (3, 9, 0.7, None), (6, 8, 0.0, None), (4, 7, 2.0, 0.05), (5, 6, 1.0, 0.3)],
)
def test_kernel_matches_reference(inside, order, n_control, K5, bound):
    rng = np.random.default_rng(n_control * 10 + order)
    triangle = Obstacle.from_polygon([[10, 2], [13, -2], [14, 3]])
    settings = {
        "curve": {"order": order, "control_points": n_control},
        "cost": {
            "K1": 75.0,
            "K2": 30.0,
            "K3": 1.3,
            "K4": 0.7,
            "K5": K5,
            "tolerance": 0.8,
            "samples": 41,
            "inside": inside,
        },
    }
    if bound is not None:
        settings["cost"]["curvature_max"] = bound
    problem = make_problem([l_shape(), triangle], [[0, 0], [16, 1]], settings)
    k = kernel_inputs(problem)
    n_samples = problem.cost.samples
    buffers = [np.empty((n_samples, 2)) for _ in range(3)]
    for _ in range(25):
        P = problem.initial_curve.control_points + rng.normal(scale=2.0, size=(n_control, 2))
        P[0], P[-1] = problem.initial_curve.control_points[[0, -1]]
        terms = np.empty(5)
        total = curve_cost(P, k.basis, k.cost, Scratch(*buffers, terms))
        ref = reference_cost(P, problem)
        assert total == terms[0]
        assert np.allclose(terms, ref, rtol=1e-10, atol=1e-9), (terms, ref)


def test_a_straight_evenly_parametrized_line_costs_nothing():
    problem = make_problem([], [[0, 0], [10, 0]], {"curve": {"order": 4, "control_points": 4}})
    k = kernel_inputs(problem)
    terms = np.empty(5)
    buffers = [np.empty((31, 2)) for _ in range(3)]
    P = np.array([[0, 0], [10 / 3, 0], [20 / 3, 0], [10, 0]])
    curve_cost(P, k.basis, k.cost, Scratch(*buffers, terms))
    assert np.allclose(terms, 0.0, atol=1e-12)
