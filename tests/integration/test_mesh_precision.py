"""A mesh is read vertex for vertex: no tolerance merges two vertices, since a merge moves material.
Trimesh's own merge rounds to 1e-8 in absolute units; on a part modelled in metres it moved a
tetrahedron's apex 0.9e-8 down onto its neighbour's, and the certificate, exact for the mesh it
was given, came out 9e-4 (relative) above the true clearance. Reference: trimesh's closest points
on the mesh as written, at 20001 points of a straight curve 3e-9 beyond the clearance above it."""

from __future__ import annotations

import warnings

import ezdxf
import numpy as np
import pytest
import trimesh
from scipy.interpolate import BSpline

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance3d import certified_clearance_3d
from splinesynth.geometry.obstacles import pack_obstacles
from splinesynth.io.dxf.read import read_drawing
from splinesynth.io.mesh import read_solids

S = 1e-3  # the parts' size: a millimetre, in metres
T = 1e-5  # the clearance


def tetrahedron(tip, base_centre, radius: float) -> trimesh.Trimesh:
    angles = (0.0, 2.1, 4.2)
    base = [np.asarray(base_centre) + radius * np.array([np.cos(a), np.sin(a), 0.0]) for a in angles]
    mesh = trimesh.Trimesh(np.vstack([tip, base]), [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def two_tips() -> trimesh.Trimesh:
    """Two tetrahedra leaning apart whose apexes lie 0.9e-8 apart in z (one cell of trimesh's grid)."""
    apex = np.array([S, S, S])
    low = tetrahedron(apex - [0, 0, 0.45e-8], [S - 3e-4, S, 0.0], 2e-4)
    high = tetrahedron(apex + [0, 0, 0.45e-8], [S + 3e-4, S, 0.0], 2e-4)
    return trimesh.util.concatenate([low, high])


def ascii_stl(mesh: trimesh.Trimesh) -> str:
    lines = ["solid part"]
    for triangle in mesh.triangles:
        lines += [" facet normal 0 0 0", "  outer loop"]
        lines += [f"   vertex {v[0]:.17g} {v[1]:.17g} {v[2]:.17g}" for v in triangle]
        lines += ["  endloop", " endfacet"]
    return "\n".join([*lines, "endsolid part"]) + "\n"


def mesh_dxf(path, mesh: trimesh.Trimesh) -> None:
    doc = ezdxf.new("R2010")
    doc.header["$INSUNITS"] = 6  # metres
    entity = doc.modelspace().add_mesh(dxfattribs={"layer": "PART"})
    with entity.edit_data() as data:
        data.vertices = [tuple(v) for v in mesh.vertices]
        data.faces = [tuple(int(i) for i in f) for f in mesh.faces]
    doc.saveas(path)


@pytest.mark.parametrize("kind", ["stl", "dxf"])
def test_vertices_a_hundredth_of_a_micrometre_apart_stay_apart_and_the_certificate_holds(tmp_path, kind):
    mesh = two_tips()
    if kind == "stl":
        source = tmp_path / "tips.stl"
        source.write_text(ascii_stl(mesh))
        obstacles = read_solids(source, cache=False).obstacles
    else:
        source = tmp_path / "tips.dxf"
        mesh_dxf(source, mesh)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obstacles = read_drawing(source).obstacles
    assert sum(len(o.outline) for o in obstacles) == 8  # trimesh's merge made it 7
    height = S + 0.45e-8 + T + 0.3e-8
    curve = BSplineCurve(
        [(S, S - 2e-3, height), (S, S - 1e-3, height), (S, S + 1e-3, height), (S, S + 2e-3, height)], 4
    )
    certified = certified_clearance_3d(curve, pack_obstacles(list(obstacles), T, 3)).distance
    u = np.linspace(0.0, 1.0, 20001)
    points = BSpline(curve.knots, curve.control_points, curve.degree)(u)
    truth = float(np.linalg.norm(points - mesh.nearest.on_surface(points)[0], axis=1).min())
    assert truth == pytest.approx(T + 0.3e-8, rel=1e-6)
    assert certified <= truth * (1 + 1e-9)  # merged, it certified T + 1.2e-8
