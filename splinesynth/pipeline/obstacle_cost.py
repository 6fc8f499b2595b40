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

from ..geometry.distance import convex_signed_distance, polytope_signed_distance
from .params import PARAM_DEPTH, PARAM_K1, PARAM_K2, PARAM_TOL


@njit(cache=True)
def _charge(d: float, K1: float, K2: float, tol: float, depth: bool) -> float:
    """C_o of one sample for one obstacle at signed distance d."""
    if d <= 0.0:
        return K2 * tol - K1 * d if depth else K1
    if d < tol:
        return K2 * (tol - d)
    return 0.0


@njit(cache=True)
def planar_obstacle_term(S: np.ndarray, scene: tuple, params: np.ndarray) -> float:
    """C_o of samples S (N, >=2) against a planar scene (PackedObstacles.scene)."""
    vertices, normals, piece_start, piece_obstacle, boxes, grid, cell_start, cell_pieces = scene
    K1 = params[PARAM_K1]
    K2 = params[PARAM_K2]
    tol = params[PARAM_TOL]
    depth = params[PARAM_DEPTH] != 0.0
    nx = int(grid[4])
    ny = int(grid[5])
    total = 0.0
    for i in range(S.shape[0]):
        px = S[i, 0]
        py = S[i, 1]
        fx = (px - grid[0]) * grid[2]
        fy = (py - grid[1]) * grid[3]
        if fx < 0.0 or fy < 0.0 or fx >= nx + 1.0 or fy >= ny + 1.0:
            continue
        cell = min(int(fy), ny - 1) * nx + min(int(fx), nx - 1)
        current = -1
        d_min = tol
        for q in range(cell_start[cell], cell_start[cell + 1]):
            j = cell_pieces[q]
            if px < boxes[j, 0] or py < boxes[j, 1] or px > boxes[j, 2] or py > boxes[j, 3]:
                continue
            o = piece_obstacle[j]
            if o != current:
                if current >= 0:
                    total += _charge(d_min, K1, K2, tol, depth)
                current = o
                d_min = tol
            d = convex_signed_distance(px, py, vertices, normals, piece_start[j], piece_start[j + 1])
            if d < d_min:
                d_min = d
        if current >= 0:
            total += _charge(d_min, K1, K2, tol, depth)
    return total


@njit(cache=True)
def solid_obstacle_term(S: np.ndarray, scene: tuple, params: np.ndarray) -> float:
    """C_o of samples S (N, 3) against a solid scene (convex polytopes as hull triangles)."""
    corners, planes, piece_start, piece_obstacle, boxes, grid, cell_start, cell_pieces = scene
    K1 = params[PARAM_K1]
    K2 = params[PARAM_K2]
    tol = params[PARAM_TOL]
    depth = params[PARAM_DEPTH] != 0.0
    nx = int(grid[6])
    ny = int(grid[7])
    nz = int(grid[8])
    total = 0.0
    for i in range(S.shape[0]):
        px = S[i, 0]
        py = S[i, 1]
        pz = S[i, 2]
        fx = (px - grid[0]) * grid[3]
        fy = (py - grid[1]) * grid[4]
        fz = (pz - grid[2]) * grid[5]
        if fx < 0.0 or fy < 0.0 or fz < 0.0 or fx >= nx + 1.0 or fy >= ny + 1.0 or fz >= nz + 1.0:
            continue
        cell = (min(int(fz), nz - 1) * ny + min(int(fy), ny - 1)) * nx + min(int(fx), nx - 1)
        current = -1
        d_min = tol
        for q in range(cell_start[cell], cell_start[cell + 1]):
            j = cell_pieces[q]
            if (px < boxes[j, 0] or py < boxes[j, 1] or pz < boxes[j, 2]
                    or px > boxes[j, 3] or py > boxes[j, 4] or pz > boxes[j, 5]):
                continue
            o = piece_obstacle[j]
            if o != current:
                if current >= 0:
                    total += _charge(d_min, K1, K2, tol, depth)
                current = o
                d_min = tol
            d = polytope_signed_distance(px, py, pz, corners, planes, piece_start[j], piece_start[j + 1])
            if d < d_min:
                d_min = d
        if current >= 0:
            total += _charge(d_min, K1, K2, tol, depth)
    return total


@njit(cache=True)
def obstacle_term(S: np.ndarray, scene: tuple, params: np.ndarray) -> float:
    """C_o over all samples and obstacles of a planar (grid of 6 numbers) or solid (9) scene."""
    if scene[5].size == 9:
        return solid_obstacle_term(S, scene, params)
    return planar_obstacle_term(S, scene, params)
