"""Reading what a drawing shows (issue 15), on drawings made here with ezdxf: an outline with a
hatch on the same boundary, a part drawn as LINEs meeting at T-junctions, a keyhole slot, a
self-crossing outline, a wide polyline, a file written with decimal commas, a keep-in panel with
cut-outs. For each, ``splinesynth synth`` routes a path drawn straight through the material, and
the written curve is checked against the true material built here with shapely: it keeps the
tolerance t everywhere (dense samples of the SPLINE in the output DXF), or the run says it is
infeasible. Also: the path drawn as a chain of LINE / ARC pieces or a SPLINE, the damaged-file
rule, what the messages say when something is missing, and that ``inspect`` and ``synth`` read
the same obstacles."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely

import splinesynth as ss
from splinesynth.cli.main import main
from splinesynth.errors import InputError
from splinesynth.io.dxf.document import is_float_code
from splinesynth.io.dxf.read import DrawingWarning, read_drawing

T = 0.5  # the clearance asked for in the routing tests
RUN = ["--no-rrd", "--set", f"cost.tolerance={T}"]


def save(path: Path, build, version: str = "R2010") -> Path:
    doc = ezdxf.new(version)
    build(doc.modelspace())
    doc.saveas(path)
    return path


def read(path: Path, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        drawing = read_drawing(path, **options)
    return drawing, [str(w.message) for w in caught if issubclass(w.category, DrawingWarning)]


def route(a, b):
    """A straight PATH from a to b."""

    def draw(msp):
        msp.add_lwpolyline([a, b], dxfattribs={"layer": "PATH"})

    return draw


def disc(center, radius: float) -> shapely.Geometry:
    return shapely.Point(center).buffer(radius, quad_segs=1024)


def curve_points(out: Path) -> np.ndarray:
    """Dense points (4001, 2) of the SPLINE the run wrote, evaluated by ezdxf."""
    (spline,) = ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')
    tool = spline.construction_tool()
    return np.array([(v.x, v.y) for v in tool.points(np.linspace(0, tool.max_t, 4001))])


def synth(tmp_path: Path, source: Path, capsys, *extra: str) -> tuple[int, np.ndarray | None, str]:
    """Exit status, the curve written (when feasible) and what the run printed."""
    out = tmp_path / f"{source.stem}-out.dxf"
    code = main(["synth", str(source), "-o", str(out), *RUN, *extra])
    text = capsys.readouterr()
    return code, (curve_points(out) if code == 0 else None), text.out + text.err


def assert_keeps_clear(code: int, curve, said: str, material: shapely.Geometry) -> None:
    """Feasible (exit 0): every sample of the curve is at least T from the true material (dense
    shapely distances); otherwise the run must say it is infeasible (exit 3)."""
    if code == 3:
        assert "infeasible" in said
        return
    assert code == 0, said
    assert "feasible" in said and "certified" in said
    gap = shapely.distance(material, shapely.points(curve))
    assert gap.min() >= T * (1 - 1e-6), f"the curve comes within {gap.min():.4g} of the material"


# --- fixtures -------------------------------------------------------------------------------------


def outline_and_hatch(msp):
    """A square outline with a solid HATCH on the same boundary: one filled part, not a hole."""
    square = [(0, 0), (10, 0), (10, 10), (0, 10)]
    msp.add_lwpolyline(square, close=True, dxfattribs={"layer": "PART"})
    msp.add_hatch(dxfattribs={"layer": "PART"}).paths.add_polyline_path(square, is_closed=True)


def t_part(msp):
    """A flange (closed polyline) and a stem of three LINEs whose sides end on the flange's lower
    edge (T-junctions)."""
    msp.add_lwpolyline([(0, 8), (10, 8), (10, 10), (0, 10)], close=True, dxfattribs={"layer": "BODY"})
    for a, b in [((4, 8), (4, 0)), ((6, 0), (6, 8)), ((6, 0), (4, 0))]:
        msp.add_line(a, b, dxfattribs={"layer": "BODY"})


T_PART = shapely.union_all([shapely.box(0, 8, 10, 10), shapely.box(4, 0, 6, 8)])


def keyhole(msp):
    """A circle and a slot drawn over it: the keyhole is their union."""
    msp.add_circle((0, 0), 3)
    msp.add_lwpolyline([(0, -1), (8, -1), (8, 1), (0, 1)], close=True)


KEYHOLE = shapely.union_all([disc((0, 0), 3), shapely.box(0, -1, 8, 1)])
STAR = [
    (5 * math.cos(math.pi / 2 + 4 * math.pi * k / 5), 5 * math.sin(math.pi / 2 + 4 * math.pi * k / 5)) for k in range(5)
]
STAR_FACES = shapely.get_parts(shapely.polygonize(shapely.get_parts(shapely.node(shapely.LinearRing(STAR)))))
STAR_MATERIAL = shapely.union_all(STAR_FACES)  # every face the ring encloses: the five points and the pentagon


def star(msp):
    """A pentagram drawn as one closed polyline through its five points (it crosses itself)."""
    msp.add_lwpolyline(STAR, close=True)


def wide_trace(msp):
    """A polyline drawn 1.5 wide: its band is material, as CAD programs show it."""
    msp.add_lwpolyline([(0, -6), (0, 6)], dxfattribs={"const_width": 1.5})


def keep_in_panel(msp):
    """An L-shaped panel on layer PANEL with a round cut-out, and a part standing on it."""
    msp.add_lwpolyline(PANEL, close=True, dxfattribs={"layer": "PANEL"})
    msp.add_circle((5, 20), 1.5, dxfattribs={"layer": "PANEL"})
    msp.add_lwpolyline([(3, 4), (7, 4), (7, 6), (3, 6)], close=True, dxfattribs={"layer": "PARTS"})


PANEL = [(0, 0), (30, 0), (30, 10), (10, 10), (10, 30), (0, 30)]


def with_decimal_commas(source: Path, target: Path) -> Path:
    """The drawing as a CAD program in a decimal-comma locale writes it: 2.5 -> 2,5 in every
    floating-point value."""
    lines = source.read_text().split("\n")
    for k in range(1, len(lines), 2):
        try:
            code = int(lines[k - 1])
        except ValueError:
            continue
        if is_float_code(code) and re.fullmatch(r"\s*-?\d+\.\d+\s*", lines[k]):
            lines[k] = lines[k].replace(".", ",")
    target.write_text("\n".join(lines))
    return target


# --- what is read -----------------------------------------------------------------------------------


def test_a_hatch_on_the_outline_is_one_filled_part(tmp_path):
    drawing, said = read(save(tmp_path / "h.dxf", outline_and_hatch))
    (obstacle,) = drawing.obstacles
    assert obstacle.holes == () and obstacle.area == pytest.approx(100.0) and not said
    assert ("PART", "HATCH", "fill", 1) in drawing.entities and ("PART", "LWPOLYLINE", "outline", 1) in drawing.entities


def test_a_t_junction_part_is_one_region(tmp_path):
    drawing, said = read(save(tmp_path / "t.dxf", t_part))
    (obstacle,) = drawing.obstacles
    assert shapely.Polygon(obstacle.outline).symmetric_difference(T_PART).area < 1e-12
    assert ("BODY", "LINE", "outline", 3) in drawing.entities and not said


def test_a_star_that_crosses_itself_is_the_union_of_its_faces(tmp_path):
    drawing, said = read(save(tmp_path / "s.dxf", star))
    ours = shapely.union_all([shapely.Polygon(o.outline, o.holes) for o in drawing.obstacles])
    assert ours.symmetric_difference(STAR_MATERIAL).area < 1e-9 and len(STAR_FACES) == 6
    (warning,) = said
    assert "LWPOLYLINE #" in warning and "crosses itself at (" in warning and "(and 4 more places)" in warning


def test_a_wide_polyline_is_its_band(tmp_path):
    drawing, _ = read(save(tmp_path / "w.dxf", wide_trace))
    (obstacle,) = drawing.obstacles
    assert shapely.Polygon(obstacle.outline).symmetric_difference(shapely.box(-0.75, -6, 0.75, 6)).area < 1e-9


def test_the_keep_in_is_the_outside_of_its_outline(tmp_path):
    drawing, said = read(save(tmp_path / "k.dxf", keep_in_panel), keep_in_layer="panel")
    frame, cut, part = sorted(drawing.obstacles, key=lambda o: (o.layer, -o.area))
    assert frame.source.endswith(": keep-in PANEL") and frame.layer == "PANEL"
    assert shapely.Polygon(frame.holes[0]).symmetric_difference(shapely.Polygon(PANEL)).area < 1e-9
    assert shapely.Polygon(frame.outline).contains(shapely.Polygon(PANEL).buffer(10))  # well outside
    assert "cut-out CIRCLE #" in cut.source and shapely.Polygon(cut.outline).contains(disc((5, 20), 1.5))
    assert part.layer == "PARTS" and not said
    with pytest.raises(InputError, match=r"nothing drawn on the keep-in layer HOUSING; the drawing's layers"):
        read_drawing(tmp_path / "k.dxf", keep_in_layer="HOUSING")
    with pytest.raises(InputError, match=r"the keep-in layer PARTS encloses no region"):
        read_drawing(save(tmp_path / "open.dxf", lambda m: m.add_line((0, 0), (5, 5), dxfattribs={"layer": "PARTS"})),
                     keep_in_layer="PARTS")  # fmt: skip


def test_decimal_commas_are_read_as_the_author_wrote_them(tmp_path):
    plain = save(tmp_path / "plain.dxf", lambda m: m.add_lwpolyline([(-6.63671875, 0.25), (-4.13671875, 0.25), (-4.13671875, 2.75), (-6.63671875, 2.75)], close=True))  # fmt: skip
    comma = with_decimal_commas(plain, tmp_path / "comma.dxf")
    assert "-6,63671875" in comma.read_text()
    drawing, said = read(comma)
    (obstacle,) = drawing.obstacles
    assert obstacle.area == pytest.approx(2.5 * 2.5) and obstacle.bounds[0, 0] == -6.63671875
    assert any("numbers written with a decimal comma (first" in w and "on line" in w for w in said)
    assert not any("recover" in w for w in said)


def test_a_recovery_that_loses_numbers_is_refused_unless_accepted(tmp_path, capsys):
    plain = save(tmp_path / "plain.dxf", lambda m: m.add_lwpolyline([(0, 0), (2.5, 0), (2.5, 2.5)], close=True))
    text = plain.read_text().split("\n")
    k = next(k for k in range(1, len(text), 2) if text[k - 1].strip() == "10" and text[k].strip() == "2.5")
    text[k] = "2.5x"  # damage after the digits: ezdxf.recover reads 2.5 of it and reports the error
    damaged = tmp_path / "damaged.dxf"
    damaged.write_text("\n".join(text))
    with pytest.raises(InputError, match=r"damaged\.dxf: damaged DXF .*could not read \d+ numbers.*--accept-damaged"):
        read_drawing(damaged)
    drawing, said = read(damaged, accept_damaged=True)
    assert len(drawing.obstacles) == 1 and any("accepted with --accept-damaged" in w for w in said)
    assert main(["inspect", str(damaged)]) == 2 and "--accept-damaged" in capsys.readouterr().err
    assert main(["inspect", str(damaged), "--accept-damaged"]) == 0


def test_a_path_drawn_as_a_chain_of_lines_and_arcs_in_any_order(tmp_path):
    def build(msp):
        msp.add_circle((5, 0), 1)
        msp.add_line((4, 3), (8, 3), dxfattribs={"layer": "PATH"})  # the middle piece, drawn first
        msp.add_line((0, 0), (0, 3), dxfattribs={"layer": "PATH"})  # then the start
        msp.add_arc((0, 3), 4, 0, 90, dxfattribs={"layer": "PATH"})  # not connected: (4, 3) .. (0, 7)
        msp.add_line((12, 0), (8, 3), dxfattribs={"layer": "PATH"})  # the end, drawn backwards

    with pytest.raises(InputError, match=r"4 paths on layer PATH .*three or more ends meet|not one chain"):
        read_drawing(save(tmp_path / "branch.dxf", build))

    def chain(msp):
        msp.add_circle((5, 0), 1)
        msp.add_line((4, 3), (8, 3), dxfattribs={"layer": "PATH"})
        msp.add_arc((0, 3), 4, 0, 90, dxfattribs={"layer": "PATH"})  # (4, 3) -> (0, 7), counter-clockwise
        msp.add_line((12, 0), (8, 3), dxfattribs={"layer": "PATH"})

    drawing, _ = read(save(tmp_path / "chain.dxf", chain))
    path = drawing.path
    # the chain runs the way its first-drawn piece runs: (4, 3) -> (8, 3), so from the arc's far end
    np.testing.assert_allclose(path[0], (0, 7), atol=1e-12)
    np.testing.assert_allclose(path[-1], (12, 0), atol=1e-12)
    assert len(path) == 3 + 2  # the quarter arc in 45-degree steps, then the two lines' far ends
    np.testing.assert_allclose(np.hypot(path[:3, 0], path[:3, 1] - 3), 4)
    assert drawing.path_source.startswith("LINE #") and " + 2 more on layer PATH" in drawing.path_source

    def apart(msp):
        msp.add_line((0, 0), (1, 0), dxfattribs={"layer": "PATH"})
        msp.add_line((2, 0), (3, 0), dxfattribs={"layer": "PATH"})

    with pytest.raises(InputError, match=r"2 paths on layer PATH .*do not meet within the gap tolerance"):
        read_drawing(save(tmp_path / "apart.dxf", apart))


def test_a_spline_path(tmp_path):
    def build(msp):
        msp.add_circle((5, 0), 1)
        msp.add_spline([(0, 0), (3, 4), (7, -4), (10, 0)], dxfattribs={"layer": "PATH"})

    drawing, _ = read(save(tmp_path / "spline.dxf", build))
    tool = ezdxf.readfile(tmp_path / "spline.dxf").modelspace().query("SPLINE")[0].construction_tool()
    assert len(drawing.path) >= 4
    np.testing.assert_allclose(drawing.path[[0, -1]], [(0, 0), (10, 0)], atol=1e-9)
    on_curve = np.array([(v.x, v.y) for v in tool.points(np.linspace(0, tool.max_t, 20001))])
    assert shapely.distance(shapely.LineString(on_curve), shapely.points(drawing.path)).max() < 1e-3


def test_messages_say_what_the_drawing_has(tmp_path, capsys):
    def build(msp):
        msp.add_lwpolyline([(0, 0), (4, 0), (4, 4), (0, 4)], close=True, dxfattribs={"layer": "PLATE"})
        msp.add_lwpolyline([(-5, 2), (9, 2.5)], dxfattribs={"layer": "ROUTE"})

    source = save(tmp_path / "m.dxf", build)
    assert main(["synth", str(source), "-o", str(tmp_path / "o.dxf"), "--no-rrd", "--obstacle-layers", "PLATE"]) == 2
    err = capsys.readouterr().err
    assert "no path found" in err and "the drawing's layers (entities): PLATE (1), ROUTE (1)" in err
    assert "1 on ROUTE (e.g. LWPOLYLINE #" in err and "try --path-layer ROUTE" in err
    code = main(["synth", str(source), "-o", str(tmp_path / "o.dxf"), "--no-rrd", "--path-layer", "ROUTE",
                 "--obstacle-layers", "PLATES"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "--obstacle-layers pattern 'PLATES' matches no layer; the drawing's layers" in err
    assert "no obstacles found" in err and "to read them all: --obstacle-layers 'PLATE'" in err


def test_the_sidecar_names_the_keep_in(tmp_path):
    source = save(tmp_path / "k.dxf", lambda m: (keep_in_panel(m), route((5, 27), (27, 5))(m)))
    source.with_suffix(".toml").write_text('[import]\nkeep_in = "PANEL"\n')
    problem = ss.load_problem(source)
    assert any(o.source.endswith("keep-in PANEL") for o in problem.obstacles)
    source.with_suffix(".toml").write_text("[import]\nkeep_in = 3\n")
    with pytest.raises(InputError, match=r"\[import\] keep_in must be a layer name, got 3"):
        ss.load_problem(source)


@pytest.mark.parametrize(
    "build, options",
    [(t_part, ()), (keep_in_panel, ("--keep-in-layer", "PANEL")), (outline_and_hatch, ())],
    ids=["t-part", "keep-in", "hatch"],
)
def test_inspect_and_synth_read_the_same_obstacles(tmp_path, capsys, build, options):
    source = save(tmp_path / "d.dxf", lambda m: (build(m), route((-3, 4), (13, 4))(m)))
    assert main(["inspect", str(source), *options]) == 0
    report = capsys.readouterr().out
    keep = dict(zip(options[::2], options[1::2])).get("--keep-in-layer")
    problem = ss.load_problem(source, import_options={"keep_in_layer": keep} if keep else {})
    assert f"obstacles (after the union): {len(problem.obstacles)}\n" in report
    table = report.split("convex pieces  area")[1]
    rows = re.findall(r"^  (\S+) +(\d+) +(\d+) +(\d+)  (\S+)$", table, flags=re.MULTILINE)
    by_layer = {layer: [float(x) for x in numbers] for layer, *numbers in rows}  # obstacles holes pieces area
    for layer, (count, holes, pieces, area) in by_layer.items():
        mine = [o for o in problem.obstacles if o.layer == layer]
        assert (count, holes, pieces) == (len(mine), sum(len(o.holes) for o in mine), sum(len(o.pieces) for o in mine))
        assert area == pytest.approx(sum(o.area for o in mine), rel=1e-5)
    assert sum(v[0] for v in by_layer.values()) == len(problem.obstacles)


# --- routes through the material -------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    "build, material, a, b",
    [
        (outline_and_hatch, shapely.box(0, 0, 10, 10), (-4, 5), (14, 5.5)),
        (t_part, T_PART, (-3, 4), (13, 4.5)),
        (keyhole, KEYHOLE, (4, -6), (4.5, 6)),
        (star, STAR_MATERIAL, (-9, 0.5), (9, 0)),
        (wide_trace, shapely.box(-0.75, -6, 0.75, 6), (-5, 0), (5, 0.5)),
    ],
    ids=["outline+hatch", "t-junctions", "keyhole", "self-crossing", "wide-polyline"],
)  # fmt: skip
def test_a_route_through_the_material_goes_around_it(tmp_path, capsys, build, material, a, b):
    source = save(tmp_path / "part.dxf", lambda m: (build(m), route(a, b)(m)))
    code, curve, said = synth(tmp_path, source, capsys)
    assert_keeps_clear(code, curve, said, material)
    assert code == 0  # all of these have room to go around


@pytest.mark.slow
def test_a_route_in_a_decimal_comma_drawing_keeps_clear_of_the_true_part(tmp_path, capsys):
    square = [(-6.63671875, 0.25), (-4.13671875, 0.25), (-4.13671875, 2.75), (-6.63671875, 2.75)]
    plain = save(tmp_path / "plain.dxf", lambda m: (m.add_lwpolyline(square, close=True), route((-9.5, 1.5), (0.5, 1.75))(m)))  # fmt: skip
    source = with_decimal_commas(plain, tmp_path / "comma.dxf")
    code, curve, said = synth(tmp_path, source, capsys, "--set", "cost.tolerance=0.3")
    assert code == 0 and "decimal comma" in said
    assert shapely.distance(shapely.Polygon(square), shapely.points(curve)).min() >= 0.3 * (1 - 1e-6)


@pytest.mark.slow
def test_a_route_stays_inside_the_keep_in_and_clear_of_its_cut_outs(tmp_path, capsys):
    source = save(tmp_path / "panel.dxf", lambda m: (keep_in_panel(m), route((5, 27), (27, 5))(m)))
    code, curve, said = synth(tmp_path, source, capsys, "--keep-in-layer", "PANEL")
    panel = shapely.Polygon(PANEL)
    outside = shapely.box(-100, -100, 100, 100).difference(panel)
    material = shapely.union_all([outside, disc((5, 20), 1.5), shapely.box(3, 4, 7, 6)])
    assert_keeps_clear(code, curve, said, material)
    assert code == 0
    assert shapely.contains_xy(panel, curve[:, 0], curve[:, 1]).all()
    # the straight line between the ends leaves the panel: the curve had to bend round the corner
    assert not panel.contains(shapely.LineString([(5, 27), (27, 5)]))


def round_housing(msp):
    """A round housing drawn with wall thickness on layer HOUSING (outer skin r = 12, inner wall
    r = 10) and a block standing in it; the way across leads between the block and the wall."""
    msp.add_circle((0, 0), 12, dxfattribs={"layer": "HOUSING"})
    msp.add_circle((0, 0), 10, dxfattribs={"layer": "HOUSING"})
    msp.add_lwpolyline([(-3, -9), (3, -9), (3, 8.4), (-3, 8.4)], close=True, dxfattribs={"layer": "PARTS"})


ROUND_HOUSING = shapely.union_all(
    [shapely.box(-100, -100, 100, 100).difference(disc((0, 0), 10)), shapely.box(-3, -9, 3, 8.4)]
)


def test_a_keep_in_drawn_with_wall_thickness_is_its_inner_outline(tmp_path):
    source = save(tmp_path / "h.dxf", lambda m: (round_housing(m), route((-8, 0), (8, 0))(m)))
    drawing, said = read(source, keep_in_layer="HOUSING")
    assert "drawn with wall thickness" in drawing.keep_in
    assert any("draws a wall" in s for s in said)
    (frame,) = [o for o in drawing.obstacles if o.layer == "HOUSING"]
    (hole,) = [shapely.Polygon(h) for h in frame.holes]  # the inner wall, pushed inward where it bends
    assert disc((0, 0), 10 + 1e-5).contains(hole) and hole.area > 0.999 * math.pi * 10**2
    # starting in the space between the outlines, that space is the keep-in (even-odd, as before)
    drawing, said = read(save(tmp_path / "r.dxf", lambda m: (round_housing(m), route((-11, 0), (11, 0))(m))),
                         keep_in_layer="HOUSING")  # fmt: skip
    assert "wall thickness" not in drawing.keep_in and not any("draws a wall" in s for s in said)
    assert sum(o.layer == "HOUSING" for o in drawing.obstacles) == 2  # the frame and the inner disc


@pytest.mark.slow
@pytest.mark.parametrize("given", ["drawn", "flags"])
def test_a_route_inside_a_housing_drawn_with_wall_thickness_keeps_clear_of_its_curved_wall(tmp_path, capsys, given):
    drawn = route((-8, 0), (8, 0)) if given == "drawn" else (lambda m: None)
    source = save(tmp_path / "housing.dxf", lambda m: (round_housing(m), drawn(m)))
    flags = () if given == "drawn" else ("--start=-8,0", "--end=8,0")
    code, curve, said = synth(tmp_path, source, capsys, "--keep-in-layer", "HOUSING", *flags)
    assert code == 0, said
    assert_keeps_clear(code, curve, said, ROUND_HOUSING)
    assert curve[:, 1].max() > 8.4  # over the block, beside the curved wall


def test_a_huge_circle_is_flattened_finely_enough_for_the_tolerance(tmp_path):
    # R = 1000 and 1e-4 of the drawing's diagonal flattened it 0.28 outward: the ends, 1.75 from the
    # circle, "lay 1.51 from obstacle 1" at t = 1.6, infeasible, where the straight chord keeps 1.70
    source = save(tmp_path / "big.dxf", lambda m: (m.add_circle((10, -999.5), 1000), route((0, 2.2), (20, 2.2))(m)))
    problem = ss.load_problem(source, cost={"tolerance": 1.6})
    outline = shapely.Polygon(problem.obstacles[0].outline)
    assert outline.distance(shapely.Point(20, 2.2)) >= 1.7499 - 0.032  # flattened within t / 50
    result = ss.synthesize(problem, seed=1)
    assert result.feasible and result.curve.length() == pytest.approx(20.0, abs=1e-6)


def test_ends_given_far_outside_the_keep_in_still_meet_its_frame(tmp_path, capsys):
    # the frame was laid round the drawing only: ends 100 away, outside it, gave a curve certified
    # clear at 89 that never entered the panel
    source = save(tmp_path / "panel.dxf", keep_in_panel)
    code, _, said = synth(tmp_path, source, capsys, "--keep-in-layer", "PANEL", "--start=-100,5", "--end=-100,40")
    assert code == 3 and "lies inside keep-in PANEL" in said


@pytest.mark.slow
def test_a_keep_in_too_narrow_for_the_tolerance_is_infeasible(tmp_path, capsys):
    def build(msp):
        msp.add_lwpolyline([(0, 0), (20, 0), (20, 0.8), (0, 0.8)], close=True, dxfattribs={"layer": "SLOT"})
        msp.add_lwpolyline([(1, 0.4), (19, 0.4)], dxfattribs={"layer": "PATH"})

    code, curve, said = synth(tmp_path, save(tmp_path / "slot.dxf", build), capsys, "--keep-in-layer", "SLOT")
    assert code == 3 and "infeasible" in said  # 0.4 from either wall: no curve keeps 0.5
