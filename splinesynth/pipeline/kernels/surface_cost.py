"""The cost of a B-spline surface patch on an Nu x Nv sample grid, as a numba kernel over the same
arrays as the curve's (``state_cost.state_cost`` hands a surface's state here, so one compiled
annealer serves both). The paper: "cost like the curve's"; our reading, term by term:

- C_o: the obstacle term of every sample (``obstacle_cost``), as for curves;
- area: K3 * (A - A_ref), A the area of the sample grid's triangles (two per cell), A_ref the same
  for the bilinear patch of the four corners (the analogue of length minus chord);
- parametric: K4 * the spread (sum of squared deviations from the mean) of the grid's edge
  lengths, along u and along v separately (the analogue of C_p: even samples on the patch);
- curvature: K5 * the sum of |mean curvature| H = (eG - 2fF + gE) / (2(EG - F^2)) over the
  samples (the first and second fundamental forms); with curvature_max > 0 only |H| above it.

The basis is stored like the curve's: sample i (= iu*Nv + iv, u-major) depends on the ku x kv
block of control points whose first has flat index first[i] (point (a, b) is row a*nv + b);
rows past the Nu*Nv grid are guard samples at single (u, v) points (``guard_basis``);
basis[m][i, a*kv + b] is the weight for S, S_u, S_v, S_uu, S_uv, S_vv (m = 0..5)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from splinesynth.geometry.bspline import basis_derivatives, find_spans
from splinesynth.pipeline.kernels.obstacle_cost import obstacle_term
from splinesynth.pipeline.kernels.params import (
    PARAM_CHORD,
    PARAM_K3,
    PARAM_K4,
    PARAM_K5,
    PARAM_KAPPA_MAX,
    PARAM_NET_V,
    PARAM_ORDER_V,
    PARAM_SAMPLES,
    PARAM_SAMPLES_V,
    TERM_CURVATURE,
    TERM_LENGTH,
    TERM_OBSTACLE,
    TERM_PARAMETRIC,
    TERM_TOTAL,
)
from splinesynth.pipeline.kernels.types import Basis, CostInputs, Scratch

DERIVATIVES = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))  # (d/du, d/dv) of basis[m]


def tensor_basis(
    knots_u: np.ndarray,
    knots_v: np.ndarray,
    order_u: int,
    order_v: int,
    n_u: int,
    n_v: int,
    u: np.ndarray,
    v: np.ndarray,
) -> Basis:
    """first : (len(u)*len(v),) int64 and values : (6, len(u)*len(v), order_u*order_v) for the
    sample grid u x v of a surface with n_u x n_v control points (see the module docstring)."""
    spans_u = find_spans(knots_u, order_u - 1, n_u, u)
    spans_v = find_spans(knots_v, order_v - 1, n_v, v)
    du = basis_derivatives(knots_u, order_u - 1, spans_u, u, 2)  # (Nu, 3, ku)
    dv = basis_derivatives(knots_v, order_v - 1, spans_v, v, 2)  # (Nv, 3, kv)
    first = ((spans_u - (order_u - 1))[:, None] * n_v + (spans_v - (order_v - 1))[None, :]).ravel()
    basis = np.empty((len(DERIVATIVES), u.size * v.size, order_u * order_v))
    for m, (mu, mv) in enumerate(DERIVATIVES):
        # (Nu, ku) x (Nv, kv) -> (Nu, Nv, ku, kv) -> rows u-major, weights a*kv + b
        basis[m] = np.einsum("ia,jb->ijab", du[:, mu, :], dv[:, mv, :]).reshape(u.size * v.size, -1)
    return Basis(first.astype(np.int64), np.ascontiguousarray(basis))


def guard_basis(
    knots_u: np.ndarray, knots_v: np.ndarray, order_u: int, order_v: int, n_u: int, n_v: int, points: np.ndarray
) -> Basis:
    """first, values (as tensor_basis) for single (u, v) points (M, 2): the guard samples."""
    parts = [
        tensor_basis(knots_u, knots_v, order_u, order_v, n_u, n_v, np.array([u]), np.array([v])) for u, v in points
    ]
    if not parts:
        return Basis(np.zeros(0, dtype=np.int64), np.zeros((len(DERIVATIVES), 0, order_u * order_v)))
    return Basis(np.concatenate([f for f, _ in parts]), np.concatenate([b for _, b in parts], axis=1))


@njit(cache=True)
def _spread(total: float, total2: float, count: int) -> float:
    spread = total2 - total * total / count
    return spread if spread > 0.0 else 0.0


@njit(cache=True)
def grid_area_and_spread(S: np.ndarray, n_u: int, n_v: int) -> tuple[float, float]:
    """Area of the sample grid's triangles and the spread of its u- and v-edge lengths (each
    direction around its own mean; sums shifted by the first edge to keep cancellation small)."""
    area = 0.0
    shift_u = -1.0
    shift_v = -1.0
    su = su2 = sv = sv2 = 0.0
    for iu in range(n_u):
        for iv in range(n_v):
            i = iu * n_v + iv
            if iu + 1 < n_u:
                d = math.sqrt(
                    (S[i + n_v, 0] - S[i, 0]) ** 2 + (S[i + n_v, 1] - S[i, 1]) ** 2 + (S[i + n_v, 2] - S[i, 2]) ** 2
                )
                if shift_u < 0.0:
                    shift_u = d
                su += d - shift_u
                su2 += (d - shift_u) ** 2
            if iv + 1 < n_v:
                d = math.sqrt(
                    (S[i + 1, 0] - S[i, 0]) ** 2 + (S[i + 1, 1] - S[i, 1]) ** 2 + (S[i + 1, 2] - S[i, 2]) ** 2
                )
                if shift_v < 0.0:
                    shift_v = d
                sv += d - shift_v
                sv2 += (d - shift_v) ** 2
            if iu + 1 < n_u and iv + 1 < n_v:
                a = i + n_v + 1  # the cell's far corner; triangles (i, i+n_v, a) and (i, a, i+1)
                for b, c in ((i + n_v, a), (a, i + 1)):
                    x1 = S[b, 0] - S[i, 0]
                    y1 = S[b, 1] - S[i, 1]
                    z1 = S[b, 2] - S[i, 2]
                    x2 = S[c, 0] - S[i, 0]
                    y2 = S[c, 1] - S[i, 1]
                    z2 = S[c, 2] - S[i, 2]
                    area += 0.5 * math.sqrt(
                        (y1 * z2 - z1 * y2) ** 2 + (z1 * x2 - x1 * z2) ** 2 + (x1 * y2 - y1 * x2) ** 2
                    )
    spread = 0.0
    if n_u > 1:
        spread += _spread(su, su2, (n_u - 1) * n_v)
    if n_v > 1:
        spread += _spread(sv, sv2, n_u * (n_v - 1))
    return area, spread


@njit(cache=True)
def mean_curvature(D: np.ndarray) -> float:
    """|H| from D (6, 3) = S, S_u, S_v, S_uu, S_uv, S_vv at one point (0 where degenerate)."""
    E = D[1, 0] ** 2 + D[1, 1] ** 2 + D[1, 2] ** 2
    F = D[1, 0] * D[2, 0] + D[1, 1] * D[2, 1] + D[1, 2] * D[2, 2]
    G = D[2, 0] ** 2 + D[2, 1] ** 2 + D[2, 2] ** 2
    nx = D[1, 1] * D[2, 2] - D[1, 2] * D[2, 1]
    ny = D[1, 2] * D[2, 0] - D[1, 0] * D[2, 2]
    nz = D[1, 0] * D[2, 1] - D[1, 1] * D[2, 0]
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    det = E * G - F * F
    if norm == 0.0 or det <= 0.0:
        return 0.0
    e = (D[3, 0] * nx + D[3, 1] * ny + D[3, 2] * nz) / norm
    f = (D[4, 0] * nx + D[4, 1] * ny + D[4, 2] * nz) / norm
    g = (D[5, 0] * nx + D[5, 1] * ny + D[5, 2] * nz) / norm
    return abs(e * G - 2.0 * f * F + g * E) / (2.0 * det)


@njit(cache=True)
def surface_cost(P: np.ndarray, basis: Basis, cost: CostInputs, scratch: Scratch) -> float:
    """Total cost of the control net P (nu*nv, 3) (u-major); fills scratch.S with the samples and
    scratch.terms (5,) (the length column holds the area term). Rows past the N =
    params[PARAM_SAMPLES] of the grid are guard samples: they count in C_o only (the clearance
    guarantee's)."""
    first, values = basis
    scene, params = cost.scene, cost.params
    S = scratch.S
    terms = scratch.terms
    n_net_v = int(params[PARAM_NET_V])
    n_v = int(params[PARAM_SAMPLES_V])
    order_v = int(params[PARAM_ORDER_V])
    n = int(params[PARAM_SAMPLES])
    n_all = first.size
    order_u = values.shape[2] // order_v
    K5 = params[PARAM_K5]
    kappa_max = params[PARAM_KAPPA_MAX]
    n_terms = values.shape[0] if K5 != 0.0 else 1
    D = np.zeros((6, 3))
    curvature = 0.0
    for i in range(n_all):
        D[:n_terms, :] = 0.0
        f = first[i]
        for a in range(order_u):
            row = f + a * n_net_v
            for b in range(order_v):
                r = a * order_v + b
                for m in range(n_terms):
                    w = values[m, i, r]
                    D[m, 0] += w * P[row + b, 0]
                    D[m, 1] += w * P[row + b, 1]
                    D[m, 2] += w * P[row + b, 2]
        S[i, 0] = D[0, 0]
        S[i, 1] = D[0, 1]
        S[i, 2] = D[0, 2]
        if K5 != 0.0 and i < n:
            h = mean_curvature(D)
            if kappa_max > 0.0:
                h = h - kappa_max if h > kappa_max else 0.0
            curvature += h
    terms[TERM_OBSTACLE] = obstacle_term(S[:n_all], scene, params)
    area, spread = grid_area_and_spread(S, n // n_v, n_v)
    terms[TERM_LENGTH] = params[PARAM_K3] * (area - params[PARAM_CHORD])
    terms[TERM_PARAMETRIC] = params[PARAM_K4] * spread
    terms[TERM_CURVATURE] = K5 * curvature
    total = terms[TERM_OBSTACLE] + terms[TERM_LENGTH] + terms[TERM_PARAMETRIC] + terms[TERM_CURVATURE]
    terms[TERM_TOTAL] = total
    return total
