"""Tensor-product B-spline surfaces ``S(u, v) = sum_a sum_b p_ab N_a(u) M_b(v)``: the same knot rules,
validation and Cox-de Boor kernels as the curves (geometry/bspline.py), applied along each direction,
then one contraction of the control net with the two basis matrices."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.bspline import basis_derivatives, find_spans, make_knots

Params = float | np.ndarray | Sequence[float]


def basis_matrix(knots: np.ndarray, order: int, u: np.ndarray, m: int = 0) -> np.ndarray:
    """Dense ``(len(u), n_control)`` matrix of the m-th derivatives of all basis functions at u.

    knots : (n_control + order,) float, already validated; u : (M,) float inside the domain.
    """
    degree = order - 1
    n_control = knots.size - order
    spans = find_spans(knots, degree, n_control, u)
    ders = basis_derivatives(knots, degree, spans, u, m)
    out = np.zeros((u.size, n_control))
    cols = spans[:, None] - degree + np.arange(order)[None, :]
    np.put_along_axis(out, cols, ders[:, m, :], axis=1)
    return out


class BSplineSurface:
    """A clamped tensor-product B-spline surface in 3D.

    control_points : (nu, nv, 3) float; the outer index runs along u (as STEP's
        control_points_list), so ``control_points[a, b]`` multiplies ``N_a(u) M_b(v)``.
    knots_u : (nu + ku,) float, knots_v : (nv + kv,) float -- clamped, non-decreasing, interior
        multiplicity <= order-1 ("clamped" uniform, "bezier" or explicit values).
    order_u, order_v : ku, kv (degree order-1), 2..10 each.
    """

    __slots__ = ("control_points", "knots_u", "knots_v", "order_u", "order_v")

    def __init__(
        self,
        control_points: np.ndarray | Sequence,
        order_u: int,
        order_v: int,
        knots_u: str | Sequence[float] | np.ndarray = "clamped",
        knots_v: str | Sequence[float] | np.ndarray = "clamped",
    ) -> None:
        points = np.array(control_points, dtype=float)
        if points.ndim != 3 or points.shape[2] != 3:
            raise InputError(f"surface control points must be an (nu, nv, 3) array, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InputError("surface control points hold NaN or infinite values")
        order_u, order_v = int(order_u), int(order_v)
        try:
            self.knots_u = make_knots(knots_u, points.shape[0], order_u)
        except InputError as exc:
            raise InputError(f"u direction: {exc}") from None
        try:
            self.knots_v = make_knots(knots_v, points.shape[1], order_v)
        except InputError as exc:
            raise InputError(f"v direction: {exc}") from None
        self.control_points = points
        self.order_u, self.order_v = order_u, order_v
        for array in (self.control_points, self.knots_u, self.knots_v):
            array.setflags(write=False)

    @classmethod
    def bezier(cls, control_points: np.ndarray | Sequence) -> BSplineSurface:
        """The Bezier patch of this (nu, nv, 3) net (orders nu and nv)."""
        points = np.asarray(control_points, dtype=float)
        if points.ndim != 3:
            raise InputError(f"surface control points must be an (nu, nv, 3) array, got shape {points.shape}")
        return cls(points, points.shape[0], points.shape[1], "bezier", "bezier")

    @property
    def degree_u(self) -> int:
        return self.order_u - 1

    @property
    def degree_v(self) -> int:
        return self.order_v - 1

    @property
    def n_control_u(self) -> int:
        return self.control_points.shape[0]

    @property
    def n_control_v(self) -> int:
        return self.control_points.shape[1]

    @property
    def domain_u(self) -> tuple[float, float]:
        return float(self.knots_u[0]), float(self.knots_u[-1])

    @property
    def domain_v(self) -> tuple[float, float]:
        return float(self.knots_v[0]), float(self.knots_v[-1])

    def with_control_points(self, control_points: np.ndarray) -> BSplineSurface:
        """Same knots and orders, other control points (validated): (nu, nv, 3), or the net
        flattened u-major as (nu*nv, 3) (row a*nv + b is point (a, b))."""
        points = np.asarray(control_points, dtype=float)
        shape = (self.n_control_u, self.n_control_v, 3)
        if points.shape == (shape[0] * shape[1], 3):
            points = points.reshape(shape)
        elif points.shape != shape:
            raise InputError(
                f"control points must have shape {shape} or ({shape[0] * shape[1]}, 3), got {points.shape}"
            )
        return BSplineSurface(points, self.order_u, self.order_v, self.knots_u, self.knots_v)

    def sample_parameters(self, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
        """``(u (n_u,), v (n_v,))`` equally spaced over the two domains, ends included."""
        return np.linspace(*self.domain_u, int(n_u)), np.linspace(*self.domain_v, int(n_v))

    def basis_matrices(self, u: Params, v: Params, du: int = 0, dv: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``(Bu (len(u), nu), Bv (len(v), nv))``: the du-th / dv-th derivatives of every basis
        function along each direction, so that ``S_{du,dv}[i, j] = Bu[i] @ P @ Bv[j]``."""
        u = _params(u, self.domain_u, "u")
        v = _params(v, self.domain_v, "v")
        return (basis_matrix(self.knots_u, self.order_u, u, du), basis_matrix(self.knots_v, self.order_v, v, dv))

    def evaluate(self, u: Params, v: Params) -> np.ndarray:
        """Points on the grid u x v: ``(len(u), len(v), 3)``; a scalar u or v drops its axis
        (both scalars: ``(3,)``)."""
        return self.derivative(u, v, 0, 0)

    def derivative(self, u: Params, v: Params, du: int = 1, dv: int = 0) -> np.ndarray:
        """Partial derivative ``d^(du+dv) S / du^du dv^dv`` on the grid u x v, shaped like
        :meth:`evaluate`."""
        if du < 0 or dv < 0:
            raise InputError(f"derivative orders must be >= 0, got du={du}, dv={dv}")
        bu, bv = self.basis_matrices(u, v, du, dv)
        values = np.einsum("ia,abk,jb->ijk", bu, self.control_points, bv, optimize=True)
        return values[(0 if np.ndim(u) == 0 else slice(None)), (0 if np.ndim(v) == 0 else slice(None))]

    def normal(self, u: Params, v: Params) -> np.ndarray:
        """Unit normals along ``S_u x S_v`` on the grid u x v, shaped like :meth:`evaluate`;
        the zero vector where the surface is degenerate (S_u x S_v = 0, e.g. a collapsed edge)."""
        n = np.cross(self.derivative(u, v, 1, 0), self.derivative(u, v, 0, 1))
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        return np.divide(n, length, out=np.zeros_like(n), where=length > 0)

    def tessellate(self, n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
        """Triangles on the n_u x n_v parameter grid of :meth:`sample_parameters`.

        Returns ``vertices (n_u*n_v, 3)`` (u-major: row i*n_v + j is S(u_i, v_j)) and
        ``triangles (2(n_u-1)(n_v-1), 3) int64``, each cell split along its (i, j)-(i+1, j+1)
        diagonal, wound so that the face normal follows ``S_u x S_v``.
        """
        if int(n_u) < 2 or int(n_v) < 2:
            raise InputError(f"a tessellation needs at least 2 x 2 samples, got {n_u} x {n_v}")
        u, v = self.sample_parameters(n_u, n_v)
        vertices = self.evaluate(u, v).reshape(-1, 3)
        index = np.arange(u.size * v.size, dtype=np.int64).reshape(u.size, v.size)
        c00, c10 = index[:-1, :-1].ravel(), index[1:, :-1].ravel()
        c11, c01 = index[1:, 1:].ravel(), index[:-1, 1:].ravel()
        triangles = np.concatenate([np.stack([c00, c10, c11], axis=1), np.stack([c00, c11, c01], axis=1)])
        return vertices, triangles

    def knot_multiplicities(self) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """``((u values, u counts), (v values, v counts))``: the STEP form of both knot vectors."""
        u_values, u_counts = np.unique(self.knots_u, return_counts=True)
        v_values, v_counts = np.unique(self.knots_v, return_counts=True)
        return (u_values, u_counts), (v_values, v_counts)

    def __repr__(self) -> str:
        return (
            f"BSplineSurface(order_u={self.order_u}, order_v={self.order_v}, "
            f"n_control=({self.n_control_u}, {self.n_control_v}), "
            f"knots_u={self.knots_u.tolist()}, knots_v={self.knots_v.tolist()})"
        )

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, BSplineSurface)
            and self.order_u == other.order_u
            and self.order_v == other.order_v
            and np.array_equal(self.knots_u, other.knots_u)
            and np.array_equal(self.knots_v, other.knots_v)
            and np.array_equal(self.control_points, other.control_points)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking arrays inside: not hashable


def _params(u: Params, domain: tuple[float, float], name: str) -> np.ndarray:
    """u as a flat float array, checked to lie in the domain."""
    u = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
    a, b = domain
    if not np.all(np.isfinite(u)) or u.min(initial=a) < a or u.max(initial=b) > b:
        raise InputError(f"parameter {name} must lie in the domain [{a}, {b}]")
    return u
