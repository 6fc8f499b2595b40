"""PNG preview of a result (matplotlib, Agg canvas, imported only here and only when called).

Planar results (``io/preview_planar.py``): obstacles with their convex pieces, the tolerance
band, the initial and final control polygons, the curve, the other route classes' best curves
faded (route and cost in a small legend), and the point of minimum clearance with the gap it
measures. :func:`prepare` draws the static part from the problem before the result exists (the
run-log writer process does it while the search runs); the next :func:`write_preview` of a
result of that problem then only paints the result over it.

Spatial results (a 3D curve, or a surface) are drawn in one 3D view (mpl_toolkits.mplot3d) from
a fixed camera on the diagonal (elevation ELEVATION, azimuth AZIMUTH: looking from +x, -y, +z
down at the scene, so a route along x and over its obstacles shows its height and its sideways
swing), axes scaled equally: solid obstacles as shaded translucent meshes, the initial and final
control polygon (or control net) and the curve (or the surface as a shaded mesh), and the point
of minimum clearance joined to the nearest point of its obstacle. The image size is the planar
one (SIZE at DPI).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
from splinesynth.model.result import is_surface_result

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.problem import Problem
    from splinesynth.model.result import Result, SurfaceResult

_PREPARED: list[PlanarSketch] = []  # the static layer drawn ahead by prepare(), for the next matching result


def prepare(problem: Problem) -> None:
    """Draw the static layer of a planar problem's preview now (obstacles, band, axes, legend),
    so that the next :func:`write_preview` of one of its results only paints the result. Spatial
    problems and surfaces have nothing to prepare."""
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


def render(result: Result | SurfaceResult):
    """The preview as a matplotlib Figure on an Agg canvas (no pyplot, no global state): planar
    results in a 2D plot, 3D curves and surfaces in a 3D view (see the module notes)."""
    figure, _ = _figure(result, prepared=False)
    return figure


def _figure(result: Result | SurfaceResult, prepared: bool):
    """The figure and, for a planar result, its sketch (the prepared one if ``prepared`` and it fits)."""
    from matplotlib.figure import Figure

    from splinesynth.io.preview_canvas import CachedTextCanvas

    if not is_surface_result(result) and result.curve.dim != result.problem.dim:
        raise ExportError(
            f"the curve has {result.curve.dim} coordinates but the problem is "
            f"{'planar' if result.problem.dim == 2 else 'spatial'}: nothing consistent to draw"
        )
    if is_surface_result(result) or result.curve.dim == 3:
        figure = Figure(figsize=SIZE, dpi=DPI, layout="constrained")
        CachedTextCanvas(figure)
        _render_3d(figure, result)
        return figure, None
    assert not is_surface_result(result)  # a surface is spatial: from here on a planar curve's Result
    sketch = (
        _sketch_for(result) if prepared else PlanarSketch(result.problem, result.curve.order, result.curve.n_control)
    )
    sketch.add_result(result)
    return sketch.figure, sketch


def write_preview(result: Result, path: Path) -> None:
    """Render and save as PNG (``path`` may be a temporary name, whatever its extension): the
    canvas's pixels encoded by :mod:`splinesynth.io.png`, with title and software in its text."""
    from splinesynth._version import __version__
    from splinesynth.io.png import write_png

    figure, sketch = _figure(result, prepared=True)
    if sketch is not None:
        sketch.draw()
    else:
        figure.canvas.draw()
    text = {"Title": title(result), "Software": f"splinesynth {__version__}"}
    write_png(path, np.asarray(figure.canvas.buffer_rgba()), text, dpi=DPI)
    if sketch is not None:  # its picture is written: the next planar preview of this process is drawn on it
        from splinesynth.io.preview_canvas import recycle

        recycle(figure)


ELEVATION, AZIMUTH = 28.0, -52.0  # degrees: the fixed 3D camera
COLORS_3D = {
    "obstacle": "#8c8c8c",
    "surface": "#4f7cc4",
    "initial": COLORS["initial"],
    "control": COLORS["control"],
    "curve": COLORS["curve"],
    "clearance": COLORS["clearance"],
    "iso": "#1d3f8f",
}
OBSTACLE_ALPHA = 0.35
SURFACE_ALPHA = 0.6
SURFACE_GRID = 41  # samples per direction of the drawn surface (the files use io/tessellation's grid)
ISO_STEP = 5  # every 5th grid row and column drawn as an isoparametric line (9 per direction)


