"""Penetration depth: the signed distance of a planar curve to whole obstacles, honest inside them.

An obstacle made of several convex pieces is their union U. Outside U its signed distance is the
smallest distance to a piece, ``min_j sd_Cj``, which is what the search over the pieces
(``clearance.py``) bounds. Inside U it is minus the distance to U's boundary, and that is deeper
than any single piece says (a point on the seam between two pieces is 0 deep in each of them):
``sd_U(x) <= min_j sd_Cj(x)`` there, so the per-piece minimum is no lower bound inside. Here the
boundary of U is made of the parts of the pieces' edges that no other piece of the obstacle covers
(:func:`union_boundaries`), and a branch and bound over whole obstacles bounds, for a sub-curve with
control points Q_k, ``sd_U >= min_j lb_Cj`` when that is positive (the sub-curve is outside every
piece), else ``sd_U >= -min_e max_k |Q_k - e|`` over the boundary segments e (the distance to a
segment is convex, so over the hull of the Q_k it is largest at a Q_k, and ``sd_U(x) >=
-dist(x, boundary)`` for every x, inside or outside).
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from numba import njit

from splinesynth.geometry.distance import convex_signed_distance
from splinesynth.geometry.obstacles import PackedObstacles
from splinesynth.geometry.piece_bounds import (
    _bezier_point,
    _box_gap,
    _piece_lower_bound,
    _piece_tables,
    _split_half,
)

SEED_SAMPLES = 9  # points per segment that seed the upper bound before the search
SEAM_SLACK = 1e-9  # times the obstacles' diagonal: how far apart two pieces' edges still make a seam


def _covered_interval(p0: np.ndarray, p1: np.ndarray, piece: np.ndarray, slack: float) -> tuple[float, float]:
    """The parameter interval [t0, t1] of the segment p0 + t (p1 - p0), t in [0, 1], that lies in
    the convex ``piece`` (counter-clockwise (p, 2)) grown by ``slack`` (Liang-Barsky); t0 > t1: none."""
    t0, t1 = 0.0, 1.0
    d = p1 - p0
    for i in range(len(piece)):
        a, b = piece[i], piece[(i + 1) % len(piece)]
        edge = b - a
        n = np.array([edge[1], -edge[0]]) / math.hypot(edge[0], edge[1])  # outward for counter-clockwise
        offset = float(n @ (p0 - a)) - slack  # <= 0 inside
        rate = float(n @ d)
        if rate == 0.0:
            if offset > 0.0:
                return 1.0, 0.0
        elif rate > 0.0:
            t1 = min(t1, -offset / rate)
        else:
            t0 = max(t0, -offset / rate)
    return t0, t1


def union_boundaries(packed: PackedObstacles, slack: float) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of every obstacle of several pieces, as segments: the parts of its pieces'
    edges that lie in no other of its pieces grown by ``slack`` (so a seam two pieces share, even
    through a T-junction, is dropped; a cover shorter than a few ``slack`` is a neighbour's corner
    touching the edge, not a seam, and is kept). Exact for pieces that tile the obstacle (what
    ``Obstacle.from_polygon`` makes); for overlapping pieces a boundary part shared by two of them
    may be dropped too, which only makes the depth bound deeper (still a lower bound).

    Returns ``segments (E, 4)`` (x0, y0, x1, y1) and ``start (O+1,)``: obstacle i owns segments
    ``start[i]:start[i+1]`` (none for an obstacle of one piece: its pieces' distance is exact)."""
    segments: list[tuple[float, float, float, float]] = []
    start = [0]
    pieces = [packed.vertices[a:b] for a, b in zip(packed.piece_start[:-1], packed.piece_start[1:])]
    boxes = np.array([np.r_[p.min(axis=0), p.max(axis=0)] for p in pieces]).reshape(-1, 4)
    for o in range(packed.n_obstacles):
        mine = range(int(packed.obstacle_start[o]), int(packed.obstacle_start[o + 1]))
        if len(mine) > 1:
            for j in mine:
                others = [k for k in mine if k != j]
                for i in range(len(pieces[j])):
                    p0, p1 = pieces[j][i], pieces[j][(i + 1) % len(pieces[j])]
                    low, high = np.minimum(p0, p1) - slack, np.maximum(p0, p1) + slack
                    near = [k for k in others if np.all(boxes[k, :2] <= high) and np.all(boxes[k, 2:] >= low)]
                    covered = sorted(_covered_interval(p0, p1, pieces[k], slack) for k in near)
                    keep_from = 0.0
                    length = float(np.linalg.norm(p1 - p0))
                    for t0, t1 in [*covered, (1.0, 1.0)]:
                        if t0 > t1 or 0.0 < (t1 - t0) * length <= 4.0 * slack:
                            continue  # not covered, or a neighbour's corner grazing it: still boundary
                        if (t0 - keep_from) * length > slack:
                            a, b = p0 + keep_from * (p1 - p0), p0 + t0 * (p1 - p0)
                            segments.append((a[0], a[1], b[0], b[1]))
                        keep_from = max(keep_from, t1)
        start.append(len(segments))
    return np.asarray(segments, dtype=float).reshape(-1, 4), np.asarray(start, dtype=np.int64)


