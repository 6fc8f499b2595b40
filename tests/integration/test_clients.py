"""Our outputs opened in the clients users open them with, each installed from its Debian package
(``make test-clients``): FreeCAD 0.20 (``freecadcmd``: ``Part.read`` of the STEP files,
``importDXF`` of the DXF files), LibreCAD 2.2 (``dxf2pdf``: the surface as 3DFACEs) and headless
Chromium (the batch report in a 1400-pixel window). A test skips, saying why, when its client is
absent. The results are built by hand from real readers' problems, so no annealer runs.

What each client reads (checked here, found out with these clients): FreeCAD's DXF importer reads
LINE, ARC, CIRCLE, ELLIPSE, SPLINE, LWPOLYLINE, POLYLINE, POINT, TEXT, MTEXT, INSERT and DIMENSION,
skips MESH and 3DFACE, and drops the entity that follows a MESH; LibreCAD draws 3DFACEs, not MESH.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import zlib
from pathlib import Path

import ezdxf
import numpy as np
import pytest

import splinesynth as ss
from splinesynth.batch.report import write_index
from splinesynth.model.result import Result
from tests.integration.test_outputs_3d import make_trace
from tests.integration.test_surface_outputs import make_surface_result

pytestmark = [pytest.mark.clients, pytest.mark.subprocess]

FREECAD = shutil.which("freecadcmd") or shutil.which("FreeCADCmd")
LIBRECAD = shutil.which("librecad")
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
needs_freecad = pytest.mark.skipif(
    FREECAD is None, reason="FreeCAD's freecadcmd is not installed (make test-clients: Debian package freecad)"
)
needs_librecad = pytest.mark.skipif(
    LIBRECAD is None, reason="LibreCAD is not installed (make test-clients: Debian package librecad)"
)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium is not installed (make test-clients: Debian package chromium)"
)
SYNTH_LAYERS = ("SYNTH_CURVE", "SYNTH_CONTROL", "SYNTH_INFEASIBLE", "SYNTH_SURFACE", "SYNTH_SURFACE_FACES")


# --- results built by hand on problems from the real readers ---------------------------------------


def plate_drawing(path: Path, units: int = 4) -> Path:
    """Two rectangles on OBST and a PATH across them ($INSUNITS ``units``, mm by default)."""
    doc = ezdxf.new("R2010", units=units)
    msp = doc.modelspace()
    for x in (3.0, 8.0):
        msp.add_lwpolyline([(x, -1), (x + 2, -1), (x + 2, 1), (x, 1)], close=True, dxfattribs={"layer": "OBST"})
    msp.add_lwpolyline([(0, 0), (13, 0)], dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    return path


def boxes_drawing(path: Path) -> Path:
    """Two MESH boxes on OBSTACLES and a 3D PATH over them, the input of a 3D route (mm)."""
    from tests.integration.test_dxf_3d import add_mesh, cube

    doc = ezdxf.new("R2010", units=4)
    msp = doc.modelspace()
    add_mesh(msp, *cube((3, -1, -1), (5, 1, 1)))
    add_mesh(msp, *cube((7, -1, -1), (9, 1, 1.5)))
    msp.add_polyline3d([(0, 0, 0.5), (12, 0, 0.5)], dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    return path


def hand_result(problem, lift: float, clearance: float) -> Result:
    """The problem's initial curve with its inner control points raised by ``lift`` (y, or z in 3D)."""
    start = problem.initial_curve.control_points
    final = start.copy()
    final[1:-1, -1] += lift
    curve = problem.initial_curve.with_control_points(final)
    trace = make_trace(start, final)
    cost = {"total": 1.0, "obstacle": 0.0, "length": 1.0, "parametric": 0.0, "curvature": 0.0}
    return Result(curve, cost, clearance, 0.5, 0, 1200, 0.1, 12345678, trace, problem)


# --- FreeCAD -------------------------------------------------------------------------------------

