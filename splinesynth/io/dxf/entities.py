"""DXF entities -> exact planar curve pieces: one converter per entity type, in a registry keyed
by the DXF type name, plus the walk over modelspace that expands block references (INSERT,
MINSERT; nested, mirrored, rotated, non-uniformly scaled: ezdxf's ``virtual_entities`` applies
the transforms, turning circles into ellipses where it must)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from splinesynth.geometry.arrangement.segments import EllipticArc, Line, Segment, bspline_beziers
from splinesynth.io.dxf.wide import band

# Ignored without a word: drawing annotation, never an obstacle.
ANNOTATION = frozenset(
    {
        "TEXT",
        "MTEXT",
        "ATTRIB",
        "ATTDEF",
        "DIMENSION",
        "ARC_DIMENSION",
        "LARGE_RADIAL_DIMENSION",
        "LEADER",
        "MLEADER",
        "MULTILEADER",
        "TOLERANCE",
        "POINT",
        "VIEWPORT",
        "IMAGE",
        "WIPEOUT",
        "SHAPE",
        "ACAD_TABLE",
        "TABLE",
        "PDFUNDERLAY",
        "DWFUNDERLAY",
        "DGNUNDERLAY",
        "OLE2FRAME",
        "ACAD_PROXY_ENTITY",
        "SECTION",
        "LIGHT",
        "SUN",
    }
)
# Skipped with a warning: solids and surfaces are 3D, not planar contours.
NOT_PLANAR = frozenset(
    {
        "MESH",
        "3DSOLID",
        "BODY",
        "REGION",
        "SURFACE",
        "EXTRUDEDSURFACE",
        "LOFTEDSURFACE",
        "REVOLVEDSURFACE",
        "SWEPTSURFACE",
        "PLANESURFACE",
        "NURBSURFACE",
        "HELIX",
    }
)
MAX_BLOCK_DEPTH = 32


def one_line(exc: BaseException) -> str:
    """An exception as ``Type: message`` on one line (ezdxf quotes raw tags, newlines included)."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class Skip(Exception):
    """An entity that yields no obstacle, with the reason (``warn``: worth a warning)."""

    def __init__(self, reason: str, warn: bool = True):
        super().__init__(reason)
        self.reason, self.warn = reason, warn


class Damage(Skip):
    """An entity whose data is damaged (unreadable, numbers lost): what it draws is unknown, so
    leaving it out could certify a curve through a part; the reader refuses the drawing unless
    damage is accepted."""


LARGEST = 1e12  # coordinates beyond this (or NaN) mark a damaged entity
DAMAGED = f"coordinates beyond +-{LARGEST:g} or not finite (a damaged number)"


def finite(points: np.ndarray) -> np.ndarray:
    """``points``, or Damage when a coordinate is not finite or beyond +-LARGEST (a number written
    nan or 1e999)."""
    if not np.all(np.abs(points) < LARGEST):
        raise Damage(DAMAGED)
    return points


@dataclass(frozen=True)
class Shape:
    """What a converter finds: exact pieces in WCS (x, y), in any order and direction, closed or
    open; ``fill``: one closed boundary path of a filled area (HATCH, SOLID, TRACE, 3DFACE, the
    band of a wide polyline), material inside; ``part``: the fills of one entity with the same
    part fill together even-odd (a hatch's islands), different parts are unioned."""

    segments: tuple[Segment, ...]
    closed: bool
    fill: bool = False
    part: int = 0


@dataclass(frozen=True, eq=False)
class Found:
    """An entity met on the walk: the (virtual) entity, its effective layer, a label for messages."""

    entity: Any  # an ezdxf entity; which attributes it has depends on its dxftype()
    layer: str
    label: str

    @property
    def dxftype(self) -> str:
        return self.entity.dxftype()


Converter = Callable[[object], list[Shape]]
CONVERTERS: dict[str, Converter] = {}


def converter(*types: str) -> Callable[[Converter], Converter]:
    """Register a function as the converter of the given DXF types."""

    def register(func: Converter) -> Converter:
        for name in types:
            CONVERTERS[name] = func
        return func

    return register


