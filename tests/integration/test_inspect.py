"""``splinesynth inspect``: the report per layer and entity type, the picture, the import options,
and one-line errors for unreadable files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import ezdxf
import numpy as np
import pytest

from splinesynth.cli.main import main

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "dxf"


def corpus(name: str) -> Path:
    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"corpus file {name} not found next to the repository")
    return path


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["inspect", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_plate_report(capsys):
    code, out, err = run(capsys, corpus("trimesh_LM2_plate.dxf"))
    assert code == 0 and err == ""
    assert "units mm" in out
    assert "HOLES / CIRCLE" in out and "36 hole" in out
    assert "IZREZ / LWPOLYLINE" in out and "1 outline" in out
    assert "0 / DIMENSION" in out and "22 annotation" in out
    assert "obstacles (after the union): 1" in out
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:2] == ["layer", "obstacles"])
    row = lines[header + 1]
    assert row.split()[0] == "IZREZ"
    obstacles, holes, pieces = map(int, row.split()[1:4])
    assert (obstacles, holes) == (1, 39) and pieces > 39
    assert "path: none (no open polyline or LINE on layer PATH)" in out


def test_png(capsys, tmp_path):
    png = tmp_path / "plate.png"
    code, out, _ = run(capsys, corpus("trimesh_1002_tray_bottom.dxf"), "--png", png)
    assert code == 0 and f"wrote {png}" in out
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and min(image.shape[:2]) >= 300
    assert np.ptp(image[..., :3]) > 0.5  # something was drawn


def test_damaged_file_reports_the_repair_once(capsys):
    code, out, err = run(capsys, corpus("ezdxf_recover01_damaged.dxf"))
    assert code == 0
    assert "ezdxf.recover: 68 fixes" in out
    assert "warning" not in err  # warnings go into the report, not twice
    assert "branch" in out and "skipped (" in out


def test_skips_are_listed_with_reasons(capsys):
    _, out, _ = run(capsys, corpus("ezdxf_uncommon.dxf"))
    assert "RAY: an infinite line, not an obstacle" in out
    assert "XLINE: an infinite line" in out
    assert "3D solid or surface" in out and "a 3D mesh" in out
    assert "units in" in out


def test_units_option_converts(capsys):
    _, out, _ = run(capsys, corpus("trimesh_1002_tray_bottom.dxf"), "--units", "mm")
    assert "units mm (converted from in, x25.4)" in out


def test_obstacle_layer_globs(capsys):
    _, out, _ = run(capsys, corpus("trimesh_LM2_plate.dxf"), "--obstacle-layers", "hol*")
    assert "obstacles (after the union): 39" in out
    assert "IZREZ / LWPOLYLINE" in out and "other layer" in out


def test_unreadable_file_is_one_line_exit_2(capsys):
    bad = corpus("trimesh_cycloidal_nonstd.dxf")
    code, out, err = run(capsys, bad)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(bad) in err and "not a readable DXF file" in err


def test_missing_file(capsys, tmp_path):
    code, _, err = run(capsys, tmp_path / "nope.dxf")
    assert code == 2 and "nope.dxf: file not found" in err


def test_path_is_reported(capsys, tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    msp.add_circle((5, 0), 2)
    msp.add_lwpolyline([(0, -5), (5, 5), (10, -5)], dxfattribs={"layer": "ROUTE"})
    doc.saveas(tmp_path / "p.dxf")
    _, out, _ = run(capsys, tmp_path / "p.dxf", "--path-layer", "route")
    assert "path: LWPOLYLINE #" in out and "on layer ROUTE: 3 vertices, (0, -5) -> (10, -5)" in out
    assert "path layer route" in out


def test_console_script():
    exe = Path(sys.executable).with_name("splinesynth")
    result = subprocess.run(
        [str(exe), "inspect", str(corpus("cadquery_gear.dxf"))], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert (
        "0 / ARC" in result.stdout and "0 / LINE" in result.stdout and "obstacles (after the union): 1" in result.stdout
    )
