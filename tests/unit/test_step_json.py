"""STEP-like JSON: checked with jsonschema, evaluated with scipy.interpolate.BSpline, and read
back bit for bit; plus the writer registry (atomic writes, folders, refusing the input)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import stat
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

import splinesynth as ss
from splinesynth.io.step_json import knot_problem, schema

SCHEMA_PATH = Path(ss.__file__).parent / "io" / "step_json.schema.json"


def load(path: Path) -> dict:
    """Strict JSON: NaN/Infinity literals are an error."""

    def reject(name: str):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=reject)


def validate(doc: dict) -> None:
    file_schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(file_schema)
    jsonschema.Draft202012Validator(file_schema, format_checker=jsonschema.FormatChecker()).validate(doc)


def scipy_curve(item: dict) -> BSpline:
    """The curve as scipy builds it from the file's attributes alone."""
    t = np.repeat(item["knots"], item["knot_multiplicities"])
    return BSpline(t, np.array(item["control_points_list"]), item["degree"])


def test_file_is_valid_against_the_shipped_schema(exporter_result, tmp_path):
    out = ss.write(exporter_result, tmp_path / "c.json")
    doc = load(Path(out))
    validate(doc)
    assert schema() == json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    (item,) = doc["items"]
    assert item["entity"] == "B_SPLINE_CURVE_WITH_KNOTS"
    assert list(item) == [
        "entity",
        "name",
        "degree",
        "control_points_list",
        "curve_form",
        "closed_curve",
        "self_intersect",
        "knot_multiplicities",
        "knots",
        "knot_spec",
    ]
    assert item["degree"] == 3
    assert item["knot_multiplicities"] == [4, 1, 1, 1, 4] and item["knots"] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert item["knot_spec"] == "QUASI_UNIFORM_KNOTS"
    assert item["closed_curve"] is False and item["curve_form"] == "UNSPECIFIED"


def test_curve_evaluates_like_ours_in_scipy(exporter_result, tmp_path):
    out = ss.write(exporter_result, tmp_path / "c.json")
    (item,) = load(Path(out))["items"]
    curve = exporter_result.curve
    u = np.linspace(*curve.domain, 1000)
    size = np.ptp(curve.control_points, axis=0).max()
    assert np.abs(scipy_curve(item)(u) - curve.evaluate(u)).max() <= 1e-12 * size


def test_run_block_records_problem_and_outcome(exporter_result, tmp_path):
    out = ss.write(exporter_result, tmp_path / "c.json")
    run = load(Path(out))["splinesynth"]
    problem = exporter_result.problem
    assert run["version"] == ss.__version__
    assert run["units"] == "mm"
    assert run["problem"]["source"] == problem.source
    assert run["problem"]["source_hash"] == hashlib.sha256(Path(problem.source).read_bytes()).hexdigest()
    assert run["problem"]["weights"] == {"K1": 200.0, "K2": 30.0, "K3": 5.0, "K4": 1.0, "K5": 0.0}
    assert run["problem"]["tolerance"] == pytest.approx(0.3, rel=1e-12)
    assert run["problem"]["samples"] == 31 and run["problem"]["obstacles"] == 3
    assert run["problem"]["schedule"]["schedule"] == "hybrid" and "seed" not in run["problem"]["schedule"]
    assert run["seed"] == 12345678
    assert run["cost"] == exporter_result.cost
    assert run["clearance"] == {
        "distance": exporter_result.clearance,
        "parameter": exporter_result.clearance_parameter,
        "obstacle": exporter_result.clearance_obstacle,
    }
    assert run["feasible"] is True and run["evaluations"] == 300 and run["seconds"] == 0.125
    assert run["outer_loops"] == 3 and run["stop_reason"] == "unchanged"


def test_no_obstacle_clearance_is_null_not_nan(plain_result, tmp_path):
    result = dataclasses.replace(plain_result, clearance=math.inf, clearance_parameter=math.nan, clearance_obstacle=-1)
    doc = load(Path(ss.write(result, tmp_path / "c.json")))
    validate(doc)
    assert doc["splinesynth"]["clearance"] == {"distance": None, "parameter": None, "obstacle": None}
    assert doc["splinesynth"]["problem"]["source"] is None


