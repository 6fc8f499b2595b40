"""3D convex decomposition: convex bodies stay one piece; nonconvex ones (CoACD) give pieces whose
union contains the mesh, checked independently of the module (trimesh's hulls' face planes,
and manifold3d's exact boolean difference); the on-disk cache."""

from __future__ import annotations

import manifold3d as mf
import numpy as np
import pytest
import trimesh

from splinesynth.errors import InputError
from splinesynth.geometry import decompose3d
from splinesynth.geometry.decompose3d import convex_pieces_3d, uncovered_points
from splinesynth.geometry.obstacles import hull_triangles


def from_manifold(solid: mf.Manifold) -> tuple[np.ndarray, np.ndarray]:
    mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    return np.asarray(mesh.vert_properties, dtype=float)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


def l_shape() -> tuple[np.ndarray, np.ndarray]:
    """Two boxes in an L, 2 x 2 x 1, unioned by manifold3d into one closed mesh."""
    return from_manifold(mf.Manifold.cube([2.0, 1.0, 1.0]) + mf.Manifold.cube([1.0, 2.0, 1.0]))


def u_shape() -> tuple[np.ndarray, np.ndarray]:
    """A 3 x 1 x 2 block with a 1 x 1 x 1.5 slot cut from the top, off-axis by a rotation."""
    solid = mf.Manifold.cube([3.0, 1.0, 2.0]) - mf.Manifold.cube([1.0, 3.0, 1.5]).translate([1.0, -1.0, 0.5])
    return from_manifold(solid.rotate([10.0, 20.0, 30.0]))


def outside_reference(points: np.ndarray, pieces, tol: float) -> np.ndarray:
    """A reading of coverage independent of the module: trimesh's hull of each piece, a point
    outside a piece when it is beyond one of the hull's face planes."""
    outside = np.ones(len(points), dtype=bool)
    for piece in pieces:
        hull = trimesh.convex.convex_hull(piece)
        dist = np.einsum("ijk,jk->ij", points[:, None, :] - hull.triangles[None, :, 0, :], hull.face_normals)
        outside &= dist.max(axis=1) > tol
    return outside


def surface_points(vertices: np.ndarray, faces: np.ndarray, count: int = 10_000) -> np.ndarray:
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return np.vstack([vertices, trimesh.sample.sample_surface(mesh, count, seed=7)[0]])


def uncovered_volume(vertices: np.ndarray, faces: np.ndarray, pieces) -> float:
    """Volume of the mesh minus the union of the pieces (manifold3d's exact booleans)."""
    solid = mf.Manifold(mf.Mesh(vert_properties=vertices.astype(np.float32), tri_verts=faces.astype(np.uint32)))
    union = mf.Manifold.batch_boolean([mf.Manifold.hull_points(p) for p in pieces], mf.OpType.Add)
    return float((solid - union).volume())