IMPORT_DXF = """
import json, FreeCAD, importDXF
prefs = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Draft")
prefs.SetBool("groupLayers", True)  # one compound per layer, named after it
prefs.SetBool("dxftext", True)
doc = FreeCAD.newDocument("check")
importDXF.insert({path!r}, doc.Name)
out = {{"layers": {{}}, "texts": []}}
for o in doc.Objects:
    if o.TypeId == "Part::Feature":
        s = o.Shape
        out["layers"][o.Label] = {{
            "edges": [[type(e.Curve).__name__, [list(p) for p in e.Curve.getPoles()] if hasattr(e.Curve, "getPoles") else []] for e in s.Edges],
            "vertices": len(s.Vertexes),
            "faces": len(s.Faces),
        }}
    elif hasattr(o, "Text"):
        out["texts"].append(list(o.Text))
print("RESULT " + json.dumps(out))
"""

READ_STEP = """
import json, Part
shape = Part.read({path!r})
edges = [{{"type": type(e.Curve).__name__, "poles": [list(p) for p in e.Curve.getPoles()], "degree": e.Curve.Degree,
          "knots": list(e.Curve.getKnots()), "mults": list(e.Curve.getMultiplicities())}} for e in shape.Edges
         if hasattr(e.Curve, "getPoles")]
faces = [{{"type": type(f.Surface).__name__, "poles": [[list(p) for p in row] for row in f.Surface.getPoles()],
          "degrees": [f.Surface.UDegree, f.Surface.VDegree]}} for f in shape.Faces]
print("RESULT " + json.dumps({{"edges": edges, "faces": faces}}))
"""


