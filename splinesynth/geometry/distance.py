"""Signed distance from a point to a convex polygon (negative inside), for the numba kernels.

Pieces are stored counter-clockwise with the outward unit normal and length of each edge
(PackedObstacles.normals).
Inside, the distance to a convex boundary is the distance to the nearest edge line, i.e. minus the
largest normal offset; outside, the nearest boundary point lies on an edge whose outer side holds
the point, so only those edges are measured as segments. Any exact signed distance is allowed by
PAPER section 4; this one is O(edges) like the paper's vertex walk, without its branches."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def convex_signed_distance(px: float, py: float, vertices: np.ndarray, edges: np.ndarray,
                           start: int, stop: int) -> float:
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
def signed_distances(points: np.ndarray, vertices: np.ndarray, edges: np.ndarray,
                     piece_start: np.ndarray) -> np.ndarray:
    """(M, P) signed distance of every point to every piece (no cull): for tests and reports."""
    n_pieces = piece_start.size - 1
    out = np.empty((points.shape[0], n_pieces))
    for k in range(points.shape[0]):
        for j in range(n_pieces):
            out[k, j] = convex_signed_distance(points[k, 0], points[k, 1], vertices, edges,
                                               piece_start[j], piece_start[j + 1])
    return out
