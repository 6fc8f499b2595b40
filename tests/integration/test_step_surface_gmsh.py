"""STEP Part 21 surfaces read back by a real STEP reader: gmsh's OpenCASCADE import. Exact entity
counts (one face, its 4 boundary edges and 4 corner vertices: a broken product chain or bad knots
import nothing, silently) and points on a (u, v) grid equal to ours to 1e-9 of the net's size."""

from __future__ import annotations

import hashlib
import re
import types
from pathlib import Path

import numpy as np
import pytest

import splinesynth as ss
from splinesynth.model.result import SURFACE_COST_TERMS, SurfaceResult, Trace

pytestmark = pytest.mark.slow

gmsh = pytest.importorskip("gmsh")
from tests.integration.test_step_gmsh import gmsh_session  # noqa: E402  (after the skip: it imports gmsh too)

ONE_FACE = [(0, 1), (0, 2), (0, 3), (0, 4), (1, 1), (1, 2), (1, 3), (1, 4), (2, 1)]
GRID = (23, 19)


def import_step(path: Path) -> tuple[list[tuple[int, int]], list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """All entities OpenCASCADE imports, and per face its parameter bounds (lo (2,), hi (2,))
    and its points on the GRID of parameters spread evenly between them (GRID + (3,))."""
    with gmsh_session():
        gmsh.model.occ.importShapes(str(path), highestDimOnly=False)
        gmsh.model.occ.synchronize()
        entities = sorted(gmsh.model.getEntities())
        faces = []
        for dim, tag in gmsh.model.getEntities(2):
            lo, hi = (np.array(b) for b in gmsh.model.getParametrizationBounds(dim, tag))
            u, v = np.linspace(lo[0], hi[0], GRID[0]), np.linspace(lo[1], hi[1], GRID[1])
            uv = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).ravel()
            faces.append((lo, hi, np.array(gmsh.model.getValue(dim, tag, uv)).reshape(*GRID, 3)))
    return entities, faces


def assert_same_surface(surface: ss.BSplineSurface, read, scale: float = 1.0) -> float:
    """gmsh's face equals ours (times the unit scale to millimetres) on the grid, its
    parametrization bounds mapped onto our domains; returns the deviation relative to the net's size."""
    lo, hi, xyz = read
    assert np.allclose([lo, hi], np.transpose([surface.domain_u, surface.domain_v]), rtol=0, atol=1e-12)
    u, v = surface.sample_parameters(*GRID)
    ours = surface.evaluate(u, v) * scale
    size = np.ptp(surface.control_points.reshape(-1, 3), axis=0).max() * scale
    deviation = float(np.abs(xyz - ours).max() / size)
    assert deviation <= 1e-9
    return deviation


def surface_result(tmp_path: Path, surface: ss.BSplineSurface, units: str = "mm") -> SurfaceResult:
    """A SurfaceResult by hand, with a stand-in problem (source file, hash, units, tolerance)."""
    source = tmp_path / "block.stl"
    source.write_bytes(b"solid block\nendsolid block\n")
    problem = types.SimpleNamespace(
        source=str(source),
        source_hash=hashlib.sha256(source.read_bytes()).hexdigest(),
        config=None,
        units=units,
        cost=types.SimpleNamespace(tolerance=0.5),
        obstacles=(),
        initial_surface=surface,
    )
    flat = surface.control_points.reshape(1, -1, 3)
    trace = Trace(
        np.ones(1),
        np.ones(1),
        np.ones(1),
        np.ones(1, dtype=int),
        np.ones((1, 5)),
        np.ones(1),
        flat,
        flat,
        1.0,
        0.8,
        1,
        "unchanged",
    )
    return SurfaceResult(
        surface, dict.fromkeys(SURFACE_COST_TERMS, 0.0), 1.5, (0.5, 0.5), -1, 1, 0.1, 7, trace, problem
    )


def wavy_net(nu: int, nv: int, seed: int) -> np.ndarray:
    """(nu, nv, 3): a graph z(x, y) over a 60 x 40 grid with random heights (a face OCCT accepts)."""
    rng = np.random.default_rng(seed)
    net = np.zeros((nu, nv, 3))
    net[..., 0], net[..., 1] = np.meshgrid(np.linspace(0, 60, nu), np.linspace(-20, 20, nv), indexing="ij")
    net[..., 2] = rng.uniform(-8, 8, (nu, nv))
    net[..., :2] += rng.uniform(-1.5, 1.5, (nu, nv, 2))
    return net


