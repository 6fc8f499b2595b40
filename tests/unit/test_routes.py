"""Planar route classes, connectivity and the widest passage (pipeline/routes*.py) against
independent references: shapely for distances, containment and buffers, convex hulls of the
true (disc) offsets for the shortest routes around one convex obstacle, a brute-force
visibility graph (shapely segment tests, scipy Dijkstra) for the shortest route overall, and a
bisection on shapely connectivity for the widest passage."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, MultiPoint, Point, Polygon, box
from shapely.ops import unary_union

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.obstacles import Obstacle, pack_obstacles
from splinesynth.pipeline.routes import fit_control_polygon, is_simple, route_classes, route_signature
from splinesynth.pipeline.routes_scene import KEEP_IN, RouteScene, grow_pieces
from splinesynth.pipeline.routes_widest import connected, widest_passage

SIDES = 16
BULGE = 1 / np.cos(np.pi / SIDES)  # grown pieces lie within t * BULGE of their piece


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def random_convex(rng, center, radius, n):
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    return center + radius * np.column_stack([np.cos(ang), np.sin(ang)])


def clutter(n, seed, size):
    rng = np.random.default_rng(seed)
    return [
        random_convex(rng, rng.uniform(1, size - 1, 2), rng.uniform(0.2, 0.6), int(rng.integers(3, 7)))
        for _ in range(n)
    ]


def union_of(pieces):
    return unary_union([Polygon(p) if len(p) > 2 else LineString(p) for p in pieces])


def assert_clear(path, pieces, t, keep_in=None):
    line = LineString(path)
    assert union_of(pieces).distance(line) >= t - 1e-9
    if keep_in is not None:
        assert Polygon(keep_in).contains(line)
        assert LineString(np.vstack([keep_in, keep_in[:1]])).distance(line) >= t - 1e-9


def hull_chains(s, e, geom):
    """Lengths of the two chains of the convex hull of {s, e} and geom between s and e (the
    shortest routes around a convex obstacle on either side), the one left of s -> e first."""
    hull = MultiPoint([tuple(s), tuple(e)]).union(geom).convex_hull
    ring = np.array(hull.exterior.coords)[:-1]
    i = int(np.argmin(np.linalg.norm(ring - s, axis=1)))
    j = int(np.argmin(np.linalg.norm(ring - e, axis=1)))
    ring = np.roll(ring, -i, axis=0)
    j = (j - i) % len(ring)
    a = np.vstack([ring[: j + 1]])
    b = np.vstack([ring[j:], ring[:1]])
    la, lb = LineString(a).length, LineString(b).length
    d, m = e - s, a.mean(axis=0) - s
    a_left = d[0] * m[1] - d[1] * m[0] > 0  # (the ring is counter-clockwise)
    return (la, lb) if a_left else (lb, la)


# ---------------------------------------------------------------------------------- growth


def test_growth_is_conservative_and_tight():
    rng = np.random.default_rng(3)
    pieces = [
        random_convex(rng, rng.uniform(-5, 5, 2), rng.uniform(0.1, 3), int(rng.integers(3, 12))) for _ in range(30)
    ] + [np.array([[0.0, 0.0], [2.0, 3.0]])]
    # pieces of a decomposition keep collinear vertices; here the lowest run starts mid-list
    # (growing from its middle shifted the piece by 2 before: a plate's routes took a false detour)
    pieces += [np.array([[3.0, 3], [4, 3], [5, 3], [18, 3], [20, 5], [0, 5], [1, 3], [2, 3]])]
    pieces += [np.array([[2.0, 0], [3, 1], [4, 2], [1, 5], [0, 0], [1, 0]]) @ np.array([[0.6, 0.8], [-0.8, 0.6]])]
    t = 0.37
    for piece, grown in zip(pieces, grow_pieces(pieces, t, SIDES)):
        poly = Polygon(grown)
        assert poly.is_valid and poly.exterior.is_ccw
        shape = Polygon(piece) if len(piece) > 2 else LineString(piece)
        boundary = poly.exterior.segmentize(0.01)
        d = np.array([shape.distance(Point(q)) for q in np.array(boundary.coords)])
        assert d.min() >= t - 1e-12  # never closer than t: conservative
        assert d.max() <= t * BULGE + 1e-12  # and no fatter than the circumscribed polygon
        assert poly.covers(shape)


# ----------------------------------------------------------------------------- the classes

ONE_BOX = ([rect(4, -1, 6, 1)], [0], (0.0, 0.0), (10.0, 0.0), 0.5)
SLALOM = (
    [rect(2, -3, 2.6, 0.5), rect(4, -0.5, 4.6, 3), rect(6, -3, 6.6, 0.5), rect(8, -0.5, 8.6, 3)],
    [0, 1, 2, 3],
    (0.0, 0.0),
    (10.6, 0.0),
    0.3,
)
HAND_WEAVE = np.array(
    [
        (0.0, 0.0),
        (1.8, 0.85),
        (2.8, 0.85),
        (3.8, -0.85),
        (4.8, -0.85),
        (5.8, 0.85),
        (6.8, 0.85),
        (7.8, -0.85),
        (8.8, -0.85),
        (10.6, 0.0),
    ]
)
CUP = (
    [rect(5, -2, 7, -1.5), rect(6.5, -1.5, 7, 1.5), rect(5, 1.5, 7, 2)],
    [0, 0, 0],
    (0.0, 0.0),
    (10.0, 0.0),
    0.3,
)  # a U opening toward the start: one obstacle


def classes_of(case, **kw):
    pieces, owners, s, e, t = case
    return route_classes(RouteScene.build(pieces, owners), s, e, t, **kw)


@pytest.mark.parametrize("case", [ONE_BOX, SLALOM, CUP], ids=["box", "slalom", "cup"])
def test_classes_are_valid_distinct_and_sorted(case):
    pieces, owners, s, e, t = case
    classes = classes_of(case)
    assert len(classes) >= 2
    lengths = [c.length for c in classes]
    assert lengths == sorted(lengths)
    assert len({c.signature for c in classes}) == len(classes)
    for c in classes:
        assert np.array_equal(c.path[0], s) and np.array_equal(c.path[-1], e)
        assert c.length == pytest.approx(LineString(c.path).length, rel=1e-12)
        assert is_simple(c.path) and LineString(c.path).is_simple
        assert_clear(c.path, pieces, t)


def test_one_box_two_classes_of_the_analytic_length():
    pieces, _, s, e, t = ONE_BOX
    classes = classes_of(ONE_BOX)
    assert len(classes) == 2  # above and below; looping classes are not simple
    s, e = np.array(s), np.array(e)
    body = Polygon(pieces[0])
    lo = hull_chains(s, e, body.buffer(t, quad_segs=256))  # true disc offset (inscribed: <=)
    hi = hull_chains(s, e, body.buffer(t * BULGE * (1 + 1e-6), quad_segs=256))
    # closed form of the disc route: tangent to the corner circle, arc, the top, arc, tangent
    c = np.hypot(4.0, 1.0)
    closed = 2 * (np.sqrt(c * c - t * t) + t * (np.arctan2(1.0, 4.0) + np.arcsin(t / c))) + 2.0
    assert lo[0] == pytest.approx(closed, rel=1e-5)
    sides = sorted(np.sign(c.path[:, 1].sum()) for c in classes)
    assert sides == [-1, 1]
    for cl in classes:
        assert closed - 1e-9 <= cl.length <= hi[0] + 1e-9
        assert cl.length == pytest.approx(closed, rel=2e-3)


def test_slalom_weave_is_the_cheapest_class():
    pieces, _, s, e, t = SLALOM
    best = classes_of(SLALOM)[0]
    xs = best.path[:, 0]
    assert np.all(np.diff(xs) >= 0)  # x-monotone
    for piece, above in zip(pieces, [True, False, True, False]):
        xc = piece[:, 0].mean()
        y = np.interp(xc, xs, best.path[:, 1])
        assert (y >= piece[:, 1].max() + t - 1e-9) if above else (y <= piece[:, 1].min() - t + 1e-9)
    # a weave drawn by hand is longer than the route found, and of its class
    assert_clear(HAND_WEAVE, pieces, t)
    assert best.length < LineString(HAND_WEAVE).length
    scene = RouteScene.build(pieces)
    assert route_signature(scene, HAND_WEAVE, t) == best.signature
    for c in classes_of(SLALOM):
        assert route_signature(scene, c.path, t) == c.signature


def test_cup_opening_toward_the_start_is_passed_around():
    pieces, _, s, e, t = CUP
    classes = classes_of(CUP)
    hull = Polygon(rect(5, -2, 7, 2))
    for cl in classes[:2]:
        assert not LineString(cl.path).intersects(hull)  # never into the pocket
    s, e = np.array(s), np.array(e)
    lo = hull_chains(s, e, hull.buffer(t, quad_segs=256))
    hi = hull_chains(s, e, hull.buffer(t * BULGE * (1 + 1e-6), quad_segs=256))
    assert classes[0].length == pytest.approx(classes[1].length, rel=1e-12)  # symmetric
    assert lo[0] - 1e-9 <= classes[0].length <= hi[0] + 1e-9


def brute_shortest(pieces, s, e, t):
    """Shortest route in the grown free space: every pair of grown vertices and ends joined when
    the segment stays out of the grown pieces' interiors (shapely), then Dijkstra."""
    grown = grow_pieces(pieces, t, SIDES)
    shrunk = shapely.prepared.prep(unary_union([Polygon(g) for g in grown]).buffer(-1e-7))
    nodes = np.vstack([s, e] + [g for g in grown])
    inside = np.array([shrunk.contains(Point(p)) for p in nodes])
    i, j = np.triu_indices(len(nodes), 1)
    keep = ~inside[i] & ~inside[j]
    i, j = i[keep], j[keep]
    lines = shapely.linestrings(np.stack([nodes[i], nodes[j]], axis=1))
    ok = ~np.array([shrunk.intersects(g) for g in lines])
    w = np.linalg.norm(nodes[i] - nodes[j], axis=1)[ok]
    graph = coo_matrix((w, (i[ok], j[ok])), shape=(len(nodes),) * 2)
    return dijkstra(graph, directed=False, indices=0)[1]


