"""Write the result into a copy of the input drawing: everything in it kept as it was (units
too), plus the SPLINE exactly as computed (degree, knots, control points; 2D or 3D) on layer
SYNTH_CURVE and its control polygon on SYNTH_CONTROL. An infeasible result goes on layer
SYNTH_INFEASIBLE only (curve, control polygon, and a POINT and TEXT where the clearance is
smallest), so that a layer filter on SYNTH_CURVE never picks up a curve that misses the tolerance.

SPLINE needs DXF R2000 or later, so an R12 drawing is saved as R2000 and the writer says so in a
note. Without a DXF behind the problem a new drawing is made in the problem's units: R2000 for a
planar problem built in memory, R2010 when the problem is 3D or was read from another format (an STL),
and then every solid obstacle is drawn as a MESH on layer OBSTACLES (there is no drawing to keep).
A surface result (SurfaceResult) goes in as a MESH of its tessellation (io/tessellation.py) on
SYNTH_SURFACE with the SPLINESYNTH XDATA, the same triangles as 3DFACE entities on
SYNTH_SURFACE_FACES (for readers without MESH: LibreCAD, FreeCAD's legacy importer), and its control
net as 3D POLYLINEs (rows, then columns) on SYNTH_CONTROL.

Every MESH is moved to the end of the modelspace, the input's own included: FreeCAD's DXF reader
drops the entity that follows a MESH (a SPLINE written after the obstacle meshes never arrived).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from splinesynth.errors import ExportError
from splinesynth.model.result import is_surface_result

if TYPE_CHECKING:
    from splinesynth.model.result import Result, SurfaceResult

CURVE_LAYER = "SYNTH_CURVE"
SURFACE_LAYER = "SYNTH_SURFACE"
CONTROL_LAYER = "SYNTH_CONTROL"
OBSTACLE_LAYER = "OBSTACLES"
INFEASIBLE_LAYER = "SYNTH_INFEASIBLE"
FACES_LAYER = "SYNTH_SURFACE_FACES"
LAYER_COLORS = {CURVE_LAYER: 1, CONTROL_LAYER: 8}  # red; grey
SURFACE_LAYER_COLORS = {SURFACE_LAYER: 5, FACES_LAYER: 5, CONTROL_LAYER: 8}  # blue; grey
INFEASIBLE_COLOR = 6  # magenta
MIN_VERSION = "AC1015"  # R2000: the first with SPLINE
MESH_VERSION = "R2010"  # new drawings of 3D problems (MESH entities)


def _read_source(source: Path, expected_hash: str | None, notes: list[str]):
    """The input drawing as ezdxf reads it; ExportError when it is gone or changed since the
    problem was read (the output would then not be that drawing plus the curve)."""
    from splinesynth.errors import InputError
    from splinesynth.io.dxf.document import load_document
    from splinesynth.io.readers import file_hash

    try:
        if expected_hash is not None and file_hash(source) != expected_hash:
            raise ExportError(f"the input drawing {source} changed since it was read; not copying it")
        if not source.is_file():
            raise FileNotFoundError(source)
        doc, repaired = load_document(source, accept_damaged=True)  # as the reader read it (decimal commas too)
    except FileNotFoundError:
        raise ExportError(f"the input drawing {source} is gone; cannot copy it") from None
    except InputError as exc:
        raise ExportError(f"cannot read the input drawing {source} ({exc})") from None
    if repaired:
        notes.append(f"input drawing {source.name} was repaired while copying ({'; '.join(repaired)})")
    return doc


def _new_document(units: str, version: str = "R2000"):
    """An empty drawing whose $INSUNITS names the problem's units (0 when unknown)."""
    import ezdxf

    from splinesynth.io.dxf.read import UNIT_CODES

    return ezdxf.new(version, units=UNIT_CODES.get(units, 0))


def is_new_drawing(result: Result | SurfaceResult) -> bool:
    """True when no input DXF is behind the problem (built in memory, or read from a mesh file)."""
    source = result.problem.source
    return not (source and Path(source).suffix.lower() == ".dxf")


def _is_3d(result: Result | SurfaceResult) -> bool:
    return (
        not hasattr(result, "curve")
        or result.curve.dim == 3
        or result.problem.source is not None
        or any(o.dim == 3 for o in result.problem.obstacles)
    )


