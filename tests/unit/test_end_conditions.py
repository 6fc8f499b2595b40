"""Curvature bound and G1 end tangents, checked on the synthesized curves themselves."""

import numpy as np
import pytest

from splinesynth import InputError, make_problem, synthesize
from splinesynth.geometry.obstacles import Obstacle

BOX = Obstacle.from_polygon([[4, -1], [6, -1], [6, 1], [4, 1]])


def sampled_curvature(curve, n=2001):
    u = curve.sample_parameters(n)
    d1, d2 = curve.derivative(u, 1), curve.derivative(u, 2)
    return np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3


def test_end_tangents_are_kept_exactly():
    start, end = np.array([1.0, 2.0]), np.array([1.0, -1.0])
    problem = make_problem(
        [BOX],
        [[0, 0], [10, 0]],
        {
            "curve": {"order": 4, "control_points": 6, "start_tangent": start.tolist(), "end_tangent": end.tolist()},
            "cost": {"tolerance": 0.5},
            "anneal": {"restarts": 2},
        },
    )
    result = synthesize(problem, seed=7)
    a, b = result.curve.domain
    for u, want in ((a, start), (b, end)):
        d = result.curve.derivative(u)
        assert abs(d[0] * want[1] - d[1] * want[0]) <= 1e-12 * np.linalg.norm(d) * np.linalg.norm(want)
        assert np.dot(d, want) > 0
    assert result.cost["obstacle"] == 0.0


def test_end_tangent_validation():
    with pytest.raises(InputError, match="nonzero direction"):
        make_problem([], [[0, 0], [1, 0]], {"curve": {"start_tangent": [0, 0]}})
    with pytest.raises(InputError, match="3 coordinates, the path has 2"):
        make_problem([], [[0, 0], [1, 0]], {"curve": {"end_tangent": [0, 0, 1]}})
    with pytest.raises(InputError, match="at least 4 control points"):
        make_problem(
            [],
            [[0, 0], [1, 0]],
            {"curve": {"order": 3, "control_points": 3, "start_tangent": [1, 0], "end_tangent": [1, 0]}},
        )


def test_curvature_bound_is_charged_only_above_the_bound():
    base = {
        "curve": {"order": 4, "control_points": 7},
        "cost": {"tolerance": 0.5, "K5": 5.0},
        "anneal": {"restarts": 2},
    }
    minimize = synthesize(make_problem([BOX], [[0, 0], [10, 0.5]], base), seed=11)
    kappa_max = 0.5 * sampled_curvature(minimize.curve).max()
    bounded_settings = {**base, "cost": {**base["cost"], "curvature_max": kappa_max}}
    bounded_problem = make_problem([BOX], [[0, 0], [10, 0.5]], bounded_settings)
    assert bounded_problem.cost.curvature == "bound"
    bounded = synthesize(bounded_problem, seed=11)
    # the bound's penalty is zero exactly when every sample keeps the bound
    u = bounded.curve.sample_parameters(bounded_problem.cost.samples)
    d1, d2 = bounded.curve.derivative(u, 1), bounded.curve.derivative(u, 2)
    kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3
    expected = 5.0 * np.maximum(kappa - kappa_max, 0).sum()
    assert bounded.cost["curvature"] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_bound_needs_a_value():
    with pytest.raises(InputError, match="needs curvature_max"):
        make_problem([], [[0, 0], [1, 0]], {"cost": {"curvature": "bound"}})
