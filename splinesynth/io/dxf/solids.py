"""Solid obstacles in a DXF: MESH entities, polyface and polygon-mesh POLYLINEs on the obstacle layers (inside
block references too: the walk's ``virtual_entities`` has already moved them into WCS).

Each entity's faces (triangles, quads or n-gons: fan-triangulated) are merged into one triangle
mesh (coincident vertices joined, degenerate and repeated faces dropped) and split into its
connected bodies; each body becomes one solid Obstacle with conservative convex pieces
(``geometry.decompose3d.convex_pieces_3d``). A closed, consistently wound body is oriented
outward; any other (open, or wound inconsistently) is replaced by its convex hull, with a note:
the hull contains it, so the clearance stays conservative. A MESH is read as its control cage
(subdivision levels are ignored). A flat body (no volume: a sheet) is material too, its
triangles read as thin prisms, with a note; an entity with no usable face raises ``Skip``, which the reader turns into a skipped-entity warning.

Which wins in a drawing that has both solids and planar contours is decided by the reader
(``io/dxf.py``): planar contours do, and the solids are skipped with a warning."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from splinesynth.geometry.obstacles import Obstacle
from splinesynth.io.dxf.entities import Damage, Found, Skip, finite, one_line
from splinesynth.model.settings import LimitsSettings, check

SHEET_THICKNESS = 1e-6  # a flat mesh body is read this share of its size thick to either side


def is_solid(entity) -> bool:
    """A MESH, or a POLYLINE that is a polyface or an M x N polygon mesh."""
    kind = entity.dxftype()
    return kind == "MESH" or (kind == "POLYLINE" and bool(entity.is_poly_face_mesh or entity.is_polygon_mesh))


def not_planar(found: Found) -> str:
    """Why a solid is not read in a drawing of planar contours (the wording of ``dxf_entities``)."""
    return (
        "a 3D solid or surface, not a planar contour" if found.dxftype == "MESH" else "a 3D mesh, not a planar contour"
    )


def fan_triangles(faces: Sequence[Sequence[int]], count: int) -> np.ndarray:
    """Triangles (f, 3) of polygonal faces by fans from each face's first vertex (faces with
    fewer than 3 distinct indices dropped); Skip when an index is outside ``0 .. count - 1``."""
    tris: list[tuple[int, int, int]] = []
    for face in faces:
        idx = [int(i) for i in face]
        idx = [i for k, i in enumerate(idx) if k == 0 or i != idx[k - 1]]
        if len(idx) > 1 and idx[-1] == idx[0]:
            idx.pop()
        bad = [i for i in idx if not 0 <= i < count]
        if bad:
            raise Damage(f"a face refers to vertex {bad[0]}; the mesh has {count}")
        tris += [(idx[0], idx[j], idx[j + 1]) for j in range(1, len(idx) - 1)]
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _polygon_mesh(entity) -> tuple[list, list[tuple[int, int, int, int]]]:
    """The vertices and quads of an M x N polygon mesh POLYLINE, with the quads that close it in M
    or N (ezdxf's MeshBuilder leaves those out, so a torus would be open: its convex hull). Read
    as its vertex grid, like a MESH's cage: smoothing is ignored."""
    m, n = int(entity.dxf.m_count), int(entity.dxf.n_count)
    cache = entity.get_mesh_vertex_cache()
    vertices = [cache[i, j] for i in range(m) for j in range(n)]
    rows = range(m if entity.is_m_closed else m - 1)
    cols = range(n if entity.is_n_closed else n - 1)
    quads = [
        (i * n + j, i * n + (j + 1) % n, (i + 1) % m * n + (j + 1) % n, (i + 1) % m * n + j) for i in rows for j in cols
    ]
    return vertices, quads


def mesh_arrays(found: Found) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) WCS, triangles (f, 3)) of a MESH or mesh POLYLINE; Skip when it has no
    face, coordinates that are not finite or beyond +-LARGEST, or cannot be read."""
    entity = found.entity
    try:
        if entity.dxftype() == "MESH":
            vertices, faces = list(entity.vertices), list(entity.faces)
        elif entity.is_polygon_mesh:
            vertices, faces = _polygon_mesh(entity)
        else:
            from ezdxf.render import MeshBuilder

            built = MeshBuilder.from_polyface(entity)
            vertices, faces = built.vertices, built.faces
        V = np.asarray([tuple(v)[:3] for v in vertices], dtype=float).reshape(-1, 3)
    except Exception as exc:  # noqa: BLE001 -- damaged entities fail in ezdxf in many ways
        raise Damage(f"unreadable mesh ({one_line(exc)})") from None
    finite(V)
    F = fan_triangles(faces, len(V))
    if not len(F):
        raise Skip("a mesh without faces")
    return V, F


def _bodies(V: np.ndarray, F: np.ndarray):
    """The connected bodies of a triangle soup, vertices equal bit for bit merged (no tolerance:
    a merge moves material), faces without area and repeated faces dropped (trimesh meshes)."""
    import trimesh

    from splinesynth.geometry.decompose3d import merge_coincident

    V, F = merge_coincident(V, F)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    mesh = trimesh.Trimesh(V, F[np.any(np.cross(b - a, c - a) != 0.0, axis=1)], process=False)
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not len(mesh.faces):
        return []
    return list(mesh.split(only_watertight=False)) if mesh.body_count > 1 else [mesh]


def solid_obstacles(
    V: np.ndarray, F: np.ndarray, found: Found, where: str, *, scale: float = 1.0, threshold: float = 0.05
) -> tuple[list[Obstacle], list[str]]:
    """The solid obstacles (scaled by ``scale``) of one mesh entity, one per body, and notes on
    what was replaced or dropped; ``where`` names the file. Skip when no body has volume."""
    from scipy.spatial import ConvexHull

    from splinesynth.geometry.decompose3d import convex_pieces_3d, hull_vertices, mesh_volume

    source = f"{where}: {found.label}"
    bodies = _bodies(np.asarray(V, dtype=float) * scale, F)
    obstacles: list[Obstacle] = []
    notes: list[str] = []
    for number, body in enumerate(bodies, 1):
        name = source + (f" body {number}" if len(bodies) > 1 else "")
        verts, tris = np.asarray(body.vertices, dtype=float), np.asarray(body.faces, dtype=np.int64)
        hull = hull_vertices(verts)
        if hull is None:  # a sheet: still material, so a curve through it is never certified
            half = SHEET_THICKNESS * float(np.linalg.norm(np.ptp(verts, axis=0)))
            pieces = _sheet_prisms(verts, tris, half)
            notes.append(f"{name} on layer {found.layer}: flat (a sheet): read as {2 * half:.3g} thick")
            obstacles.append(Obstacle.from_mesh(verts, tris, pieces, source=name, layer=found.layer))
            continue
        if body.is_watertight and body.is_winding_consistent:
            if mesh_volume(verts, tris) < 0:
                tris = tris[:, ::-1].copy()
        else:
            notes.append(f"{name} on layer {found.layer}: not a closed surface: read as its convex hull")
            verts, tris = _hull_mesh(ConvexHull(hull))
        pieces = convex_pieces_3d(verts, tris, threshold=threshold, where=name)
        obstacles.append(Obstacle.from_mesh(verts, tris, pieces, source=name, layer=found.layer))
    if not obstacles:
        raise Skip("a mesh without volume (flat or degenerate faces)")
    return obstacles, notes


def _sheet_prisms(verts: np.ndarray, tris: np.ndarray, half: float) -> list[np.ndarray]:
    """The convex pieces of a flat body: each triangle as a prism ``half`` to either side of its
    plane (a curve that crosses the sheet enters a prism)."""
    corners = verts[tris]  # (f, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.abs(normal).max(axis=1, keepdims=True)  # first: a tiny normal's norm underflows
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    offset = half * normal[:, None, :]
    return list(np.concatenate([corners - offset, corners + offset], axis=1))


def _hull_mesh(hull) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and outward triangles of a scipy ConvexHull (its simplices reindexed)."""
    used = np.unique(hull.simplices)
    index = np.full(len(hull.points), -1, dtype=np.int64)
    index[used] = np.arange(len(used))
    tris = index[hull.simplices]
    verts = hull.points[used]
    centre = verts.mean(axis=0)
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0
    tris[inward] = tris[inward][:, ::-1]
    return verts, tris


def mesh_obstacles(
    meshes: Sequence[tuple[np.ndarray, np.ndarray, Found]],
    where: str,
    *,
    scale: float,
    threshold: float,
    limits: LimitsSettings,
    skip: Callable[[Found, Skip], None],
    used: Callable[[Found], None],
    notes: list[str],
) -> list[Obstacle]:
    """Solid obstacles of the meshes (``mesh_arrays`` of each entity), one per connected body;
    ``skip`` is told of entities that give none, ``used`` of the others; notes on bodies replaced
    or dropped are appended to ``notes``; InputError beyond the piece limit."""
    obstacles: list[Obstacle] = []
    for V, F, found in meshes:
        try:
            bodies, said = solid_obstacles(V, F, found, where, scale=scale, threshold=threshold)
        except Skip as reason:
            skip(found, reason)
            continue
        obstacles += bodies
        notes += said
        used(found)
        check(limits, "pieces", sum(len(o.pieces) for o in obstacles), where, "the obstacles' convex pieces")
    return obstacles
