"""The clearance guarantee: the continuous curve keeps the tolerance, checked independently with
shapely on dense samples, where the paper's sampled cost alone lets it cut corners."""

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BSpline
from shapely.geometry import Point, Polygon

import splinesynth as ss

PAPER = Path(__file__).resolve().parents[2] / "data" / "paper"


def dense_clearance(result, n=20_001):
    curve = result.curve
    points = BSpline(curve.knots, curve.control_points, curve.degree)(np.linspace(*curve.domain, n))
    best = np.inf
    for obstacle in result.problem.obstacles:
        polygon = Polygon(obstacle.outline, [h for h in obstacle.holes])
        for p in points:
            q = Point(p)
            d = polygon.exterior.distance(q)
            best = min(best, -d if polygon.contains(q) else d)
    return best


@pytest.mark.slow
@pytest.mark.parametrize("case", ["fig05", "fig09", "fig14"])
def test_certified_clearance_keeps_the_tolerance(case):
    result = ss.synthesize(ss.load_problem(PAPER / f"{case}.dxf"))
    tol = result.problem.cost.tolerance
    assert result.feasible and result.clearance >= tol
    dense = dense_clearance(result)
    assert dense >= tol - 1e-9
    assert result.clearance <= dense + 1e-9  # certified is a lower bound of the dense minimum


@pytest.mark.slow
def test_without_the_guarantee_the_samples_let_the_curve_cut_in():
    problem = ss.load_problem(PAPER / "fig09.dxf", anneal={"guarantee": False, "routes": 0})  # the drawn start only
    result = ss.synthesize(problem)
    assert result.cost["obstacle"] == 0.0  # every one of the N samples keeps the tolerance ...
    assert dense_clearance(result) < problem.cost.tolerance  # ... but the curve between them does not
    assert result.guard_samples == () and not result.feasible
