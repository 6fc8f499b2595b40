"""Spatial route classes (pipeline/routes3d.py) against independent references: exact distances
of segments to axis-aligned boxes (closed-form point distance, golden-section search along the
segment: the signed distance to a convex set is convex), closed-form shortest lengths, and the
deformation criterion re-checked with those exact distances."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from splinesynth.geometry.obstacles import Obstacle, pack_obstacles
from splinesynth.pipeline.routes3d import SolidScene, end_clearance_3d, route_classes_3d


def cube(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def box_distance(x, lo, hi):
    """Signed distance from points (..., 3) to the box [lo, hi]."""
    out = np.linalg.norm(np.maximum(np.maximum(lo - x, x - hi), 0.0), axis=-1)
    depth = np.minimum(x - lo, hi - x).min(axis=-1)
    return np.where(depth > 0, -depth, out)


def segment_box_distance(a, b, lo, hi):
    """Exact (to 1e-12 in the parameter) minimum signed distance of segments a -> b (..., 3) to
    a box, by golden-section search on every segment at once."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    f = lambda u: box_distance(a + u[..., None] * (b - a), lo, hi)  # noqa: E731
    g = (np.sqrt(5) - 1) / 2
    x0, x1 = np.zeros(a.shape[:-1]), np.ones(a.shape[:-1])
    for _ in range(80):
        p, q = x1 - g * (x1 - x0), x0 + g * (x1 - x0)
        left = f(p) < f(q)
        x1, x0 = np.where(left, q, x1), np.where(left, x0, p)
    return np.minimum(np.minimum(f(np.zeros_like(x0)), f(np.ones_like(x0))), f(0.5 * (x0 + x1)))


def path_clearance(path, boxes):
    return min(float(segment_box_distance(path[:-1], path[1:], lo, hi).min()) for lo, hi in boxes)


def resample(path, n):
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    u = np.linspace(0, arc[-1], n)
    return np.column_stack([np.interp(u, arc, path[:, d]) for d in range(3)])


WALL_BOXES = [
    ((4.9, -3, 0.8), (5.1, 3, 3)),
    ((4.9, -3, -3), (5.1, 3, -0.8)),
    ((4.9, -3, -0.8), (5.1, -0.8, 0.8)),
    ((4.9, 0.8, -0.8), (5.1, 3, 0.8)),
]  # a hole 1.6 x 1.6
BOX = [((4, -1, -1), (6, 1, 1))]


def scene_of(boxes):
    return SolidScene.build([cube(lo, hi) for lo, hi in boxes], [0] * len(boxes))


def as_arrays(boxes):
    return [(np.array(lo, float), np.array(hi, float)) for lo, hi in boxes]


def test_wall_with_a_hole():
    s, e, t = np.array([0.0, 2.0, 0.0]), np.array([10.0, 0.0, 0.0]), 0.2
    scene = scene_of(WALL_BOXES)
    classes = route_classes_3d(scene, s, e, t, seed=7)
    assert len(classes) >= 2
    assert [c.length for c in classes] == sorted(c.length for c in classes)
    boxes = as_arrays(WALL_BOXES)
    for c in classes:
        assert np.array_equal(c.path[0], s) and np.array_equal(c.path[-1], e)
        assert path_clearance(c.path, boxes) >= t - 1e-9

    # the shortest passes through the hole; the next ones around the wall
    def at_wall(path):
        i = int(np.argmax(path[:, 0] >= 5.0))
        u = (5.0 - path[i - 1, 0]) / (path[i, 0] - path[i - 1, 0])
        return path[i - 1] + u * (path[i] - path[i - 1])

    hole = at_wall(classes[0].path)
    assert np.abs(hole[1:]).max() <= 0.8 - t + 1e-9
    assert all(np.abs(at_wall(c.path)[1:]).max() >= 3 for c in classes[1:])
    # no route through the hole is shorter than the best point of its free square at x = 5
    lb = minimize(
        lambda q: np.linalg.norm(s - [5, *q]) + np.linalg.norm(e - [5, *q]), [0.5, 0.0], bounds=[(-0.6, 0.6)] * 2
    ).fun
    assert lb - 1e-9 <= classes[0].length <= 1.03 * lb
    again = route_classes_3d(scene, s, e, t, seed=7)  # deterministic
    assert all(np.array_equal(a.path, b.path) for a, b in zip(classes, again))


