"""Maximum curvature of the continuous curve against an independent dense reference: scipy's
BSpline derivatives at 10^5 parameters, the highest local maxima refined by bounded Brent."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.optimize import minimize_scalar

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.curvature import max_curvature

DENSE = 100_001
RELATIVE = 1e-9


class Reference:
    """kappa of a curve by scipy: planar |x'y'' - y'x''| / |P'|^3, spatial |P' x P''| / |P'|^3."""

    def __init__(self, curve: BSplineCurve) -> None:
        self.spline = BSpline(np.array(curve.knots), np.array(curve.control_points), curve.degree)
        self.domain = curve.domain

    def kappa(self, u) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))
        d1, d2 = self.spline(u, nu=1), self.spline(u, nu=2)
        if d1.shape[1] == 2:
            cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
        else:
            cross = np.linalg.norm(np.cross(d1, d2), axis=1)
        return cross / np.linalg.norm(d1, axis=1) ** 3

    def near(self, u: float) -> np.ndarray:
        """kappa at u and just either side (one-sided limits at a knot where kappa jumps)."""
        lo, hi = self.domain
        step = 1e-11 * (hi - lo)
        return self.kappa(np.clip([u - step, u, u + step], lo, hi))

    def maximum(self, samples: int = DENSE, n_maxima: int = 6) -> float:
        lo, hi = self.domain
        u = np.linspace(lo, hi, samples)
        k = self.kappa(u)
        peaks = np.r_[np.flatnonzero((k[1:-1] >= k[:-2]) & (k[1:-1] >= k[2:])) + 1, 0, samples - 1]
        best = float(k.max())
        for i in peaks[np.argsort(-k[peaks])][:n_maxima]:
            centre, width = u[i], (hi - lo) / (samples - 1)
            for _ in range(2):  # search an offset from the centre: scipy stops at sqrt(eps)*|x|
                res = minimize_scalar(
                    lambda s: -self.kappa(min(max(centre + s, lo), hi))[0],
                    bounds=(-width, width),
                    method="bounded",
                    options={"xatol": 1e-15 * (hi - lo)},
                )
                best = max(best, -float(res.fun))
                centre, width = centre + float(res.x), 1e-3 * width
        return best


def check_max(curve: BSplineCurve) -> tuple[float, float, float]:
    """max_curvature against the reference; returns (kappa, u, reference)."""
    kappa, u = max_curvature(curve)
    ref = Reference(curve)
    expected = ref.maximum()
    lo, hi = curve.domain
    assert lo <= u <= hi
    # a real value of the curve's curvature at u (one-sided at a knot) ...
    assert np.abs(ref.near(u) - kappa).min() <= 1e-10 * kappa
    # ... and the maximum: not below the refined dense maximum, nor above it beyond its accuracy
    assert kappa >= expected * (1 - RELATIVE)
    assert kappa <= expected * (1 + RELATIVE)
    return kappa, u, expected


def random_curve(seed: int, order: int, kind: str, dim: int) -> BSplineCurve:
    rng = np.random.default_rng(seed)
    n_control = order + int(rng.integers(1, 6))
    points = rng.normal(0, 3.0, (n_control, dim))
    points[:, 0] += np.linspace(-8, 8, n_control)
    n_inner = n_control - order
    if kind == "uniform":
        return BSplineCurve(points, order, "clamped")
    inner = np.sort(rng.uniform(0.5, 9.5, n_inner))
    if kind == "repeated":
        m = min(order - 1, n_inner)
        inner[:m] = inner[0]
        inner = np.sort(inner)
    return BSplineCurve(points, order, np.r_[np.zeros(order), inner, np.full(order, 10.0)])


CASES = [
    (seed, order, kind, dim)
    for seed, (order, kind, dim) in enumerate(
        [
            (3, "uniform", 2),
            (4, "uniform", 2),
            (4, "nonuniform", 2),
            (4, "repeated", 2),
            (5, "nonuniform", 2),
            (6, "repeated", 2),
            (7, "uniform", 2),
            (8, "nonuniform", 2),
            (10, "repeated", 2),
            (10, "uniform", 2),
            (3, "repeated", 2),
            (4, "uniform", 3),
            (5, "repeated", 3),
            (7, "nonuniform", 3),
            (9, "uniform", 3),
        ]
    )
]