_BOUNDARIES: dict[int, tuple[weakref.ref[np.ndarray], float, tuple[np.ndarray, np.ndarray]]] = {}


def _cached_boundaries(packed: PackedObstacles, slack: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`union_boundaries`, kept while the packed arrays live: the guarantee measures many
    curves against one scene (the slack is a constant of the scene)."""
    key = id(packed.vertices)
    held = _BOUNDARIES.get(key)
    if held is None or held[0]() is not packed.vertices or held[1] != slack:
        held = (weakref.ref(packed.vertices), slack, union_boundaries(packed, slack))
        _BOUNDARIES[key] = held
        weakref.finalize(packed.vertices, _BOUNDARIES.pop, key, None)
    return held[2]


@njit(cache=True)
def _segment_distance(px: float, py: float, seg: np.ndarray) -> float:
    """Distance from (px, py) to the segment seg = (x0, y0, x1, y1)."""
    ex, ey = seg[2] - seg[0], seg[3] - seg[1]
    dx, dy = px - seg[0], py - seg[1]
    e2 = ex * ex + ey * ey
    t = 0.0 if e2 == 0.0 else min(max((dx * ex + dy * ey) / e2, 0.0), 1.0)
    return math.hypot(dx - t * ex, dy - t * ey)


@njit(cache=True)
def _obstacle_lower_bound(
    control: np.ndarray,
    o: int,
    vertices: np.ndarray,
    normals: np.ndarray,
    support: np.ndarray,
    piece_start: np.ndarray,
    obstacle_start: np.ndarray,
    boxes: np.ndarray,
    bounds: np.ndarray,
    bound_start: np.ndarray,
    threshold: float,
) -> float:
    """Lower bound of obstacle o's signed distance over the hull of ``control`` (see the module
    docstring); bounds that already reach ``threshold`` are not refined."""
    l1 = math.inf
    for j in range(obstacle_start[o], obstacle_start[o + 1]):
        gap = _box_gap(control, boxes[j])
        lb = gap
        if gap == 0.0 or gap < threshold:
            lb = _piece_lower_bound(control, vertices, normals, support, piece_start[j], piece_start[j + 1])
            if gap > 0.0:
                lb = max(lb, gap)
        l1 = min(l1, lb)
    if l1 > 0.0 or bound_start[o + 1] == bound_start[o]:
        return l1
    nearest = math.inf
    for e in range(bound_start[o], bound_start[o + 1]):
        farthest = 0.0
        for r in range(control.shape[0]):
            farthest = max(farthest, _segment_distance(control[r, 0], control[r, 1], bounds[e]))
        nearest = min(nearest, farthest)
    return -nearest


@njit(cache=True)
def _scene_lower_bound(
    control: np.ndarray,
    vertices: np.ndarray,
    normals: np.ndarray,
    support: np.ndarray,
    piece_start: np.ndarray,
    obstacle_start: np.ndarray,
    boxes: np.ndarray,
    bounds: np.ndarray,
    bound_start: np.ndarray,
    threshold: float,
) -> float:
    """The least of the obstacles' lower bounds over the hull of ``control``."""
    lb = math.inf
    for o in range(obstacle_start.size - 1):
        lb = min(
            lb,
            _obstacle_lower_bound(
                control, o, vertices, normals, support, piece_start, obstacle_start, boxes, bounds, bound_start,
                threshold,
            ),
        )  # fmt: skip
    return lb


@njit(cache=True)
def _obstacle_distance(
    px: float,
    py: float,
    o: int,
    vertices: np.ndarray,
    normals: np.ndarray,
    piece_start: np.ndarray,
    obstacle_start: np.ndarray,
    bounds: np.ndarray,
    bound_start: np.ndarray,
) -> float:
    """Signed distance of (px, py) to obstacle o: to its nearest piece outside, minus the distance
    to its boundary segments inside."""
    d = math.inf
    for j in range(obstacle_start[o], obstacle_start[o + 1]):
        d = min(d, convex_signed_distance(px, py, vertices, normals, piece_start[j], piece_start[j + 1]))
    if d > 0.0 or bound_start[o + 1] == bound_start[o]:
        return d
    nearest = math.inf
    for e in range(bound_start[o], bound_start[o + 1]):
        nearest = min(nearest, _segment_distance(px, py, bounds[e]))
    return -nearest


@njit(cache=True)
def _scene_distance(
    px: float,
    py: float,
    vertices: np.ndarray,
    normals: np.ndarray,
    piece_start: np.ndarray,
    obstacle_start: np.ndarray,
    bounds: np.ndarray,
    bound_start: np.ndarray,
) -> tuple[float, int]:
    """Min signed distance of a point over the obstacles and the obstacle attaining it."""
    best, arg = math.inf, -1
    for o in range(obstacle_start.size - 1):
        d = _obstacle_distance(px, py, o, vertices, normals, piece_start, obstacle_start, bounds, bound_start)
        if d < best:
            best, arg = d, o
    return best, arg