def freecad(tmp_path: Path, script: str) -> dict:
    """Run ``script`` in freecadcmd (HOME in tmp_path, so the preferences it sets stay there) and
    return what it printed after ``RESULT`` as JSON."""
    file = tmp_path / "freecad_check.py"
    file.write_text(script)
    env = {**os.environ, "HOME": str(tmp_path / "home")}
    done = subprocess.run(
        [FREECAD, "-c", f"exec(open({str(file)!r}).read())"], capture_output=True, text=True, timeout=300, env=env
    )
    found = re.findall(r"RESULT (.*)", done.stdout)  # FreeCAD's progress output may share the line
    assert found, (
        f"freecadcmd printed no result (exit {done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    )
    return json.loads(found[-1])


def readable_by_freecad(path: Path) -> dict[str, dict[str, int]]:
    """Per SYNTH_* layer, what FreeCAD's importer should make of it, from ezdxf's reading: B-spline
    edges (SPLINE), line edges (LWPOLYLINE, POLYLINE: one per segment), vertices (POINT) and texts."""
    want: dict[str, dict[str, int]] = {}
    for e in ezdxf.readfile(path).modelspace():
        layer = e.dxf.layer
        if not layer.startswith("SYNTH_"):
            continue
        counts = want.setdefault(layer, {"BSplineCurve": 0, "Line": 0, "points": 0, "texts": 0})
        kind = e.dxftype()
        if kind == "SPLINE":
            counts["BSplineCurve"] += 1
        elif kind == "LWPOLYLINE":
            counts["Line"] += len(e) - 1
        elif kind == "POLYLINE":
            counts["Line"] += len(e.vertices) - 1
        elif kind == "POINT":
            counts["points"] += 1
        elif kind == "TEXT":
            counts["texts"] += 1
    return want


def check_everything_arrives(tmp_path: Path, dxf: Path) -> dict:
    """Import ``dxf`` in FreeCAD and check that every SYNTH_* entity it can read arrived."""
    got = freecad(tmp_path, IMPORT_DXF.format(path=str(dxf)))
    want = readable_by_freecad(dxf)
    texts = sum(w.pop("texts") for w in want.values())
    for layer, counts in want.items():
        if not any(counts.values()):
            continue
        edges = [kind for kind, _ in got["layers"].get(layer, {"edges": []})["edges"]]
        assert layer in got["layers"], f"nothing of layer {layer} arrived in FreeCAD"
        for kind in ("BSplineCurve", "Line"):
            assert edges.count(kind) == counts[kind], (
                f"{layer}: FreeCAD got {edges.count(kind)} {kind} edges of {counts[kind]}"
            )
        if counts["points"]:
            assert got["layers"][layer]["vertices"] >= counts["points"]
    assert len(got["texts"]) == texts
    return got


def freecad_spline(got: dict, layer: str) -> np.ndarray:
    (poles,) = [p for kind, p in got["layers"][layer]["edges"] if kind == "BSplineCurve"]
    return np.array(poles)


@needs_freecad
def test_freecad_imports_every_entity_of_a_planar_result(tmp_path):
    problem = ss.load_problem(plate_drawing(tmp_path / "plate.dxf"))
    result = hand_result(problem, 2.0, clearance=problem.cost.tolerance * 2)
    out = Path(ss.write(result, tmp_path / "plate_out.dxf"))
    got = check_everything_arrives(tmp_path, out)
    assert set(got["layers"]) >= {"OBST", "SYNTH_CURVE", "SYNTH_CONTROL"} and "SYNTH_INFEASIBLE" not in got["layers"]
    np.testing.assert_allclose(freecad_spline(got, "SYNTH_CURVE")[:, :2], result.curve.control_points, atol=1e-9)


@needs_freecad
def test_freecad_finds_an_infeasible_curve_on_synth_infeasible_only(tmp_path):
    problem = ss.load_problem(plate_drawing(tmp_path / "plate.dxf"))
    result = hand_result(problem, 0.3, clearance=-0.5)
    assert not result.feasible
    out = Path(ss.write(result, tmp_path / "plate_out.dxf"))
    got = check_everything_arrives(tmp_path, out)
    assert "SYNTH_CURVE" not in got["layers"] and "SYNTH_CONTROL" not in got["layers"]
    np.testing.assert_allclose(freecad_spline(got, "SYNTH_INFEASIBLE")[:, :2], result.curve.control_points, atol=1e-9)
    assert any("INFEASIBLE" in line for text in got["texts"] for line in text)


@needs_freecad
@pytest.mark.parametrize("given", ["dxf", "stl"])
def test_freecad_gets_the_3d_route_written_with_mesh_obstacles(tmp_path, given):
    """A DXF input (its MESH boxes copied) and an STL input (the boxes drawn as MESH on OBSTACLES)."""
    if given == "dxf":
        problem = ss.load_problem(boxes_drawing(tmp_path / "boxes.dxf"))
        result = hand_result(problem, 1.0, clearance=problem.cost.tolerance * 2)
    else:
        from tests.integration.test_outputs_3d import make_curve_result

        result = make_curve_result(source="part.stl")
    assert result.problem.dim == 3 and len(result.problem.obstacles) == 2
    out = Path(ss.write(result, tmp_path / "route.dxf"))
    kinds = [e.dxftype() for e in ezdxf.readfile(out).modelspace()]
    assert kinds[-2:] == ["MESH", "MESH"] and "MESH" not in kinds[:-2], kinds
    got = check_everything_arrives(tmp_path, out)
    np.testing.assert_allclose(freecad_spline(got, "SYNTH_CURVE"), result.curve.control_points, atol=1e-9)
    # the premise: in the order the writer used to give (the meshes, then the result), FreeCAD loses the SPLINE
    doc = ezdxf.readfile(out)
    msp = doc.modelspace()
    ours = [e for e in msp if e.dxf.layer.startswith("SYNTH_")]
    for entity in ours:
        msp.unlink_entity(entity)
        msp.add_entity(entity)
    doc.saveas(tmp_path / "meshes_first.dxf")
    before = freecad(tmp_path, IMPORT_DXF.format(path=str(tmp_path / "meshes_first.dxf")))
    spline_kinds = [k for k, _ in before["layers"].get("SYNTH_CURVE", {"edges": []})["edges"]]
    assert "BSplineCurve" not in spline_kinds, "FreeCAD now reads the entity after a MESH: meshes_last may go"


@needs_freecad
def test_freecad_gets_a_surface_results_control_net_and_marks(tmp_path):
    result = make_surface_result(lift=1.5)  # misses the tolerance: everything on SYNTH_INFEASIBLE
    assert not result.feasible
    out = Path(ss.write(result, tmp_path / "skin.dxf"))
    got = check_everything_arrives(tmp_path, out)
    net = result.surface.control_points
    lines = [k for k, _ in got["layers"]["SYNTH_INFEASIBLE"]["edges"] if k == "Line"]
    assert len(lines) == net.shape[0] * (net.shape[1] - 1) + net.shape[1] * (net.shape[0] - 1)


@needs_freecad
@pytest.mark.parametrize("units, mm", [("mm", 1.0), ("in", 25.4), ("unitless", 1.0)])
def test_freecad_reads_the_step_curve_in_its_units(tmp_path, units, mm):
    problem = ss.load_problem(plate_drawing(tmp_path / "plate.dxf"))
    result = hand_result(dataclasses.replace(problem, units=units), 2.0, clearance=1.0)
    if units == "unitless":
        with pytest.warns(UserWarning, match="STEP written in millimetres"):
            step = Path(ss.write(result, tmp_path / "plate.step"))
    else:
        step = Path(ss.write(result, tmp_path / "plate.step"))
    header = step.read_text().split("DATA;")[0]
    if units == "unitless":
        assert "written as millimetres" in header and "unitless" in header
    else:
        assert f"clearance 1 {units})" in header
    got = freecad(tmp_path, READ_STEP.format(path=str(step)))
    (edge,) = got["edges"]
    curve = result.curve
    assert edge["type"] == "BSplineCurve" and edge["degree"] == curve.degree
    np.testing.assert_allclose(np.array(edge["poles"])[:, :2], curve.control_points * mm, rtol=1e-12, atol=1e-9)
    knots, mults = np.unique(curve.knots, return_counts=True)
    np.testing.assert_allclose(edge["knots"], knots)
    np.testing.assert_array_equal(edge["mults"], mults)


@needs_freecad
def test_freecad_reads_the_step_surface(tmp_path):
    result = make_surface_result()
    step = Path(ss.write(result, tmp_path / "skin.step"))
    got = freecad(tmp_path, READ_STEP.format(path=str(step)))
    (face,) = got["faces"]
    assert face["type"] == "BSplineSurface" and face["degrees"] == [3, 3]
    np.testing.assert_allclose(np.array(face["poles"]), result.surface.control_points, atol=1e-9)


# --- LibreCAD ------------------------------------------------------------------------------------


def pdf_path_segments(pdf: Path) -> int:
    """Move-to and line-to operators in a PDF's compressed content streams (what was stroked)."""
    count = 0
    for match in re.finditer(rb"stream\r?\n(.*?)endstream", pdf.read_bytes(), re.S):
        try:
            count += len(re.findall(rb"\s[ml]\s", zlib.decompress(match.group(1))))
        except zlib.error:
            continue
    return count


def librecad_segments(tmp_path: Path, dxf: Path) -> int:
    pdf = dxf.with_suffix(".pdf")
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "HOME": str(tmp_path / "home")}
    subprocess.run([LIBRECAD, "dxf2pdf", "-a", "-o", str(pdf), str(dxf)], capture_output=True, timeout=120, env=env)
    assert pdf.is_file(), f"LibreCAD wrote no PDF of {dxf.name}"
    return pdf_path_segments(pdf)


