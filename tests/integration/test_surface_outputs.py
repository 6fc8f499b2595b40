"""Outputs of a surface result that are not STEP: the STL and OBJ tessellations (read back with
trimesh), the DXF (MESH of the tessellation, the control net as 3D POLYLINEs, the obstacle as a
MESH, the verdict in XDATA; read back with ezdxf), the PNG preview and the run log (Mesh3D per
outer loop; read back with rerun's reader). The result is built by hand (a bicubic Bezier patch
over a block, as in the paper's Fig. 15), so these tests need no annealer."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import trimesh
from PIL import Image
from rerun.chunk import RrdReader

import splinesynth as ss
from splinesynth.geometry.surface import BSplineSurface
from splinesynth.io.tessellation import grid_size, surface_mesh
from splinesynth.model.result import SURFACE_COST_TERMS, SurfaceResult, Trace
from splinesynth.model.settings import CostSettings
from tests.integration.test_dxf_writer import read_back
from tests.integration.test_outputs_3d import box_distance, box_obstacle
from tests.integration.test_runlog import entity_paths, read_column, read_scalars

BLOCK = ((4.0, 4.0, 0.0), (6.0, 6.0, 1.5))


@dataclasses.dataclass(frozen=True)
class SurfaceProblemStub:
    """What the surface writers read of a surface problem (the real one lives in problem.py)."""

    obstacles: tuple
    initial_surface: BSplineSurface
    cost: CostSettings
    source: str | None = "fig15.stl"
    source_hash: str | None = "hash"
    config: str | None = None
    units: str = "mm"
    chord: float = 200**0.5  # the diagonal of the 10 x 10 patch the tests use


def bilinear_net(z: float = 1.0) -> np.ndarray:
    """A flat 4 x 4 net over [0, 10]^2 at height z."""
    u, v = np.meshgrid(np.linspace(0, 10, 4), np.linspace(0, 10, 4), indexing="ij")
    return np.stack([u, v, np.full_like(u, z)], axis=-1)


def make_surface_result(steps: int = 30, source: str | None = "fig15.stl", lift: float = 3.2) -> SurfaceResult:
    """The patch's 4 interior control points rise from z = 1 to ``lift`` over ``steps`` loops."""
    start = bilinear_net()
    final = start.copy()
    final[1:3, 1:3, 2] = lift
    problem = SurfaceProblemStub(
        (box_obstacle(*BLOCK, "fig15.stl: body 0"),),
        BSplineSurface.bezier(start),
        CostSettings(tolerance=0.5),
        source,
        None if source is None else "hash",
    )
    share = np.linspace(0.0, 1.0, steps)[:, None, None]
    control = (1 - share) * start.reshape(1, -1, 3) + share * final.reshape(1, -1, 3)
    cost = np.column_stack(
        [
            np.zeros(steps),
            np.geomspace(50, 1e-3, steps),
            np.linspace(8, 12, steps),
            np.linspace(2, 1, steps),
            np.zeros(steps),
        ]
    )
    cost[:, 0] = cost[:, 1:].sum(axis=1)
    trace = Trace(
        temperature=10.0 * 0.9 ** np.arange(steps),
        step=np.geomspace(0.6, 0.01, steps),
        acceptance=np.linspace(0.8, 0.05, steps),
        evaluations=200 * np.arange(1, steps + 1),
        cost=cost,
        best_cost=np.minimum.accumulate(cost[:, 0]),
        control_points=control,
        best_control_points=control,
        melt_temperature=10.0,
        melt_acceptance=0.8,
        melt_rounds=2,
        stop_reason="unchanged",
    )
    surface = problem.initial_surface.with_control_points(final)
    u, v = surface.sample_parameters(201, 201)
    d = box_distance(surface.evaluate(u, v).reshape(-1, 3), *BLOCK)
    k = int(np.argmin(d))
    cost_final = {name: float(cost[-1, j]) for j, name in enumerate(SURFACE_COST_TERMS)}
    return SurfaceResult(
        surface,
        cost_final,
        float(d[k]),
        (float(u[k // 201]), float(v[k % 201])),
        0,
        int(trace.evaluations[-1]),
        0.2,
        11,
        trace,
        problem,
    )


@pytest.fixture(scope="module")
def result() -> SurfaceResult:
    return make_surface_result()


def grid_points(surface: BSplineSurface) -> np.ndarray:
    return surface.evaluate(*surface.sample_parameters(*grid_size(surface))).reshape(-1, 3)


# --- tessellations -------------------------------------------------------------------------------


def test_grid_is_64_for_a_bezier_patch_and_16_per_span_beyond():
    assert grid_size(BSplineSurface.bezier(bilinear_net())) == (64, 64)
    big = BSplineSurface(np.zeros((12, 5, 3)), 4, 2)  # 9 spans along u, 4 along v
    assert grid_size(big) == (145, 65)


def test_binary_stl_reads_back_with_trimesh(result, tmp_path):
    path = Path(ss.write(result, tmp_path / "skin.stl"))
    assert not path.read_bytes()[:5].lower().startswith(b"solid")
    mesh = trimesh.load_mesh(path, file_type="stl", process=False)
    n_u, n_v = grid_size(result.surface)
    assert len(mesh.faces) == 2 * (n_u - 1) * (n_v - 1) == 7938
    vertices, triangles = surface_mesh(result.surface)
    corners = np.asarray(mesh.vertices)[mesh.faces]  # trimesh keeps STL corners per face unmerged
    assert np.array_equal(corners, vertices[triangles].astype(np.float32).astype(float))
    assert np.array_equal(
        np.unique(corners.reshape(-1, 3), axis=0),
        np.unique(grid_points(result.surface).astype(np.float32).astype(float), axis=0),
    )
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert (normals[:, 2] > 0).mean() > 0.99  # wound along S_u x S_v: up for this patch


def test_obj_reads_back_with_trimesh_to_1e_12(result, tmp_path):
    path = Path(ss.write(result, tmp_path / "skin.obj"))
    mesh = trimesh.load_mesh(path, file_type="obj", process=False, maintain_order=True)
    vertices, triangles = surface_mesh(result.surface)
    assert len(mesh.faces) == len(triangles) and len(mesh.vertices) == len(vertices)
    assert np.array_equal(mesh.faces, triangles)
    error = float(np.abs(np.asarray(mesh.vertices) - grid_points(result.surface)).max())
    assert error <= 1e-12


def test_curve_result_refuses_tessellation(tmp_path):
    from tests.integration.test_outputs_3d import make_curve_result

    with pytest.raises(ss.ExportError, match="tessellates a surface"):
        ss.write(make_curve_result(), tmp_path / "c.stl")
    assert list(tmp_path.iterdir()) == []


# --- DXF -----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_dxf_has_surface_mesh_control_net_and_obstacle(result, tmp_path):
    doc = read_back(Path(ss.write(result, tmp_path / "skin.dxf")))
    assert doc.dxfversion == "AC1024" and doc.header["$INSUNITS"] == 4
    msp = doc.modelspace()
    (mesh,) = msp.query("MESH[layer=='SYNTH_SURFACE']")
    vertices, triangles = surface_mesh(result.surface)
    got = np.array([tuple(p) for p in mesh.vertices])
    assert got.shape == vertices.shape and np.abs(got - vertices).max() <= 1e-12
    assert np.array_equal(np.array([tuple(f) for f in mesh.faces]), triangles)
    lines = msp.query("POLYLINE[layer=='SYNTH_CONTROL']")
    net = result.surface.control_points
    assert len(lines) == net.shape[0] + net.shape[1] and all(p.is_3d_polyline for p in lines)
    points = [np.array([tuple(v.dxf.location) for v in p.vertices]) for p in lines]
    assert all(np.array_equal(a, b) for a, b in zip(points, [*net, *net.transpose(1, 0, 2)]))
    (obstacle,) = msp.query("MESH[layer=='OBSTACLES']")
    assert len(obstacle.vertices) == 8 and len(obstacle.faces) == 12
    xdata = [v for _, v in mesh.get_xdata("SPLINESYNTH")]
    fields = dict(zip(xdata[0:6:2], xdata[1:6:2]))
    assert fields == {"clearance": result.clearance, "tolerance": 0.5, "feasible": 1}


def test_infeasible_surface_is_marked_in_the_dxf(tmp_path):
    result = make_surface_result(lift=1.5)
    assert not result.feasible
    doc = read_back(Path(ss.write(result, tmp_path / "skin.dxf")))
    (point,) = doc.modelspace().query("POINT[layer=='SYNTH_INFEASIBLE']")
    expected = result.surface.evaluate(*result.clearance_point)
    assert np.abs(np.array(tuple(point.dxf.location)) - expected).max() <= 1e-12
    xdata = [v for _, v in doc.modelspace().query("MESH[layer=='SYNTH_INFEASIBLE']")[0].get_xdata("SPLINESYNTH")]
    assert xdata[xdata.index("feasible") + 1] == 0
    assert not doc.modelspace().query("*[layer=='SYNTH_SURFACE' | layer=='SYNTH_SURFACE_FACES']")


# --- preview -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_png_preview_of_the_surface(result, tmp_path):
    from splinesynth.io.preview import COLORS_3D
    from tests.integration.test_preview import pixels_near, rgb

    path = Path(ss.write(result, tmp_path / "skin.png"))
    with Image.open(path) as img:
        assert img.format == "PNG" and img.size == (1350, 825)
        assert f"clearance {result.clearance:.4g}" in img.text["Title"] and "feasible" in img.text["Title"]
        image = np.asarray(img.convert("RGB"))
    assert pixels_near(image, rgb(COLORS_3D["control"]), tol=30) > 100
    assert pixels_near(image, rgb(COLORS_3D["clearance"]), tol=30) > 20


# --- run log -------------------------------------------------------------------------------------


@pytest.fixture()
def strict_mode():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def test_run_log_has_the_surface_per_outer_loop(result, tmp_path, strict_mode):
    from splinesynth.io.runlog.curve import SURFACE_GRID, write_rrd

    start = time.perf_counter()
    path = write_rrd(result, tmp_path / "skin.rrd")
    seconds = time.perf_counter() - start
    paths = entity_paths(path)
    expected = {f"/cost/{name}" for name in SURFACE_COST_TERMS} | {
        "/cost/best_total",
        "/schedule/temperature",
        "/log",
        "/world/obstacles/solids",
        "/world/initial/surface",
        "/world/initial/control_net",
        "/world/current/surface",
        "/world/current/control_net",
        "/world/best/control_net",
        "/world/current/control_points",
        "/world/result/surface",
        "/world/result/control_net",
        "/__properties/run",
    }
    assert expected <= paths
    steps, positions = read_column(path, "/world/current/surface", "Mesh3D:vertex_positions")
    assert steps.tolist() == list(range(len(result.trace)))
    assert all(len(p) == SURFACE_GRID**2 for p in positions)
    last = np.asarray(positions[-1], dtype=np.float32)
    reference = result.surface.with_control_points(result.trace.control_points[-1])
    vertices, _ = reference.tessellate(SURFACE_GRID, SURFACE_GRID)
    assert np.abs(last - vertices.astype(np.float32)).max() <= 1e-5 * 10
    (static,) = RrdReader(path).stream().filter(content="/world/current/surface", is_static=True).to_chunks()
    stored = np.asarray(static.to_record_batch().column("Mesh3D:triangle_indices").to_pylist()[0])
    assert np.array_equal(stored, reference.tessellate(SURFACE_GRID, SURFACE_GRID)[1])
    times, nets = read_column(path, "/world/current/control_net", "LineStrips3D:strips")
    assert len(times) == len(result.trace) and all(len(n) == 8 for n in nets)
    times, totals = read_scalars(path, "/cost/area")
    assert np.allclose(totals, result.trace.cost[:, 2])
    print(
        f"run log of {len(result.trace)} outer loops: {seconds:.3f} s ({seconds / len(result.trace) * 1e3:.2f} ms per step)"
    )
    assert seconds < 5.0
