"""B-spline curves of any order with clamped knots: validation at the boundary, then a vectorized
Cox-de Boor evaluation (The NURBS Book, A2.2/A2.3) that builds the basis and derivative matrices the
annealer uses once per problem."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from math import factorial

import numpy as np

from splinesynth.errors import InputError

MIN_ORDER, MAX_ORDER = 2, 10
GAUSS_POINTS = 8  # Gauss-Legendre nodes per interval of BSplineCurve.length (exact for degree 15)
MAX_HALVINGS = 40  # halvings of an interval before length() takes the estimate it has
MAX_INTERVALS = 1 << 16  # intervals length() refines at once at most (then it takes the estimates it has)
ROUNDING = 64 * np.finfo(float).eps  # what two estimates of an interval may differ by from rounding alone


@cache
def _gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the Gauss-Legendre rule with ``points`` nodes on [-1, 1]."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    return nodes, weights


def clamped_uniform_knots(n_control: int, order: int) -> np.ndarray:
    """Uniform nonperiodic knots ``0 (k times), 1, 2, ..., (n-k+2) (k times)``; PAPER section 1."""
    _check_counts(n_control, order)
    interior = np.arange(1, n_control - order + 1, dtype=float)
    top = float(n_control - order + 1)
    return np.concatenate([np.zeros(order), interior, np.full(order, top)])


def bezier_knots(order: int) -> np.ndarray:
    """Knots of a Bezier curve of the given order: ``0 (k times), 1 (k times)``."""
    return np.concatenate([np.zeros(order), np.ones(order)])


def make_knots(spec: str | Sequence[float] | np.ndarray, n_control: int, order: int) -> np.ndarray:
    """Knot vector from a spec: ``"clamped"`` (uniform, the default), ``"bezier"`` or explicit values."""
    if isinstance(spec, str):
        if spec in ("clamped", "uniform", "clamped-uniform"):
            return clamped_uniform_knots(n_control, order)
        if spec == "bezier":
            if n_control != order:
                raise InputError(
                    f"knots = 'bezier' needs control_points == order, got {n_control} control points for order {order}"
                )
            return bezier_knots(order)
        raise InputError(f"unknown knot spec {spec!r}: use 'clamped', 'bezier' or a list of values")
    knots = np.asarray(spec, dtype=float)
    validate_knots(knots, n_control, order)
    return knots


def _check_counts(n_control: int, order: int) -> None:
    if not MIN_ORDER <= order <= MAX_ORDER:
        raise InputError(f"order must be in {MIN_ORDER}..{MAX_ORDER}, got {order}")
    if n_control < order:
        raise InputError(f"order {order} needs at least {order} control points, got {n_control}")


def validate_knots(knots: np.ndarray, n_control: int, order: int) -> None:
    """Raise InputError saying what is wrong unless ``knots`` is a clamped knot vector for
    ``n_control`` control points of the given order (interior multiplicity at most order-1)."""
    _check_counts(n_control, order)
    knots = np.asarray(knots, dtype=float)
    want = n_control + order
    if knots.ndim != 1 or knots.size != want:
        raise InputError(f"knot vector must have n+k+1 = {n_control} + {order} = {want} values, got {knots.size}")
    if not np.all(np.isfinite(knots)):
        raise InputError("knot vector holds NaN or infinite values")
    if np.any(np.diff(knots) < 0):
        i = int(np.argmax(np.diff(knots) < 0))
        raise InputError(f"knot vector must be non-decreasing: knot {i + 1} ({knots[i + 1]}) < knot {i} ({knots[i]})")
    if not (np.all(knots[:order] == knots[0]) and np.all(knots[-order:] == knots[-1])):
        raise InputError(f"knot vector must be clamped: first and last value repeated order = {order} times")
    if knots[0] == knots[-1]:
        raise InputError("knot vector spans an empty domain (first knot equals last knot)")
    values, counts = np.unique(knots[order:-order], return_counts=True)
    if values.size and (values[0] == knots[0] or values[-1] == knots[-1]):
        raise InputError(f"an end knot is repeated more than order = {order} times")
    if counts.size and counts.max() > order - 1:
        bad = values[int(np.argmax(counts))]
        raise InputError(f"interior knot {bad} has multiplicity {counts.max()}, at most order-1 = {order - 1} allowed")


def find_spans(knots: np.ndarray, degree: int, n_control: int, u: np.ndarray) -> np.ndarray:
    """Index s with knots[s] <= u < knots[s+1] (right-continuous; the last span at the end)."""
    spans = np.searchsorted(knots, u, side="right") - 1
    return np.clip(spans, degree, n_control - 1)


def basis_derivatives(knots: np.ndarray, degree: int, spans: np.ndarray, u: np.ndarray, n_deriv: int) -> np.ndarray:
    """Nonzero basis functions and their derivatives at each u.

    Returns ``ders : (M, n_deriv+1, degree+1)``: ``ders[i, m, r]`` is the m-th derivative of
    ``N_{spans[i]-degree+r}`` at ``u[i]`` (The NURBS Book, algorithm A2.3, vectorized over u).
    """
    p = degree
    m_pts = u.size
    ders = np.zeros((m_pts, n_deriv + 1, p + 1))
    n_deriv = min(n_deriv, p)  # derivatives above the degree are zero
    ndu = np.zeros((m_pts, p + 1, p + 1))
    ndu[:, 0, 0] = 1.0
    left = np.zeros((m_pts, p + 1))
    right = np.zeros((m_pts, p + 1))
    for j in range(1, p + 1):
        left[:, j] = u - knots[spans + 1 - j]
        right[:, j] = knots[spans + j] - u
        saved = np.zeros(m_pts)
        for r in range(j):
            ndu[:, j, r] = right[:, r + 1] + left[:, j - r]
            temp = ndu[:, r, j - 1] / ndu[:, j, r]
            ndu[:, r, j] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        ndu[:, j, j] = saved
    ders[:, 0, :] = ndu[:, :, p]
    for r in range(p + 1):
        a = np.zeros((2, m_pts, p + 1))
        a[0, :, 0] = 1.0
        s1, s2 = 0, 1
        for k in range(1, n_deriv + 1):
            d = np.zeros(m_pts)
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, :, 0] = a[s1, :, 0] / ndu[:, pk + 1, rk]
                d += a[s2, :, 0] * ndu[:, rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, :, j] = (a[s1, :, j] - a[s1, :, j - 1]) / ndu[:, pk + 1, rk + j]
                d += a[s2, :, j] * ndu[:, rk + j, pk]
            if r <= pk:
                a[s2, :, k] = -a[s1, :, k - 1] / ndu[:, pk + 1, r]
                d += a[s2, :, k] * ndu[:, r, pk]
            ders[:, k, r] = d
            s1, s2 = s2, s1
    for k in range(1, n_deriv + 1):
        ders[:, k, :] *= factorial(p) / factorial(p - k)
    return ders


class _DerivativePieces:
    """P' of a curve as a polynomial on each knot span, in the span's own coordinate t in [-1, 1]:
    its coefficients (lowest power first) interpolate P' at Chebyshev nodes of the span (exact:
    P' has degree k-2 there), so that quadratures evaluate a few multiply-adds per point."""

    def __init__(self, curve: BSplineCurve, breaks: np.ndarray) -> None:
        count = curve.degree  # coefficients of P' (degree k-2: one, a constant, for order 2)
        t = np.cos(np.pi * (np.arange(count) + 0.5) / count)
        self.middle, self.half = 0.5 * (breaks[:-1] + breaks[1:]), 0.5 * (breaks[1:] - breaks[:-1])
        u = self.middle[:, None] + self.half[:, None] * t[None, :]  # inside each span
        values = (curve.basis_matrix(u.ravel(), 1) @ curve.control_points).reshape(breaks.size - 1, count, -1)
        inverse = np.linalg.inv(np.vander(t, count, increasing=True))
        self.coefficients = np.einsum("kj,sjd->skd", inverse, values)  # (spans, count, dim)

    def gauss_length(self, a: np.ndarray, b: np.ndarray, span: np.ndarray) -> np.ndarray:
        """Gauss-Legendre estimates (len(a),) of the arc length over [a_i, b_i] inside span ``span[i]``."""
        if not a.size:
            return np.zeros(0)
        nodes, weights = _gauss_legendre(GAUSS_POINTS)
        half = 0.5 * (b - a)
        t = ((0.5 * (a + b) - self.middle[span]) / self.half[span])[:, None] + (half / self.half[span])[:, None] * nodes
        coefficients = self.coefficients[span]  # (m, count, dim)
        velocity = np.zeros((*t.shape, coefficients.shape[2]))
        for k in range(coefficients.shape[1] - 1, -1, -1):  # Horner
            velocity = velocity * t[:, :, None] + coefficients[:, None, k, :]
        return half * (np.sqrt(np.einsum("mgd,mgd->mg", velocity, velocity)) @ weights)


