"""The same curve in any unit (issue 14, item 6): a paper case and two designs, rebuilt through the
Python API with the drawing scaled by s = 25.4 (mm -> inch) and s = 1000 (m -> mm), give under
``[cost] scale = "chord"`` the control points scaled by s, to 1e-4 of the chord. Under "paper"
(the raw terms) they do not: the comparison can tell. ``benchmarks/scale_table.py`` runs every case."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

import splinesynth as ss

pytestmark = pytest.mark.slow

DATA = Path(__file__).resolve().parents[2] / "data"
CASES = {
    "fig09": DATA / "paper" / "fig09.dxf",  # scale = "paper" as shipped: run under "chord" here
    "duct_1": DATA / "designs" / "ducts" / "duct_1.dxf",
    "route_1": DATA / "designs" / "harness" / "route_1.dxf",  # tolerance "3%", quadratic, geometric cooling
}
FACTORS = (25.4, 1000.0)


def scaled(problem: ss.Problem, s: float, scale: str = "chord") -> ss.Problem:
    """``problem`` drawn s times larger: obstacles re-split from their scaled outlines, the initial
    control polygon times s, the lengths (tolerance, eps_max) times s, a curvature bound over s."""
    cost = dataclasses.asdict(problem.cost)
    cost.update(tolerance=float(problem.cost.tolerance) * s, scale=scale, min_bend_radius=None, tube_diameter=None)
    if problem.cost.curvature_max is not None:
        cost["curvature_max"] = problem.cost.curvature_max / s
    anneal = dict(dataclasses.asdict(problem.anneal), eps_max=float(problem.anneal.eps_max) * s)
    curve = problem.initial_curve
    settings = {
        "curve": {"order": curve.order, "control_points": curve.n_control, "knots": curve.knots.tolist()},
        "cost": {k: v for k, v in cost.items() if v is not None},
        "anneal": anneal,
    }
    obstacles = [
        ss.Obstacle.from_polygon(o.outline * s, [h * s for h in o.holes], source=o.source) for o in problem.obstacles
    ]
    return ss.make_problem(obstacles, curve.control_points * s, settings)


@pytest.fixture(scope="module")
def loaded():
    """Each case as shipped, with the control points of its unscaled rebuild under "chord"."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, path in CASES.items():
            problem = ss.load_problem(path)
            assert problem.start_tangent is None and problem.end_tangent is None and not problem.variable_knots
            base = scaled(problem, 1.0)
            out[name] = (problem, base, ss.synthesize(base, seed=problem.anneal.seed).curve.control_points)
    return out


@pytest.mark.parametrize("factor", FACTORS)
@pytest.mark.parametrize("name", CASES)
def test_scaled_copies_give_the_scaled_curve(loaded, name, factor):
    problem, base, reference = loaded[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = ss.synthesize(scaled(problem, factor), seed=problem.anneal.seed)
    assert result.feasible
    np.testing.assert_allclose(result.curve.control_points / factor, reference, rtol=0, atol=1e-4 * base.chord)


def test_the_rebuild_is_the_loaded_problem(loaded):
    """A design that ships scale = "chord", rebuilt at s = 1, is the drawing's own problem: the same
    curve bit for bit (so the scaled copies test the drawing, not a look-alike)."""
    problem, _, reference = loaded["duct_1"]
    assert problem.cost.scale == "chord"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.array_equal(ss.synthesize(problem, seed=problem.anneal.seed).curve.control_points, reference)


def test_paper_scale_is_not_unit_free(loaded):
    """The raw terms move with the unit (the parametric term is quadratic in length, the length term
    linear): fig09 under scale = "paper" and its x1000 copy differ by far more than 1e-4 of the chord."""
    problem, base, _ = loaded["fig09"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one = ss.synthesize(scaled(problem, 1.0, "paper"), seed=problem.anneal.seed).curve.control_points
        big = ss.synthesize(scaled(problem, 1000.0, "paper"), seed=problem.anneal.seed).curve.control_points
    assert np.max(np.abs(big / 1000.0 - one)) > 1e-2 * base.chord
