"""The cost of a curve, C = C_o + C_l + C_p + C_k summed over the N samples (PAPER section 3),
as numba kernels over packed arrays.

The basis is stored compactly: sample i depends on control points first[i] .. first[i]+k-1 with
weights values[m][i, :] for the m-th derivative (built once per problem by ``compact_basis``).
``params`` is laid out in ``params.py``. Rows of the basis past the first N are guard samples:
they count in C_o only (the clearance guarantee adds them where the continuous curve breaks the
tolerance between samples); ``scene`` = PackedObstacles.scene, planar or solid (C_o:
``obstacle_cost.py``). With curvature_max > 0 the curvature term is a bound: only curvature above
it is charged (PAPER section 7's generalization), K5 * sum max(0, kappa - max). Waypoints
(``cost.through``, none for most problems) add K1 x how far the curve (the cubic Hermite pieces
of the samples near each one) passes it beyond its tolerance to the total (not to any paper term).

The annealer and the polish call ``state_cost.state_cost``, which hands a curve's state to
``curve_cost`` and a surface's to ``surface_cost``."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.pipeline.kernels.obstacle_cost import obstacle_term
from splinesynth.pipeline.kernels.params import (
    PARAM_CHORD,
    PARAM_K1,
    PARAM_K3,
    PARAM_K4,
    PARAM_K5,
    PARAM_KAPPA_MAX,
    PARAM_SAMPLES,
    TERM_CURVATURE,
    TERM_LENGTH,
    TERM_OBSTACLE,
    TERM_PARAMETRIC,
    TERM_TOTAL,
)
from splinesynth.pipeline.kernels.types import Basis, CostInputs, Scratch


def compact_basis(curve: BSplineCurve, u: np.ndarray, max_deriv: int = 2) -> Basis:
    """first : (N,) int64 and values : (max_deriv+1, N, k): the nonzero basis values (and
    derivatives) at the sample parameters u."""
    from splinesynth.geometry.bspline import basis_derivatives, find_spans

    spans = find_spans(curve.knots, curve.degree, curve.n_control, u)
    ders = basis_derivatives(curve.knots, curve.degree, spans, u, max_deriv)
    values = np.ascontiguousarray(np.transpose(ders, (1, 0, 2)))
    return Basis((spans - curve.degree).astype(np.int64), values)


@njit(cache=True)
def evaluate_samples(P: np.ndarray, first: np.ndarray, weights: np.ndarray, out: np.ndarray) -> None:
    """out[i] = sum_r weights[i, r] * P[first[i] + r] (points or derivatives at the samples);
    all coordinates in one pass over the weights."""
    n_samples = first.size  # may be fewer than weights' rows: the guard samples are skipped
    order = weights.shape[1]
    planar = P.shape[1] == 2
    for i in range(n_samples):
        f = first[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for r in range(order):
            w = weights[i, r]
            ax += w * P[f + r, 0]
            ay += w * P[f + r, 1]
            if not planar:
                az += w * P[f + r, 2]
        out[i, 0] = ax
        out[i, 1] = ay
        if not planar:
            out[i, 2] = az


@njit(cache=True)
def intrinsic_terms(S: np.ndarray, params: np.ndarray, terms: np.ndarray) -> None:
    """C_l and C_p from the sample points into terms[TERM_LENGTH], terms[TERM_PARAMETRIC].
    One pass, one square root per segment: the spread around the mean comes from sums shifted by
    the first segment's length (exact algebra; the shift keeps the cancellation small)."""
    n_seg = S.shape[0] - 1
    planar = S.shape[1] == 2
    shift = 0.0
    length = 0.0
    sum_dev = 0.0
    sum_dev2 = 0.0
    for i in range(n_seg):
        dx = S[i + 1, 0] - S[i, 0]
        dy = S[i + 1, 1] - S[i, 1]
        d2 = dx * dx + dy * dy
        if not planar:
            dz = S[i + 1, 2] - S[i, 2]
            d2 += dz * dz
        seg = math.sqrt(d2)
        if i == 0:
            shift = seg
        length += seg
        dev = seg - shift
        sum_dev += dev
        sum_dev2 += dev * dev
    spread = sum_dev2 - sum_dev * sum_dev / n_seg
    terms[TERM_LENGTH] = params[PARAM_K3] * (length - params[PARAM_CHORD])
    terms[TERM_PARAMETRIC] = params[PARAM_K4] * (spread if spread > 0.0 else 0.0)


@njit(cache=True)
def curvature_term(D1: np.ndarray, D2: np.ndarray, K5: float, kappa_max: float) -> float:
    """C_k = K5 * sum of kappa = |P' x P''| / |P'|^3 over the samples (2D or 3D; 0 where P' = 0),
    or with kappa_max > 0 the bound's penalty K5 * sum max(0, kappa - kappa_max)."""
    total = 0.0
    for i in range(D1.shape[0]):
        if D1.shape[1] == 2:
            cross = abs(D1[i, 0] * D2[i, 1] - D1[i, 1] * D2[i, 0])
            speed2 = D1[i, 0] ** 2 + D1[i, 1] ** 2
        else:
            cx = D1[i, 1] * D2[i, 2] - D1[i, 2] * D2[i, 1]
            cy = D1[i, 2] * D2[i, 0] - D1[i, 0] * D2[i, 2]
            cz = D1[i, 0] * D2[i, 1] - D1[i, 1] * D2[i, 0]
            cross = math.sqrt(cx * cx + cy * cy + cz * cz)
            speed2 = D1[i, 0] ** 2 + D1[i, 1] ** 2 + D1[i, 2] ** 2
        if speed2 > 0.0:
            kappa = cross / (speed2 * math.sqrt(speed2))
            if kappa_max > 0.0:
                kappa = kappa - kappa_max if kappa > kappa_max else 0.0
            total += kappa
    return K5 * total


