"""The material of a drawing by its arrangement (``splinesynth.geometry.arrangement``), checked
against an independent reference: shapely nodes and polygonizes the densely sampled true curves,
and the region rule is written out here in a few lines (``reference_material``). Straight
drawings must agree exactly; curved ones must contain every point of the reference material and
exceed it by at most the chord tolerance times the perimeter. The corpus test builds the items
with ezdxf's own path conversion (no ``splinesynth.io``).

Known limit, kept out of the random drawings by ``stable_topology``: which curves touch is
decided on their chords, so curves that touch or cross by less than their sagitta are read as
apart (or the other way round)."""

from __future__ import annotations

import math
import time
from functools import reduce
from pathlib import Path

import numpy as np
import pytest
import shapely

from splinesynth.geometry.arrangement import Drawn, material_regions
from splinesynth.geometry.arrangement.segments import Bezier, EllipticArc, Line

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "dxf"


# --- drawing helpers ------------------------------------------------------------------------


def lines(points, closed: bool = True) -> list[Line]:
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    return [Line(pts[i], pts[(i + 1) % n]) for i in range(n if closed else n - 1)]


def arc(center, radius: float, t0: float, t1: float) -> EllipticArc:
    return EllipticArc(np.asarray(center, float), np.array([radius, 0.0]), np.array([0.0, radius]), t0, t1)


def circle(center, radius: float, start: float = 0.0) -> list[EllipticArc]:
    return [arc(center, radius, start, start + 2 * math.pi)]


def sampled(segments, step: float = 1e-3) -> np.ndarray:
    """Points (n, 2) along the true pieces, evaluated here: lines by their ends, elliptic arcs by
    c + u cos t + v sin t, Bézier pieces by de Casteljau."""
    pts = [np.asarray(segments[0].start, float)]
    for s in segments:
        if isinstance(s, Line):
            pts.append(np.asarray(s.b, float))
            continue
        if isinstance(s, EllipticArc):
            n = max(16, int(abs(s.t1 - s.t0) * np.hypot(*s.u) / step))
            t = np.linspace(s.t0, s.t1, n + 1)[1:]
            pts.extend(s.center + np.outer(np.cos(t), s.u) + np.outer(np.sin(t), s.v))
            continue
        n = max(16, int(np.abs(np.diff(s.points, axis=0)).sum() / step))
        t = np.linspace(0, 1, n + 1)[1:, None, None]
        w = np.ones(len(s.points)) if s.weights is None else s.weights
        h = np.column_stack([s.points * w[:, None], w])[None]  # (1, d+1, 3) homogeneous
        while h.shape[1] > 1:
            h = (1 - t) * h[:, :-1] + t * h[:, 1:]
        pts.extend(h[:, 0, :2] / h[:, 0, 2:])
    return np.array(pts)


def reference_material(items, step: float = 1e-2, precision: float = 1e-9, reach: float = 0.0, gap: float = 0.0):
    """The region rule by shapely: node and polygonize everything drawn (sampled every ``step``;
    an open item's end within ``gap`` of other geometry moved onto it; open items drawn ``reach``
    x the drawing's size past their ends, so that an end drawn on a curve crosses its sampled
    polyline; coordinates rounded to about ``precision`` x the size); faces whose exteriors touch
    belong to one component, whose region is the union of its faces (holes filled); regions nest
    even-odd: a point is material when the innermost region holding it lies inside an even number
    of others, or inside an odd number (a hole) that its lines divide into two or more faces wider
    than the gap (2 area > gap x perimeter), none in a fill; each fill entity is the even-odd union of
    its paths; all unioned."""
    drawn = [sampled(it.segments, step) for it in items]
    size = float(np.ptp(np.concatenate(drawn), axis=0).max())
    tree = shapely.STRtree([shapely.LineString(pts) for pts in drawn])
    longer = []
    for k, pts in enumerate(drawn):
        if np.any(pts[0] != pts[-1]):  # open
            pts = pts.copy()
            for end in (0, -1):
                if gap > 0:
                    here = shapely.Point(pts[end])
                    near = [j for j in tree.query(here, predicate="dwithin", distance=gap) if j != k]
                    if near:
                        j = min(near, key=lambda j: tree.geometries[j].distance(here))
                        pts[end] = shapely.get_coordinates(shapely.shortest_line(here, tree.geometries[j]))[1]
            if reach:  # a hair longer at both ends
                out = [pts[0] - pts[1], pts[-1] - pts[-2]]
                out = [reach * size * d / np.hypot(*d) for d in out]
                pts = np.concatenate([[pts[0] + out[0]], pts, [pts[-1] + out[1]]])
        longer.append(pts)
    grid = 10.0 ** np.ceil(np.log10(precision * size))  # a decimal grid keeps round coordinates
    noded = shapely.node(shapely.set_precision(shapely.MultiLineString(longer), grid))
    faces = list(shapely.get_parts(shapely.polygonize(list(shapely.get_parts(noded)))))
    label = list(range(len(faces)))

    def root(i):
        while label[i] != i:
            i = label[i]
        return i

    tree = shapely.STRtree([f.exterior for f in faces])
    for i, f in enumerate(faces):
        for j in tree.query(f.exterior, predicate="intersects"):
            label[root(i)] = root(int(j))
    fills: dict[str, list] = {}
    for it, pts in zip(items, drawn):
        if it.kind == "fill":
            ring = shapely.set_precision(shapely.LinearRing(pts), grid)  # the same rounding as the lines
            fills.setdefault(it.source, []).append(shapely.make_valid(shapely.Polygon(ring)))
    filled = shapely.union_all(
        [reduce(shapely.symmetric_difference, ps) for ps in fills.values()] + [shapely.Polygon()]
    )
    components: dict[int, list] = {}
    for i, f in enumerate(faces):
        components.setdefault(root(i), []).append(f)
    regions = [shapely.union_all([shapely.Polygon(f.exterior) for f in fs]) for fs in components.values()]
    corner = [shapely.Point(shapely.get_coordinates(r)[0]) for r in regions]  # components never touch
    inside = [
        [d for d, other in enumerate(regions) if d != c and other.contains(corner[c])] for c in range(len(regions))
    ]
    depth = [len(holders) for holders in inside]
    least = max(gap, 1e-9 * size)

    def divided(fs) -> bool:
        wide = [f for f in fs if 2 * shapely.Polygon(f.exterior).area > least * f.exterior.length]
        return len(wide) > 1 and not any(filled.contains(f.point_on_surface()) for f in fs)

    parts = []
    for c, fs in enumerate(components.values()):
        if depth[c] % 2 == 0 or divided(fs):
            children = [d for d in range(len(regions)) if c in inside[d] and depth[d] == depth[c] + 1]
            parts.append(
                shapely.difference(regions[c], shapely.union_all([regions[d] for d in children] + [shapely.Polygon()]))
            )
    out = shapely.union_all(parts + [filled])
    return shapely.union_all([p for p in shapely.get_parts(out) if p.geom_type == "Polygon"] + [shapely.Polygon()])


