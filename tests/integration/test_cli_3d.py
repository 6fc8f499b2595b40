"""The issue's "done when": a route through a real nonconvex mesh and the fig15 surface from the
command line, every output read back by an independent reader."""

import json
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import trimesh

from splinesynth.cli.main import main

pytestmark = [pytest.mark.slow, pytest.mark.corpus]

ROOT = Path(__file__).resolve().parents[2]
PART = ROOT.parent / "shared" / "corpus" / "stl" / "openscad_example012_ascii.stl"
ROUTE = ROOT / "data" / "routes" / "example012.toml"
FIG15 = ROOT / "data" / "paper" / "fig15.stl"


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SPLINESYNTH_CACHE", str(tmp_path / "cache"))


@pytest.mark.skipif(not PART.is_file(), reason="the shared corpus is not beside the project")
def test_route_a_tube_into_the_groove_of_a_real_part(tmp_path, capsys):
    outs = [tmp_path / "tube.step", tmp_path / "tube.json", tmp_path / "tube.dxf"]
    status = main(["synth", str(PART), "--config", str(ROUTE), "--no-rrd"] + [f"-o{o}" for o in outs])
    text = capsys.readouterr().out
    assert status == 0, text
    assert "3D curve of 8 control points" in text and "feasible" in text
    record = json.loads(outs[1].read_text())
    assert record["splinesynth"]["feasible"] is True
    points = np.array(record["items"][0]["control_points_list"])
    assert points.shape == (8, 3)
    np.testing.assert_array_equal(points[[0, -1]], [[-26.0, 9.5, 8.0], [4.5, 9.5, 8.0]])
    # the curve keeps the tolerance from the real mesh (not only from its convex pieces)
    from splinesynth import read_curve

    curve = read_curve(outs[1])
    mesh = trimesh.load(PART)
    dense = -trimesh.proximity.signed_distance(mesh, curve.evaluate(np.linspace(*curve.domain, 2001)))
    assert dense.min() >= 0.5 - 1e-9
    spline = [
        e for e in ezdxf.readfile(outs[2]).modelspace() if e.dxftype() == "SPLINE" and e.dxf.layer == "SYNTH_CURVE"
    ]
    assert len(spline) == 1 and np.ptp(np.array(spline[0].control_points)[:, 2]) > 1.0
    assert outs[0].read_text().count("B_SPLINE_CURVE_WITH_KNOTS") == 1


def test_fig15_surface_from_the_command_line(tmp_path, capsys):
    outs = [
        tmp_path / "patch.json",
        tmp_path / "patch.step",
        tmp_path / "patch.stl",
        tmp_path / "patch.dxf",
        tmp_path / "patch.png",
    ]
    status = main(["synth", str(FIG15), "--rrd", str(tmp_path / "patch.rrd")] + [f"-o{o}" for o in outs])
    text = capsys.readouterr().out
    assert status == 0, text
    assert "surface patch of 4x4 control points, order 4x4, edges sliding" in text
    from splinesynth import read_surface

    surface = read_surface(outs[0])
    assert surface.control_points.shape == (4, 4, 3)
    mesh = trimesh.load(outs[2])
    block = trimesh.load(FIG15)
    assert (-trimesh.proximity.signed_distance(block, mesh.vertices)).min() >= 0.5 - 1e-5  # float32 STL
    assert "B_SPLINE_SURFACE_WITH_KNOTS" in outs[1].read_text()
    doc = ezdxf.readfile(outs[3])
    assert {e.dxftype() for e in doc.modelspace().query("*[layer=='SYNTH_SURFACE']")} == {"MESH"}
    assert outs[4].stat().st_size > 10_000 and (tmp_path / "patch.rrd").stat().st_size > 10_000
