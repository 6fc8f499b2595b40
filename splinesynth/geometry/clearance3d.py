"""Clearance in 3D: the exact minimum signed distance of a spatial curve or a tensor-product
B-spline surface to solid obstacles (convex polytope pieces), where it occurs and to which obstacle.

The method is the planar one of :mod:`clearance` (read its :func:`certified_clearance` for the
proof), with Bezier patches in place of segments: a patch's control net is stored as a
``(ku, kv * 3)`` array (row i holds the points P[i, 0..kv-1]), so a curve segment is the case
``kv = 1`` and one branch-and-bound kernel serves both. The convex-hull property holds for a net
as for a polygon (tensor Bernstein weights are nonnegative and sum to one), and the support-
function inequality ``sd_C(x) >= n.x - h_C(n)`` holds for any unit n in 3D with the same proof
(a ball in place of a disc), so ``max over n in N of (min_k n.Q_k - h_C(n))`` bounds the signed
distance over a patch from below; N holds the piece's face normals and the direction from its
nearest point to the centroid of the net.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from splinesynth.errors import InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import (
    DENSE_SAMPLES,
    MAX_DEPTH,
    RELATIVE_ACCURACY,
    SEED_SAMPLES,
    Clearance,
    _bezier_extract,
    _split_half,
    bezier_segments,
)
from splinesynth.geometry.distance import polytope_nearest_offset, polytope_signed_distance, signed_distances_3d
from splinesynth.geometry.obstacles import Obstacle, PackedObstacles, pack_obstacles
from splinesynth.geometry.surface import BSplineSurface


@dataclass(frozen=True)
class SurfaceClearance:
    """distance (negative: inside; a proven lower bound), the parameters (u, v) where the minimum
    occurs, the obstacle index (-1: none) and ``upper_bound``, the signed distance of the surface
    point at (u, v): the true minimum lies in ``[distance, upper_bound]``."""

    distance: float
    u: float
    v: float
    obstacle: int
    upper_bound: float = float("nan")


def sampled_clearance_3d(curve: BSplineCurve, packed: PackedObstacles, samples: int = DENSE_SAMPLES) -> Clearance:
    """Minimum signed distance over ``samples`` parameters spread evenly over a spatial curve."""
    _check_solid(packed)
    if packed.n_obstacles == 0 or packed.piece_start[-1] == 0:
        return Clearance(float("inf"), float("nan"), -1)
    u = curve.sample_parameters(samples)
    points = np.ascontiguousarray(curve.evaluate(u), dtype=float)
    per_piece = signed_distances_3d(points, packed.vertices, packed.normals, packed.piece_start)
    k, j = np.unravel_index(int(np.argmin(per_piece)), per_piece.shape)
    d = float(per_piece[k, j])
    return Clearance(d, float(u[k]), int(packed.piece_obstacle[j]), d)


# --------------------------------------------------------------------------- bounds per piece


@njit(cache=True)
def _piece_tables(corners: np.ndarray, planes: np.ndarray, piece_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle the support value ``max_v n_t.v`` over its piece's corners (its plane offset
    for an exactly convex piece; the max keeps the bound sound under rounding), and per piece its
    exact bounding box (xmin, ymin, zmin, xmax, ymax, zmax)."""
    n_pieces = piece_start.size - 1
    support = np.empty(planes.shape[0])
    boxes = np.empty((n_pieces, 6))
    for j in range(n_pieces):
        r0, r1 = 3 * piece_start[j], 3 * piece_start[j + 1]
        for c in range(3):
            boxes[j, c] = math.inf
            boxes[j, 3 + c] = -math.inf
            for r in range(r0, r1):
                boxes[j, c] = min(boxes[j, c], corners[r, c])
                boxes[j, 3 + c] = max(boxes[j, 3 + c], corners[r, c])
        for t in range(piece_start[j], piece_start[j + 1]):
            h = -math.inf
            for r in range(r0, r1):
                h = max(h, planes[t, 0] * corners[r, 0] + planes[t, 1] * corners[r, 1] + planes[t, 2] * corners[r, 2])
            support[t] = h
    return support, boxes


