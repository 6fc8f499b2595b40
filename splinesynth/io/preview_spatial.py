"""The preview of a spatial result (a 3D curve, or a surface) on :mod:`splinesynth.io.raster`'s
canvas: an orthographic view from a fixed camera on the diagonal (elevation ELEVATION, azimuth
AZIMUTH, degrees: looking from +x, -y, +z down at the scene, so a route along x and over its
obstacles shows its height and its sideways swing), equal scale on the three axes. Solid
obstacles (and a surface) are shaded translucent triangles drawn far to near (painter's order);
the control polygons or nets, the curve or the surface's isoparametric lines, and the point of
minimum clearance joined to the nearest point of its obstacle are drawn over them. The scene's
bounding box is drawn thin, with an axis cross in a corner naming x, y and z.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from splinesynth.io.preview_frame import BLACK, PIXELS, Entry, Legend, pt
from splinesynth.io.preview_planar import (
    COLORS,
    CURVE_SAMPLES,
    OUTLINE_COLOR,
    curve_entries,
    dashes,
    nearest_on_rings,
    title,
)
from splinesynth.io.raster import Canvas, rgb
from splinesynth.model.result import is_surface_result

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.result import Result, SurfaceResult

ELEVATION, AZIMUTH = 28.0, -52.0  # degrees: the fixed camera
COLORS_3D = {
    "obstacle": "#8c8c8c",
    "surface": "#4f7cc4",
    "initial": COLORS["initial"],
    "control": COLORS["control"],
    "curve": COLORS["curve"],
    "clearance": COLORS["clearance"],
    "iso": "#1d3f8f",
    "box": "#c8c8c8",
}
OBSTACLE_ALPHA = 0.35
SURFACE_ALPHA = 0.6
SURFACE_GRID = 41  # samples per direction of the drawn surface (the files use io/tessellation's grid)
ISO_STEP = 5  # every 5th grid row and column drawn as an isoparametric line (9 per direction)
LIGHT = np.array([-0.4, -0.5, 0.77])  # towards the light: above, on the viewer's left


class Line(NamedTuple):
    """A polyline of the scene: points (m, 3), colour, width in points (0: markers only), dashed,
    and a marker at each point ("o" circle, "s" square, None), its size in points and whether filled."""

    points: np.ndarray
    color: str
    width: float
    dashed: bool = False
    marker: str | None = None
    marker_size: float = 0.0
    filled: bool = False


def camera() -> np.ndarray:
    """Rows: the screen's right, up, and towards the viewer, in world coordinates."""
    e, a = math.radians(ELEVATION), math.radians(AZIMUTH)
    right = np.array([-math.sin(a), math.cos(a), 0.0])
    up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
    toward = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    return np.stack([right, up, toward])


class View:
    """World points to picture pixels: the camera's projection, scaled to fit ``points`` in ``box``."""

    def __init__(self, points: np.ndarray, box: tuple[float, float, float, float]) -> None:
        self.axes = camera()
        screen = points @ self.axes[:2].T
        lo, hi = screen.min(axis=0), screen.max(axis=0)
        span = np.maximum(hi - lo, 1e-12)
        x0, y0, x1, y1 = box
        self.scale = 0.92 * min((x1 - x0) / span[0], (y1 - y0) / span[1])
        self.centre, self.middle = (lo + hi) / 2, np.array([(x0 + x1) / 2, (y0 + y1) / 2])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        screen = np.asarray(points, dtype=float).reshape(-1, 3) @ self.axes[:2].T
        return self.middle + (screen - self.centre) * self.scale * np.array([1.0, -1.0])

    def depth(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=float) @ self.axes[2]


def solid_triangles(obstacles: Sequence[Obstacle]) -> list[np.ndarray]:
    """The obstacles' triangles (T, 3, 3) each: a solid's faces, a planar one's convex pieces fanned on z = 0."""
    out = []
    for obstacle in obstacles:
        if obstacle.dim == 3 and obstacle.faces is not None:
            out.append(np.asarray(obstacle.outline, dtype=float)[obstacle.faces])
        else:
            for piece in obstacle.pieces:
                flat = np.column_stack([piece[:, :2], np.zeros(len(piece))])
                if len(flat) >= 3:
                    out.append(np.stack([np.repeat(flat[:1], len(flat) - 2, axis=0), flat[1:-1], flat[2:]], axis=1))
    return out


