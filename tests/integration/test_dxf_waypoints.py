"""Waypoints drawn in the drawing (issue 17 point 4): POINTs on layer PATH_THROUGH become
``[curve] through``, in route order (by their nearest point's position along the drawn PATH, or
along the chord when the route is start -> end), in the path's units and coordinates (blocks
expanded, $INSUNITS converted); the synthesized curve passes them (checked with scipy's BSpline
from the DXF read back by ezdxf); other entities there are skipped with a warning; a ``[curve]
through`` in the settings wins over the drawn ones, with a warning."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import ezdxf
import numpy as np
import pytest
from ezdxf.render import forms
from scipy.interpolate import BSpline

from splinesynth.cli.main import main
from splinesynth.io.dxf.read import DrawingWarning, read_drawing
from splinesynth.io.readers import load_problem

SQUARE = [(4.0, -1.0), (6.0, -1.0), (6.0, 1.0), (4.0, 1.0)]
WAYPOINTS = [(3.0, 2.0), (7.0, -2.0)]  # in route order; drawn in reverse below
FAR = [(40.0, 40.0), (41.0, 40.0), (41.0, 41.0), (40.0, 41.0)]  # an obstacle out of the way
U_ROUTE = [(0.0, 0.0), (10.0, 0.0), (10.0, 5.0), (0.0, 5.0)]  # out and back: along it is not along the chord
U_POINTS = [(2.0, 4.5), (9.7, 0.4), (8.0, 1.0)]  # along the route: (8, 1) at 8, (9.7, 0.4) at 10.4, (2, 4.5) at 23


def drawing(path: Path, insunits: int, points=WAYPOINTS[::-1], route=((0.0, 0.0), (3.0, 0.5), (7.0, 0.5), (10.0, 0.0))):
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = insunits
    msp = doc.modelspace()
    msp.add_lwpolyline(SQUARE, close=True, dxfattribs={"layer": "OBST"})
    if route is not None:
        msp.add_lwpolyline(route, dxfattribs={"layer": "PATH"})
    for p in points:
        msp.add_point(p, dxfattribs={"layer": "PATH_THROUGH"})
    doc.saveas(path)
    return path


def loaded(path: Path, **kwargs):
    """load_problem's problem and the warnings said on the way."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem = load_problem(path, **kwargs)
    return problem, [str(w.message) for w in caught]


def spline_distances(dxf: Path, points) -> np.ndarray:
    """Each point's distance from the result's SPLINE, read back by ezdxf and evaluated by scipy."""
    spline = ezdxf.readfile(dxf).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')[0]
    knots = np.asarray(spline.knots, dtype=float)
    control = np.asarray(spline.control_points, dtype=float)[:, :2]
    curve = BSpline(knots, control, spline.dxf.degree)(np.linspace(knots[0], knots[-1], 200_001))
    return np.array([np.linalg.norm(curve - np.asarray(p), axis=1).min() for p in points])


# --- reading ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("insunits,units,scale", [(4, None, 1.0), (1, None, 1.0), (1, "mm", 25.4), (4, "in", 1 / 25.4)])
def test_points_become_waypoints_in_route_order_and_in_the_paths_units(tmp_path, insunits, units, scale):
    source = drawing(tmp_path / "d.dxf", insunits)
    options = {} if units is None else {"units": units}
    problem, said = loaded(source, import_options=options)
    assert problem.through is not None and problem.through.shape == (2, 2)
    assert np.allclose(problem.through, np.array(WAYPOINTS) * scale, rtol=1e-9, atol=0)
    start, end = problem.initial_curve.control_points[[0, -1]]
    assert np.allclose([start, end], np.array([[0, 0], [10, 0]]) * scale)  # the path, converted alike
    assert problem.units == (units or {1: "in", 4: "mm"}[insunits])
    assert len(problem.initial_curve.control_points) == 4 + 2 * 2  # the drawn path's 4 + 2 per waypoint
    assert not any("waypoint" in s or "PATH_THROUGH" in s for s in said), said


def test_the_order_follows_the_drawn_route_not_the_chord(tmp_path):
    source = drawing(tmp_path / "u.dxf", 4, points=U_POINTS, route=U_ROUTE)
    problem, _ = loaded(source)
    assert np.array_equal(problem.through, [[8.0, 1.0], [9.7, 0.4], [2.0, 4.5]])


def test_without_a_drawn_path_the_order_follows_the_chord_start_to_end(tmp_path):
    source = drawing(tmp_path / "c.dxf", 4, points=U_POINTS, route=None)
    problem, _ = loaded(source, assignments=["curve.start=[0, 0]", "curve.end=[0, 5]"])
    assert np.array_equal(problem.through, [[9.7, 0.4], [8.0, 1.0], [2.0, 4.5]])  # by y, the chord's direction


def test_points_in_blocks_are_transformed_and_a_point_drawn_twice_counts_once(tmp_path):
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    msp.add_lwpolyline(SQUARE, close=True, dxfattribs={"layer": "OBST"})
    msp.add_line((0, 0), (10, 0), dxfattribs={"layer": "PATH"})
    block = doc.blocks.new("MARK")
    block.add_point((1.0, 0.5), dxfattribs={"layer": "0"})  # takes the INSERT's layer
    msp.add_blockref("MARK", (3.0, 1.0), dxfattribs={"layer": "path_through", "xscale": 2, "yscale": 2})
    msp.add_point((7.0, -2.0), dxfattribs={"layer": "PATH_THROUGH"})
    msp.add_point((7.0, -2.0), dxfattribs={"layer": "PATH_THROUGH"})
    doc.saveas(tmp_path / "b.dxf")
    drawing_read = read_drawing(tmp_path / "b.dxf")
    assert drawing_read.through is not None and drawing_read.through_source.startswith("2 POINTs on layer ")
    assert sorted(map(tuple, drawing_read.through.tolist())) == [(5.0, 2.0), (7.0, -2.0)]  # (3, 1) + 2 x (1, 0.5)
    assert not any("OBST" not in o.layer for o in drawing_read.obstacles)  # PATH_THROUGH holds no obstacle


