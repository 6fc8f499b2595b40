"""The path drawn on the path layer: an open LWPOLYLINE / POLYLINE (its vertices), or LINE, ARC,
elliptic arc and open SPLINE pieces that join end to end into one chain, in any order and
direction (arcs and splines become a few points per piece: the path is only the initial control
polygon). The chain runs the way its first-drawn piece was drawn. Also what to suggest when
there is no path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.arrangement.graph import close_pairs, component_labels
from splinesynth.io.dxf.entities import Found, Skip, planar

PATH_TYPES = ("LWPOLYLINE", "POLYLINE", "LINE", "ARC", "ELLIPSE", "SPLINE")
ARC_STEP = math.pi / 4  # an arc becomes a point every 45 degrees at most


def path_vertices(found: Found) -> np.ndarray:
    """The WCS vertices (m, 3) of a path piece: an open LWPOLYLINE / POLYLINE (2D or 3D), a LINE,
    an ARC or elliptic arc, an open SPLINE. x, y of a polyline parallel to XY are those of the
    planar reading (as for obstacles); a tilted one goes through ezdxf's OCS. Whether z matters
    is the reader's call (``is_flat``)."""
    e, kind = found.entity, found.dxftype
    if kind == "LINE":
        return _xyz([e.dxf.start, e.dxf.end])
    if kind == "LWPOLYLINE" and not e.closed:
        return _ocs_path(e, [p[:2] for p in e.get_points("xy")], float(e.dxf.get("elevation", 0.0)))
    if kind == "POLYLINE" and not e.is_closed and (e.is_2d_polyline or e.is_3d_polyline):
        pts = [v.dxf.location for v in e.vertices if not v.dxf.flags & 16]
        if e.is_2d_polyline:
            return _ocs_path(e, [tuple(p)[:2] for p in pts], float(e.dxf.get("elevation", (0, 0, 0))[2]))
        return _xyz(pts)
    if kind == "ARC":
        sweep = (float(e.dxf.end_angle) - float(e.dxf.start_angle)) % 360.0 or 360.0
        return _xyz(list(e.vertices(e.angles(_count(math.radians(sweep))))))
    if kind == "ELLIPSE":
        t0, t1 = float(e.dxf.start_param), float(e.dxf.end_param)
        t1 = t1 + 2 * math.pi if t1 <= t0 else t1
        if t1 - t0 >= 2 * math.pi - 1e-9:
            raise Skip("on the path layer but a closed ellipse, not a path")
        return _xyz(list(e.vertices(np.linspace(t0, t1, _count(t1 - t0)))))
    if kind == "SPLINE" and not e.closed:
        tool = e.construction_tool()
        spans = max(1, len(np.unique(np.asarray(tool.knots(), dtype=float))) - 1)
        return _xyz(list(tool.points(np.linspace(0.0, tool.max_t, max(4, 2 * spans + 1)))))
    raise Skip("on the path layer but not an open polyline, LINE, ARC or SPLINE")


def _count(sweep: float) -> int:
    return max(2, math.ceil(abs(sweep) / ARC_STEP - 1e-9) + 1)


def is_flat(points: np.ndarray) -> bool:
    """Do the points (n, 3) lie in one plane parallel to XY (to the tolerance of ``flat_points``)?"""
    return not (len(points) and np.ptp(points[:, 2]) > 1e-9 * (1.0 + float(np.abs(points).max(initial=0.0))))


def _xyz(points) -> np.ndarray:
    return np.asarray([(p[0], p[1], p[2] if len(p) > 2 else 0.0) for p in points], dtype=float).reshape(-1, 3)


def _ocs_path(e, xy: list, elevation: float) -> np.ndarray:
    """WCS points of OCS vertices ``xy`` at ``elevation``; x, y computed as the planar reading does
    when the entity is parallel to XY, so planar drawings read exactly as before."""
    wcs = _xyz(e.ocs().points_to_wcs([(x, y, elevation) for x, y in xy]))
    try:
        m = planar(e)
    except Skip:
        return wcs
    wcs[:, :2] = np.asarray(xy, dtype=float).reshape(-1, 2) @ m.T
    return wcs


def one_path(pieces: list[tuple[np.ndarray, Found]], gap: float, path: Path, layer: str) -> np.ndarray:
    """The vertices (m, d) of the one path the pieces (each (k, d), in drawing order) form: one
    piece as it is, several joined end to end where their ends lie within ``gap``. InputError when
    they do not form one open chain (apart, branching, or a closed loop)."""
    if len(pieces) == 1:
        return pieces[0][0]
    ends = np.array([[p[0], p[-1]] for p, _ in pieces]).reshape(2 * len(pieces), -1)
    links = close_pairs(ends, max(gap, 0.0))
    label = component_labels(len(ends), links[:, 0], links[:, 1])
    node = label.reshape(-1, 2)  # the two end nodes of each piece
    labels = ", ".join(f.label for _, f in pieces[:4]) + (", ..." if len(pieces) > 4 else "")
    what = f"{path}: {len(pieces)} paths on layer {layer} ({labels})"
    degree = np.bincount(node.ravel())
    if np.any(degree > 2):
        at = ends[np.flatnonzero(degree[label] > 2)[0]]
        raise InputError(
            f"{what}, expected one: three or more ends meet near ({', '.join(f'{v:.6g}' for v in at)}), "
            f"so they are not one chain"
        )
    free = np.flatnonzero(degree == 1)
    if len(free) == 0:
        raise InputError(f"{what} join into a closed loop: a path needs two free ends")
    pieces_at: dict[int, list[int]] = {}
    for k, (a, b) in enumerate(node.tolist()):
        pieces_at.setdefault(a, []).append(k)
        pieces_at.setdefault(b, []).append(k)
    for start in free.tolist():  # walk from a free end; keep the walk that runs the first piece forwards
        walk, v, seen = [], start, set()
        while True:
            nxt = [k for k in pieces_at[v] if k not in seen]
            if not nxt:
                break
            seen.add(nxt[0])
            forward = bool(node[nxt[0], 0] == v)
            walk.append((nxt[0], forward))
            v = int(node[nxt[0], 1] if forward else node[nxt[0], 0])
        if len(walk) < len(pieces):
            raise InputError(
                f"{what}, expected one: their ends do not meet within the gap tolerance {gap:.3g}, "
                f"so they are not one chain"
            )
        if dict(walk)[0]:
            parts = [pieces[k][0] if forward else pieces[k][0][::-1] for k, forward in walk]
            return np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])
    raise AssertionError("an open chain is walked forwards from one of its two ends")  # pragma: no cover


def path_hint(layer_counts: dict[str, int], open_curves: dict[str, list[str]], path_layer: str) -> str:
    """What the drawing has instead of a path: its layers, the open polylines and LINEs on other
    layers, and the option that reads one of them."""
    layers = ", ".join(f"{name} ({n})" for name, n in sorted(layer_counts.items())) or "none"
    hint = f"; the drawing's layers (entities): {layers}"
    if open_curves:
        best = min(open_curves, key=lambda name: (len(open_curves[name]), name))
        shown = "; ".join(f"{len(v)} on {name} (e.g. {v[0]})" for name, v in sorted(open_curves.items())[:6])
        hint += f"; open polylines, LINEs, ARCs or SPLINEs on other layers: {shown}; try --path-layer {best}"
    else:
        hint += "; no open polyline or LINE on any layer: give --start X,Y --end X,Y"
    return hint