@pytest.mark.parametrize("seed", [1, 2])
def test_cheapest_class_is_the_shortest_route(seed):
    pieces = clutter(12, seed, 10)
    s, e, t = np.array([0.0, 5.0]), np.array([10.0, 5.0]), 0.2
    classes = route_classes(RouteScene.build(pieces), s, e, t)
    assert classes[0].length == pytest.approx(brute_shortest(pieces, s, e, t), abs=1e-6)
    for c in classes:
        assert_clear(c.path, pieces, t)
    assert len({c.signature for c in classes}) == len(classes)


def test_clutter_of_32_pieces():
    pieces = clutter(32, 1, 20)
    classes = route_classes(RouteScene.build(pieces), (0.0, 10.0), (20.0, 10.0), 0.3)
    assert len(classes) == 6
    assert len({c.signature for c in classes}) == 6
    for c in classes:
        assert_clear(c.path, pieces, 0.3)


def test_the_cap_keeps_large_drawings_exact_below_its_bound(monkeypatch):
    import splinesynth.pipeline.routes as routes

    pieces = clutter(200, 5, 40)
    s, e, t = (0.0, 20.0), (40.0, 20.0), 0.3
    scene = RouteScene.build(pieces)
    full = route_classes(scene, s, e, t, k=3, max_pieces=10_000)
    built = []
    build = routes.build_graph

    def spy(*args):
        graph = build(*args)
        built.append(graph.reach < args[5])  # the cap held the bound down
        return graph

    monkeypatch.setattr(routes, "build_graph", spy)
    capped = route_classes(scene, s, e, t, k=3, max_pieces=12)
    assert any(built) and 1 <= len(capped) <= 3
    assert [c.length for c in capped] == pytest.approx([c.length for c in full[: len(capped)]], abs=1e-9)
    for c in capped:
        assert_clear(c.path, pieces, t)