@needs_librecad
def test_librecad_draws_the_surface_as_3dfaces(tmp_path):
    result = make_surface_result()
    out = Path(ss.write(result, tmp_path / "skin.dxf"))
    doc = ezdxf.readfile(out)
    faces = doc.modelspace().query("3DFACE[layer=='SYNTH_SURFACE_FACES']")
    (mesh,) = doc.modelspace().query("MESH[layer=='SYNTH_SURFACE']")
    assert len(faces) == len(mesh.faces)
    for entity in faces:
        doc.modelspace().delete_entity(entity)
    doc.saveas(tmp_path / "no_faces.dxf")
    drawn = librecad_segments(tmp_path, out) - librecad_segments(tmp_path, tmp_path / "no_faces.dxf")
    assert drawn >= 3 * len(faces), f"LibreCAD drew {drawn} segments for {len(faces)} triangles"


# --- Chromium ------------------------------------------------------------------------------------

MEASURE = """<script>
addEventListener("load", () => {
const table = document.querySelector("table"), zoom = document.querySelector(".zoom:target img");
document.body.insertAdjacentHTML("beforeend", "<pre id=measured>" + JSON.stringify({
  inner: innerWidth, scroll: document.documentElement.scrollWidth,
  table: table.getBoundingClientRect().right,
  cells: Math.max(...[...document.querySelectorAll("td, th")].map(c => c.getBoundingClientRect().right)),
  zoom: zoom ? zoom.getBoundingClientRect().width : null,
  thumb: document.querySelector(".thumb img") ? document.querySelector(".thumb img").getBoundingClientRect().width : null,
}) + "</pre>");
});
</script>"""