def walk(
    entities,
    skipped: Callable[[Found, Skip], None],
    expanded: Callable[[Found, str | None], None],
    *,
    layer: str | None = None,
    label: str = "",
) -> Iterator[Found]:
    """Every entity, with block references replaced by their transformed content (``expanded`` is
    told of each, with a note when its XCLIP boundary is ignored; ``skipped`` of the ones that
    cannot be expanded). An entity on layer "0" inside a block takes the layer of its INSERT."""
    for entity in entities:
        kind = entity.dxftype()
        try:
            own = entity.dxf.get("layer", "0") or "0"
            handle = entity.dxf.get("handle") or "?"
        except Exception:  # noqa: BLE001 -- a damaged entity without the common attributes
            skipped(Found(entity, layer or "?", f"{kind} in {label}" if label else kind), Damage("damaged entity"))
            continue
        eff = layer if (layer is not None and own == "0") else own
        found = Found(entity, eff, f"{kind} in {label}" if label else f"{kind} #{handle}")
        if kind != "INSERT":
            yield found
            continue
        name = entity.dxf.get("name", "")
        where = label or f"INSERT #{handle} (block {name!r})"
        lost: list[str] = []
        try:
            content = _block_content(entity, (), lost)
        except Exception as exc:  # noqa: BLE001 -- ezdxf raises many types on broken blocks
            skipped(found, Damage(f"block {name!r} cannot be expanded ({one_line(exc)})"))
            continue
        for what in dict.fromkeys(lost):
            skipped(found, Skip(f"block {name!r}: {what}"))
        expanded(
            found, f"XCLIP boundary of block {name!r} ignored: the whole block is read" if _clipped(entity) else None
        )
        yield from walk(content, skipped, expanded, layer=eff, label=where)  # placed: no INSERT in it


class _Nesting(Exception):
    """A block that refers to itself, or nests deeper than MAX_BLOCK_DEPTH."""

    def __init__(self, name: str):
        super().__init__(name)
        self.name = name


def _block_content(insert, blocks: tuple[str, ...], lost: list[str]) -> list:
    """The entities of an INSERT (or each of a MINSERT's), placed: copies transformed by its
    matrix. Nested block references are placed here too, their content transformed by the
    composed matrices: an INSERT cannot carry a shear, which a rotated reference inside a
    non-uniformly scaled one has, and ezdxf's transformed INSERT would silently drop it. Entities
    on layer 0 of a nested block take its reference's layer, as on the way down; ``lost``
    collects what was left out (entities that cannot be transformed, self-references)."""
    name = insert.dxf.get("name", "")
    if name in blocks or len(blocks) >= MAX_BLOCK_DEPTH:
        raise _Nesting(name)
    out: list = []
    for placed in list(insert.multi_insert()) if insert.mcount > 1 else [insert]:
        block = placed.block()
        if block is None:
            raise ValueError(f"block {name!r} is not defined")
        m = placed.matrix44()
        for e in block:
            kind = e.dxftype()
            if kind == "ATTDEF":
                continue
            if kind == "INSERT":
                try:
                    inner = _block_content(e, blocks + (name,), lost)
                except _Nesting as deep:  # that reference only: the rest of the block is read
                    lost.append(f"block {deep.name!r} refers to itself or nests deeper than {MAX_BLOCK_DEPTH}")
                    continue
                layer = e.dxf.get("layer", "0") or "0"
                for sub in inner:
                    if (sub.dxf.get("layer", "0") or "0") == "0":
                        sub.dxf.layer = layer
                out += _transformed(inner, m, lost)
            else:
                try:
                    copy = e.copy()
                except Exception:  # noqa: BLE001 -- ezdxf: CopyNotSupported, then its parts
                    copy = None
                out += _transformed([copy] if copy is not None else list(e.virtual_entities()), m, lost)
    return out


def _transformed(entities: list, m, lost: list[str]) -> list:
    """``entities`` transformed by ``m`` in place, as ezdxf places a block's entities: a circle or
    arc scaled non-uniformly becomes an ellipse, a polyline with arcs its lines and arcs."""
    from ezdxf.entities import Ellipse
    from ezdxf.math.transformtools import NonUniformScalingError

    out = []
    for entity in entities:
        try:
            out.append(entity.transform(m))
        except NonUniformScalingError:
            kind = entity.dxftype()
            if kind in ("ARC", "CIRCLE") and abs(entity.dxf.radius) > 0:
                out.append(Ellipse.from_arc(entity).transform(m))
            elif kind in ("LWPOLYLINE", "POLYLINE"):
                out += _transformed(list(entity.virtual_entities()), m, lost)
            elif kind not in ANNOTATION:
                lost.append(f"a {kind} in it cannot be transformed as the block is placed")
        except NotImplementedError:
            if entity.dxftype() not in ANNOTATION:
                lost.append(f"a {entity.dxftype()} in it cannot be transformed as the block is placed")
    return out


