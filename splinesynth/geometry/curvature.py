"""Maximum curvature of the continuous curve, where it occurs, found exactly.

Within one knot span the curve is a polynomial Bezier segment P(t) of degree p, and its curvature
``kappa = |X| / s**1.5`` with ``X = P' x P''`` (a scalar in the plane) and ``s = |P'|**2`` is smooth
wherever P' does not vanish. ``kappa**2 = |X|**2 / s**3``, so every interior extremum of kappa on
the span is a zero of the polynomial

    g = (X . Y) s - 3 |X|**2 (P' . P''),    Y = P' x P''',   (``d/dt |X|**2 = 2 X . Y``)

of degree at most 6p - 11 (the leading terms of X and Y cancel). The maximum over a span is
therefore attained at an end of the span or at a real root of g in it. g is interpolated exactly
(it is a polynomial of known degree) at Chebyshev points and its roots are the eigenvalues of the
Chebyshev colleague matrix, which is well conditioned for roots in the interval. Every candidate
is then measured and the best one over the curve polished by a zoom search on kappa itself
(which can only raise the value; it matters where the interpolated g has lost relative accuracy,
at a sharp peak of a high-order span, and moves kappa by 1e-10 relative at most in our tests).

Guarantee: the value returned is kappa at a point of the curve, so it is never above the true
maximum beyond rounding, and it is the maximum up to the accuracy of the roots (about 1e-14 in t
for simple roots; kappa is flat at a maximum, so the relative error of kappa is below 1e-12 in
practice). Curvature is computed per span, with one-sided limits at the knots: at a C0 knot
(multiplicity order-1) the tangent may turn by an angle, a slope discontinuity the paper makes on
purpose, not a curvature. Where P' vanishes (its length falls below 1e-12 of the span's largest),
the curvature is unbounded and ``inf`` is returned with that parameter.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from numpy.polynomial import chebyshev

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import bezier_segments

SPEED_FLOOR = 1e-12  # |P'| below this fraction of the span's largest counts as a stop (cusp)
ROOT_IMAG = 1e-3  # roots with a larger imaginary part (in [-1, 1] units) are not candidates
POLISH_WIDTH = 1e-4  # half-width (in the span's local parameter) of the final zoom search
POLISH_POINTS = 65  # kappa values per zoom step; the window then shrinks 16 times


def _hodographs(segment: np.ndarray) -> list[np.ndarray]:
    """Control points of the first three derivatives of a Bezier segment (in its parameter t)."""
    out, points = [], segment
    for _ in range(3):
        d = points.shape[0] - 1
        points = d * np.diff(points, axis=0) if d > 0 else np.zeros((1, segment.shape[1]))
        out.append(points)
    return out


@cache
def _binomials(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Exponents 0..d and binomial coefficients C(d, r)."""
    r = np.arange(d + 1)
    return r, np.array([math.comb(d, int(i)) for i in r], dtype=float)


def _bernstein(control: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(len(t), dim) points of the Bezier polynomial with these control points."""
    d = control.shape[0] - 1
    r, c = _binomials(d)
    basis = c * t[:, None] ** r * (1.0 - t[:, None]) ** (d - r)
    return basis @ control


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product as (M, 1) in the plane and (M, 3) in space."""
    if a.shape[1] == 2:
        return (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])[:, None]
    return np.cross(a, b)


