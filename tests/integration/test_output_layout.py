"""How the DXF and STEP outputs are laid out for other clients, read back with ezdxf and as text
(the same checks in the clients themselves are in test_clients.py): an infeasible result on
SYNTH_INFEASIBLE only, a surface also as 3DFACEs, every MESH after everything else, and STEP length
units that follow the problem's units, said the same way in the header and the product."""

from __future__ import annotations

import contextlib
import dataclasses
import re
from pathlib import Path

import ezdxf
import numpy as np
import pytest

import splinesynth as ss
from splinesynth.io.tessellation import surface_mesh
from tests.integration.test_clients import boxes_drawing, hand_result, plate_drawing
from tests.integration.test_outputs_3d import make_curve_result
from tests.integration.test_surface_outputs import make_surface_result


def layers_of(path: Path) -> dict[str, list[str]]:
    """Entity types per layer, in file order."""
    out: dict[str, list[str]] = {}
    for e in ezdxf.readfile(path).modelspace():
        out.setdefault(e.dxf.layer, []).append(e.dxftype())
    return out


@pytest.mark.parametrize("feasible", [True, False])
def test_a_planar_curve_is_on_synth_curve_or_on_synth_infeasible_only(tmp_path, feasible):
    problem = ss.load_problem(plate_drawing(tmp_path / "plate.dxf"))
    result = hand_result(problem, 2.0, clearance=1.0 if feasible else -0.5)
    layers = layers_of(Path(ss.write(result, tmp_path / "out.dxf")))
    if feasible:
        assert layers["SYNTH_CURVE"] == ["SPLINE"] and layers["SYNTH_CONTROL"] == ["LWPOLYLINE"]
        assert "SYNTH_INFEASIBLE" not in layers
    else:
        assert "SYNTH_CURVE" not in layers and "SYNTH_CONTROL" not in layers
        assert sorted(layers["SYNTH_INFEASIBLE"]) == ["LWPOLYLINE", "POINT", "SPLINE", "TEXT"]
    assert layers["OBST"] == ["LWPOLYLINE", "LWPOLYLINE"] and layers["PATH"] == ["LWPOLYLINE"]


def test_an_infeasible_space_curve_is_on_synth_infeasible_only(tmp_path):
    low = [(x, 0.0, 0.3 * z) for x, _, z in make_curve_result().curve.control_points]
    result = make_curve_result(points=low)
    assert not result.feasible
    layers = layers_of(Path(ss.write(result, tmp_path / "tube.dxf")))
    assert sorted(layers["SYNTH_INFEASIBLE"]) == ["POINT", "POLYLINE", "SPLINE", "TEXT"]
    assert not {"SYNTH_CURVE", "SYNTH_CONTROL"} & set(layers)


def test_a_surface_is_also_3dfaces_and_every_mesh_comes_last(tmp_path):
    result = make_surface_result()
    out = Path(ss.write(result, tmp_path / "skin.dxf"))
    msp = ezdxf.readfile(out).modelspace()
    kinds = [e.dxftype() for e in msp]
    assert kinds[-2:] == ["MESH", "MESH"] and "MESH" not in kinds[:-2]
    vertices, triangles = surface_mesh(result.surface)
    faces = msp.query("3DFACE[layer=='SYNTH_SURFACE_FACES']")
    assert len(faces) == len(triangles)
    corners = np.array([[tuple(f.dxf.get(f"vtx{i}")) for i in range(4)] for f in faces])
    np.testing.assert_array_equal(corners, vertices[triangles[:, [0, 1, 2, 2]]])
    assert {e.dxf.layer for e in msp.query("MESH")} == {"SYNTH_SURFACE", "OBSTACLES"}


def test_the_inputs_own_meshes_move_after_the_result(tmp_path):
    source = boxes_drawing(tmp_path / "boxes.dxf")
    problem = ss.load_problem(source)
    result = hand_result(problem, 1.0, clearance=1.0)
    out = Path(ss.write(result, tmp_path / "out.dxf"))
    before = [e.dxftype() for e in ezdxf.readfile(source).modelspace()]
    after = [(e.dxftype(), e.dxf.layer) for e in ezdxf.readfile(out).modelspace()]
    assert before == ["MESH", "MESH", "POLYLINE"]
    assert (
        after
        == [("POLYLINE", "PATH"), ("SPLINE", "SYNTH_CURVE"), ("POLYLINE", "SYNTH_CONTROL")]
        + [("MESH", "OBSTACLES")] * 2
    )


def step_texts(path: Path) -> tuple[str, str, str]:
    """(FILE_DESCRIPTION's text, PRODUCT's description, the length unit instance)."""
    text = path.read_text()
    description = re.search(r"FILE_DESCRIPTION\(\('(.*?)'\)", text).group(1)
    product = re.search(r"PRODUCT\('[^']*','[^']*','(.*?)'", text).group(1)
    unit = re.search(r"\( LENGTH_UNIT\(\) NAMED_UNIT\(\*\) SI_UNIT\((.*?)\) \)", text).group(1)
    return description, product, unit


@pytest.mark.parametrize(
    "units, unit, said",
    [
        ("mm", ".MILLI.,.METRE.", "clearance 1 mm)"),
        ("m", "$,.METRE.", "clearance 1 m)"),
        ("in", ".MILLI.,.METRE.", "clearance 1 in)"),
        ("unitless", ".MILLI.,.METRE.", "clearance 1 mm); the input has no units (unitless)"),
    ],
)
def test_step_length_unit_follows_the_problem_and_the_text_says_the_same(tmp_path, units, unit, said):
    problem = ss.load_problem(plate_drawing(tmp_path / "plate.dxf"))
    result = hand_result(dataclasses.replace(problem, units=units), 2.0, clearance=1.0)
    with pytest.warns(UserWarning) if units == "unitless" else contextlib.nullcontext():
        step = Path(ss.write(result, tmp_path / "c.step"))
    description, product, si = step_texts(step)
    assert description == product and said in description and si == unit
    inch = "CONVERSION_BASED_UNIT('INCH'" in step.read_text()
    assert inch == (units == "in")