@njit(cache=True)
def _support_gap(net: np.ndarray, nx: float, ny: float, nz: float, h: float) -> float:
    """``min_k n.Q_k - h`` over the net's points: below ``n.x - h`` on the net's hull."""
    m = math.inf
    for i in range(net.shape[0]):
        for c in range(0, net.shape[1], 3):
            m = min(m, nx * net[i, c] + ny * net[i, c + 1] + nz * net[i, c + 2])
    return m - h


@njit(cache=True)
def _piece_lower_bound(
    net: np.ndarray, corners: np.ndarray, planes: np.ndarray, support: np.ndarray, t0: int, t1: int
) -> float:
    """Lower bound of the signed distance to the piece (triangles t0..t1-1) over the hull of the
    net: the best support gap over the face normals (tight inside and near a face) and the unit
    direction from the piece's nearest point to the net's centroid (the separating axis outside,
    tight near an edge or a vertex)."""
    best = -math.inf
    for t in range(t0, t1):
        best = max(best, _support_gap(net, planes[t, 0], planes[t, 1], planes[t, 2], support[t]))
    cx = cy = cz = 0.0
    count = 0
    for i in range(net.shape[0]):
        for c in range(0, net.shape[1], 3):
            cx, cy, cz = cx + net[i, c], cy + net[i, c + 1], cz + net[i, c + 2]
            count += 1
    d, ox, oy, oz = polytope_nearest_offset(cx / count, cy / count, cz / count, corners, planes, t0, t1)
    norm = math.sqrt(ox * ox + oy * oy + oz * oz)
    if d > 0.0 and norm > 0.0:
        ox, oy, oz = ox / norm, oy / norm, oz / norm
        h = -math.inf
        for r in range(3 * t0, 3 * t1):
            h = max(h, ox * corners[r, 0] + oy * corners[r, 1] + oz * corners[r, 2])
        best = max(best, _support_gap(net, ox, oy, oz, h))
    return best


@njit(cache=True)
def _box_gap(net: np.ndarray, box: np.ndarray) -> float:
    """Distance between the net's bounding box and a piece's box (0 if they overlap): a lower
    bound of the distance when positive, nothing when 0."""
    total = 0.0
    for c in range(3):
        lo, hi = math.inf, -math.inf
        for i in range(net.shape[0]):
            for q in range(c, net.shape[1], 3):
                lo, hi = min(lo, net[i, q]), max(hi, net[i, q])
        g = max(box[c] - hi, lo - box[3 + c], 0.0)
        total += g * g
    return math.sqrt(total)


@njit(cache=True)
def _filter_pieces(
    net: np.ndarray,
    parent: np.ndarray,
    n_parent: int,
    out: np.ndarray,
    corners: np.ndarray,
    planes: np.ndarray,
    support: np.ndarray,
    piece_start: np.ndarray,
    boxes: np.ndarray,
    threshold: float,
    lower: float,
) -> tuple[int, float, float]:
    """Bound the patch against the pieces ``parent[:n_parent]``; write those whose bound is below
    ``threshold`` into ``out``. Returns (kept count, min bound of the kept, min of ``lower`` and
    the dropped bounds)."""
    kept = 0
    node_lb = math.inf
    for q in range(n_parent):
        j = parent[q]
        gap = _box_gap(net, boxes[j])  # > 0: the patch is outside the piece, sd >= gap
        lb = gap
        if gap == 0.0 or gap < threshold:
            lb = _piece_lower_bound(net, corners, planes, support, piece_start[j], piece_start[j + 1])
            if gap > 0.0:
                lb = max(lb, gap)
        if lb < threshold:
            out[kept] = j
            kept += 1
            node_lb = min(node_lb, lb)
        else:
            lower = min(lower, lb)
    return kept, node_lb, lower


# --------------------------------------------------------------------------- patch points


@njit(cache=True)
def _net_point(net: np.ndarray, s: float, t: float) -> tuple[float, float, float]:
    """Tensor de Casteljau: the patch point at local parameters (s along rows, t along columns)."""
    ku, kv = net.shape[0], net.shape[1] // 3
    work = net.copy()
    for level in range(1, ku):
        for r in range(ku - level):
            work[r] = (1.0 - s) * work[r] + s * work[r + 1]
    row = work[0].reshape((kv, 3))
    for level in range(1, kv):
        for r in range(kv - level):
            row[r] = (1.0 - t) * row[r] + t * row[r + 1]
    return row[0, 0], row[0, 1], row[0, 2]


