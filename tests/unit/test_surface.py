"""BSplineSurface against scipy.interpolate.NdBSpline (values, first, second and mixed partials),
tessellation orientation, reshaping and validation messages."""

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from splinesynth import BSplineSurface, InputError

PARTIALS = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (2, 1), (2, 2)]


def random_knots(rng, n_control, order):
    """Clamped knots on [-1, 3] with random interior values, the first repeated order-1 times."""
    n_inner = n_control - order
    inner = np.sort(rng.uniform(-0.8, 2.8, n_inner))
    if n_inner:
        m = min(order - 1, n_inner)
        inner[:m] = inner[0]
        inner = np.sort(inner)
    return np.concatenate([np.full(order, -1.0), inner, np.full(order, 3.0)])


def surface_cases():
    rng = np.random.default_rng(11)
    for ku in range(2, 7):
        for kv in range(2, 7):
            nu, nv = ku + int(rng.integers(1, 5)), kv + int(rng.integers(1, 5))
            yield ku, kv, nu, nv, random_knots(rng, nu, ku), random_knots(rng, nv, kv)
            yield ku, kv, nu, nv, "clamped", random_knots(rng, nv, kv)
            yield ku, kv, ku, kv, "bezier", "bezier"


@pytest.mark.parametrize("ku,kv,nu,nv,knots_u,knots_v", list(surface_cases()))
def test_matches_scipy_ndbspline(ku, kv, nu, nv, knots_u, knots_v):
    rng = np.random.default_rng(ku * 1000 + kv * 100 + nu * 10 + nv)
    points = rng.normal(scale=10.0, size=(nu, nv, 3))
    surface = BSplineSurface(points, ku, kv, knots_u, knots_v)
    reference = NdBSpline((surface.knots_u, surface.knots_v), points, (ku - 1, kv - 1))
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    u = np.unique(np.concatenate([np.linspace(a, b, 23), surface.knots_u, rng.uniform(a, b, 9)]))
    v = np.unique(np.concatenate([np.linspace(c, d, 19), surface.knots_v, rng.uniform(c, d, 7)]))
    grid = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1)
    for du, dv in PARTIALS:
        ours = surface.derivative(u, v, du, dv)
        ref = reference(grid, nu=(du, dv))
        assert ours.shape == (u.size, v.size, 3)
        scale = max(1.0, np.abs(ref).max())
        assert np.abs(ours - ref).max() <= 2e-14 * scale, (du, dv)


def test_scalar_and_mixed_shapes():
    surface = BSplineSurface(np.random.default_rng(0).normal(size=(5, 4, 3)), 3, 2)
    assert surface.evaluate(0.5, 1.5).shape == (3,)
    assert surface.evaluate(0.5, [0.0, 1.0, 2.0]).shape == (3, 3)
    assert surface.evaluate([0.0, 3.0], 1.0).shape == (2, 3)
    assert surface.derivative([0.0, 1.0], [0.0, 2.0, 3.0], 1, 1).shape == (2, 3, 3)
    assert np.array_equal(surface.evaluate(0.5, [1.0])[0], surface.evaluate(0.5, 1.0))


def test_corners_are_interpolated():
    points = np.random.default_rng(1).normal(size=(6, 5, 3))
    surface = BSplineSurface(points, 4, 3)
    (a, b), (c, d) = surface.domain_u, surface.domain_v
    corners = surface.evaluate([a, b], [c, d])
    assert np.allclose(corners, points[[0, -1]][:, [0, -1]], atol=1e-13)


def test_bilinear_patch_is_the_plane():
    net = np.array([[[0, 0, 0], [0, 2, 0]], [[3, 0, 0], [3, 2, 0]]], dtype=float)
    surface = BSplineSurface.bezier(net)
    assert (surface.order_u, surface.order_v, surface.degree_u, surface.degree_v) == (2, 2, 1, 1)
    assert np.allclose(surface.evaluate(0.25, 0.5), [0.75, 1.0, 0.0])
    assert np.allclose(surface.normal([0.0, 0.5], [0.5, 1.0]), [0, 0, 1])