@njit(cache=True)
def _segment_gap2(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, wx: float, wy: float, wz: float
) -> float:
    """Squared distance from w to the segment a-b (z = 0 in the plane)."""
    ex, ey, ez = bx - ax, by - ay, bz - az
    dx, dy, dz = wx - ax, wy - ay, wz - az
    e2 = ex * ex + ey * ey + ez * ez
    along = (dx * ex + dy * ey + dz * ez) / e2 if e2 > 0.0 else 0.0
    along = 0.0 if along < 0.0 else (1.0 if along > 1.0 else along)
    dx -= along * ex
    dy -= along * ey
    dz -= along * ez
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def _point(S: np.ndarray, i: int, d: int) -> float:
    """Coordinate d of row i, 0 past the array's own (a planar point's z)."""
    return S[i, d] if d < S.shape[1] else 0.0


@njit(cache=True)
def _hermite_gap2(
    S: np.ndarray, D1: np.ndarray, i: int, h: float, wx: float, wy: float, wz: float, pieces: int
) -> float:
    """Squared distance from w to the curve between samples i and i+1, the curve taken as the
    cubic Hermite of their points and tangents (h: the parameter step) cut into ``pieces``
    segments: the sample polyline's chord error (up to h^2 x curvature / 8) shrinks to O(h^4)."""
    best = 1e300
    px, py, pz = S[i, 0], S[i, 1], _point(S, i, 2)
    for k in range(1, pieces + 1):
        t = k / pieces
        t2 = t * t
        t3 = t2 * t
        h00 = 2.0 * t3 - 3.0 * t2 + 1.0
        h10 = (t3 - 2.0 * t2 + t) * h
        h01 = -2.0 * t3 + 3.0 * t2
        h11 = (t3 - t2) * h
        qx = h00 * S[i, 0] + h10 * D1[i, 0] + h01 * S[i + 1, 0] + h11 * D1[i + 1, 0]
        qy = h00 * S[i, 1] + h10 * D1[i, 1] + h01 * S[i + 1, 1] + h11 * D1[i + 1, 1]
        qz = h00 * _point(S, i, 2) + h10 * _point(D1, i, 2) + h01 * _point(S, i + 1, 2) + h11 * _point(D1, i + 1, 2)
        gap = _segment_gap2(px, py, pz, qx, qy, qz, wx, wy, wz)
        if gap < best:
            best = gap
        px, py, pz = qx, qy, qz
    return best


HERMITE_PIECES = 8  # sub-segments of the curve between two samples near a waypoint


@njit(cache=True)
def through_term(S: np.ndarray, D1: np.ndarray, points: np.ndarray, tolerance: float, h: float, weight: float) -> float:
    """weight x the sum over the waypoints (w, dim) of max(0, d - tolerance), d the distance from
    the curve: found on the polyline of the samples S (N, dim), then measured on the cubic Hermite
    of the samples and tangents D1 (N, dim) (parameter step h) of the nearest segment and its two
    neighbours. In order: waypoint j is looked for only from the segment nearest waypoint j-1 on,
    so the curve must meet them start to end."""
    last = S.shape[0] - 2
    total = 0.0
    first = 0
    for j in range(points.shape[0]):
        wx, wy, wz = points[j, 0], points[j, 1], _point(points, j, 2)
        best = 1e300
        nearest = first
        for i in range(first, last + 1):
            gap = _segment_gap2(
                S[i, 0], S[i, 1], _point(S, i, 2), S[i + 1, 0], S[i + 1, 1], _point(S, i + 1, 2), wx, wy, wz
            )
            if gap < best:
                best = gap
                nearest = i
        fine = 1e300
        for i in range(max(first, nearest - 1), min(last, nearest + 1) + 1):
            gap = _hermite_gap2(S, D1, i, h, wx, wy, wz, HERMITE_PIECES)
            if gap < fine:
                fine = gap
        first = nearest
        gap = math.sqrt(fine)
        if gap > tolerance:
            total += gap - tolerance
    return weight * total


@njit(cache=True)
def curve_cost(P: np.ndarray, basis: Basis, cost: CostInputs, scratch: Scratch) -> float:
    """Total cost of a curve's control points P (n+1, dim); fills scratch.terms (5,) in
    COST_TERMS order (S, D1, D2 (N, dim): the samples and derivatives). Rows of the basis past
    the params[PARAM_SAMPLES] samples are guard samples (C_o only)."""
    first, values = basis
    scene, params, through = cost.scene, cost.params, cost.through
    S, D1, D2, terms = scratch
    n = int(params[PARAM_SAMPLES])
    evaluate_samples(P, first, values[0], S)
    terms[TERM_OBSTACLE] = obstacle_term(S, scene, params)
    intrinsic_terms(S[:n], params, terms)
    K5 = params[PARAM_K5]
    if K5 != 0.0:
        evaluate_samples(P, first[:n], values[1], D1)
        evaluate_samples(P, first[:n], values[2], D2)
        terms[TERM_CURVATURE] = curvature_term(D1[:n], D2[:n], K5, params[PARAM_KAPPA_MAX])
    else:
        terms[TERM_CURVATURE] = 0.0
    total = terms[TERM_OBSTACLE] + terms[TERM_LENGTH] + terms[TERM_PARAMETRIC] + terms[TERM_CURVATURE]
    if through.points.shape[0] > 0:  # none: the total as the paper's, bit for bit
        evaluate_samples(P, first[:n], values[1], D1)  # the tangents of the Hermite pieces
        total += through_term(S[:n], D1[:n], through.points, through.tolerance, through.spacing, params[PARAM_K1])
    terms[TERM_TOTAL] = total
    return total
