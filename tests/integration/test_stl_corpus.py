"""Mesh files in: the real STL corpus (../shared/corpus/stl, read in place) and small files written
here. Each corpus file either decomposes (pieces that hold every vertex and 10,000 surface points,
and that the packer accepts) or is refused with a one-line InputError naming the file."""

from __future__ import annotations

import time
from pathlib import Path

import manifold3d as mf
import numpy as np
import pytest
import trimesh

import splinesynth as ss
from splinesynth.errors import InputError
from splinesynth.geometry.decompose3d import uncovered_points
from splinesynth.geometry.obstacles import pack_obstacles
from splinesynth.io.mesh import Solids, read_solids
from splinesynth.model.settings import LimitsSettings

pytestmark = pytest.mark.corpus

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus" / "stl"
FILES = sorted(CORPUS.glob("*.stl")) if CORPUS.is_dir() else []

# file -> bodies read (obstacles) or the start of the InputError's reason. The soup's 100 flat
# triangles become one obstacle (their joint hull); the shared edge's two cubes are two bodies.
EXPECTED = {
    "build123d_cyl_w_rect_hole.stl": 1,
    "openscad_binary_header_says_solid.stl": 1,
    "openscad_example012_ascii.stl": 1,
    "openscad_toomanyvertices.stl": "not a readable STL file",
    "trimesh_empty_binary.stl": "no triangles",
    "trimesh_plate_holes.stl": 1,
    "trimesh_shared_edge.stl": 2,
    "trimesh_soup.stl": 1,
    "trimesh_unit_sphere.stl": 1,
}


def corpus(name: str) -> Path:
    """A corpus file, or a skip when the corpus is not beside the repository."""
    if not (CORPUS / name).is_file():
        pytest.skip(f"no {name} in {CORPUS} (shared/corpus next to the repository)")
    return CORPUS / name


@pytest.fixture(autouse=True)
def cache_folder(tmp_path_factory, monkeypatch):
    """One empty cache for the module's tests, as on CI's clean clone."""
    monkeypatch.setenv("SPLINESYNTH_CACHE", str(tmp_path_factory.getbasetemp() / "stl-cache"))


def assert_one_line_error(path, match: str, **kwargs) -> None:
    with pytest.raises(InputError) as caught:
        read_solids(path, **kwargs)
    message = str(caught.value)
    assert message.startswith(str(path)) and "\n" not in message
    assert match in message, message


def assert_contained(solids: Solids) -> None:
    """Every obstacle's pieces hold its mesh's vertices and 10,000 points of its surface."""
    for obstacle in solids.obstacles:
        mesh = trimesh.Trimesh(obstacle.outline, obstacle.faces, process=False)
        points = np.vstack([mesh.vertices, trimesh.sample.sample_surface(mesh, 10_000, seed=3)[0]])
        tol = 1e-9 * np.linalg.norm(np.ptp(mesh.vertices, axis=0))
        assert not uncovered_points(points, obstacle.pieces, tol).any(), obstacle.source


def test_corpus_is_present():
    corpus("trimesh_unit_sphere.stl")
    assert set(EXPECTED) <= {f.name for f in FILES}


@pytest.mark.parametrize("path", FILES, ids=[f.name for f in FILES])
def test_corpus_file_decomposes_or_is_refused(path):
    expected = EXPECTED.get(path.name)
    if isinstance(expected, str):
        assert_one_line_error(path, expected)
        return
    try:
        solids = read_solids(path)
    except InputError as exc:  # a file added to the corpus since
        assert expected is None and str(exc).startswith(str(path))
        return
    assert expected is None or len(solids.obstacles) == expected
    pieces = [len(o.pieces) for o in solids.obstacles]
    assert all(n > 0 for n in pieces)
    assert_contained(solids)
    packed = pack_obstacles(solids.obstacles, tolerance=0.01)
    assert packed.dim == 3 and packed.boxes.shape[0] == sum(pieces)
    print(f"{path.name}: {len(pieces)} bodies, {sum(pieces)} pieces, {solids.seconds:.2f} s")


def test_soup_is_one_hull_with_a_note():
    solids = read_solids(corpus("trimesh_soup.stl"))
    assert len(solids.obstacles[0].pieces) == 1 and "flat" in solids.notes[0]
    assert solids.units == "unitless" and solids.bounds.shape == (2, 3)


def test_read_obstacles_dispatches_by_suffix():
    obstacles = ss.read_obstacles(corpus("trimesh_unit_sphere.stl"))
    assert len(obstacles) == 1 and obstacles[0].dim == 3 and len(obstacles[0].pieces) == 1


def l_solid(offset=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    mesh = (mf.Manifold.cube([2.0, 1.0, 1.0]) + mf.Manifold.cube([1.0, 2.0, 1.0])).translate(list(offset)).to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def test_several_bodies_open_and_inside_out(tmp_path):
    """One binary STL: an L (nonconvex), a box turned inside out, and an open box (one face
    missing): three obstacles, the open one as its hull with a note."""
    inverted = trimesh.creation.box(bounds=[[5, 0, 0], [6, 1, 1]])
    inverted.invert()
    open_box = trimesh.creation.box(bounds=[[0, 5, 0], [1, 6, 1]])
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)
    path = tmp_path / "three.stl"
    trimesh.util.concatenate([l_solid(), inverted, open_box]).export(path)
    solids = read_solids(path)
    assert len(solids.obstacles) == 3
    assert [o.source for o in solids.obstacles] == [f"{path}: body {i}" for i in range(3)]
    by_x = sorted(solids.obstacles, key=lambda o: o.bounds[0, 0] + o.bounds[0, 1])
    assert len(by_x[0].pieces) >= 2  # the L
    assert trimesh.Trimesh(by_x[2].outline, by_x[2].faces).volume > 0  # turned outward
    assert len(solids.notes) == 1 and "not watertight" in solids.notes[0]
    assert_contained(solids)


