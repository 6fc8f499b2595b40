"""Clearance of a curve: the minimum signed distance from the curve to every obstacle, where it
occurs and to which obstacle.

Two measurements. :func:`sampled_clearance` looks at a dense sampling of the curve (fast, but blind
between samples). :func:`certified_clearance` is exact for the continuous curve: the spline is cut
into Bezier segments by knot insertion, then a branch-and-bound over de Casteljau halves bounds
each sub-curve against each convex piece from below (convex-hull property) and from above (points
on the curve) until the bounds meet within the requested accuracy.

The lower bound (proved in :func:`certified_clearance`'s docstring) rests on one inequality: for a
convex piece C with support function ``h(n) = max_{v in C} n.v`` and any unit vector n,
``sd_C(x) >= n.x - h(n)`` for every point x, inside or outside C.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from splinesynth.errors import InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.distance import signed_distances
from splinesynth.geometry.obstacles import PackedObstacles
from splinesynth.geometry.penetration import obstacle_clearance
from splinesynth.geometry.piece_bounds import (
    _bezier_point,
    _box_gap,
    _nearest_piece,
    _piece_lower_bound,
    _piece_tables,
    _split_half,
)

DENSE_SAMPLES = 4001
RELATIVE_ACCURACY = 1e-9  # default accuracy of certified_clearance, times the scene diagonal
MAX_DEPTH = 60  # bisections of one Bezier segment: 2**-60 of a span is below rounding
SEED_SAMPLES = 9  # points per segment that seed the upper bound before the search


@dataclass(frozen=True)
class Clearance:
    """distance (negative: inside), the curve parameter and the obstacle index (-1: none).

    ``upper_bound`` is the signed distance of the curve point at ``parameter``, so the true
    minimum lies in ``[distance, upper_bound]`` when the clearance is certified (there ``distance``
    is a proven lower bound); a sampled clearance has ``upper_bound == distance``, and its
    ``distance`` may be above the true minimum.
    """

    distance: float
    parameter: float
    obstacle: int
    upper_bound: float = float("nan")


def sampled_clearance(curve: BSplineCurve, packed: PackedObstacles, samples: int = DENSE_SAMPLES) -> Clearance:
    """Minimum signed distance over ``samples`` parameters spread evenly over the curve's domain."""
    if packed.n_obstacles == 0:
        return Clearance(float("inf"), float("nan"), -1)
    u = curve.sample_parameters(samples)
    points = np.ascontiguousarray(curve.evaluate(u)[:, :2])
    per_piece = signed_distances(points, packed.vertices, packed.normals, packed.piece_start)
    piece_owner = np.repeat(np.arange(packed.n_obstacles), np.diff(packed.obstacle_start))
    k, j = np.unravel_index(int(np.argmin(per_piece)), per_piece.shape)
    d = float(per_piece[k, j])
    return Clearance(d, float(u[k]), int(piece_owner[j]), d)


# --------------------------------------------------------------------------- Bezier extraction


@njit(cache=True)
def insert_knot(knots: np.ndarray, control: np.ndarray, degree: int, u: float) -> tuple[np.ndarray, np.ndarray]:
    """Boehm's algorithm: the same curve with ``u`` inserted once into the knot vector.

    knots : (m,) clamped; control : (n+1, dim); knots[degree] <= u < knots[-1].
    Returns (m+1,) knots and (n+2, dim) control points (The NURBS Book, eq. 5.15): with s the span
    of u, points up to s-degree are kept, points s-degree+1..s become convex combinations
    ``(1-a) P[i-1] + a P[i]`` with ``a = (u - t_i) / (t_{i+degree} - t_i)``, the rest shift by one.
    """
    n = control.shape[0]
    dim = control.shape[1]
    s = np.searchsorted(knots, u, side="right") - 1
    new_knots = np.empty(knots.size + 1)
    new_knots[: s + 1] = knots[: s + 1]
    new_knots[s + 1] = u
    new_knots[s + 2 :] = knots[s + 1 :]
    new_control = np.empty((n + 1, dim))
    for i in range(s - degree + 1):
        new_control[i] = control[i]
    for i in range(s - degree + 1, s + 1):
        a = (u - knots[i]) / (knots[i + degree] - knots[i])
        for c in range(dim):
            new_control[i, c] = (1.0 - a) * control[i - 1, c] + a * control[i, c]
    for i in range(s + 1, n + 1):
        new_control[i] = control[i - 1]
    return new_knots, new_control


