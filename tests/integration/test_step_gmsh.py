"""STEP Part 21 read back by a real STEP reader: gmsh's OpenCASCADE import. Exact entity counts
(a broken product chain or bad knots import nothing, silently) and points on the curve to 1e-9
of the drawing size."""

from __future__ import annotations

import contextlib
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import splinesynth as ss

pytestmark = pytest.mark.slow

gmsh = pytest.importorskip("gmsh")


@contextlib.contextmanager
def gmsh_session():
    gmsh.initialize(["", "-noenv"], readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        yield gmsh
    finally:
        gmsh.finalize()


def import_step(path: Path) -> tuple[list[tuple[int, int]], list[tuple[float, float, np.ndarray]]]:
    """All entities OpenCASCADE imports, and per curve its parameter bounds and 1000 points."""
    with gmsh_session():
        gmsh.model.occ.importShapes(str(path), highestDimOnly=False)
        gmsh.model.occ.synchronize()
        entities = sorted(gmsh.model.getEntities())
        curves = []
        for dim, tag in gmsh.model.getEntities(1):
            lo, hi = gmsh.model.getParametrizationBounds(dim, tag)
            u = np.linspace(lo[0], hi[0], 1000)
            xyz = np.array(gmsh.model.getValue(dim, tag, u)).reshape(-1, 3)
            curves.append((lo[0], hi[0], xyz))
    return entities, curves


def assert_same_curve(curve: ss.BSplineCurve, read, scale: float = 1.0) -> float:
    """gmsh's curve equals ours (times the unit scale to millimetres); returns the deviation
    relative to the drawing size."""
    lo, hi, xyz = read
    assert (lo, hi) == curve.domain
    ours = np.zeros((1000, 3))
    ours[:, : curve.dim] = curve.evaluate(np.linspace(lo, hi, 1000)) * scale
    size = np.ptp(curve.control_points, axis=0).max() * scale
    deviation = float(np.abs(xyz - ours).max() / size)
    assert deviation <= 1e-9
    return deviation


@pytest.mark.parametrize("suffix", [".step", ".stp"])
def test_curve_imports_as_one_edge_with_two_vertices(exporter_result, tmp_path, suffix):
    out = Path(ss.write(exporter_result, tmp_path / f"curve{suffix}"))
    entities, curves = import_step(out)
    assert entities == [(0, 1), (0, 2), (1, 1)]
    assert_same_curve(exporter_result.curve, curves[0])


def test_floats_are_written_with_all_their_digits(exporter_result, tmp_path):
    points = np.array(exporter_result.curve.control_points) + [[0.0, 1 / 3]]
    points[3] = (1e-17 + 6.1, -2.5e-300)
    curve = exporter_result.curve.with_control_points(points)
    out = Path(ss.write(dataclasses.replace(exporter_result, curve=curve), tmp_path / "c.step"))
    text = out.read_text(encoding="ascii")
    found = re.findall(r"CARTESIAN_POINT\('',\(([^)]*)\)\)", text)
    written = np.array([[float(v) for v in f.split(",")] for f in found[: curve.n_control]])
    assert written[:, :2].tobytes() == curve.control_points.tobytes()
    _, curves = import_step(out)
    assert_same_curve(curve, curves[0])


@pytest.mark.parametrize("knots", [[0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2], [0, 0, 0, 0, 0.5, 2, 2.25, 3, 3, 3, 3]])
def test_repeated_and_nonuniform_knots(exporter_result, tmp_path, knots):
    curve = ss.BSplineCurve(exporter_result.curve.control_points, 4, knots)
    out = ss.write(dataclasses.replace(exporter_result, curve=curve), tmp_path / "c.step")
    entities, curves = import_step(Path(out))
    assert entities == [(0, 1), (0, 2), (1, 1)]
    assert_same_curve(curve, curves[0])


def test_space_curve_and_closed_curve(exporter_result, tmp_path):
    rng = np.random.default_rng(7)
    space = ss.BSplineCurve(rng.uniform(-50, 50, (9, 3)), 5)
    out = ss.write(dataclasses.replace(exporter_result, curve=space), tmp_path / "space.step")
    entities, curves = import_step(Path(out))
    assert entities == [(0, 1), (0, 2), (1, 1)]
    assert_same_curve(space, curves[0])
    ring = np.array([(0, 0), (4, -1), (6, 3), (1, 5), (0, 0)], dtype=float)
    closed = ss.BSplineCurve(ring, 3)
    out = ss.write(dataclasses.replace(exporter_result, curve=closed), tmp_path / "closed.step")
    assert ".T.,.U.," in Path(out).read_text(encoding="ascii")
    entities, curves = import_step(Path(out))
    assert entities == [(0, 1), (1, 1)]
    assert_same_curve(closed, curves[0])


@pytest.mark.parametrize("units, scale", [("mm", 1.0), ("in", 25.4), ("m", 1000.0), ("um", 1e-3)])
def test_length_unit_reaches_the_reader(exporter_result, tmp_path, units, scale):
    """OpenCASCADE converts to millimetres: the unit written is the unit it applies."""
    problem = dataclasses.replace(exporter_result.problem, units=units)
    out = ss.write(dataclasses.replace(exporter_result, problem=problem), tmp_path / "c.step")
    assert out.notes == ()
    _, curves = import_step(Path(out))
    assert_same_curve(exporter_result.curve, curves[0], scale)


def test_unitless_drawing_is_written_in_millimetres_with_a_note(exporter_result, tmp_path):
    problem = dataclasses.replace(exporter_result.problem, units="unitless")
    with pytest.warns(UserWarning, match="c.step: drawing units 'unitless': STEP written in millimetres"):
        out = ss.write(dataclasses.replace(exporter_result, problem=problem), tmp_path / "c.step")
    assert out.notes == ("drawing units 'unitless': STEP written in millimetres",)
    _, curves = import_step(Path(out))
    assert_same_curve(exporter_result.curve, curves[0])


def test_names_with_quotes_and_non_ascii_characters(exporter_result, tmp_path):
    source = tmp_path / "Bügel 'A' \\ 1.dxf"
    source.write_bytes(Path(exporter_result.problem.source).read_bytes())
    problem = dataclasses.replace(exporter_result.problem, source=str(source))
    out = ss.write(dataclasses.replace(exporter_result, problem=problem), tmp_path / "c.step")
    text = Path(out).read_text(encoding="ascii")
    assert "PRODUCT('B\\X2\\00FC\\X0\\gel ''A'' \\\\ 1_synth_curve'" in text
    entities, curves = import_step(Path(out))
    assert entities == [(0, 1), (0, 2), (1, 1)]
    assert_same_curve(exporter_result.curve, curves[0])


def test_product_chain_is_complete(exporter_result, tmp_path):
    """The instances a CAD system follows from the product to the curve, once each."""
    text = Path(ss.write(exporter_result, tmp_path / "c.step")).read_text(encoding="ascii")
    assert "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));" in text
    names = re.findall(r"^#\d+ = (\w+)\(", text, flags=re.M)
    for entity in (
        "APPLICATION_CONTEXT",
        "APPLICATION_PROTOCOL_DEFINITION",
        "PRODUCT_CONTEXT",
        "PRODUCT",
        "PRODUCT_DEFINITION_FORMATION",
        "PRODUCT_DEFINITION_CONTEXT",
        "PRODUCT_DEFINITION",
        "PRODUCT_DEFINITION_SHAPE",
        "SHAPE_DEFINITION_REPRESENTATION",
        "GEOMETRICALLY_BOUNDED_WIREFRAME_SHAPE_REPRESENTATION",
        "GEOMETRIC_CURVE_SET",
        "B_SPLINE_CURVE_WITH_KNOTS",
        "UNCERTAINTY_MEASURE_WITH_UNIT",
    ):
        assert names.count(entity) == 1, entity
    assert names.count("CARTESIAN_POINT") == exporter_result.curve.n_control + 1
    assert len(re.findall(r"^#\d+ = ", text, flags=re.M)) == 22 + exporter_result.curve.n_control


def test_bad_knots_raise_instead_of_writing_a_file_that_imports_nothing(exporter_result, tmp_path):
    class Unclamped:
        """Duck-typed curve with knots BSplineCurve would reject."""

        control_points = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
        knots = np.array([0.0, 0, 0, 0, 1, 1, 1])  # multiplicities sum to 7, not 8
        degree, order = 3, 4

        def knot_multiplicities(self):
            return np.unique(self.knots, return_counts=True)

    with pytest.raises(ss.ExportError, match="sum to 7"):
        ss.write(dataclasses.replace(exporter_result, curve=Unclamped()), tmp_path / "c.step")
    assert not (tmp_path / "c.step").exists()