def test_a_hollow_solid_is_read_filled_and_says_so(tmp_path):
    """A box with a sealed cavity (its wall wound inward): two bodies, both read as solids, so the
    cavity is filled; a note says so (a route cannot run inside it). A box beside it, wound
    inward on its own, is only turned."""
    cavity = trimesh.creation.box(bounds=[[-2, -2, -2], [2, 2, 2]])
    cavity.invert()
    alone = trimesh.creation.box(bounds=[[5, 0, 0], [6, 1, 1]])
    alone.invert()
    path = tmp_path / "hollow.stl"
    trimesh.util.concatenate([trimesh.creation.box(bounds=[[-3, -3, -3], [3, 3, 3]]), cavity, alone]).export(path)
    solids = read_solids(path)
    assert len(solids.obstacles) == 3
    (note,) = solids.notes
    assert "body 1 lies inside body 0 and is wound the other way round" in note and "cavity is read filled" in note
    # inside the L's box but outside the L (in its notch): no cavity, no note
    notch = trimesh.creation.box(bounds=[[1.2, 1.2, 0.2], [1.8, 1.8, 0.8]])
    notch.invert()
    trimesh.util.concatenate([l_solid(), notch]).export(path)
    assert read_solids(path).notes == ()


def test_inconsistent_winding_is_repaired(tmp_path):
    """An L with a third of its triangles reversed is still read as a closed solid, wound
    consistently and outward."""
    mesh = l_solid()
    faces = mesh.faces.copy()
    reverse = np.random.default_rng(5).choice(len(faces), len(faces) // 3, replace=False)
    faces[reverse] = faces[reverse][:, ::-1]
    path = tmp_path / "scrambled.stl"
    trimesh.Trimesh(mesh.vertices, faces, process=False).export(path)
    solids = read_solids(path)
    body = trimesh.Trimesh(solids.obstacles[0].outline, solids.obstacles[0].faces, process=False)
    assert not solids.notes and body.is_winding_consistent and np.isclose(body.volume, 3.0)
    assert len(solids.obstacles[0].pieces) >= 2


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".off", ".stl"])
def test_other_formats_through_trimesh(tmp_path, suffix):
    path = tmp_path / f"l{suffix}"
    l_solid((10.0, 0.0, 0.0)).export(path)
    solids = read_solids(path)
    assert len(solids.obstacles) == 1 and len(solids.obstacles[0].pieces) >= 2
    assert np.allclose(solids.bounds, [[10, 0, 0], [12, 2, 1]])


def test_bad_files_are_one_line_input_errors(tmp_path):
    assert_one_line_error(tmp_path / "missing.stl", "no such file")
    (tmp_path / "empty.stl").write_bytes(b"")
    assert_one_line_error(tmp_path / "empty.stl", "empty")
    (tmp_path / "folder.stl").mkdir()
    assert_one_line_error(tmp_path / "folder.stl", "not a file")
    (tmp_path / "x.step").write_text("x")
    assert_one_line_error(tmp_path / "x.step", "not a mesh file")
    data = trimesh.creation.icosphere(2).export(file_type="stl")
    (tmp_path / "cut.stl").write_bytes(data[:3000])
    assert_one_line_error(tmp_path / "cut.stl", "truncated or damaged binary STL")
    (tmp_path / "cut_solid.stl").write_bytes(b"solid" + data[5:3000])
    assert_one_line_error(tmp_path / "cut_solid.stl", "not a readable STL file")
    (tmp_path / "nan.stl").write_text(
        "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 nan\n"
        "   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid x\n"
    )
    assert_one_line_error(tmp_path / "nan.stl", "NaN")
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]).export(tmp_path / "flat.stl")
    assert_one_line_error(tmp_path / "flat.stl", "flat")
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises(InputError):
        read_solids(tmp_path / "bad.obj")
    assert_one_line_error(tmp_path / "nan.stl", "threshold", threshold=2.0)


def test_limits(tmp_path):
    path = tmp_path / "sphere.stl"
    trimesh.creation.icosphere(2).export(path)
    assert_one_line_error(path, "[limits] file_size", limits=LimitsSettings(file_size=1000))
    assert_one_line_error(path, "[limits] vertices", limits=LimitsSettings(vertices=100))
    path = tmp_path / "two.stl"
    trimesh.util.concatenate([trimesh.creation.box(), trimesh.creation.box().apply_translation([3, 0, 0])]).export(path)
    assert_one_line_error(path, "[limits] pieces", limits=LimitsSettings(pieces=1))


def test_decomposition_time_is_reported(tmp_path):
    path = tmp_path / "l.stl"
    l_solid().export(path)
    start = time.perf_counter()
    solids = read_solids(path, cache=False)
    assert 0 < solids.seconds <= time.perf_counter() - start
