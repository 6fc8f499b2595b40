"""The planar preview (matplotlib, Agg canvas, imported only when drawing), in two steps so the
slow part can be done before the result exists: :class:`PlanarSketch` draws the static layer from
the problem alone (band, obstacles, convex pieces, initial control polygon, axes, ticks, legend)
and keeps its pixels; :meth:`PlanarSketch.add_result` adds the result (its curve and final control
polygon, the other route classes' curves faded, the minimum-clearance mark, the title) and
:meth:`PlanarSketch.draw` paints only those over the kept pixels. Whenever the result would change
the static layer (the limits, the legend's place or entries), the whole figure is drawn again:
the picture is the same either way, only the time differs.

The band is the set of points within distance t of an obstacle: the Minkowski sum of the
obstacle with a disk of radius t, which is the union over its convex pieces of each piece's
rounded offset. All those rings run counter-clockwise and are drawn as one path, so matplotlib's
nonzero fill paints their union once, with even transparency where they overlap.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.io.runlog.band import closed_rings, offset_rings

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.problem import Problem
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
ALTERNATIVE_COLORS = ("#9b5de5", "#e76f51", "#00a6a6", "#c9184a", "#6a994e")  # other route classes, faded
ALTERNATIVE_ALPHA = 0.55
ALTERNATIVE_WIDTH = 1.3
RESULT_Z = 2.1  # the result above the other classes (2.0), these above the initial polygon (1.95)
OUTLINE_COLOR = "#404040"
BAND_ALPHA = 0.35
ARC_STEP = math.radians(2.0)  # chord of a band corner arc: at most 1.5e-4 t inside the true band
PIXEL_SAGITTA = 0.1  # pixels: how far a drawn band arc may stray from the true one
CURVE_SAMPLES = 1000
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


def title(result: Result | SurfaceResult) -> str:
    """One line: case, cost, feasibility, seed."""
    source = Path(result.problem.source).name if result.problem.source else "splinesynth result"
    status = "feasible" if result.feasible else "INFEASIBLE"
    return (
        f"{source}: cost {result.cost['total']:.4g}, clearance {result.clearance:.4g} "
        f"({status}, t = {result.problem.cost.tolerance:.4g}), seed {result.seed}"
    )


def static_key(problem: Problem, order: int, n_control: int) -> bytes:
    """A digest of everything the static layer shows: obstacles, tolerance, units, the initial
    control polygon and the curve's order and control-point count (its legend entry)."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(repr((float(problem.cost.tolerance), problem.units, order, n_control)).encode())
    digest.update(np.ascontiguousarray(problem.initial_curve.control_points, dtype=float).tobytes())
    for obstacle in problem.obstacles:
        for ring in (obstacle.outline, *obstacle.holes, b"|", *obstacle.pieces, b"/"):
            digest.update(ring if isinstance(ring, bytes) else np.ascontiguousarray(ring, dtype=float).tobytes())
    return digest.digest()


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


def _draw_obstacles(ax, problem: Problem) -> None:
    """Band, obstacle fills, convex pieces and outlines: one collection of one compound path each,
    whatever the number of obstacles (a patch or line per piece costs seconds on a sheet of a
    thousand)."""
    from matplotlib.collections import PathCollection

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


def _legend(ax):
    """The axes' legend, with patch swatches for the band, obstacles and pieces (collections)."""
    from matplotlib.patches import Patch

    swatches = {
        "obstacles": Patch(facecolor=COLORS["obstacle"], edgecolor=OUTLINE_COLOR),
        "convex pieces": Patch(facecolor=COLORS["obstacle"], edgecolor=COLORS["piece"]),
        "tolerance band": Patch(facecolor=COLORS["band"], alpha=BAND_ALPHA, edgecolor="none"),
    }
    handles, labels = ax.get_legend_handles_labels()
    return ax.legend(
        [swatches.get(label.split(" t = ")[0], handle) for handle, label in zip(handles, labels)],
        labels,
        loc="best",
        fontsize=8,
        framealpha=0.85,
    )


def _stacked_legend(ax, main, handles: list, labels: list[str]):
    """A small legend for the other route classes, set against the main legend on the side of the
    axes where that one landed (below it when it is in the upper half, else above it)."""
    from matplotlib.legend import Legend
    from matplotlib.transforms import IdentityTransform

    class StackedLegend(Legend):
        def draw(self, renderer) -> None:
            box, axes = main.get_frame().get_window_extent(renderer), ax.bbox
            right, upper = box.x0 + box.x1 > axes.x0 + axes.x1, box.y0 + box.y1 > axes.y0 + axes.y1
            self.set_bbox_to_anchor(
                (box.x1 if right else box.x0, box.y0 if upper else box.y1), transform=IdentityTransform()
            )
            self.set_loc(
                ("upper right" if right else "upper left") if upper else ("lower right" if right else "lower left")
            )
            super().draw(renderer)

    legend = StackedLegend(ax, handles, labels, fontsize=7, framealpha=0.85, title="other routes", title_fontsize=7)
    legend.set_zorder(5.01)  # after the main legend, whose place it reads
    ax.add_artist(legend)
    return legend


