"""The numba signed distance to convex polytopes against trimesh (and a brute-force reference)."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import Delaunay

from splinesynth.geometry.distance import polytope_signed_distance, signed_distances_3d
from splinesynth.geometry.obstacles import Obstacle, pack_obstacles


def polytopes(rng):
    """(name, vertex set) of assorted convex polytopes: hulls of random points, boxes, thin
    slabs, tetrahedra, an icosphere and slivers."""
    out = []
    for i in range(8):
        n = int(rng.integers(4, 80))
        out.append((f"random{i}", rng.normal(size=(n, 3)) * rng.uniform(0.3, 3.0, 3) + rng.uniform(-2, 2, 3)))
    for i in range(3):
        lo = rng.uniform(-2, 0, 3)
        out.append((f"box{i}", trimesh.creation.box(bounds=[lo, lo + rng.uniform(0.2, 3, 3)]).vertices))
    for i, t in enumerate([1e-3, 1e-2]):
        slab = trimesh.creation.box(extents=[4.0, 3.0, t])
        slab.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
        out.append((f"slab{i}", slab.vertices))
    for i in range(3):
        out.append((f"tetra{i}", rng.uniform(-2, 2, (4, 3))))
    out.append(("icosphere", trimesh.creation.icosphere(subdivisions=2, radius=1.5).vertices))
    # sliver hull triangles: a face with a corner 1e-7 off the opposite edge; a needle
    out.append(("sliver", np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-7, 0], [0.5, 0.5, 1]])))
    out.append(("needle", np.array([[0, 0, 0], [1e-6, 0, 0], [0, 1e-6, 0], [0.3, 0.2, 5]])))
    return out


def packed_of(vertices):
    hull = trimesh.convex.convex_hull(vertices)
    packed = pack_obstacles([Obstacle.from_mesh(hull.vertices, hull.faces, [vertices])], 0.0)
    return hull, packed


def query_points(rng, hull, count=400):
    """Points inside, outside, near faces, near edges, near vertices and far away."""
    lo, hi = hull.bounds
    span = float(np.linalg.norm(hi - lo))
    box = rng.uniform(lo - 0.5 * span, hi + 0.5 * span, (count, 3))
    surface, face = trimesh.sample.sample_surface(hull, count, seed=int(rng.integers(1 << 30)))
    faces = surface + hull.face_normals[face] * rng.uniform(-1e-3, 1e-3, (count, 1)) * span
    edges = hull.vertices[hull.edges_unique]
    t = rng.uniform(0, 1, (len(edges), 1))
    on_edge = edges[:, 0] + t * (edges[:, 1] - edges[:, 0])
    near_edges = on_edge + rng.normal(scale=1e-3 * span, size=on_edge.shape)
    near_vertices = hull.vertices + rng.normal(scale=1e-2 * span, size=hull.vertices.shape)
    far = rng.normal(size=(50, 3))
    far = hull.centroid + 1e3 * span * far / np.linalg.norm(far, axis=1, keepdims=True)
    return np.concatenate([box, faces, near_edges, near_vertices, far])


def ours(points, packed):
    return signed_distances_3d(np.ascontiguousarray(points), packed.vertices, packed.normals, packed.piece_start)[:, 0]


def test_against_trimesh_signed_distance():
    pytest.importorskip("rtree")  # trimesh's proximity queries need it
    rng = np.random.default_rng(9)
    checked = 0
    for name, vertices in polytopes(rng):
        hull, packed = packed_of(vertices)
        points = query_points(rng, hull)
        ref = -trimesh.proximity.signed_distance(hull, points)  # trimesh: positive inside
        scale = max(1.0, float(np.abs(points).max()) * 1e-6)  # far points: 1e-9 relative
        assert np.abs(ours(points, packed) - ref).max() <= 1e-9 * scale, name
        checked += len(points)
    assert checked >= 10_000


def brute_force_signed_distance(hull, points):
    """A readable reference without trimesh's spatial index: the closest point on every triangle
    (trimesh.triangles.closest_point pairwise), the sign from a Delaunay point location."""
    tri = hull.triangles
    m, t = len(points), len(tri)
    closest = trimesh.triangles.closest_point(np.tile(tri, (m, 1, 1)), np.repeat(points, t, axis=0))
    unsigned = np.linalg.norm(closest - np.repeat(points, t, axis=0), axis=1).reshape(m, t).min(axis=1)
    inside = Delaunay(hull.vertices).find_simplex(points) >= 0
    return np.where(inside, -unsigned, unsigned)


@pytest.mark.slow
def test_against_brute_force():
    rng = np.random.default_rng(10)
    for name, vertices in polytopes(rng):
        hull, packed = packed_of(vertices)
        points = query_points(rng, hull, count=150)[:-50]  # the far points are checked above
        ref = brute_force_signed_distance(hull, points)
        # the Delaunay sign may differ within rounding of the surface, where both are ~0
        assert np.abs(ours(points, packed) - ref).max() <= 1e-9, name


def test_zero_on_the_surface_and_continuous():
    rng = np.random.default_rng(11)
    for name, vertices in polytopes(rng):
        hull, packed = packed_of(vertices)
        surface, _ = trimesh.sample.sample_surface(hull, 300, seed=1)
        points = np.concatenate([surface, hull.vertices])
        assert np.abs(ours(points, packed)).max() <= 1e-12 * max(1.0, np.abs(points).max()), name
        # 1-Lipschitz along a random line that crosses the polytope
        a, b = hull.centroid - 3 * hull.scale * rng.normal(size=3), hull.centroid
        line = a + np.linspace(0, 2, 20001)[:, None] * (b - a)
        d = ours(line, packed)
        step = np.linalg.norm(line[1] - line[0])
        assert np.all(np.abs(np.diff(d)) <= step * (1 + 1e-9) + 1e-14), name
        assert d.min() < 0 < d.max()


def test_exact_values_on_a_cube():
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [2, 2, 2]]).vertices
    _, packed = packed_of(cube)
    points = np.array([[1, 1, 1], [1, 1, 3], [3, 3, 1], [3, 3, 3], [0.2, 1, 1], [2, 2, 2], [1, 0, 1], [-1, 1, 1.5]])
    expected = [-1, 1, np.sqrt(2), np.sqrt(3), -0.2, 0, 0, 1]
    assert np.allclose(ours(points, packed), expected, atol=1e-15)


def test_degenerate_triangles_do_not_break_it():
    # zero-area triangles (repeated corner; three collinear corners) added on a face's plane
    cube = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]]).vertices
    _, packed = packed_of(cube)
    corners, planes = packed.vertices.copy(), packed.normals.copy()
    a, b, c = corners[0], corners[1], corners[2]
    extra = np.array([a, a, b, a, 0.5 * (a + b), b, c, c, c])
    corners = np.ascontiguousarray(np.concatenate([corners, extra]))
    planes = np.ascontiguousarray(np.concatenate([planes, np.repeat(planes[:1], 3, axis=0)]))
    rng = np.random.default_rng(12)
    points = rng.uniform(-1, 2, (5000, 3))
    clean = ours(points, packed)
    dirty = signed_distances_3d(points, corners, planes, np.array([0, len(planes)]))[:, 0]
    assert np.all(np.isfinite(dirty))
    assert np.abs(dirty - clean).max() <= 1e-15


def test_several_pieces_and_the_scalar_kernel():
    rng = np.random.default_rng(13)
    sets = [vertices for _, vertices in polytopes(rng)[:4]]
    hulls = [trimesh.convex.convex_hull(v) for v in sets]
    packed = pack_obstacles([Obstacle.from_mesh(h.vertices, h.faces, [v]) for h, v in zip(hulls, sets)], 0.0)
    points = rng.uniform(-4, 4, (200, 3))
    table = signed_distances_3d(points, packed.vertices, packed.normals, packed.piece_start)
    assert table.shape == (200, 4)
    for j in range(4):
        _, alone = packed_of(sets[j])
        assert np.array_equal(table[:, j], ours(points, alone))
    p = points[7]
    s0, s1 = packed.piece_start[2], packed.piece_start[3]
    assert polytope_signed_distance(p[0], p[1], p[2], packed.vertices, packed.normals, s0, s1) == table[7, 2]
