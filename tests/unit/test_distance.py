"""The numba signed distance to convex polygons against shapely."""

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from splinesynth.geometry.distance import signed_distances
from splinesynth.geometry.obstacles import Obstacle, pack_obstacles


def random_convex_polygon(rng, n_vertices):
    """Convex hull of random points on an ellipse-ish blob, with exactly n_vertices vertices."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n_vertices))
    while np.any(np.diff(np.r_[angles, angles[0] + 2 * np.pi]) < 1e-3):
        angles = np.sort(rng.uniform(0, 2 * np.pi, n_vertices))
    rx, ry = rng.uniform(0.5, 5.0, 2)
    center = rng.uniform(-3, 3, 2)
    return center + np.column_stack([rx * np.cos(angles), ry * np.sin(angles)])


def shapely_signed_distance(polygon: Polygon, point) -> float:
    p = Point(point)
    d = polygon.exterior.distance(p)
    return -d if polygon.contains(p) else d


@pytest.mark.parametrize("clockwise", [False, True])
def test_against_shapely(clockwise):
    rng = np.random.default_rng(42 + clockwise)
    checked = 0
    for _ in range(40):
        n = int(rng.integers(3, 65))
        ring = random_convex_polygon(rng, n)
        if clockwise:
            ring = ring[::-1]
        packed = pack_obstacles([Obstacle.from_polygon(ring)], tolerance=0.0)
        assert packed.piece_start[-1] == n  # a convex input stays one piece with all its vertices
        lo, hi = ring.min(axis=0) - 3, ring.max(axis=0) + 3
        points = rng.uniform(lo, hi, size=(300, 2))
        ours = signed_distances(points, packed.vertices, packed.normals, packed.piece_start)[:, 0]
        polygon = Polygon(ring)
        ref = np.array([shapely_signed_distance(polygon, p) for p in points])
        assert np.abs(ours - ref).max() <= 1e-9
        checked += len(points)
    assert checked >= 10_000


def test_vertices_and_edges_exactly():
    square = Obstacle.from_polygon([[0, 0], [2, 0], [2, 2], [0, 2]])
    packed = pack_obstacles([square], 0.0)
    points = np.array([[1, 1], [3, 1], [3, 3], [1, -0.5], [2, 2], [1, 0], [0.2, 1]])
    d = signed_distances(points, packed.vertices, packed.normals, packed.piece_start)[:, 0]
    assert np.allclose(d, [-1, 1, np.sqrt(2), 0.5, 0, 0, -0.2], atol=1e-15)


def test_tolerance_grown_boxes():
    square = Obstacle.from_polygon([[0, 0], [2, 0], [2, 2], [0, 2]])
    packed = pack_obstacles([square], 0.5)
    assert packed.boxes.tolist() == [[-0.5, -0.5, 2.5, 2.5]]


def test_shapely_is_really_independent():
    # guard against a silently different shapely API: area of a unit square
    assert shapely.area(Polygon([(0, 0), (1, 0), (1, 1), (0, 1)])) == 1.0
