"""Write the result into a copy of the input drawing: everything in it kept as it was (units
too), plus the SPLINE exactly as computed (degree, knots, control points) on layer SYNTH_CURVE and
its control polygon on SYNTH_CONTROL.

SPLINE needs DXF R2000 or later, so an R12 drawing is saved as R2000 and the writer says so in a
note. Without a DXF behind the problem a new R2000 drawing is made in the problem's units.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ExportError

if TYPE_CHECKING:
    from ..result import Result

CURVE_LAYER = "SYNTH_CURVE"
CONTROL_LAYER = "SYNTH_CONTROL"
INFEASIBLE_LAYER = "SYNTH_INFEASIBLE"
LAYER_COLORS = {CURVE_LAYER: 1, CONTROL_LAYER: 8}  # red; grey
MIN_VERSION = "AC1015"  # R2000: the first with SPLINE


def _read_source(source: Path, expected_hash: str | None, notes: list[str]):
    """The input drawing as ezdxf reads it; ExportError when it is gone or changed since the
    problem was read (the output would then not be that drawing plus the curve)."""
    import ezdxf
    from ezdxf import recover

    from ..problem import file_hash

    try:
        if expected_hash is not None and file_hash(source) != expected_hash:
            raise ExportError(f"the input drawing {source} changed since it was read; not copying it")
        try:
            return ezdxf.readfile(source)
        except ezdxf.DXFStructureError:
            doc, auditor = recover.readfile(source)
            notes.append(f"input drawing {source.name} was repaired while copying "
                         f"({len(auditor.fixes)} fixes)")
            return doc
    except FileNotFoundError:
        raise ExportError(f"the input drawing {source} is gone; cannot copy it") from None
    except ezdxf.DXFError as exc:
        raise ExportError(f"cannot read the input drawing {source} ({exc})") from None


def _new_document(units: str):
    """An empty R2000 drawing whose $INSUNITS names the problem's units (0 when unknown)."""
    import ezdxf

    from .dxf import INSUNITS

    code = {name: code for code, name in INSUNITS.items()}.get(units, 0)
    return ezdxf.new("R2000", units=code)


def base_document(result: "Result", notes: list[str]):
    """The drawing to add the curve to: the input DXF (raised to R2000 if older), else a new one."""
    source = result.problem.source
    if not (source and Path(source).suffix.lower() == ".dxf"):
        return _new_document(result.problem.units)
    doc = _read_source(Path(source), result.problem.source_hash, notes)
    if doc.dxfversion < MIN_VERSION:
        notes.append(f"input drawing is DXF {doc.acad_release} ({doc.dxfversion}); saved as R2000 "
                     f"because SPLINE needs R2000 or later")
        doc.dxfversion = MIN_VERSION
    return doc


def add_result(doc, result: "Result") -> None:
    """The SPLINE (knots and control points as computed, no fit points) and its control polygon."""
    for name, color in LAYER_COLORS.items():
        if name not in doc.layers:
            doc.layers.add(name, color=color)
    msp = doc.modelspace()
    curve = result.curve
    scale = drawing_scale(doc, result.problem.units)
    points = [tuple(float(c) * scale for c in p) for p in curve.control_points]
    spline = msp.add_open_spline(points, degree=curve.degree, knots=[float(k) for k in curve.knots],
                                 dxfattribs={"layer": CURVE_LAYER})
    attach_result_data(doc, spline, result, scale)
    if curve.dim == 2:
        msp.add_lwpolyline(points, format="xy", dxfattribs={"layer": CONTROL_LAYER})
    else:
        msp.add_polyline3d(points, dxfattribs={"layer": CONTROL_LAYER})
    if not result.feasible:
        mark_infeasible(doc, result, scale)


XDATA_APP = "SPLINESYNTH"


def drawing_scale(doc, units: str) -> float:
    """Factor from the problem's units to the drawing's $INSUNITS: the curve is computed in the
    units the user asked for (``--units``) but goes into the drawing in the drawing's own units."""
    from ezdxf.units import conversion_factor

    from .dxf import UNIT_CODES

    own = int(doc.header.get("$INSUNITS", 0))
    code = UNIT_CODES.get(units, 0)
    if own == 0 or code == 0 or own == code:
        return 1.0
    return float(conversion_factor(code, own))


def attach_result_data(doc, spline, result: "Result", scale: float = 1.0) -> None:
    """XDATA on the SPLINE (application SPLINESYNTH): certified clearance, tolerance, feasible,
    maximum curvature and where, total cost, seed: the verdict travels with the curve (lengths in
    the drawing's units, like the curve)."""
    if XDATA_APP not in doc.appids:
        doc.appids.new(XDATA_APP)

    def real(value: float) -> tuple[int, float]:
        return (1040, float(value) if value == value and abs(value) != float("inf") else -1.0)

    spline.set_xdata(XDATA_APP, [
        (1000, "clearance"), real(result.clearance * scale),
        (1000, "tolerance"), real(result.problem.cost.tolerance * scale),
        (1000, "feasible"), (1070, int(result.feasible)),
        (1000, "max_curvature"), real(result.max_curvature / scale),
        (1000, "max_curvature_u"), real(result.max_curvature_parameter),
        (1000, "cost"), real(result.cost["total"]), (1000, "seed"), (1071, int(result.seed)),
    ])


def mark_infeasible(doc, result: "Result", scale: float = 1.0) -> None:
    """Layer SYNTH_INFEASIBLE: a POINT where the clearance is smallest and a TEXT saying by how
    much the tolerance is missed, so the drawing itself tells that the curve is not acceptable."""
    if INFEASIBLE_LAYER not in doc.layers:
        doc.layers.add(INFEASIBLE_LAYER, color=6)
    msp = doc.modelspace()
    curve = result.curve
    u = result.clearance_parameter
    where = curve.evaluate(u if u == u else curve.domain[0])  # nan: no obstacles
    location = tuple(float(c) * scale for c in where) + (0.0,) * (3 - curve.dim)
    msp.add_point(location, dxfattribs={"layer": INFEASIBLE_LAYER})
    height = 0.02 * max(result.problem.chord, 1e-9) * scale
    msp.add_text(f"INFEASIBLE: clearance {result.clearance:.6g} < tolerance {result.problem.cost.tolerance:.6g}",
                 height=height, dxfattribs={"layer": INFEASIBLE_LAYER, "insert": location})


def write_dxf(result: "Result", path: Path) -> tuple[str, ...]:
    """Save the drawing with the curve at ``path``; returns notes (version raised, file repaired)."""
    import ezdxf

    notes: list[str] = []
    doc = base_document(result, notes)
    try:
        add_result(doc, result)
        doc.saveas(path)
    except ezdxf.DXFError as exc:
        raise ExportError(f"cannot write the DXF ({exc})") from None
    return tuple(notes)