def draw_solids_3d(ax, obstacles: Sequence[Obstacle]) -> list[np.ndarray]:
    """Solid obstacles as shaded translucent meshes (planar ones as polygons on z = 0); returns
    their points for the axis limits."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    polygons, points = [], []
    for obstacle in obstacles:
        if obstacle.dim == 3 and obstacle.faces is not None:
            polygons.extend(obstacle.outline[obstacle.faces])
            points.append(obstacle.outline)
        else:
            for ring in (obstacle.outline, *obstacle.holes):
                lifted = np.column_stack([ring[:, :2], np.zeros(len(ring))])
                polygons.append(lifted)
                points.append(lifted)
    if polygons:
        ax.add_collection3d(
            Poly3DCollection(
                polygons,
                facecolors=COLORS_3D["obstacle"],
                alpha=OBSTACLE_ALPHA,
                edgecolors=OUTLINE_COLOR,
                linewidths=0.15,
                shade=True,
            )
        )
    return points


def _nearest_on_mesh(point: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """The point of a solid obstacle's surface (or a planar one's outline on z = 0) nearest to ``point``."""
    if obstacle.dim == 2:
        return np.r_[nearest_on_rings(point[:2], [obstacle.outline, *obstacle.holes]), 0.0]
    feet = closest_on_triangles(point, obstacle.outline[obstacle.faces])
    return feet[int(np.argmin(np.linalg.norm(feet - point, axis=1)))]


def closest_on_triangles(point: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The point of each triangle (T, 3, 3) nearest to ``point`` (3,), (T, 3): the Voronoi region
    of the triangle's vertices, edges and face that holds the point (Ericson, Real-Time Collision
    Detection 5.1.5), all triangles at once in numpy (trimesh's costs a 0.7 s import). A triangle of
    zero area gives a point of its own, not always its nearest (the kernels' rule too)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, ac, ap, bp, cp = b - a, c - a, point - a, point - b, point - c
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):  # ratios are used only where their region holds

        def ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
            return np.where(den > 0, num / den, 0.0)[:, None]  # 0 on a zero-length edge, as the kernel has it

        regions = [  # Ericson's order: the first region that holds decides
            (d1 <= 0) & (d2 <= 0),
            (d3 >= 0) & (d4 <= d3),
            (vc <= 0) & (d1 >= 0) & (d3 <= 0),
            (d6 >= 0) & (d5 <= d6),
            (vb <= 0) & (d2 >= 0) & (d6 <= 0),
            (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
        ]
        feet = [
            a,
            b,
            a + ratio(d1, d1 - d3) * ab,
            c,
            a + ratio(d2, d2 - d6) * ac,
            b + ratio(d4 - d3, (d4 - d3) + (d5 - d6)) * (c - b),
        ]
        total = va + vb + vc
        face = a + ratio(vb, total) * ab + ratio(vc, total) * ac
    return np.select([r[:, None] for r in regions], feet, face)


def _draw_route(ax, result: Result) -> tuple[list[np.ndarray], np.ndarray | None]:
    """Initial and final control polygon and the curve; returns the points drawn and the point
    of minimum clearance."""
    initial, final = result.problem.initial_curve.control_points, result.curve.control_points
    ax.plot(
        *initial.T,
        "--o",
        color=COLORS_3D["initial"],
        markerfacecolor="none",
        markersize=4,
        linewidth=0.9,
        label="initial control polygon",
    )
    ax.plot(*final.T, "-s", color=COLORS_3D["control"], markersize=4, linewidth=0.9, label="final control polygon")
    points = result.curve.evaluate(result.curve.sample_parameters(CURVE_SAMPLES))
    ax.plot(
        *points.T,
        color=COLORS_3D["curve"],
        linewidth=2.2,
        label=f"B-spline (order {result.curve.order}, {result.curve.n_control} control points)",
    )
    u = result.clearance_parameter
    return [initial, final, points], (result.curve.evaluate(u) if math.isfinite(u) else None)


def _draw_surface(ax, result: SurfaceResult) -> tuple[list[np.ndarray], np.ndarray | None]:
    """The surface as a shaded mesh, the initial and final control nets; returns the points drawn
    and the point of minimum clearance."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from splinesynth.io.tessellation import control_net_lines, surface_mesh

    surface = result.surface
    vertices, triangles = surface_mesh(surface, (SURFACE_GRID, SURFACE_GRID))
    ax.add_collection3d(
        Poly3DCollection(
            vertices[triangles],
            facecolors=COLORS_3D["surface"],
            alpha=SURFACE_ALPHA,
            edgecolors=COLORS_3D["surface"],
            linewidths=0.0,
            shade=True,
        )
    )
    grid = vertices.reshape(SURFACE_GRID, SURFACE_GRID, 3)
    for line in (*grid[::ISO_STEP], *grid[:, ::ISO_STEP].transpose(1, 0, 2)):  # isoparametric lines show the shape
        ax.plot(*line.T, color=COLORS_3D["iso"], linewidth=0.5, alpha=0.8)
    for lines, style, key, label in (
        (control_net_lines(result.initial_surface.control_points), "--", "initial", "initial control net"),
        (control_net_lines(surface.control_points), "-", "control", "final control net"),
    ):
        for i, line in enumerate(lines):
            ax.plot(
                *line.T,
                style,
                color=COLORS_3D[key],
                linewidth=0.8,
                marker="o",
                markersize=2.5,
                label=label if i == 0 else None,
            )
    u, v = result.clearance_point
    where = surface.evaluate(u, v) if math.isfinite(u) and math.isfinite(v) else None
    return [
        vertices,
        surface.control_points.reshape(-1, 3),
        result.initial_surface.control_points.reshape(-1, 3),
    ], where