def report_rows(tmp_path: Path) -> list[dict]:
    """Rows the way a batch of real designs fills them: long nested paths, an error message, a
    surface (area) next to curves, numbers of every size, a preview each."""
    from PIL import Image

    rows = []
    for i, (status, area) in enumerate([("failed", None), ("infeasible", None), ("ok", None), ("ok", 812.512345)] * 3):
        path = f"customer_projects/2024/harness_revision_{i:02d}/very_long_design_name_{i}_with_many_words.dxf"
        base = path[:-4]
        (tmp_path / base).parent.mkdir(parents=True, exist_ok=True)
        Image.new("RGB", (1350, 825), (200, 220, 240)).save(tmp_path / f"{base}.png")
        failed = status == "failed"
        rows.append(
            {
                "path": path,
                "status": status,
                "error": "InputError: no path found: layer PATH holds no open polyline, LINE chain or SPLINE"
                if failed
                else "",
                "notes": "" if failed else "input drawing is DXF R12 (AC1009); saved as R2000",
                "total": None if failed else 123456.789012,
                "obstacle": None if failed else 0.0,
                "length": None if area or failed else 2.00397123,
                "area": area,
                "parametric": None if failed else 1.23456e-05,
                "curvature": None if failed else -0.0,
                "clearance": None if failed else 10.3229123,
                "tolerance": None if failed else 10.375,
                "evaluations": None if failed else 160291,
                "seconds": None if failed else 2978.91234,
                "seed": 12345678901,
                "outputs": [] if failed else [f"{base}.{ext}" for ext in ("dxf", "json", "png", "rrd")],
                "resumed": i == 5,
            }
        )
    return rows


def chromium_measure(tmp_path: Path, page: Path, fragment: str = "") -> dict:
    probe = page.with_name(f"measure{fragment.strip('#')}.html")
    probe.write_text(page.read_text().replace("</body>", MEASURE + "</body>"))
    done = subprocess.run(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900",
         "--virtual-time-budget=5000", "--dump-dom", probe.as_uri() + fragment],
        capture_output=True, text=True, timeout=120, env={**os.environ, "HOME": str(tmp_path / "home")},
    )  # fmt: skip
    found = re.search(r"<pre id=\"measured\">(.*?)</pre>", done.stdout)
    assert found, f"Chromium measured nothing (exit {done.returncode}): {done.stderr[-2000:]}"
    return json.loads(found.group(1))


@needs_chromium
def test_chromium_shows_the_whole_report_table_at_1400_px(tmp_path):
    record = {"dir": "designs", "complete": True, "executor": "process pool (2 workers)",
              "formats": ["dxf", "json", "png", "rrd"], "version": "0.1.0", "finished": "2026-12-17T10:00:00"}  # fmt: skip
    write_index(tmp_path, report_rows(tmp_path), record)
    page = tmp_path / "index.html"
    measured = chromium_measure(tmp_path, page)
    assert measured["inner"] == 1400
    assert measured["scroll"] <= measured["inner"], f"the page scrolls sideways: {measured}"
    assert measured["cells"] <= measured["inner"] and measured["table"] <= measured["inner"], measured
    assert measured["zoom"] is None and measured["thumb"] <= 160
    first = re.search(r'<a href="(#preview-\d+)"><img', page.read_text()).group(1)
    zoomed = chromium_measure(tmp_path, page, first)  # what a click on the first thumbnail opens
    assert zoomed["zoom"] is not None and zoomed["zoom"] >= 4 * zoomed["thumb"], zoomed
    shot = tmp_path / "report.png"
    subprocess.run(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900",
         f"--screenshot={shot}", page.as_uri()],
        capture_output=True, timeout=120, env={**os.environ, "HOME": str(tmp_path / "home")},
    )  # fmt: skip
    assert shot.is_file() and shot.stat().st_size > 10_000