def test_big_scenes_pair_near_pieces_only_and_every_route_is_free(monkeypatch):
    import splinesynth.pipeline.routes_graph as routes_graph

    pieces = clutter(450, 7, 60)
    s, e, t = (0.0, 30.0), (60.0, 30.0), 0.25
    scene = RouteScene.build(pieces)
    assert scene.n_pieces > routes_graph.LOCAL_SCENE
    local = route_classes(scene, s, e, t, k=4)
    assert len(local) == 4 and len({c.signature for c in local}) == 4
    for c in local:
        assert_clear(c.path, pieces, t)
    monkeypatch.setattr(routes_graph, "LOCAL_SCENE", 10**9)  # the exact (quadratic) search
    exact = route_classes(RouteScene.build(pieces), s, e, t, k=4)
    assert exact[0].length <= local[0].length <= 1.05 * exact[0].length


def test_sealed_holes_are_filled_for_the_route_search():
    from splinesynth.pipeline.routes_scene import reachable_scene

    holes = [rect(x, 2, x + 1, 3)[::-1] for x in np.arange(1.0, 19.0, 2.0)]
    plate = Obstacle.from_polygon(rect(0, 0, 20, 5), holes, source="plate")
    inner = Obstacle.from_polygon(rect(1.2, 2.2, 1.8, 2.8), source="part in a hole")
    cavity = Obstacle.from_polygon(rect(0, 10, 6, 16), [rect(2, 12, 4, 14)[::-1]], source="box")
    obstacles = [plate, inner, cavity]
    packed = pack_obstacles(obstacles, 0.2)
    s, e = np.array([3.0, 13.0]), np.array([25.0, 2.5])  # the start inside the box's cavity
    scene = reachable_scene(obstacles, packed, np.array([s, e]))
    assert len(plate.pieces) > 10
    assert [int(o) for o in scene.owners].count(0) == 1  # the plate: one piece, its holes filled
    assert 1 not in scene.owners  # the part in a sealed hole is out of reach
    assert Polygon(rect(2, 12, 4, 14)).difference(union_of(list(scene.pieces))).area == pytest.approx(4.0)
    assert not route_classes(scene, s, e, 0.2)  # the cavity's hole is kept: the start is walled in
    s = np.array([-3.0, 2.5])
    scene = reachable_scene(obstacles, packed, np.array([s, e]))
    full = route_classes(RouteScene.from_packed(packed), s, e, 0.2, k=3)
    filled = route_classes(scene, s, e, 0.2, k=3)
    assert [c.length for c in filled] == pytest.approx([c.length for c in full], rel=1e-12)
    assert filled[0].length == pytest.approx(filled[1].length, rel=1e-12)  # over and under the plate


