"""Waypoints (``[curve] through``): points a curve must pass, in order from start to end, within a
tolerance. Here the pure math: the polyline from the drawn path through them, the least-squares
control polygon whose curve passes them, the signed distance of a point to the obstacles (the
input check), and the certification of a finished curve (dense sampling plus a local
minimization on the continuous curve, independent of the kernel's samples)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve, make_knots
from splinesynth.geometry.obstacles import Obstacle

DENSE_PER_SPAN = 64  # certification samples per knot span (at least DENSE_MIN over the domain)
DENSE_MIN = 2048
THROUGH_WEIGHT = 1e3  # the fit's weight on a waypoint's row against a polyline sample's 1


@dataclass(frozen=True)
class WaypointHit:
    """How the continuous curve passes one waypoint: point (dim,), the certified distance from
    the curve (its closest point at parameter u not before the previous waypoint's)."""

    point: np.ndarray
    distance: float
    parameter: float


def through_polyline(path: np.ndarray, through: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path (m, dim) with the waypoints (w, dim) spliced in: each one at its nearest point's
    arc position on the path, never before the previous waypoint's (so they come in order).
    A chord (two vertices) becomes start, w1, ..., end. Returns (polyline, index of each waypoint)."""
    path = np.asarray(path, dtype=float)
    seg = np.diff(path, axis=0)
    length2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
    arc = np.r_[0.0, np.cumsum(np.sqrt(length2))]
    positions = []
    lowest = 0.0
    for w in through:
        along = np.clip(np.einsum("ij,ij->i", w - path[:-1], seg) / length2, 0.0, 1.0)
        not_before = np.clip((lowest - arc[:-1]) / np.sqrt(length2), 0.0, 1.0)  # only from the previous one on
        along = np.maximum(along, not_before)
        nearest = path[:-1] + along[:, None] * seg
        s = arc[:-1] + along * (arc[1:] - arc[:-1])
        gap = np.where(s >= lowest, np.linalg.norm(nearest - w, axis=1), np.inf)
        lowest = max(lowest, float(s[int(np.argmin(gap))]))
        positions.append(lowest)
    # vertices strictly inside (0, L) and the waypoints, by arc position (a waypoint before a tie)
    keys = [(float(s), 1, path[k]) for k, s in enumerate(arc[1:-1], start=1)]
    keys += [(s, 0, np.asarray(w, dtype=float)) for s, w in zip(positions, through)]
    order = sorted(range(len(keys)), key=lambda k: (keys[k][0], keys[k][1], k))
    points = [path[0]] + [keys[k][2] for k in order] + [path[-1]]
    index = np.array([1 + order.index(len(arc) - 2 + j) for j in range(len(through))], dtype=np.int64)
    return np.array(points), index


def fit_through(
    polyline: np.ndarray, index: np.ndarray, n_control: int, order: int, knots: str | np.ndarray = "clamped"
) -> np.ndarray:
    """Control points (n_control, dim) of the B-spline nearest the polyline (m, dim) in least
    squares that passes its vertices ``index`` (the waypoints): their rows weigh THROUGH_WEIGHT,
    so the curve passes them to about 1e-6 of its size when the control points suffice, and comes
    as near as it can when they do not. Parameters by arc length, ends fixed (as
    ``pipeline.routes.fit_control_polygon``)."""
    polyline = np.asarray(polyline, dtype=float)
    knot_vector = make_knots(knots, n_control, order)
    ends = polyline[[0, -1]]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))]
    if n_control == 2 or arc[-1] == 0.0:
        return np.linspace(ends[0], ends[1], n_control)
    frac = np.unique(np.r_[np.linspace(0.0, 1.0, max(200, 20 * n_control)), arc / arc[-1]])
    points = np.column_stack([np.interp(frac * arc[-1], arc, polyline[:, d]) for d in range(polyline.shape[1])])
    lo, hi = float(knot_vector[0]), float(knot_vector[-1])
    shape = BSplineCurve(np.zeros((n_control, polyline.shape[1])), order, knot_vector)
    rows = np.r_[lo + frac * (hi - lo), lo + arc[index] / arc[-1] * (hi - lo)]
    basis = shape.basis_matrix(np.clip(rows, lo, hi))
    targets = np.vstack([points, polyline[index]])
    weight = np.r_[np.ones(len(frac)), np.full(len(index), THROUGH_WEIGHT)][:, None]
    rhs = targets - basis[:, :1] @ ends[:1] - basis[:, -1:] @ ends[1:]
    inner = np.linalg.lstsq(weight * basis[:, 1:-1], weight * rhs, rcond=None)[0]
    return np.vstack([ends[:1], inner, ends[1:]])


def obstacle_distance(point: np.ndarray, obstacles: Sequence[Obstacle]) -> tuple[float, int]:
    """Signed distance from a point (dim,) to the nearest obstacle (negative inside one: the
    union of its convex pieces) and that obstacle's index (inf, -1 without obstacles)."""
    from splinesynth.geometry.distance import signed_distances, signed_distances_3d
    from splinesynth.geometry.obstacles import pack_obstacles

    point = np.asarray(point, dtype=float)
    packed = pack_obstacles(obstacles, 0.0, point.size)
    if packed.piece_obstacle.size == 0:
        return float("inf"), -1
    measure = signed_distances_3d if point.size == 3 else signed_distances
    distances = measure(point[None, :], packed.vertices, packed.normals, packed.piece_start)[0]
    piece = int(np.argmin(distances))
    return float(distances[piece]), int(packed.piece_obstacle[piece])


def _refine(curve: BSplineCurve, point: np.ndarray, lo: float, hi: float, guess: float) -> tuple[float, float]:
    """The local minimum of |C(u) - point| on [lo, hi] near ``guess`` (bounded Brent), as
    (distance, u); the guess itself when it is no worse."""
    from scipy.optimize import minimize_scalar

    def gap(u: float) -> float:
        return float(np.linalg.norm(curve.evaluate(np.array([u]))[0] - point))

    best = (gap(guess), guess)
    if hi > lo:
        found = minimize_scalar(gap, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13 * (hi - lo + 1.0)})
        if found.fun < best[0]:
            best = (float(found.fun), float(found.x))
    return best


def waypoint_hits(curve: BSplineCurve, through: np.ndarray) -> tuple[WaypointHit, ...]:
    """Certify how the continuous curve passes each waypoint (w, dim), in order: the closest
    point of the curve at a parameter not before the previous waypoint's, found on a dense
    sampling (DENSE_PER_SPAN per knot span) and refined between its neighbouring samples."""
    a, b = curve.domain
    spans = max(1, int(np.unique(curve.knots).size) - 1)
    u = np.linspace(a, b, max(DENSE_MIN, DENSE_PER_SPAN * spans + 1))
    points = curve.evaluate(u)
    hits: list[WaypointHit] = []
    first = 0
    for w in np.asarray(through, dtype=float).reshape(-1, curve.dim):
        gaps = np.linalg.norm(points[first:] - w, axis=1)
        i = first + int(np.argmin(gaps))
        lo = max(u[max(i - 1, first)], hits[-1].parameter if hits else a)
        distance, at = _refine(curve, w, lo, u[min(i + 1, u.size - 1)], max(float(u[i]), lo))
        hits.append(WaypointHit(w.copy(), distance, at))
        first = i
    return tuple(hits)


def missed(hits: Sequence[WaypointHit], tolerance: float) -> list[tuple[int, WaypointHit]]:
    """The waypoints (1-based index, hit) the curve passes farther than ``tolerance`` from."""
    return [(j, h) for j, h in enumerate(hits, start=1) if not h.distance <= tolerance]


def point_text(p: np.ndarray | Sequence[float]) -> str:
    """A point for a message: ``(3, 4.5)``."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in p) + ")"
