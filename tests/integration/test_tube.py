"""The tube of ``[cost] tube_diameter`` (issue 17, point 4): the clearance kept is D/2 + tolerance,
the summary and ``--json`` say the wall's clearance, ``-o tube.stl`` / ``.obj`` write the swept
tube (read back with trimesh: watertight, its volume that of the circular tube within the section
polygon's area excess), manifold3d finds no common volume with the obstacles (and finds one for a
tube too thick for the route), a mesh input in 3D, the refusal before any work, lengths with units."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.integrate import quad
from scipy.interpolate import BSpline

import splinesynth as ss
from splinesynth.cli.main import main
from splinesynth.cli.outputs import check_outputs
from splinesynth.errors import InputError
from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.io.tube import MAX_SAGITTA, SEGMENTS, common_volume, tube_mesh
from splinesynth.model.settings import resolve_units

ROOT = Path(__file__).resolve().parents[2]
FIG09 = ROOT / "data" / "paper" / "fig09.dxf"  # mm; its sidecar sets tolerance = 1
COVER = ROOT / "data" / "designs" / "solids" / "cover.stl"  # unitless; its sidecar: tolerance 0.1, start, end
FIG15 = ROOT / "data" / "paper" / "fig15.stl"  # its sidecar has [surface]: an .stl is the patch's tessellation
QUICK = ["--set", "anneal.restarts=1", "--set", "anneal.routes=0", "--no-rrd"]
POLYGON_EXCESS = SEGMENTS * math.tan(math.pi / SEGMENTS) / math.pi  # a 32-gon's area over its inscribed disc's


def scipy_length(curve: BSplineCurve) -> float:
    """The curve's arc length by scipy: its BSpline's derivative integrated span by span."""
    derivative = BSpline(curve.knots, curve.control_points, curve.degree).derivative()
    breaks = np.unique(curve.knots)
    return sum(
        quad(lambda u: float(np.linalg.norm(derivative(u))), a, b, epsabs=0, epsrel=1e-12)[0]
        for a, b in zip(breaks[:-1], breaks[1:])
    )


def assert_tube_volume(mesh: trimesh.Trimesh, curve: BSplineCurve, diameter: float) -> None:
    """Watertight, wound outward, and pi r^2 L <= volume <= the polygon's excess (inflated by at
    most MAX_SAGITTA) times that, within 0.1 % (the centreline is a polyline of the curve)."""
    assert mesh.is_watertight and mesh.is_winding_consistent
    disc = math.pi * (diameter / 2) ** 2 * scipy_length(curve)
    assert 0.999 * disc <= mesh.volume <= 1.001 * disc * POLYGON_EXCESS * (1 + MAX_SAGITTA) ** 2


@pytest.fixture(scope="module")
def fig09_tube(tmp_path_factory):
    """fig09 synthesized on the command line with a 1 mm tube: exit status, --json record, files."""
    folder = tmp_path_factory.mktemp("fig09")
    outs = [folder / name for name in ("tube.stl", "tube.obj", "curve.json")]
    argv = ["synth", str(FIG09), "--set", "cost.tube_diameter=1", *QUICK, "--json"]
    for out in outs:
        argv += ["-o", str(out)]
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        status = main(argv)
    return status, json.loads(stdout.getvalue().strip().splitlines()[-1]), outs


@pytest.mark.slow
def test_cli_writes_a_watertight_tube_of_the_right_volume(fig09_tube):
    status, record, (stl, obj, curve_json) = fig09_tube
    assert status == 0
    curve = ss.read_curve(curve_json)
    for path in (stl, obj):
        mesh = trimesh.load(path, force="mesh", process=True)  # process: merge the STL's repeated corners
        assert_tube_volume(mesh, curve, 1.0)
        assert np.abs(mesh.vertices[:, 2]).max() <= 0.5 * 1.01  # a 2D curve's tube lies about z = 0


@pytest.mark.slow
def test_the_clearance_kept_is_half_the_diameter_plus_the_tolerance(fig09_tube):
    _, record, _ = fig09_tube
    assert record["tolerance"] == pytest.approx(0.5 + 1.0)  # fig09.toml: tolerance = 1
    assert "tube_diameter/2 + [cost] tolerance" in record["tolerance_given"]
    tube = record["tube"]
    assert tube["diameter"] == 1.0 and tube["feasible"] is True
    assert tube["wall_clearance"] == pytest.approx(record["clearance"] - 0.5, abs=1e-12)
    assert tube["wall_tolerance"] == pytest.approx(1.0) and tube["wall_clearance"] >= 1.0


@pytest.fixture(scope="module")
def fig09_result():
    problem = ss.load_problem(FIG09, cost={"tube_diameter": 1.0}, anneal={"restarts": 1, "routes": 0})
    return ss.synthesize(problem)


@pytest.mark.slow
def test_manifold3d_finds_no_common_volume_and_one_for_a_thick_tube(fig09_result):
    assert fig09_result.feasible and fig09_result.clearance >= 1.5
    assert common_volume(fig09_result) == 0.0
    thick = 2 * fig09_result.clearance + 1.0  # the route kept the clearance; a wider tube must touch
    assert common_volume(fig09_result, diameter=thick) > 0.0


@pytest.mark.slow
def test_a_tube_through_a_mesh_input(tmp_path, capsys):
    out, curve_json = tmp_path / "tube.obj", tmp_path / "curve.json"
    status = main(
        ["synth", str(COVER), "--set", "cost.tube_diameter=0.1", *QUICK, "-o", str(out), "-o", str(curve_json)]
    )
    assert status == 0, capsys.readouterr().err
    curve = ss.read_curve(curve_json)
    assert curve.dim == 3
    assert_tube_volume(trimesh.load(out, force="mesh"), curve, 0.1)
    problem = ss.load_problem(COVER, cost={"tube_diameter": 0.1})
    stand_in = type("CurveResult", (), {"curve": curve, "problem": problem})()  # what common_volume reads
    assert common_volume(stand_in) == 0.0
    assert common_volume(stand_in, diameter=1.0) > 0.0  # the cube's side is 1: this tube runs into it


def test_a_curve_stl_without_a_tube_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "c.stl"
    status = main(["synth", str(FIG09), "--no-rrd", "-o", str(tmp_path / "c.dxf"), "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and list(tmp_path.iterdir()) == []
    assert len(err.splitlines()) == 1 and str(out) in err and "tube_diameter" in err
    check_outputs(FIG09, None, [out], None, ["cost.tube_diameter=6mm"])  # with a diameter: accepted
    check_outputs(FIG15, None, [out], None)  # a surface's .stl is its tessellation


def test_the_tube_diameter_takes_units_and_refuses_percentages():
    problem = ss.load_problem(FIG09, cost={"tube_diameter": "0.1in"})  # fig09 is in mm
    assert problem.cost.tube_diameter == pytest.approx(2.54)
    assert float(problem.cost.tolerance) == pytest.approx(1.27 + 1.0)
    assert resolve_units({"cost": {"tube_diameter": "6mm"}}, "in", "x")["cost"]["tube_diameter"] == pytest.approx(
        6 / 25.4
    )
    with pytest.raises(InputError, match="tube_diameter must be a length"):
        ss.load_problem(FIG09, cost={"tube_diameter": "5%"})
    with pytest.raises(InputError, match="tube_diameter"):
        ss.load_problem(COVER, cost={"tube_diameter": "6mm"})  # a unitless drawing: the scale is unknown


def test_without_a_tube_the_problem_is_as_before():
    plain, tube = ss.load_problem(FIG09), ss.load_problem(FIG09, cost={"tube_diameter": 2.0})
    assert plain.cost.tube_diameter is None and float(plain.cost.tolerance) == 1.0
    assert float(tube.cost.tolerance) == 2.0


# --- the mesh itself, on curves made by hand ------------------------------------------------------


def test_a_planar_tube_keeps_its_frame_on_the_plane_normal():
    curve = BSplineCurve(np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [10.0, 5.0]]), 4)
    mesh = tube_mesh(curve, 0.6)
    rings = mesh.vertices[: len(mesh.centreline) * SEGMENTS].reshape(-1, SEGMENTS, 3)
    first = rings[:, 0] - mesh.centreline  # vertex 0 of every ring: along the frame's first axis
    assert np.allclose(first[:, :2], 0.0, atol=1e-12) and np.all(first[:, 2] > 0)
    assert_tube_volume(trimesh.Trimesh(mesh.vertices, mesh.faces), curve, 0.6)


def test_the_frames_do_not_twist_on_a_helix():
    """Rotation-minimizing: the first axis r changes only along the tangent (dr/ds . s = 0), where
    the Frenet frame of a helix turns about the tangent at its torsion."""
    turns = np.linspace(0, 4 * np.pi, 25)
    control = np.column_stack([3 * np.cos(turns), 3 * np.sin(turns), 0.8 * turns])
    curve = BSplineCurve(control, 4)
    mesh = tube_mesh(curve, 0.5)
    rings = mesh.vertices[: len(mesh.centreline) * SEGMENTS].reshape(-1, SEGMENTS, 3)
    r = rings[:, 0] - mesh.centreline
    s = rings[:, SEGMENTS // 4] - mesh.centreline
    r, s = r / np.linalg.norm(r, axis=1)[:, None], s / np.linalg.norm(s, axis=1)[:, None]
    twist = np.einsum("ij,ij->i", np.diff(r, axis=0), 0.5 * (s[1:] + s[:-1]))
    step = np.linalg.norm(np.diff(mesh.centreline, axis=0), axis=1)
    assert np.abs(twist / step).max() <= 1e-3  # a helix of radius 3, pitch 0.8: torsion 0.084 / unit
    assert_tube_volume(trimesh.Trimesh(mesh.vertices, mesh.faces), curve, 0.5)


def test_a_corner_gets_a_mitre_and_the_volume_of_the_straight_tubes():
    """An order-2 curve is a polyline: each corner's section is the mitre, and the mesh is the
    straight prisms, of exactly the section's area times the polyline's length."""
    corners = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 1.0], [0.0, 5.0, 2.0]])
    mesh = tube_mesh(BSplineCurve(corners, 2), 0.4)
    assert len(mesh.centreline) > 4 and mesh.inscribed_radius == pytest.approx(0.2, rel=1e-12)
    body = trimesh.Trimesh(mesh.vertices, mesh.faces)
    assert body.is_watertight and body.is_winding_consistent
    length = float(np.linalg.norm(np.diff(corners, axis=0), axis=1).sum())
    assert body.volume == pytest.approx(mesh.section_area * length, rel=1e-9)
