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
    assert "path: none (no open polyline or LINE on layer PATH); the drawing's layers (entities): " in out
    assert "HOLES (39)" in out and "give --start X,Y --end X,Y" in out  # no open polyline anywhere


@pytest.mark.slow
def test_png(capsys, tmp_path):
    png = tmp_path / "plate.png"
    code, out, _ = run(capsys, corpus("trimesh_1002_tray_bottom.dxf"), "--png", png)
    assert code == 0 and f"wrote {png}" in out
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and min(image.shape[:2]) >= 300
    assert np.ptp(image[..., :3]) > 0.5  # something was drawn


@pytest.mark.slow
def test_damaged_file_reports_the_repair_once(capsys):
    code, out, err = run(capsys, corpus("ezdxf_recover01_damaged.dxf"))
    assert code == 0
    assert "ezdxf.recover: 68 fixes" in out
    assert "warning" not in err  # warnings go into the report, not twice
    assert "bounds nothing" in out and "skipped (" in out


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


@pytest.mark.subprocess
def test_console_script():
    exe = Path(sys.executable).with_name("splinesynth")
    result = subprocess.run(
        [str(exe), "inspect", str(corpus("cadquery_gear.dxf"))], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert (
        "0 / ARC" in result.stdout and "0 / LINE" in result.stdout and "obstacles (after the union): 1" in result.stdout
    )


def test_png_shows_what_was_not_used_and_the_layers(capsys, tmp_path):
    """A part whose stem misses the flange by more than the gap tolerance: the stem's lines are
    skipped, the report says how much of the drawing that is, and the picture draws them in their
    own colour (orange) next to the obstacle (grey)."""
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 8), (10, 8), (10, 10), (0, 10)], close=True, dxfattribs={"layer": "FLANGE"})
    for a, b in [((4, 0), (4, 7.5)), ((6, 0), (6, 7.5)), ((4, 0), (6, 0))]:
        msp.add_line(a, b, dxfattribs={"layer": "STEM"})
    msp.add_lwpolyline([(-5, 12), (15, 12)], dxfattribs={"layer": "ROUTE"})
    doc.saveas(tmp_path / "stem.dxf")
    png = tmp_path / "stem.png"
    code, out, _ = run(capsys, tmp_path / "stem.dxf", "--png", png, "--obstacle-layers", "FLANGE,STEM")
    assert code == 0
    assert "not used: 41.5% of the drawn length bounds no region" in out  # 17 of 41
    warned = out.split("warnings (")[1].splitlines()
    assert "NOT USED: 41% of the drawn length (17 of 41)" in warned[1] and "on layers STEM (17)" in warned[1]
    assert "3  layer STEM: LINE: bounds nothing" in out and "LINE #30, 7.5 long, at (4, 3.75)" in out
    assert "1 on ROUTE (e.g. LWPOLYLINE #" in out and "try --path-layer ROUTE" in out
    import matplotlib.image

    image = matplotlib.image.imread(png)[..., :3]
    orange = np.all(np.abs(image - np.array([1.0, 0.498, 0.055])) < 0.08, axis=2)
    grey = np.all(np.abs(image - 0.851) < 0.02, axis=2)
    assert orange.sum() > 200 and grey.sum() > 2000


def test_keep_in_is_reported(capsys, tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (40, 0), (40, 20), (0, 20)], close=True, dxfattribs={"layer": "PANEL"})
    msp.add_circle((20, 10), 3, dxfattribs={"layer": "PANEL"})
    doc.saveas(tmp_path / "panel.dxf")
    code, out, _ = run(capsys, tmp_path / "panel.dxf", "--keep-in-layer", "panel", "--png", tmp_path / "p.png")
    assert code == 0
    assert "keep-in: layer PANEL: the curve stays inside its outline; 1 cut-outs are obstacles" in out
    assert "PANEL / LWPOLYLINE        1  1 keep-in" in out
