"""The solid obstacle term and the surface cost against slow references: trimesh's signed distance
to the pieces' hulls (its sign is the opposite of ours), scipy's BSpline tensor products, numpy
triangle areas and the fundamental forms written out."""

import numpy as np
import pytest
import trimesh
from scipy.interpolate import BSpline

from splinesynth.geometry.obstacles import Obstacle
from splinesynth.model.problem import make_problem
from splinesynth.model.surface_problem import bilinear_net, make_surface_problem
from splinesynth.pipeline.curve import kernel_inputs
from splinesynth.pipeline.kernels.curve_cost import curve_cost
from splinesynth.pipeline.kernels.state_cost import make_scratch, state_cost
from splinesynth.pipeline.surface import surface_kernel_inputs


def hull_distance(piece: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Our signed distance (negative inside) from trimesh's (positive inside)."""
    return -trimesh.proximity.signed_distance(trimesh.convex.convex_hull(piece), points)


def charge(d: float, c) -> float:
    if d <= 0:
        return c.K2 * c.tolerance + c.K1 * abs(d) if c.inside == "depth" else c.K1
    return c.K2 * (c.tolerance - d) if d < c.tolerance else 0.0


def reference_obstacle(S: np.ndarray, obstacles, c) -> float:
    total = 0.0
    for ob in obstacles:
        d = np.min([hull_distance(piece, S) for piece in ob.pieces], axis=0)
        total += sum(charge(x, c) for x in d)
    return total


def solids(rng, count=3):
    """Nonconvex-looking obstacles: each the union of two random convex pieces, charged once."""
    out = []
    for i in range(count):
        centre = rng.uniform(-1, 1) * np.array([4.0, 4.0, 2.0]) + rng.normal(scale=0.5, size=3)
        pieces = [centre + rng.normal(scale=0.8, size=(12, 3)), centre + 0.7 + rng.normal(scale=0.6, size=(9, 3))]
        hull = trimesh.convex.convex_hull(np.concatenate(pieces))
        out.append(Obstacle.from_mesh(hull.vertices, hull.faces, pieces, source=f"solid {i}"))
    return out


@pytest.mark.parametrize("inside", ["constant", "depth"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_curve_cost_3d_matches_reference(inside, seed):
    rng = np.random.default_rng(seed)
    obstacles = solids(rng)
    path = np.array([[-5.0, -4.0, -3.0], [5.0, 4.5, 3.0]])
    problem = make_problem(
        obstacles,
        path,
        {"curve": {"control_points": 7}, "cost": {"tolerance": 0.6, "inside": inside, "samples": 41, "K5": 0.5}},
    )
    k = kernel_inputs(problem)
    curve = problem.initial_curve
    P = curve.control_points + rng.normal(scale=1.0, size=curve.control_points.shape)
    P[0], P[-1] = path
    scratch = make_scratch(41, 3)
    terms = scratch.terms
    total = curve_cost(np.ascontiguousarray(P), k.basis, k.cost, scratch)
    spline = BSpline(curve.knots, P, curve.order - 1)
    u = np.linspace(*curve.domain, 41)
    samples = spline(u)
    c = problem.cost
    obstacle = reference_obstacle(samples, obstacles, c)
    seg = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    d1, d2 = spline(u, nu=1), spline(u, nu=2)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    expected = [
        obstacle,
        c.K3 * (seg.sum() - problem.chord),
        c.K4 * np.sum((seg - seg.mean()) ** 2),
        c.K5 * kappa.sum(),
    ]
    assert obstacle > 0  # the test means something: some samples are near or inside
    np.testing.assert_allclose(terms[1:], expected, rtol=1e-9, atol=1e-9)
    assert total == pytest.approx(sum(expected), rel=1e-9)


@pytest.mark.slow
def test_solid_grid_cull_matches_brute_force():
    """Many scattered pieces: the grid and box cull change nothing but the speed."""
    rng = np.random.default_rng(7)
    obstacles = [
        Obstacle.from_mesh(np.zeros((4, 3)), np.zeros((0, 3)), [c + rng.normal(scale=0.9, size=(8, 3))])
        for c in rng.uniform(-10, 10, size=(300, 3))
    ]
    problem = make_problem(
        obstacles,
        [[-11, -11, -11], [11, 11, 11]],
        {"curve": {"control_points": 9}, "cost": {"tolerance": 0.5, "samples": 301}},
    )
    k = kernel_inputs(problem)
    P = problem.initial_curve.control_points + rng.normal(scale=3.0, size=(9, 3))
    scratch = make_scratch(301, 3)
    terms = scratch.terms
    curve_cost(np.ascontiguousarray(P), k.basis, k.cost, scratch)
    samples = BSpline(problem.initial_curve.knots, P, 3)(np.linspace(*problem.initial_curve.domain, 301))
    expected = reference_obstacle(samples, obstacles, problem.cost)
    assert expected > 0
    assert terms[1] == pytest.approx(expected, rel=1e-10)


def reference_surface_terms(P, problem):
    s, c = problem.initial_surface, problem.cost
    nu, nv = problem.samples_u, problem.samples_v
    u = np.linspace(*s.domain_u, nu)
    v = np.linspace(*s.domain_v, nv)

    def partial(du, dv):
        along_u = BSpline(s.knots_u, P, s.order_u - 1)(u, nu=du)  # (Nu, nv_ctrl, 3)
        return BSpline(s.knots_v, np.moveaxis(along_u, 1, 0), s.order_v - 1)(v, nu=dv).transpose(1, 0, 2)

    S = partial(0, 0)
    obstacle = reference_obstacle(S.reshape(-1, 3), problem.obstacles, c)

    def area(grid):
        a, b, cc, d = grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]
        return 0.5 * (
            np.linalg.norm(np.cross(b - a, cc - a), axis=-1).sum()
            + np.linalg.norm(np.cross(cc - a, d - a), axis=-1).sum()
        )

    bilinear = bilinear_net(problem.corners, nu, nv)
    eu = np.linalg.norm(np.diff(S, axis=0), axis=-1)
    ev = np.linalg.norm(np.diff(S, axis=1), axis=-1)
    spread = np.sum((eu - eu.mean()) ** 2) + np.sum((ev - ev.mean()) ** 2)
    Su, Sv, Suu, Suv, Svv = partial(1, 0), partial(0, 1), partial(2, 0), partial(1, 1), partial(0, 2)
    n = np.cross(Su, Sv)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    E, F, G = (Su * Su).sum(-1), (Su * Sv).sum(-1), (Sv * Sv).sum(-1)
    e, f, g = (Suu * n).sum(-1), (Suv * n).sum(-1), (Svv * n).sum(-1)
    H = np.abs(e * G - 2 * f * F + g * E) / (2 * (E * G - F * F))
    return np.array([obstacle, c.K3 * (area(S) - area(bilinear)), c.K4 * spread, c.K5 * H.sum()])


@pytest.mark.parametrize(
    "orders,counts,knots",
    [
        ((4, 4), (4, 4), ("bezier", "bezier")),
        ((3, 4), (6, 5), ("clamped", "clamped")),
        ((4, 3), (7, 5), ((0, 0, 0, 0, 1, 1, 2, 3, 3, 3, 3), "clamped")),
    ],
)
def test_surface_cost_matches_reference(orders, counts, knots):
    rng = np.random.default_rng(sum(counts))
    obstacles = solids(rng, 6)
    corners = [[-4, -4, 0.2], [4, -4, -0.3], [4, 4, 0.5], [-4, 4, 0.0]]
    settings = {
        "surface": {
            "corners": corners,
            "order_u": orders[0],
            "order_v": orders[1],
            "control_points_u": counts[0],
            "control_points_v": counts[1],
            "knots_u": knots[0],
            "knots_v": knots[1],
            "samples_u": 11,
            "samples_v": 9,
        },
        "cost": {"tolerance": 0.5, "K3": 2.0, "K4": 3.0, "K5": 0.7},
    }
    problem = make_surface_problem(obstacles, settings)
    k = surface_kernel_inputs(problem)
    P = problem.initial_surface.control_points + rng.normal(scale=0.8, size=(counts[0], counts[1], 3))
    scratch = make_scratch(k.basis.first.size, 3)
    terms = scratch.terms
    total = state_cost(np.ascontiguousarray(P.reshape(-1, 3)), k.basis, k.cost, scratch)
    expected = reference_surface_terms(P, problem)
    assert expected[0] > 0
    np.testing.assert_allclose(terms[1:], expected, rtol=1e-9, atol=1e-9)
    assert total == pytest.approx(expected.sum(), rel=1e-9)
    assert reference_surface_terms(problem.initial_surface.control_points, problem)[1] == pytest.approx(0, abs=1e-9)