@njit(cache=True)
def _split(net: np.ndarray, along_u: bool, first: np.ndarray, second: np.ndarray) -> None:
    """Halve the patch in u (rows: the net as a curve of whole rows) or in v (every row as a
    curve of points), by the planar module's de Casteljau halving."""
    if along_u:
        _split_half(net, first, second)
        return
    kv = net.shape[1] // 3
    for i in range(net.shape[0]):
        _split_half(net[i].reshape((kv, 3)), first[i].reshape((kv, 3)), second[i].reshape((kv, 3)))


@njit(cache=True)
def _polygon_length(net: np.ndarray, along_u: bool) -> float:
    """Longest control polygon of the net along u (its columns) or along v (its rows)."""
    ku, kv = net.shape[0], net.shape[1] // 3
    lines, steps = (kv, ku) if along_u else (ku, kv)
    longest = 0.0
    for a in range(lines):
        length = 0.0
        for b in range(1, steps):
            i0, c0, i1, c1 = (b - 1, 3 * a, b, 3 * a) if along_u else (a, 3 * b - 3, a, 3 * b)
            d2 = 0.0
            for c in range(3):
                d2 += (net[i1, c1 + c] - net[i0, c0 + c]) ** 2
            length += math.sqrt(d2)
        longest = max(longest, length)
    return longest


@njit(cache=True)
def _nearest_piece(
    x: float,
    y: float,
    z: float,
    corners: np.ndarray,
    planes: np.ndarray,
    piece_start: np.ndarray,
    pieces: np.ndarray,
    n: int,
) -> tuple[float, int]:
    """Min signed distance of a point over ``pieces[:n]`` and the piece attaining it."""
    best, arg = math.inf, -1
    for q in range(n):
        j = pieces[q]
        d = polytope_signed_distance(x, y, z, corners, planes, piece_start[j], piece_start[j + 1])
        if d < best:
            best, arg = d, j
    return best, arg


# --------------------------------------------------------------------------- branch and bound


@njit(cache=True)
def _push(
    st_net: np.ndarray,
    st_real: np.ndarray,
    st_int: np.ndarray,
    buffer: np.ndarray,
    top: int,
    buf_top: int,
    net: np.ndarray,
    box: np.ndarray,
    lb: float,
    du: int,
    dv: int,
    pieces: np.ndarray,
    n: int,
) -> tuple[int, int]:
    """Push a patch: its net, parameter box (u0, u1, v0, v1), lower bound, split depths and live
    pieces (appended to ``buffer`` in stack order, so popping frees the buffer's tail)."""
    st_net[top] = net
    st_real[top, :4] = box
    st_real[top, 4] = lb
    st_int[top, 0], st_int[top, 1], st_int[top, 2], st_int[top, 3] = du, dv, buf_top, n
    buffer[buf_top : buf_top + n] = pieces[:n]
    return top + 1, buf_top + n


