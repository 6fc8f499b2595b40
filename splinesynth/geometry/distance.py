"""Signed distance from a point to a convex polygon (2D) or a convex polytope (3D), negative
inside, for the numba kernels.

Polygons are stored counter-clockwise with the outward unit normal and length of each edge
(PackedObstacles.normals).
Inside, the distance to a convex boundary is the distance to the nearest edge line, i.e. minus the
largest normal offset; outside, the nearest boundary point lies on an edge whose outer side holds
the point, so only those edges are measured as segments. Any exact signed distance is allowed by
PAPER section 4; this one is O(edges) like the paper's vertex walk, without its branches.
Polytopes (PackedObstacles' solid layout: hull triangles with their planes) work the same way with
triangles in place of edges."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def convex_signed_distance(
    px: float, py: float, vertices: np.ndarray, edges: np.ndarray, start: int, stop: int
) -> float:
    """Signed distance from (px, py) to the convex piece vertices[start:stop]; edges[i] holds
    the outward unit normal (nx, ny) of the edge leaving vertex i and its length."""
    max_offset = -1e300
    best = 1e300
    for i in range(start, stop):
        dx = px - vertices[i, 0]
        dy = py - vertices[i, 1]
        nx = edges[i, 0]
        ny = edges[i, 1]
        offset = nx * dx + ny * dy
        if offset > max_offset:
            max_offset = offset
        if offset > 0.0:
            # unit tangent (-ny, nx); clamp the projection onto the segment [0, length]
            along = nx * dy - ny * dx
            if along < 0.0:
                along = 0.0
            elif along > edges[i, 2]:
                along = edges[i, 2]
            qx = dx + along * ny
            qy = dy - along * nx
            dist2 = qx * qx + qy * qy
            if dist2 < best:
                best = dist2
    if max_offset <= 0.0:
        return max_offset
    return math.sqrt(best)


@njit(cache=True)
def signed_distances(
    points: np.ndarray, vertices: np.ndarray, edges: np.ndarray, piece_start: np.ndarray
) -> np.ndarray:
    """(M, P) signed distance of every point to every piece (no cull): for tests and reports."""
    n_pieces = piece_start.size - 1
    out = np.empty((points.shape[0], n_pieces))
    for k in range(points.shape[0]):
        for j in range(n_pieces):
            out[k, j] = convex_signed_distance(
                points[k, 0], points[k, 1], vertices, edges, piece_start[j], piece_start[j + 1]
            )
    return out


# --------------------------------------------------------------------------- solids (3D)


@njit(cache=True)
def triangle_offset(
    px: float, py: float, pz: float, corners: np.ndarray, planes: np.ndarray, t: int, gap: float
) -> tuple[float, float, float]:
    """p minus its nearest point on triangle t (corners rows 3t..3t+2), p lying ``gap`` above
    the triangle's plane, by the Voronoi regions of its vertices, edges and face (Ericson,
    Real-Time Collision Detection 5.1.5). The regions are told apart by signs of dot products
    only; the face region returns gap times the stored unit normal, so no barycentric division is
    needed and a zero-area triangle cannot divide by zero."""
    r = 3 * t
    ax, ay, az = corners[r, 0], corners[r, 1], corners[r, 2]
    abx, aby, abz = corners[r + 1, 0] - ax, corners[r + 1, 1] - ay, corners[r + 1, 2] - az
    acx, acy, acz = corners[r + 2, 0] - ax, corners[r + 2, 1] - ay, corners[r + 2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:  # vertex a
        return apx, apy, apz
    bpx, bpy, bpz = apx - abx, apy - aby, apz - abz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:  # vertex b
        return bpx, bpy, bpz
    cpx, cpy, cpz = apx - acx, apy - acy, apz - acz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:  # vertex c
        return cpx, cpy, cpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:  # edge ab
        den = d1 - d3
        v = d1 / den if den > 0.0 else 0.0
        return apx - v * abx, apy - v * aby, apz - v * abz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:  # edge ac
        den = d2 - d6
        w = d2 / den if den > 0.0 else 0.0
        return apx - w * acx, apy - w * acy, apz - w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:  # edge bc
        den = (d4 - d3) + (d5 - d6)
        w = (d4 - d3) / den if den > 0.0 else 0.0
        return bpx - w * (acx - abx), bpy - w * (acy - aby), bpz - w * (acz - abz)
    return gap * planes[t, 0], gap * planes[t, 1], gap * planes[t, 2]  # face


@njit(cache=True)
def polytope_signed_distance(
    px: float, py: float, pz: float, corners: np.ndarray, planes: np.ndarray, start: int, stop: int
) -> float:
    """Signed distance from (px, py, pz) to the convex polytope made of triangles start..stop-1
    (PackedObstacles' solid layout: corners (3T, 3), planes (T, 4) = outward unit normal, offset).

    Inside (every plane gap n.p - h <= 0) the distance to the boundary is the smallest gap, so the
    result is the largest gap, exact. Outside, the nearest boundary point lies on a triangle whose
    plane has p strictly on its outer side, so only those triangles are measured exactly (and only
    when their plane is nearer than the best so far). O(triangles), no allocation: the cost kernel
    calls it per sample and piece."""
    max_gap = -1e300
    best = 1e300
    for t in range(start, stop):
        gap = planes[t, 0] * px + planes[t, 1] * py + planes[t, 2] * pz - planes[t, 3]
        if gap > max_gap:
            max_gap = gap
        if gap > 0.0 and gap * gap < best:  # the plane distance bounds the triangle's from below
            ox, oy, oz = triangle_offset(px, py, pz, corners, planes, t, gap)
            d2 = ox * ox + oy * oy + oz * oz
            if d2 < best:
                best = d2
    if max_gap <= 0.0:
        return max_gap
    return math.sqrt(best)


@njit(cache=True)
def polytope_nearest_offset(
    px: float, py: float, pz: float, corners: np.ndarray, planes: np.ndarray, start: int, stop: int
) -> tuple[float, float, float, float]:
    """(signed distance, p minus the nearest boundary point) for the polytope of triangles
    start..stop-1; the offset is zero inside. For bounds that need the direction to the point
    (the certified clearance), not for the cost kernel."""
    max_gap = -1e300
    best = 1e300
    bx = by = bz = 0.0
    for t in range(start, stop):
        gap = planes[t, 0] * px + planes[t, 1] * py + planes[t, 2] * pz - planes[t, 3]
        if gap > max_gap:
            max_gap = gap
        if gap > 0.0 and gap * gap < best:
            ox, oy, oz = triangle_offset(px, py, pz, corners, planes, t, gap)
            d2 = ox * ox + oy * oy + oz * oz
            if d2 < best:
                best, bx, by, bz = d2, ox, oy, oz
    if max_gap <= 0.0:
        return max_gap, 0.0, 0.0, 0.0
    return math.sqrt(best), bx, by, bz


@njit(cache=True)
def signed_distances_3d(
    points: np.ndarray, vertices: np.ndarray, normals: np.ndarray, piece_start: np.ndarray
) -> np.ndarray:
    """(M, P) signed distance of every point (M, 3) to every solid piece (no cull): for tests and
    reports."""
    n_pieces = piece_start.size - 1
    out = np.empty((points.shape[0], n_pieces))
    for k in range(points.shape[0]):
        for j in range(n_pieces):
            out[k, j] = polytope_signed_distance(
                points[k, 0], points[k, 1], points[k, 2], vertices, normals, piece_start[j], piece_start[j + 1]
            )
    return out