def shaded(triangles: np.ndarray, color: str) -> np.ndarray:
    """Each triangle's colour (T, 3): ``color`` darkened by how far its normal turns from the light."""
    normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(normal, axis=1)
    cosine = np.abs(normal @ (LIGHT / np.linalg.norm(LIGHT))) / np.where(length > 0, length, 1.0)
    return np.clip(np.outer(0.55 + 0.45 * cosine, rgb(color)), 0, 255).astype(np.uint8)


def draw_meshes(canvas: Canvas, view: View, meshes: Sequence[tuple[np.ndarray, str, float, str | None]]) -> None:
    """Triangles (T, 3, 3) of every (triangles, colour, alpha, edge colour) mesh, far to near."""
    if not meshes:
        return
    for triangles, color, alpha, edge in sorted(meshes, key=lambda m: float(view.depth(m[0].mean(axis=(0, 1))))):
        order = np.argsort(view.depth(triangles.mean(axis=1)))
        pixels = view(triangles[order].reshape(-1, 3)).reshape(-1, 3, 2)
        canvas.polygons(
            list(pixels), shaded(triangles[order], color), alpha, None if edge is None else rgb(edge), pt(0.15)
        )


CROSS = 32.0  # points: the axis cross's arms at full length (foreshortened as the camera sees them)


