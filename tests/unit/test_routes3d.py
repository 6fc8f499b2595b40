"""Spatial route classes (pipeline/routes3d.py) against independent references: exact distances
of segments to axis-aligned boxes (closed-form point distance, golden-section search along the
segment: the signed distance to a convex set is convex), closed-form shortest lengths, and the
deformation criterion re-checked with those exact distances; the grid that culls the pieces of each
collision test against the exhaustive search (every piece tested: the same routes, bit for bit)."""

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


def rack_scene():
    """2 x 16 x 16 cells of 0.9 boxes (gaps of 0.1 < 2t: sealed) with two corridors of 2 x 2
    removed columns along x, at y in [-3, -1] and [1, 3], z in [-1, 1]: 496 pieces; the ends
    3 before and after the rack, in line with the first corridor."""
    holes = {(j, k) for j in (5, 6, 9, 10) for k in (7, 8)}
    boxes = [
        ((i, j - 8, k - 8), (i + 0.9, j - 8 + 0.9, k - 8 + 0.9))
        for i in range(2)
        for j in range(16)
        for k in range(16)
        if (j, k) not in holes
    ]
    return boxes, np.array([-3.0, -2.05, -0.05]), np.array([4.9, -2.05, -0.05])


def crossing(path, x):
    """The first point where a polyline crosses the plane of that x."""
    i = int(np.argmax(path[:, 0] >= x))
    u = (x - path[i - 1, 0]) / (path[i, 0] - path[i - 1, 0])
    return path[i - 1] + u * (path[i] - path[i - 1])


def test_a_rack_of_more_than_400_pieces_has_both_corridors():
    boxes, s, e = rack_scene()
    assert len(boxes) == 496
    t = 0.2
    scene = scene_of(boxes)
    classes = route_classes_3d(scene, s, e, t, samples=3000, patience=3000, seed=0)
    corridors = []
    for c in classes:
        y, z = crossing(c.path, 0.95)[1:]  # between the two layers
        if max(abs(y), abs(z)) < 8:  # through the rack: along a corridor (the samples reach round it too)
            assert -1 <= z <= 1
            corridors.append(1 if -3 <= y <= -1 else 2 if 1 <= y <= 3 else 0)
    assert corridors[:2] == [1, 2] and 0 not in corridors
    assert classes[0].length == pytest.approx(np.linalg.norm(e - s))  # straight through the first
    # every route keeps t from every box, measured exactly (not by the grown planes it was found with),
    # all segments x all boxes at once
    lo, hi = (np.array([b[i] for b in boxes], dtype=float) for i in (0, 1))
    for c in classes:
        assert np.allclose(c.path[[0, -1]], [s, e], rtol=0, atol=1e-12)
        a, b = (np.broadcast_to(x[:, None], (len(x), len(lo), 3)) for x in (c.path[:-1], c.path[1:]))
        assert segment_box_distance(a, b, lo, hi).min() >= t - 1e-9
    again = route_classes_3d(scene, s, e, t, samples=3000, patience=3000, seed=0)
    assert len(again) == len(classes)
    assert all(np.array_equal(a.path, b.path) for a, b in zip(classes, again))


def test_find_routes_searches_scenes_of_more_than_400_pieces():
    from splinesynth.model.problem import make_problem
    from splinesynth.pipeline.route_starts import find_routes

    boxes, s, e = rack_scene()
    faces = ConvexHull(cube((0, 0, 0), (1, 1, 1))).simplices
    obstacles = [Obstacle.from_mesh(v, faces, [v]) for v in (cube(lo, hi) for lo, hi in boxes)]
    problem = make_problem(obstacles, np.array([s, e]), {"cost": {"tolerance": 0.2}})
    packed = pack_obstacles(problem.obstacles, 0.2)
    assert len(packed.piece_obstacle) == 496
    routes = find_routes(problem, packed, seed=0)
    assert routes.starts[0].label == "drawn path"
    assert len(routes.starts) >= 2 and routes.starts[1].label.startswith("route class 1 of")
    assert np.abs(routes.starts[1].path[:, 1:] - s[1:]).max() < 1e-9  # the straight corridor


def random_boxes(count, seed):
    rng = np.random.default_rng(seed)
    lo = rng.uniform([1, -3, -3], [9, 3, 3], size=(count, 3))
    return [(tuple(a), tuple(a + d)) for a, d in zip(lo, rng.uniform(0.3, 1.5, size=(count, 3)))]


def test_culling_gives_the_routes_of_the_exhaustive_search():
    s, e = np.array([0.0, 0.0, 0.0]), np.array([10.0, 0.0, 0.0])
    boxes = [b for b in random_boxes(25, 3) if box_distance(s, *map(np.array, b)) > 0.3]
    boxes = [b for b in boxes if box_distance(e, *map(np.array, b)) > 0.3]
    for scene, a, b, t in ((scene_of(WALL_BOXES), np.array([0.0, 2.0, 0.0]), e, 0.2), (scene_of(boxes), s, e, 0.2)):
        culled = route_classes_3d(scene, a, b, t, seed=5)
        exhaustive = route_classes_3d(scene, a, b, t, seed=5, cull=False)
        assert len(culled) >= 2 and len(culled) == len(exhaustive)
        for p, q in zip(culled, exhaustive):
            assert np.array_equal(p.path, q.path) and p.length == q.length