def base_document(result: Result | SurfaceResult, notes: list[str]):
    """The drawing to add the result to: the input DXF (raised to R2000 if older), else a new one
    (R2010 for 3D problems and mesh inputs, R2000 for planar problems built in memory)."""
    if is_new_drawing(result):
        return _new_document(result.problem.units, MESH_VERSION if _is_3d(result) else "R2000")
    source = result.problem.source
    assert source is not None  # not a new drawing: a .dxf file is behind the problem
    doc = _read_source(Path(source), getattr(result.problem, "source_hash", None), notes)
    if doc.dxfversion < MIN_VERSION:
        notes.append(
            f"input drawing is DXF {doc.acad_release} ({doc.dxfversion}); saved as R2000 "
            f"because SPLINE needs R2000 or later"
        )
        doc.dxfversion = MIN_VERSION
    return doc


def add_layers(doc, colors: dict[str, int]) -> None:
    """The layers (with their colours) the drawing does not have yet."""
    for name, color in colors.items():
        if name not in doc.layers:
            doc.layers.add(name, color=color)


def result_layers(result: Result | SurfaceResult, feasible_layers: dict[str, int]) -> dict[str, str]:
    """Where each part of a result goes: its own layer when feasible, SYNTH_INFEASIBLE for every
    part otherwise."""
    return {name: name if result.feasible else INFEASIBLE_LAYER for name in feasible_layers}


def add_result(doc, result: Result) -> None:
    """The SPLINE (knots and control points as computed, no fit points) and its control polygon,
    on SYNTH_CURVE and SYNTH_CONTROL, or both on SYNTH_INFEASIBLE with the marks of
    :func:`mark_infeasible` when the curve misses the tolerance."""
    layers = result_layers(result, LAYER_COLORS)
    add_layers(doc, LAYER_COLORS if result.feasible else {INFEASIBLE_LAYER: INFEASIBLE_COLOR})
    msp = doc.modelspace()
    curve = result.curve
    scale = drawing_scale(doc, result.problem.units)
    points = [tuple(float(c) * scale for c in p) for p in curve.control_points]
    spline = msp.add_open_spline(
        points, degree=curve.degree, knots=[float(k) for k in curve.knots], dxfattribs={"layer": layers[CURVE_LAYER]}
    )
    attach_result_data(doc, spline, result, scale)
    if curve.dim == 2:
        msp.add_lwpolyline(points, format="xy", dxfattribs={"layer": layers[CONTROL_LAYER]})
    else:
        msp.add_polyline3d(points, dxfattribs={"layer": layers[CONTROL_LAYER]})
    if not result.feasible:
        mark_infeasible(doc, result, scale)
    add_alternatives(doc, result, scale)


ROUTE_LAYER = "SYNTH_ROUTE_{}"  # the best curve of the 2nd, 3rd, ... route class (Result.alternatives)
ROUTE_COLOR = 8  # grey: alternatives, not the result


def add_alternatives(doc, result: Result, scale: float) -> None:
    """Every alternative but the result's own curve as a SPLINE on SYNTH_ROUTE_2, SYNTH_ROUTE_3, ...
    (in the order of Result.alternatives); feasible ones only, so a layer filter never picks up a
    curve that misses the tolerance."""
    msp = doc.modelspace()
    own = result.curve.control_points.tolist()
    number = 2
    for alt in getattr(result, "alternatives", ()):
        if not alt.feasible or alt.curve.control_points.tolist() == own:
            continue
        layer = ROUTE_LAYER.format(number)
        add_layers(doc, {layer: ROUTE_COLOR})
        points = [tuple(float(c) * scale for c in p) for p in alt.curve.control_points]
        msp.add_open_spline(
            points, degree=alt.curve.degree, knots=[float(k) for k in alt.curve.knots], dxfattribs={"layer": layer}
        )
        number += 1


XDATA_APP = "SPLINESYNTH"


