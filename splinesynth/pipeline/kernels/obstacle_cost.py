"""C_o, the obstacle term (PAPER section 3), over planar or solid scenes: each sample looks up its
grid cell and measures only that cell's pieces whose tolerance-grown box holds it; every other
piece is at least t away and costs nothing. An obstacle's distance is the minimum over its pieces.

Inside an obstacle, ``inside = "constant"`` charges K1 per sample (the paper's implementation);
``"depth"`` charges K2*t + K1*|d| -- the paper writes K1*|d|, which would make a sample just inside
cheaper than one just outside (K2*t); adding the band's boundary value keeps the charge continuous
and increasing with depth, which is what "inside costs more than close" means."""

from __future__ import annotations

import numpy as np
from numba import njit

from splinesynth.geometry.distance import convex_signed_distance, polytope_signed_distance
from splinesynth.pipeline.kernels.params import PARAM_DEPTH, PARAM_K1, PARAM_K2, PARAM_TOL


@njit(cache=True)
def _charge(d: float, K1: float, K2: float, tol: float, depth: bool) -> float:
    """C_o of one sample for one obstacle at signed distance d."""
    if d <= 0.0:
        return K2 * tol - K1 * d if depth else K1
    if d < tol:
        return K2 * (tol - d)
    return 0.0


@njit(cache=True)
def obstacle_term(S: np.ndarray, scene: tuple, params: np.ndarray) -> float:
    """C_o over all samples S (N, dim) and obstacles of a planar (grid of 6 numbers: dim 2) or
    solid (9: dim 3) scene (PackedObstacles.scene)."""
    vertices, normals, piece_start, piece_obstacle, boxes, grid, cell_start, cell_pieces = scene
    K1 = params[PARAM_K1]
    K2 = params[PARAM_K2]
    tol = params[PARAM_TOL]
    depth = params[PARAM_DEPTH] != 0.0
    dim = grid.size // 3
    total = 0.0
    for i in range(S.shape[0]):
        cell = 0
        stride = 1
        outside = False
        for c in range(dim):  # the sample's grid cell: x fastest, then y, then z
            f = (S[i, c] - grid[c]) * grid[dim + c]
            n = int(grid[2 * dim + c])
            if f < 0.0 or f >= n + 1.0:
                outside = True
                break
            cell += min(int(f), n - 1) * stride
            stride *= n
        if outside:
            continue
        current = -1
        d_min = tol
        for q in range(cell_start[cell], cell_start[cell + 1]):
            j = cell_pieces[q]
            in_box = True
            for c in range(dim):
                if S[i, c] < boxes[j, c] or S[i, c] > boxes[j, dim + c]:
                    in_box = False
                    break
            if not in_box:
                continue
            o = piece_obstacle[j]
            if o != current:
                if current >= 0:
                    total += _charge(d_min, K1, K2, tol, depth)
                current = o
                d_min = tol
            if dim == 2:
                d = convex_signed_distance(S[i, 0], S[i, 1], vertices, normals, piece_start[j], piece_start[j + 1])
            else:
                d = polytope_signed_distance(
                    S[i, 0], S[i, 1], S[i, 2], vertices, normals, piece_start[j], piece_start[j + 1]
                )
            if d < d_min:
                d_min = d
        if current >= 0:
            total += _charge(d_min, K1, K2, tol, depth)
    return total
