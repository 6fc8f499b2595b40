"""3D input from a DXF: MESH and polyface obstacles (in block references too), a 3D path, the
synthesis and the CLI round trip, and what is skipped (bad meshes, mixed drawings)."""

from __future__ import annotations

import warnings

import ezdxf
import numpy as np
import pytest
from ezdxf.render import forms

import splinesynth as ss
from splinesynth.cli.main import main
from splinesynth.errors import InputError
from splinesynth.io.dxf.read import read_drawing
from splinesynth.model.settings import LimitsSettings


def cube(lower, upper):
    """A quad-faced box (ezdxf's cube: vertices and faces) spanning lower .. upper."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    box = forms.cube(center=False)  # unit cube at the origin, 6 quads
    V = np.asarray(box.vertices) * (upper - lower) + lower
    return [tuple(v) for v in V], [tuple(f) for f in box.faces]


def add_mesh(layout, vertices, faces, layer="OBSTACLES"):
    mesh = layout.add_mesh(dxfattribs={"layer": layer})
    with mesh.edit_data() as data:
        data.vertices, data.faces = list(vertices), list(faces)
    return mesh


def add_polyface(layout, vertices, faces, layer="OBSTACLES"):
    face = layout.add_polyface(dxfattribs={"layer": layer})
    face.append_faces([[vertices[i] for i in f] for f in faces])
    face.optimize()
    return face


def read(path, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        drawing = read_drawing(path, **options)
    return drawing, [str(w.message) for w in caught]


PATH3D = [(-3.0, 0.1, 0.2), (2.0, 1.5, 1.0), (6.0, -0.3, 0.4)]


def two_boxes(tmp_path, name="boxes.dxf", path=PATH3D):
    """A MESH box in modelspace, one in a block inserted with a translation, a 3D path."""
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    add_mesh(msp, *cube((-1, -1, -1), (1, 1, 1)))
    block = doc.blocks.new("BOX")
    add_mesh(block, *cube((0, 0, 0), (1, 2.6, 2.5)), layer="0")
    msp.add_blockref("BOX", (2.5, -2, -0.5), dxfattribs={"layer": "PARTS"})
    msp.add_polyline3d(path, dxfattribs={"layer": "PATH"})
    out = tmp_path / name
    doc.saveas(out)
    return out


def test_mesh_boxes_and_3d_path_make_a_3d_problem(tmp_path):
    dxf = two_boxes(tmp_path)
    drawing, said = read(dxf)
    assert not said and drawing.path.shape == (3, 3)
    np.testing.assert_array_equal(drawing.path, PATH3D)
    assert [o.dim for o in drawing.obstacles] == [3, 3]
    moved = drawing.obstacles[1]
    np.testing.assert_allclose(moved.bounds, [[2.5, -2, -0.5], [3.5, 0.6, 2.0]], atol=1e-12)
    assert moved.layer == "PARTS" and "MESH in INSERT" in moved.source
    assert moved.faces.shape == (12, 3) and len(moved.pieces) == 1  # quads fanned, convex: 1 piece
    assert ("OBSTACLES", "MESH", "solid", 1) in drawing.entities

    problem = ss.load_problem(dxf, cost={"tolerance": 0.3}, curve={"control_points": 7})
    assert problem.dim == 3 and len(problem.obstacles) == 2
    result = ss.synthesize(problem, seed=7)
    assert result.feasible and result.clearance >= problem.cost.tolerance
    np.testing.assert_array_equal(result.curve.control_points[[0, -1]], [PATH3D[0], PATH3D[-1]])


def test_cli_synth_writes_a_3d_spline_that_reads_back(tmp_path, capsys):
    dxf = two_boxes(tmp_path)
    dxf.with_suffix(".toml").write_text("[cost]\ntolerance = 0.3\n[curve]\ncontrol_points = 7\n")
    out = tmp_path / "out.dxf"
    assert main(["synth", str(dxf), "-o", str(out), "--seed", "7", "--no-rrd"]) == 0
    capsys.readouterr()
    splines = ezdxf.readfile(out).modelspace().query('SPLINE[layer=="SYNTH_CURVE"]')
    assert len(splines) == 1
    control = np.asarray(splines[0].control_points)
    assert control.shape == (7, 3) and np.ptp(control[:, 2]) > 0
    np.testing.assert_array_equal(control[[0, -1]], [PATH3D[0], PATH3D[-1]])
    again, _ = read(out)  # the copy of the input: same solids and path (the result is skipped)
    assert len(again.obstacles) == 2 and np.array_equal(again.path, np.asarray(PATH3D))


def test_writer_meshes_of_a_solid_problem_read_back(tmp_path):
    doc = ezdxf.new("R2010")
    add_mesh(doc.modelspace(), *cube((-1, -1, -1), (1, 1, 1)))
    doc.saveas(tmp_path / "one.dxf")
    obstacles = list(read(tmp_path / "one.dxf")[0].obstacles)
    problem = ss.make_problem(obstacles, [(-3, 0.2, 0.1), (3, -0.2, 0.3)], {"cost": {"tolerance": 0.2}})
    result = ss.synthesize(problem, seed=3)
    ss.write(result, tmp_path / "mesh_out.dxf")  # no input DXF: MESH on OBSTACLES, SPLINE on SYNTH_CURVE
    back, _ = read(tmp_path / "mesh_out.dxf")
    assert len(back.obstacles) == 1 and back.path is None
    np.testing.assert_allclose(back.obstacles[0].bounds, obstacles[0].bounds, atol=1e-12)


def test_polyface_obstacles_split_into_bodies_and_flat_path_gets_its_z(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    (va, fa), (vb, fb) = cube((-1, -1, -1), (1, 1, 1)), cube((2.5, -2, -0.5), (3.5, 0.6, 2))
    add_polyface(msp, va + vb, fa + [tuple(i + len(va) for i in f) for f in fb])  # two bodies, one entity
    msp.add_lwpolyline([(-3, 0.1), (6, -0.3)], dxfattribs={"layer": "PATH", "elevation": 0.4})
    doc.saveas(tmp_path / "pf.dxf")
    drawing, said = read(tmp_path / "pf.dxf")
    assert not said and len(drawing.obstacles) == 2
    assert [o.source.endswith(f"body {i}") for i, o in enumerate(drawing.obstacles, 1)] == [True, True]
    np.testing.assert_array_equal(drawing.path, [(-3, 0.1, 0.4), (6, -0.3, 0.4)])
    result = ss.synthesize(ss.load_problem(tmp_path / "pf.dxf", cost={"tolerance": 0.2}), seed=5)
    assert result.curve.dim == 3 and result.feasible and result.clearance >= 0.2


def test_a_polygon_mesh_closed_both_ways_is_a_solid_torus_with_its_hole_free(tmp_path):
    # ezdxf's MeshBuilder leaves out the quads that close an M x N mesh: the torus was open, and
    # before that the whole POLYLINE was skipped (a curve through its tube was "certified")
    from scipy.spatial import Delaunay

    doc = ezdxf.new("R2010")
    m, n, big, small = 12, 8, 2.0, 0.8
    mesh = doc.modelspace().add_polymesh(size=(m, n), dxfattribs={"layer": "OBSTACLES"})
    mesh.close(m_close=True, n_close=True)
    for i in range(m):
        for j in range(n):
            a, b = 2 * np.pi * i / m, 2 * np.pi * j / n
            ring = big + small * np.cos(b)
            mesh.set_mesh_vertex((i, j), (ring * np.cos(a), ring * np.sin(a), small * np.sin(b)))
    doc.modelspace().add_line((-4, 0, 0.1), (4, 0, -0.1), dxfattribs={"layer": "PATH"})
    doc.saveas(tmp_path / "torus.dxf")
    drawing, said = read(tmp_path / "torus.dxf")
    assert not said and len(drawing.obstacles) == 1
    (torus,) = drawing.obstacles
    assert len(torus.faces) == 2 * m * n  # every quad, the closing ones too: watertight
    inside = [Delaunay(piece).find_simplex([(0, 0, 0), (big, 0, 0), (0, -big, 0)]) >= 0 for piece in torus.pieces]
    held = np.any(inside, axis=0)
    assert not held[0] and held[1] and held[2]  # the hole is free, the tube is material


def test_a_curve_never_passes_through_a_sheet(tmp_path):
    # a flat MESH was dropped with a warning, and a curve straight through it was certified clear
    doc = ezdxf.new("R2010")
    add_mesh(doc.modelspace(), [(0, -2, -2), (0, 2, -2), (0, 2, 2), (0, -2, 2)], [(0, 1, 2, 3)])
    doc.modelspace().add_line((-3, 0, 0.1), (3, 0, -0.1), dxfattribs={"layer": "PATH"})
    doc.saveas(tmp_path / "sheet.dxf")
    with pytest.warns(UserWarning, match=r"flat \(a sheet\): read as .* thick"):
        problem = ss.load_problem(tmp_path / "sheet.dxf", cost={"tolerance": 0.15})
    result = ss.synthesize(problem, seed=1)
    assert result.feasible
    x = result.curve.evaluate(np.linspace(*result.curve.domain, 20001))
    square = np.clip(x[:, 1:], -2, 2)  # the nearest point of the square x = 0, |y|, |z| <= 2
    assert np.linalg.norm(np.column_stack([x[:, 0], x[:, 1:] - square]), axis=1).min() >= 0.15 - 1e-9


def test_bad_meshes_are_skipped_with_reasons(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    add_mesh(msp, *cube((-1, -1, -1), (1, 1, 1)))
    add_mesh(msp, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1)])  # no faces
    add_mesh(msp, [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], [(0, 1, 3, 2)])  # flat: a sheet, still material
    add_mesh(msp, [(0, 0, float("nan")), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])  # NaN
    add_mesh(msp, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 7)])  # bad index
    open_v, open_f = cube((4, 0, 0), (5, 1, 1))
    add_mesh(msp, open_v, open_f[:-1])  # open box
    msp.add_line((-3, 0, 0), (6, 0, 1), dxfattribs={"layer": "PATH"})  # ends differ in z
    doc.saveas(tmp_path / "bad.dxf")
    with pytest.raises(
        InputError, match="MESH #.* on layer .*: coordinates beyond .* or not finite .*--accept-damaged"
    ):
        read(tmp_path / "bad.dxf")  # a damaged number: what the mesh draws is unknown
    drawing, said = read(tmp_path / "bad.dxf", accept_damaged=True)
    assert len(drawing.obstacles) == 3 and drawing.path.shape == (2, 3)
    text = "\n".join(said)
    for reason in (
        "a mesh without faces",
        "flat (a sheet): read as 2.83e-06 thick",
        "not finite",
        "refers to vertex 7",
        "not a closed surface: read as its convex hull",
    ):
        assert reason in text, reason
    sheet, hull = drawing.obstacles[1:]
    np.testing.assert_allclose(hull.bounds, [[4, 0, 0], [5, 1, 1]])
    # the sheet: its two triangles as prisms 1.4e-6 to either side of z = 0
    assert len(sheet.pieces) == 2 and all(np.ptp(p[:, 2]) == pytest.approx(2.83e-6, rel=1e-3) for p in sheet.pieces)


def test_mixed_drawing_keeps_planar_regions_and_skips_solids(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    msp.add_circle((0, 0), 1, dxfattribs={"layer": "OBSTACLES"})
    msp.add_lwpolyline([(3, -1), (4, -1), (4, 1), (3, 1)], close=True, dxfattribs={"layer": "OBSTACLES"})
    add_mesh(msp, *cube((5, 5, 0), (6, 6, 1)))
    add_polyface(msp, *cube((8, 5, 0), (9, 6, 1)))
    msp.add_lwpolyline([(-3, 0.1), (6, -0.3)], dxfattribs={"layer": "PATH"})
    doc.saveas(tmp_path / "mixed.dxf")
    drawing, said = read(tmp_path / "mixed.dxf")
    assert [o.dim for o in drawing.obstacles] == [2, 2] and drawing.path.shape == (2, 2)
    text = "\n".join(said)
    assert "MESH skipped: a 3D solid or surface" in text and "POLYLINE skipped: a 3D mesh" in text
    assert "its 2 planar regions" in text


def test_planar_drawing_refuses_a_3d_path_and_limits_hold(tmp_path):
    doc = ezdxf.new("R2010")
    msp = doc.modelspace()
    msp.add_circle((0, 0), 1, dxfattribs={"layer": "OBSTACLES"})
    msp.add_polyline3d(PATH3D, dxfattribs={"layer": "PATH"})
    doc.saveas(tmp_path / "planar.dxf")
    drawing, said = read(tmp_path / "planar.dxf")
    assert drawing.path is None and any("not in the XY plane" in w for w in said)
    with pytest.raises(InputError, match="meshes' vertices"):
        read_drawing(two_boxes(tmp_path), limits=LimitsSettings(vertices=10))
    with pytest.raises(InputError, match="convex pieces"):
        read_drawing(two_boxes(tmp_path, "again.dxf"), limits=LimitsSettings(pieces=1))
