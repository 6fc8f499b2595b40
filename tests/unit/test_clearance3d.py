"""Certified clearance of spatial curves and B-spline surfaces against an independent reference.

The reference evaluates curves with scipy.interpolate.BSpline and surfaces as tensor products of
scipy's B-spline design matrices, measures signed distances by brute force (trimesh's closest point
on every hull triangle, the sign from a scipy Delaunay point location), samples densely and refines
the lowest local minima with scipy.optimize. Nothing of it goes through our evaluation or distance
code."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.interpolate import BSpline
from scipy.optimize import minimize, minimize_scalar
from scipy.spatial import Delaunay

from splinesynth import InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance3d import (
    SurfaceClearance,
    bezier_patches,
    certified_clearance_3d,
    certified_surface_clearance,
    sampled_clearance_3d,
)
from splinesynth.geometry.obstacles import Obstacle, pack_obstacles
from splinesynth.geometry.surface import BSplineSurface

ROUNDING = 1e-12  # times the scene size


# --------------------------------------------------------------------------- the reference


class Solids:
    """Signed distance to obstacles made of convex pieces (vertex sets), by brute force."""

    def __init__(self, obstacles: list[list[np.ndarray]]) -> None:
        self.pieces = [[(trimesh.convex.convex_hull(p), Delaunay(p)) for p in o] for o in obstacles]

    def per_obstacle(self, points: np.ndarray) -> np.ndarray:
        """(M, O) signed distance of the points to each obstacle (min over its pieces)."""
        points = np.atleast_2d(points)
        out = np.full((len(points), len(self.pieces)), np.inf)
        for i, pieces in enumerate(self.pieces):
            for hull, delaunay in pieces:
                tri = hull.triangles
                unsigned = np.empty(len(points))
                chunk = max(1, 200_000 // len(tri))
                for a in range(0, len(points), chunk):
                    p = points[a : a + chunk]
                    repeated = np.repeat(p, len(tri), axis=0)
                    near = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)), repeated)
                    dist = np.linalg.norm(near - repeated, axis=1)
                    unsigned[a : a + chunk] = dist.reshape(len(p), len(tri)).min(axis=1)
                inside = delaunay.find_simplex(points) >= 0
                out[:, i] = np.minimum(out[:, i], np.where(inside, -unsigned, unsigned))
        return out

    def packed(self):
        """The obstacles packed for our kernels (the first piece's hull stands for the mesh)."""
        obstacles = [
            Obstacle.from_mesh(o[0][0].vertices, o[0][0].faces, [h.vertices for h, _ in o]) for o in self.pieces
        ]
        return pack_obstacles(obstacles, 0.0)


def curve_reference(curve: BSplineCurve, solids: Solids, samples: int = 20_001) -> tuple[float, int]:
    """Min signed distance of the curve (dense samples, then bounded Brent around the lowest
    local minima) and the obstacle attaining it."""
    spline = BSpline(np.array(curve.knots), np.array(curve.control_points), curve.degree)
    lo, hi = curve.domain
    u = np.linspace(lo, hi, samples)
    table = solids.per_obstacle(spline(u))
    d = table.min(axis=1)
    best, where = float(d.min()), int(np.argmin(d))
    at = lambda s: float(solids.per_obstacle(spline(min(max(s, lo), hi))).min())
    interior = np.flatnonzero((d[1:-1] <= d[:-2]) & (d[1:-1] <= d[2:])) + 1
    for i in interior[np.argsort(d[interior])][:6]:
        centre, width = u[i], u[1] - u[0]
        res = minimize_scalar(
            lambda s: at(centre + s), bounds=(-width, width), method="bounded", options={"xatol": 1e-13 * (hi - lo)}
        )
        if res.fun < best:
            best, where = float(res.fun), int(np.searchsorted(u, centre + res.x))
    return best, int(np.argmin(table[min(where, samples - 1)]))


class Surface:
    """S(u, v) = B_u(u) P B_v(v)^T with scipy's B-spline design matrices."""

    def __init__(self, control: np.ndarray, knots_u, knots_v, order_u: int, order_v: int) -> None:
        self.control, self.tu, self.tv = control, np.asarray(knots_u, float), np.asarray(knots_v, float)
        self.ku, self.kv = order_u - 1, order_v - 1

    def grid(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        bu = BSpline.design_matrix(u, self.tu, self.ku).toarray()
        bv = BSpline.design_matrix(v, self.tv, self.kv).toarray()
        return np.einsum("ai,ijc,bj->abc", bu, self.control, bv)

    def at(self, u: float, v: float) -> np.ndarray:
        u = min(max(u, self.tu[0]), self.tu[-1])
        v = min(max(v, self.tv[0]), self.tv[-1])
        return self.grid(np.array([u]), np.array([v]))[0, 0]


def surface_reference(surface: Surface, solids: Solids, n: int = 151) -> tuple[float, int]:
    """Min signed distance of the surface over an n x n grid, refined by Nelder-Mead around the
    lowest grid minima; and the obstacle attaining it."""
    u = np.linspace(surface.tu[0], surface.tu[-1], n)
    v = np.linspace(surface.tv[0], surface.tv[-1], n)
    table = solids.per_obstacle(surface.grid(u, v).reshape(-1, 3))
    d = table.min(axis=1)
    best, arg = float(d.min()), int(np.argmin(table[int(np.argmin(d))]))
    f = lambda x: float(solids.per_obstacle(surface.at(*x)).min())
    for k in np.argsort(d)[:4]:
        x0 = np.array([u[k // n], v[k % n]])
        res = minimize(
            f,
            x0,
            method="Nelder-Mead",
            options={
                "xatol": 1e-12,
                "fatol": 1e-14,
                "maxiter": 4000,
                "initial_simplex": x0 + np.array([[0, 0], [1, 0], [0, 1]]) * (u[1] - u[0]),
            },
        )
        if res.fun < best:
            best = float(res.fun)
            arg = int(np.argmin(solids.per_obstacle(surface.at(*res.x))[0]))
    return best, arg


# --------------------------------------------------------------------------- scenes


def box(lo, hi) -> np.ndarray:
    return trimesh.creation.box(bounds=[lo, hi]).vertices


def three_polytopes() -> Solids:
    rng = np.random.default_rng(5)
    hull = rng.normal(size=(30, 3)) * [1.0, 0.8, 1.2] + [4.0, 1.0, 0.0]
    ico = trimesh.creation.icosphere(subdivisions=1, radius=1.2).vertices + [8.0, -1.0, 1.0]
    return Solids([[box([-1, -1, -1], [1, 1, 1])], [hull], [ico]])


def scale_of(points: np.ndarray, packed) -> float:
    allp = np.concatenate([points.reshape(-1, 3), packed.vertices])
    return float(np.linalg.norm(allp.max(axis=0) - allp.min(axis=0)))


def check(result, ref: float, accuracy: float, scale: float) -> None:
    """distance <= true minimum (never above the refined reference), within accuracy of it."""
    tiny = ROUNDING * scale
    assert result.distance <= ref + tiny
    assert ref - result.distance <= accuracy + 1e-10 * scale  # the reference's own resolution
    assert result.upper_bound - result.distance <= accuracy + tiny


SEVEN = np.array([[-3, -3, 0], [0, 2.5, 0.5], [2, -1, 2], [4, 3, 0], [6, -2, -1], [8, 2, 2], [11, 0, 0]], dtype=float)

CURVES = {
    "cubic, 7 points": BSplineCurve(SEVEN, 4),
    "bezier": BSplineCurve.bezier(SEVEN[:5]),
    "polyline": BSplineCurve(SEVEN, 2),
    "quintic": BSplineCurve(SEVEN, 5),
    "repeated knots": BSplineCurve(SEVEN, 4, [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2]),
    "outside": BSplineCurve(SEVEN + [0, 0, 3.5], 4),
}


# --------------------------------------------------------------------------- curves


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CURVES))
def test_curve_against_dense_reference(name):
    curve, solids = CURVES[name], three_polytopes()
    packed = solids.packed()
    result = certified_clearance_3d(curve, packed)
    ref, obstacle = curve_reference(curve, solids)
    scale = scale_of(curve.control_points, packed)
    check(result, ref, 1e-9 * scale, scale)
    assert result.obstacle == obstacle
    if name != "outside":
        assert result.distance < 0  # these cut through an obstacle
    point = np.asarray(curve.evaluate(result.parameter))
    assert abs(solids.per_obstacle(point).min() - result.upper_bound) <= 1e-12 * scale


@pytest.mark.slow
def test_coarse_accuracy_and_sampled():
    curve, solids = CURVES["outside"], three_polytopes()
    packed = solids.packed()
    ref, _ = curve_reference(curve, solids)
    coarse = certified_clearance_3d(curve, packed, accuracy=1e-3)
    check(coarse, ref, 1e-3, 15.0)
    sampled = sampled_clearance_3d(curve, packed, 2001)
    assert ref - 1e-12 <= sampled.distance <= ref + 1e-3
    assert sampled.upper_bound == sampled.distance


@pytest.mark.slow
def test_right_obstacle_among_several_pieces():
    # obstacle 1 is an L of two boxes; the curve passes closest to its second piece
    solids = Solids(
        [
            [box([-5, -5, -5], [-4, -4, -4])],
            [box([0, 0, 0], [1, 3, 1]), box([0, 0, 0], [3, 1, 1])],
            [box([6, 6, 6], [7, 7, 7])],
        ]
    )
    packed = solids.packed()
    curve = BSplineCurve([[-2, -1, 0.5], [2, -0.6, 0.5], [5, -1, 0.5]], 3)
    result = certified_clearance_3d(curve, packed)
    ref, obstacle = curve_reference(curve, solids)
    check(result, ref, 1e-9 * 20, 20.0)
    assert result.obstacle == obstacle == 1
    assert ref > 0


def test_no_obstacles_and_bad_input():
    packed = pack_obstacles([], 0.0)
    result = certified_clearance_3d(CURVES["bezier"], packed)
    assert (result.distance, result.obstacle, result.upper_bound) == (math.inf, -1, math.inf)
    assert math.isnan(result.parameter)
    assert sampled_clearance_3d(CURVES["bezier"], packed).obstacle == -1
    flat = np.array([[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]]], dtype=float)
    s = certified_surface_clearance(BSplineSurface(flat, 2, 2, [0, 0, 1, 1], [0, 0, 1, 1]), packed)
    assert (s.distance, s.obstacle) == (math.inf, -1)
    solid = three_polytopes().packed()
    with pytest.raises(InputError):
        certified_clearance_3d(BSplineCurve([[0, 0], [1, 1]], 2), solid)
    with pytest.raises(InputError):
        certified_clearance_3d(CURVES["bezier"], solid, accuracy=0.0)
    with pytest.raises(InputError):
        certified_surface_clearance(
            BSplineSurface(np.zeros((3, 3, 2)), 3, 3, [0, 0, 0, 1, 1, 1], [0, 0, 0, 1, 1, 1]), solid
        )
    with pytest.raises(InputError):
        certified_surface_clearance(BSplineSurface(np.zeros((3, 3, 3)), 3, 3, [0, 0, 1, 1], [0, 0, 0, 1, 1, 1]), solid)


# --------------------------------------------------------------------------- surfaces


def bicubic_over_box(lift: float) -> tuple[np.ndarray, list, list]:
    g = np.linspace(-2.0, 2.0, 4)
    u, v = np.meshgrid(g, g, indexing="ij")
    dent = 0.4 * (np.abs(u) < 1) * (np.abs(v) < 1)  # the middle control points dip toward the box
    control = np.stack([u, v, lift + 0.3 * np.sin(u) + 0.1 * v - dent], axis=-1)
    knots = [0, 0, 0, 0, 1, 1, 1, 1]
    return control, knots, knots


def test_bezier_patches_reproduce_the_surface():
    rng = np.random.default_rng(3)
    control = rng.normal(size=(6, 5, 3))
    tu, tv = [0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1], [0, 0, 0.5, 0.6, 0.8, 1, 1]
    nets, params = bezier_patches(control, np.array(tu, float), np.array(tv, float), 3, 2)
    assert nets.shape == (3 * 4, 3, 2 * 3)  # 3 u-spans times 4 v-spans
    surface = Surface(control, tu, tv, 3, 2)
    for net, (u0, u1, v0, v1) in zip(nets, params):
        s, t = rng.uniform(0, 1, 2)
        bu = [math.comb(2, i) * s**i * (1 - s) ** (2 - i) for i in range(3)]
        bv = [1 - t, t]
        point = np.einsum("i,j,ijc->c", bu, bv, net.reshape(3, 2, 3))
        assert np.allclose(point, surface.at(u0 + s * (u1 - u0), v0 + t * (v1 - v0)), atol=1e-13)


@pytest.mark.slow
@pytest.mark.parametrize("lift", [1.2, 0.5])
def test_bicubic_patch_near_a_box(lift):
    solids = Solids([[box([-1, -1, -0.5], [1, 1, 0.5])]])
    packed = solids.packed()
    control, tu, tv = bicubic_over_box(lift)
    result = certified_surface_clearance(BSplineSurface(control, 4, 4, tu, tv), packed)
    assert isinstance(result, SurfaceClearance)
    ref, obstacle = surface_reference(Surface(control, tu, tv, 4, 4), solids)
    scale = scale_of(control, packed)
    check(result, ref, 1e-9 * scale, scale)
    assert result.obstacle == obstacle == 0
    assert (result.distance < 0) == (lift == 0.5)
    point = Surface(control, tu, tv, 4, 4).at(result.u, result.v)
    assert abs(solids.per_obstacle(point).min() - result.upper_bound) <= 1e-12 * scale


@pytest.mark.slow
def test_multi_patch_surface_near_two_obstacles():
    rng = np.random.default_rng(8)
    nu, nv = 6, 5
    u, v = np.meshgrid(np.linspace(-3, 3, nu), np.linspace(-2, 2, nv), indexing="ij")
    control = np.stack([u, v, 1.0 + 0.3 * rng.normal(size=u.shape)], axis=-1)
    tu = [0, 0, 0, 0.4, 0.4, 0.7, 1, 1, 1]  # order 3, a repeated interior knot
    tv = [0, 0, 0, 0, 0.5, 1, 1, 1, 1]  # order 4
    tetra = np.array([[1.5, -1, -1], [3, -1, -1], [2, 1, -1], [2.2, 0, 0.9]])
    solids = Solids([[box([-2, -1, -1], [0, 1, 0.5])], [tetra]])
    packed = solids.packed()
    result = certified_surface_clearance(BSplineSurface(control, 3, 4, tu, tv), packed)
    ref, obstacle = surface_reference(Surface(control, tu, tv, 3, 4), solids)
    scale = scale_of(control, packed)
    check(result, ref, 1e-9 * scale, scale)
    assert result.obstacle == obstacle