KEEP_IN_SOURCE = ": keep-in "  # in the source of the frame obstacle a keep-in layer becomes (io/dxf/material.py)
ZOOM_MARGIN = 0.04  # the view around the keep-in region: this share of its size on every side


def _zoom_to_keep_in(ax: Any, problem: Problem) -> None:
    """With a keep-in layer, view the region inside it (and whatever else is drawn), not its frame:
    the frame lies well outside everything and would leave the drawing a small patch in the middle."""
    frames = [o for o in problem.obstacles if KEEP_IN_SOURCE in o.source and o.holes]
    if not frames:
        return
    extent = [o.bounds for o in problem.obstacles if all(o is not f for f in frames)]
    extent += [np.array([h.min(axis=0), h.max(axis=0)]) for o in frames for h in o.holes]
    polygon = problem.initial_curve.control_points
    extent.append(np.array([polygon.min(axis=0), polygon.max(axis=0)]))
    lo = np.min([e[0][:2] for e in extent], axis=0)
    hi = np.max([e[1][:2] for e in extent], axis=0)
    pad = ZOOM_MARGIN * float(max(hi - lo)) + 1e-300
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)


class PlanarSketch:
    """The preview of a planar problem's result: build it from the problem, optionally
    :meth:`draw_static` ahead of the result, then :meth:`add_result` and :meth:`draw`."""

    def __init__(self, problem: Problem, order: int, n_control: int) -> None:
        from splinesynth.io.preview_canvas import planar_figure

        self.problem, self.key, self.shape = problem, static_key(problem, order, n_control), (order, n_control)
        # fixed margins: the constrained layout costs a third of a plain plot
        self.figure, self.ax = planar_figure(SIZE, DPI, MARGINS)
        self.canvas = self.figure.canvas
        ax = self.ax
        _draw_obstacles(ax, problem)
        initial = problem.initial_curve.control_points
        style: dict[str, Any] = {"color": COLORS["initial"], "markerfacecolor": "none", "markersize": 4}
        ax.plot(
            initial[:, 0], initial[:, 1], "--o", linewidth=0.9, label="initial control polygon", zorder=1.95, **style
        )
        (self.final,) = ax.plot([], [], "-s", color=COLORS["control"], markersize=4, linewidth=0.9, zorder=RESULT_Z)
        self.final.set_label("final control polygon")
        (self.curve,) = ax.plot([], [], color=COLORS["curve"], linewidth=2.2, zorder=RESULT_Z)
        self.curve.set_label(f"B-spline (order {order}, {n_control} control points)")
        (self.gap,) = ax.plot([], [], color=COLORS["clearance"], linewidth=1.2, zorder=RESULT_Z)
        (self.mark,) = ax.plot([], [], "o", color=COLORS["clearance"], markersize=6, zorder=RESULT_Z)
        self.marked = bool(problem.obstacles)  # the legend's guess: a clearance mark wherever there are obstacles
        if self.marked:
            self.mark.set_label("minimum clearance")
        ax.set_aspect("equal", adjustable="datalim")
        ax.autoscale_view()
        _zoom_to_keep_in(ax, problem)
        self.limits = ax.dataLim.frozen()
        ax.grid(True, linewidth=0.3, alpha=0.5)
        if problem.units != "unitless":
            ax.set_xlabel(f"x [{problem.units}]")
            ax.set_ylabel(f"y [{problem.units}]")
        self.legend = _legend(ax)
        self.dynamic: list = []  # the artists add_result drew, in their drawing order
        self.background = None

    def draw_static(self) -> None:
        """Draw the static layer now and keep its pixels (and where its legend landed)."""
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.figure.bbox)
        self.legend_box = self.legend.get_frame().get_window_extent(self.canvas.get_renderer())

    def fits(self, result: Result) -> bool:
        """Whether ``result`` belongs to this sketch's problem (the static layer shows it right)."""
        if result.problem is self.problem:  # the problem drawn (not a copy): only the legend's curve entry can differ
            return (result.curve.order, result.curve.n_control) == self.shape
        return static_key(result.problem, result.curve.order, result.curve.n_control) == self.key

    def add_result(self, result: Result) -> None:
        """The result's curve and final control polygon, the other classes' curves (faded, in a
        small legend with route and cost), the minimum-clearance mark and the title."""
        ax = self.ax
        final = result.curve.control_points
        self.final.set_data(final[:, 0], final[:, 1])
        points = result.curve.evaluate(result.curve.sample_parameters(CURVE_SAMPLES))
        self.curve.set_data(points[:, 0], points[:, 1])
        self.dynamic = [*self._draw_alternatives(result), self.final, self.curve]
        annotation = self._draw_clearance(result)
        if annotation is not None:
            self.dynamic += [self.gap, self.mark, annotation]
        for line in self.dynamic:
            if hasattr(line, "get_xydata") and len(line.get_xydata()):
                ax.update_datalim(line.get_xydata())
        if (annotation is not None) != self.marked:  # the guess was wrong: the legend is drawn again
            self.mark.set_label("minimum clearance" if annotation is not None else "_nolegend_")
            self.marked, self.background = annotation is not None, None
            self.legend = _legend(ax)
        others = [line for line in self.dynamic if line.get_label().startswith("route: ")]
        if others:
            labels = [line.get_label().removeprefix("route: ") for line in others]
            self.dynamic.append(_stacked_legend(ax, self.legend, others, labels))
        ax.set_title(title(result), fontsize=10)
        self.dynamic.append(ax.title)

    def _draw_alternatives(self, result: Result) -> list:
        """The best curve of each other route class, thin and faded under the result."""
        lines = []
        for k, other in enumerate(a for a in result.alternatives if not _same_curve(a.curve, result.curve)):
            points = other.curve.evaluate(other.curve.sample_parameters(CURVE_SAMPLES))
            cost = f"cost {other.cost['total']:.4g}{'' if other.feasible else ', infeasible'}"
            (line,) = self.ax.plot(
                points[:, 0],
                points[:, 1],
                color=ALTERNATIVE_COLORS[k % len(ALTERNATIVE_COLORS)],
                alpha=ALTERNATIVE_ALPHA,
                linewidth=ALTERNATIVE_WIDTH,
                zorder=2.0,
                label=f"route: {other.route}: {cost}",
            )
            lines.append(line)
        return lines

    def _draw_clearance(self, result: Result):
        """The point of minimum clearance joined to its obstacle, with the value; None without one."""
        if result.clearance_obstacle < 0 or not math.isfinite(result.clearance_parameter):
            return None
        point = result.curve.evaluate(result.clearance_parameter)
        obstacle = result.problem.obstacles[result.clearance_obstacle]
        foot = nearest_on_rings(point, [obstacle.outline, *obstacle.holes])
        self.gap.set_data([point[0], foot[0]], [point[1], foot[1]])
        self.mark.set_data([point[0]], [point[1]])
        units = "" if result.problem.units == "unitless" else f" {result.problem.units}"
        color = COLORS["clearance"]
        return self.ax.annotate(
            f"clearance {result.clearance:.4g}{units}\nat u = {result.clearance_parameter:.4g}",
            xy=(float(point[0]), float(point[1])),
            xytext=(18, 18),
            textcoords="offset points",
            color=color,
            fontsize=9,
            # a leader to the text's lower-left corner, not clipped at its box (that clipping costs 40 ms a draw)
            arrowprops={"arrowstyle": "-", "color": color, "linewidth": 0.8, "patchA": None, "relpos": (0.0, 0.0)},
        )

    def draw(self) -> None:
        """Paint the figure: the result over the kept static layer when nothing static changes,
        else the whole figure."""
        canvas = self.canvas
        if not self.keeps_background():
            self.ax.autoscale_view()
            canvas.draw()
            return
        canvas.restore_region(self.background)
        for artist in sorted(self.dynamic, key=lambda a: a.get_zorder()):  # stable: the order they were added
            self.figure.draw_artist(artist)

    def keeps_background(self) -> bool:
        """The static pixels can stay: they exist, the result stays inside their limits, and no
        line, marker or text of the result comes near the legend (which is drawn above them)."""
        if self.background is None or not self.ax.dataLim.frozen().get_points().tolist() == (
            self.limits.get_points().tolist()
        ):
            return False
        renderer = self.canvas.get_renderer()
        pixels = DPI / 72.0
        for artist in self.dynamic:
            if artist is self.ax.title or artist.get_zorder() >= self.legend.get_zorder():
                continue  # above the title line, or drawn above the legend anyway
            if hasattr(artist, "get_xydata"):
                pad = (artist.get_linewidth() + artist.get_markersize()) * pixels / 2 + 2.0
                box = self.legend_box.padded(pad)
                path = artist.get_transform().transform_path(artist.get_path())
                if box.count_contains(path.vertices) or path.intersects_bbox(box, filled=False):
                    return False
            elif artist.get_tightbbox(renderer).overlaps(self.legend_box.padded(2.0)):
                return False
        return True


def _same_curve(a, b) -> bool:
    return (
        a.order == b.order and np.array_equal(a.control_points, b.control_points) and np.array_equal(a.knots, b.knots)
    )