@pytest.mark.parametrize(
    "knots, spec",
    [
        ("clamped", "QUASI_UNIFORM_KNOTS"),
        ([0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2], "PIECEWISE_BEZIER_KNOTS"),
        ([0, 0, 0, 0, 0.5, 2, 2.25, 3, 3, 3, 3], "UNSPECIFIED"),
        ([0, 0, 0, 0, 1, 1, 2, 3, 3, 3, 3], "UNSPECIFIED"),
    ],
)
def test_knot_vectors_round_trip_and_evaluate(plain_result, tmp_path, knots, spec):
    curve = ss.BSplineCurve(plain_result.curve.control_points, 4, knots)
    out = ss.write(dataclasses.replace(plain_result, curve=curve), tmp_path / "c.json")
    (item,) = load(Path(out))["items"]
    assert item["knot_spec"] == spec
    u = np.linspace(*curve.domain, 1000)
    assert np.abs(scipy_curve(item)(u) - curve.evaluate(u)).max() <= 1e-12 * 12
    assert ss.read_curve(out) == curve


@st.composite
def curves(draw) -> ss.BSplineCurve:
    """Clamped curves of order 2..6, 2 or 3 coordinates, any finite floats, repeated knots."""
    order = draw(st.integers(2, 6))
    dim = draw(st.sampled_from([2, 3]))
    interior = draw(st.lists(st.integers(1, order - 1), max_size=4))
    n_control = order + sum(interior)
    values = sorted(
        draw(
            st.lists(
                st.floats(-1e6, 1e6, allow_subnormal=True),
                min_size=len(interior) + 2,
                max_size=len(interior) + 2,
                unique=True,
            )
        )
    )
    knots = np.repeat(values, [order, *interior, order])
    coord = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)
    points = draw(st.lists(st.lists(coord, min_size=dim, max_size=dim), min_size=n_control, max_size=n_control))
    return ss.BSplineCurve(points, order, knots)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(curve=curves())
def test_read_curve_returns_the_identical_curve(plain_result, tmp_path_factory, curve):
    path = tmp_path_factory.mktemp("rt") / "c.json"
    ss.write(dataclasses.replace(plain_result, curve=curve), path)
    back = ss.read_curve(path)
    assert back == curve
    assert back.control_points.tobytes() == curve.control_points.tobytes()
    assert back.knots.tobytes() == curve.knots.tobytes() and back.order == curve.order


class BadKnotCurve:
    """Duck-typed curve whose knots BSplineCurve would reject (the exporter must not trust it)."""

    def __init__(self, knots):
        self.control_points = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
        self.knots = np.asarray(knots, dtype=float)
        self.degree, self.order = 3, 4

    def knot_multiplicities(self):
        return np.unique(self.knots, return_counts=True)


@pytest.mark.parametrize(
    "knots, message",
    [
        ([0, 0, 0, 0, 1, 1, 1], "sum to 7"),
        ([0, 0, 0, 0, 0, 1, 1, 1, 1], r"at most degree\+1"),
        ([0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1], r"at most degree\+1"),
    ],
)
def test_exporter_rejects_bad_knots_and_leaves_no_file(plain_result, tmp_path, knots, message):
    result = dataclasses.replace(plain_result, curve=BadKnotCurve(knots))
    with pytest.raises(ss.ExportError, match=message):
        ss.write(result, tmp_path / "c.json")
    assert list(tmp_path.iterdir()) == []


def test_knot_check_wants_strictly_increasing_values():
    assert knot_problem(3, 4, [4, 4], [0.0, 1.0]) is None
    assert "strictly increasing" in knot_problem(3, 5, [4, 1, 4], [0.0, 2.0, 1.0])
    assert "strictly increasing" in knot_problem(3, 5, [4, 1, 4], [0.0, 1.0, 1.0])
    assert "strictly increasing" in knot_problem(3, 4, [4, 4], [0.0, math.nan])
    assert "as many" in knot_problem(3, 4, [4, 4], [0.0, 1.0, 2.0])


