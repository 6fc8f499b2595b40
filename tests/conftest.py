"""Shared fixtures. ``exporter_result`` builds a realistic Result by hand (a paper-like case:
three convex obstacles, a clamped cubic with 7 control points routed above them) so the exporter
tests run without the annealer; its clearance is measured with shapely, not with our code.

Hypothesis runs derandomized by default (profile "ci": the same examples on every run, so CI is
reproducible); ``HYPOTHESIS_PROFILE=explore`` draws new random examples and keeps failures in the
example database, for hunting bugs locally (a random run found the decomposition's square-hole
degeneracy in session 2)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

import splinesynth as ss  # noqa: E402  (after the hypothesis profile)
from splinesynth.io.readers import file_hash  # noqa: E402

OBSTACLES = (
    [(2.0, -1.0), (4.0, -1.0), (4.0, 1.5), (2.0, 1.5)],
    [(5.0, 0.5), (7.5, -0.5), (6.5, 2.2)],
    [(8.5, -1.2), (10.0, -0.8), (10.3, 0.6), (9.2, 1.4), (8.3, 0.4)],
)
PATH = [(0.0, 0.0), (12.0, 0.0)]
SETTINGS = {
    "curve": {"order": 4, "control_points": 7},
    "cost": {"K1": 200.0, "K2": 30.0, "K3": 5.0, "K4": 1.0, "tolerance": "2.5%"},
}
# a curve of the kind the annealer returns for this case: over all three obstacles
FINAL_POINTS = [(0.0, 0.0), (1.1, 2.4), (3.9, 2.61), (6.1, 3.05), (8.3, 2.37), (10.8, 2.05), (12.0, 0.0)]


def write_source_dxf(path: Path, dxfversion: str = "R2000", insunits: int = 4) -> Path:
    """The case as a drawing: closed obstacle polylines on layer OBSTACLES, the path on PATH."""
    import ezdxf

    doc = ezdxf.new(dxfversion)
    if dxfversion != "R12":
        doc.header["$INSUNITS"] = insunits
    msp = doc.modelspace()
    for outline in OBSTACLES:
        if dxfversion == "R12":
            msp.add_polyline2d(outline, close=True, dxfattribs={"layer": "OBSTACLES"})
        else:
            msp.add_lwpolyline(outline, close=True, dxfattribs={"layer": "OBSTACLES"})
    msp.add_line(PATH[0], PATH[1], dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    return path


def shapely_clearance(curve: ss.BSplineCurve, outlines, samples: int = 20001):
    """(distance, parameter, obstacle) of the minimum signed distance over dense samples."""
    import shapely

    u = curve.sample_parameters(samples)
    points = shapely.points(curve.evaluate(u))
    best = (np.inf, np.nan, -1)
    for index, outline in enumerate(outlines):
        polygon = shapely.Polygon(outline)
        d = shapely.distance(polygon.exterior, points) * np.where(shapely.contains(polygon, points), -1, 1)
        k = int(np.argmin(d))
        if d[k] < best[0]:
            best = (float(d[k]), float(u[k]), index)
    return best


def build_result(problem: ss.Problem, points, seed: int = 12345678) -> ss.Result:
    """A Result for ``points`` as the final control points, with a three-loop trace."""
    curve = problem.initial_curve.with_control_points(np.asarray(points, dtype=float))
    distance, parameter, obstacle = shapely_clearance(curve, [o.outline for o in problem.obstacles])
    start = problem.initial_curve.control_points
    path = np.stack([start, 0.5 * (start + curve.control_points), curve.control_points])
    cost = {"total": 31.25, "obstacle": 0.0, "length": 29.5, "parametric": 1.75, "curvature": 0.0}
    trace = ss.Trace(
        temperature=np.array([10.0, 9.0, 8.1]),
        step=np.array([0.6, 0.55, 0.5]),
        acceptance=np.array([0.8, 0.6, 0.4]),
        evaluations=np.array([100, 200, 300]),
        cost=np.array([[90.0, 50.0, 35.0, 5.0, 0.0], [40.0, 5.0, 32.0, 3.0, 0.0], [31.25, 0.0, 29.5, 1.75, 0.0]]),
        best_cost=np.array([90.0, 40.0, 31.25]),
        control_points=path,
        best_control_points=path,
        melt_temperature=10.0,
        melt_acceptance=0.81,
        melt_rounds=2,
        stop_reason="unchanged",
    )
    return ss.Result(
        curve=curve,
        cost=cost,
        clearance=distance,
        clearance_parameter=parameter,
        clearance_obstacle=obstacle,
        evaluations=300,
        seconds=0.125,
        seed=seed,
        trace=trace,
        problem=problem,
    )


@pytest.fixture
def make_exporter_result(tmp_path: Path) -> Callable[..., ss.Result]:
    """Factory: ``make_exporter_result(dxfversion="R2000", insunits=4, points=FINAL_POINTS)``
    writes the case's drawing into tmp_path and returns a Result whose problem reads from it."""

    def make(dxfversion: str = "R2000", insunits: int = 4, points=FINAL_POINTS) -> ss.Result:
        source = write_source_dxf(tmp_path / f"case_{dxfversion}.dxf", dxfversion, insunits)
        obstacles = [
            ss.Obstacle.from_polygon(o, source=f"{source}: obstacle {i}", layer="OBSTACLES")
            for i, o in enumerate(OBSTACLES)
        ]
        units = {0: "unitless", 1: "in", 4: "mm", 6: "m"}[insunits] if dxfversion != "R12" else "unitless"
        problem = ss.make_problem(
            obstacles, PATH, SETTINGS, source=str(source), source_hash=file_hash(source), units=units
        )
        return build_result(problem, points)

    return make


@pytest.fixture
def exporter_result(make_exporter_result) -> ss.Result:
    """The case as an R2000 drawing in millimetres."""
    return make_exporter_result()


@pytest.fixture(scope="session")
def plain_result() -> ss.Result:
    """The case without a drawing behind it (source None, unitless), built once per session."""
    obstacles = [ss.Obstacle.from_polygon(o, source=f"obstacle {i}") for i, o in enumerate(OBSTACLES)]
    return build_result(ss.make_problem(obstacles, PATH, SETTINGS), FINAL_POINTS)