def drawing_scale(doc, units: str) -> float:
    """Factor from the problem's units to the drawing's $INSUNITS: the curve is computed in the
    units the user asked for (``--units``) but goes into the drawing in the drawing's own units."""
    from ezdxf.units import conversion_factor

    from splinesynth.io.dxf.read import UNIT_CODES

    own = int(doc.header.get("$INSUNITS", 0))
    code = UNIT_CODES.get(units, 0)
    if own == 0 or code == 0 or own == code:
        return 1.0
    return float(conversion_factor(code, own))  # type: ignore[arg-type]  # ezdxf indexes its table by the int code


def _real(value: float) -> tuple[int, float]:
    """An XDATA real (group 1040); -1 stands for nan or infinity."""
    return (1040, float(value) if value == value and abs(value) != float("inf") else -1.0)


def _set_verdict(doc, entity, result: Result | SurfaceResult, scale: float, extra: list) -> None:
    """XDATA (application SPLINESYNTH) on ``entity``: clearance, tolerance, feasible, then
    ``extra``, then total cost and seed."""
    if XDATA_APP not in doc.appids:
        doc.appids.new(XDATA_APP)
    entity.set_xdata(
        XDATA_APP,
        [
            (1000, "clearance"),
            _real(result.clearance * scale),
            (1000, "tolerance"),
            _real(float(result.problem.cost.tolerance) * scale),
            (1000, "feasible"),
            (1070, int(result.feasible)),
            *extra,
            (1000, "cost"),
            _real(result.cost["total"]),
            (1000, "seed"),
            (1071, int(result.seed)),
        ],
    )


def attach_result_data(doc, spline, result: Result, scale: float = 1.0) -> None:
    """XDATA on the SPLINE (application SPLINESYNTH): certified clearance, tolerance, feasible,
    maximum curvature and where, total cost, seed: the verdict travels with the curve (lengths in
    the drawing's units, like the curve)."""
    _set_verdict(
        doc,
        spline,
        result,
        scale,
        [
            (1000, "max_curvature"),
            _real(result.max_curvature / scale),
            (1000, "max_curvature_u"),
            _real(result.max_curvature_parameter),
        ],
    )


def mark_infeasible(doc, result: Result | SurfaceResult, scale: float = 1.0) -> None:
    """Layer SYNTH_INFEASIBLE: a POINT where the clearance is smallest and a TEXT saying by how
    much the tolerance is missed, so the drawing itself tells that the result is not acceptable."""
    add_layers(doc, {INFEASIBLE_LAYER: INFEASIBLE_COLOR})
    msp = doc.modelspace()
    if is_surface_result(result):
        surface = result.surface
        u, v = result.clearance_point
        if not (u == u and v == v):  # nan: no obstacles
            u, v = surface.knots_u[0], surface.knots_v[0]
        where = surface.evaluate(np.array([u]), np.array([v]))[0, 0]
        size = float(np.ptp(surface.control_points.reshape(-1, 3), axis=0).max())
    else:
        curve = result.curve
        u = result.clearance_parameter
        where = curve.evaluate(u if u == u else curve.domain[0])
        size = result.problem.chord
    location = tuple(float(c) * scale for c in where) + (0.0,) * (3 - len(where))
    msp.add_point(location, dxfattribs={"layer": INFEASIBLE_LAYER})
    height = 0.02 * max(size, 1e-9) * scale
    msp.add_text(
        f"INFEASIBLE: clearance {result.clearance:.6g} < tolerance {result.problem.cost.tolerance:.6g}",
        height=height,
        dxfattribs={"layer": INFEASIBLE_LAYER, "insert": location},
    )


def add_mesh(msp, vertices: np.ndarray, faces: np.ndarray, layer: str, scale: float = 1.0):
    """A MESH entity of a triangle mesh: vertices (m, 3) float (times ``scale``), faces (f, 3) int."""
    mesh = msp.add_mesh(dxfattribs={"layer": layer})
    with mesh.edit_data() as data:
        data.vertices = [tuple(float(c) * scale for c in p) for p in np.asarray(vertices, dtype=float)]
        data.faces = [tuple(int(i) for i in f) for f in np.asarray(faces)]
    return mesh


