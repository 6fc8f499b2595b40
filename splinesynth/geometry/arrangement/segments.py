"""Exact planar curve pieces read from drawings: straight lines, elliptic arcs (circles and arcs
included) and rational Bézier curves (B-splines are split into them). Each piece can be reversed
and flattened into chords that carry a bound on how far the true curve strays from them, which is
what conservative flattening (``flatten``) needs.

Flattening returns ``(points, left, right)``: ``points`` (k+1, 2) on the true curve, and for each
chord ``points[i] -> points[i+1]`` the largest distance of the curve from the chord's line on its
left and on its right side (>= 0). Every chord is short enough that its piece of curve projects
onto the chord itself (the curve's direction never turns back against it), so the piece lies in
the rectangle spanned by the chord and those two distances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Flat = tuple[np.ndarray, np.ndarray, np.ndarray]


def _side_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Largest distance of ``points`` from the line a -> b on its left and on its right."""
    chord = b - a
    length = math.hypot(chord[0], chord[1])
    if length == 0.0:
        dist = np.linalg.norm(points - a, axis=1).max(initial=0.0)
        return float(dist), float(dist)
    signed = (chord[0] * (points[:, 1] - a[1]) - chord[1] * (points[:, 0] - a[0])) / length
    return float(max(signed.max(initial=0.0), 0.0)), float(max(-signed.min(initial=0.0), 0.0))


@dataclass(frozen=True)
class Line:
    """Straight piece from ``a`` to ``b`` ((2,) each)."""

    a: np.ndarray
    b: np.ndarray

    @property
    def start(self) -> np.ndarray:
        return self.a

    @property
    def end(self) -> np.ndarray:
        return self.b

    def reversed(self) -> Line:
        return Line(self.b, self.a)

    def hull(self) -> np.ndarray:
        """Points whose convex hull holds the piece (for bounding boxes)."""
        return np.array([self.a, self.b])

    def midpoint(self) -> np.ndarray:
        """The point halfway along the parameter (to tell pieces apart)."""
        return 0.5 * (self.a + self.b)

    def flatten(self, tol: float) -> Flat:
        return np.array([self.a, self.b]), np.zeros(1), np.zeros(1)


@dataclass(frozen=True)
class EllipticArc:
    """``center + u cos t + v sin t`` for t from ``t0`` to ``t1`` (either direction). Circles,
    arcs and ellipses, also after any affine map (u and v need not be orthogonal)."""

    center: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t0: float
    t1: float

    def point(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self.center + np.multiply.outer(np.cos(t), self.u) + np.multiply.outer(np.sin(t), self.v)

    def tangent(self, t: np.ndarray | float) -> np.ndarray:
        """Derivative along the direction of travel."""
        t = np.asarray(t, dtype=float)
        sign = 1.0 if self.t1 >= self.t0 else -1.0
        return sign * (np.multiply.outer(-np.sin(t), self.u) + np.multiply.outer(np.cos(t), self.v))

    @property
    def start(self) -> np.ndarray:
        return self.point(self.t0)

    @property
    def end(self) -> np.ndarray:
        return self.point(self.t1)

    def reversed(self) -> EllipticArc:
        return EllipticArc(self.center, self.u, self.v, self.t1, self.t0)

    def hull(self) -> np.ndarray:
        """The arc's ends and the points where x or y turns within its sweep: their box is the
        arc's (the whole ellipse's box would make a nearly straight arc of huge radius span the
        drawing's extent, and the default gap tolerance with it)."""
        lo, hi = sorted((self.t0, self.t1))
        turns = np.arctan2(self.v, self.u)  # x (resp. y) is extreme where -u sin t + v cos t = 0
        t = np.concatenate([turns, turns + math.pi])
        t = lo + np.mod(t - lo, 2.0 * math.pi)  # each turn's first parameter from lo on
        inside = t[t <= hi]
        return self.point(np.concatenate([[self.t0, self.t1], inside]))

    def midpoint(self) -> np.ndarray:
        return self.point(0.5 * (self.t0 + self.t1))

    def flatten(self, tol: float) -> Flat:
        """Chords at equal parameter steps. The arc is the affine image of a unit-circle arc, and an
        affine map scales all distances from a line by one factor, so the curve's farthest point
        from each chord is the image of the circle's: the parameter midpoint (exact sagitta)."""
        span = abs(self.t1 - self.t0)
        radius = float(np.linalg.norm(np.column_stack([self.u, self.v]), 2))
        if radius == 0.0 or span == 0.0:
            raise ValueError("elliptic arc of zero size")
        ratio = min(max(1.0 - tol / radius, -1.0), 1.0)
        step = min(math.pi / 4, 2.0 * math.acos(ratio)) if tol > 0 else math.pi / 4
        n = max(1, math.ceil(span / max(step, 1e-9) - 1e-9))
        while True:
            t = np.linspace(self.t0, self.t1, n + 1)
            pts = self.point(t)
            chords = np.diff(pts, axis=0)
            tan = self.tangent(t)
            forward = np.minimum(np.einsum("ij,ij->i", tan[:-1], chords), np.einsum("ij,ij->i", tan[1:], chords))
            if np.all(forward > 0) or n > 1 << 20:
                break
            n *= 2
        mid = self.point(0.5 * (t[:-1] + t[1:]))
        length = np.hypot(chords[:, 0], chords[:, 1])
        signed = (chords[:, 0] * (mid[:, 1] - pts[:-1, 1]) - chords[:, 1] * (mid[:, 0] - pts[:-1, 0])) / length
        return pts, np.maximum(signed, 0.0), np.maximum(-signed, 0.0)


@dataclass(frozen=True)
class Bezier:
    """Rational Bézier curve: control points (d+1, 2), positive weights (d+1,) or None."""

    points: np.ndarray
    weights: np.ndarray | None = None

    @property
    def start(self) -> np.ndarray:
        return self.points[0]

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]

    def reversed(self) -> Bezier:
        return Bezier(self.points[::-1].copy(), None if self.weights is None else self.weights[::-1].copy())

    def hull(self) -> np.ndarray:
        return self.points

    def midpoint(self) -> np.ndarray:
        return self.point(0.5)[0]

    def homogeneous(self) -> np.ndarray:
        """(d+1, 3): weighted points and weights."""
        w = np.ones(len(self.points)) if self.weights is None else self.weights
        return np.column_stack([self.points * w[:, None], w])

    def point(self, t: np.ndarray | float) -> np.ndarray:
        """Evaluation by de Casteljau (reference use; flattening never evaluates)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        h = np.repeat(self.homogeneous()[None], len(t), axis=0)
        for _ in range(len(self.points) - 1):
            h = (1 - t)[:, None, None] * h[:, :-1] + t[:, None, None] * h[:, 1:]
        return h[:, 0, :2] / h[:, 0, 2:]

    def split(self) -> tuple[Bezier, Bezier]:
        """The two halves at t = 1/2."""
        h = self.homogeneous()
        left, right = [h[0]], [h[-1]]
        while len(h) > 1:
            h = 0.5 * (h[:-1] + h[1:])
            left.append(h[0])
            right.append(h[-1])
        halves = []
        for part in (np.array(left), np.array(right[::-1])):
            w = part[:, 2]
            halves.append(Bezier(part[:, :2] / w[:, None], None if self.weights is None else w))
        return halves[0], halves[1]

    def _flat_enough(self, tol: float) -> bool:
        a, b = self.points[0], self.points[-1]
        chord = b - a
        if not np.any(chord):
            return False
        left, right = _side_distances(self.points, a, b)
        legs = np.diff(self.points, axis=0)
        return max(left, right) <= tol and bool(np.all(legs @ chord >= 0))

    def flatten(self, tol: float) -> Flat:
        """Halve until the control polygon lies within ``tol`` of the chord and runs along it; by the
        convex-hull property the curve then lies within the control points' side distances."""
        todo, done = [(self, 0)], []
        while todo:
            piece, depth = todo.pop()
            if not np.any(np.ptp(piece.points, axis=0)):
                continue  # a point: nothing to bound
            if piece._flat_enough(tol) or depth >= 40:
                done.append(piece)
            else:
                first, second = piece.split()
                todo += [(second, depth + 1), (first, depth + 1)]
        if not done:
            raise ValueError("Bézier curve of zero size")
        pts = np.array([done[0].points[0]] + [p.points[-1] for p in done])
        sides = np.array([_side_distances(p.points, p.points[0], p.points[-1]) for p in done])
        return pts, sides[:, 0], sides[:, 1]