def test_read_curve_rejects_broken_files(plain_result, tmp_path):
    good = Path(ss.write(plain_result, tmp_path / "c.json"))
    doc = load(good)
    doc["items"][0]["knot_multiplicities"] = [4, 1, 1, 1, 3]
    (tmp_path / "sum.json").write_text(json.dumps(doc))
    with pytest.raises(ss.InputError, match="sum.json: .*sum to 10"):
        ss.read_curve(tmp_path / "sum.json")
    doc["items"][0]["knot_multiplicities"] = [3, 2, 1, 1, 4]  # valid STEP, but not clamped
    (tmp_path / "open.json").write_text(json.dumps(doc))
    with pytest.raises(ss.InputError, match="open.json: curve 'synth_curve': knot vector must be clamped"):
        ss.read_curve(tmp_path / "open.json")
    del doc["items"][0]["degree"]
    (tmp_path / "schema.json").write_text(json.dumps(doc))
    with pytest.raises(ss.InputError, match=r"schema.json: \$.items\[0\]: 'degree' is a required"):
        ss.read_curve(tmp_path / "schema.json")
    (tmp_path / "text.json").write_text("not json")
    with pytest.raises(ss.InputError, match="not a readable JSON"):
        ss.read_curve(tmp_path / "text.json")


def test_writer_creates_folders_and_refuses_the_input(exporter_result, tmp_path):
    written = ss.write(exporter_result, tmp_path / "a" / "b" / "c.JSON")
    assert Path(written) == tmp_path / "a" / "b" / "c.JSON" and written.notes == ()
    assert [p.name for p in (tmp_path / "a" / "b").iterdir()] == ["c.JSON"]
    umask = os.umask(0o022)
    os.umask(umask)
    assert stat.S_IMODE(Path(written).stat().st_mode) == 0o666 & ~umask  # not mkstemp's 0o600
    os.chmod(written, 0o640)
    ss.write(exporter_result, written)
    assert stat.S_IMODE(Path(written).stat().st_mode) == 0o640  # a replaced file keeps its mode
    source = Path(exporter_result.problem.source)
    before = source.read_bytes()
    with pytest.raises(ss.InputError, match="refusing to overwrite the input drawing"):
        ss.write(exporter_result, source)
    assert source.read_bytes() == before
    with pytest.raises(ss.InputError, match="unknown output format '.txt'"):
        ss.write(exporter_result, tmp_path / "c.txt")


def test_corners_and_waypoints_are_in_the_run_block(plain_result, tmp_path):
    """A C0 corner (a knot of multiplicity 3 in a cubic) and the waypoint hits are written in the
    run block, valid against the schema, with the numbers the result holds."""
    from splinesynth.geometry.corners import curve_corners
    from splinesynth.geometry.waypoints import WaypointHit

    curve = plain_result.curve
    cornered = ss.BSplineCurve(curve.control_points, 4, [0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2][: curve.n_control + 4])
    corners = tuple(curve_corners(cornered))
    assert corners, "the test curve must have a corner"
    hit = WaypointHit(np.array(cornered.evaluate(1.0), dtype=float), 0.0, 1.0)
    problem = dataclasses.replace(plain_result.problem, through=hit.point[None], through_tolerance=0.01)
    result = dataclasses.replace(plain_result, curve=cornered, corners=corners, through=(hit,), problem=problem)
    doc = load(Path(ss.write(result, tmp_path / "c.json")))
    validate(doc)
    run = doc["splinesynth"]
    assert run["corners"] == [{"u": c.u, "angle_deg": c.angle_deg} for c in corners]
    assert run["through"] == [{"point": hit.point.tolist(), "distance": 0.0, "u": 1.0, "within": True}]
    assert run["through_tolerance"] == 0.01
    plain = load(Path(ss.write(plain_result, tmp_path / "p.json")))["splinesynth"]
    assert plain["corners"] == [] and plain["through"] is None and plain["through_tolerance"] is None