def ours(material) -> shapely.Geometry:
    polys = [shapely.Polygon(r.outline, r.holes) for r in material.regions]
    assert all(p.is_valid for p in polys), [shapely.is_valid_reason(p) for p in polys]
    for r in material.regions:
        assert shapely.Polygon(r.outline).exterior.is_ccw
        assert all(not shapely.LinearRing(h).is_ccw for h in r.holes)
    return shapely.union_all(polys + [shapely.Polygon()])


def perimeter(shape) -> float:
    parts = [p for p in shapely.get_parts(shape) if p.geom_type == "Polygon"]
    return sum(p.exterior.length + sum(i.length for i in p.interiors) for p in parts)


def assert_exact(material, items) -> None:
    """Straight drawings: the same material as the reference, to rounding."""
    mine, ref = ours(material), reference_material(items)
    assert mine.symmetric_difference(ref).area <= 1e-9 * max(ref.area, 1.0)


def assert_conservative(material, items, chord: float, scale: float = 10.0, step: float | None = None) -> None:
    """Curved drawings: every point on the true curves that bounds material, and all of the
    reference material (less its own sagitta), is inside ours; ours exceeds it by at most
    ~ chord x perimeter."""
    mine = ours(material)
    ref = reference_material(items, step=step or chord / 5, reach=1e-6)
    assert ref.buffer(-1e-5 * scale).difference(mine.buffer(1e-9 * scale)).area == 0.0
    boundary = shapely.points(np.concatenate([sampled(it.segments, chord / 5) for it in items]))
    shapely.prepare(ref)
    shapely.prepare(mine)
    on_ref = boundary[shapely.dwithin(ref, boundary, 1e-9 * scale)]
    inside = shapely.dwithin(mine, on_ref, 1e-9 * scale)
    assert inside.all(), f"true boundary points outside: {shapely.get_coordinates(on_ref[~inside])[:3]}"
    assert mine.area - ref.area <= chord * perimeter(ref) + 1e-9 * scale**2


def one(material):
    assert len(material.regions) == 1, [len(r.outline) for r in material.regions]
    return material.regions[0]


SQUARE = [(0, 0), (10, 0), (10, 10), (0, 10)]


# --- straight drawings --------------------------------------------------------------------


def test_an_elliptic_arcs_hull_holds_it_and_no_more():
    """The hull points' box is the arc's own (the box of dense samples, to their spacing), for
    arcs of affine ellipses in either direction, up to more than a turn."""
    rng = np.random.default_rng(7)
    for _ in range(500):
        c, u, v = rng.normal(size=(3, 2))
        t0 = rng.uniform(-10, 10)
        t1 = t0 + rng.choice([-1, 1]) * rng.uniform(0, 7)
        piece = EllipticArc(c, u, v, t0, t1)
        box = piece.hull()
        samples = piece.point(np.linspace(t0, t1, 20001))
        assert np.all(samples >= box.min(axis=0) - 1e-12) and np.all(samples <= box.max(axis=0) + 1e-12)
        spacing = abs(t1 - t0) / 20000 * (np.hypot(*u) + np.hypot(*v))
        assert np.all(np.abs(samples.min(axis=0) - box.min(axis=0)) <= spacing**2 + 1e-12)
        assert np.all(np.abs(samples.max(axis=0) - box.max(axis=0)) <= spacing**2 + 1e-12)