class _Segment:
    """One Bezier segment and the curvature quantities along it."""

    def __init__(self, control: np.ndarray) -> None:
        self.control = control
        self.degree = control.shape[0] - 1
        self.d1, self.d2, self.d3 = _hodographs(control)

    def terms(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """P', P'', P''', X = P' x P'', Y = P' x P''' at t."""
        p1, p2, p3 = (_bernstein(h, t) for h in (self.d1, self.d2, self.d3))
        return p1, p2, p3, _cross(p1, p2), _cross(p1, p3)

    def kappa(self, t: np.ndarray) -> np.ndarray:
        p1, p2 = _bernstein(self.d1, t), _bernstein(self.d2, t)
        x = _cross(p1, p2)
        s = np.einsum("ij,ij->i", p1, p1)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.linalg.norm(x, axis=1) / s**1.5
        return np.where(s > 0.0, k, math.inf)

    def critical_polynomial(self, x: np.ndarray) -> np.ndarray:
        """g at Chebyshev abscissae x in [-1, 1] (t = (x + 1) / 2), and the size of its terms."""
        p1, p2, _, cx, cy = self.terms(0.5 * (x + 1.0))
        s = np.einsum("ij,ij->i", p1, p1)
        xy = np.einsum("ij,ij->i", cx, cy)
        xx = np.einsum("ij,ij->i", cx, cx)
        v = np.einsum("ij,ij->i", p1, p2)
        return np.stack([xy * s - 3.0 * xx * v, np.abs(xy * s) + 3.0 * np.abs(xx * v)])


def _real_roots(coef: np.ndarray, scale: float) -> np.ndarray:
    """Real roots in [-1, 1] of a Chebyshev series, or the empty array when it vanishes."""
    keep = np.flatnonzero(np.abs(coef) > 1e-15 * max(scale, np.abs(coef).max()))
    if keep.size == 0 or np.abs(coef).max() <= 1e-14 * scale:
        return np.empty(0)  # identically zero to rounding: kappa is constant on the span
    coef = coef[: keep[-1] + 1]
    if coef.size < 2:
        return np.empty(0)
    roots = chebyshev.chebroots(coef)
    real = roots[np.abs(roots.imag) <= ROOT_IMAG].real
    return np.clip(real[(real >= -1.0 - 1e-9) & (real <= 1.0 + 1e-9)], -1.0, 1.0)


@cache
def _chebyshev_interpolation(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The n + 1 Chebyshev points of the first kind and the matrix taking values there to the
    coefficients of the interpolating Chebyshev series of degree n (the inverse of a
    well-conditioned, scaled-orthogonal Vandermonde matrix)."""
    x = chebyshev.chebpts1(n + 1)
    return x, np.linalg.inv(chebyshev.chebvander(x, n))


def _chebyshev_roots(values_at, degree: int) -> np.ndarray:
    """Roots in t in [0, 1] of a polynomial of at most ``degree``, sampled by ``values_at(x)``
    (returning value and term size rows) at degree + 1 Chebyshev points."""
    x, to_coef = _chebyshev_interpolation(max(degree, 1))
    values, size = values_at(x)
    return 0.5 * (_real_roots(to_coef @ values, float(size.max())) + 1.0)


def _speed_bounds(d1: np.ndarray) -> tuple[float, float]:
    """Bounds (low, high) of s = |P'|**2 over the segment from the Bernstein coefficients of s (the
    product of the hodograph with itself, degree 2m): s lies between their least and largest."""
    m = d1.shape[0] - 1
    _, c = _binomials(m)
    _, c2 = _binomials(2 * m)
    weighted = c[:, None] * d1
    coef = np.zeros(2 * m + 1)
    for i in range(m + 1):
        coef[i : i + m + 1] += weighted @ weighted[i]
    coef /= c2
    return float(coef.min()), float(coef.max())


def _speed_stop(seg: _Segment) -> float | None:
    """Local parameter where |P'| vanishes (to SPEED_FLOOR of its largest value), else None. The
    Bernstein bounds of |P'|**2 settle the usual case (far from a stop) without the roots: there
    the roots' test could not find one either."""
    if seg.degree < 2:
        speed = np.linalg.norm(seg.d1[0])
        return 0.0 if speed == 0.0 else None
    low, high = _speed_bounds(seg.d1)
    if low > SPEED_FLOOR**2 * high:
        return None

    def derivative_of_s(x: np.ndarray) -> np.ndarray:
        t = 0.5 * (x + 1.0)
        p1, p2 = _bernstein(seg.d1, t), _bernstein(seg.d2, t)
        v = np.einsum("ij,ij->i", p1, p2)
        return np.stack([v, np.linalg.norm(p1, axis=1) * np.linalg.norm(p2, axis=1)])

    t = np.r_[0.0, 1.0, _chebyshev_roots(derivative_of_s, 2 * seg.degree - 3), np.linspace(0.0, 1.0, 17)]
    p1 = _bernstein(seg.d1, t)
    s = np.einsum("ij,ij->i", p1, p1)
    if s.min() <= SPEED_FLOOR**2 * s.max():
        return float(t[int(np.argmin(s))])
    return None


def _polish(seg: _Segment, kappa: float, t0: float) -> tuple[float, float]:
    """Zoom search for the local maximum of kappa near t0: a grid of POLISH_POINTS values over a
    window that shrinks 16 times per step (so the next window spans two grid steps either side of
    the best point), from POLISH_WIDTH down to rounding. Never returns less than ``kappa``."""
    width = POLISH_WIDTH
    while width > 1e-16:
        t = np.clip(t0 + np.linspace(-width, width, POLISH_POINTS), 0.0, 1.0)
        k = seg.kappa(t)
        i = int(np.argmax(k))
        if k[i] > kappa:
            kappa, t0 = float(k[i]), float(t[i])
        width /= 16.0
    return kappa, t0


def _segment_max(seg: _Segment) -> tuple[float, float]:
    """(kappa_max, t) over the candidates of one Bezier segment: its ends, the roots of g, and
    (harmlessly, as a cross-check) the Chebyshev nodes; inf where P' vanishes."""
    if seg.degree < 2:
        return 0.0, 0.0
    stop = _speed_stop(seg)
    if stop is not None:
        return math.inf, stop
    nodes = 0.5 * (chebyshev.chebpts1(6 * seg.degree - 10) + 1.0)
    t = np.r_[0.0, 1.0, _chebyshev_roots(seg.critical_polynomial, 6 * seg.degree - 11), nodes]
    k = seg.kappa(t)
    best = int(np.argmax(k))
    return float(k[best]), float(t[best])


def max_curvature(curve: BSplineCurve) -> tuple[float, float]:
    """Maximum curvature of the continuous curve and the parameter where it occurs.

    Planar ``|x'y'' - y'x''| / |P'|**3``, spatial ``|P' x P''| / |P'|**3``; see the module docstring
    for the method (roots of the critical polynomial per knot span) and its guarantee. Returns
    ``(0.0, start)`` for curves of order 2 (straight spans) and ``(inf, u)`` where P' vanishes.
    """
    segments, lo, hi = bezier_segments(curve)
    best = -1.0
    where: tuple[_Segment | None, float, int] = (None, 0.0, 0)
    for j, control in enumerate(segments):
        seg = _Segment(control)
        kappa, t = _segment_max(seg)
        if kappa > best:
            best, where = kappa, (seg, t, j)
        if math.isinf(best):
            break
    top, t, j = where
    if math.isfinite(best) and top is not None and top.degree >= 2:
        best, t = _polish(top, best, t)
    return float(best), float(lo[j] + t * (hi[j] - lo[j]))
