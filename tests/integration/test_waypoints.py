"""Waypoints (``[curve] through``, issue 17 point 4): the curve passes each within the tolerance, in
order, certified on the continuous curve and checked here independently (scipy's BSpline from the
result's knots and control points, dense distances in numpy; shapely for the clearance); given by
``--set`` or a sidecar TOML; bad waypoints refused in one line; in 3D too; in the JSON."""

import itertools
import json
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
from scipy.interpolate import BSpline

import splinesynth as ss
from splinesynth.cli.main import main
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.geometry.waypoints import fit_through, through_polyline, waypoint_hits
from splinesynth.model.problem import make_problem
from splinesynth.pipeline.route_starts import chain_legs
from splinesynth.pipeline.routes import RouteClass

SQUARE = [(4.0, -1.0), (6.0, -1.0), (6.0, 1.0), (4.0, 1.0)]
PATH = [(0.0, 0.0), (10.0, 0.0)]
BELOW = [5.0, -3.0]  # the unconstrained optimum passes the square's side at |y| ~ 1.25: 1.75 away at least
QUICK = ["--no-rrd", "--set", "anneal.restarts=2"]


def dense_distances(knots, control_points, degree, points, samples=200_001) -> np.ndarray:
    """The distance of each point from the curve, as the nearest of dense samples of scipy's BSpline."""
    u = np.linspace(knots[0], knots[-1], samples)
    curve = BSpline(np.asarray(knots, dtype=float), np.asarray(control_points, dtype=float), degree)(u)
    return np.array([np.linalg.norm(curve - np.asarray(p, dtype=float), axis=1).min() for p in points])


def curve_distances(curve: ss.BSplineCurve, points) -> np.ndarray:
    return dense_distances(curve.knots, curve.control_points, curve.degree, points)


def shapely_clearance(curve: ss.BSplineCurve, outline, samples: int = 20_001) -> float:
    line = shapely.LineString(curve.evaluate(curve.sample_parameters(samples)))
    return float(shapely.distance(line, shapely.Polygon(outline)))