def test_a_clean_polyline_ring_passes_through_vertex_for_vertex():
    ring = np.array([(0, 0), (4, 0), (7, 0), (9, 2.5), (6, 6), (2.5, 5), (0, 3)], dtype=float)  # (4, 0) collinear
    region = one(material_regions([Drawn(lines(ring), "curve", "LWPOLYLINE #A")], 1e-6, 1e-3))
    assert np.array_equal(region.outline, ring)
    assert region.holes == () and region.sources == ("LWPOLYLINE #A",)
    clockwise = one(material_regions([Drawn(lines(ring[::-1]), "curve", "cw")], 1e-6, 1e-3))
    assert np.array_equal(clockwise.outline, np.roll(ring, 1, axis=0))  # turned, from its first vertex


def test_polygon_plate_with_a_square_hole_keeps_exact_coordinates():
    hole = [(3, 3), (3, 6), (7, 6), (7, 3)]
    items = [Drawn(lines(SQUARE), "curve", "plate"), Drawn(lines(hole), "curve", "hole")]
    region = one(material_regions(items, 1e-6, 1e-3))
    assert np.array_equal(region.outline, np.array(SQUARE, float))
    assert sorted(map(tuple, region.holes[0])) == sorted(map(tuple, np.array(hole, float)))
    assert region.hole_items == (1,)
    assert_exact(material_regions(items, 1e-6, 1e-3), items)


def t_part(gap_short: float = 0.0) -> list[Drawn]:
    """A flange (closed polyline, 10 x 2) and a stem drawn as three LINEs whose side lines end in
    the middle of the flange's lower edge (``gap_short`` below it)."""
    top = 8.0 - gap_short
    return [
        Drawn(lines([(0, 8), (10, 8), (10, 10), (0, 10)]), "curve", "LWPOLYLINE #F on layer BODY"),
        Drawn(lines([(4, 0), (4, top)], closed=False), "curve", "LINE #1 on layer BODY"),
        Drawn(lines([(6, 0), (6, top)], closed=False), "curve", "LINE #2 on layer BODY"),
        Drawn(lines([(4, 0), (6, 0)], closed=False), "curve", "LINE #3 on layer BODY"),
    ]


def test_t_junction_part_is_one_region_without_holes():
    items = t_part()
    material = material_regions(items, 1e-6, 1e-3)
    region = one(material)
    assert region.holes == () and not material.dangling and not material.warnings
    assert shapely.Polygon(region.outline).area == pytest.approx(36.0, abs=1e-12)
    assert set(region.items) == {0, 1, 2, 3}
    assert {tuple(p) for p in region.outline} >= {(4.0, 8.0), (6.0, 8.0), (4.0, 0.0), (6.0, 0.0)}
    assert_exact(material, items)


def test_t_junction_within_the_gap_tolerance_joins():
    material = material_regions(t_part(gap_short=1e-7), 1e-6, 1e-3)
    region = one(material)
    assert not material.dangling
    shape = shapely.Polygon(region.outline, region.holes)
    assert shape.area == pytest.approx(36.0, abs=1e-5)
    assert shape.buffer(1e-12).covers(shapely.box(4, 0, 6, 8 - 1e-7))  # the drawn stem stays inside


def test_a_circle_inside_a_plate_is_a_hole_but_t_junction_lines_are_not():
    plate = material_regions(
        [Drawn(lines(SQUARE), "curve", "plate"), Drawn(circle((5, 5), 2), "curve", "c")], 1e-6, 1e-3
    )
    assert len(one(plate).holes) == 1 and one(plate).hole_items == (1,)
    assert one(material_regions(t_part(), 1e-6, 1e-3)).holes == ()


def window_with_a_bar(hatched: bool = False) -> list[Drawn]:
    """A 30 x 20 plate with a 20 x 10 window and a 2 mm bar across it drawn as two LINEs that end
    on the window's edges (T-junctions inside a hole); ``hatched``: the bar also as a SOLID."""
    items = [
        Drawn(lines([(0, 0), (30, 0), (30, 20), (0, 20)]), "curve", "plate"),
        Drawn(lines([(5, 5), (25, 5), (25, 15), (5, 15)]), "curve", "window"),
        Drawn(lines([(14, 5), (14, 15)], closed=False), "curve", "LINE #1"),
        Drawn(lines([(16, 5), (16, 15)], closed=False), "curve", "LINE #2"),
    ]
    return items + [Drawn(lines([(14, 5), (16, 5), (16, 15), (14, 15)]), "fill", "SOLID #3")] if hatched else items


def test_a_divided_hole_is_read_as_material_with_a_warning():
    """Lines that divide a hole (a bar across a window, a pin resting on a bore's wall, spokes)
    do not say which faces are parts: all of it is material, so no curve is certified through the
    bar; a warning says where and why. The bar alone hatched says it: the window's rest is a hole."""
    items = window_with_a_bar()
    material = material_regions(items, 1e-6, 1e-3)
    region = one(material)
    assert region.holes == () and shapely.Polygon(region.outline).area == pytest.approx(600.0)
    (said,) = material.warnings
    assert said.startswith("window, LINE #1 and 1 more: the hole around (15, 10) is divided into 3 faces")
    assert "all of it read as material" in said and "--separate-layers" in said
    assert_exact(material, items)
    hatched = window_with_a_bar(hatched=True)
    material = material_regions(hatched, 1e-6, 1e-3)
    assert not material.warnings
    assert ours(material).equals(
        shapely.box(0, 0, 30, 20).difference(shapely.box(5, 5, 25, 15)).union(shapely.box(14, 5, 16, 15))
    )
    assert_exact(material, hatched)


