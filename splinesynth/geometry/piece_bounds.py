"""Bounds of the signed distance to one convex piece, over the control points' hull of a planar
Bezier (sub-)curve and at points of it, shared by the clearance searches (``clearance.py`` over
the pieces, ``penetration.py`` over whole obstacles). The inequality behind every lower bound:
for a convex piece C with support function ``h(n) = max_{v in C} n.v`` and any unit vector n,
``sd_C(x) >= n.x - h(n)`` for every point x, inside or outside C (proved in
:func:`clearance.certified_clearance`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from splinesynth.geometry.distance import convex_signed_distance


@njit(cache=True)
def _piece_tables(vertices: np.ndarray, normals: np.ndarray, piece_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per edge i the support value ``max_v n_i.v`` over its piece's vertices (equal to n_i.v_i for
    a convex piece; the max keeps the bound sound should rounding make a piece slightly
    nonconvex), and per piece its exact bounding box (xmin, ymin, xmax, ymax)."""
    n_pieces = piece_start.size - 1
    support = np.empty(vertices.shape[0])
    boxes = np.empty((n_pieces, 4))
    for j in range(n_pieces):
        s0, s1 = piece_start[j], piece_start[j + 1]
        boxes[j, 0] = boxes[j, 1] = math.inf
        boxes[j, 2] = boxes[j, 3] = -math.inf
        for i in range(s0, s1):
            boxes[j, 0] = min(boxes[j, 0], vertices[i, 0])
            boxes[j, 1] = min(boxes[j, 1], vertices[i, 1])
            boxes[j, 2] = max(boxes[j, 2], vertices[i, 0])
            boxes[j, 3] = max(boxes[j, 3], vertices[i, 1])
            h = -math.inf
            for v in range(s0, s1):
                h = max(h, normals[i, 0] * vertices[v, 0] + normals[i, 1] * vertices[v, 1])
            support[i] = h
    return support, boxes


@njit(cache=True)
def _away_direction(
    px: float, py: float, vertices: np.ndarray, normals: np.ndarray, s0: int, s1: int
) -> tuple[bool, float, float]:
    """Unit vector from the nearest point of the convex piece to (px, py); False when inside."""
    max_offset = -math.inf
    best = math.inf
    bx = by = 0.0
    for i in range(s0, s1):
        vx, vy = vertices[i, 0], vertices[i, 1]
        dx, dy = px - vx, py - vy
        offset = normals[i, 0] * dx + normals[i, 1] * dy
        max_offset = max(max_offset, offset)
        if offset > 0.0:
            j = i + 1 if i + 1 < s1 else s0
            ex, ey = vertices[j, 0] - vx, vertices[j, 1] - vy
            along = min(max((dx * ex + dy * ey) / (ex * ex + ey * ey), 0.0), 1.0)
            qx, qy = dx - along * ex, dy - along * ey
            d2 = qx * qx + qy * qy
            if d2 < best:
                best, bx, by = d2, qx, qy
    if max_offset <= 0.0 or best == 0.0:
        return False, 0.0, 0.0
    r = math.sqrt(best)
    return True, bx / r, by / r


@njit(cache=True)
def _support_gap(control: np.ndarray, nx: float, ny: float, h: float) -> float:
    """``min_k n.Q_k - h``: below ``n.x - h(n)`` for every x in the control points' hull."""
    m = math.inf
    for r in range(control.shape[0]):
        m = min(m, nx * control[r, 0] + ny * control[r, 1])
    return m - h


@njit(cache=True)
def _piece_lower_bound(
    control: np.ndarray, vertices: np.ndarray, normals: np.ndarray, support: np.ndarray, s0: int, s1: int
) -> float:
    """Lower bound of the signed distance to the piece over the hull of ``control``: the best
    separating-axis gap over the piece's edge normals and the direction from the piece's nearest
    point to the control points' centroid (the bound is valid for any direction; these are the
    ones that make it tight as the sub-curve shrinks)."""
    best = -math.inf
    for i in range(s0, s1):
        best = max(best, _support_gap(control, normals[i, 0], normals[i, 1], support[i]))
    k = control.shape[0]
    cx = cy = 0.0
    for r in range(k):
        cx += control[r, 0]
        cy += control[r, 1]
    outside, dx, dy = _away_direction(cx / k, cy / k, vertices, normals, s0, s1)
    if outside:
        h = -math.inf
        for v in range(s0, s1):
            h = max(h, dx * vertices[v, 0] + dy * vertices[v, 1])
        best = max(best, _support_gap(control, dx, dy, h))
    return best


@njit(cache=True)
def _box_gap(control: np.ndarray, box: np.ndarray) -> float:
    """Distance between the control points' bounding box and a piece's box, 0 if they overlap.
    When positive the sub-curve is outside the piece and the gap bounds its distance from below;
    0 says nothing (a signed distance can be negative)."""
    xmin = ymin = math.inf
    xmax = ymax = -math.inf
    for r in range(control.shape[0]):
        xmin, xmax = min(xmin, control[r, 0]), max(xmax, control[r, 0])
        ymin, ymax = min(ymin, control[r, 1]), max(ymax, control[r, 1])
    gx = max(box[0] - xmax, xmin - box[2], 0.0)
    gy = max(box[1] - ymax, ymin - box[3], 0.0)
    return math.sqrt(gx * gx + gy * gy)


# --------------------------------------------------------------------------- curve points


@njit(cache=True)
def _split_half(control: np.ndarray, left: np.ndarray, right: np.ndarray) -> None:
    """de Casteljau at t = 1/2: the two halves' control points (left[-1] == right[0] is on the curve)."""
    k = control.shape[0]
    work = control.copy()
    for level in range(k):
        left[level] = work[0]
        right[k - 1 - level] = work[k - 1 - level]
        for r in range(k - 1 - level):
            work[r] = 0.5 * (work[r] + work[r + 1])


@njit(cache=True)
def _bezier_point(control: np.ndarray, t: float) -> tuple[float, float]:
    """de Casteljau evaluation of a planar Bezier segment at local parameter t."""
    work = control.copy()
    k = control.shape[0]
    for level in range(1, k):
        for r in range(k - level):
            work[r] = (1.0 - t) * work[r] + t * work[r + 1]
    return work[0, 0], work[0, 1]


@njit(cache=True)
def _nearest_piece(
    px: float, py: float, vertices: np.ndarray, normals: np.ndarray, piece_start: np.ndarray, pieces: np.ndarray, n: int
) -> tuple[float, int]:
    """Min signed distance of a point over ``pieces[:n]`` and the piece attaining it."""
    best, arg = math.inf, -1
    for q in range(n):
        j = pieces[q]
        d = convex_signed_distance(px, py, vertices, normals, piece_start[j], piece_start[j + 1])
        if d < best:
            best, arg = d, j
    return best, arg