def test_two_classes_around_a_box():
    s, e, t = np.array([0.0, 0.0, 0.0]), np.array([10.0, 0.0, 0.0]), 0.2
    classes = route_classes_3d(scene_of(BOX), s, e, t, seed=1)
    assert len(classes) >= 2
    ((lo, hi),) = as_arrays(BOX)
    for c in classes:
        assert path_clearance(c.path, [(lo, hi)]) >= t - 1e-9
    # the same closed form as in the plane: over an edge of the 2 x 2 section, t from it
    c0 = np.hypot(4.0, 1.0)
    closed = 2 * (np.sqrt(c0 * c0 - t * t) + t * (np.arctan2(1.0, 4.0) + np.arcsin(t / c0))) + 2.0
    assert closed - 1e-9 <= classes[0].length <= 1.03 * closed
    # the two are not one class: some straight segment between corresponding points comes
    # within t of the box (measured exactly)
    p, q = (resample(c.path, 200) for c in classes[:2])
    assert segment_box_distance(p, q, lo, hi).min() < t


def test_an_end_within_t_of_a_solid_gives_no_route():
    scene = scene_of(BOX)
    assert end_clearance_3d(scene, (3.9, 0.0, 0.0)) == (pytest.approx(0.1, abs=1e-12), 0)
    assert end_clearance_3d(scene, (6.5, 1.5, 1.5))[0] == pytest.approx(np.sqrt(0.75), abs=1e-12)
    assert end_clearance_3d(scene, (5.0, 0.0, 0.5))[0] == pytest.approx(-0.5, abs=1e-12)
    assert route_classes_3d(scene, (3.9, 0.0, 0.0), (10.0, 0.0, 0.0), 0.2) == []
    assert route_classes_3d(scene, (0.0, 0.0, 0.0), (5.0, 0.0, 0.0), 0.2) == []
    rng = np.random.default_rng(4)
    ((lo, hi),) = as_arrays(BOX)
    for x in rng.uniform(2, 8, size=(50, 3)) - [0, 5, 5]:
        assert end_clearance_3d(scene, x)[0] == pytest.approx(float(box_distance(x, lo, hi)), abs=1e-12)


def test_an_end_in_the_bulge_of_the_grown_box_still_gets_routes():
    t = 0.2
    a = np.radians(112.5)  # from the edge x = 4, z = 1, between the face and the 45-degree plane
    s = np.array([4 + 1.05 * t * np.cos(a), 0.0, 1 + 1.05 * t * np.sin(a)])
    scene = scene_of(BOX)
    planes = scene.grown(t)[0]
    assert (planes[:, :3] @ s - planes[:, 3]).max() < 0  # inside the grown box, yet 1.05 t away
    classes = route_classes_3d(scene, s, (10.0, 0.0, 0.0), t, k=2, seed=2)
    assert classes
    for c in classes:
        assert path_clearance(c.path, as_arrays(BOX)) >= t - 1e-9


def test_solid_scene_from_packed_obstacles():
    verts = cube((4, -1, -1), (6, 1, 1))
    faces = ConvexHull(verts).simplices
    packed = pack_obstacles([Obstacle.from_mesh(verts, faces, [verts])], 0.2)
    scene = SolidScene.from_packed(packed)
    assert scene.owners.tolist() == [0]
    assert end_clearance_3d(scene, (0.0, 0.0, 0.0))[0] == pytest.approx(4.0)
    assert route_classes_3d(scene, (0.0, 0.0, 0.0), (10.0, 0.0, 0.0), 0.2, k=2, seed=3)