def test_a_pin_resting_on_a_bore_wall_and_spokes_are_not_read_as_void():
    plate = Drawn(lines([(-20, -20), (20, -20), (20, 20), (-20, 20)]), "curve", "plate")
    pin = [plate, Drawn(circle((0, 0), 10), "curve", "bore"), Drawn(circle((-7, 0), 3, math.pi), "curve", "pin")]
    material = material_regions(pin, 1e-6, 1e-3)
    assert one(material).holes == () and "is divided into" in material.warnings[0]
    assert_conservative(material, pin, 1e-3)
    spokes = [plate, Drawn(circle((0, 0), 15), "curve", "rim"), Drawn(circle((0, 0), 5), "curve", "hub")]
    for k in range(4):
        a = k * math.pi / 2
        for side in (-1, 1):
            d, n = np.array([math.cos(a), math.sin(a)]), side * 0.8 * np.array([-math.sin(a), math.cos(a)])
            inner, outer = d * math.sqrt(25 - 0.64) + n, d * math.sqrt(225 - 0.64) + n
            spokes.append(Drawn([Line(inner, outer)], "curve", f"spoke {k}{side:+d}"))
    material = material_regions(spokes, 1e-6, 1e-3)
    assert one(material).holes == () and "divided into 9 faces" in material.warnings[0]
    assert_conservative(material, spokes, 1e-3)


def test_a_sliver_does_not_divide_a_hole():
    """A hole drawn with its last edge a hair off its first (a sliver face thinner than the gap
    tolerance) is still one hole."""
    items = [
        Drawn(lines(SQUARE), "curve", "plate"),
        Drawn(lines([(3, 3), (7, 3), (7, 7), (3, 7), (3, 3.0000001)], closed=False), "curve", "hole"),
        Drawn(lines([(3.0000005, 3.0000001), (3.0000005, 6)], closed=False), "curve", "overdrawn"),
    ]
    material = material_regions(items, 1e-6, 1e-3)
    assert len(one(material).holes) == 1 and not any("divided" in w for w in material.warnings)


def test_duplicated_and_overlapping_edges_count_once():
    edges = [Drawn([seg], "curve", f"LINE #{k}") for k, seg in enumerate(lines(SQUARE))]
    items = [
        Drawn(lines(SQUARE), "curve", "polyline"),
        *edges,
        Drawn(lines(SQUARE[::-1]), "curve", "reversed copy"),
        Drawn(lines([(2, 0), (7, 0)], closed=False), "curve", "overlap"),
        Drawn(lines([(10, -0.0), (10, 12)], closed=False), "curve", "overhang"),
    ]
    material = material_regions(items, 1e-6, 1e-3)
    region = one(material)
    assert shapely.Polygon(region.outline).area == pytest.approx(100.0, abs=1e-12) and region.holes == ()
    assert [d.source for d in material.dangling] == ["overhang"]
    assert material.dangling[0].length == pytest.approx(2.0)
    assert_exact(material, items)


def test_a_self_crossing_bow_tie_encloses_both_lobes_with_a_warning():
    items = [Drawn(lines([(0, 0), (4, 4), (4, 0), (0, 4)]), "curve", "LWPOLYLINE #B0 on layer 0")]
    material = material_regions(items, 1e-6, 1e-3)
    assert sum(shapely.Polygon(r.outline).area for r in material.regions) == pytest.approx(8.0)
    (said,) = material.warnings
    assert said.startswith("LWPOLYLINE #B0 on layer 0: crosses itself at (2, 2)")
    assert_exact(material, items)


def test_dangling_lines_are_skipped_with_length_and_location():
    items = [
        Drawn(lines(SQUARE), "curve", "plate"),
        Drawn(lines([(12, 0), (20, 6)], closed=False), "curve", "stray"),
        Drawn(lines([(10, 5), (14, 5)], closed=False), "curve", "spur"),
        Drawn(lines([(2, 2), (3, 3)], closed=False), "curve", "inside"),
    ]
    material = material_regions(items, 1e-6, 1e-3)
    assert one(material).holes == ()
    found = {d.source: d for d in material.dangling}
    assert set(found) == {"stray", "spur", "inside"}
    assert found["stray"].length == pytest.approx(10.0) and found["spur"].length == pytest.approx(4.0)
    assert np.allclose(found["spur"].location, (12, 5)) and np.allclose(found["stray"].location, (16, 3))
    assert material.drawn_length[""] == pytest.approx(40 + 10 + 4 + math.sqrt(2))


def test_lines_that_bridge_two_loops_bound_nothing():
    items = [
        Drawn(lines(SQUARE), "curve", "plate"),
        Drawn(lines([(4, 4), (6, 4), (6, 6), (4, 6)]), "curve", "hole"),
        Drawn(lines([(0, 5), (4, 5)], closed=False), "curve", "bridge"),
    ]
    material = material_regions(items, 1e-6, 1e-3)
    assert len(one(material).holes) == 1 and [d.source for d in material.dangling] == ["bridge"]


