"""Route curves on real corpus drawings from the CLI: a plate with holes (the trimesh tray, inch)
and a sheet of many shapes (ezdxf's forms, mm). Each test copies the drawing into tmp_path with an
added PATH polyline, runs ``splinesynth synth`` and checks the written SPLINE against the drawn
geometry as read independently (ezdxf path flattening + shapely)."""

from __future__ import annotations

from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
from ezdxf import path as ezpath

from splinesynth.cli.main import main

pytestmark = pytest.mark.slow

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "dxf"


def with_path(tmp_path: Path, name: str, vertices: list[tuple[float, float]], toml: str) -> Path:
    source = CORPUS / name
    if not source.is_file():
        pytest.skip(f"corpus file {name} not found next to the repository")
    doc = ezdxf.readfile(source)
    doc.modelspace().add_lwpolyline(vertices, dxfattribs={"layer": "PATH"})
    target = tmp_path / name
    doc.saveas(target)
    target.with_suffix(".toml").write_text(toml)
    return target


def drawn_region(source: Path) -> shapely.Geometry:
    """The drawing's material: faces of its flattened linework and closed shapes, even-odd."""
    doc = ezdxf.readfile(source)
    lines, faces = [], []
    for e in doc.modelspace():
        pts = [(v.x, v.y) for v in ezpath.make_path(e, segments=64).flattening(1e-5)]
        closed = (
            e.dxftype() in ("CIRCLE",)
            or (e.dxftype() in ("LWPOLYLINE",) and e.closed)
            or (e.dxftype() == "ELLIPSE" and np.allclose(pts[0], pts[-1]))
        )
        (faces if closed else lines).append(pts)
    polys = [shapely.Polygon(p) for p in faces]
    if lines:
        snapped = shapely.set_precision(shapely.union_all([shapely.LineString(ln) for ln in lines]), 1e-7)
        polys += [
            shapely.Polygon(face.exterior) for face in shapely.get_parts(shapely.polygonize(shapely.get_parts(snapped)))
        ]
    region = shapely.Polygon()
    for p in sorted(polys, key=lambda p: -p.area):  # even-odd: each contour toggles its area
        region = region.symmetric_difference(p)
    return region


def routed_curve(out: Path) -> np.ndarray:
    doc = ezdxf.readfile(out)
    (spline,) = doc.modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')
    tool = spline.construction_tool()
    return np.array([(v.x, v.y) for v in tool.points(np.linspace(0, tool.max_t, 4001))])


def route(tmp_path: Path, capsys, dxf: Path, tolerance: float) -> np.ndarray:
    out = tmp_path / "out.dxf"
    code = main(["synth", str(dxf), "-o", str(out), "--no-rrd"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "feasible" in text and f"wrote {out}" in text
    curve = routed_curve(out)
    clearance = shapely.distance(drawn_region(CORPUS / dxf.name), shapely.points(curve)).min()
    assert clearance >= tolerance * (1 - 1e-6), f"curve comes within {clearance} of the drawn shapes"
    return curve


def test_route_around_a_plate_with_holes(tmp_path, capsys):
    start, end = (12.0, 11.0), (31.5, 24.0)
    dxf = with_path(
        tmp_path,
        "trimesh_1002_tray_bottom.dxf",
        [start, (13, 26), (30, 26), end],
        "[curve]\norder = 4\ncontrol_points = 7\n[cost]\ntolerance = 0.25\n[anneal]\nseed = 12345678\n",
    )
    curve = route(tmp_path, capsys, dxf, 0.25)
    np.testing.assert_allclose(curve[[0, -1]], [start, end], atol=1e-9)


def test_route_through_a_sheet_of_many_shapes(tmp_path, capsys):
    corridor = [
        (-260, -647),
        (-150, -647),
        (-95, -647),
        (-65, -620),
        (-40, -585),
        (50, -585),
        (150, -575),
        (250, -572),
        (350, -572),
        (450, -572),
        (550, -572),
        (650, -572),
        (800, -572),
    ]
    dxf = with_path(
        tmp_path, "ezdxf_forms.dxf", corridor, '[cost]\ntolerance = 2.0\n[anneal]\nseed = 12345678\neps_max = "0.5%"\n'
    )
    curve = route(tmp_path, capsys, dxf, 2.0)
    np.testing.assert_allclose(curve[[0, -1]], [corridor[0], corridor[-1]], atol=1e-9)
    assert np.ptp(curve[:, 1]) < 150, "the curve threads the corridor between the rows of shapes"