Segment = Line | EllipticArc | Bezier


def bspline_beziers(
    control: np.ndarray, knots: np.ndarray, degree: int, weights: np.ndarray | None = None
) -> list[Segment]:
    """Split a (rational) B-spline over its domain [knots[p], knots[n+1]] into Bézier pieces by
    knot insertion (Boehm) in homogeneous coordinates: every knot gets multiplicity ``degree``.

    Parameters
    ----------
    control : (n+1, 2) float;  knots : (n+p+2,) float, non-decreasing;  degree : p >= 1;
    weights : (n+1,) float > 0, or None for a polynomial spline.
    """
    control = np.asarray(control, dtype=float)
    knots = np.asarray(knots, dtype=float)
    p = int(degree)
    n = len(control) - 1
    if p < 1 or n < p or len(knots) != n + p + 2 or np.any(np.diff(knots) < 0):
        raise ValueError(f"inconsistent B-spline (degree {p}, {n + 1} control points, {len(knots)} knots)")
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
        if len(weights) != n + 1 or np.any(weights <= 0) or not np.all(np.isfinite(weights)):
            raise ValueError("rational B-spline needs one positive weight per control point")
        if np.allclose(weights, weights[0], rtol=1e-14, atol=0):
            weights = None
    w = np.ones(n + 1) if weights is None else weights
    h = np.column_stack([control * w[:, None], w])
    lo, hi = knots[p], knots[n + 1]
    if not hi > lo:
        raise ValueError("B-spline with an empty parameter domain")
    for value in np.unique(knots[(knots >= lo) & (knots <= hi)]):
        while np.count_nonzero(knots == value) < p:
            k = min(int(np.searchsorted(knots, value, side="right")) - 1, len(h) - 1)
            alpha = np.ones(len(h) + 1)
            idx = np.arange(k - p + 1, k + 1)
            alpha[idx] = (value - knots[idx]) / (knots[idx + p] - knots[idx])
            new = np.empty((len(h) + 1, 3))
            new[: k - p + 1] = h[: k - p + 1]
            new[idx] = (1 - alpha[idx])[:, None] * h[idx - 1] + alpha[idx][:, None] * h[idx]
            new[k + 1 :] = h[k:]
            h = new
            knots = np.insert(knots, k + 1, value)
    pieces: list[Segment] = []
    for k in range(p, len(h)):
        if knots[k] < knots[k + 1] and knots[k] >= lo and knots[k + 1] <= hi:
            part = h[k - p : k + 1]
            pts = part[:, :2] / part[:, 2:]
            if not np.any(np.ptp(pts, axis=0)):
                continue  # a span of zero size
            if p == 1:
                pieces.append(Line(pts[0], pts[1]))
            else:
                pieces.append(Bezier(pts, None if weights is None else part[:, 2].copy()))
    return pieces