def _clipped(insert) -> bool:
    try:
        from ezdxf.xclip import XClip

        return bool(XClip(insert).has_clipping_path)
    except Exception:  # noqa: BLE001 -- a damaged clip record only loses the notice
        return False


# --- coordinate systems -------------------------------------------------------------------


def _flat_tolerance(values: np.ndarray) -> float:
    return 1e-9 * (1.0 + float(np.abs(values).max(initial=0.0)))


def planar(entity) -> np.ndarray:
    """OCS -> WCS for an entity in its object coordinate system: the 2x2 matrix taking OCS x, y to
    WCS x, y. Skip when the entity's plane is not parallel to XY."""
    from ezdxf.math import OCS

    ez = np.asarray(entity.dxf.get("extrusion", (0.0, 0.0, 1.0)), dtype=float)
    norm = float(np.linalg.norm(ez))
    if norm == 0.0 or math.hypot(ez[0], ez[1]) > 1e-9 * norm:
        raise Skip(f"not in the XY plane (extrusion {ez[0]:.6g}, {ez[1]:.6g}, {ez[2]:.6g})")
    ocs = OCS((0.0, 0.0, 1.0 if ez[2] > 0 else -1.0))
    return np.array([[ocs.ux.x, ocs.uy.x], [ocs.ux.y, ocs.uy.y]])


def flat_points(points, what: str = "vertices") -> np.ndarray:
    """WCS points (n, 3) -> (n, 2); Skip when they do not lie in one plane parallel to XY."""
    pts = np.asarray([(p[0], p[1], p[2] if len(p) > 2 else 0.0) for p in points], dtype=float).reshape(-1, 3)
    if len(pts) and np.ptp(pts[:, 2]) > _flat_tolerance(pts):
        raise Skip(f"not in the XY plane ({what} at z from {pts[:, 2].min():.6g} to {pts[:, 2].max():.6g})")
    return pts[:, :2]


# --- building blocks ----------------------------------------------------------------------


def bulge_segment(p: np.ndarray, q: np.ndarray, bulge: float) -> Segment:
    """The piece from p to q of a polyline vertex with ``bulge`` (tan of a quarter of the arc's
    included angle; > 0 counter-clockwise)."""
    if bulge == 0.0:
        return Line(p, q)
    theta = 4.0 * math.atan(bulge)
    chord = q - p
    half = 0.5 * math.hypot(chord[0], chord[1])
    left = np.array([-chord[1], chord[0]]) / (2.0 * half)
    center = 0.5 * (p + q) + left * (half / math.tan(theta / 2.0))
    radius = half / abs(math.sin(theta / 2.0))
    start = math.atan2(p[1] - center[1], p[0] - center[0])
    return EllipticArc(center, np.array([radius, 0.0]), np.array([0.0, radius]), start, start + theta)


def polyline_segments(points: np.ndarray, bulges: np.ndarray, closed: bool) -> list[Segment]:
    """Pieces of a polyline with bulges (OCS x, y), zero-length steps dropped."""
    n = len(points)
    segs: list[Segment] = []
    for i in range(n if closed else n - 1):
        p, q = points[i], points[(i + 1) % n]
        if np.any(p != q):
            segs.append(bulge_segment(p, q, float(bulges[i])))
    return segs


def to_wcs(seg: Segment, m: np.ndarray, offset: np.ndarray | None = None) -> Segment:
    """A piece mapped by x -> m x + offset (OCS -> WCS is orthogonal; affine maps keep the types)."""
    off = np.zeros(2) if offset is None else offset
    if isinstance(seg, Line):
        return Line(m @ seg.a + off, m @ seg.b + off)
    if isinstance(seg, EllipticArc):
        return EllipticArc(m @ seg.center + off, m @ seg.u, m @ seg.v, seg.t0, seg.t1)
    return type(seg)(seg.points @ m.T + off, seg.weights)


def _shape(segs: list[Segment], closed: bool) -> list[Shape]:
    if not segs:
        raise Skip("zero length")
    return [Shape(tuple(segs), closed)]


def ellipse_arc(center, major, minor, t0: float, t1: float) -> tuple[EllipticArc, bool]:
    """An elliptic arc from WCS vectors (z checked) and whether it is the full ellipse."""
    c, u, v = (np.array([p[0], p[1]], dtype=float) for p in (center, major, minor))
    if abs(major[2]) + abs(minor[2]) > 1e-9 * (abs(major[0]) + abs(major[1]) + abs(minor[0]) + abs(minor[1])):
        raise Skip("not in the XY plane (tilted ellipse)")
    if t1 <= t0:
        t1 += 2.0 * math.pi
    full = abs((t1 - t0) - 2.0 * math.pi) < 1e-9 or t1 - t0 > 2.0 * math.pi
    return EllipticArc(c, u, v, t0, t0 + 2.0 * math.pi if full else t1), full