def test_keep_in_ring_bounds_the_routes():
    ring = np.array([[-1, -1], [1, -1], [1, 5], [9, 5], [9, -1], [11, -1], [11, 7], [-1, 7.0]])
    pieces = [rect(4, 5.5, 6, 6.2)]  # a block in the U's top corridor: gaps 0.5 below, 0.8 above
    scene = RouteScene.build(pieces, [0], keep_in=ring)
    s, e = (0.0, 0.0), (10.0, 0.0)
    classes = route_classes(scene, s, e, 0.2)
    assert len(classes) == 2  # below or above the block, inside the U
    for c in classes:
        assert_clear(c.path, pieces, 0.2, keep_in=ring)
    assert len(route_classes(scene, s, e, 0.3)) == 1  # only above
    assert not route_classes(scene, s, e, 0.45)
    assert not route_classes(scene, s, (20.0, 0.0), 0.1)  # an end outside the keep-in
    passage = widest_passage(scene, s, e)
    assert passage.kind == "gap" and passage.obstacles == (KEEP_IN, 0)
    assert passage.tolerance == pytest.approx(0.4, abs=1e-12)
    assert passage.tolerance == pytest.approx(bisect(pieces, s, e, ring), abs=1e-5)


def test_a_passage_only_the_polygons_bulge_closes_is_searched_with_finer_growth():
    u = np.array([np.cos(np.radians(101.25)), np.sin(np.radians(101.25))])  # a 16-gon vertex direction
    p, q = -0.5 * u, 0.5 * u  # two apexes 1 apart
    pieces = [np.array([p, (1.0, -6.0), (-1.0, -6.0)])[::-1], np.array([q, (-1.0, 6.0), (1.0, 6.0)])[::-1]]
    ring = rect(-5, -5, 5, 5)
    scene = RouteScene.build(pieces, [0, 1], keep_in=ring)
    s, e, t = (-4.0, 0.0), (4.0, 0.0), 0.495
    assert widest_passage(scene, s, e).tolerance == pytest.approx(0.5, abs=1e-12)
    assert not connected(scene, s, e, t) and connected(scene, s, e, t, sides=64)
    classes = route_classes(scene, s, e, t)
    assert len(classes) == 1
    assert_clear(classes[0].path, pieces, t, keep_in=ring)


def test_no_route_when_an_end_is_enclosed():
    frame = [rect(0, 0, 10, 1), rect(0, 9, 10, 10), rect(0, 1, 1, 9), rect(9, 1, 10, 9)]
    scene = RouteScene.build(frame, [0, 0, 0, 0])
    assert not connected(scene, (5.0, 5.0), (15.0, 5.0), 0.1)
    assert route_classes(scene, (5.0, 5.0), (15.0, 5.0), 0.1) == []
    assert connected(scene, (5.0, 5.0), (6.0, 6.0), 0.1)  # both inside
    assert len(route_classes(scene, (5.0, 5.0), (6.0, 6.0), 0.1)) == 1