def equal_axes_3d(ax, points: list[np.ndarray]) -> None:
    """Limits around every point drawn, with equal scale on the three axes."""
    cloud = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 3) for p in points])
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    pad = 0.04 * max(float((hi - lo).max()), 1e-9)
    lo, hi = lo - pad, hi + pad
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_box_aspect(hi - lo)


def _render_3d(figure, result: Result | SurfaceResult) -> None:
    """Draw a spatial result (3D curve or surface) into ``figure``: one 3D axes."""
    from matplotlib.patches import Patch

    ax = figure.add_subplot(projection="3d")
    ax.computed_zorder = False  # drawn in order: obstacles, surface, then every line and marker on top
    problem = result.problem
    points = draw_solids_3d(ax, problem.obstacles)
    drawn, where = _draw_surface(ax, result) if is_surface_result(result) else _draw_route(ax, result)
    points.extend(drawn)
    if where is not None and result.clearance_obstacle >= 0:
        foot = _nearest_on_mesh(np.asarray(where, dtype=float), problem.obstacles[result.clearance_obstacle])
        ax.plot(*np.stack([where, foot]).T, color=COLORS_3D["clearance"], linewidth=1.2)
        units = "" if problem.units == "unitless" else f" {problem.units}"
        ax.plot(
            *np.asarray(where)[:, None],
            "o",
            color=COLORS_3D["clearance"],
            markersize=6,
            label=f"minimum clearance {result.clearance:.4g}{units}",
        )
    equal_axes_3d(ax, points)
    ax.view_init(elev=ELEVATION, azim=AZIMUTH)
    units = problem.units
    for name in "xyz":
        getattr(ax, f"set_{name}label")(name if units == "unitless" else f"{name} [{units}]")
    handles, labels = ax.get_legend_handles_labels()
    if problem.obstacles:
        handles.insert(0, Patch(facecolor=COLORS_3D["obstacle"], alpha=0.6, edgecolor=OUTLINE_COLOR))
        labels.insert(0, "obstacles")
    if hasattr(result, "surface"):
        s = result.surface
        handles.insert(1, Patch(facecolor=COLORS_3D["surface"]))
        labels.insert(1, f"B-spline surface (order {s.order_u}x{s.order_v}, {s.n_control_u}x{s.n_control_v} net)")
    ax.legend(handles, labels, loc="upper left", fontsize=8, framealpha=0.85)
    ax.set_title(title(result), fontsize=10)