class BSplineCurve:
    """A clamped B-spline curve ``P(u) = sum_i p_i N_{i,k}(u)``.

    control_points : (n+1, dim) float, dim 2 or 3; the ends are interpolated.
    knots : (n+k+1,) float, clamped, non-decreasing, interior multiplicity <= k-1.
    order : k (degree k-1), 2..10.
    """

    __slots__ = ("control_points", "knots", "order")

    def __init__(
        self, control_points: np.ndarray | Sequence, order: int, knots: str | Sequence[float] | np.ndarray = "clamped"
    ) -> None:
        points = np.array(control_points, dtype=float)
        if points.ndim != 2 or points.shape[1] not in (2, 3):
            raise InputError(f"control points must be an (n+1, 2) or (n+1, 3) array, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InputError("control points hold NaN or infinite values")
        order = int(order)
        self.knots = make_knots(knots, len(points), order)
        self.control_points = points
        self.order = order
        self.control_points.setflags(write=False)
        self.knots.setflags(write=False)

    @classmethod
    def bezier(cls, control_points: np.ndarray | Sequence) -> BSplineCurve:
        """The Bezier curve of these control points (order = number of points)."""
        points = np.asarray(control_points, dtype=float)
        return cls(points, len(points), "bezier")

    @property
    def degree(self) -> int:
        return self.order - 1

    @property
    def dim(self) -> int:
        return self.control_points.shape[1]

    @property
    def n_control(self) -> int:
        return self.control_points.shape[0]

    @property
    def domain(self) -> tuple[float, float]:
        return float(self.knots[0]), float(self.knots[-1])

    def with_control_points(self, control_points: np.ndarray) -> BSplineCurve:
        """Same knots and order, other control points (validated)."""
        return BSplineCurve(control_points, self.order, self.knots)

    def with_knots(self, knots: np.ndarray | Sequence[float]) -> BSplineCurve:
        """Same control points and order, other knots (validated)."""
        return BSplineCurve(self.control_points, self.order, np.asarray(knots, dtype=float))

    def sample_parameters(self, n_samples: int) -> np.ndarray:
        """``n_samples`` parameters equally spaced over the domain, ends included (PAPER section 2)."""
        a, b = self.domain
        return np.linspace(a, b, int(n_samples))

    def basis_matrix(self, u: float | np.ndarray | Sequence[float], m: int = 0) -> np.ndarray:
        """Dense ``(len(u), n+1)`` matrix of the m-th derivatives of all basis functions at u."""
        u = self._params(u)
        spans = find_spans(self.knots, self.degree, self.n_control, u)
        ders = basis_derivatives(self.knots, self.degree, spans, u, m)
        out = np.zeros((u.size, self.n_control))
        cols = spans[:, None] - self.degree + np.arange(self.order)[None, :]
        np.put_along_axis(out, cols, ders[:, m, :], axis=1)
        return out

    def evaluate(self, u: float | np.ndarray | Sequence[float]) -> np.ndarray:
        """Points on the curve: ``(dim,)`` for a scalar u, ``(len(u), dim)`` otherwise."""
        return self.derivative(u, 0)

    def derivative(self, u: float | np.ndarray | Sequence[float], m: int = 1) -> np.ndarray:
        """m-th derivative ``d^m P / du^m`` at u, shaped like :meth:`evaluate`."""
        if m < 0:
            raise InputError(f"derivative order must be >= 0, got {m}")
        scalar = np.ndim(u) == 0
        values = self.basis_matrix(u, m) @ self.control_points
        return values[0] if scalar else values

    def length(self, rtol: float = 1e-12) -> float:
        """Arc length ``integral |P'(u)| du`` over the domain: Gauss-Legendre (GAUSS_POINTS nodes)
        on every knot span, each span halved until the halves agree with the whole within its share
        of ``rtol`` times the length, or within rounding (ROUNDING of their value: a span far
        shorter than the others that the curve crosses fast cannot meet a share of its width), or
        MAX_HALVINGS or MAX_INTERVALS is reached (|P'| is smooth inside a span, so this converges
        fast; near a stop of the curve the halving goes on longest). P' is a polynomial on each
        span: its coefficients come from one basis evaluation, and the halvings evaluate them."""
        breaks = np.unique(self.knots)
        pieces = _DerivativePieces(self, breaks)
        a, b, span = breaks[:-1], breaks[1:], np.arange(breaks.size - 1)
        whole = pieces.gauss_length(a, b, span)
        budget = rtol * float(whole.sum()) / (breaks[-1] - breaks[0])  # allowed error per parameter unit
        accepted: list[float] = []
        for _ in range(MAX_HALVINGS):
            mid = 0.5 * (a + b)
            halves = pieces.gauss_length(
                np.concatenate([a, mid]), np.concatenate([mid, b]), np.concatenate([span, span])
            )
            left, right = halves[: a.size], halves[a.size :]
            fine = left + right
            done = np.abs(fine - whole) <= np.maximum(budget * (b - a), ROUNDING * np.abs(fine))
            if 2 * np.count_nonzero(~done) > MAX_INTERVALS:
                done[:] = True
            accepted.extend(fine[done].tolist())
            todo = ~done
            a, b = np.concatenate([a[todo], mid[todo]]), np.concatenate([mid[todo], b[todo]])
            span = np.concatenate([span[todo], span[todo]])
            whole = np.concatenate([left[todo], right[todo]])
            if not a.size:
                break
        return math.fsum(accepted + whole.tolist())

    def curvature(self, u: float | np.ndarray | Sequence[float]) -> np.ndarray:
        """Curvature ``|P' x P''| / |P'|**3`` at u (2D and 3D): a float for a scalar u, ``(len(u),)``
        otherwise; ``inf`` where P' vanishes (the curve stops there). At a knot the value is the
        limit from the right, like :meth:`derivative`."""
        scalar = np.ndim(u) == 0
        d1 = np.atleast_2d(self.derivative(u, 1))
        d2 = np.atleast_2d(self.derivative(u, 2))
        if self.dim == 2:
            cross = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
        else:
            cross = np.linalg.norm(np.cross(d1, d2), axis=1)
        speed = np.linalg.norm(d1, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.where(speed > 0.0, cross / speed**3, np.inf)
        return kappa[0] if scalar else kappa

    def _params(self, u: float | np.ndarray | Sequence[float]) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        a, b = self.domain
        if not np.all(np.isfinite(u)) or u.min(initial=a) < a or u.max(initial=b) > b:
            raise InputError(f"parameters must lie in the domain [{a}, {b}]")
        return u

    def knot_multiplicities(self) -> tuple[np.ndarray, np.ndarray]:
        """Distinct knot values and how often each occurs (the STEP form of the knot vector)."""
        values, counts = np.unique(self.knots, return_counts=True)
        return values, counts

    def __repr__(self) -> str:
        return (
            f"BSplineCurve(order={self.order}, n_control={self.n_control}, dim={self.dim}, knots={self.knots.tolist()})"
        )

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, BSplineCurve)
            and self.order == other.order
            and np.array_equal(self.knots, other.knots)
            and np.array_equal(self.control_points, other.control_points)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking arrays inside: not hashable
