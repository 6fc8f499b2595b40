"""Write the result into a copy of the input drawing: the SPLINE exactly as computed (degree,
knots, control points) on layer SYNTH_CURVE and its control polygon on SYNTH_CONTROL."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..result import Result

CURVE_LAYER = "SYNTH_CURVE"
CONTROL_LAYER = "SYNTH_CONTROL"


def _base_document(result: "Result"):
    """The input drawing when it was a DXF, else a new R2000 drawing."""
    import ezdxf

    source = result.problem.source
    if source and Path(source).suffix.lower() == ".dxf":
        from .dxf import open_document
        return open_document(source)
    return ezdxf.new("R2000")


def write_dxf(result: "Result", path: Path) -> None:
    """Add the curve and its control polygon to the drawing and save it at ``path``."""
    doc = _base_document(result)
    for name, color in ((CURVE_LAYER, 1), (CONTROL_LAYER, 8)):
        if name not in doc.layers:
            doc.layers.add(name, color=color)
    msp = doc.modelspace()
    curve = result.curve
    points = [tuple(p) for p in curve.control_points]
    msp.add_open_spline(points, degree=curve.degree, knots=curve.knots.tolist(),
                        dxfattribs={"layer": CURVE_LAYER})
    if curve.dim == 2:
        msp.add_lwpolyline(points, dxfattribs={"layer": CONTROL_LAYER})
    else:
        msp.add_polyline3d(points, dxfattribs={"layer": CONTROL_LAYER})
    doc.saveas(path)
