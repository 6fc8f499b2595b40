"""`splinesynth inspect`: solids (a mesh file, a DXF of MESH obstacles with a 3D path, both with a
3D PNG) and the limit options."""

from pathlib import Path

import pytest
from PIL import Image

from splinesynth.cli.main import main
from tests.integration.test_dxf_3d import two_boxes

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_inspect_a_mesh(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SPLINESYNTH_CACHE", str(tmp_path / "cache"))
    png = tmp_path / "found.png"
    assert main(["inspect", str(ROOT / "data" / "designs" / "solids" / "cover.stl"), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "solid obstacles: 1, convex pieces: 1" in out and "4 vertices, 4 triangles, 1 convex pieces" in out
    assert Image.open(png).size[0] > 500


def test_inspect_a_drawing_of_solids(tmp_path, capsys):
    drawing = two_boxes(tmp_path)
    png = tmp_path / "found.png"
    assert main(["inspect", str(drawing), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "path:" in out and out.count(", ") >= 4  # the path's ends with their z
    assert Image.open(png).size[0] > 500


def test_inspect_takes_the_limit_options(capsys):
    assert main(["inspect", str(ROOT / "data" / "paper" / "fig09.dxf"), "--max-entities", "2"]) == 2
    assert "exceed the limit [limits] entities = 2" in capsys.readouterr().err