@njit(cache=True)
def _certify(
    nets: np.ndarray,
    params: np.ndarray,
    corners: np.ndarray,
    planes: np.ndarray,
    piece_start: np.ndarray,
    accuracy: float,
    max_depth: int,
):
    """Depth-first branch and bound over the patches ``nets (S, ku, kv*3)`` with parameter boxes
    ``params (S, 4)``; returns (lower bound, u, v, piece, signed distance at (u, v), splits)."""
    n_net, ku, width = nets.shape[0], nets.shape[1], nets.shape[2]
    kv = width // 3
    n_pieces = piece_start.size - 1
    support, boxes = _piece_tables(corners, planes, piece_start)
    everything = np.arange(n_pieces)
    ub, ub_u, ub_v, ub_x, ub_y, ub_z = math.inf, math.nan, math.nan, 0.0, 0.0, 0.0
    seeds_v = SEED_SAMPLES if kv > 1 else 1
    for s in range(n_net):
        for a in range(SEED_SAMPLES):
            for b in range(seeds_v):
                fs, ft = a / (SEED_SAMPLES - 1), b / max(seeds_v - 1, 1)
                x, y, z = _net_point(nets[s], fs, ft)
                d, _ = _nearest_piece(x, y, z, corners, planes, piece_start, everything, n_pieces)
                if d < ub:
                    ub, ub_x, ub_y, ub_z = d, x, y, z
                    ub_u = params[s, 0] + fs * (params[s, 1] - params[s, 0])
                    ub_v = params[s, 2] + ft * (params[s, 3] - params[s, 2])
    cap = n_net + 2 * (2 * max_depth + 2)
    st_net = np.empty((cap, ku, width))
    st_real = np.empty((cap, 5))
    st_int = np.empty((cap, 4), dtype=np.int64)
    buffer = np.empty(cap * max(n_pieces, 1), dtype=np.int64)
    parent = np.empty(max(n_pieces, 1), dtype=np.int64)
    kept_a, kept_b = np.empty_like(parent), np.empty_like(parent)
    first, second = np.empty((ku, width)), np.empty((ku, width))
    box_a, box_b = np.empty(4), np.empty(4)
    lower = math.inf
    top = buf_top = 0
    for s in range(n_net - 1, -1, -1):
        n_kept, lb, lower = _filter_pieces(
            nets[s], everything, n_pieces, kept_a, corners, planes, support, piece_start, boxes, ub - accuracy, lower
        )
        if n_kept:
            top, buf_top = _push(
                st_net, st_real, st_int, buffer, top, buf_top, nets[s], params[s], lb, 0, 0, kept_a, n_kept
            )
    splits = 0
    while top > 0:
        top -= 1
        lb = st_real[top, 4]
        du, dv, buf_top, n_active = st_int[top, 0], st_int[top, 1], st_int[top, 2], st_int[top, 3]
        can_u, can_v = du < max_depth, kv > 1 and dv < max_depth
        if lb >= ub - accuracy or not (can_u or can_v):
            lower = min(lower, lb)
            continue
        net = st_net[top]
        along_u = can_u and not (can_v and _polygon_length(net, False) > _polygon_length(net, True))
        box_a[:] = st_real[top, :4]
        box_b[:] = box_a
        mid_u, mid_v = 0.5 * (box_a[0] + box_a[1]), 0.5 * (box_a[2] + box_a[3])
        if along_u:
            box_a[1] = box_b[0] = mid_u
        else:
            box_a[3] = box_b[2] = mid_v
        parent[:n_active] = buffer[buf_top : buf_top + n_active]
        splits += 1
        x, y, z = _net_point(net, 0.5, 0.5)
        d, _ = _nearest_piece(x, y, z, corners, planes, piece_start, parent, n_active)
        if d < ub:
            ub, ub_u, ub_v, ub_x, ub_y, ub_z = d, mid_u, mid_v, x, y, z
        _split(net, along_u, first, second)
        n_a, lb_a, lower = _filter_pieces(
            first, parent, n_active, kept_a, corners, planes, support, piece_start, boxes, ub - accuracy, lower
        )
        n_b, lb_b, lower = _filter_pieces(
            second, parent, n_active, kept_b, corners, planes, support, piece_start, boxes, ub - accuracy, lower
        )
        da, db = (du + 1, dv) if along_u else (du, dv + 1)
        # the child with the smaller bound goes on top: it is searched next
        if lb_a > lb_b:
            if n_a:
                top, buf_top = _push(
                    st_net, st_real, st_int, buffer, top, buf_top, first, box_a, lb_a, da, db, kept_a, n_a
                )
            if n_b:
                top, buf_top = _push(
                    st_net, st_real, st_int, buffer, top, buf_top, second, box_b, lb_b, da, db, kept_b, n_b
                )
        else:
            if n_b:
                top, buf_top = _push(
                    st_net, st_real, st_int, buffer, top, buf_top, second, box_b, lb_b, da, db, kept_b, n_b
                )
            if n_a:
                top, buf_top = _push(
                    st_net, st_real, st_int, buffer, top, buf_top, first, box_a, lb_a, da, db, kept_a, n_a
                )
    d, piece = _nearest_piece(ub_x, ub_y, ub_z, corners, planes, piece_start, everything, n_pieces)
    return min(lower, d), ub_u, ub_v, piece, d, splits


