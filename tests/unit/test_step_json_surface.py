"""STEP-like JSON for surfaces: ``B_SPLINE_SURFACE_WITH_KNOTS`` checked with jsonschema, evaluated
with scipy.interpolate.NdBSpline from the file's attributes alone, read back bit for bit, and the
run block of a SurfaceResult (whose problem is a stand-in here: SimpleNamespace)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import types
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from scipy.interpolate import NdBSpline

import splinesynth as ss
from splinesynth.io.step_json import read_curve, read_surface
from splinesynth.model.result import SURFACE_COST_TERMS, SurfaceResult, Trace

SCHEMA_PATH = Path(ss.__file__).parent / "io" / "step_json.schema.json"
KEYS = [
    "entity",
    "name",
    "u_degree",
    "v_degree",
    "control_points_list",
    "surface_form",
    "u_closed",
    "v_closed",
    "self_intersect",
    "u_multiplicities",
    "v_multiplicities",
    "u_knots",
    "v_knots",
    "knot_spec",
]


@dataclasses.dataclass(frozen=True)
class CostStandIn:
    """The shape of the surface problem's cost settings (the real class lives in problem.py)."""

    K1: float = 100.0
    K2: float = 1.0
    tolerance: float = 0.25
    samples: tuple[int, int] = (9, 9)
    curvature: str = "mean"


def surface_result(tmp_path: Path, surface: ss.BSplineSurface, **problem_fields) -> SurfaceResult:
    """A SurfaceResult by hand: one obstacle file on disk (for the hash), a 2-loop trace."""
    source = tmp_path / "block.stl"
    source.write_bytes(b"solid block\nendsolid block\n")
    problem = types.SimpleNamespace(
        source=str(source),
        source_hash=hashlib.sha256(source.read_bytes()).hexdigest(),
        config=None,
        units="mm",
        cost=CostStandIn(),
        obstacles=(object(),),
        initial_surface=surface,
    )
    for key, value in problem_fields.items():
        setattr(problem, key, value)
    flat = surface.control_points.reshape(1, -1, 3).repeat(2, axis=0)
    trace = Trace(
        np.array([2.0, 1.0]),
        np.array([0.5, 0.2]),
        np.array([0.6, 0.3]),
        np.array([100, 200]),
        np.ones((2, 5)),
        np.array([5.0, 4.0]),
        flat,
        flat,
        3.0,
        0.8,
        2,
        "unchanged",
    )
    cost = dict(zip(SURFACE_COST_TERMS, (4.0, 0.0, 3.5, 0.25, 0.25)))
    return SurfaceResult(surface, cost, 0.375, (0.25, 0.75), 0, 200, 0.125, 29, trace, problem)


def load(path) -> dict:
    def reject(name: str):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(Path(path).read_text(encoding="utf-8"), parse_constant=reject)


def validate(doc: dict) -> None:
    file_schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(file_schema)
    jsonschema.Draft202012Validator(file_schema).validate(doc)


def surfaces():
    rng = np.random.default_rng(5)
    yield ss.BSplineSurface.bezier(rng.normal(size=(4, 4, 3)))
    yield ss.BSplineSurface(rng.normal(size=(6, 5, 3)), 3, 4)
    yield ss.BSplineSurface(
        rng.normal(size=(7, 3, 3)) * 1e3 + 1 / 3, 4, 2, [0, 0, 0, 0, 0.1, 0.1, 0.7, 1, 1, 1, 1], [-2, -2, 0.5, 3, 3]
    )
    yield ss.BSplineSurface(rng.normal(size=(5, 6, 3)), 2, 3, [0, 0, 1, 2, 3, 4, 4], [0, 0, 0, 1, 1, 2, 3, 3, 3])


@pytest.mark.parametrize("surface", list(surfaces()), ids=repr)
def test_file_is_schema_valid_evaluates_in_scipy_and_reads_back_exactly(tmp_path, surface):
    out = ss.write(surface_result(tmp_path, surface), tmp_path / "s.json")
    doc = load(out)
    validate(doc)
    (item,) = doc["items"]
    assert list(item) == KEYS and item["entity"] == "B_SPLINE_SURFACE_WITH_KNOTS"
    assert (item["u_degree"], item["v_degree"]) == (surface.degree_u, surface.degree_v)
    knots = [np.repeat(item[f"{d}_knots"], item[f"{d}_multiplicities"]) for d in "uv"]
    net = np.array(item["control_points_list"])
    reference = NdBSpline(tuple(knots), net, (item["u_degree"], item["v_degree"]))
    u, v = surface.sample_parameters(17, 13)
    grid = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1)
    assert np.abs(reference(grid) - surface.evaluate(u, v)).max() <= 1e-12 * np.abs(net).max()
    back = read_surface(out)
    assert back == surface
    assert back.control_points.tobytes() == surface.control_points.tobytes()
    assert back.knots_u.tobytes() == surface.knots_u.tobytes()


def test_attributes_of_a_bicubic_bezier_patch(tmp_path):
    net = np.random.default_rng(1).normal(size=(4, 4, 3))
    net[:, -1] = net[:, 0]  # the v = 1 boundary is the v = 0 one: closed in v
    (item,) = load(ss.write(surface_result(tmp_path, ss.BSplineSurface.bezier(net)), tmp_path / "s.json"))["items"]
    assert item["name"] == "synth_surface" and item["surface_form"] == "UNSPECIFIED"
    assert item["u_multiplicities"] == item["v_multiplicities"] == [4, 4]
    assert item["u_knots"] == item["v_knots"] == [0.0, 1.0]
    assert item["knot_spec"] == "QUASI_UNIFORM_KNOTS"
    assert (item["u_closed"], item["v_closed"], item["self_intersect"]) == (False, True, None)
    assert np.array(item["control_points_list"]).tolist() == net.tolist()  # outer list along u


