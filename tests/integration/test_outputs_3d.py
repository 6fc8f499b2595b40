"""Outputs of a spatial (3D) curve routed past solid obstacles from an STL: the DXF (a new R2010
drawing with the 3D SPLINE and the obstacles as MESH entities, read back with ezdxf), the PNG
preview (a 3D view, opened with Pillow) and the run log (a 3D view with Mesh3D obstacles, read
back with rerun's reader). The results are built by hand, so these tests need no annealer."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import trimesh
from ezdxf import recover
from PIL import Image

import splinesynth as ss
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.model.problem import make_problem
from splinesynth.model.result import COST_TERMS, Result, Trace
from tests.integration.test_dxf_writer import check_spline, read_back

# an arch over two boxes, the way the annealer would route a tube past them
FINAL_POINTS = [(0.0, 0.0, 0.0), (2.0, 0.6, 2.0), (4.0, 1.0, 2.7), (6.0, 1.0, 2.7), (8.0, 0.6, 2.0), (10.0, 0.0, 0.0)]
BOXES = (((4.0, -1.0, -1.0), (6.0, 1.0, 1.5)), ((7.0, -2.0, -1.0), (8.0, -0.5, 0.5)))


def box_obstacle(lower, upper, source: str) -> Obstacle:
    """An axis-aligned box as a solid obstacle (trimesh's 12 triangles; the box its own piece)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    mesh = trimesh.creation.box(extents=upper - lower)
    mesh.apply_translation((lower + upper) / 2)
    return Obstacle.from_mesh(mesh.vertices, mesh.faces, [mesh.vertices], source=source, layer="STL")


def box_distance(points: np.ndarray, lower, upper) -> np.ndarray:
    """Exact signed distance from points (M, 3) to an axis-aligned box (negative inside)."""
    lower, upper = np.asarray(lower), np.asarray(upper)
    outside = np.maximum(np.maximum(lower - points, points - upper), 0.0)
    inside = np.minimum(np.min(points - lower, axis=1), np.min(upper - points, axis=1))
    return np.where(inside > 0, -inside, np.linalg.norm(outside, axis=1))


def make_trace(start: np.ndarray, final: np.ndarray, steps: int = 12) -> Trace:
    """A trace whose control points move from ``start`` to ``final`` over ``steps`` outer loops."""
    share = np.linspace(0.0, 1.0, steps)[:, None, None]
    control = (1 - share) * start[None] + share * final[None]
    cost = np.column_stack(
        [
            np.zeros(steps),
            np.geomspace(40, 1e-3, steps),
            np.linspace(14, 11, steps),
            np.linspace(3, 1, steps),
            np.zeros(steps),
        ]
    )
    cost[-3:, 1] = 0.0
    cost[:, 0] = cost[:, 1:].sum(axis=1)
    return Trace(
        temperature=10.0 * 0.9 ** np.arange(steps),
        step=np.geomspace(0.6, 0.01, steps),
        acceptance=np.linspace(0.8, 0.05, steps),
        evaluations=100 * np.arange(1, steps + 1),
        cost=cost,
        best_cost=np.minimum.accumulate(cost[:, 0]),
        control_points=control,
        best_control_points=control,
        melt_temperature=10.0,
        melt_acceptance=0.8,
        melt_rounds=2,
        stop_reason="unchanged",
    )


def make_curve_result(source: str | None = "part.stl", units: str = "mm", points=FINAL_POINTS) -> Result:
    """A 3D curve over two boxes read from an STL; the clearance measured on 20001 samples."""
    obstacles = tuple(box_obstacle(lo, hi, f"part.stl: body {i}") for i, (lo, hi) in enumerate(BOXES))
    problem = make_problem(
        obstacles,
        np.array([FINAL_POINTS[0], FINAL_POINTS[-1]]),
        {"curve": {"order": 4, "control_points": len(points)}, "cost": {"tolerance": 0.5}},
        source=source,
        source_hash=None if source is None else "hash",
        units=units,
    )
    curve = problem.initial_curve.with_control_points(np.asarray(points, dtype=float))
    u = curve.sample_parameters(20001)
    distances = np.array([box_distance(curve.evaluate(u), lo, hi) for lo, hi in BOXES])
    obstacle, k = np.unravel_index(np.argmin(distances), distances.shape)
    trace = make_trace(problem.initial_curve.control_points, curve.control_points)
    cost = {name: float(trace.cost[-1, j]) for j, name in enumerate(COST_TERMS)}
    return Result(curve, cost, float(distances[obstacle, k]), float(u[k]), int(obstacle), 1200, 0.1, 7, trace, problem)


@pytest.fixture(scope="module")
def curve_result() -> Result:
    return make_curve_result()


# --- DXF ----------------------------------------------------------------------------------------


def test_dxf_of_a_space_curve_from_an_stl_is_a_new_r2010_drawing(curve_result, tmp_path):
    doc = read_back(Path(ss.write(curve_result, tmp_path / "tube.dxf")))
    assert doc.dxfversion == "AC1024" and doc.header["$INSUNITS"] == 4
    msp = doc.modelspace()
    assert sorted(e.dxftype() for e in msp) == ["MESH", "MESH", "POLYLINE", "SPLINE"]
    deviation = check_spline(doc, curve_result.curve)  # 1000 points by ezdxf, to 1e-9 of the size
    assert deviation <= 1e-12
    (spline,) = msp.query("SPLINE")
    assert np.array([tuple(p) for p in spline.control_points]).tobytes() == curve_result.curve.control_points.tobytes()
    xdata = dict(zip(*[iter([v for _, v in spline.get_xdata("SPLINESYNTH")][:6])] * 2))
    assert xdata["clearance"] == curve_result.clearance and xdata["feasible"] == 1


def test_solid_obstacles_are_meshes_on_layer_obstacles(curve_result, tmp_path):
    doc = read_back(Path(ss.write(curve_result, tmp_path / "tube.dxf")))
    meshes = doc.modelspace().query("MESH[layer=='OBSTACLES']")
    assert len(meshes) == len(curve_result.problem.obstacles)
    for mesh, obstacle in zip(meshes, curve_result.problem.obstacles):
        vertices = np.array([tuple(v) for v in mesh.vertices])
        faces = np.array([tuple(f) for f in mesh.faces])
        assert vertices.shape == obstacle.outline.shape and faces.shape == obstacle.faces.shape
        assert np.abs(vertices - obstacle.outline).max() <= 1e-12
        assert np.array_equal(faces, obstacle.faces)


def test_in_memory_space_curve_gets_a_new_drawing_in_its_units(tmp_path):
    result = make_curve_result(source=None, units="in")
    doc = read_back(Path(ss.write(result, tmp_path / "tube.dxf")))
    assert doc.dxfversion == "AC1024" and doc.header["$INSUNITS"] == 1
    assert len(doc.modelspace().query("MESH[layer=='OBSTACLES']")) == 2
    check_spline(doc, result.curve)


def test_infeasible_space_curve_is_marked(tmp_path):
    low = [(x, 0.0, 0.3 * z) for x, _, z in FINAL_POINTS]
    result = make_curve_result(points=low)
    assert not result.feasible
    doc = read_back(Path(ss.write(result, tmp_path / "tube.dxf")))
    (point,) = doc.modelspace().query("POINT[layer=='SYNTH_INFEASIBLE']")
    expected = result.curve.evaluate(result.clearance_parameter)
    assert np.abs(np.array(tuple(point.dxf.location)) - expected).max() <= 1e-12


def test_ezdxf_reads_the_stl_drawing_with_recover_too(curve_result, tmp_path):
    path = Path(ss.write(curve_result, tmp_path / "tube.dxf"))
    doc, auditor = recover.readfile(path)
    assert not auditor.has_errors and len(auditor.fixes) == 0


# --- preview -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_png_preview_is_a_3d_view(curve_result, tmp_path):
    from splinesynth.io.preview import COLORS_3D
    from tests.integration.test_preview import pixels_near, rgb

    path = Path(ss.write(curve_result, tmp_path / "tube.png"))
    with Image.open(path) as img:
        assert img.format == "PNG" and img.size == (1350, 825)
        assert img.text["Title"].startswith("part.stl:") and "(feasible, t = 0.5)" in img.text["Title"]
        assert f"clearance {curve_result.clearance:.4g}" in img.text["Title"]
        image = np.asarray(img.convert("RGB"))
    assert pixels_near(image, rgb(COLORS_3D["curve"])) > 1000
    assert pixels_near(image, rgb(COLORS_3D["control"]), tol=30) > 200
    assert pixels_near(image, rgb(COLORS_3D["clearance"]), tol=30) > 20


def test_preview_refuses_a_curve_of_another_dimension_than_its_problem(curve_result, tmp_path):
    planar = ss.BSplineCurve(curve_result.curve.control_points[:, :2], 4)
    with pytest.raises(ss.ExportError, match="spatial"):
        ss.write(dataclasses.replace(curve_result, curve=planar), tmp_path / "c.png")
    assert list(tmp_path.iterdir()) == []


# --- run log -------------------------------------------------------------------------------------


def test_run_log_is_3d_with_mesh_obstacles(curve_result, tmp_path):
    import rerun as rr
    from rerun.chunk import RrdReader

    from splinesynth.io.runlog.curve import write_rrd
    from tests.integration.test_runlog import entity_paths, read_strips

    rr.set_strict_mode(True)
    try:
        path = write_rrd(curve_result, tmp_path / "tube.rrd")
    finally:
        rr.set_strict_mode(False)
    paths = entity_paths(path)
    assert {"/world/obstacles/solids", "/world/current/curve", "/world/initial/curve", "/world/result/curve"} <= paths
    assert "/world/obstacles/outlines" not in paths and "/world/obstacles/band" not in paths
    (static,) = RrdReader(path).stream().filter(content="/world/obstacles/solids", is_static=True).to_chunks()
    batch = static.to_record_batch()
    vertices = np.asarray(batch.column("Mesh3D:vertex_positions").to_pylist()[0])
    triangles = np.asarray(batch.column("Mesh3D:triangle_indices").to_pylist()[0])
    obstacles = curve_result.problem.obstacles
    assert vertices.shape == (16, 3) and triangles.shape == (24, 3)
    assert np.allclose(vertices, np.concatenate([o.outline for o in obstacles]), atol=1e-6)
    assert np.array_equal(triangles, np.concatenate([obstacles[0].faces, obstacles[1].faces + 8]))
    times, curves = read_strips(path, "/world/current/curve", "LineStrips3D")
    assert times.tolist() == list(range(len(curve_result.trace))) and curves[0].shape[1] == 3