def test_tessellation_orientation_follows_su_cross_sv():
    rng = np.random.default_rng(2)
    points = np.zeros((5, 4, 3))
    points[..., 0], points[..., 1] = np.meshgrid(np.arange(5.0), np.arange(4.0), indexing="ij")
    points[..., 2] = rng.uniform(-0.3, 0.3, size=(5, 4))
    surface = BSplineSurface(points, 3, 3)
    vertices, triangles = surface.tessellate(9, 7)
    assert vertices.shape == (63, 3) and triangles.shape == (2 * 8 * 6, 3)
    assert triangles.dtype == np.int64 and triangles.min() == 0 and triangles.max() == 62
    u, v = surface.sample_parameters(9, 7)
    assert np.array_equal(vertices, surface.evaluate(u, v).reshape(-1, 3))
    p0, p1, p2 = vertices[triangles].transpose(1, 0, 2)
    face = np.cross(p1 - p0, p2 - p0)
    # the exact normal at a vertex of each triangle agrees with the face normal
    i, j = np.divmod(triangles[:, 0], 7)
    exact = surface.normal(u, v)[i, j]
    assert np.all(np.einsum("ij,ij->i", face, exact) > 0)
    # every interior edge is shared by two triangles in opposite directions (consistent winding)
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    assert len({tuple(e) for e in edges.tolist()}) == len(edges)


def test_with_control_points_accepts_the_flattened_net():
    rng = np.random.default_rng(3)
    surface = BSplineSurface(rng.normal(size=(4, 6, 3)), 3, 4, "clamped", [0, 0, 0, 0, 0.5, 0.5, 1, 1, 1, 1])
    net = rng.normal(size=(4, 6, 3))
    flat = surface.with_control_points(net.reshape(-1, 3))
    assert flat == surface.with_control_points(net)
    assert np.array_equal(flat.control_points[2, 5], net.reshape(-1, 3)[2 * 6 + 5])
    assert np.array_equal(flat.knots_v, surface.knots_v)
    with pytest.raises(InputError, match=r"\(4, 6, 3\) or \(24, 3\)"):
        surface.with_control_points(net[:3])


def test_equality_repr_and_read_only():
    points = np.random.default_rng(4).normal(size=(3, 3, 3))
    a, b = BSplineSurface.bezier(points), BSplineSurface(points, 3, 3, "bezier", "bezier")
    assert a == b and a != BSplineSurface(points, 2, 3)
    assert "order_u=3" in repr(a) and "n_control=(3, 3)" in repr(a)
    with pytest.raises(ValueError):
        a.control_points[0, 0, 0] = 1.0
    assert a.sample_parameters(3, 2)[0].tolist() == [0.0, 0.5, 1.0]


@pytest.mark.parametrize(
    "args,message",
    [
        ((np.zeros((3, 3, 2)), 2, 2), r"\(nu, nv, 3\)"),
        ((np.zeros((3, 3)), 2, 2), r"\(nu, nv, 3\)"),
        ((np.full((3, 3, 3), np.nan), 2, 2), "NaN"),
        ((np.zeros((3, 3, 3)), 4, 2), "u direction: order 4 needs at least 4"),
        ((np.zeros((3, 3, 3)), 2, 11), "v direction: order must be in 2..10"),
        ((np.zeros((3, 6, 3)), 3, 3, "clamped", [0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1]), "multiplicity"),
        ((np.zeros((3, 4, 3)), 2, 3, "bezier"), "u direction: knots = 'bezier'"),
        ((np.zeros((3, 4, 3)), 3, 3, "clamped", [0, 0, 0, 1, 1, 1]), "v direction: knot vector must have"),
    ],
)
def test_validation_messages(args, message):
    with pytest.raises(InputError, match=message):
        BSplineSurface(*args)


def test_parameters_outside_the_domain_are_refused():
    surface = BSplineSurface(np.zeros((3, 3, 3)), 2, 2)
    with pytest.raises(InputError, match="parameter v"):
        surface.evaluate(0.5, 2.5)
    with pytest.raises(InputError, match=">= 0"):
        surface.derivative(0.5, 0.5, -1, 0)