def cases():
    for ku in (2, 3, 4):
        for kv in (2, 3, 4):
            yield f"bezier-{ku}x{kv}", ss.BSplineSurface.bezier(wavy_net(ku, kv, 10 * ku + kv))
    yield "clamped-3x4", ss.BSplineSurface(wavy_net(6, 7, 1), 3, 4)
    yield (
        "repeated-2x3",
        ss.BSplineSurface(wavy_net(5, 6, 2), 2, 3, [0, 0, 0.5, 1.5, 2, 3, 3], [0, 0, 0, 1, 1, 2, 3, 3, 3]),
    )
    yield (
        "repeated-4x4",
        ss.BSplineSurface(
            wavy_net(8, 6, 3), 4, 4, [0, 0, 0, 0, 1, 1, 1, 2, 3, 3, 3, 3], [-1, -1, -1, -1, 0.25, 0.25, 2, 2, 2, 2]
        ),
    )
    yield (
        "nonuniform-4x2",
        ss.BSplineSurface(
            wavy_net(7, 5, 4), 4, 2, [0, 0, 0, 0, 0.1, 0.3, 0.35, 1, 1, 1, 1], [10, 10, 11, 12.5, 14, 15, 15]
        ),
    )


CASES = dict(cases())


@pytest.mark.parametrize("name", list(CASES))
def test_surface_imports_as_one_face_with_the_same_points(tmp_path, name):
    surface = CASES[name]
    out = ss.write(surface_result(tmp_path, surface), tmp_path / "s.step")
    assert out.notes == ()
    entities, faces = import_step(Path(out))
    assert entities == ONE_FACE
    assert_same_surface(surface, faces[0])


@pytest.mark.parametrize("units, scale", [("in", 25.4), ("m", 1000.0)])
def test_length_unit_reaches_the_reader(tmp_path, units, scale):
    """OpenCASCADE converts to millimetres: the unit written is the unit it applies."""
    surface = CASES["repeated-2x3"]
    out = ss.write(surface_result(tmp_path, surface, units), tmp_path / "s.stp")
    entities, faces = import_step(Path(out))
    assert entities == ONE_FACE
    assert_same_surface(surface, faces[0], scale)


def test_floats_are_written_with_all_their_digits(tmp_path):
    net = wavy_net(4, 3, 9) + 1 / 3
    net[1, 2] = (6.1 + 1e-15, -2.5e-300, 1e17 / 3e15)
    surface = ss.BSplineSurface(net, 3, 2)
    text = Path(ss.write(surface_result(tmp_path, surface), tmp_path / "s.step")).read_text(encoding="ascii")
    found = re.findall(r"CARTESIAN_POINT\('',\(([^)]*)\)\)", text)[: net.shape[0] * net.shape[1]]
    written = np.array([[float(c) for c in f.split(",")] for f in found])
    assert written.tobytes() == surface.control_points.reshape(-1, 3).tobytes()  # u-major rows


def test_product_chain_and_the_surface_entity(tmp_path):
    surface = CASES["repeated-4x4"]
    text = Path(ss.write(surface_result(tmp_path, surface), tmp_path / "s.step")).read_text(encoding="ascii")
    names = re.findall(r"^#\d+ = (\w+)\(", text, flags=re.M)
    for entity in (
        "APPLICATION_CONTEXT",
        "PRODUCT",
        "PRODUCT_DEFINITION_FORMATION",
        "PRODUCT_DEFINITION",
        "PRODUCT_DEFINITION_SHAPE",
        "SHAPE_DEFINITION_REPRESENTATION",
        "SHAPE_REPRESENTATION",
        "GEOMETRIC_SET",
        "B_SPLINE_SURFACE_WITH_KNOTS",
        "UNCERTAINTY_MEASURE_WITH_UNIT",
    ):
        assert names.count(entity) == 1, entity
    assert "GEOMETRIC_CURVE_SET" not in names
    n_points = surface.n_control_u * surface.n_control_v
    assert names.count("CARTESIAN_POINT") == n_points + 1
    assert len(re.findall(r"^#\d+ = ", text, flags=re.M)) == 22 + n_points
    (line,) = re.findall(r"B_SPLINE_SURFACE_WITH_KNOTS\(.*\);", text)
    assert line.startswith("B_SPLINE_SURFACE_WITH_KNOTS('block_synth_surface',3,3,((")
    assert ".UNSPECIFIED.,.F.,.F.,.U.,(4,3,1,4),(4,2,4),(0.0,1.0,2.0,3.0),(-1.0,0.25,2.0),.UNSPECIFIED.);" in line
    assert "PRODUCT('block_synth_surface'" in text and "B-spline surface synthesized by splinesynth" in text


def test_bad_knots_raise_instead_of_writing_a_file_that_imports_nothing(tmp_path):
    class Unclamped:
        """Duck-typed surface with a v knot vector BSplineSurface would reject."""

        control_points = wavy_net(3, 3, 0)
        knots_u = np.array([0.0, 0, 0, 1, 1, 1])
        knots_v = np.array([0.0, 0, 0, 1, 1])  # multiplicities sum to 5, not 6
        degree_u = degree_v = 2

        def knot_multiplicities(self):
            return (np.unique(self.knots_u, return_counts=True), np.unique(self.knots_v, return_counts=True))

    result = surface_result(tmp_path, CASES["bezier-3x3"])
    result = SurfaceResult(Unclamped(), result.cost, 1.0, (0.0, 0.0), -1, 1, 0.1, 7, result.trace, result.problem)
    with pytest.raises(ss.ExportError, match="sum to 5"):
        ss.write(result, tmp_path / "s.step")
    assert not (tmp_path / "s.step").exists()
