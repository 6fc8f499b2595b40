"""The band a polyline with a width draws (LWPOLYLINE and 2D POLYLINE start / end widths, or
LWPOLYLINE's constant width): material, as CAD programs show it filled.

Straight stretches are ezdxf's own traces (``ezdxf.render.trace``: the quadrilaterals AutoCAD
draws, tapered widths and mitred joints included), exact. An arc piece becomes the annular sector
of its larger width, built from exact arcs, so it contains the drawn band also where the width
tapers. Everything is in the entity's OCS; the caller maps it to WCS.
"""

from __future__ import annotations

import math

import numpy as np

from splinesynth.geometry.arrangement.segments import EllipticArc, Line, Segment


def _stations(e) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """(points (n, 2), start widths (n,), end widths (n,), bulges (n,), closed) in OCS, the
    widths as AutoCAD takes them (LWPOLYLINE's constant width wins)."""
    if e.dxftype() == "LWPOLYLINE":
        rows = np.asarray(list(e.lwpoints), dtype=float).reshape(-1, 5)
        const = float(e.dxf.get("const_width", 0.0) or 0.0)
        if const:
            rows[:, 2:4] = const
        return rows[:, :2], rows[:, 2], rows[:, 3], rows[:, 4], bool(e.closed)
    start, end = float(e.dxf.get("default_start_width", 0.0)), float(e.dxf.get("default_end_width", 0.0))
    verts = [v for v in e.vertices if not v.dxf.get("flags", 0) & 16]
    pts = np.asarray([tuple(v.dxf.location)[:2] for v in verts], dtype=float).reshape(-1, 2)
    sw = np.asarray([v.dxf.get("start_width", start) for v in verts], dtype=float)
    ew = np.asarray([v.dxf.get("end_width", end) for v in verts], dtype=float)
    bulge = np.asarray([v.dxf.get("bulge", 0.0) for v in verts], dtype=float)
    return pts, sw, ew, bulge, bool(e.is_closed)


def band(e) -> list[list[Segment]]:
    """Closed rings (OCS) whose union is the band of a wide polyline; [] when it has no width."""
    pts, sw, ew, bulge, closed = _stations(e)
    if len(pts) < 2 or not (np.any(sw > 0) or np.any(ew > 0)):
        return []
    rings = [_quad(face) for face in _linear_faces(e)]
    n = len(pts)
    for i in range(n if closed else n - 1):
        half = 0.5 * max(sw[i], ew[i])
        if bulge[i] != 0.0 and half > 0 and np.any(pts[i] != pts[(i + 1) % n]):
            rings.append(_sector(pts[i], pts[(i + 1) % n], float(bulge[i]), half))
    return [r for r in rings if r]


def _linear_faces(e) -> list[np.ndarray]:
    """The faces (4, 2) of the straight traces, as ezdxf builds them."""
    from ezdxf.render.trace import LinearTrace, TraceBuilder

    try:
        builder = TraceBuilder.from_polyline(e, segments=8)
    except (TypeError, ValueError, ZeroDivisionError):
        return []
    faces = []
    for trace in builder:
        if isinstance(trace, LinearTrace):
            faces += [np.array([(v.x, v.y) for v in face], dtype=float) for face in trace.faces()]
    return faces


def _quad(face: np.ndarray) -> list[Segment]:
    """The face's edges, or none when it has no area (a stretch of zero width)."""
    x, y = face[:, 0] - face[0, 0], face[:, 1] - face[0, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
    scale = float(np.ptp(face, axis=0).max())
    if not area > 1e-12 * scale * scale or not np.all(np.isfinite(face)):
        return []
    nxt = np.roll(face, -1, axis=0)
    return [Line(a, b) for a, b in zip(face, nxt) if np.any(a != b)]


def _sector(p: np.ndarray, q: np.ndarray, bulge: float, half: float) -> list[Segment]:
    """The annular sector around the arc p -> q of ``bulge`` reaching ``half`` to either side
    (a pie slice when that reaches the centre)."""
    theta = 4.0 * math.atan(bulge)
    chord = q - p
    length = math.hypot(chord[0], chord[1])
    left = np.array([-chord[1], chord[0]]) / length
    center = 0.5 * (p + q) + left * (0.5 * length / math.tan(theta / 2.0))
    radius = 0.5 * length / abs(math.sin(theta / 2.0))
    t0 = math.atan2(p[1] - center[1], p[0] - center[0])
    t1 = t0 + theta

    def arc(r: float, a: float, b: float) -> EllipticArc:
        return EllipticArc(center, np.array([r, 0.0]), np.array([0.0, r]), a, b)

    outer = arc(radius + half, t0, t1)
    if radius - half <= 0:
        return [outer, Line(outer.end, center), Line(center, outer.start)]
    inner = arc(radius - half, t1, t0)
    return [outer, Line(outer.end, inner.start), inner, Line(inner.end, outer.start)]
