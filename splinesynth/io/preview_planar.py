"""The planar preview, drawn on :mod:`splinesynth.io.raster`'s canvas in two steps so the slow part
can be done before the result exists: :class:`PlanarSketch` draws the static layer from the
problem alone (band, obstacles, convex pieces, grid, initial control polygon) and keeps its
pixels; :meth:`PlanarSketch.add_result` takes the result (its curve and final control polygon,
the other route classes' curves faded, the minimum-clearance mark, the title) and
:meth:`PlanarSketch.draw` paints it over those pixels, then the frame and the legends. When the
result widens the limits, the static layer is drawn again at the new ones: the picture is the
same either way, only the time differs.

The band is the set of points within distance t of an obstacle: the Minkowski sum of the
obstacle with a disk of radius t, which is the union over its convex pieces of each piece's
rounded offset, filled as one union (even transparency where the offsets overlap).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from splinesynth.io.preview_frame import (
    DPI,
    PIXELS,
    PLACES,
    SIZE,
    Entry,
    Hiding,
    Legend,
    PlotBox,
    best_place,
    corner,
    pt,
)
from splinesynth.io.raster import Canvas, blend, rgb, text_size
from splinesynth.io.runlog.band import offset_rings

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.problem import Problem
    from splinesynth.model.result import Result, SurfaceResult

__all__ = ["DPI", "SIZE", "PlanarSketch"]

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
ALTERNATIVE_WIDTH = 1.3  # points
OUTLINE_COLOR = "#404040"
BAND_ALPHA = 0.35
ARC_STEP = math.radians(2.0)  # chord of a band corner arc: at most 1.5e-4 t inside the true band
PIXEL_SAGITTA = 0.1  # pixels: how far a drawn band arc may stray from the true one
CURVE_SAMPLES = 1000
CURVE_WEIGHT, POLYGON_WEIGHT, ALTERNATIVE_WEIGHT = 20.0, 8.0, 5.0  # what a legend over a point of each costs
DASH = (3.7, 1.6)  # a dashed line's dash and gap, in line widths


def dashes(width: float) -> tuple[float, float]:
    """The dash and gap, in pixels, of a dashed line ``width`` pixels wide."""
    return DASH[0] * width, DASH[1] * width


def curve_entries(curve, colors: dict[str, str]) -> list[Entry]:
    """The legend entries of the initial and final control polygons and of the curve (``colors``:
    their "initial", "control" and "curve" colours), as every preview draws them."""
    width, control = pt(0.9), rgb(colors["control"])
    return [
        Entry(
            "initial control polygon", rgb(colors["initial"]), width, dash=dashes(width), marker="o", marker_size=pt(4)
        ),
        Entry("final control polygon", control, width, marker="s", marker_size=pt(4), marker_face=control),
        Entry(f"B-spline (order {curve.order}, {curve.n_control} control points)", rgb(colors["curve"]), pt(2.2)),
    ]


def offset_ring(piece: np.ndarray, distance: float) -> np.ndarray:
    """The boundary of ``piece ⊕ disk(distance)`` for a convex counter-clockwise piece (m, 2):
    edges pushed out along their normals, joined by arcs around the vertices (CCW)."""
    return offset_rings([piece], distance, ARC_STEP)[0]


def band_rings(obstacles: Sequence[Obstacle], distance: float, arc_step: float = ARC_STEP) -> list[np.ndarray]:
    """The tolerance band as rings whose union is every point within ``distance`` of an obstacle
    (one per convex piece, all pieces offset at once)."""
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


KEEP_IN_SOURCE = ": keep-in "  # in the source of the frame obstacle a keep-in layer becomes (io/dxf/material.py)
ZOOM_MARGIN = 0.04  # the view around the keep-in region: this share of its size on every side


def _keep_in_view(problem: Problem) -> tuple[np.ndarray, np.ndarray] | None:
    """With a keep-in layer, the region inside it (and whatever else is drawn), not its frame: the
    frame lies well outside everything and would leave the drawing a small patch in the middle."""
    frames = [o for o in problem.obstacles if KEEP_IN_SOURCE in o.source and o.holes]
    if not frames:
        return None
    extent = [o.bounds for o in problem.obstacles if all(o is not f for f in frames)]
    extent += [np.array([h.min(axis=0), h.max(axis=0)]) for o in frames for h in o.holes]
    polygon = problem.initial_curve.control_points
    extent.append(np.array([polygon.min(axis=0), polygon.max(axis=0)]))
    lo = np.min([e[0][:2] for e in extent], axis=0)
    hi = np.max([e[1][:2] for e in extent], axis=0)
    return lo, hi


def _bounds(points: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    cloud = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in points])
    return cloud.min(axis=0), cloud.max(axis=0)


class PlanarSketch:
    """The preview of a planar problem's result: build it from the problem, optionally
    :meth:`draw_static` ahead of the result, then :meth:`add_result` and :meth:`draw`."""

    def __init__(self, problem: Problem, order: int, n_control: int) -> None:
        self.problem, self.key, self.shape = problem, static_key(problem, order, n_control), (order, n_control)
        self.planar = [o for o in problem.obstacles if o.dim == 2]
        self.tolerance = float(problem.cost.tolerance)
        self.initial = np.asarray(problem.initial_curve.control_points, dtype=float)[:, :2]
        lo, hi = _bounds([self.initial])
        if self.planar:  # the obstacles and their band
            olo, ohi = _bounds([o.outline[:, :2] for o in self.planar])
            lo, hi = np.minimum(lo, olo - max(self.tolerance, 0.0)), np.maximum(hi, ohi + max(self.tolerance, 0.0))
        self.static_bounds = lo, hi
        self.zoom = _keep_in_view(problem)
        extent = float(np.max(hi - lo)) if self.planar else 0.0
        self.rings = band_rings(problem.obstacles, self.tolerance, drawn_arc_step(max(extent, 1e-300), self.tolerance))
        self.pieces = [
            p for o in self.planar if len(o.pieces) > 1 for p in o.pieces
        ]  # a convex obstacle is its own piece
        self.background: Canvas | None = None
        self.background_frame: PlotBox | None = None
        self.result: Result | None = None
        self.legends: list[Legend] = []  # drawn by draw(): the main one, then the other routes' one
        self.clearance_box: tuple[float, float, float, float] | None = None  # where draw() put the clearance's value

    def _frame(self, lo: np.ndarray, hi: np.ndarray) -> PlotBox:
        if self.zoom is not None:
            return PlotBox.around(*self.zoom, ZOOM_MARGIN)
        return PlotBox.around(lo, hi)

    def _draw_static(self, frame: PlotBox) -> Canvas:
        canvas = Canvas(*PIXELS)
        if self.rings:  # the first layer, on white paper: its colour blended over white, drawn opaque
            canvas.fill([(r, []) for r in frame.rings_to_pixels(self.rings)], blend(rgb(COLORS["band"]), BAND_ALPHA))
        if self.planar:
            outlines = iter(frame.rings_to_pixels([ring for o in self.planar for ring in (o.outline, *o.holes)]))
            shapes = [(next(outlines), [next(outlines) for _ in o.holes]) for o in self.planar]
            canvas.fill(shapes, rgb(COLORS["obstacle"]))
            if self.pieces:
                canvas.strokes(frame.rings_to_pixels(self.pieces), rgb(COLORS["piece"]), pt(0.5), closed=True)
            rings = [ring for outer, holes in shapes for ring in (outer, *holes)]
            canvas.strokes(rings, rgb(OUTLINE_COLOR), pt(0.8), closed=True)
        frame.draw_grid(canvas)
        initial = frame.to_pixels(self.initial)
        canvas.strokes([initial], rgb(COLORS["initial"]), pt(0.9), dash=dashes(pt(0.9)))
        canvas.markers(initial, "o", pt(4), None, rgb(COLORS["initial"]), pt(1.0))
        return canvas

    def draw_static(self) -> None:
        """Draw the static layer now, at the limits of the problem's own geometry, and keep its pixels."""
        self.background_frame = self._frame(*self.static_bounds)
        self.background = self._draw_static(self.background_frame)

    def fits(self, result: Result) -> bool:
        """Whether ``result`` belongs to this sketch's problem (the static layer shows it right)."""
        if result.problem is self.problem:  # the problem drawn (not a copy): only the legend's curve entry can differ
            return (result.curve.order, result.curve.n_control) == self.shape
        return static_key(result.problem, result.curve.order, result.curve.n_control) == self.key

    def add_result(self, result: Result) -> None:
        """Take the result to draw: its curves, polygon and clearance mark set the limits."""
        self.result = result
        curve = result.curve
        basis = curve.basis_matrix(curve.sample_parameters(CURVE_SAMPLES))
        self.points = (basis @ curve.control_points)[:, :2]  # what curve.evaluate computes
        self.final = np.asarray(curve.control_points, dtype=float)[:, :2]
        self.others = [a for a in result.alternatives if not _same_curve(a.curve, curve)]
        self.other_points = [_samples(a.curve, curve, basis) for a in self.others]
        self.gap = None
        if result.clearance_obstacle >= 0 and math.isfinite(result.clearance_parameter):
            point = curve.evaluate(result.clearance_parameter)[:2]
            obstacle = result.problem.obstacles[result.clearance_obstacle]
            self.gap = np.stack([point, nearest_on_rings(point, [obstacle.outline, *obstacle.holes])])
        lo, hi = _bounds([self.points, self.final, *self.other_points, *([self.gap] if self.gap is not None else [])])
        self.frame = self._frame(np.minimum(lo, self.static_bounds[0]), np.maximum(hi, self.static_bounds[1]))

    def keeps_background(self) -> bool:
        """The static pixels drawn ahead can stay: they exist and the result keeps their limits."""
        return (
            self.background is not None
            and self.background_frame is not None
            and (self.background_frame.limits == self.frame.limits)
        )

    def draw(self) -> np.ndarray:
        """The picture, (height, width, 3) uint8: the result over the static layer (the one kept
        when it fits), then the frame, the legends and the clearance's value."""
        assert self.result is not None, "add_result first"
        result, frame = self.result, self.frame
        if self.keeps_background() and self.background is not None:
            canvas, self.background = self.background, None  # drawn on: the layer ahead serves one picture
        else:
            canvas = self._draw_static(frame)
        for k, points in enumerate(self.other_points):
            color = rgb(ALTERNATIVE_COLORS[k % len(ALTERNATIVE_COLORS)])
            canvas.strokes([frame.to_pixels(points)], color, pt(ALTERNATIVE_WIDTH), ALTERNATIVE_ALPHA)
        final = frame.to_pixels(self.final)
        canvas.strokes([final], rgb(COLORS["control"]), pt(0.9))
        canvas.markers(final, "s", pt(4), rgb(COLORS["control"]), rgb(COLORS["control"]), pt(1.0))
        curve = frame.to_pixels(self.points)
        canvas.strokes([curve], rgb(COLORS["curve"]), pt(2.2))
        red = rgb(COLORS["clearance"])
        gap = None if self.gap is None else frame.to_pixels(self.gap)
        if gap is not None:
            canvas.strokes([gap], red, pt(1.2))
            canvas.markers(gap[:1], "o", pt(6), red, red, pt(1.0))
        units = self.problem.units
        labels = ("", "") if units == "unitless" else (f"x [{units}]", f"y [{units}]")
        frame.draw_frame(canvas, *labels, title(result))
        drawn = [(curve, CURVE_WEIGHT), (final, POLYGON_WEIGHT), (frame.to_pixels(self.initial), POLYGON_WEIGHT)]
        drawn += [(frame.to_pixels(p), ALTERNATIVE_WEIGHT) for p in self.other_points]
        hiding = Hiding(drawn, canvas)
        label = None if gap is None else self._clearance_label(canvas, gap[0], result, hiding)
        self._draw_legends(canvas, hiding, [label[1]] if label else [])
        if label is not None:
            label[0]()
        return canvas.pixels()

    def _entries(self) -> list[Entry]:
        """The main legend's entries: what the static layer shows, the result's curve and its mark."""
        assert self.result is not None, "add_result first"
        entries = []
        if self.rings:
            entries.append(Entry(f"tolerance band t = {self.problem.cost.tolerance:.4g}", face=rgb(COLORS["band"]),
                                 face_alpha=BAND_ALPHA))  # fmt: skip
        if self.pieces:
            entries.append(Entry("convex pieces", face=rgb(COLORS["obstacle"]), edge=rgb(COLORS["piece"])))
        if self.planar:
            entries.append(Entry("obstacles", face=rgb(COLORS["obstacle"]), edge=rgb(OUTLINE_COLOR)))
        entries += curve_entries(self.result.curve, COLORS)
        if self.gap is not None:
            red = rgb(COLORS["clearance"])
            entries.append(Entry("minimum clearance", red, 0.0, marker="o", marker_size=pt(6), marker_face=red))
        return entries

    def _draw_legends(self, canvas: Canvas, hiding: Hiding, boxes: list) -> None:
        """The main legend and, stacked against it, the other routes' small one, together where
        they hide least (the small one below the main one in the upper half, above it in the lower)."""
        legend = Legend(self._entries())
        self.legends = [legend]
        if self.others:
            entries = [
                Entry(f"{a.route}: cost {a.cost['total']:.4g}{'' if a.feasible else ', infeasible'}",
                      rgb(ALTERNATIVE_COLORS[k % len(ALTERNATIVE_COLORS)]), pt(ALTERNATIVE_WIDTH), ALTERNATIVE_ALPHA)
                for k, a in enumerate(self.others)
            ]  # fmt: skip
            self.legends.append(Legend(entries, font=pt(7), title="other routes", title_font=pt(7)))
        sizes = [item.size() for item in self.legends]
        size = (max(w for w, _ in sizes), sum(h for _, h in sizes))
        box, pad = self.frame.box, 0.5 * legend.font
        where = best_place(size, pad, box, hiding, boxes)
        x, y = corner(box, size, where, pad)
        vertical, horizontal = PLACES[where]
        for item in self.legends if vertical != "lower" else self.legends[::-1]:
            w, h = item.size()
            item.place({"left": x, "center": x + (size[0] - w) / 2, "right": x + size[0] - w}[horizontal], y)
            y += h
        for item in self.legends:
            item.draw(canvas)

    def _clearance_label(self, canvas: Canvas, point: np.ndarray, result: Result, hiding: Hiding):
        """The minimum clearance's value by its mark, with a leader to the text's nearest corner:
        up and right of the mark, or up-left, down-right or down-left, whichever of those inside
        the plot box hides least of the curves and the obstacles (on ties, that order); when none
        fits, the one turned left or down from up-right where the text would leave the box. A
        function that draws it, and the box it covers."""
        units = "" if result.problem.units == "unitless" else f" {result.problem.units}"
        text = f"clearance {result.clearance:.4g}{units}\nat u = {result.clearance_parameter:.4g}"
        red = rgb(COLORS["clearance"])
        size = pt(9)
        w, h = text_size(text, size)
        bx0, by0, bx1, by1 = self.frame.box

        def placed(right: bool, up: bool) -> tuple[np.ndarray, tuple[float, float, float, float]]:
            corner_xy = point + np.array([pt(18) if right else -pt(18), -pt(18) if up else pt(18)])
            x0 = float(corner_xy[0]) if right else float(corner_xy[0]) - w
            y0 = float(corner_xy[1]) - h if up else float(corner_xy[1])
            return corner_xy, (x0, y0, x0 + w, y0 + h)

        def fits(box: tuple[float, float, float, float]) -> bool:
            return bx0 <= box[0] and box[2] <= bx1 and by0 <= box[1] and box[3] <= by1

        sides = [(True, True), (False, True), (True, False), (False, False)]  # (right, up), in order of preference
        boxes = {side: placed(*side)[1] for side in sides}
        fitting = [side for side in sides if fits(boxes[side])]
        if fitting:
            right, up = fitting[int(np.argmin(hiding.of([boxes[side] for side in fitting])))]  # the first of the least
        else:
            right = point[0] + pt(18) + w <= bx1 or point[0] - pt(18) - w < bx0
            up = point[1] - pt(18) - h >= by0 or point[1] + pt(18) + h > by1
        corner_xy, box = placed(right, up)
        self.clearance_box = box

        def draw() -> None:
            canvas.strokes([np.stack([point, corner_xy])], red, pt(0.8))
            canvas.text(float(corner_xy[0]), float(corner_xy[1]), text, size, red, "left" if right else "right",
                        "bottom" if up else "top")  # fmt: skip

        return draw, box


def _samples(curve, like, basis: np.ndarray) -> np.ndarray:
    """CURVE_SAMPLES points (m, 2) of ``curve``: from ``basis``, the samples' basis of the curve
    ``like``, when the two share order and knots (the other routes mostly do), else evaluated."""
    if curve.order == like.order and np.array_equal(curve.knots, like.knots):
        return (basis @ curve.control_points)[:, :2]
    return curve.evaluate(curve.sample_parameters(CURVE_SAMPLES))[:, :2]


def _same_curve(a, b) -> bool:
    return (
        a.order == b.order and np.array_equal(a.control_points, b.control_points) and np.array_equal(a.knots, b.knots)
    )