def test_connected_agrees_with_the_route_search():
    for seed in range(6):
        pieces = clutter(25, 10 + seed, 10)
        scene = RouteScene.build(pieces)
        for t in (0.15, 0.3, 0.5):
            ok = connected(scene, (0.0, 5.0), (10.0, 5.0), t)
            assert ok == bool(route_classes(scene, (0.0, 5.0), (10.0, 5.0), t, k=1))


def test_scene_from_packed_obstacles():
    u = Obstacle.from_polygon([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)])
    packed = pack_obstacles([Obstacle.from_polygon(rect(5, 0, 6, 1)), u], 0.1)
    scene = RouteScene.from_packed(packed)
    assert scene.owners.tolist() == [0] + [1] * (scene.n_pieces - 1)
    assert union_of(scene.pieces[1:]).symmetric_difference(Polygon(u.outline)).area < 1e-9


# ------------------------------------------------------------------------- the initial polygon


def test_fit_keeps_the_ends_and_follows_the_route():
    route = classes_of(SLALOM)[0].path
    for n, order in [(8, 4), (12, 4), (10, 3), (6, 6)]:
        control = fit_control_polygon(route, n, order)
        assert control.shape == (n, 2)
        assert np.array_equal(control[0], route[0]) and np.array_equal(control[-1], route[-1])
        curve = BSplineCurve(control, order)
        pts = curve.evaluate(curve.sample_parameters(400))
        assert np.array_equal(pts[0], route[0]) and np.array_equal(pts[-1], route[-1])
        gap = LineString(route).hausdorff_distance(LineString(pts))
        assert gap < {8: 0.6, 12: 0.3, 10: 0.5, 6: 1.0}[n]
    straight = fit_control_polygon(np.array([[0.0, 0.0], [3.0, 4.0]]), 7, 4, "clamped")
    rel = straight - straight[0]
    assert np.allclose(rel[:, 0] * 4.0 - rel[:, 1] * 3.0, 0.0, atol=1e-12)
    bezier = fit_control_polygon(route, 5, 5, "bezier")
    assert np.array_equal(bezier[0], route[0]) and np.array_equal(bezier[-1], route[-1])


def test_fit_is_the_least_squares_solution():
    route = classes_of(CUP)[0].path
    control = fit_control_polygon(route, 9, 4, samples=300)
    curve = BSplineCurve(control, 4)
    arc = np.r_[0, np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))]
    frac = np.unique(np.r_[np.linspace(0, 1, 300), arc / arc[-1]])
    target = np.column_stack([np.interp(frac * arc[-1], arc, route[:, d]) for d in range(2)])
    u = frac * curve.domain[1]

    def cost(c):
        return float(((curve.with_control_points(c).evaluate(u) - target) ** 2).sum())

    base = cost(control)
    rng = np.random.default_rng(0)
    for _ in range(20):  # no interior perturbation does better
        step = np.zeros_like(control)
        step[1:-1] = rng.normal(scale=1e-3, size=(7, 2))
        assert cost(control + step) > base


# -------------------------------------------------------------------------- widest passage


def shapely_connected(pieces, s, e, t, keep_in=None, quad_segs=256):
    """Brute force: the plane (or the keep-in shrunk by t) minus every piece buffered by t."""
    grown = union_of(pieces).buffer(t, quad_segs=quad_segs)
    region = Polygon(keep_in).buffer(-t, quad_segs=quad_segs) if keep_in is not None else box(-1e3, -1e3, 1e3, 1e3)
    free = region.difference(grown)
    parts = getattr(free, "geoms", [free])
    return any(p.covers(Point(s)) and p.covers(Point(e)) for p in parts)


def bisect(pieces, s, e, keep_in=None, hi=20.0):
    lo = 0.0
    while hi - lo > 1e-7:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if shapely_connected(pieces, s, e, mid, keep_in) else (lo, mid)
    return 0.5 * (lo + hi)


def test_widest_passage_two_boxes_with_a_gap():
    ring = rect(-3, -5, 13, 5)
    pieces = [rect(4, -6, 6, -0.69), rect(4, 0.69, 6, 6)]
    scene = RouteScene.build(pieces, [3, 7], keep_in=ring)
    passage = widest_passage(scene, (0.0, 0.0), (10.0, 0.0))
    assert passage.kind == "gap" and passage.obstacles == (3, 7)
    assert passage.tolerance == pytest.approx(0.69, abs=1e-12)
    assert passage.tolerance == pytest.approx(bisect(pieces, (0, 0), (10, 0), ring), abs=1e-5)
    assert 4 - 1e-9 <= passage.point[0] <= 6 + 1e-9 and abs(passage.point[1]) < 1e-9
    assert connected(scene, (0, 0), (10, 0), 0.69 * np.cos(np.pi / SIDES) * 0.999)
    assert not connected(scene, (0, 0), (10, 0), 0.69 * 1.001)