def draw_box(canvas: Canvas, view: View, lo: np.ndarray, hi: np.ndarray, units: str) -> None:
    """The scene's bounding box, thin, and an axis cross in the picture's lower left corner, its
    arms along x, y and z as the camera sees them."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    canvas.strokes([view(corners[[i, j]]) for i, j in edges], rgb(COLORS_3D["box"]), pt(0.6))
    origin = np.array([pt(CROSS + 12), PIXELS[1] - pt(CROSS + 8)])
    for k, name in enumerate("xyz"):
        arm = view.axes[:2, k] * np.array([1.0, -1.0]) * pt(CROSS)
        canvas.strokes([np.stack([origin, origin + arm])], BLACK, pt(0.8))
        label = name if units == "unitless" else f"{name} [{units}]"
        direction = arm / max(float(np.linalg.norm(arm)), 1e-12)
        at = origin + arm + pt(4) * direction
        ha = "left" if direction[0] > 0.3 else ("right" if direction[0] < -0.3 else "center")
        va = "top" if direction[1] > 0.3 else ("bottom" if direction[1] < -0.3 else "center")
        canvas.text(float(at[0]), float(at[1]), label, pt(9), BLACK, ha, va)


def scene_pixels(
    obstacles: Sequence[Obstacle],
    lines: Sequence[Line],
    heading: str,
    units: str,
    entries: list[Entry],
    extra_meshes: Sequence[tuple[np.ndarray, str, float, str | None]] = (),
) -> np.ndarray:
    """The picture of solid ``obstacles``, ``extra_meshes`` ((T, 3, 3) triangles, colour, alpha,
    edge colour) and ``lines`` under ``heading``, with a legend of ``entries``."""
    solids = [(t, COLORS_3D["obstacle"], OBSTACLE_ALPHA, OUTLINE_COLOR) for t in solid_triangles(obstacles)]
    meshes = solids + list(extra_meshes)
    cloud = [m[0].reshape(-1, 3) for m in meshes] + [line.points for line in lines]
    points = np.concatenate(cloud) if cloud else np.zeros((1, 3))
    lo, hi = points.min(axis=0), points.max(axis=0)
    canvas = Canvas(*PIXELS)
    w, h = PIXELS
    view = View(np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]),
                (pt(20), pt(34), w - pt(20), h - pt(14)))  # fmt: skip
    draw_box(canvas, view, lo, hi, units)
    draw_meshes(canvas, view, meshes)
    for line in lines:
        pixels, color, px = view(line.points), rgb(line.color), pt(line.width)
        if px > 0:
            canvas.strokes([pixels], color, px, dash=dashes(px) if line.dashed else None)
        if line.marker:
            canvas.markers(pixels, line.marker, pt(line.marker_size), color if line.filled else None, color, pt(0.8))
    canvas.text(w / 2, pt(6), heading, pt(10), BLACK, "center")
    legend = Legend(entries)
    legend.place(pt(8), pt(30))
    legend.draw(canvas)
    return canvas.pixels()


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


def render_spatial(result: Result | SurfaceResult) -> np.ndarray:
    """The picture of a 3D curve's or a surface's result (see the module notes), (height, width, 3) uint8."""
    problem = result.problem
    lines: list[Line] = []
    meshes: list[tuple[np.ndarray, str, float, str | None]] = []
    entries = [Entry("obstacles", face=rgb(COLORS_3D["obstacle"]), face_alpha=0.6, edge=rgb(OUTLINE_COLOR))]
    entries = entries if problem.obstacles else []
    width = pt(0.9)
    if is_surface_result(result):
        from splinesynth.io.tessellation import control_net_lines, surface_mesh

        s = result.surface
        vertices, faces = surface_mesh(s, (SURFACE_GRID, SURFACE_GRID))
        meshes.append((vertices[faces], COLORS_3D["surface"], SURFACE_ALPHA, None))
        grid = vertices.reshape(SURFACE_GRID, SURFACE_GRID, 3)
        iso = (*grid[::ISO_STEP], *grid[:, ::ISO_STEP].transpose(1, 0, 2))  # isoparametric lines show the shape
        lines += [Line(line, COLORS_3D["iso"], 0.5) for line in iso]
        for net, key, dashed in (
            (result.initial_surface.control_points, "initial", True),
            (s.control_points, "control", False),
        ):
            lines += [Line(line, COLORS_3D[key], 0.8, dashed, "o", 2.5) for line in control_net_lines(net)]
        label = f"B-spline surface (order {s.order_u}x{s.order_v}, {s.n_control_u}x{s.n_control_v} net)"
        entries += [Entry(label, face=rgb(COLORS_3D["surface"])),
                    Entry("initial control net", rgb(COLORS_3D["initial"]), width, dash=dashes(width), marker="o", marker_size=pt(2.5)),
                    Entry("final control net", rgb(COLORS_3D["control"]), width, marker="o", marker_size=pt(2.5))]  # fmt: skip
        u, v = result.clearance_point
        where = s.evaluate(u, v) if math.isfinite(u) and math.isfinite(v) else None
    else:
        curve = result.curve
        lines.append(Line(problem.initial_curve.control_points, COLORS_3D["initial"], 0.9, True, "o", 4))
        lines.append(Line(curve.control_points, COLORS_3D["control"], 0.9, False, "s", 4, True))
        lines.append(Line(curve.evaluate(curve.sample_parameters(CURVE_SAMPLES)), COLORS_3D["curve"], 2.2))
        entries += curve_entries(curve, COLORS_3D)
        u = result.clearance_parameter
        where = curve.evaluate(u) if math.isfinite(u) else None
    if where is not None and result.clearance_obstacle >= 0:
        where = np.asarray(where, dtype=float)
        foot = _nearest_on_mesh(where, problem.obstacles[result.clearance_obstacle])
        lines.append(Line(np.stack([where, foot]), COLORS_3D["clearance"], 1.2))
        lines.append(Line(where[None], COLORS_3D["clearance"], 0.0, marker="o", marker_size=6, filled=True))
        units = "" if problem.units == "unitless" else f" {problem.units}"
        red = rgb(COLORS_3D["clearance"])
        entries.append(
            Entry(
                f"minimum clearance {result.clearance:.4g}{units}", red, marker="o", marker_size=pt(6), marker_face=red
            )
        )
    return scene_pixels(problem.obstacles, lines, title(result), problem.units, entries, meshes)