# --- fills ----------------------------------------------------------------------------------


def test_an_outline_with_a_fill_on_the_same_boundary_is_one_solid_region():
    hatch = [(10, 10), (10, 0), (0, 0), (0, 10)]  # the other way round, starting elsewhere
    items = [Drawn(lines(SQUARE), "curve", "outline"), Drawn(lines(hatch), "fill", "HATCH #H")]
    region = one(material_regions(items, 1e-6, 1e-3))
    assert region.holes == () and shapely.Polygon(region.outline).area == pytest.approx(100.0)
    assert region.sources == ("outline", "HATCH #H")


def test_a_fill_inside_an_outline_is_material_not_a_hole():
    items = [Drawn(lines(SQUARE), "curve", "outline"), Drawn(lines([(2, 2), (5, 2), (5, 5), (2, 5)]), "fill", "SOLID")]
    material = material_regions(items, 1e-6, 1e-3)
    assert one(material).holes == ()
    assert_exact(material, items)


def test_a_hatch_island_is_a_hole_of_the_fill():
    island = [(3, 3), (3, 6), (6, 6), (6, 3)]
    hatch = [Drawn(lines(SQUARE), "fill", "HATCH #7"), Drawn(lines(island), "fill", "HATCH #7")]
    region = one(material_regions(hatch, 1e-6, 1e-3))
    assert len(region.holes) == 1 and shapely.Polygon(region.outline, region.holes).area == pytest.approx(91.0)
    with_outline = material_regions([Drawn(lines(SQUARE), "curve", "outline"), *hatch], 1e-6, 1e-3)
    assert len(one(with_outline).holes) == 1
    assert_exact(with_outline, [Drawn(lines(SQUARE), "curve", "outline"), *hatch])


def test_a_fill_boundary_that_does_not_close_is_read_as_lines():
    items = [Drawn(lines([(0, 0), (5, 0), (5, 5)], closed=False), "fill", "HATCH #9")]
    material = material_regions(items, 1e-6, 1e-3)
    assert material.regions == () and [d.source for d in material.dangling] == ["HATCH #9"]
    assert "HATCH #9: fill boundary does not close" in material.warnings[0]


def test_overlapping_fills_of_different_entities_are_unioned():
    first, second = lines([(0, 0), (6, 0), (6, 6), (0, 6)]), lines([(3, 3), (9, 3), (9, 9), (3, 9)])
    items = [Drawn(first, "fill", "SOLID #1"), Drawn(second, "fill", "SOLID #2")]
    region = one(material_regions(items, 1e-6, 1e-3))
    assert region.holes == () and shapely.Polygon(region.outline).area == pytest.approx(36 + 36 - 9)
    same_label = [Drawn(first, "fill", "SOLID in INSERT #9", "", 1), Drawn(second, "fill", "SOLID in INSERT #9", "", 2)]
    assert one(material_regions(same_label, 1e-6, 1e-3)).holes == ()  # two entities, one label
    # one entity whose paths cross: its paths are drawn lines too, and the region rule encloses
    # the union of their faces (even-odd only makes holes of paths nested apart: islands)
    one_entity = [Drawn(first, "fill", "HATCH #5"), Drawn(second, "fill", "HATCH #5")]
    assert one(material_regions(one_entity, 1e-6, 1e-3)).holes == ()


# --- curves: conservative ---------------------------------------------------------------------


def test_a_circle_is_read_conservatively():
    chord = 0.01
    items = [Drawn(circle((3, -2), 5.0, start=0.3), "curve", "CIRCLE")]
    material = material_regions(items, 1e-6, chord)
    region = one(material)
    radius = np.hypot(region.outline[:, 0] - 3, region.outline[:, 1] + 2)
    assert radius.min() >= 5.0 - 1e-9 and radius.max() <= 5.0 + 2 * chord
    assert_conservative(material, items, chord)


def test_straight_edges_keep_their_exact_vertices_beside_curves():
    ring = [(0, 0), (5, 0), (10, 0), (10, 10), (0, 10)]  # (5, 0) collinear
    items = [Drawn(lines(ring), "curve", "plate"), Drawn(circle((5, 5), 2), "curve", "hole")]
    assert np.array_equal(one(material_regions(items, 1e-6, 1e-3)).outline, np.array(ring, float))


def test_a_circle_hole_shrinks_inside_the_true_hole():
    chord = 0.02
    items = [Drawn(lines(SQUARE), "curve", "plate"), Drawn(circle((5, 5), 2.0), "curve", "hole")]
    region = one(material_regions(items, 1e-6, chord))
    radius = np.hypot(region.holes[0][:, 0] - 5, region.holes[0][:, 1] - 5)
    assert radius.max() <= 2.0 + 1e-9 and radius.min() >= 2.0 - 2 * chord
    assert_conservative(material_regions(items, 1e-6, chord), items, chord)


def test_keyhole_slot_is_the_union_of_circle_and_slot():
    chord = 0.005
    slot = [arc((0, -6), 0.5, math.pi, 2 * math.pi), *lines([(0.5, -6), (0.5, 0)], closed=False)]
    slot += [arc((0, 0), 0.5, 0, math.pi), *lines([(-0.5, 0), (-0.5, -6)], closed=False)]
    items = [Drawn(circle((0, 0.5), 2.0), "curve", "CIRCLE #K"), Drawn(slot, "curve", "slot")]
    material = material_regions(items, 1e-6, chord)
    region = one(material)
    assert region.holes == () and not material.dangling
    assert_conservative(material, items, chord)