@njit(cache=True)
def _certify_obstacles(
    segments: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    vertices: np.ndarray,
    normals: np.ndarray,
    piece_start: np.ndarray,
    obstacle_start: np.ndarray,
    bounds: np.ndarray,
    bound_start: np.ndarray,
    accuracy: float,
    max_depth: int,
) -> tuple[float, float, int, float]:
    """Depth-first branch and bound over the Bezier segments against whole obstacles; returns
    (lower bound, parameter, obstacle, signed distance at that parameter)."""
    n_seg, k = segments.shape[0], segments.shape[1]
    support, boxes = _piece_tables(vertices, normals, piece_start)
    tables = (vertices, normals, piece_start, obstacle_start, bounds, bound_start)
    bound_tables = (vertices, normals, support, piece_start, obstacle_start, boxes, bounds, bound_start)
    ub, ub_u, ub_x, ub_y = math.inf, math.nan, 0.0, 0.0
    for s in range(n_seg):
        for i in range(SEED_SAMPLES):
            t = i / (SEED_SAMPLES - 1)
            x, y = _bezier_point(segments[s], t)
            d, _ = _scene_distance(x, y, *tables)
            if d < ub:
                ub, ub_u, ub_x, ub_y = d, lo[s] + t * (hi[s] - lo[s]), x, y
    cap = n_seg + 2 * (max_depth + 2)
    st_ctrl = np.empty((cap, k, 2))
    st_real = np.empty((cap, 3))  # a, b, lower bound
    st_depth = np.empty(cap, dtype=np.int64)
    left, right = np.empty((k, 2)), np.empty((k, 2))
    lower = math.inf
    top = 0
    for s in range(n_seg - 1, -1, -1):
        st_ctrl[top] = segments[s]
        st_real[top, 0], st_real[top, 1], st_real[top, 2] = lo[s], hi[s], -math.inf
        st_depth[top] = 0
        top += 1
    while top > 0:
        top -= 1
        a, b, lb = st_real[top, 0], st_real[top, 1], st_real[top, 2]
        depth = st_depth[top]
        if lb == -math.inf:  # a segment not bounded yet
            lb = _scene_lower_bound(st_ctrl[top], *bound_tables, ub - accuracy)
        if lb >= ub - accuracy or depth >= max_depth:
            lower = min(lower, lb)
            continue
        _split_half(st_ctrl[top], left, right)
        mid = 0.5 * (a + b)
        d, _ = _scene_distance(left[k - 1, 0], left[k - 1, 1], *tables)
        if d < ub:
            ub, ub_u, ub_x, ub_y = d, mid, left[k - 1, 0], left[k - 1, 1]
        lb_l = _scene_lower_bound(left, *bound_tables, ub - accuracy)
        lb_r = _scene_lower_bound(right, *bound_tables, ub - accuracy)
        # the child with the smaller bound goes on top: it is searched next
        order = (
            ((right, mid, b, lb_r), (left, a, mid, lb_l))
            if lb_l <= lb_r
            else ((left, a, mid, lb_l), (right, mid, b, lb_r))
        )
        for control, ca, cb, clb in order:
            if clb >= ub - accuracy:
                lower = min(lower, clb)
                continue
            st_ctrl[top] = control
            st_real[top, 0], st_real[top, 1], st_real[top, 2] = ca, cb, clb
            st_depth[top] = depth + 1
            top += 1
    d, obstacle = _scene_distance(ub_x, ub_y, *tables)
    return min(lower, d), ub_u, obstacle, d


def obstacle_clearance(
    segments: np.ndarray, lo: np.ndarray, hi: np.ndarray, packed: PackedObstacles, accuracy: float, max_depth: int
) -> tuple[float, float, int, float]:
    """Certified minimum signed distance of the Bezier segments ``(S, order, 2)`` on ``[lo, hi]``
    to whole obstacles (inside: minus the depth below the obstacle's boundary, see the module
    docstring): (lower bound, parameter, obstacle, signed distance at the parameter), the true
    minimum between the first and the last, within ``accuracy``."""
    extent = packed.vertices.max(axis=0) - packed.vertices.min(axis=0)
    bounds, bound_start = _cached_boundaries(packed, SEAM_SLACK * float(np.linalg.norm(extent)))
    return _certify_obstacles(
        segments,
        lo,
        hi,
        np.ascontiguousarray(packed.vertices, dtype=float),
        np.ascontiguousarray(packed.normals, dtype=float),
        np.ascontiguousarray(packed.piece_start, dtype=np.int64),
        np.ascontiguousarray(packed.obstacle_start, dtype=np.int64),
        bounds,
        bound_start,
        float(accuracy),
        max_depth,
    )
