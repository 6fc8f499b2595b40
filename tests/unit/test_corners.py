"""C0 corners: knots of multiplicity >= the degree are reported with their parameter and turning
angle, against scipy.interpolate.BSpline's first derivative just left and right of the knot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BSpline

import splinesynth as ss
from splinesynth.cli.main import main
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.corners import curve_corners

FIG09 = Path(__file__).resolve().parents[2] / "data" / "paper" / "fig09.dxf"
EPS = 1e-9


def scipy_angle(curve: BSplineCurve, u: float) -> float:
    """Degrees between scipy's tangents at u - EPS and u + EPS (the left and right limits)."""
    d = BSpline(curve.knots, curve.control_points, curve.degree).derivative()
    left, right = d(u - EPS), d(u + EPS)
    cos = float(left @ right) / (np.linalg.norm(left) * np.linalg.norm(right))
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def test_a_right_angle_at_a_triple_knot_of_a_cubic():
    points = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (3, 3)]
    curve = BSplineCurve(points, 4, [0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1])
    (corner,) = curve_corners(curve)
    assert corner.u == 0.5 and corner.angle_deg == pytest.approx(90.0, abs=1e-12)
    assert corner.angle_deg == pytest.approx(scipy_angle(curve, 0.5), abs=1e-5)


@pytest.mark.parametrize("seed", range(8))
def test_random_c0_joints_match_scipy(seed):
    rng = np.random.default_rng(seed)
    order = int(rng.integers(2, 7))
    degree = order - 1
    joints = np.sort(rng.choice(np.arange(1, 6), size=int(rng.integers(1, 3)), replace=False)).astype(float)
    interior = np.repeat(joints, degree)
    knots = np.r_[[0.0] * order, interior, [6.0] * order]
    curve = BSplineCurve(rng.normal(size=(knots.size - order, int(rng.choice([2, 3])))), order, knots)
    corners = curve_corners(curve)
    assert [c.u for c in corners] == joints.tolist()
    for c in corners:
        assert c.angle_deg == pytest.approx(scipy_angle(curve, c.u), abs=1e-4)


def test_parallel_tangents_are_g1_and_say_so():
    points = [(0, 0), (1, 1), (2, 0), (3, 0), (4, 0), (5, 1), (6, 0)]  # collinear across the joint
    curve = BSplineCurve(points, 4, [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2])
    (corner,) = curve_corners(curve)
    assert corner.u == 1.0 and corner.angle_deg == 0.0 and corner.smooth
    assert scipy_angle(curve, 1.0) < 1e-5


def test_a_cusp_turns_180_degrees():
    curve = BSplineCurve([(0, 0), (1, 0), (2, 0), (1, 0.0), (0, 0)], 2)
    assert [(c.u, c.angle_deg) for c in curve_corners(curve)] == [(1.0, 0.0), (2.0, 180.0), (3.0, 0.0)]


def test_smooth_knots_are_no_corners():
    assert curve_corners(BSplineCurve(np.random.default_rng(1).normal(size=(7, 2)), 4)) == ()
    double = BSplineCurve(np.random.default_rng(2).normal(size=(7, 2)), 4, [0, 0, 0, 0, 1, 1, 2, 3, 3, 3, 3])
    assert curve_corners(double) == ()  # a double knot of a cubic is C1


def test_variable_knots_report_the_corner_where_the_search_moved_it():
    problem = ss.load_problem(
        FIG09,
        curve={"knots": [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2], "variable_knots": True},
        anneal={"routes": 0, "restarts": 1},
    )
    result = ss.synthesize(problem)
    values, counts = np.unique(result.curve.knots, return_counts=True)
    moved = float(values[1:-1][counts[1:-1] >= 3][0])
    assert moved != 1.0  # the triple knot moved, as one
    (corner,) = result.corners
    assert corner.u == moved
    assert corner.angle_deg == pytest.approx(scipy_angle(result.curve, moved), abs=1e-4)
    assert result.summary_record()["corners"] == [{"u": moved, "angle_deg": corner.angle_deg}]


def test_the_summary_says_the_corner_and_the_penetration(tmp_path, capsys):
    out = tmp_path / "c.dxf"
    args = ["synth", str(FIG09), "-o", str(out), "--no-rrd", "--start", "6.77,5", "--routes", "0"]
    assert main([*args, "--set", "curve.knots=[0,0,0,0,1,1,1,2,2,2,2]"]) == 3  # infeasible: starts inside
    printed = capsys.readouterr().out
    clearance = next(line for line in printed.splitlines() if line.startswith("clearance"))
    assert "it enters obstacle 1 by " in clearance and clearance.startswith("clearance -")
    depth = float(clearance.split()[1])
    assert clearance.split("by ")[1].startswith(f"{-depth:g}")
    assert "corners   u = 1 turns " in printed
    assert "curvature unbounded at the corner u = 1; elsewhere max " in printed