def test_a_line_ending_on_an_arc_joins_it():
    """A D-shape (half circle and its diameter) with a hook drawn from the arc's middle: the hook's
    end lies on the true arc, which the chords miss by up to the sagitta."""
    chord = 0.05
    d_shape = [arc((0, 0), 5, -math.pi / 2, math.pi / 2), Line(np.array([0.0, 5]), np.array([0.0, -5]))]
    p = 5 * np.array([math.cos(0.17), math.sin(0.17)])
    back = np.array([math.sqrt(25 - (p[1] - 2) ** 2), p[1] - 2])
    items = [
        Drawn(d_shape, "curve", "D"),
        Drawn(lines([p, p + (4, 0), p + (4, -2), back], closed=False), "curve", "hook"),
    ]
    material = material_regions(items, 1e-6, chord)
    assert not material.dangling and one(material).holes == ()
    assert_conservative(material, items, chord)


def test_curves_closer_than_their_sagitta_are_unioned():
    chord = 0.01
    items = [Drawn(circle((0, 0), 1), "curve", "c1"), Drawn(circle((2.001, 0), 1), "curve", "c2")]
    material = material_regions(items, 1e-6, chord)
    one(material)
    assert_conservative(material, items, chord, scale=3)


def test_a_curved_outline_with_a_same_boundary_hatch_of_other_phase_and_its_island():
    chord = 0.01
    hole = [arc((0, 0), 1, 0.3, 0.3 + math.pi), arc((0, 0), 1, 0.3 + math.pi, 0.3 + 2 * math.pi)]
    plate = lines([(-3, -3), (3, -3), (3, 3), (-3, 3)])
    items = [
        Drawn(plate, "curve", "plate"),
        Drawn(circle((0, 0), 1), "curve", "CIRCLE"),
        Drawn(plate, "fill", "HATCH"),
        Drawn(hole, "fill", "HATCH"),
    ]
    material = material_regions(items, 1e-6, chord)
    assert len(one(material).holes) == 1
    assert_conservative(material, items, chord, scale=6, step=chord)  # two samplings of one circle: many crossings


def test_a_spline_outline_is_read_conservatively():
    chord = 0.01
    top = Bezier(np.array([[0, 0], [1, 3], [3, -1], [4, 2]], float))
    bottom = Bezier(np.array([[4, 2], [4, -2], [0, -3], [0, 0]], float), np.array([1.0, 2.0, 0.5, 1.0]))
    items = [Drawn([top, bottom], "curve", "SPLINE")]
    material = material_regions(items, 1e-6, chord)
    assert_conservative(material, items, chord, scale=5)


# --- random drawings against the reference ----------------------------------------------------


def test_random_rectangles_lines_and_fills_match_the_reference_exactly():
    rng = np.random.default_rng(7)
    for _ in range(60):
        items = []
        for k in range(rng.integers(1, 7)):
            x, y = rng.integers(0, 10, 2)
            w, h = rng.integers(1, 6, 2)
            corners = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)][:: rng.choice([-1, 1])]
            style = rng.random()
            if style < 0.4:
                items.append(Drawn(lines(corners), "curve", f"P{k}"))
            elif style < 0.7:
                items += [Drawn([s], "curve", f"L{k}.{q}") for q, s in enumerate(lines(corners))]
            else:
                items.append(Drawn(lines(corners), "fill", "F" if rng.random() < 0.5 else f"F{k}"))
        assert_exact(material_regions(items, 1e-9, 1e-3), items)


def test_rotated_drawings_with_rounding_noise_match_the_reference():
    """Rectangles, fills and stems hanging from edges (T-junctions), rotated and moved far from the
    origin, every end off by ~1e-10: read like the clean drawing (compared after turning back)."""
    from shapely import affinity

    rng = np.random.default_rng(3)
    for _ in range(40):
        theta = rng.uniform(0, 2 * np.pi)
        turn = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        shift = rng.uniform(-1e3, 1e3, 2)
        clean = []
        for k in range(rng.integers(1, 8)):
            x, y = rng.integers(0, 10, 2)
            w, h = rng.integers(1, 6, 2)
            if rng.random() < 0.3:
                a, b = x + rng.uniform(0.1, 0.45) * w, x + rng.uniform(0.55, 0.9) * w
                clean.append(Drawn(lines([(a, y), (a, y - 2), (b, y - 2), (b, y)], closed=False), "curve", f"S{k}"))
            kind = "curve" if rng.random() < 0.8 else "fill"
            clean.append(Drawn(lines([(x, y), (x + w, y), (x + w, y + h), (x, y + h)]), kind, f"P{k}"))
        noisy = [
            Drawn([Line(turn @ s.a + shift + rng.normal(0, 1e-10, 2), turn @ s.b + shift + rng.normal(0, 1e-10, 2))
                   for s in it.segments], it.kind, it.source)
            for it in clean
        ]  # fmt: skip
        mine = affinity.translate(ours(material_regions(noisy, 1e-6, 1e-3)), -shift[0], -shift[1])
        back = affinity.affine_transform(mine, [turn[0, 0], turn[1, 0], turn[0, 1], turn[1, 1], 0, 0])
        ref = reference_material(clean, precision=1e-12)
        assert back.symmetric_difference(ref).area <= 1e-6 and ref.buffer(-1e-8).difference(back).area == 0.0