# --------------------------------------------------------------------------- entry points


def _check_solid(packed: PackedObstacles) -> None:
    if packed.piece_start[-1] > 0 and packed.vertices.shape[1] != 3:
        raise InputError("3D clearance needs solid obstacles (convex polytope pieces)")


def _run(
    nets: np.ndarray, params: np.ndarray, packed: PackedObstacles, accuracy: float | None, control: np.ndarray
) -> tuple[float, float, float, int, float]:
    """Validate the accuracy (default: RELATIVE_ACCURACY times the diagonal of the control points
    and all obstacle corners) and run the search; returns (lower, u, v, obstacle, upper)."""
    if accuracy is None:
        points = np.concatenate([control.reshape(-1, 3), packed.vertices])
        accuracy = RELATIVE_ACCURACY * float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if not (math.isfinite(accuracy) and accuracy > 0.0):
        raise InputError(f"accuracy must be a positive finite number, got {accuracy}")
    lower, u, v, piece, upper, _ = _certify(
        np.ascontiguousarray(nets, dtype=float),
        np.ascontiguousarray(params, dtype=float),
        np.ascontiguousarray(packed.vertices, dtype=float),
        np.ascontiguousarray(packed.normals, dtype=float),
        np.ascontiguousarray(packed.piece_start, dtype=np.int64),
        float(accuracy),
        MAX_DEPTH,
    )
    return float(lower), float(u), float(v), int(packed.piece_obstacle[piece]), float(upper)


def _hulls(packed: PackedObstacles) -> tuple[PackedObstacles, np.ndarray] | None:
    """The convex hull of every obstacle of several pieces, packed, and the index of the obstacle
    each hull belongs to; None when every obstacle is one piece."""
    owners = np.flatnonzero(np.diff(packed.obstacle_start) > 1)
    if not owners.size:
        return None
    rows = 3 * packed.piece_start[packed.obstacle_start]
    hulls = [
        Obstacle.from_mesh(
            packed.vertices[rows[o] : rows[o + 1]], np.zeros((0, 3)), [packed.vertices[rows[o] : rows[o + 1]]]
        )
        for o in owners
    ]
    return pack_obstacles(hulls, 0.0, 3), owners


def _deepened(
    found: tuple[float, float, float, int, float],
    nets: np.ndarray,
    params: np.ndarray,
    packed: PackedObstacles,
    accuracy: float | None,
    control: np.ndarray,
    point_at: Callable[[float, float], np.ndarray],
) -> tuple[float, float, float, int, float]:
    """The search over the pieces, made a true lower bound where the curve or patch may be inside
    an obstacle of several pieces: its depth below the union's boundary is at most its depth in
    the union's convex hull, so the minimum of the pieces' bound and the hulls' certified bound is
    a lower bound of the signed distance to whole obstacles (exact for obstacles whose pieces make
    a convex whole, a box cut in two; deeper than the truth where the hull is much larger than the
    union). ``upper_bound`` stays the pieces' signed distance at the point, above the truth."""
    lower = found[0]
    hulls = _hulls(packed) if lower <= 0.0 else None
    if hulls is None:
        return found
    hull_packed, owners = hulls
    h_lower, u, v, h_index, _ = _run(nets, params, hull_packed, accuracy, control)
    if h_lower >= lower:
        return found
    point = np.ascontiguousarray(point_at(u, v), dtype=float).reshape(1, 3)
    upper = float(signed_distances_3d(point, packed.vertices, packed.normals, packed.piece_start).min())
    return h_lower, u, v, int(owners[h_index]), upper