# --- converters ---------------------------------------------------------------------------


@converter("LINE")
def _line(e) -> list[Shape]:
    a, b = flat_points([e.dxf.start, e.dxf.end], "end points")
    if not np.any(a != b):
        raise Skip("zero length")
    return _shape([Line(a, b)], closed=False)


@converter("CIRCLE", "ARC")
def _circle(e) -> list[Shape]:
    m = planar(e)
    r = abs(float(e.dxf.radius))
    if not r > 0:
        raise Skip("zero radius")
    c = np.asarray(e.dxf.center, dtype=float)[:2]
    if e.dxftype() == "CIRCLE":
        return [Shape((to_wcs(EllipticArc(c, np.array([r, 0.0]), np.array([0.0, r]), 0.0, 2 * math.pi), m),), True)]
    t0, t1 = math.radians(e.dxf.start_angle), math.radians(e.dxf.end_angle)
    t0, t1 = t0 % (2 * math.pi), t1 % (2 * math.pi)
    if t1 <= t0:
        t1 += 2 * math.pi
    return [Shape((to_wcs(EllipticArc(c, np.array([r, 0.0]), np.array([0.0, r]), t0, t1), m),), False)]


@converter("ELLIPSE")
def _ellipse(e) -> list[Shape]:
    planar(e)
    tool = e.construction_tool()
    if tool.major_axis.magnitude == 0 or tool.ratio == 0:
        raise Skip("zero size")
    arc, full = ellipse_arc(tool.center, tool.major_axis, tool.minor_axis, tool.start_param, tool.end_param)
    return [Shape((arc,), full)]


@converter("LWPOLYLINE")
def _lwpolyline(e) -> list[Shape]:
    m = planar(e)
    pts = np.asarray(list(e.get_points("xyb")), dtype=float).reshape(-1, 3)
    closed = bool(e.closed) or bool(len(pts) > 2 and np.all(pts[0, :2] == pts[-1, :2]))
    if closed and len(pts) > 2 and np.all(pts[0, :2] == pts[-1, :2]):
        pts = pts[:-1]
    segs = [to_wcs(s, m) for s in polyline_segments(pts[:, :2], pts[:, 2], closed)]
    return _shape(segs, closed) + _band(e, m)


@converter("POLYLINE")
def _polyline(e) -> list[Shape]:
    if e.is_poly_face_mesh or e.is_polygon_mesh:
        raise Skip("a 3D mesh, not a planar contour")
    verts = [v for v in e.vertices if not v.dxf.flags & 16]  # drop spline-frame control points
    if e.is_2d_polyline:
        m = planar(e)
        pts = np.asarray([tuple(v.dxf.location)[:2] for v in verts], dtype=float).reshape(-1, 2)
        bulges = np.asarray([v.dxf.get("bulge", 0.0) for v in verts], dtype=float)
    else:
        m = np.eye(2)
        pts = flat_points([v.dxf.location for v in verts]).reshape(-1, 2)
        bulges = np.zeros(len(pts))
    closed = bool(e.is_closed) or bool(len(pts) > 2 and np.all(pts[0] == pts[-1]))
    if closed and len(pts) > 2 and np.all(pts[0] == pts[-1]):
        pts, bulges = pts[:-1], bulges[:-1]
    shapes = _shape([to_wcs(s, m) for s in polyline_segments(pts, bulges, closed)], closed)
    return shapes + (_band(e, m) if e.is_2d_polyline else [])


def _band(e, m: np.ndarray) -> list[Shape]:
    """The fills of a polyline drawn with a width (``wide``): its band is material."""
    return [Shape(tuple(to_wcs(s, m) for s in ring), True, fill=True, part=k + 1) for k, ring in enumerate(band(e))]


@converter("SPLINE")
def _spline(e) -> list[Shape]:
    try:
        tool = e.construction_tool()
    except (ValueError, ZeroDivisionError, IndexError) as exc:
        raise Damage(f"unreadable spline ({one_line(exc)})") from None
    ctrl = flat_points(tool.control_points, "control points")
    weights = np.asarray(tool.weights(), dtype=float) if tool.is_rational else None
    segs = bspline_beziers(ctrl, np.asarray(tool.knots(), dtype=float), tool.degree, weights)
    closed = bool(e.closed) or bool(np.all(segs[0].start == segs[-1].end))
    return _shape(segs, closed)