@pytest.mark.parametrize("seed,order,kind,dim", CASES)
def test_random_curves(seed, order, kind, dim):
    check_max(random_curve(seed, order, kind, dim))


def test_parabola_exactly():
    """x = 2t - 1, y = x^2: the curvature 2 / (1 + 4x^2)^1.5 peaks at 2 at the vertex, t = 1/2."""
    kappa, u = max_curvature(BSplineCurve.bezier([(-1, 1), (0, -1), (1, 1)]))
    assert kappa == pytest.approx(2.0, rel=1e-14) and u == pytest.approx(0.5, abs=1e-9)


def test_sharp_bend_between_samples():
    """A tight hairpin in one span of a 7-point cubic: a peak far narrower than the paper's
    31-sample spacing, found to the reference's accuracy."""
    points = [(0, 0), (2, 0), (4, 0), (5, 3), (4.02, 0.01), (6, 0), (8, 0)]
    kappa, u, ref = check_max(BSplineCurve(points, 4))
    sampled = Reference(BSplineCurve(points, 4)).kappa(np.linspace(0, 4, 31)).max()
    assert kappa > 2 * sampled


def test_c0_knot_is_not_a_curvature():
    """At a knot of multiplicity order-1 the tangent turns (a corner); the spans either side are
    straight lines, so the curvature of the curve is 0 everywhere else."""
    curve = BSplineCurve([(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (3, 3)], 4, [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2])
    kappa, u = max_curvature(curve)
    assert kappa == pytest.approx(0.0, abs=1e-12)


def test_order_two_and_straight_curves():
    assert max_curvature(BSplineCurve([(0, 0), (1, 2), (3, 1)], 2)) == (0.0, 0.0)
    kappa, _ = max_curvature(BSplineCurve([(0, 0), (1, 1), (2, 2), (5, 5), (6, 6)], 4))
    assert kappa <= 1e-12


def test_stop_is_unbounded():
    """Two coincident control points at the start: P'(0) = 0, the curve has a cusp-like stop."""
    kappa, u = max_curvature(BSplineCurve.bezier([(0, 0), (0, 0), (1, 0), (1, 1)]))
    assert math.isinf(kappa) and u == 0.0


def test_reference_is_independent_of_parameterization():
    """The same curve with its knot vector scaled: the same maximum, at the scaled parameter."""
    curve = random_curve(3, 4, "nonuniform", 2)
    scaled = BSplineCurve(curve.control_points, 4, np.asarray(curve.knots) * 7.5)
    k1, u1 = max_curvature(curve)
    k2, u2 = max_curvature(scaled)
    assert k2 == pytest.approx(k1, rel=1e-12) and u2 == pytest.approx(7.5 * u1, rel=1e-9)


def test_interior_stop_is_unbounded():
    """A cubic going out and back along a line: P' vanishes at t = (5 -+ sqrt 5) / 10 inside the
    span, where the Bernstein bounds of |P'|**2 cannot exclude a stop and the roots find it."""
    kappa, u = max_curvature(BSplineCurve.bezier([(0, 0), (2, 0), (-1, 0), (1, 0)]))
    assert math.isinf(kappa)
    assert min(abs(u - (5 - math.sqrt(5)) / 10), abs(u - (5 + math.sqrt(5)) / 10)) < 1e-6


@pytest.mark.parametrize("seed", range(20))
def test_speed_bounds_hold(seed):
    """The Bernstein bounds of |P'|**2 bracket it on the segment (scipy's BPoly evaluates P'),
    and are attained at the ends."""
    from scipy.interpolate import BPoly

    from splinesynth.geometry.curvature import _speed_bounds

    rng = np.random.default_rng(seed)
    d1 = rng.normal(size=(int(rng.integers(2, 7)), int(rng.integers(2, 4))))
    t = np.linspace(0.0, 1.0, 2001)
    speed2 = (BPoly(d1[:, None, :], [0.0, 1.0])(t) ** 2).sum(axis=1)
    low, high = _speed_bounds(d1)
    assert low <= speed2.min() + 1e-12 and speed2.max() <= high + 1e-12
    assert min(speed2[0], speed2[-1]) >= low - 1e-12