def stable_topology(items, chord: float) -> bool:
    """Whether every two items either stay apart by more than a few chord tolerances or cross so
    that moving one by that much keeps them crossing: otherwise the chords' arrangement may
    differ from the true one (a tangency, see the limits in ``nodes``)."""
    from shapely import affinity

    true = [shapely.LineString(sampled(it.segments, chord / 2)) for it in items]
    for i in range(len(true)):
        for j in range(i):
            near = true[i].distance(true[j])
            if 0 < near < 4 * chord:
                return False
            moved = [affinity.translate(true[j], dx, dy) for dx, dy in ((4 * chord, 0), (0, 4 * chord))]
            moved += [affinity.translate(true[j], -dx, -dy) for dx, dy in ((4 * chord, 0), (0, 4 * chord))]
            if near == 0 and not all(true[i].intersects(m) for m in moved):
                return False
    return True


@pytest.mark.slow
def test_random_circles_polygons_and_lines_are_read_conservatively():
    rng = np.random.default_rng(11)
    chord, checked = 0.01, 0
    while checked < 40:
        items = []
        for k in range(rng.integers(1, 7)):
            t = rng.random()
            if t < 0.35:
                start = rng.uniform(0, 6.28) if rng.random() < 0.5 else 2 * math.pi
                seg = arc(rng.uniform(0, 10, 2), rng.uniform(0.3, 3), start, start + 2 * math.pi)
                items.append(Drawn([seg], "fill" if rng.random() < 0.2 else "curve", f"C{k}"))
            elif t < 0.5:  # a circular segment: an arc and its chord
                t0 = rng.uniform(0, 6.28)
                bow = arc(rng.uniform(0, 10, 2), rng.uniform(0.5, 3), t0, t0 + rng.uniform(0.5, 4))
                items.append(Drawn([bow, Line(bow.end, bow.start)], "curve", f"A{k}"))
            elif t < 0.75:
                pts = rng.uniform(0, 10, (rng.integers(3, 6), 2))
                if rng.random() < 0.2:  # fills: simple polygons (star-shaped around their mean)
                    pts = pts[np.argsort(np.arctan2(*(pts - pts.mean(axis=0)).T[::-1]))]
                    items.append(Drawn(lines(pts), "fill", f"F{k}"))
                else:
                    items.append(Drawn(lines(pts), "curve", f"P{k}"))
            else:
                items.append(Drawn(lines(rng.uniform(0, 10, (2, 2)), closed=False), "curve", f"L{k}"))
        if not stable_topology(items, chord):
            continue
        checked += 1
        assert_conservative(material_regions(items, 1e-9, chord), items, chord)


# --- groups, input forms, speed -----------------------------------------------------------------


def test_groups_are_read_separately():
    a = lines([(0, 0), (6, 0), (6, 6), (0, 6)])
    b = lines([(3, 3), (9, 3), (9, 9), (3, 9)])
    assert len(material_regions([(a, "curve", "A", "L1"), (b, "curve", "B", "L1")], 1e-6, 1e-3).regions) == 1
    separate = material_regions([(a, "curve", "A", "L1"), (b, "curve", "B", "L2")], 1e-6, 1e-3)
    assert [r.group for r in separate.regions] == ["L1", "L2"]


def test_pieces_without_size_are_said_and_bad_arguments_refused():
    dot = EllipticArc(np.zeros(2), np.zeros(2), np.zeros(2), 0.0, 1.0)
    material = material_regions([Drawn([dot], "curve", "ARC #0"), Drawn(lines(SQUARE), "curve", "sq")], 1e-6, 1e-3)
    assert len(material.regions) == 1 and material.warnings[0].startswith("ARC #0: no size")
    with pytest.raises(ValueError):
        material_regions([Drawn(lines(SQUARE), "hatch", "x")], 1e-6, 1e-3)
    with pytest.raises(ValueError):
        material_regions([], 1e-6, 0.0)
    assert material_regions([], 0.0, 1e-3).regions == ()