@njit(cache=True)
def _bezier_extract(knots: np.ndarray, control: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raise every interior knot to multiplicity ``degree`` by repeated Boehm insertion; then the
    control points hold one Bezier segment per nonempty knot interval, sharing end points."""
    order = degree + 1
    t = knots.copy()
    p = control.copy()
    n_segments = 1
    i = order
    stop = knots.size - order
    while i < stop:
        u = knots[i]
        m = 1
        while i + m < stop and knots[i + m] == u:
            m += 1
        for _ in range(degree - m):
            t, p = insert_knot(t, p, degree, u)
        n_segments += 1
        i += m
    segments = np.empty((n_segments, order, control.shape[1]))
    lo = np.empty(n_segments)
    hi = np.empty(n_segments)
    for j in range(n_segments):
        segments[j] = p[j * degree : j * degree + order]
        lo[j] = t[j * degree + degree]
        hi[j] = t[j * degree + order]
    return segments, lo, hi


def bezier_segments(curve: BSplineCurve) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The curve as Bezier segments, one per nonempty knot span.

    Returns ``segments : (S, order, dim)`` control points and ``lo, hi : (S,)``: segment j is the
    curve on ``[lo[j], hi[j]]``, with local parameter ``t = (u - lo[j]) / (hi[j] - lo[j])``.
    """
    return _bezier_extract(
        np.array(curve.knots, dtype=float), np.array(curve.control_points, dtype=float), curve.degree
    )


@njit(cache=True)
def _filter_pieces(
    control: np.ndarray,
    parent: np.ndarray,
    n_parent: int,
    out: np.ndarray,
    vertices: np.ndarray,
    normals: np.ndarray,
    support: np.ndarray,
    piece_start: np.ndarray,
    boxes: np.ndarray,
    threshold: float,
    lower: float,
) -> tuple[int, float, float]:
    """Bound the sub-curve ``control`` against the pieces ``parent[:n_parent]``; write the pieces
    whose lower bound is below ``threshold`` (best upper bound minus accuracy) into ``out``.
    Returns (kept count, min lower bound of the kept, min of ``lower`` and the dropped bounds)."""
    kept = 0
    node_lb = math.inf
    for q in range(n_parent):
        j = parent[q]
        gap = _box_gap(control, boxes[j])  # > 0: the sub-curve is outside, sd >= gap
        lb = gap
        if gap == 0.0 or gap < threshold:
            lb = _piece_lower_bound(control, vertices, normals, support, piece_start[j], piece_start[j + 1])
            if gap > 0.0:
                lb = max(lb, gap)
        if lb < threshold:
            out[kept] = j
            kept += 1
            node_lb = min(node_lb, lb)
        else:
            lower = min(lower, lb)
    return kept, node_lb, lower


# --------------------------------------------------------------------------- branch and bound


@njit(cache=True)
def _seed_upper_bound(
    segments: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    vertices: np.ndarray,
    normals: np.ndarray,
    piece_start: np.ndarray,
    pieces: np.ndarray,
) -> tuple[float, float, float, float]:
    """A first upper bound from SEED_SAMPLES points of every segment (against every piece), so
    the depth-first search prunes from its first step: (distance, parameter, x, y)."""
    ub, ub_u, ub_x, ub_y = math.inf, math.nan, 0.0, 0.0
    for s in range(segments.shape[0]):
        for i in range(SEED_SAMPLES):
            t = i / (SEED_SAMPLES - 1)
            x, y = _bezier_point(segments[s], t)  # exact control points at t = 0 and 1
            d, _ = _nearest_piece(x, y, vertices, normals, piece_start, pieces, pieces.size)
            if d < ub:
                ub, ub_u, ub_x, ub_y = d, lo[s] + t * (hi[s] - lo[s]), x, y
    return ub, ub_u, ub_x, ub_y


@njit(cache=True)
def _push(
    st_ctrl: np.ndarray,
    st_real: np.ndarray,
    st_int: np.ndarray,
    buffer: np.ndarray,
    top: int,
    buf_top: int,
    control: np.ndarray,
    a: float,
    b: float,
    lb: float,
    depth: int,
    pieces: np.ndarray,
    n: int,
) -> tuple[int, int]:
    """Push a sub-curve on the search stack: control points, parameter range [a, b], lower bound
    and depth, and its live pieces appended to ``buffer`` (the lists are stacked in the same
    order as the nodes, so popping a node frees the tail of the buffer)."""
    st_ctrl[top] = control
    st_real[top, 0], st_real[top, 1], st_real[top, 2] = a, b, lb
    st_int[top, 0], st_int[top, 1], st_int[top, 2] = depth, buf_top, n
    buffer[buf_top : buf_top + n] = pieces[:n]
    return top + 1, buf_top + n


@njit(cache=True)
def _certify(
    segments: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    vertices: np.ndarray,
    normals: np.ndarray,
    piece_start: np.ndarray,
    accuracy: float,
    max_depth: int,
) -> tuple[float, float, int, float, int]:
    """Depth-first branch and bound over the Bezier segments; returns (lower bound, parameter,
    piece, signed distance at that parameter, number of sub-curves split)."""
    n_seg, k = segments.shape[0], segments.shape[1]
    n_pieces = piece_start.size - 1
    support, boxes = _piece_tables(vertices, normals, piece_start)
    everything = np.arange(n_pieces)
    ub, ub_u, ub_x, ub_y = _seed_upper_bound(segments, lo, hi, vertices, normals, piece_start, everything)
    cap = n_seg + 2 * (max_depth + 2)  # each split leaves at most one sibling per depth behind
    st_ctrl = np.empty((cap, k, 2))
    st_real = np.empty((cap, 3))  # a, b, lower bound
    st_int = np.empty((cap, 3), dtype=np.int64)  # depth, list start, list length
    buffer = np.empty(cap * max(n_pieces, 1), dtype=np.int64)
    parent = np.empty(max(n_pieces, 1), dtype=np.int64)
    kept_l, kept_r = np.empty_like(parent), np.empty_like(parent)
    left, right = np.empty((k, 2)), np.empty((k, 2))
    lower = math.inf  # min over every dropped (sub-curve, piece) bound
    top = buf_top = 0
    for s in range(n_seg - 1, -1, -1):
        n_kept, lb, lower = _filter_pieces(
            segments[s],
            everything,
            n_pieces,
            kept_l,
            vertices,
            normals,
            support,
            piece_start,
            boxes,
            ub - accuracy,
            lower,
        )
        if n_kept:
            top, buf_top = _push(
                st_ctrl, st_real, st_int, buffer, top, buf_top, segments[s], lo[s], hi[s], lb, 0, kept_l, n_kept
            )
    splits = 0
    while top > 0:
        top -= 1
        a, b, lb = st_real[top, 0], st_real[top, 1], st_real[top, 2]
        depth, buf_top, n_active = st_int[top, 0], st_int[top, 1], st_int[top, 2]
        if lb >= ub - accuracy or depth >= max_depth:
            lower = min(lower, lb)
            continue
        parent[:n_active] = buffer[buf_top : buf_top + n_active]
        splits += 1
        _split_half(st_ctrl[top], left, right)
        mid = 0.5 * (a + b)
        d, _ = _nearest_piece(left[k - 1, 0], left[k - 1, 1], vertices, normals, piece_start, parent, n_active)
        if d < ub:
            ub, ub_u, ub_x, ub_y = d, mid, left[k - 1, 0], left[k - 1, 1]
        n_l, lb_l, lower = _filter_pieces(
            left, parent, n_active, kept_l, vertices, normals, support, piece_start, boxes, ub - accuracy, lower
        )
        n_r, lb_r, lower = _filter_pieces(
            right, parent, n_active, kept_r, vertices, normals, support, piece_start, boxes, ub - accuracy, lower
        )
        # the child with the smaller bound goes on top: it is searched next
        if lb_l > lb_r:
            if n_l:
                top, buf_top = _push(
                    st_ctrl, st_real, st_int, buffer, top, buf_top, left, a, mid, lb_l, depth + 1, kept_l, n_l
                )
            if n_r:
                top, buf_top = _push(
                    st_ctrl, st_real, st_int, buffer, top, buf_top, right, mid, b, lb_r, depth + 1, kept_r, n_r
                )
        else:
            if n_r:
                top, buf_top = _push(
                    st_ctrl, st_real, st_int, buffer, top, buf_top, right, mid, b, lb_r, depth + 1, kept_r, n_r
                )
            if n_l:
                top, buf_top = _push(
                    st_ctrl, st_real, st_int, buffer, top, buf_top, left, a, mid, lb_l, depth + 1, kept_l, n_l
                )
    # the point found is measured against every piece (the search only kept the relevant ones)
    d, piece = _nearest_piece(ub_x, ub_y, vertices, normals, piece_start, everything, n_pieces)
    return min(lower, d), ub_u, piece, d, splits


def scene_size(curve: BSplineCurve, packed: PackedObstacles) -> float:
    """Diagonal of the bounding box of the curve's control points and every obstacle vertex."""
    points = np.concatenate([np.asarray(curve.control_points)[:, :2], packed.vertices])
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def certified_clearance(curve: BSplineCurve, packed: PackedObstacles, accuracy: float | None = None) -> Clearance:
    """Exact minimum signed distance of the continuous planar curve to the obstacles.

    What is certified: ``distance`` is a lower bound, within ``accuracy``, of the minimum over
    the curve and the obstacles of the signed distance to an obstacle, the union of its convex
    pieces: outside it the distance to its nearest piece, inside it minus the distance to its
    boundary (the penetration depth, however the obstacle was cut into pieces). When the search
    over the pieces below proves the curve outside every piece (``distance > 0``) that is its
    answer; otherwise the curve may enter an obstacle, and ``penetration.obstacle_clearance``
    bounds the depth against whole obstacles (a piece's depth alone is no lower bound inside a
    union: a seam between two pieces is 0 deep in each of them).

    Method. Knot insertion (Boehm) turns every nonempty knot span into a Bezier segment. A
    depth-first branch and bound then halves segments by de Casteljau. For a sub-curve with control
    points ``Q_0..Q_d`` and a piece C it keeps

    * an upper bound: ``sd_C`` at points of the curve (segment ends, split points, seeds);
    * a lower bound: ``max over n in N of (min_k n.Q_k - h_C(n))``, where ``h_C(n) = max_{v in C} n.v``
      is C's support function and N holds the unit outward edge normals of C plus the unit vector
      from C's nearest point to the centroid of the Q_k (when that centroid is outside C); the
      distance between the bounding boxes of the Q_k and of C also bounds it from below.

    Proof of the lower bound. For any unit n and any point x, ``sd_C(x) >= n.x - h_C(n)``:
    outside C, with c the nearest point of C, ``sd_C(x) = |x - c| >= n.(x - c) >= n.x - h_C(n)``;
    inside, the disc of radius ``r = -sd_C(x)`` about x lies in C, so ``h_C(n) >= n.x + r``.
    The sub-curve lies in the convex hull of its control points (Bernstein weights are a partition
    of unity and nonnegative), where ``n.x >= min_k n.Q_k``. Both steps hold for every n, so the
    bound holds for the whole sub-curve. With the edge normals it is ``max_i min_k`` of the
    control points' offsets from the edge lines (the inside case); with the nearest-point direction
    it is the separating-axis gap (the outside case). As a sub-curve shrinks its control points
    approach its chord within O(h^2) and the chosen direction approaches the optimal one within
    O(h), so the gap to the true minimum closes like h^2 at a smooth minimum (like h where two
    edges of a piece are active at once, a V-shaped minimum, which bisection still resolves).

    Pruning. A (sub-curve, piece) pair is dropped once its lower bound reaches ``best upper bound -
    accuracy``; the search ends when nothing is left. The minimum over all dropped bounds is a
    proven lower bound of the true clearance and is what ``distance`` returns, so a certified
    ``distance >= t`` proves the whole curve keeps the clearance t; it is at least
    ``upper_bound - accuracy``. Segments are halved at most ``MAX_DEPTH`` times; a sub-curve still
    open there (only when ``accuracy`` is below rounding) widens the interval honestly instead.

    Parameters
    ----------
    curve : planar BSplineCurve of any order 2..10 (repeated knots and C0 spans allowed).
    packed : the obstacles' convex pieces; obstacle i owns pieces
        ``packed.obstacle_start[i]:packed.obstacle_start[i+1]``. The tolerance-grown
        ``packed.boxes`` are not used: exact piece boxes are computed here, a cull valid at any
        distance rather than only at distances below the tolerance.
    accuracy : absolute accuracy; default 1e-9 times the scene size (the diagonal of the bounding
        box of the control points and all obstacle vertices).

    Returns
    -------
    Clearance: ``distance <= true minimum <= upper_bound`` (up to rounding, ~1e-16 of the scene)
    with ``upper_bound - distance <= accuracy``; ``upper_bound`` is the signed distance of the curve
    point at ``parameter``, where the minimum occurs (the deepest point when negative), and
    ``obstacle`` the index of the obstacle nearest there (the one entered). Exact for obstacles
    whose pieces tile them (``Obstacle.from_polygon``); overlapping pieces can only deepen it.
    Each obstacle is measured on its own: where two obstacles overlap, the depth is the larger
    of the two depths, not the depth in their union.
    """
    if curve.dim != 2:
        raise InputError(f"certified clearance is planar: the curve has dimension {curve.dim}")
    if packed.n_obstacles == 0 or packed.piece_start[-1] == 0:
        return Clearance(float("inf"), float("nan"), -1, float("inf"))
    if accuracy is None:
        accuracy = RELATIVE_ACCURACY * scene_size(curve, packed)
    if not (math.isfinite(accuracy) and accuracy > 0.0):
        raise InputError(f"accuracy must be a positive finite number, got {accuracy}")
    segments, lo, hi = bezier_segments(curve)
    lower, parameter, piece, upper, _ = _certify(
        segments,
        lo,
        hi,
        np.ascontiguousarray(packed.vertices, dtype=float),
        np.ascontiguousarray(packed.normals, dtype=float),
        np.ascontiguousarray(packed.piece_start, dtype=np.int64),
        float(accuracy),
        MAX_DEPTH,
    )
    if lower <= 0.0 and np.any(np.diff(packed.obstacle_start) > 1):  # may enter a union of pieces
        lower, parameter, obstacle, upper = obstacle_clearance(segments, lo, hi, packed, float(accuracy), MAX_DEPTH)
        return Clearance(float(lower), float(parameter), int(obstacle), float(upper))
    obstacle = int(np.searchsorted(packed.obstacle_start, piece, side="right") - 1)
    return Clearance(float(lower), float(parameter), obstacle, float(upper))