@converter("SOLID", "TRACE")
def _solid(e) -> list[Shape]:
    m = planar(e)
    pts = np.asarray([tuple(v)[:2] for v in e.vertices()], dtype=float) @ m.T
    return _fill(polyline_segments(pts, np.zeros(len(pts)), True))


def _fill(segs: list[Segment]) -> list[Shape]:
    if not segs:
        raise Skip("zero size")
    return [Shape(tuple(segs), True, fill=True)]


@converter("3DFACE")
def _face(e) -> list[Shape]:
    verts = [e.dxf.vtx0, e.dxf.vtx1, e.dxf.vtx2, e.dxf.get("vtx3", e.dxf.vtx2)]
    pts = flat_points(verts, "face corners")
    if np.all(pts[3] == pts[2]):
        pts = pts[:3]
    return _fill(polyline_segments(pts, np.zeros(len(pts)), True))


HATCH_IGNORE = 2  # hatch style "ignore": the whole of the outermost boundary is filled, islands too


@converter("HATCH", "MPOLYGON")
def _hatch(e) -> list[Shape]:
    """Every boundary path, a fill: polyline paths with bulges, edge paths of lines, arcs,
    ellipses and splines in whatever order and orientation the edges come (the arrangement does
    not need them joined end to end). The paths of one hatch fill together even-odd (hatch styles
    normal and outer; outer leaves islands in islands unfilled, so even-odd reads more material,
    never less), or each on its own in style ignore, which fills its islands too."""
    m = planar(e)
    each = int(e.dxf.get("hatch_style", 0)) == HATCH_IGNORE
    shapes: list[Shape] = []
    for k, path in enumerate(e.paths):
        if path.type.name == "POLYLINE":
            pts = np.asarray([tuple(v)[:3] for v in path.vertices], dtype=float).reshape(-1, 3)
            segs = [to_wcs(s, m) for s in polyline_segments(pts[:, :2], pts[:, 2], True)]
        else:
            segs = [to_wcs(s, m) for edge in path.edges for s in _hatch_edge(edge)]
        if segs:
            shapes.append(Shape(tuple(segs), True, fill=True, part=k if each else 0))
    if not shapes:
        raise Skip("no boundary paths")
    return shapes


def _hatch_edge(edge) -> list[Segment]:
    """One edge of a hatch boundary (OCS); arcs and ellipses come stored counter-clockwise."""
    kind = edge.type.name
    if kind == "LINE":
        a, b = np.asarray(edge.start, dtype=float)[:2], np.asarray(edge.end, dtype=float)[:2]
        return [Line(a, b)] if np.any(a != b) else []
    if kind == "ARC":
        r = abs(float(edge.radius))
        if r == 0:
            return []
        t0, t1 = math.radians(edge.start_angle), math.radians(edge.end_angle)
        if t1 <= t0:
            t1 += 2 * math.pi
        c = np.asarray(edge.center, dtype=float)[:2]
        return [EllipticArc(c, np.array([r, 0.0]), np.array([0.0, r]), t0, t1)]
    if kind == "ELLIPSE":
        tool = edge.construction_tool()
        arc, _ = ellipse_arc(tool.center, tool.major_axis, tool.minor_axis, tool.start_param, tool.end_param)
        return [arc]
    if kind == "SPLINE":
        if edge.control_points:
            ctrl = np.asarray([tuple(p)[:2] for p in edge.control_points], dtype=float)
            weights = np.asarray(edge.weights, dtype=float) if edge.weights else None
            return bspline_beziers(ctrl, np.asarray(edge.knot_values, dtype=float), edge.degree, weights)
        if len(edge.fit_points) >= 2:
            from ezdxf.math import fit_points_to_cad_cv

            tool = fit_points_to_cad_cv([tuple(p)[:2] + (0.0,) for p in edge.fit_points])
            return bspline_beziers(flat_points(tool.control_points), np.asarray(tool.knots()), tool.degree)
        return []
    raise Skip(f"unknown hatch edge type {kind}")


@converter("RAY", "XLINE")
def _infinite(e) -> list[Shape]:
    raise Skip("an infinite line, not an obstacle")


def convert(found: Found) -> list[Shape]:
    """The shapes of an entity; Skip says why there are none."""
    kind = found.dxftype
    if kind in ANNOTATION:
        raise Skip("annotation", warn=False)
    if kind in NOT_PLANAR:
        raise Skip("a 3D solid or surface, not a planar contour")
    func = CONVERTERS.get(kind)
    if func is None:
        raise Skip(f"{kind} entities are not read")
    return func(found.entity)