def test_knot_spec_is_unspecified_unless_both_directions_agree(tmp_path):
    points = np.zeros((5, 5, 3))
    points[..., 0], points[..., 1] = np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij")
    bezier_pieces = ss.BSplineSurface(points, 3, 3, [0, 0, 0, 1, 1, 2, 2, 2])
    (item,) = load(ss.write(surface_result(tmp_path, bezier_pieces), tmp_path / "a.json"))["items"]
    assert item["knot_spec"] == "UNSPECIFIED" and item["u_multiplicities"] == [3, 2, 3]
    both = ss.BSplineSurface(points, 3, 3, [0, 0, 0, 1, 1, 2, 2, 2], [0, 0, 0, 1, 1, 2, 2, 2])
    (item,) = load(ss.write(surface_result(tmp_path, both), tmp_path / "b.json"))["items"]
    assert item["knot_spec"] == "PIECEWISE_BEZIER_KNOTS"


def test_run_block_records_problem_and_outcome(tmp_path):
    surface = next(surfaces())
    result = surface_result(tmp_path, surface)
    run = load(ss.write(result, tmp_path / "s.json"))["splinesynth"]
    assert run["version"] == ss.__version__ and run["units"] == "mm"
    assert run["problem"]["source"] == result.problem.source
    assert run["problem"]["source_hash"] == result.problem.source_hash
    assert run["problem"]["obstacles"] == 1 and run["problem"]["tolerance"] == 0.25
    assert run["problem"]["settings"] == {
        "cost": {"K1": 100.0, "K2": 1.0, "tolerance": 0.25, "samples": [9, 9], "curvature": "mean"}
    }
    assert run["cost"] == {"total": 4.0, "obstacle": 0.0, "area": 3.5, "parametric": 0.25, "curvature": 0.25}
    assert run["clearance"] == {"distance": 0.375, "u": 0.25, "v": 0.75, "obstacle": 0}
    assert run["feasible"] is True and run["seed"] == 29
    assert (run["evaluations"], run["outer_loops"], run["stop_reason"]) == (200, 2, "unchanged")


def test_problem_settings_method_is_used_and_no_obstacles_give_nulls(tmp_path):
    surface = next(surfaces())
    settings = {"surface": {"order_u": 4, "knots_u": (0.0, 1.0)}, "cost": {"tolerance": float("nan")}}
    result = surface_result(tmp_path, surface, obstacles=(), settings=lambda: settings)
    result = dataclasses.replace(
        result, clearance=float("inf"), clearance_point=(float("nan"), float("nan")), clearance_obstacle=-1
    )
    out = ss.write(result, tmp_path / "s.json")
    run = load(out)["splinesynth"]
    validate(load(out))
    assert run["problem"]["settings"] == {"surface": {"order_u": 4, "knots_u": [0.0, 1.0]}, "cost": {"tolerance": None}}
    assert run["clearance"] == {"distance": None, "u": None, "v": None, "obstacle": None}


def write_doc(tmp_path: Path, doc: dict, name: str) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def test_broken_files_are_refused_with_what_is_wrong(tmp_path):
    surface = list(surfaces())[2]
    doc = load(ss.write(surface_result(tmp_path, surface), tmp_path / "s.json"))
    ragged = json.loads(json.dumps(doc))
    ragged["items"][0]["control_points_list"][1].pop()
    with pytest.raises(ss.InputError, match="ragged.json: surface 'synth_surface': .*rectangular"):
        read_surface(write_doc(tmp_path, ragged, "ragged.json"))
    bad = json.loads(json.dumps(doc))
    bad["items"][0]["v_multiplicities"] = [2, 1, 1]
    with pytest.raises(ss.InputError, match="bad.json: .*v direction: knot multiplicities sum to 4"):
        read_surface(write_doc(tmp_path, bad, "bad.json"))
    missing = json.loads(json.dumps(doc))
    del missing["items"][0]["u_degree"]
    with pytest.raises(ss.InputError, match=r"missing.json: \$.items\[0\]: 'u_degree' is a required"):
        read_surface(write_doc(tmp_path, missing, "missing.json"))
    flat = json.loads(json.dumps(doc))
    flat["items"][0]["control_points_list"][0][0] = [1.0, 2.0]
    with pytest.raises(ss.InputError, match=r"flat.json: \$.items\[0\].control_points_list\[0\]\[0\]"):
        read_surface(write_doc(tmp_path, flat, "flat.json"))
    curve_run = json.loads(json.dumps(doc))
    curve_run["splinesynth"]["cost"] = {
        "total": 1.0,
        "obstacle": 0.0,
        "length": 1.0,
        "parametric": 0.0,
        "curvature": 0.0,
    }
    with pytest.raises(ss.InputError, match=r"\$.splinesynth.cost: 'area' is a required"):
        read_surface(write_doc(tmp_path, curve_run, "run.json"))
    with pytest.raises(ss.InputError, match="expected one B_SPLINE_CURVE_WITH_KNOTS item, found 0"):
        read_curve(tmp_path / "s.json")


def test_a_curve_file_is_not_a_surface(exporter_result, tmp_path):
    out = ss.write(exporter_result, tmp_path / "c.json")
    with pytest.raises(ss.InputError, match="expected one B_SPLINE_SURFACE_WITH_KNOTS item, found 0"):
        read_surface(out)