def certified_clearance_3d(curve: BSplineCurve, packed: PackedObstacles, accuracy: float | None = None) -> Clearance:
    """Exact minimum signed distance of the continuous spatial curve to the solid obstacles.

    Same contract as :func:`clearance.certified_clearance`: ``distance <= true minimum <=
    upper_bound`` with ``upper_bound - distance <= accuracy`` (default 1e-9 times the scene
    diagonal) while the curve stays outside the obstacles. Inside one, ``distance`` is still a
    lower bound of the signed distance to the whole obstacle (the union of its pieces), via its
    convex hull (:func:`_deepened`): exact inside single pieces and convex unions, possibly deeper
    than the truth inside a nonconvex union, and then the interval is wider than ``accuracy``; ``upper_bound`` is the signed distance of the curve point at ``parameter`` and
    ``obstacle`` the obstacle nearest there. Curve of order 2..10, repeated knots allowed; no
    obstacles gives (inf, nan, -1, inf).
    """
    if curve.dim != 3:
        raise InputError(f"certified_clearance_3d is spatial: the curve has dimension {curve.dim}")
    _check_solid(packed)
    if packed.n_obstacles == 0 or packed.piece_start[-1] == 0:
        return Clearance(float("inf"), float("nan"), -1, float("inf"))
    segments, lo, hi = bezier_segments(curve)
    params = np.column_stack([lo, hi, np.zeros_like(lo), np.zeros_like(lo)])
    control = np.asarray(curve.control_points, dtype=float)
    found = _run(segments, params, packed, accuracy, control)
    lower, u, _, obstacle, upper = _deepened(
        found, segments, params, packed, accuracy, control, lambda u, v: curve.evaluate(u)
    )
    return Clearance(lower, u, obstacle, upper)


def bezier_patches(
    control_points: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, order_u: int, order_v: int
) -> tuple[np.ndarray, np.ndarray]:
    """The tensor-product surface as Bezier patches, one per nonempty knot cell: knot insertion
    along u on every column (all columns at once, as one curve of dimension nv * 3), then along v
    on every row of each u-strip. Returns ``nets (S, order_u, order_v * 3)`` (row i of a net holds
    its points P[i, 0..order_v-1]) and ``params (S, 4)`` = (u0, u1, v0, v1) of each patch."""
    nu, nv, _ = control_points.shape
    strips, lo_u, hi_u = _bezier_extract(
        np.asarray(knots_u, dtype=float), np.ascontiguousarray(control_points.reshape(nu, nv * 3)), order_u - 1
    )
    nets, params = [], []
    for strip, u0, u1 in zip(strips, lo_u, hi_u):
        columns = strip.reshape(order_u, nv, 3).transpose(1, 0, 2).reshape(nv, order_u * 3)
        cells, lo_v, hi_v = _bezier_extract(
            np.asarray(knots_v, dtype=float), np.ascontiguousarray(columns), order_v - 1
        )
        for cell, v0, v1 in zip(cells, lo_v, hi_v):
            nets.append(cell.reshape(order_v, order_u, 3).transpose(1, 0, 2).reshape(order_u, order_v * 3))
            params.append((u0, u1, v0, v1))
    return np.ascontiguousarray(nets), np.asarray(params, dtype=float)


def certified_surface_clearance(
    surface: BSplineSurface, packed: PackedObstacles, accuracy: float | None = None
) -> SurfaceClearance:
    """Exact minimum signed distance of the tensor-product B-spline surface
    ``S(u, v) = sum_ij P_ij N_i(u) M_j(v)`` to the solid obstacles.

    The surface (any orders 2..10, clamped knots, validated by BSplineSurface) is cut into Bezier
    patches (:func:`bezier_patches`), then a branch and bound halves patches in u or v (the
    direction of the longer control polygon) by tensor de Casteljau, bounding each from below by
    the support gaps of its control net's hull (see the module docstring) and from above by
    surface points (seed grids, patch centres), until the bounds meet within ``accuracy``
    (default 1e-9 times the scene diagonal). Returns ``distance <= true minimum <= upper_bound``,
    the (u, v) of the point found and the obstacle nearest there; no obstacles gives
    (inf, nan, nan, -1, inf).
    """
    _check_solid(packed)
    if packed.n_obstacles == 0 or packed.piece_start[-1] == 0:
        return SurfaceClearance(float("inf"), float("nan"), float("nan"), -1, float("inf"))
    points = np.asarray(surface.control_points, dtype=float)
    nets, params = bezier_patches(points, surface.knots_u, surface.knots_v, surface.order_u, surface.order_v)
    found = _run(nets, params, packed, accuracy, points)
    lower, u, v, obstacle, upper = _deepened(found, nets, params, packed, accuracy, points, surface.evaluate)
    return SurfaceClearance(lower, u, v, obstacle, upper)
