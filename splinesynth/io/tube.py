"""The swept tube of a curve result (``[cost] tube_diameter`` D: the curve is a cable's, hose's or
duct's centreline): a closed triangle mesh written as binary STL or OBJ, and its common volume with
the obstacles (manifold3d), which is 0 when the tube is clear of them.

The mesh is conservative: the section is a regular polygon of SEGMENTS = 32 sides whose inscribed
radius is r = D/2 plus the largest distance between the curve and the polyline of the section
centres (measured at 3 points per step), so the polygon holds the disc of radius r about the curve;
its circumradius is about (1 + MAX_SAGITTA) / cos(pi/32) = 1.0069 r and its area exceeds the disc's
by 0.32 % (times that inflation squared, about 0.4 % more). Sections are placed where the curve turns: the
steps are halved until the tangent turns by at most MAX_TURN_DEGREES = 3 and the curve leaves the
step's chord by at most MAX_SAGITTA = 0.2 % of r. The sections follow rotation-minimizing frames
(double reflection, Wang, Juettler, Zheng, Liu, ACM TOG 27(1), 2008), so the tube does not twist;
at a corner of the curve (an interior knot of multiplicity order - 1) the section is the mitre of
the two straight tubes that meet there. The ends are flat caps (triangle fans around the ends).
A planar (2D) curve's tube lies in the plane z = 0, its frames' first axis along +z.

:func:`check_tube` builds a result's mesh and measures its common volume once (remembered per
result while it lives): the CLI's summary and the STL/OBJ writers share that one measurement.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.errors import ExportError
from splinesynth.io.tessellation import STL_RECORD, facet_normals
from splinesynth.model.summary import volume_suffix

if TYPE_CHECKING:
    from splinesynth.geometry.bspline import BSplineCurve
    from splinesynth.model.result import Result

SEGMENTS = 32
MAX_TURN_DEGREES = 3.0
MAX_SAGITTA = 0.002  # share of the tube's radius
MAX_RINGS = 20_000
MAX_ROUNDS = 40
HOW_TO_SET = "set [cost] tube_diameter, e.g. --set cost.tube_diameter=6mm or tube_diameter = 6 in the sidecar"


def settings_give_a_tube(settings: dict[str, Any]) -> bool:
    """Whether merged settings make a .stl/.obj: a curve's ``[cost] tube_diameter`` (its swept
    tube) or a ``[surface]`` (a patch's tessellation)."""
    return "surface" in settings or settings.get("cost", {}).get("tube_diameter") is not None


@dataclass(frozen=True)
class TubeMesh:
    """A closed, outward-wound triangle mesh of a tube: vertices (V, 3) float (the rings of
    ``segments`` vertices, then the two cap centres), faces (F, 3) int64; centreline (R, 3): the
    section centres (points of the curve); radius D/2; inscribed_radius: the section polygon's
    (>= radius); notes: what the user should know (a bend tighter than the tube)."""

    vertices: np.ndarray
    faces: np.ndarray
    centreline: np.ndarray
    radius: float
    inscribed_radius: float
    segments: int
    notes: tuple[str, ...] = ()

    @property
    def section_area(self) -> float:
        """The section polygon's area: m r_in^2 tan(pi/m), >= pi radius^2."""
        return self.segments * self.inscribed_radius**2 * math.tan(math.pi / self.segments)

    @property
    def excess(self) -> float:
        """How far the mesh reaches beyond the tube of radius D/2 at most: its polygon's
        circumradius minus D/2 (about 0.7 % of D/2)."""
        return self.inscribed_radius / math.cos(math.pi / self.segments) - self.radius

    @property
    def length(self) -> float:
        """The length of the centreline polyline (the sections' centres)."""
        return float(np.linalg.norm(np.diff(self.centreline, axis=0), axis=1).sum())


def tube_diameter_of(result: Any, what: str = "STL") -> float:
    """The tube diameter D of a curve result's problem (ExportError naming how to set it)."""
    if getattr(result, "curve", None) is None:
        raise ExportError(f"{what} of a tube needs a curve result")
    diameter = getattr(result.problem.cost, "tube_diameter", None)
    if diameter is None:
        raise ExportError(
            f"a curve's {what} is the tube swept around it: {HOW_TO_SET}; without it {what} tessellates a surface only"
        )
    return float(diameter)


def _c1_pieces(curve: BSplineCurve) -> list[tuple[float, float]]:
    """The parameter intervals between the curve's possible corners (interior knots of
    multiplicity >= order - 1, where the curve is only C0)."""
    values, counts = curve.knot_multiplicities()
    a, b = curve.domain
    corners = [float(v) for v, c in zip(values, counts) if a < v < b and c >= curve.order - 1]
    ends = [a, *corners, b]
    return list(zip(ends[:-1], ends[1:]))


def _unit_tangents(curve: BSplineCurve, u: np.ndarray, end: float, points: np.ndarray) -> np.ndarray:
    """Unit tangents (len(u), 3) at u (the limit from the left at ``end``, a piece's last
    parameter); where the curve stops (P' = 0) the direction of the neighbouring samples."""
    at = np.where(u == end, np.nextafter(end, -np.inf), u) if end < curve.domain[1] else u
    d = _as_3d(curve.derivative(np.maximum(at, curve.domain[0]), 1))
    speed = np.linalg.norm(d, axis=1)
    stopped = speed <= 1e-12 * max(float(speed.max(initial=0.0)), 1e-300)
    if np.any(stopped):
        chords = np.gradient(points, axis=0) if len(points) > 1 else np.zeros_like(points)
        d[stopped] = chords[stopped]
        speed = np.linalg.norm(d, axis=1)
    if np.any(speed == 0.0):
        raise ExportError("the curve has no direction (all its points coincide): no tube")
    return d / speed[:, None]


def _as_3d(points: np.ndarray) -> np.ndarray:
    points = np.atleast_2d(np.asarray(points, dtype=float))
    return points if points.shape[1] == 3 else np.column_stack([points, np.zeros(len(points))])


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (n,) of points[i] from the segments a[i]-b[i]."""
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(np.einsum("ij,ij->i", points - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


def _piece_parameters(curve: BSplineCurve, a: float, b: float, radius: float) -> np.ndarray:
    """Section parameters on [a, b]: 4 per knot span to begin with, each step halved while the
    tangent turns by more than MAX_TURN_DEGREES over it or the curve leaves its chord by more
    than MAX_SAGITTA * radius (at the step's middle)."""
    breaks = np.unique(np.clip(curve.knots, a, b))
    u = np.concatenate([np.linspace(lo, hi, 5)[:-1] for lo, hi in zip(breaks[:-1], breaks[1:])] + [[b]])
    cos_turn = math.cos(math.radians(MAX_TURN_DEGREES))
    for _ in range(MAX_ROUNDS):
        points = _as_3d(curve.evaluate(u))
        tangents = _unit_tangents(curve, u, b, points)
        middle = 0.5 * (u[:-1] + u[1:])
        off = _segment_distance(_as_3d(curve.evaluate(middle)), points[:-1], points[1:])
        turns = np.einsum("ij,ij->i", tangents[:-1], tangents[1:]) < cos_turn
        split = (turns | (off > MAX_SAGITTA * radius)) & (np.diff(u) > 1e-12 * (b - a))
        if not split.any() or len(u) + int(split.sum()) > MAX_RINGS:
            break
        u = np.sort(np.concatenate([u, middle[split]]))
    return u


def _reflect(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """v mirrored in the plane through 0 with this normal (any length > 0)."""
    return v - 2.0 * (v @ normal) / (normal @ normal) * normal


def _first_axis(tangent: np.ndarray, planar: bool) -> np.ndarray:
    """A unit vector across the tangent: +z for a planar curve, else the cross product with the
    coordinate axis least aligned with the tangent."""
    if planar:
        return np.array([0.0, 0.0, 1.0])
    axis = np.eye(3)[int(np.argmin(np.abs(tangent)))]
    across = np.cross(tangent, axis)
    return across / np.linalg.norm(across)


def _rings(curve: BSplineCurve, radius: float) -> tuple[np.ndarray, np.ndarray, float, list[str]]:
    """The section centres (R, 3), their unit ring directions (R, SEGMENTS, 3) scaled for mitres
    (so a ring vertex is centre + circumradius * direction), the inscribed radius, and notes."""
    pieces = []
    for a, b in _c1_pieces(curve):
        u = _piece_parameters(curve, a, b, radius)
        points = _as_3d(curve.evaluate(u))
        pieces.append((u, points, _unit_tangents(curve, u, b, points)))
    # the curve's largest distance from the centres' polyline, at 3 points per step
    sagitta = 0.0
    for u, points, _ in pieces:
        for share in (0.25, 0.5, 0.75):
            inner = _as_3d(curve.evaluate(u[:-1] + share * np.diff(u)))
            sagitta = max(sagitta, float(_segment_distance(inner, points[:-1], points[1:]).max(initial=0.0)))
    inscribed = radius + sagitta
    circumradius = inscribed / math.cos(math.pi / SEGMENTS)
    notes = []
    for u, _, _ in pieces:
        kappa = curve.curvature(u)
        worst = int(np.argmax(kappa))
        if kappa[worst] * circumradius >= 1.0:
            notes.append(
                f"the curve bends tighter (radius {1 / kappa[worst]:.6g} at u = {u[worst]:.6g}) than the tube's "
                f"radius {radius:.6g}: the tube mesh folds on itself there"
            )
            break
    centres = np.concatenate([pieces[0][1]] + [p[1][1:] for p in pieces[1:]])
    t_in = np.concatenate([pieces[0][2]] + [p[2][1:] for p in pieces[1:]])
    t_out = t_in.copy()
    start = 0
    for (u, _, _), (_, _, next_tangents) in zip(pieces[:-1], pieces[1:]):  # a corner: where two pieces meet
        start += len(u) - 1
        t_out[start] = next_tangents[0]
    angles = 2.0 * np.pi * np.arange(SEGMENTS) / SEGMENTS
    cos_a, sin_a = np.cos(angles)[:, None], np.sin(angles)[:, None]
    directions = np.empty((len(centres), SEGMENTS, 3))
    r = _first_axis(t_out[0], curve.dim == 2)
    for i in range(len(centres)):
        if i > 0:  # double reflection: the frame carried from ring i-1 to ring i (Wang et al. 2008)
            step = centres[i] - centres[i - 1]
            r_l, t_l = (_reflect(r, step), _reflect(t_out[i - 1], step)) if step @ step > 0 else (r, t_out[i - 1])
            second = t_in[i] - t_l
            r = _reflect(r_l, second) if second @ second > 1e-30 else r_l
            r = r - (r @ t_in[i]) * t_in[i]
            r /= np.linalg.norm(r)
        s = np.cross(t_in[i], r)
        ring = cos_a * r + sin_a * s  # (SEGMENTS, 3), around t_in counter-clockwise
        mitre = t_in[i] + t_out[i]
        if np.linalg.norm(mitre) < 1e-9:
            raise ExportError(f"the curve turns back on itself at {centres[i].tolist()}: no tube")
        if not np.allclose(t_in[i], t_out[i]):  # onto the plane halfway between the two sections
            ring = ring - np.outer(ring @ mitre / (t_in[i] @ mitre), t_in[i])
            r = _reflect(r, mitre)
        directions[i] = ring
    return centres, directions, inscribed, notes


def tube_mesh(curve: BSplineCurve, diameter: float) -> TubeMesh:
    """The closed tube of this diameter around the curve (see the module notes)."""
    if not diameter > 0:
        raise ExportError(f"the tube diameter must be > 0, got {diameter}")
    radius = 0.5 * float(diameter)
    centres, directions, inscribed, notes = _rings(curve, radius)
    circumradius = inscribed / math.cos(math.pi / SEGMENTS)
    count, m = len(centres), SEGMENTS
    vertices = np.concatenate([(centres[:, None, :] + circumradius * directions).reshape(-1, 3), centres[[0, -1]]])
    i, j = np.meshgrid(np.arange(count - 1), np.arange(m), indexing="ij")
    a = i * m + j
    b = i * m + (j + 1) % m
    c, d = b + m, a + m
    sides = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    first, last = count * m, count * m + 1
    ring = np.arange(m)
    start_cap = np.column_stack([np.full(m, first), (ring + 1) % m, ring])
    end_cap = np.column_stack([np.full(m, last), (count - 1) * m + ring, (count - 1) * m + (ring + 1) % m])
    faces = np.concatenate([sides, start_cap, end_cap]).astype(np.int64)
    return TubeMesh(vertices, faces, centres, radius, inscribed, m, tuple(notes))


@dataclass(frozen=True)
class TubeCheck:
    """A result's tube mesh, the volume it shares with the obstacles (manifold3d; in the drawing's
    units cubed, 0 when the tube is clear of them), and the seconds both took to make."""

    mesh: TubeMesh
    common_volume: float
    seconds: float

    @property
    def clear(self) -> bool:
        return self.common_volume == 0.0


# id(result) -> (weak reference to it, diameter, check); dict operations are atomic, so threads may share it
_CHECKED: dict[int, tuple[weakref.ref, float, TubeCheck]] = {}


def check_tube(result: Result, diameter: float | None = None, what: str = "tube") -> TubeCheck:
    """The tube mesh of ``diameter`` (default the problem's ``[cost] tube_diameter``; ExportError
    naming ``what`` without one) around the result's curve and its common volume with the
    obstacles, made once per result and diameter while the result lives (about 40 + 15 ms for
    fig09 or a 3D route: the summary and every tube writer of one run share it)."""
    diameter = tube_diameter_of(result, what) if diameter is None else float(diameter)
    known = _CHECKED.get(id(result))
    if known is not None and known[0]() is result and known[1] == diameter:
        return known[2]
    start = time.perf_counter()
    mesh = tube_mesh(result.curve, diameter)
    check = TubeCheck(mesh, _common_volume(mesh, result.problem.obstacles), time.perf_counter() - start)
    key = id(result)
    try:
        ref = weakref.ref(result, lambda _: _forget(key))
    except TypeError:  # an object without weak references: measured every time
        return check
    _CHECKED[key] = (ref, diameter, check)
    return check


def _forget(key: int) -> None:
    """Drop the check of a result that is gone (unless a new result already took its id)."""
    known = _CHECKED.get(key)
    if known is not None and known[0]() is None:
        _CHECKED.pop(key, None)


def overlap_note(common_volume: float, units: str | None) -> str:
    """The writer's note for a tube that is not clear of the obstacles."""
    return (
        f"the tube is not clear of the obstacles: common volume {common_volume:.6g}{volume_suffix(units)} "
        "with them (manifold3d)"
    )


def _mesh_of(result: Result, what: str) -> tuple[TubeMesh, tuple[str, ...]]:
    """The result's tube mesh and the notes for its writer: the mesh's own, and the volume it
    shares with the obstacles when that is not 0 (:func:`check_tube`, shared with the summary)."""
    check = check_tube(result, what=what)
    overlap = () if check.clear else (overlap_note(check.common_volume, result.problem.units),)
    return check.mesh, check.mesh.notes + overlap


def write_stl(result: Result, path: Path) -> tuple[str, ...]:
    """Binary STL of the curve's swept tube (little-endian float32 as the format holds)."""
    from splinesynth._version import __version__

    mesh, notes = _mesh_of(result, "STL")
    records = np.zeros(len(mesh.faces), dtype=STL_RECORD)
    records["normal"] = facet_normals(mesh.vertices, mesh.faces)
    records["corners"] = mesh.vertices[mesh.faces]
    header = f"splinesynth {__version__} tube D={2 * mesh.radius:.6g}, {len(mesh.faces)} triangles".encode("ascii")
    with open(path, "wb") as out:
        out.write(header[:80].ljust(80, b" "))
        out.write(np.uint32(len(mesh.faces)).astype("<u4").tobytes())
        out.write(records.tobytes())
    return notes


def write_obj(result: Result, path: Path) -> tuple[str, ...]:
    """Wavefront OBJ of the curve's swept tube: exact (repr) vertices, 1-based triangles."""
    from splinesynth._version import __version__

    mesh, notes = _mesh_of(result, "OBJ")
    name = Path(result.problem.source).stem if result.problem.source else "tube"
    lines = [
        f"# splinesynth {__version__} tube of diameter {2 * mesh.radius!r} around the curve: "
        f"{len(mesh.centreline)} sections of {mesh.segments}, {len(mesh.faces)} triangles",
        f"o {name}_tube",
    ]
    lines.extend(f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist())
    lines.extend(f"f {a} {b} {c}" for a, b, c in (mesh.faces + 1).tolist())
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")
    return notes


def _manifold(vertices: np.ndarray, faces: np.ndarray) -> Any:
    """A manifold3d Manifold of a triangle mesh (empty, with an error status, when it is not one)."""
    import manifold3d

    mesh = manifold3d.Mesh64(
        np.ascontiguousarray(vertices, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.uint64)
    )
    return manifold3d.Manifold(mesh)


def _solid(obstacle: Any) -> Any:
    """A solid obstacle as a Manifold: its mesh (wound outward) when that is a closed 2-manifold,
    else the union of the hulls of its convex pieces (which contain the solid)."""
    import manifold3d

    vertices, faces = obstacle.outline, obstacle.faces
    corners = vertices[faces]
    volume = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0
    solid = _manifold(vertices, faces if volume >= 0 else faces[:, ::-1])
    if solid.status() == manifold3d.Error.NoError and not solid.is_empty():
        return solid
    return manifold3d.Manifold.batch_boolean(
        [manifold3d.Manifold.hull_points(np.asarray(p, dtype=float)) for p in obstacle.pieces],
        manifold3d.OpType.Add,
    )


def obstacle_solids(obstacles: Any, diameter: float) -> Any:
    """The obstacles as one Manifold: planar ones extruded to prisms z in [-D, D] (their outline
    and holes, even-odd), solid ones as :func:`_solid` gives them."""
    import manifold3d

    solids = []
    for obstacle in obstacles:
        if obstacle.dim == 2:
            rings = [np.asarray(obstacle.outline, dtype=float), *(np.asarray(h, dtype=float) for h in obstacle.holes)]
            section = manifold3d.CrossSection(rings, manifold3d.FillRule.EvenOdd)
            solids.append(manifold3d.Manifold.extrude(section, 2.0 * diameter).translate((0.0, 0.0, -diameter)))
        else:
            solids.append(_solid(obstacle))
    return manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add) if solids else manifold3d.Manifold()


def common_volume(result: Result, diameter: float | None = None) -> float:
    """The volume the tube mesh (of ``diameter``, default the problem's ``[cost] tube_diameter``)
    shares with the obstacles, by manifold3d's exact booleans: 0 when the tube is clear of them."""
    return check_tube(result, diameter).common_volume


def _common_volume(mesh: TubeMesh, obstacles: Any) -> float:
    """The volume a tube mesh shares with the obstacles (those of :func:`obstacle_solids`)."""
    import manifold3d

    tube = _manifold(mesh.vertices, mesh.faces)
    if tube.status() != manifold3d.Error.NoError or tube.is_empty():
        raise ExportError(f"the tube mesh is not a closed manifold ({tube.status()})")
    common = manifold3d.Manifold.batch_boolean(
        [tube, obstacle_solids(obstacles, 2.0 * mesh.radius)], manifold3d.OpType.Intersect
    )
    return max(0.0, float(common.volume()))
