"""The tube mesh in the summary (issue 17, point 4): when ``synth`` writes a curve's tube (.stl/.obj)
the terminal summary and ``--json`` carry its common volume with the obstacles (manifold3d, in
units cubed), made once for the summary and every writer; a tube through the obstacles is loud (a
warning naming the file, "NOT CLEAR"). The volume is checked against an independent oracle: the
divergence theorem with the field (0, 0, z), whose flux through the obstacles' vertical prism walls
is 0, so the volume inside a prism is the sum over the mesh's triangles of their xy projections
clipped to the obstacle (shapely) times the triangle's plane height at the clipped centroid."""

from __future__ import annotations

import json
import re
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
import trimesh

import splinesynth as ss
import splinesynth.io.tube as tube_module
from splinesynth.cli.main import main

pytestmark = pytest.mark.slow

QUICK = ["--set", "anneal.restarts=1", "--set", "anneal.routes=0", "--set", "cost.tolerance=0.1", "--no-rrd"]


def prism_volume(vertices: np.ndarray, faces: np.ndarray, region: shapely.Polygon) -> float:
    """The volume a closed, outward-wound mesh shares with the prism region x R (the oracle)."""
    corners = vertices[faces]
    xy = corners[:, :, :2]
    twice_area = (xy[:, 1, 0] - xy[:, 0, 0]) * (xy[:, 2, 1] - xy[:, 0, 1]) - (xy[:, 1, 1] - xy[:, 0, 1]) * (
        xy[:, 2, 0] - xy[:, 0, 0]
    )
    keep = twice_area != 0.0  # a vertical triangle carries no flux of (0, 0, z)
    corners, xy, twice_area = corners[keep], xy[keep], twice_area[keep]
    clipped = shapely.intersection(shapely.polygons(np.concatenate([xy, xy[:, :1]], axis=1)), region)
    area = shapely.area(clipped)
    hit = area > 0.0
    if not hit.any():
        return 0.0
    centre = shapely.get_coordinates(shapely.centroid(clipped[hit]))
    a, b, c = corners[hit, 0], corners[hit, 1], corners[hit, 2]
    normal = np.cross(b - a, c - a)
    height = (
        a[:, 2] - (normal[:, 0] * (centre[:, 0] - a[:, 0]) + normal[:, 1] * (centre[:, 1] - a[:, 1])) / normal[:, 2]
    )
    return float(np.sum(np.sign(twice_area[hit]) * area[hit] * height))


def oracle_volume(mesh_path: Path, drawing: Path) -> float:
    """The common volume of a written tube mesh with the drawing's obstacles (prisms), by the oracle."""
    mesh = trimesh.load_mesh(mesh_path, process=False)
    vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    return sum(
        prism_volume(vertices, faces, shapely.Polygon(o.outline, list(o.holes))) for o in ss.read_obstacles(drawing)
    )


@pytest.fixture(scope="module")
def slot(tmp_path_factory) -> Path:
    """A drawing in mm: the path starts in a slot 2 mm wide (two 10 x 2 blocks, y = +-1 to +-3) and
    runs 15 mm along it, so a tube wider than the slot cannot avoid its walls."""
    path = tmp_path_factory.mktemp("slot") / "slot.dxf"
    doc = ezdxf.new("R2000")
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    for y0, y1 in ((1, 3), (-3, -1)):
        msp.add_lwpolyline([(-5, y0), (5, y0), (5, y1), (-5, y1)], close=True, dxfattribs={"layer": "OBSTACLES"})
    msp.add_lwpolyline([(0, 0), (15, 0)], dxfattribs={"layer": "PATH"})
    doc.saveas(path)
    return path


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_a_clear_tube_is_measured_once_and_printed_with_its_units(slot, tmp_path, capsys, monkeypatch):
    made = []
    original = tube_module.tube_mesh
    monkeypatch.setattr(tube_module, "tube_mesh", lambda *a, **k: made.append(1) or original(*a, **k))
    stl, obj = tmp_path / "thin.stl", tmp_path / "thin.obj"
    status, out, err = run(
        ["synth", str(slot), "--tube-diameter", "0.5", *QUICK, "-o", str(stl), "-o", str(obj)], capsys
    )
    assert status == 0, err
    assert len(made) == 1  # the summary and both writers share one mesh and one manifold3d check
    triangles = len(trimesh.load_mesh(obj, process=False).faces)
    line = f"tube mesh {stl}, {obj} ({triangles} triangles): common volume with the obstacles 0 mm³ (manifold3d: clear)"
    assert line in out.splitlines()
    assert "not clear" not in err
    assert oracle_volume(obj, slot) == 0.0


def test_json_carries_the_tube_and_its_common_volume(slot, tmp_path, capsys):
    obj = tmp_path / "thin.obj"
    status, out, err = run(["synth", str(slot), "--tube-diameter", "0.5", *QUICK, "-o", str(obj), "--json"], capsys)
    assert status == 0, err
    tube = json.loads(out)["tube"]
    assert tube["diameter"] == 0.5 and tube["meshes"] == [str(obj)]
    assert tube["common_volume"] == 0.0 and tube["clear"] is True
    assert tube["triangles"] == len(trimesh.load_mesh(obj, process=False).faces)
    assert 0.0 < tube["mesh_excess"] <= 0.01 * 0.25  # the 32-gon reaches < 1 % beyond D/2 = 0.25
    assert "tube mesh" in err  # the summary for people went to stderr


def test_without_a_mesh_output_the_volume_is_not_measured(slot, tmp_path, capsys):
    status, out, err = run(
        ["synth", str(slot), "--tube-diameter", "0.5", *QUICK, "-o", str(tmp_path / "c.json"), "--json"], capsys
    )
    assert status == 0, err
    tube = json.loads(out)["tube"]
    assert tube["common_volume"] is None and tube["clear"] is None and tube["meshes"] == []
    assert "tube mesh" not in err


def test_a_tube_wider_than_the_slot_is_loud_and_its_volume_matches_the_oracle(slot, tmp_path, capsys):
    obj = tmp_path / "thick.obj"
    status, out, err = run(["synth", str(slot), "--tube-diameter", "2.4", *QUICK, "-o", str(obj), "--json"], capsys)
    assert status == 3, err  # infeasible: the curve keeps at most 1 mm, the tube needs 1.2 + 0.1
    tube = json.loads(out)["tube"]
    assert tube["clear"] is False and tube["common_volume"] > 0.1
    assert tube["common_volume"] == pytest.approx(oracle_volume(obj, slot), rel=1e-6)
    summary = next(line for line in err.splitlines() if line.startswith("tube mesh"))
    assert "NOT CLEAR" in summary and re.search(r"obstacles \d[\d.e+-]* mm³ \(manifold3d\)", summary)
    warning = [line for line in err.splitlines() if "not clear of the obstacles" in line]
    assert len(warning) == 1 and warning[0].startswith(f"splinesynth: warning: {obj}: ") and "mm³" in warning[0]


def test_the_check_is_remembered_per_result_and_diameter():
    problem = ss.load_problem(
        Path(__file__).resolve().parents[2] / "data" / "paper" / "fig09.dxf",
        cost={"tube_diameter": 1.0},
        anneal={"restarts": 1, "routes": 0},
    )
    result = ss.synthesize(problem)
    first = tube_module.check_tube(result)
    assert tube_module.check_tube(result) is first  # the writers reuse it
    wider = tube_module.check_tube(result, 2 * result.clearance + 1.0)
    assert wider is not first and wider.common_volume > 0.0 and not wider.clear
    assert tube_module.common_volume(result) == first.common_volume == 0.0