def test_widest_passage_plate_with_a_hole_and_a_slot():
    plate = [rect(0, 0, 4.6, 3), rect(5.4, 0, 10, 3), rect(0, 3, 3, 7), rect(7, 3, 10, 7), rect(0, 7, 10, 10)]
    scene = RouteScene.build(plate, [2] * 5)
    s, e = (5.0, 5.0), (12.0, 5.0)
    passage = widest_passage(scene, s, e)
    assert passage.kind == "gap" and passage.obstacles == (2, 2)
    assert passage.tolerance == pytest.approx(0.4, abs=1e-12)
    assert passage.tolerance == pytest.approx(bisect(plate, s, e), abs=1e-5)
    assert 4.6 - 1e-9 <= passage.point[0] <= 5.4 + 1e-9 and 0 <= passage.point[1] <= 3
    assert connected(scene, s, e, 0.39) and not connected(scene, s, e, 0.41)
    closed = plate + [rect(4.6, 0, 5.4, 3)]  # the slot filled: walled in
    passage = widest_passage(RouteScene.build(closed, [2] * 6), s, e)
    assert passage.kind == "enclosed" and passage.tolerance == 0.0


def test_widest_passage_end_within_t():
    pieces = [rect(4, -1, 6, 1), rect(1, 0.3, 2, 2)]
    passage = widest_passage(RouteScene.build(pieces, [0, 5]), (1.5, 0.0), (10.0, 0.0))
    assert passage.kind == "end" and passage.end == 0 and passage.obstacles == (5,)
    assert passage.tolerance == pytest.approx(0.3, abs=1e-12)
    assert passage.tolerance == pytest.approx(bisect(pieces, (1.5, 0), (10, 0)), abs=1e-5)
    inside = widest_passage(RouteScene.build(pieces, [0, 5]), (5.0, 0.0), (10.0, 0.0))
    assert inside.kind == "end" and inside.tolerance == 0.0 and inside.obstacles == (0,)
    ring = widest_passage(RouteScene.build(pieces, [0, 5], keep_in=rect(-1, -3, 12, 3)), (0, 0), (11.8, 0))
    assert ring.kind == "end" and ring.obstacles == (KEEP_IN,) and ring.end == 1
    assert ring.tolerance == pytest.approx(0.2, abs=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_widest_passage_matches_bisection_on_random_scenes(seed):
    rng = np.random.default_rng(100 + seed)
    pieces = [
        random_convex(rng, rng.uniform(1, 9, 2), rng.uniform(0.5, 1.6), int(rng.integers(3, 8))) for _ in range(14)
    ]
    ring = rect(-0.5, -0.5, 10.5, 10.5) if seed % 2 else None
    scene = RouteScene.build(pieces, keep_in=ring)
    s, e = np.array([0.0, 5.0]), np.array([10.0, 5.0])
    passage = widest_passage(scene, s, e)
    assert passage.tolerance == pytest.approx(bisect(pieces, s, e, ring, hi=6.0), abs=2e-5)
    if passage.tolerance > 0:
        t = passage.tolerance
        assert connected(scene, s, e, 0.98 * t * np.cos(np.pi / SIDES))
        assert not connected(scene, s, e, 1.02 * t)


def test_route_modules_import_only_the_allowed_layers():
    allowed = (
        "numpy",
        "scipy",
        "manifold3d",
        "heapq",
        "dataclasses",
        "typing",
        "collections",
        "__future__",
        "math",
        "functools",
        "numba",
    )
    # within the package: the route modules themselves, geometry and errors (relative or absolute)
    ours = ("splinesynth.pipeline.routes", "splinesynth.geometry", "splinesynth.errors")
    root = Path(__file__).resolve().parents[2] / "splinesynth" / "pipeline"
    files = sorted(root.glob("routes*.py"))
    assert len(files) >= 2
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in allowed for a in node.names), path
            elif isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level == 0:
                    assert mod.split(".")[0] in allowed or mod.startswith(ours), (path, mod)
                elif node.level == 1:
                    assert mod.startswith("routes"), (path, mod)
                else:
                    assert mod.startswith(("geometry", "errors")), (path, mod)
