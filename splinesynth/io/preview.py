"""PNG preview of a result, drawn on :mod:`splinesynth.io.raster`'s AGG canvas (no plotting
library: a preview costs milliseconds and its imports ~20 ms, so a batch can draw one per design).

Planar results (``io/preview_planar.py``): obstacles with their convex pieces, the tolerance
band, the initial and final control polygons, the curve, the other route classes' best curves
faded (route and cost in a small legend), and the point of minimum clearance with the gap it
measures. :func:`prepare` draws the static part from the problem before the result exists (the
run-log writer process does it while the search runs); the next :func:`write_preview` of a
result of that problem then only paints the result over it.

Spatial results (a 3D curve, or a surface; ``io/preview_spatial.py``) are drawn in one view from
a fixed camera on the diagonal, axes scaled equally. The image size is the planar one (SIZE at DPI).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from splinesynth.errors import ExportError
from splinesynth.io.preview_planar import (  # noqa: F401  -- re-exported: the preview's public names
    ALTERNATIVE_ALPHA,
    ALTERNATIVE_COLORS,
    BAND_ALPHA,
    COLORS,
    CURVE_SAMPLES,
    DPI,
    OUTLINE_COLOR,
    SIZE,
    PlanarSketch,
    band_rings,
    drawn_arc_step,
    nearest_on_rings,
    offset_ring,
    title,
)
from splinesynth.io.preview_spatial import (  # noqa: F401  -- re-exported
    AZIMUTH,
    COLORS_3D,
    ELEVATION,
    closest_on_triangles,
    render_spatial,
)
from splinesynth.model.result import is_surface_result

if TYPE_CHECKING:
    from splinesynth.model.problem import Problem
    from splinesynth.model.result import Result, SurfaceResult

_PREPARED: list[PlanarSketch] = []  # the static layer drawn ahead by prepare(), for the next matching result


def prepare(problem: Problem) -> None:
    """Draw the static layer of a planar problem's preview now (obstacles, band, grid, initial
    polygon), so that the next :func:`write_preview` of one of its results only paints the
    result. Spatial problems and surfaces have nothing to prepare."""
    if getattr(problem, "initial_surface", None) is not None or problem.dim != 2:
        return
    curve = problem.initial_curve
    sketch = PlanarSketch(problem, curve.order, curve.n_control)
    sketch.draw_static()
    _PREPARED[:] = [sketch]


def _sketch_for(result: Result) -> PlanarSketch:
    """The prepared sketch when ``result`` fits it (used once), else a new one."""
    prepared = _PREPARED.pop() if _PREPARED else None
    if prepared is not None and prepared.fits(result):
        return prepared
    return PlanarSketch(result.problem, result.curve.order, result.curve.n_control)


def _pixels(result: Result | SurfaceResult, prepared: bool) -> np.ndarray:
    if not is_surface_result(result) and result.curve.dim != result.problem.dim:
        raise ExportError(
            f"the curve has {result.curve.dim} coordinates but the problem is "
            f"{'planar' if result.problem.dim == 2 else 'spatial'}: nothing consistent to draw"
        )
    if is_surface_result(result) or result.curve.dim == 3:
        return render_spatial(result)
    assert not is_surface_result(result)  # a surface is spatial: from here on a planar curve's Result
    curve = result.curve
    sketch = _sketch_for(result) if prepared else PlanarSketch(result.problem, curve.order, curve.n_control)
    sketch.add_result(result)
    return sketch.draw()


def render(result: Result | SurfaceResult) -> np.ndarray:
    """The preview's pixels, (height, width, 3) uint8, read-only: planar results in a 2D plot, 3D curves and
    surfaces in a 3D view (see the module notes)."""
    return _pixels(result, prepared=False)


def preview_png(result: Result | SurfaceResult) -> bytes:
    """The preview as the bytes of a PNG file (:mod:`splinesynth.io.png`), with title and software
    in its text: what :func:`write_preview` writes, for a caller that keeps it in memory (a batch's
    client, which writes every output of a design itself)."""
    from splinesynth._version import __version__
    from splinesynth.io.png import png_bytes

    pixels = _pixels(result, prepared=True)
    text = {"Title": title(result), "Software": f"splinesynth {__version__}"}
    return png_bytes(pixels, text, dpi=DPI)


def write_preview(result: Result, path: Path) -> None:
    """Render and save as PNG (``path`` may be a temporary name, whatever its extension)."""
    Path(path).write_bytes(preview_png(result))
