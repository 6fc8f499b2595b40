"""PNG preview of a result (matplotlib, Agg canvas, imported only here and only when called):
obstacles with their convex pieces, the tolerance band, the initial and final control polygons,
the curve, and the point of minimum clearance with the gap it measures.

Spatial results (a 3D curve, or a surface) are drawn in one 3D view (mpl_toolkits.mplot3d) from
a fixed camera on the diagonal (elevation ELEVATION, azimuth AZIMUTH: looking from +x, -y, +z
down at the scene, so a route along x and over its obstacles shows its height and its sideways
swing), axes scaled equally: solid obstacles as shaded translucent meshes, the initial and final
control polygon (or control net) and the curve (or the surface as a shaded mesh), and the point
of minimum clearance joined to the nearest point of its obstacle. The image size is the planar
one (SIZE at DPI).

The band is the set of points within distance t of an obstacle: the Minkowski sum of the
obstacle with a disk of radius t, which is the union over its convex pieces of each piece's
rounded offset. All those rings run counter-clockwise and are drawn as one path, so matplotlib's
nonzero fill paints their union once, with even transparency where they overlap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from splinesynth.errors import ExportError
from splinesynth.io.runlog.band import closed_rings, offset_rings
from splinesynth.model.result import is_surface_result

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.result import Result, SurfaceResult

COLORS = {
    "obstacle": "#8c8c8c",
    "piece": "#f2f2f2",
    "band": "#f4a259",
    "initial": "#9a9a9a",
    "control": "#2a9d8f",
    "curve": "#1d3f8f",
    "clearance": "#d62828",
}
OUTLINE_COLOR = "#404040"
BAND_ALPHA = 0.35
ARC_STEP = math.radians(2.0)  # chord of a band corner arc: at most 1.5e-4 t inside the true band
PIXEL_SAGITTA = 0.1  # pixels: how far a drawn band arc may stray from the true one
CURVE_SAMPLES = 1000
PNG_COMPRESSION = 1  # zlib level: a busy sheet encodes several times faster than at the default 6, the file ~5 % larger
DPI = 150
SIZE = (9.0, 5.5)  # inches
MARGINS = {"left": 0.075, "right": 0.985, "bottom": 0.085, "top": 0.945}  # of the planar plot, in figure fractions


def offset_ring(piece: np.ndarray, distance: float) -> np.ndarray:
    """The boundary of ``piece ⊕ disk(distance)`` for a convex counter-clockwise piece (m, 2):
    edges pushed out along their normals, joined by arcs around the vertices (CCW)."""
    return offset_rings([piece], distance, ARC_STEP)[0]


def band_rings(obstacles: Sequence[Obstacle], distance: float, arc_step: float = ARC_STEP) -> list[np.ndarray]:
    """The tolerance band as rings whose union (nonzero fill) is every point within
    ``distance`` of an obstacle (one per convex piece, all pieces offset at once)."""
    pieces = [piece for o in obstacles for piece in o.pieces]
    return offset_rings(pieces, distance, arc_step) if distance > 0 and pieces else []


def drawn_arc_step(extent: float, distance: float) -> float:
    """The band's corner-arc step for a drawing ``extent`` wide in the picture: arcs whose chords
    stay within PIXEL_SAGITTA of a pixel of the true arc, never finer than ARC_STEP nor coarser
    than 30 degrees (a sheet of a thousand pieces need not carry 180 points per round corner)."""
    pixels = distance * SIZE[0] * DPI / max(extent, 1e-300)  # the band's width in pixels
    if pixels <= PIXEL_SAGITTA:
        return math.radians(30.0)
    return min(max(2.0 * math.acos(1.0 - PIXEL_SAGITTA / pixels), ARC_STEP), math.radians(30.0))


def nearest_on_rings(point: np.ndarray, rings: Sequence[np.ndarray]) -> np.ndarray:
    """The point of the rings' edges nearest to ``point`` (2,)."""
    starts = np.concatenate(rings)
    ends = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    edge = ends - starts
    s = np.clip(np.einsum("ij,ij->i", point - starts, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
    feet = starts + s[:, None] * edge
    return feet[int(np.argmin(np.linalg.norm(feet - point, axis=1)))]


def _compound_path(rings: Sequence[np.ndarray]):
    """One matplotlib Path of closed rings (orientation decides holes: nonzero fill), built in one
    gather however many rings there are."""
    from matplotlib.path import Path as MplPath

    closed = closed_rings([np.asarray(r)[:, :2] for r in rings])
    codes = np.full(len(closed.points), MplPath.LINETO, dtype=MplPath.code_type)
    ends = np.cumsum(closed.lengths)
    codes[ends - closed.lengths] = MplPath.MOVETO
    codes[ends - 1] = MplPath.CLOSEPOLY
    return MplPath(closed.points, codes)


def _draw_obstacles(ax, result: Result) -> None:
    """Band, obstacle fills, convex pieces and outlines: one collection of one compound path each,
    whatever the number of obstacles (a patch or line per piece costs seconds on a sheet of a
    thousand)."""
    from matplotlib.collections import PathCollection

    problem = result.problem
    tolerance = float(problem.cost.tolerance)
    planar = [o for o in problem.obstacles if o.dim == 2]
    extent = max((float(np.ptp(np.vstack([o.outline for o in planar]), axis=0).max()) if planar else 0.0), 1e-300)
    rings = band_rings(problem.obstacles, tolerance, drawn_arc_step(extent + 2 * tolerance, tolerance))
    if rings:
        band = _compound_path(rings)
        label = f"tolerance band t = {problem.cost.tolerance:.4g}"
        ax.add_collection(
            PathCollection([band], facecolors=COLORS["band"], alpha=BAND_ALPHA, edgecolors="none", label=label)
        )
    if not planar:
        return
    outlines = _compound_path([ring for o in planar for ring in (o.outline, *o.holes)])  # outlines CCW, holes CW
    ax.add_collection(PathCollection([outlines], facecolors=COLORS["obstacle"], edgecolors="none", zorder=1.0))
    pieces = [p for o in planar if len(o.pieces) > 1 for p in o.pieces]  # a convex obstacle is its own piece
    if pieces:
        edges = PathCollection(
            [_compound_path(pieces)], facecolors="none", edgecolors=COLORS["piece"], linewidths=0.5, zorder=1.1
        )
        ax.add_collection(edges, autolim=False)
        edges.set_label("convex pieces")
    lines = PathCollection([outlines], facecolors="none", edgecolors=OUTLINE_COLOR, linewidths=0.8, zorder=1.2)
    ax.add_collection(lines, autolim=False)
    lines.set_label("obstacles")


def _draw_curves(ax, result: Result) -> None:
    initial = result.problem.initial_curve.control_points
    final = result.curve.control_points
    ax.plot(
        initial[:, 0],
        initial[:, 1],
        "--o",
        color=COLORS["initial"],
        markerfacecolor="none",
        markersize=4,
        linewidth=0.9,
        label="initial control polygon",
    )
    ax.plot(
        final[:, 0],
        final[:, 1],
        "-s",
        color=COLORS["control"],
        markersize=4,
        linewidth=0.9,
        label="final control polygon",
    )
    points = result.curve.evaluate(result.curve.sample_parameters(CURVE_SAMPLES))
    ax.plot(
        points[:, 0],
        points[:, 1],
        color=COLORS["curve"],
        linewidth=2.2,
        label=f"B-spline (order {result.curve.order}, {result.curve.n_control} control points)",
    )


def _draw_clearance(ax, result: Result) -> None:
    if result.clearance_obstacle < 0 or not math.isfinite(result.clearance_parameter):
        return
    point = result.curve.evaluate(result.clearance_parameter)
    obstacle = result.problem.obstacles[result.clearance_obstacle]
    foot = nearest_on_rings(point, [obstacle.outline, *obstacle.holes])
    color = COLORS["clearance"]
    ax.plot([point[0], foot[0]], [point[1], foot[1]], color=color, linewidth=1.2)
    ax.plot(*point, "o", color=color, markersize=6, label="minimum clearance")
    units = "" if result.problem.units == "unitless" else f" {result.problem.units}"
    ax.annotate(
        f"clearance {result.clearance:.4g}{units}\nat u = {result.clearance_parameter:.4g}",
        xy=point,
        xytext=(18, 18),
        textcoords="offset points",
        color=color,
        fontsize=9,
        arrowprops={"arrowstyle": "-", "color": color, "linewidth": 0.8},
    )


def _legend(ax) -> None:
    """The axes' legend, with patch swatches for the band, obstacles and pieces (collections)."""
    from matplotlib.patches import Patch

    swatches = {
        "obstacles": Patch(facecolor=COLORS["obstacle"], edgecolor=OUTLINE_COLOR),
        "convex pieces": Patch(facecolor=COLORS["obstacle"], edgecolor=COLORS["piece"]),
        "tolerance band": Patch(facecolor=COLORS["band"], alpha=BAND_ALPHA, edgecolor="none"),
    }
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(
        [swatches.get(label.split(" t = ")[0], handle) for handle, label in zip(handles, labels)],
        labels,
        loc="best",
        fontsize=8,
        framealpha=0.85,
    )


def render(result: Result | SurfaceResult):
    """The preview as a matplotlib Figure on an Agg canvas (no pyplot, no global state): planar
    results in a 2D plot, 3D curves and surfaces in a 3D view (see the module notes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not is_surface_result(result) and result.curve.dim != result.problem.dim:
        raise ExportError(
            f"the curve has {result.curve.dim} coordinates but the problem is "
            f"{'planar' if result.problem.dim == 2 else 'spatial'}: nothing consistent to draw"
        )
    spatial = is_surface_result(result) or result.curve.dim == 3
    figure = Figure(figsize=SIZE, layout="constrained" if spatial else None)
    FigureCanvasAgg(figure)
    if spatial:
        _render_3d(figure, result)
        return figure
    assert not is_surface_result(result)  # a surface is spatial: from here on a planar curve's Result
    figure.subplots_adjust(**MARGINS)  # fixed: the constrained layout costs a third of a plain plot
    ax = figure.add_subplot()
    _draw_obstacles(ax, result)
    _draw_curves(ax, result)
    _draw_clearance(ax, result)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.grid(True, linewidth=0.3, alpha=0.5)
    units = result.problem.units
    if units != "unitless":
        ax.set_xlabel(f"x [{units}]")
        ax.set_ylabel(f"y [{units}]")
    _legend(ax)
    ax.set_title(title(result), fontsize=10)
    return figure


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
    from trimesh.triangles import closest_point

    triangles = obstacle.outline[obstacle.faces]
    feet = closest_point(triangles, np.repeat(point[None], len(triangles), axis=0))
    return feet[int(np.argmin(np.linalg.norm(feet - point, axis=1)))]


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


def title(result: Result | SurfaceResult) -> str:
    """One line: case, cost, feasibility, seed."""
    source = Path(result.problem.source).name if result.problem.source else "splinesynth result"
    status = "feasible" if result.feasible else "INFEASIBLE"
    return (
        f"{source}: cost {result.cost['total']:.4g}, clearance {result.clearance:.4g} "
        f"({status}, t = {result.problem.cost.tolerance:.4g}), seed {result.seed}"
    )


def write_preview(result: Result, path: Path) -> None:
    """Render and save as PNG (format given explicitly: ``path`` may be a temporary name)."""
    from splinesynth._version import __version__

    figure = render(result)
    figure.savefig(
        path,
        format="png",
        dpi=DPI,
        metadata={"Title": title(result), "Software": f"splinesynth {__version__}"},
        pil_kwargs={"compress_level": PNG_COMPRESSION},
    )