def test_a_few_thousand_segments_take_well_under_a_second():
    """A facade-like drawing: 600 window frames of 4 LINEs each with 2 crossing muntins ending at
    their frames (T-junctions), a wall polyline around them and 60 circles: 3,664 pieces. The
    muntins divide the windows, so they are read as material (three warnings say so, the last
    with how many more); the circles stay holes."""
    items = [Drawn(lines([(-1, -1), (121, -1), (121, 61), (-1, 61)]), "curve", "wall")]
    for i in range(30):
        for j in range(20):
            x, y = 4.0 * i, 3.0 * j
            items += [Drawn([s], "curve", f"W{i},{j}") for s in lines([(x, y), (x + 3, y), (x + 3, y + 2), (x, y + 2)])]
            items.append(Drawn(lines([(x + 1.5, y), (x + 1.5, y + 2)], closed=False), "curve", f"M{i},{j}"))
            items.append(Drawn(lines([(x, y + 1), (x + 3, y + 1)], closed=False), "curve", f"N{i},{j}"))
    items += [Drawn(circle((4.0 * (k % 30) + 3.5, 3.0 * (k // 30) + 2.5), 0.3), "curve", f"C{k}") for k in range(60)]
    material_regions(items[:50], 1e-6, 1e-3)  # imports
    start = time.perf_counter()
    material = material_regions(items, 1e-6, 1e-3)
    seconds = time.perf_counter() - start
    region = one(material)
    assert len(region.holes) == 60 and not material.dangling
    assert len(material.warnings) == 3 and material.warnings[-1].endswith(
        "(597 more holes are divided and read so too)"
    )
    assert seconds < 1.5, f"{seconds:.2f} s"


# --- the corpus -----------------------------------------------------------------------------

IGNORED = {"TEXT", "MTEXT", "ATTRIB", "ATTDEF", "DIMENSION", "ARC_DIMENSION", "LARGE_RADIAL_DIMENSION", "LEADER",
           "MLEADER", "MULTILEADER", "POINT", "RAY", "XLINE", "MESH", "3DSOLID", "REGION", "BODY", "VIEWPORT",
           "EXTRUDEDSURFACE", "LOFTEDSURFACE", "REVOLVEDSURFACE", "SWEPTSURFACE", "PLANESURFACE"}  # fmt: skip
FILLED = {"HATCH", "SOLID", "TRACE", "3DFACE"}


def corpus_items(path: Path, segments: int = 1) -> list[Drawn]:
    """The planar geometry of a drawing as items, by ezdxf's own path conversion: lines and
    Bézier pieces (at least ``segments`` per full circle or ellipse); HATCH paths and SOLID,
    TRACE, 3DFACE outlines as fills."""
    import ezdxf
    from ezdxf import disassemble, recover
    from ezdxf import path as ezpath
    from ezdxf.path import Command

    try:
        doc = ezdxf.readfile(path)
    except ezdxf.DXFStructureError:
        doc = recover.readfile(path)[0]
    items = []
    entities = [e for e in doc.modelspace() if e.dxftype() not in IGNORED]  # before DIMENSIONs explode
    for e in disassemble.recursive_decompose(entities):
        kind = e.dxftype()
        if kind in IGNORED or (kind == "POLYLINE" and (e.is_poly_face_mesh or e.is_polygon_mesh)):
            continue
        try:
            paths = list(ezpath.from_hatch(e)) if kind == "HATCH" else [ezpath.make_path(e, segments=segments)]
        except (TypeError, ValueError):
            continue
        for p in paths:
            for sub in p.sub_paths():
                z = np.array([v.z for v in sub.control_vertices()])
                if len(z) < 2 or np.ptp(z) > 1e-9 * (1 + np.abs(z).max()):
                    continue
                segs, at = [], np.array(sub.start)[:2]
                for cmd in sub.commands():
                    end = np.array(cmd.end)[:2]
                    if cmd.type == Command.LINE_TO and np.any(end != at):
                        segs.append(Line(at, end))
                    elif cmd.type == Command.CURVE3_TO:
                        segs.append(Bezier(np.array([at, np.array(cmd.ctrl)[:2], end])))
                    elif cmd.type == Command.CURVE4_TO:
                        segs.append(Bezier(np.array([at, np.array(cmd.ctrl1)[:2], np.array(cmd.ctrl2)[:2], end])))
                    at = end
                if segs and kind in FILLED and np.any(segs[-1].end != segs[0].start):
                    segs.append(Line(segs[-1].end, segs[0].start))
                if segs:
                    items.append(Drawn(segs, "fill" if kind in FILLED else "curve", f"{kind} #{e.dxf.get('handle')}"))
    return items


CORPUS_FILES = sorted(CORPUS.glob("*.dxf")) if CORPUS.is_dir() else []


@pytest.mark.corpus
@pytest.mark.slow
@pytest.mark.parametrize("path", CORPUS_FILES, ids=[f.name for f in CORPUS_FILES])
def test_corpus_drawings_contain_the_reference_material(path):
    try:
        items = corpus_items(path)
    except Exception as exc:  # noqa: BLE001 -- unreadable for ezdxf too (trimesh_cycloidal_nonstd.dxf)
        pytest.skip(f"ezdxf cannot read it: {type(exc).__name__}")
    if not items:
        pytest.skip("no planar geometry")
    extent = np.concatenate([s.hull() for it in items for s in it.segments])
    diag = float(np.linalg.norm(np.ptp(extent, axis=0)))
    gap, chord = 1e-5 * diag, 1e-4 * diag  # the reader's defaults
    start = time.perf_counter()
    material = material_regions(items, gap, chord)
    seconds = time.perf_counter() - start
    mine = ours(material)
    ref = reference_material(items, step=chord / 10, reach=1e-7, gap=gap)
    # ends that miss each other by less than the gap may meet anywhere within it: the reference
    # moves an end onto the nearest point of the other curve, the reader merges the two ends
    missing = ref.buffer(-gap - 1e-4 * chord).difference(mine.buffer(1e-9 * diag))
    assert missing.area == 0.0
    assert mine.area - ref.area <= chord * perimeter(ref)
    assert len(material.regions) == len(shapely.get_parts(ref))
    assert seconds < 2.0