def test_culled_collision_tests_give_the_exhaustive_verdicts():
    """Random segments and points, and ones on the grown boxes' faces and corners (where a cell
    border or the box test could cut a corner): the grid's verdicts are the exhaustive ones."""
    from splinesynth.pipeline.routes3d import _free_space

    s, e = np.array([0.0, 0.0, 0.0]), np.array([10.0, 0.0, 0.0])
    scene = scene_of(random_boxes(60, 8))
    culled, exhaustive = _free_space(scene, 0.2, (s, e)), _free_space(scene, 0.2, (s, e), cull=False)
    rng = np.random.default_rng(9)
    a = rng.uniform([-1, -5, -5], [12, 5, 5], size=(4000, 3))
    b = a + rng.normal(size=a.shape) * rng.choice([0.05, 1.0, 6.0], size=(len(a), 1))
    corners = np.stack([culled.lo, culled.hi])  # (2, P, 3): every corner of every grown box
    pick = rng.integers(0, 2, size=(3000, 3))
    piece = rng.integers(0, len(culled.lo), size=3000)
    on = corners[pick, piece[:, None], np.arange(3)]
    a = np.vstack([a, on, on[:1500]])
    b = np.vstack([b, on[::-1], on[1500:] + rng.choice([-1.0, 0.0, 1.0], size=(1500, 3)) * 0.5])
    free = exhaustive.segments(a, b)
    assert 0.2 < free.mean() < 0.95  # both verdicts are common
    assert np.array_equal(culled.segments(a, b), free)
    x = np.vstack([a, on])
    assert np.array_equal(culled.points(x), exhaustive.points(x))


def test_solid_scene_from_many_packed_pieces():
    """Each piece's vertices are the distinct corners of its triangles, as np.unique gives them."""
    rng = np.random.default_rng(2)
    obstacles = []
    for _ in range(30):
        pieces = [rng.normal(size=(int(rng.integers(5, 20)), 3)) + rng.normal(size=3) * 6 for _ in range(3)]
        verts = np.vstack(pieces)
        obstacles.append(Obstacle.from_mesh(verts, ConvexHull(verts).simplices, pieces))
    packed = pack_obstacles(obstacles, 0.1)
    scene = SolidScene.from_packed(packed)
    s = packed.piece_start
    assert len(scene.pieces) == 90
    for j, p in enumerate(scene.pieces):
        assert np.array_equal(p, np.unique(packed.vertices[3 * s[j] : 3 * s[j + 1]], axis=0))
    assert scene.owners.tolist() == np.repeat(np.arange(30), 3).tolist()


def window_plate(width, centre, half, length=None, thick=1.0):
    """A plate |x| <= thick / 2, |y|, |z| <= half, with a window ``width`` wide (in y) at y = centre,
    ``length`` long in z (default: square)."""
    w, h, d = width / 2, (width if length is None else length) / 2, thick / 2
    return [
        ((-d, -half, -half), (d, centre - w, half)),
        ((-d, centre + w, -half), (d, half, half)),
        ((-d, centre - w, -half), (d, centre + w, -h)),
        ((-d, centre - w, h), (d, centre + w, half)),
    ]


def enclosure(window):
    """A box (inner half-size 2, walls 0.5) whose only opening, ``window`` wide, is in its -x wall."""
    a, b, w = 2.0, 2.5, window / 2
    return [
        ((a, -b, -b), (b, b, b)),
        ((-b, -b, -b), (b, -a, b)),
        ((-b, a, -b), (b, b, b)),
        ((-b, -a, -b), (b, a, -a)),
        ((-b, -a, a), (b, a, b)),
        ((-b, -a, -a), (-a, -w, a)),
        ((-b, w, -a), (-a, a, a)),
        ((-b, -w, -a), (-a, w, -w)),
        ((-b, -w, w), (-a, w, a)),
    ]


@pytest.mark.parametrize(
    "name, boxes, s, e, t, short, needed",
    [
        # a slot 2.4 t wide, beside the chord: closed at 1.25 t, which was searched first (0 of 5
        # seeds kept it; a detour 30 % longer won)
        ("slot", window_plate(2.4, 1.8, 3.5, length=5.0, thick=0.2), (-5, 0, 0), (5, 0, 0), 1.0, 11.0, 4),
        # a window 2.2 t wide: a free tunnel 0.2 t across that uniform samples missed (0 of 10 seeds)
        ("narrow window", window_plate(2.2, 1.8, 3.5), (-5, 0, 0), (5, 0, 0), 1.0, 11.2, 3),
        # a window far off the chord, outside the box the roadmap sampled (no route was found)
        ("far window", window_plate(4.0, 6.0, 9.0), (-5, 0, 0), (5, 0, 0), 1.0, 16.0, 2),
        # out of a box through a window facing away from the end (no route: "infeasible")
        ("enclosure", enclosure(1.5), (0, 0, 0), (6, 0, 0), 0.5, 18.0, 5),
    ],
)
def test_classes_are_found_at_t_and_beside_the_chord(name, boxes, s, e, t, short, needed):
    from splinesynth.pipeline.routes3d import classes_at_t_3d

    scene, arrays = scene_of(boxes), as_arrays(boxes)
    found = 0
    for seed in range(5):
        classes = classes_at_t_3d(scene, s, e, t, 1.25, seed=seed)
        for c in classes:
            assert path_clearance(c.path, arrays) >= t - 1e-9
        found += any(c.length < short for c in classes)
    assert found >= needed, f"{name}: the short class in {found} of 5 seeds"


def test_a_leg_of_no_length_has_its_one_route():
    # a waypoint on an end makes a leg from a point to itself: the matching of routes divided by 0
    from splinesynth.pipeline.routes3d import classes_at_t_3d

    (route,) = classes_at_t_3d(scene_of(BOX), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.2, 1.25)
    assert route.length == 0.0