def drawing(path: Path, insunits: int = 0) -> Path:
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = insunits
    msp = doc.modelspace()
    msp.add_lwpolyline(SQUARE, close=True, dxfattribs={"layer": "OBST"})
    msp.add_line(PATH[0], PATH[1], dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    return path


def problem(**curve):
    return make_problem([Obstacle.from_polygon(SQUARE)], PATH, {"curve": curve, "anneal": {"restarts": 2}})


# --- the math, against brute force ---------------------------------------------------------------


def test_certified_distance_and_parameter_match_a_dense_scipy_reference():
    curve = ss.BSplineCurve(np.array([[0, 0], [2, 3], [5, -2], [8, 2], [10, 0]], dtype=float), 4)
    points = np.array([[1.0, 1.5], [5.0, 0.3], [9.0, 0.5]])
    hits = waypoint_hits(curve, points)
    reference = curve_distances(curve, points)
    for hit, distance in zip(hits, reference):
        assert hit.distance <= distance + 1e-12  # a true minimum: never above the dense sampling's
        assert hit.distance == pytest.approx(distance, abs=1e-6)
        assert np.linalg.norm(curve.evaluate(np.array([hit.parameter]))[0] - hit.point) == pytest.approx(hit.distance)
    assert [h.parameter for h in hits] == sorted(h.parameter for h in hits)


def test_the_kernels_waypoint_distance_is_the_curves_not_the_sample_polylines():
    from splinesynth.pipeline.kernels.curve_cost import compact_basis, evaluate_samples, through_term

    curve = ss.BSplineCurve(np.array([[0, 0], [3, 6], [4, -5], [7, 5], [10, 0]], dtype=float), 4)
    u = curve.sample_parameters(31)
    first, values = compact_basis(curve, u)
    S, D1 = np.empty((31, 2)), np.empty((31, 2))
    evaluate_samples(curve.control_points, first, values[0], S)
    evaluate_samples(curve.control_points, first, values[1], D1)
    samples = shapely.LineString(S)
    kernel_error, polyline_error = 0.0, 0.0
    for at in np.linspace(0.05, 1.95, 20):  # points 0.01 off the curve on either side
        tangent = curve.derivative(np.array([at]))[0]
        normal = np.array([-tangent[1], tangent[0]]) / np.linalg.norm(tangent)
        for w in curve.evaluate(np.array([at]))[0] + np.outer([0.01, -0.01], normal):
            (hit,) = waypoint_hits(curve, w[None, :])
            kernel = through_term(S, D1, w[None, :], 0.0, u[1] - u[0], 1.0)
            kernel_error = max(kernel_error, abs(kernel - hit.distance))
            polyline_error = max(polyline_error, abs(samples.distance(shapely.Point(w)) - hit.distance))
    assert kernel_error < 1e-4 < 5e-3 < polyline_error  # the chords alone would be off by half the band


def test_waypoints_are_met_in_order_not_each_at_its_nearest():
    line = ss.BSplineCurve(np.linspace([0.0, 0.0], [10.0, 0.0], 5), 4)
    far, near = waypoint_hits(line, np.array([[8.0, 1.0], [2.0, 1.0]]))  # listed end first
    assert far.distance == pytest.approx(1.0) and near.distance == pytest.approx(np.hypot(6.0, 1.0))


def test_the_fitted_polygon_passes_the_waypoints_with_the_drawn_vertices_kept_in_order():
    polyline, index = through_polyline(np.array([[0.0, 0.0], [5.0, 4.0], [10.0, 0.0]]), np.array([[2, 1.0], [9, 1]]))
    assert np.array_equal(polyline[index], [[2, 1], [9, 1]]) and len(polyline) == 5
    assert np.array_equal(polyline[[0, 2, 4]], [[0, 0], [5, 4], [10, 0]])
    control = fit_through(polyline, index, 8, 4)
    curve = ss.BSplineCurve(control, 4)
    assert curve_distances(curve, polyline[index]).max() < 1e-4 * 10


def test_chained_routes_are_the_shortest_combinations_of_the_legs_classes():
    rng = np.random.default_rng(3)
    legs = [
        [RouteClass(np.array([[0.0, j], [1.0, j]]), float(length), ()) for length in sorted(rng.uniform(1, 5, n))]
        for j, n in enumerate((3, 4, 2))
    ]
    chains = chain_legs(legs, 6)
    brute = sorted(sum(c.length for c in combo) for combo in itertools.product(*legs))[:6]
    assert [route.length for route, _ in chains] == pytest.approx(brute)
    route, joints = chains[0]
    assert len(route.path) == 4 and list(joints) == [1, 2]


# --- the search ------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_far_waypoint_is_passed_within_the_tolerance_and_the_clearance_holds():
    free = ss.synthesize(problem())
    assert curve_distances(free.curve, [BELOW])[0] > 1.5  # the unconstrained optimum is far from it
    p = problem(through=[BELOW])
    result = ss.synthesize(p)
    assert result.feasible and result.infeasibility == ""
    assert p.through_tolerance == pytest.approx(0.001 * 10)  # the default: 0.1 % of the chord
    (hit,) = result.through
    independent = curve_distances(result.curve, [BELOW])[0]
    assert independent <= p.through_tolerance and hit.distance == pytest.approx(independent, abs=1e-6)
    assert shapely_clearance(result.curve, SQUARE) >= float(p.cost.tolerance) * (1 - 1e-6)
    assert result.summary_record()["through"][0]["within"] is True


@pytest.mark.slow
def test_two_waypoints_on_either_side_are_passed_in_order():
    points = [[3.0, 2.0], [7.0, -2.0]]
    p = problem(through=points, through_tolerance=0.02)
    result = ss.synthesize(p)
    assert result.feasible
    assert np.all(curve_distances(result.curve, points) <= 0.02)
    assert result.through[0].parameter < result.through[1].parameter
    assert shapely_clearance(result.curve, SQUARE) >= float(p.cost.tolerance) * (1 - 1e-6)


@pytest.mark.slow
def test_a_missed_waypoint_makes_the_result_infeasible_and_says_by_how_much():
    p = problem(through=[BELOW], through_tolerance=1e-9)  # tighter than the search resolves
    result = ss.synthesize(p)
    (hit,) = result.through
    if hit.distance <= 1e-9:  # pragma: no cover - the search met even this
        pytest.skip("the search passed within 1e-9")
    assert not result.feasible
    assert "misses waypoint 1 (5, -3) by" in result.infeasibility and "through_tolerance 1e-09" in result.infeasibility
    assert "1 of 1 MISSED" in result.summary()


@pytest.mark.slow
def test_a_waypoint_in_space_is_passed():
    lo, hi = np.array([4.0, -1.0, -1.0]), np.array([6.0, 1.0, 1.0])
    corners = np.array(list(itertools.product(*zip(lo, hi))), dtype=float)
    import trimesh

    box = trimesh.convex.convex_hull(corners)
    solid = Obstacle.from_mesh(box.vertices, box.faces, [np.asarray(box.vertices)])
    waypoint = [5.0, 0.5, 2.5]
    p = make_problem([solid], [[0, 0, 0], [10, 0, 0]], {"curve": {"through": [waypoint]}, "anneal": {"restarts": 2}})
    result = ss.synthesize(p)
    assert result.feasible and result.curve.dim == 3
    assert curve_distances(result.curve, [waypoint])[0] <= p.through_tolerance
    dense = result.curve.evaluate(result.curve.sample_parameters(20_001))
    outside = np.maximum(np.maximum(lo - dense, dense - hi), 0.0)
    assert np.linalg.norm(outside, axis=1).min() >= float(p.cost.tolerance) * (1 - 1e-6)  # the box's distance


# --- the command line -----------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_set_gives_waypoints_and_the_json_carries_their_distances(tmp_path, capsys):
    out = tmp_path / "c.json"
    source = drawing(tmp_path / "d.dxf")
    status = main(["synth", str(source), "-o", str(out), "--json", *QUICK, "--set", f"curve.through=[{BELOW}]"])
    record = json.loads(capsys.readouterr().out)
    assert status == 0 and record["feasible"]
    curve = ss.read_curve(out)
    independent = curve_distances(curve, [BELOW])[0]
    (hit,) = record["through"]
    assert hit["point"] == BELOW and hit["distance"] == pytest.approx(independent, abs=1e-6)
    assert hit["distance"] <= record["through_tolerance"] == pytest.approx(0.01)
    assert 0.0 <= hit["u"] <= curve.knots[-1]


@pytest.mark.slow
def test_cli_sidecar_waypoints_with_a_tolerance_in_a_unit(tmp_path, capsys):
    source = drawing(tmp_path / "d.dxf", insunits=4)  # mm
    (tmp_path / "d.toml").write_text('[curve]\nthrough = [[3, 2], [7, -2]]\nthrough_tolerance = "0.0008in"\n')
    out = tmp_path / "c.dxf"
    assert main(["synth", str(source), "-o", str(out), *QUICK]) == 0
    captured = capsys.readouterr()
    printed = captured.out + captured.err
    line = next(x for x in printed.splitlines() if x.startswith("through "))
    assert "waypoint 1 (3, 2)" in line and "waypoint 2 (7, -2)" in line and "tolerance 0.02032 mm: all passed" in line
    spline = ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')[0]
    points = np.asarray(spline.control_points)[:, :2]
    assert dense_distances(spline.knots, points, spline.dxf.degree, [[3, 2], [7, -2]]).max() <= 0.0008 * 25.4


@pytest.mark.slow
def test_cli_missed_waypoint_exits_3_naming_it(tmp_path, capsys):
    source = drawing(tmp_path / "d.dxf")
    out = tmp_path / "c.dxf"
    argv = ["synth", str(source), "-o", str(out), *QUICK, "--set", f"curve.through=[{BELOW}]"]
    status = main([*argv, "--set", "curve.through_tolerance=1e-9"])
    err = capsys.readouterr().err
    if status == 0:  # pragma: no cover - the search met even 1e-9
        pytest.skip("the search passed within 1e-9")
    assert status == 3 and "misses waypoint 1 (5, -3) by" in err
    assert ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_INFEASIBLE"]')


@pytest.mark.parametrize(
    "value,words",
    [
        ("[[5, 0]]", ["waypoint 1 (5, 0) lies inside"]),
        ("[[1, 1], [5, 1.1]]", ["waypoint 2 (5, 1.1) lies 0.1 from", "keeps the clearance 0.25"]),
        ("[[5, 3, 1]]", ["waypoint 1 (5, 3, 1) has 3 coordinates"]),
        ("[[5, nan]]", ["[curve] through", "NaN or infinite"]),
        ("[[5, 3], [6, 3, 0]]", ["[curve] through", "mixes 2D and 3D"]),
        ('"here"', ["[curve] through must be a point"]),
    ],
)
def test_bad_waypoints_are_refused_in_one_line(tmp_path, capsys, value, words):
    source = drawing(tmp_path / "d.dxf")
    out = tmp_path / "out" / "c.dxf"
    assert main(["synth", str(source), "-o", str(out), *QUICK, "--set", f"curve.through={value}"]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("splinesynth: error:")]
    assert len(errors) == 1 and "Traceback" not in err, err
    assert all(word in errors[0] for word in words), errors[0]
    assert not out.exists()


@pytest.mark.parametrize("value,words", [("0", ["must be > 0"]), ('"0%"', ["must be > 0"]), ('"2furlong"', ["unit"])])
def test_bad_through_tolerance_is_refused_in_one_line(tmp_path, capsys, value, words):
    source = drawing(tmp_path / "d.dxf", insunits=4)
    out = tmp_path / "c.dxf"
    argv = ["synth", str(source), "-o", str(out), *QUICK, "--set", "curve.through=[[5, 3]]"]
    assert main([*argv, "--set", f"curve.through_tolerance={value}"]) == 2
    errors = [x for x in capsys.readouterr().err.splitlines() if x.startswith("splinesynth: error:")]
    assert len(errors) == 1 and "through_tolerance" in errors[0] and all(w in errors[0] for w in words), errors


def test_a_legs_passage_open_at_t_but_not_at_the_search_margin_is_taken():
    """A wall across the first leg with a gap 2.2 t wide off its chord (closed at the 1.25 t the
    routes are laid at), a waypoint beyond it: the leg's classes are found at t, so the curve goes
    through the gap (22.67 long with seed 1) instead of round the wall's end (> 28)."""
    walls = [[(9.5, -9), (10.5, -9), (10.5, 4.0), (9.5, 4.0)], [(9.5, 6.2), (10.5, 6.2), (10.5, 100), (9.5, 100)]]
    settings = {"curve": {"through": [[15.0, 2.0]]}, "cost": {"tolerance": 1.0}, "anneal": {"restarts": 2}}
    p = make_problem([Obstacle.from_polygon(w) for w in walls], [(0.0, 0.0), (20.0, 0.0)], settings)
    result = ss.synthesize(p, seed=1)
    assert result.feasible and result.through[0].distance <= p.through_tolerance
    material = shapely.union_all([shapely.Polygon(w) for w in walls])
    line = shapely.LineString(result.curve.evaluate(result.curve.sample_parameters(20_001)))
    assert float(shapely.distance(line, material)) >= 1.0 * (1 - 1e-6)
    assert result.curve.length() < 26.0