def test_points_around_solids_keep_their_z(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    box = forms.cube(center=True)
    mesh = msp.add_mesh(dxfattribs={"layer": "OBSTACLES"})
    with mesh.edit_data() as data:
        data.vertices, data.faces = [tuple(v) for v in box.vertices], [tuple(f) for f in box.faces]
    msp.add_polyline3d([(-3.0, 0.0, 0.0), (3.0, 0.0, 0.0)], dxfattribs={"layer": "PATH"})
    msp.add_point((1.0, 0.2, 2.0), dxfattribs={"layer": "PATH_THROUGH"})
    msp.add_point((-1.0, 0.1, 1.5), dxfattribs={"layer": "PATH_THROUGH"})
    doc.saveas(tmp_path / "s.dxf")
    problem, _ = loaded(tmp_path / "s.dxf")
    assert np.array_equal(problem.through, [[-1.0, 0.1, 1.5], [1.0, 0.2, 2.0]])


@pytest.mark.parametrize("kind", ["CIRCLE", "LINE", "LWPOLYLINE"])
def test_other_entities_on_the_waypoint_layer_are_skipped_with_a_warning(tmp_path, kind):
    source = drawing(tmp_path / "d.dxf", 4)
    doc = ezdxf.readfile(source)
    msp, attribs = doc.modelspace(), {"layer": "PATH_THROUGH"}
    {
        "CIRCLE": lambda: msp.add_circle((5, 3), 0.2, dxfattribs=attribs),
        "LINE": lambda: msp.add_line((1, 3), (2, 3), dxfattribs=attribs),
        "LWPOLYLINE": lambda: msp.add_lwpolyline([(1, 3), (2, 3), (2, 4)], close=True, dxfattribs=attribs),
    }[kind]()
    msp.add_text("W1", dxfattribs=attribs)  # a label beside a waypoint: annotation, no word
    doc.saveas(source)
    with pytest.warns(DrawingWarning) as caught:
        read = read_drawing(source)
    said = [str(w.message) for w in caught if "PATH_THROUGH" in str(w.message)]
    assert said == [
        f"{source}: layer PATH_THROUGH: {kind} skipped: on the waypoint layer but not a POINT (only POINTs are waypoints)"
    ]
    assert len(read.obstacles) == 1 and read.through is not None and len(read.through) == 2


def test_a_drawn_waypoint_inside_an_obstacle_is_refused_in_one_line(tmp_path, capsys):
    source = drawing(tmp_path / "d.dxf", 4, points=[(3.0, 2.0), (5.0, 0.0)])
    out = tmp_path / "out" / "c.dxf"
    assert main(["synth", str(source), "-o", str(out), "--no-rrd"]) == 2
    errors = [x for x in capsys.readouterr().err.splitlines() if x.startswith("splinesynth: error:")]
    assert len(errors) == 1 and str(source) in errors[0] and "waypoint 2 (5, 0) lies inside" in errors[0], errors
    assert "on layer PATH_THROUGH (in route order): waypoint 2" in errors[0] and "[curve] through" not in errors[0]
    assert not out.exists()


# --- settings and drawing ---------------------------------------------------------------------------


@pytest.mark.parametrize("given,expected", [("[[3, 2.5]]", [[3.0, 2.5]]), ("[]", None)])
def test_through_in_the_settings_wins_over_the_drawn_points_with_a_warning(tmp_path, given, expected):
    source = drawing(tmp_path / "d.dxf", 4)
    problem, said = loaded(source, assignments=[f"curve.through={given}"])
    assert (problem.through is None) if expected is None else np.array_equal(problem.through, expected)
    assert said == [
        f"{source}: [curve] through is set and wins: the drawn waypoints (2 POINTs on layer PATH_THROUGH) "
        "are ignored; remove [curve] through to use them"
    ]


def test_a_sidecar_through_wins_too(tmp_path):
    source = drawing(tmp_path / "d.dxf", 4)
    (tmp_path / "d.toml").write_text("[curve]\nthrough = [[7, -2.5]]\n")
    problem, said = loaded(source)
    assert np.array_equal(problem.through, [[7.0, -2.5]]) and len(said) == 1 and "PATH_THROUGH" in said[0]


# --- the synthesis ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_passes_the_drawn_waypoints_and_the_json_lists_them(tmp_path, capsys):
    source = drawing(tmp_path / "d.dxf", 1)  # inches, read in mm
    out = tmp_path / "c.dxf"
    argv = ["synth", str(source), "-o", str(out), "--json", "--units", "mm", "--no-rrd", "--set", "anneal.restarts=2"]
    assert main(argv) == 0
    record = json.loads(capsys.readouterr().out)
    expected = (np.array(WAYPOINTS) * 25.4).tolist()
    assert record["feasible"] and np.allclose([hit["point"] for hit in record["through"]], expected, rtol=1e-12)
    tolerance = record["through_tolerance"]
    assert tolerance == pytest.approx(0.001 * 254)  # 0.1 % of the chord, 10 in = 254 mm
    independent = spline_distances(out, WAYPOINTS) * 25.4  # the copy of the drawing keeps its inches
    assert np.all(independent <= tolerance), independent
    assert [hit["distance"] for hit in record["through"]] == pytest.approx(independent, abs=1e-5)
    assert record["through"][0]["u"] < record["through"][1]["u"]