def add_solid_obstacles(doc, result: Result | SurfaceResult, scale: float = 1.0) -> int:
    """Each solid obstacle (mesh vertices and triangles) as a MESH on layer OBSTACLES; returns
    how many were drawn (planar obstacles are not: a new drawing keeps only the result for them)."""
    solids = [o for o in result.problem.obstacles if o.dim == 3 and o.faces is not None]
    if solids and OBSTACLE_LAYER not in doc.layers:
        doc.layers.add(OBSTACLE_LAYER, color=9)
    msp = doc.modelspace()
    for obstacle in solids:
        assert obstacle.faces is not None  # only meshes were kept
        add_mesh(msp, obstacle.outline, obstacle.faces, OBSTACLE_LAYER, scale)
    return len(solids)


def add_faces(msp, vertices: np.ndarray, faces: np.ndarray, layer: str, scale: float = 1.0) -> None:
    """Each triangle (faces (f, 3) int into vertices (m, 3)) as a 3DFACE (its third corner repeated
    as the fourth, as DXF writes a triangle)."""
    corners = np.asarray(vertices, dtype=float)[np.asarray(faces)[:, [0, 1, 2, 2]]] * scale
    for quad in corners.tolist():
        msp.add_3dface(quad, dxfattribs={"layer": layer})


def add_surface(doc, result: SurfaceResult) -> None:
    """The surface's tessellation as a MESH on SYNTH_SURFACE (XDATA SPLINESYNTH with the verdict)
    and as 3DFACEs on SYNTH_SURFACE_FACES, and its control net as 3D POLYLINEs on SYNTH_CONTROL:
    one per row (fixed first index), then one per column; all on SYNTH_INFEASIBLE when the surface
    misses the tolerance."""
    from splinesynth.io.tessellation import control_net_lines, surface_mesh

    layers = result_layers(result, SURFACE_LAYER_COLORS)
    add_layers(doc, SURFACE_LAYER_COLORS if result.feasible else {INFEASIBLE_LAYER: INFEASIBLE_COLOR})
    msp = doc.modelspace()
    scale = drawing_scale(doc, result.problem.units)
    vertices, triangles = surface_mesh(result.surface)
    mesh = add_mesh(msp, vertices, triangles, layers[SURFACE_LAYER], scale)
    attach_surface_data(doc, mesh, result, scale)
    add_faces(msp, vertices, triangles, layers[FACES_LAYER], scale)
    for line in control_net_lines(result.surface.control_points):
        msp.add_polyline3d(
            [tuple(float(c) * scale for c in p) for p in line], dxfattribs={"layer": layers[CONTROL_LAYER]}
        )
    if not result.feasible:
        mark_infeasible(doc, result, scale)


def attach_surface_data(doc, mesh, result: SurfaceResult, scale: float = 1.0) -> None:
    """XDATA on the surface MESH (application SPLINESYNTH): certified clearance, tolerance,
    feasible, where the clearance occurs (u, v), the orders and control-net size, total cost, seed."""
    surface = result.surface
    u, v = result.clearance_point
    _set_verdict(
        doc,
        mesh,
        result,
        scale,
        [
            (1000, "clearance_u"),
            _real(u),
            (1000, "clearance_v"),
            _real(v),
            (1000, "order"),
            (1070, int(surface.order_u)),
            (1070, int(surface.order_v)),
            (1000, "control_net"),
            (1070, int(surface.n_control_u)),
            (1070, int(surface.n_control_v)),
        ],
    )


def meshes_last(layout) -> None:
    """Move every MESH of ``layout`` after all its other entities (their order kept): FreeCAD's
    reader drops the entity that follows a MESH, and after the last one there is none."""
    for mesh in list(layout.query("MESH")):
        layout.unlink_entity(mesh)
        layout.add_entity(mesh)


def write_dxf(result: Result | SurfaceResult, path: Path) -> tuple[str, ...]:
    """Save the drawing with the curve (or the surface) at ``path``; returns notes (version
    raised, file repaired)."""
    import ezdxf

    notes: list[str] = []
    doc = base_document(result, notes)
    try:
        if is_new_drawing(result):
            add_solid_obstacles(doc, result, drawing_scale(doc, result.problem.units))
        if is_surface_result(result):
            add_surface(doc, result)
        else:
            add_result(doc, result)
        meshes_last(doc.modelspace())
        doc.saveas(path)
    except ezdxf.DXFError as exc:
        raise ExportError(f"cannot write the DXF ({exc})") from None
    return tuple(notes)
