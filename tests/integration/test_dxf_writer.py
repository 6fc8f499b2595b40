"""DXF output read back with ezdxf: the input drawing kept, the SPLINE as computed (evaluated by
ezdxf at 1000 parameters, to 1e-9 of the drawing size), the control polygon, units, R12 raised to
R2000 with a note, and a clean audit."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import ezdxf
import numpy as np
import pytest
from ezdxf import bbox

import splinesynth as ss


def read_back(path: Path):
    doc = ezdxf.readfile(path)
    auditor = doc.audit()
    assert not auditor.has_errors, [str(e) for e in auditor.errors]
    return doc


def snapshot(doc) -> list[tuple]:
    """What a drawing holds, entity by entity: type, handle, layer and geometry."""
    rows = []
    for e in doc.modelspace():
        if e.dxftype() == "LWPOLYLINE":
            geometry = tuple(map(tuple, e.get_points("xy")))
        elif e.dxftype() == "POLYLINE":
            geometry = tuple(tuple(v.dxf.location) for v in e.vertices)
        elif e.dxftype() == "LINE":
            geometry = (tuple(e.dxf.start), tuple(e.dxf.end))
        else:
            geometry = ()
        rows.append((e.dxftype(), e.dxf.handle, e.dxf.layer, geometry))
    return rows


def ezdxf_points(spline, curve: ss.BSplineCurve, count: int = 1000) -> np.ndarray:
    """ezdxf's own evaluation of the SPLINE at ``count`` parameters spread over our domain
    (ezdxf shifts the knot vector to start at 0: map our parameters onto its knots)."""
    tool = spline.construction_tool()
    theirs = np.asarray(tool.knots())
    a, b = curve.domain
    u = np.linspace(a, b, count)
    t = theirs[0] + (u - a) * (theirs[-1] - theirs[0]) / (b - a)
    return np.array([tuple(p) for p in tool.points(t)]), u


def check_spline(doc, curve: ss.BSplineCurve) -> float:
    """The one SPLINE on SYNTH_CURVE is our curve; returns the deviation relative to the drawing."""
    splines = doc.modelspace().query("SPLINE[layer=='SYNTH_CURVE']")
    assert len(splines) == 1
    spline = splines[0]
    assert spline.dxf.degree == curve.degree
    assert list(spline.knots) == curve.knots.tolist()
    stored = np.array([tuple(p) for p in spline.control_points])
    assert stored[:, : curve.dim].tobytes() == curve.control_points.tobytes()
    assert len(spline.fit_points) == 0 and not spline.weights
    points, u = ezdxf_points(spline, curve)
    extents = bbox.extents(doc.modelspace())
    size = float(np.max(np.asarray(extents.size)))
    deviation = float(np.abs(points[:, : curve.dim] - curve.evaluate(u)).max() / size)
    assert deviation <= 1e-9
    return deviation


def test_r2000_drawing_gets_spline_and_control_polygon(exporter_result, tmp_path):
    source = Path(exporter_result.problem.source)
    before_bytes = source.read_bytes()
    before = snapshot(ezdxf.readfile(source))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        written = ss.write(exporter_result, tmp_path / "out" / "curve.dxf")
    assert written.notes == ()
    assert source.read_bytes() == before_bytes
    doc = read_back(Path(written))
    assert doc.dxfversion == "AC1015" and doc.header["$INSUNITS"] == 4
    after = snapshot(doc)
    assert after[: len(before)] == before and len(after) == len(before) + 2
    assert doc.layers.get("SYNTH_CURVE").color == 1 and doc.layers.has_entry("SYNTH_CONTROL")
    check_spline(doc, exporter_result.curve)
    (polygon,) = doc.modelspace().query("LWPOLYLINE[layer=='SYNTH_CONTROL']")
    assert np.array(polygon.get_points("xy")).tobytes() == exporter_result.curve.control_points.tobytes()
    assert not polygon.closed


def test_r12_drawing_is_saved_as_r2000_and_says_so(make_exporter_result, tmp_path):
    result = make_exporter_result(dxfversion="R12")
    before = snapshot(ezdxf.readfile(result.problem.source))
    with pytest.warns(UserWarning, match="DXF R12 .*saved as R2000"):
        written = ss.write(result, tmp_path / "curve.dxf")
    assert len(written.notes) == 1 and "R2000" in written.notes[0]
    doc = read_back(Path(written))
    assert doc.dxfversion == "AC1015"
    after = snapshot(doc)
    assert [row[0::2] for row in after[: len(before)]] == [row[0::2] for row in before]
    assert len(after) == len(before) + 2
    check_spline(doc, result.curve)


@pytest.mark.parametrize("insunits", [1, 6, 0])
def test_units_are_kept(make_exporter_result, tmp_path, insunits):
    result = make_exporter_result(insunits=insunits)
    doc = read_back(Path(ss.write(result, tmp_path / "curve.dxf")))
    assert doc.header["$INSUNITS"] == insunits


@pytest.mark.parametrize("units, code", [("mm", 4), ("in", 1), ("unitless", 0)])
def test_without_input_drawing_a_new_r2000_drawing_is_made(plain_result, tmp_path, units, code):
    result = dataclasses.replace(plain_result, problem=dataclasses.replace(plain_result.problem, units=units))
    doc = read_back(Path(ss.write(result, tmp_path / "curve.dxf")))
    assert doc.dxfversion == "AC1015" and doc.header["$INSUNITS"] == code
    assert [e.dxftype() for e in doc.modelspace()] == ["SPLINE", "LWPOLYLINE"]
    check_spline(doc, result.curve)


@pytest.mark.parametrize("knots", [[0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2], [0, 0, 0, 0, 0.5, 2, 2.25, 3, 3, 3, 3]])
def test_repeated_and_nonuniform_knots(exporter_result, tmp_path, knots):
    curve = ss.BSplineCurve(exporter_result.curve.control_points, 4, knots)
    doc = read_back(Path(ss.write(dataclasses.replace(exporter_result, curve=curve), tmp_path / "c.dxf")))
    check_spline(doc, curve)


def test_space_curve_gets_a_3d_control_polyline(exporter_result, tmp_path):
    rng = np.random.default_rng(3)
    curve = ss.BSplineCurve(rng.uniform(-5, 5, (8, 3)), 5)
    doc = read_back(Path(ss.write(dataclasses.replace(exporter_result, curve=curve), tmp_path / "c.dxf")))
    check_spline(doc, curve)
    (polygon,) = doc.modelspace().query("POLYLINE[layer=='SYNTH_CONTROL']")
    assert polygon.is_3d_polyline
    assert np.array([tuple(v.dxf.location) for v in polygon.vertices]).tobytes() == curve.control_points.tobytes()


def test_changed_input_is_not_copied(exporter_result, tmp_path):
    source = Path(exporter_result.problem.source)
    doc = ezdxf.readfile(source)
    doc.modelspace().add_circle((50, 50), 1)
    doc.saveas(source)
    with pytest.raises(ss.ExportError, match="changed since it was read"):
        ss.write(exporter_result, tmp_path / "curve.dxf")
    assert list(tmp_path.glob("curve.dxf*")) == [] and list(tmp_path.glob(".curve.dxf*")) == []


@pytest.mark.slow
def test_cli_writes_all_four_formats(tmp_path, capsys):
    """``splinesynth synth IN -o c.dxf -o c.json -o c.step -o c.png``: each file read back by its
    own reader, all holding the same curve."""
    gmsh = pytest.importorskip("gmsh")
    from PIL import Image

    from splinesynth.cli.main import main

    source = Path(__file__).parents[2] / "data" / "paper" / "fig05.dxf"
    outs = [tmp_path / "out" / f"c{ext}" for ext in (".dxf", ".json", ".step", ".png")]
    assert main(["synth", str(source), *[a for o in outs for a in ("-o", str(o))], "--no-rrd"]) == 0
    printed = capsys.readouterr().out
    assert all(f"wrote {o}" in printed for o in outs)
    curve = ss.read_curve(outs[1])  # schema-checked on reading
    check_spline(read_back(outs[0]), curve)
    gmsh.initialize(["", "-noenv"], readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(str(outs[2]), highestDimOnly=False)
        gmsh.model.occ.synchronize()
        assert sorted(gmsh.model.getEntities()) == [(0, 1), (0, 2), (1, 1)]
        lo, hi = gmsh.model.getParametrizationBounds(1, 1)
        xyz = np.array(gmsh.model.getValue(1, 1, np.linspace(lo[0], hi[0], 1000))).reshape(-1, 3)
    finally:
        gmsh.finalize()
    size = np.ptp(curve.control_points, axis=0).max()
    assert np.abs(xyz[:, :2] - curve.evaluate(np.linspace(lo[0], hi[0], 1000))).max() <= 1e-9 * size
    with Image.open(outs[3]) as img:
        assert img.format == "PNG" and "fig05.dxf" in img.text["Title"]