@pytest.fixture
def no_coacd(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("CoACD called")

    monkeypatch.setattr(decompose3d, "run_coacd", refuse)


@pytest.fixture
def counted_coacd(monkeypatch) -> list[int]:
    calls = []
    real = decompose3d.bounded_coacd  # (CoACD itself runs in a forked child: counted in the parent)

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(decompose3d, "bounded_coacd", counted)
    return calls


@pytest.fixture(scope="module")
def decomposed(tmp_path_factory) -> dict:
    """The L and U shapes decomposed once for the module (cache in a temporary folder)."""
    cache = tmp_path_factory.mktemp("cache")
    out = {}
    for name, build in (("L", l_shape), ("U", u_shape)):
        vertices, faces = build()
        out[name] = (vertices, faces, convex_pieces_3d(vertices, faces, cache_dir=cache))
    return out


def test_convex_bodies_stay_one_piece(no_coacd, tmp_path):
    for mesh in (trimesh.creation.box([1.0, 2.0, 3.0]), trimesh.creation.icosphere(subdivisions=3)):
        pieces = convex_pieces_3d(mesh.vertices, mesh.faces, cache_dir=tmp_path)
        assert len(pieces) == 1
        assert np.isclose(trimesh.convex.convex_hull(pieces[0]).volume, mesh.volume, rtol=1e-12)
    assert len(convex_pieces_3d(trimesh.creation.box().vertices, trimesh.creation.box().faces)[0]) == 8


@pytest.mark.slow
@pytest.mark.parametrize("name", ["L", "U"])
def test_nonconvex_pieces_contain_the_mesh(decomposed, name):
    vertices, faces, pieces = decomposed[name]
    assert len(pieces) >= 2
    tol = 1e-9 * np.linalg.norm(np.ptp(vertices, axis=0))
    points = surface_points(vertices, faces)
    assert not outside_reference(points, pieces, tol).any()
    assert not uncovered_points(points, pieces, tol).any()
    volume = trimesh.Trimesh(vertices, faces).volume
    assert sum(trimesh.convex.convex_hull(p).volume for p in pieces) >= volume
    assert uncovered_volume(vertices, faces, pieces) <= 1e-6 * volume
    for piece in pieces:
        corners, planes = hull_triangles(piece)  # the packer accepts each piece
        assert len(planes) >= 4


def shrunk_l_pieces(gap: float) -> list[np.ndarray]:
    """The L's two boxes, each shrunk by ``gap`` on every side: pieces short of the surface."""
    box = lambda lo, hi: np.array(np.meshgrid(*zip(np.add(lo, gap), np.subtract(hi, gap)))).reshape(3, -1).T
    return [box([0, 0, 0], [2, 1, 1]), box([0, 1, 0], [1, 2, 1])]


@pytest.mark.parametrize("gap, excess", [(1e-3, 0.01), (0.05, None)])
def test_short_pieces_are_grown_to_hold_the_surface(gap, excess):
    """Pieces short of the surface by ``gap`` (CoACD's are, slightly) end up holding every surface
    point: snapped within the margins (tight), or beyond them covered by whole fragments."""
    vertices, faces = l_shape()
    short = shrunk_l_pieces(gap)
    points = surface_points(vertices, faces)
    assert uncovered_points(points, short, 1e-9).any()
    grown = decompose3d.conservative(short, vertices, faces)
    assert len(grown) == 2
    assert not outside_reference(points, grown, 1e-9).any()
    assert uncovered_volume(vertices, faces, grown) <= 1e-6
    if excess is not None:
        assert sum(trimesh.convex.convex_hull(p).volume for p in grown) < 3.0 * (1 + excess)


def test_uncovered_points_reads_the_hull_planes():
    cube = np.array(np.meshgrid([0.0, 1.0], [0.0, 1.0], [0.0, 1.0])).reshape(3, -1).T
    points = np.array([[0.5, 0.5, 0.5], [1.0, 0.5, 0.5], [1.0 + 1e-7, 0.5, 0.5], [2.0, 2.0, 2.0]])
    assert uncovered_points(points, [cube], 1e-9).tolist() == [False, False, True, True]
    assert uncovered_points(points, [cube], 1e-6).tolist() == [False, False, False, True]
    assert uncovered_points(points, [], 1e-9).all()


@pytest.mark.slow
def test_cache_hit_skips_coacd_and_returns_identical_arrays(tmp_path, counted_coacd):
    vertices, faces = l_shape()
    first = convex_pieces_3d(vertices, faces, cache_dir=tmp_path)
    assert counted_coacd == [1]
    files = list((tmp_path / "coacd").glob("*.npz"))
    assert len(files) == 1 and not list((tmp_path / "coacd").glob("*.tmp"))
    second = convex_pieces_3d(vertices, faces, cache_dir=tmp_path)
    assert counted_coacd == [1]
    assert len(second) == len(first) and all(np.array_equal(a, b) for a, b in zip(first, second))

    files[0].write_bytes(files[0].read_bytes()[:-40] + bytes(40))  # damaged: recomputed
    third = convex_pieces_3d(vertices, faces, cache_dir=tmp_path)
    assert counted_coacd == [1, 1]
    assert all(np.array_equal(a, b) for a, b in zip(first, third))  # CoACD is seeded


@pytest.mark.slow
def test_cache_key_and_default_folder(monkeypatch, tmp_path, counted_coacd):
    vertices, faces = l_shape()
    key = decompose3d.cache_key(vertices, faces, 0.05)
    assert key == decompose3d.cache_key(vertices.copy(), faces.copy(), 0.05)
    assert key != decompose3d.cache_key(vertices, faces, 0.1)
    assert key != decompose3d.cache_key(vertices + 1e-12, faces, 0.05)
    monkeypatch.setenv("SPLINESYNTH_CACHE", str(tmp_path / "env"))
    assert decompose3d.default_cache_dir() == tmp_path / "env"
    convex_pieces_3d(vertices, faces)
    assert (tmp_path / "env" / "coacd" / f"{key}.npz").is_file()
    convex_pieces_3d(vertices, faces, cache=False)
    assert counted_coacd == [1, 1]


def test_bad_meshes_are_input_errors():
    square = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(InputError, match="flat"):
        convex_pieces_3d(square, np.array([[0, 1, 2], [0, 2, 3]]), cache=False)
    vertices, faces = l_shape()
    with pytest.raises(InputError, match="threshold"):
        convex_pieces_3d(vertices, faces, threshold=0.0, cache=False)


def test_a_decomposition_that_never_ends_is_stopped_and_the_hull_taken(monkeypatch):
    """A 3 x 3 polygon mesh closed both ways through random points (it crosses itself): CoACD was
    still running after 300 s. Stopped after its limit (2 s here), the body is its convex hull."""
    vertices = np.array(
        [[0.2739, -0.4604, -0.9181], [-0.9669, 0.6265, 0.8255], [0.2133, 0.459, 0.0872],
         [0.8701, 0.6317, -0.9945], [0.7148, -0.9328, 0.4593], [-0.6487, 0.7264, 0.0829],
         [-0.4006, -0.1546, -0.9434], [-0.7514, 0.3412, 0.2944], [0.2308, -0.2326, 0.9944]]
    )  # fmt: skip
    quads = [
        (3 * i + j, 3 * i + (j + 1) % 3, (i + 1) % 3 * 3 + (j + 1) % 3, (i + 1) % 3 * 3 + j)
        for i in range(3)
        for j in range(3)
    ]
    faces = np.array([(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads])
    monkeypatch.setattr(decompose3d, "COACD_SECONDS", 2.0)
    monkeypatch.setattr(decompose3d, "COACD_SECONDS_PER_TRIANGLE", 0.0)
    with pytest.warns(
        UserWarning, match=r"did not finish in 2 s \(a self-intersecting mesh\?\): taken as its convex hull"
    ):
        pieces = convex_pieces_3d(vertices, faces, cache=False, where="knot")
    assert len(pieces) == 1 and {tuple(v) for v in pieces[0]} <= {tuple(v) for v in vertices}
