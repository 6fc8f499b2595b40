"""The DXF importer on small drawings made here with ezdxf: layers and the path, units, gap
tolerance, holes and unions, blocks, hatch orientation, SOLID vertex order, skipped entities,
binary and damaged files. Areas are checked with shapely."""

from __future__ import annotations

import math
import warnings

import ezdxf
import numpy as np
import pytest
import shapely

from splinesynth.errors import InputError
from splinesynth.io.dxf.read import DrawingWarning, read_drawing

SQUARE = [(0, 0), (10, 0), (10, 10), (0, 10)]


def save(tmp_path, build, version="R2010", name="d.dxf", units=None):
    doc = ezdxf.new(version)
    if units is not None:
        doc.header["$INSUNITS"] = units
    build(doc.modelspace())
    path = tmp_path / name
    doc.saveas(path)
    return path


def read(path, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        drawing = read_drawing(path, **options)
    return drawing, [str(w.message) for w in caught if issubclass(w.category, DrawingWarning)]


def shape(drawing) -> shapely.Geometry:
    return shapely.union_all([shapely.Polygon(o.outline, o.holes) for o in drawing.obstacles])


def test_path_layer_and_obstacle_layers(tmp_path):
    def build(msp):
        msp.add_lwpolyline(SQUARE, close=True, dxfattribs={"layer": "Parts"})
        msp.add_circle((30, 5), 2, dxfattribs={"layer": "holes_A"})
        msp.add_circle((40, 5), 2, dxfattribs={"layer": "BORDER"})
        msp.add_lwpolyline([(-5, -5), (20, 20), (50, -5)], dxfattribs={"layer": "path"})

    path = save(tmp_path, build)
    drawing, _ = read(path)
    assert len(drawing.obstacles) == 3
    np.testing.assert_array_equal(drawing.path, [[-5, -5], [20, 20], [50, -5]])
    assert drawing.path_source.startswith("LWPOLYLINE #") and drawing.path_source.endswith("on layer path")
    picked, _ = read(path, obstacle_layers=("PARTS", "hole*"))
    assert sorted(o.layer for o in picked.obstacles) == ["Parts", "holes_A"]
    assert ("BORDER", "CIRCLE", "other layer", 1) in picked.entities
    other, said = read(path, path_layer="border")
    assert other.path is None and len(other.obstacles) == 2  # the open polyline is no obstacle either
    assert any(s.startswith("CIRCLE #") and "not an open polyline" in s for s in other.skipped)
    # it crosses the square (an inner edge there, part of the square's region); the rest is a spur
    assert any("LWPOLYLINE #" in w and "bounds material but runs on where it bounds nothing (a spur" in w for w in said)
    assert ("path", "LWPOLYLINE", "outline", 1) in other.entities


def test_line_path_and_two_paths(tmp_path):
    one = save(tmp_path, lambda msp: msp.add_line((0, 0), (9, 1), dxfattribs={"layer": "PATH"}), name="one.dxf")
    np.testing.assert_array_equal(read(one)[0].path, [[0, 0], [9, 1]])

    def two(msp):
        msp.add_line((0, 0), (9, 1), dxfattribs={"layer": "PATH"})
        msp.add_line((0, 5), (9, 6), dxfattribs={"layer": "PATH"})

    with pytest.raises(InputError, match=r"two\.dxf: 2 paths on layer PATH"):
        read_drawing(save(tmp_path, two, name="two.dxf"))


def test_path_in_a_rotated_block(tmp_path):
    def build(msp):
        block = msp.doc.blocks.new("P")
        block.add_lwpolyline([(0, 0), (1, 0), (2, 0)])  # layer 0: takes the INSERT's layer
        msp.add_blockref("P", (5, 5), dxfattribs={"layer": "PATH", "rotation": 90})

    drawing, _ = read(save(tmp_path, build))
    np.testing.assert_allclose(drawing.path, [[5, 5], [5, 6], [5, 7]], atol=1e-12)


def test_units(tmp_path):
    def build(msp):
        msp.add_lwpolyline(SQUARE, close=True)
        msp.add_line((-1, -1), (11, 12), dxfattribs={"layer": "PATH"})

    inch = save(tmp_path, build, units=1, name="in.dxf")
    drawing, _ = read(inch)
    assert drawing.units == "in" and drawing.scale == 1.0
    mm, _ = read(inch, units="mm")
    assert mm.units == "mm" and mm.drawing_units == "in" and mm.scale == pytest.approx(25.4)
    assert mm.obstacles[0].area == pytest.approx(100 * 25.4**2)
    np.testing.assert_allclose(mm.path, [[-25.4, -25.4], [11 * 25.4, 12 * 25.4]])
    assert mm.chord_tolerance == pytest.approx(25.4 * drawing.chord_tolerance)
    bare = save(tmp_path, build, units=0, name="bare.dxf")
    taken, said = read(bare, units="mm")
    assert taken.units == "mm" and taken.scale == 1.0
    assert any("coordinates taken as mm unconverted" in w for w in said)
    with pytest.raises(InputError, match="unknown unit 'furlong'"):
        read_drawing(inch, units="furlong")


def broken_square(msp, gap):
    msp.add_line((0, 0), (10, 0))
    msp.add_line((10, 0), (10, 10))
    msp.add_line((10, 10), (0, 10))
    msp.add_line((0, 10), (0, gap))


def test_gap_tolerance(tmp_path):
    path = save(tmp_path, lambda msp: broken_square(msp, 0.05))
    drawing, said = read(path)
    assert drawing.obstacles == ()
    assert any("4 LINE skipped: bounds nothing" in w and "10 long, at (5, 0)" in w for w in said)
    assert any("NOT USED: 100% of the drawn length" in w for w in said)
    joined, said = read(path, gap_tolerance=0.1)
    (obstacle,) = joined.obstacles
    # the end (0, 0.05) is snapped onto (0, 0); the edge it moved is pushed out by the move, so the
    # obstacle still holds every drawn line and exceeds the square by at most gap x that edge
    assert 100.0 <= obstacle.area <= 100.0 + 0.05 * 10 + 1e-9
    drawn = shapely.MultiLineString([[(0, 0), (10, 0)], [(10, 0), (10, 10)], [(10, 10), (0, 10)], [(0, 10), (0, 0.05)]])
    assert shapely.Polygon(obstacle.outline).buffer(1e-9).covers(drawn)
    assert obstacle.source.startswith(f"{path}: LINE #") and obstacle.source.endswith(" + 3 more")
    assert not any("NOT USED" in w for w in said)
    with pytest.raises(InputError, match="chord tolerance must be > 0"):
        read_drawing(path, chord_tolerance=0)


def test_a_part_smaller_than_a_few_gap_tolerances_is_warned_of(tmp_path):
    """--gap-tolerance 20 beside a 10 x 10 part: the snapping merges the part's vertices (it was
    read "inside a hole", the plate 1,200 larger) without a word; now a warning names it."""

    def build(msp):
        msp.add_lwpolyline([(0, 0), (200, 0), (200, 100), (0, 100)], close=True)
        msp.add_lwpolyline([(250, 45), (260, 45), (260, 55), (250, 55)], close=True, dxfattribs={"layer": "PART"})

    path = save(tmp_path, build)
    _, said = read(path, gap_tolerance=20)
    (warning,) = [w for w in said if "across" in w]
    assert "LWPOLYLINE #" in warning and "on layer PART: 10 across, less than 4 x the gap tolerance 20" in warning
    _, said = read(path, gap_tolerance=1)
    assert not any("across" in w for w in said)


def test_lines_and_arcs_in_any_order_and_direction(tmp_path):
    def build(msp):  # a slot: two lines and two half circles, one line and one arc drawn backwards
        msp.add_line((0, 0), (10, 0))
        msp.add_line((10, 4), (0, 4))
        msp.add_arc((10, 2), 2, -90, 90)
        msp.add_arc((0, 2), 2, 90, 270)
        msp.add_line((0, 0), (10, 0))  # drawn twice

    drawing, said = read(save(tmp_path, build), chord_tolerance=1e-4)
    (obstacle,) = drawing.obstacles
    assert obstacle.area == pytest.approx(40 + math.pi * 4, rel=1e-4)
    assert ("0", "LINE", "outline", 3) in drawing.entities and not said  # the repeated line counts once


def test_holes_islands_and_unions(tmp_path):
    def build(msp):
        msp.add_lwpolyline([(0, 0), (20, 0), (20, 20), (0, 20)], close=True)
        msp.add_lwpolyline([(5, 5), (15, 5), (15, 15), (5, 15)], close=True)  # hole
        msp.add_circle((10, 10), 2)  # island in the hole
        msp.add_lwpolyline([(30, 0), (40, 0), (40, 10), (30, 10)], close=True)
        msp.add_lwpolyline([(35, 5), (45, 5), (45, 15), (35, 15)], close=True)  # overlaps the last
        msp.add_lwpolyline([(45, 5), (50, 5), (50, 15), (45, 15)], close=True, dxfattribs={"layer": "B"})  # touches

    path = save(tmp_path, build)
    drawing, _ = read(path, chord_tolerance=1e-3)
    assert len(drawing.obstacles) == 3
    holes = sorted(len(o.holes) for o in drawing.obstacles)
    assert holes == [0, 0, 1]
    expected = shapely.union_all(
        [
            shapely.Polygon([(0, 0), (20, 0), (20, 20), (0, 20)], [[(5, 5), (15, 5), (15, 15), (5, 15)]]),
            shapely.Point(10, 10).buffer(2, quad_segs=256),
            shapely.box(30, 0, 40, 10),
            shapely.box(35, 5, 45, 15),
            shapely.box(45, 5, 50, 15),
        ]
    )
    assert shape(drawing).area == pytest.approx(expected.area, rel=1e-5)
    assert sum(c.hole for c in drawing.contours) == 1
    apart, _ = read(path, chord_tolerance=1e-3, separate_layers=True)
    assert len(apart.obstacles) == 4  # layer B on its own


def test_blocks_nested_mirrored_and_minsert(tmp_path):
    def build(msp):
        inner = msp.doc.blocks.new("INNER")
        inner.add_lwpolyline([(0, 0), (2, 0), (2, 1), (0, 1)], close=True)  # layer 0: inherits
        outer = msp.doc.blocks.new("OUTER")
        outer.add_blockref("INNER", (0, 0), dxfattribs={"xscale": -1})  # mirrored
        outer.add_circle((5, 0), 1, dxfattribs={"layer": "KEEP"})
        msp.add_blockref("OUTER", (10, 10), dxfattribs={"layer": "L1", "rotation": 30})
        msp.add_blockref("INNER", (0, 20), dxfattribs={"layer": "L2"}).grid(size=(2, 3), spacing=(5, 5))

    drawing, _ = read(save(tmp_path, build), chord_tolerance=1e-4)
    layers = sorted(o.layer for o in drawing.obstacles)
    assert layers == ["KEEP", "L1"] + ["L2"] * 6
    rect = next(o for o in drawing.obstacles if o.layer == "L1")
    a = math.radians(30)
    corners = (
        np.array([[0, 0], [-2, 0], [-2, 1], [0, 1]])
        @ np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        + 10
    )
    assert shapely.Polygon(rect.outline).symmetric_difference(shapely.Polygon(corners)).area < 1e-9
    assert sum(o.area for o in drawing.obstacles if o.layer == "L2") == pytest.approx(12.0)


def test_a_rotated_block_inside_a_non_uniformly_scaled_one_is_sheared(tmp_path):
    """A rectangle and a circle in a block inserted rotated by 30 degrees and mirrored, inside a
    block inserted with scale (1, -2) and rotated by 10: the composed map shears them, which an
    INSERT cannot say; they are placed by the composed matrix (ezdxf's), the circle an ellipse."""

    def build(msp):
        inner = msp.doc.blocks.new("IN")
        inner.add_lwpolyline([(0, 0), (4, 0), (4, 3), (0, 3)], close=True)
        inner.add_circle((8, 1), 1)
        outer = msp.doc.blocks.new("OUT")
        outer.add_blockref("IN", (10, 0), dxfattribs={"xscale": -1, "rotation": 30})
        msp.add_blockref("OUT", (0, 0), dxfattribs={"yscale": -2, "rotation": 10, "layer": "PART"})

    path = save(tmp_path, build)
    doc = ezdxf.readfile(path)
    m = doc.blocks.get("OUT").query("INSERT")[0].matrix44() @ doc.modelspace().query("INSERT")[0].matrix44()
    t = np.linspace(0, 2 * math.pi, 20001)
    rings = [[(0, 0), (4, 0), (4, 3), (0, 3)], np.column_stack([8 + np.cos(t), 1 + np.sin(t)])]
    true = shapely.union_all([shapely.Polygon([tuple(m.transform((x, y, 0)))[:2] for x, y in r]) for r in rings])
    drawing, said = read(path, chord_tolerance=1e-4)
    assert not said and all(o.layer == "PART" for o in drawing.obstacles)
    assert true.difference(shape(drawing)).area < 1e-6 and shape(drawing).difference(true).area < 1e-2


def test_damaged_entities_refuse_only_where_they_are_read_and_a_self_reference_loses_itself(tmp_path):
    """A SPLINE whose knots do not fit (7 for 4 points of degree 3) on an obstacle layer refuses the
    drawing (--accept-damaged leaves it out); an undefined block on a layer that is not read is
    only skipped; a block that refers to itself loses that reference, not the blocks around it."""

    def spline(msp):
        msp.add_lwpolyline(SQUARE, close=True)
        bad = msp.add_spline(dxfattribs={"layer": "PART"})
        bad.control_points, bad.knots, bad.dxf.degree = (
            [(0, 20, 0), (5, 25, 0), (10, 20, 0), (15, 25, 0)],
            [0] * 4 + [1] * 3,
            3,
        )

    path = save(tmp_path, spline, name="spline.dxf")
    with pytest.raises(InputError, match=r"SPLINE #\w+ on layer PART: unreadable spline .*--accept-damaged"):
        read(path)
    drawing, said = read(path, accept_damaged=True)
    assert len(drawing.obstacles) == 1 and any("SPLINE skipped: unreadable spline" in w for w in said)

    def frame(msp):
        msp.add_lwpolyline(SQUARE, close=True, dxfattribs={"layer": "PLATE"})
        msp.doc.blocks.new("TITLE").add_line((0, 0), (1, 1))
        msp.add_blockref("TITLE", (50, 0), dxfattribs={"layer": "FRAME"})

    doc = ezdxf.readfile(save(tmp_path, frame, name="frame.dxf"))
    doc.blocks.delete_block("TITLE", safe=False)
    doc.saveas(tmp_path / "frame.dxf")
    drawing, _ = read(tmp_path / "frame.dxf", obstacle_layers=("PLATE",))
    assert len(drawing.obstacles) == 1 and any("block 'TITLE' cannot be expanded" in w for w in drawing.skipped)
    with pytest.raises(InputError, match="block 'TITLE' cannot be expanded"):
        read(tmp_path / "frame.dxf")  # FRAME read as an obstacle layer

    def nested(msp):
        a = msp.doc.blocks.new("A")
        a.add_lwpolyline([(0, 0), (4, 0), (4, 3), (0, 3)], close=True)
        a.add_blockref("B", (10, 0))
        b = msp.doc.blocks.new("B")
        b.add_circle((0, 0), 1)
        b.add_blockref("B", (5, 0))
        msp.add_blockref("A", (0, 0))

    drawing, said = read(save(tmp_path, nested, name="nested.dxf"))
    assert len(drawing.obstacles) == 2  # the rectangle, and B's circle once
    assert any("block 'A': block 'B' refers to itself or nests deeper than 32" in w for w in said)


def test_hatch_with_clockwise_and_shuffled_edges(tmp_path):
    def build(msp):
        hatch = msp.add_hatch()
        path = hatch.paths.add_edge_path()
        path.add_line((10, 0), (10, 10))
        path.add_arc((5, 10), 5, 0, 180, ccw=True)  # top half circle
        path.add_line((0, 0), (10, 0))
        path.add_line((0, 10), (0, 0))
        hole = hatch.paths.add_edge_path()
        hole.add_arc((5, 4), 2, 0, 360, ccw=False)  # clockwise full circle

    drawing, _ = read(save(tmp_path, build), chord_tolerance=1e-4)
    (obstacle,) = drawing.obstacles
    assert len(obstacle.holes) == 1
    assert obstacle.area == pytest.approx(100 + math.pi * 25 / 2 - math.pi * 4, rel=1e-4)


@pytest.mark.parametrize("style, area", [(0, 100 - 36 + 4), (1, 100 - 36 + 4), (2, 100)])
def test_hatch_styles_fill_at_least_what_they_show(tmp_path, style, area):
    """A hatch of a square with an island holding an island: styles normal and outer leave the
    first island unfilled (outer also the second, read as filled: more material, never less);
    style ignore fills the whole square."""

    def build(msp):
        hatch = msp.add_hatch(dxfattribs={"hatch_style": style})
        for ring in (SQUARE, [(2, 2), (8, 2), (8, 8), (2, 8)], [(4, 4), (6, 4), (6, 6), (4, 6)]):
            hatch.paths.add_polyline_path(ring, is_closed=True)

    drawing, _ = read(save(tmp_path, build))
    assert shape(drawing).area == pytest.approx(area)


def test_a_nearly_straight_bulge_keeps_the_default_tolerances(tmp_path):
    """A plate edge with bulge 7e-6 (an arc of radius ~7,000 km): the drawing's extent, and the
    default gap and chord tolerances that are shares of it, are those of the straight plate; they
    were once taken from the arc's whole circle, and a 10 x 10 part beside the plate vanished."""

    def build(bulge):
        def draw(msp):
            plate = [(0, 0, 0), (200, 0, 0), (200, 40, bulge), (200, 60, 0), (200, 100, 0), (0, 100, 0)]
            msp.add_lwpolyline(plate, format="xyb", close=True)
            msp.add_lwpolyline([(250, 45), (260, 45), (260, 55), (250, 55)], close=True)

        return draw

    straight, _ = read(save(tmp_path, build(0.0), name="straight.dxf"))
    bulged, _ = read(save(tmp_path, build(7e-6), name="bulged.dxf"))
    assert bulged.gap_tolerance == pytest.approx(straight.gap_tolerance, rel=1e-6)
    assert bulged.chord_tolerance == pytest.approx(straight.chord_tolerance, rel=1e-6)
    assert sorted(o.area for o in bulged.obstacles) == pytest.approx([100.0, 20000.0], rel=1e-6)


def test_solid_vertex_order_and_flat_3dface(tmp_path):
    def build(msp):
        msp.add_solid([(0, 0), (4, 0), (0, 3), (4, 3)])  # DXF order: a rectangle, not a bow tie
        msp.add_3dface([(10, 0, 2), (14, 0, 2), (14, 3, 2), (10, 3, 2)])
        msp.add_3dface([(20, 0, 0), (24, 0, 0), (24, 0, 3), (20, 0, 3)])  # vertical: skipped

    drawing, said = read(save(tmp_path, build))
    assert sorted(round(o.area, 9) for o in drawing.obstacles) == [12.0, 12.0]
    assert any("3DFACE skipped: not in the XY plane" in w for w in said)


def test_skipped_with_warnings(tmp_path):
    def build(msp):
        msp.add_circle((0, 0), 1)
        msp.add_xline((0, 0), (1, 1))
        msp.add_ray((0, 0), (1, 0))
        msp.add_circle((5, 0), 1, dxfattribs={"extrusion": (0, 1, 1)})
        msp.add_text("hello")
        msp.add_point((3, 3))

    drawing, said = read(save(tmp_path, build))
    assert len(drawing.obstacles) == 1
    text = "\n".join(said)
    assert "XLINE skipped: an infinite line" in text and "RAY skipped" in text
    assert "CIRCLE skipped: not in the XY plane" in text
    assert "TEXT" not in text and "POINT" not in text  # annotation is ignored quietly
    assert ("0", "TEXT", "annotation", 1) in drawing.entities


def test_binary_dxf(tmp_path):
    doc = ezdxf.new("R2010")
    doc.modelspace().add_circle((0, 0), 3)
    doc.modelspace().add_line((-5, 0), (5, 1), dxfattribs={"layer": "PATH"})
    doc.saveas(tmp_path / "bin.dxf", fmt="bin")
    assert (tmp_path / "bin.dxf").read_bytes().startswith(b"AutoCAD Binary DXF")
    drawing, said = read(tmp_path / "bin.dxf")
    assert len(drawing.obstacles) == 1 and drawing.path is not None and not said


def test_damaged_and_garbage_files(tmp_path):
    path = save(tmp_path, lambda msp: msp.add_circle((0, 0), 3))
    text = path.read_text()
    damaged = tmp_path / "damaged.dxf"
    damaged.write_text(text.replace("  0\nSECTION\n  2\nENTITIES", "  0\nENDSEC\n  0\nSECTION\n  2\nENTITIES", 1))
    drawing, said = read(damaged)
    assert len(drawing.obstacles) == 1
    assert any(w.startswith(f"{damaged}: damaged DXF") and "ezdxf.recover" in w and "fixes" in w for w in said)
    garbage = tmp_path / "garbage.dxf"
    garbage.write_bytes(b"\x00\x01 this is no drawing")
    with pytest.raises(InputError, match=r"garbage\.dxf: not a readable DXF file"):
        read_drawing(garbage)


def test_r12_polyline_with_bulges(tmp_path):
    def build(msp):
        msp.add_polyline2d(
            [(0, 0, 0, 0, 1.0), (4, 0, 0, 0, 0), (4, 4, 0, 0, 0), (0, 4, 0, 0, 0)], format="xyseb", close=True
        )

    drawing, _ = read(save(tmp_path, build, version="R12"), chord_tolerance=1e-5)
    (obstacle,) = drawing.obstacles
    assert obstacle.area == pytest.approx(16 + math.pi * 4 / 2, rel=1e-5)  # a half disc below the edge


def test_hatch_ellipse_and_spline_edges(tmp_path):
    def build(msp):
        hatch = msp.add_hatch()
        path = hatch.paths.add_edge_path()
        path.add_ellipse((0, 0), major_axis=(4, 0), ratio=0.5, start_angle=0, end_angle=180)  # top half
        path.add_spline(
            control_points=[(-4, 0), (-2, -3), (2, -3), (4, 0)], knot_values=[0, 0, 0, 0, 1, 1, 1, 1], degree=3
        )  # bottom

    path = save(tmp_path, build)
    drawing, _ = read(path, chord_tolerance=1e-4)
    (obstacle,) = drawing.obstacles
    from ezdxf.math import BSpline, ConstructionEllipse

    top = ConstructionEllipse(center=(0, 0), major_axis=(4, 0), ratio=0.5).vertices(np.linspace(0, np.pi, 2001))
    bottom = BSpline([(-4, 0), (-2, -3), (2, -3), (4, 0)], order=4).points(np.linspace(0, 1, 2001))
    true = np.array([(v.x, v.y) for v in list(top) + list(bottom)])
    reference = shapely.Polygon(true)
    ours = shapely.Polygon(obstacle.outline)
    assert ours.area == pytest.approx(reference.area, rel=1e-4)
    assert shapely.covers(ours.buffer(1e-9), shapely.points(true)).all()
