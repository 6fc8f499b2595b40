"""Read solid obstacles from triangle meshes: STL (ASCII or binary, also binary files whose
header begins with "solid"), and OBJ, PLY and OFF, all through trimesh.

A file may hold several bodies: its triangles are split by edge connectivity (after merging
the vertices that are equal bit for bit: no tolerance, which would move material), and each body
becomes one obstacle with its convex pieces
(``geometry.decompose3d``). Every body is taken conservatively, so the obstacle always contains it:

- closed and oriented (watertight; inconsistent winding is repaired, inside-out bodies turned):
  decomposed into convex pieces whose union contains it;
- not watertight (open, holes, non-manifold edges): its convex hull, with a note;
- flat (no volume: a lone triangle, a sheet; every body of a triangle soup): the flat bodies of
  a file are taken together as one obstacle, their joint convex hull, with a note; if that hull
  is flat too (all of them in one plane), the file is refused (a plane cannot be an obstacle).

A body nested in another (a cavity's wall) is an obstacle of its own, inside the other: the
cavity is read filled (conservative), with a note when the two are wound opposite ways.
Bad input is an InputError whose one-line message starts with the file's path: a missing,
unreadable, malformed or empty file, no triangles, NaN or infinite coordinates, or a size,
vertex or piece count over ``[limits]``. STL carries no units: lengths are "unitless".
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.decompose3d import convex_pieces_3d, hull_vertices, merge_coincident
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.io.readers import MESH_SUFFIXES, Scene
from splinesynth.model.settings import LimitsSettings, check

SUFFIXES = MESH_SUFFIXES  # the extensions registered for this reader in io/readers.py


@dataclass(frozen=True)
class Solids:
    """The solid obstacles of a mesh file: one per body, with the notes the CLI prints (bodies
    taken as their hull, and why), the decomposition time in seconds and the bounds (2, 3)."""

    obstacles: tuple[Obstacle, ...]
    source: str
    units: str = "unitless"
    notes: tuple[str, ...] = ()
    seconds: float = 0.0
    bounds: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _check_stl_size(path: Path, size: int, where: str) -> None:
    """InputError for a truncated (or padded) binary STL: its size must be 84 + 50 x the triangle
    count in its header. A file that starts with "solid" and misses that size is read as ASCII."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(84)
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None
    if len(head) < 84:
        if not head.lstrip().lower().startswith(b"solid"):
            raise InputError(f"{where}: not an STL file (shorter than the 84-byte binary header)")
        return
    count = int.from_bytes(head[80:84], "little")
    if size != 84 + 50 * count and not head.lstrip().lower().startswith(b"solid"):
        raise InputError(
            f"{where}: truncated or damaged binary STL: its header says {count} triangles "
            f"({84 + 50 * count} bytes), the file has {size} bytes"
        )


def _load(path: Path, where: str):
    """The file's triangles as one unprocessed trimesh.Trimesh; trimesh's errors and log lines
    become one InputError."""
    import trimesh

    logger = logging.getLogger("trimesh")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        mesh = trimesh.load(str(path), file_type=path.suffix.lower()[1:], force="mesh", process=False)
    except Exception as exc:
        reason = "not text of that format" if isinstance(exc, (ImportError, UnicodeError)) else _first_line(exc)
        raise InputError(f"{where}: not a readable {path.suffix.lower()[1:].upper()} file ({reason})") from None
    finally:
        logger.setLevel(level)
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{where}: no triangles in the file")
    return mesh


def _mesh(path: Path, where: str, limits: LimitsSettings):
    """The file's mesh, checked (triangles present, indices valid, coordinates finite, vertices
    within the limit), vertices equal bit for bit merged (no tolerance: a merge moves material)."""
    import trimesh

    mesh = _load(path, where)
    vertices, faces = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)
    if faces.size == 0:
        raise InputError(f"{where}: no triangles in the file")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"{where}: a face refers to a vertex that does not exist")
    if not np.all(np.isfinite(vertices[faces])):
        raise InputError(f"{where}: coordinates hold NaN or infinite values")
    merged = trimesh.Trimesh(*merge_coincident(vertices, faces), process=False)
    check(limits, "vertices", len(merged.vertices), where, "mesh vertices")
    return merged


def _consistent_faces(faces: np.ndarray, pairs: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The faces of one connected body with some reversed so that every pair of neighbours runs
    their shared edge in opposite directions (a breadth-first walk from face 0; trimesh's own
    repair needs networkx, which is not a dependency)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    def forward(rows: np.ndarray) -> np.ndarray:
        return np.any([(rows[:, i] == edges[:, 0]) & (rows[:, (i + 1) % 3] == edges[:, 1]) for i in range(3)], axis=0)

    same = forward(faces[pairs[:, 0]]) == forward(faces[pairs[:, 1]])  # a pair that disagrees
    n = len(faces)
    graph = coo_matrix((same.astype(float) + 1.0, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)
    order, parent = breadth_first_order(graph, 0, directed=False, return_predecessors=True)
    disagree = np.asarray(graph[parent[order[1:]], order[1:]]).ravel() == 2.0
    flip = np.zeros(n, dtype=bool)
    for face, differs in zip(order[1:], disagree):
        flip[face] = flip[parent[face]] ^ differs
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out


def _closed(body):
    """(the body watertight, consistently wound and oriented outward, whether it had to be
    turned), repaired if need be, or None when it is not watertight or cannot be wound consistently."""
    import trimesh

    if not body.is_watertight:
        return None
    if not body.is_winding_consistent:
        faces = _consistent_faces(np.asarray(body.faces), body.face_adjacency, body.face_adjacency_edges)
        body = trimesh.Trimesh(body.vertices, faces, process=False)
        if not body.is_winding_consistent:
            return None
    turned = bool(body.volume < 0)
    if turned:
        body.invert()
    return body, turned


def _winding(vertices: np.ndarray, faces: np.ndarray, point: np.ndarray) -> float:
    """The closed mesh's winding number about the point (solid angles summed, van Oosterom and
    Strackee): +-1 inside, 0 outside."""
    a, b, c = (vertices[faces[:, k]] - point for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    top = np.einsum("ij,ij->i", a, np.cross(b, c))
    under = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
    under += np.einsum("ij,ij->i", b, c) * la
    return float(2.0 * np.arctan2(top, under).sum() / (4.0 * np.pi))


def _cavity_notes(closed: dict[int, tuple[Any, bool]], where: str) -> list[str]:
    """A note for each closed body inside another (one of its vertices is, by winding number)
    wound the other way round: the wall of a cavity. Each body is read as a solid of its own, so
    a hollow solid is read filled and no route can run inside its cavity (conservative, but said)."""
    notes = []
    wound = {flag: [(j, body) for j, (body, turned) in closed.items() if turned == flag] for flag in (False, True)}
    for i, (inner, turned) in closed.items():
        for j, outer in wound[not turned]:  # only bodies wound the other way (none, mostly: no pairs)
            (lo, hi), (olo, ohi) = inner.bounds, outer.bounds
            if not (np.all(lo >= olo) and np.all(hi <= ohi)):
                continue
            point = np.asarray(inner.vertices[0], dtype=float)
            if abs(_winding(np.asarray(outer.vertices), np.asarray(outer.faces), point)) > 0.5:
                notes.append(
                    f"{where}: body {i} lies inside body {j} and is wound the other way round: the wall of a "
                    f"cavity? Each body is read as a solid, so the cavity is read filled and no route runs inside it"
                )
                break
    return notes


def _flat_obstacle(bodies: list, flat: list[int], where: str) -> tuple[Obstacle, str]:
    """The flat bodies of a file as one obstacle, their joint convex hull, and the note saying so;
    InputError when that hull is flat too."""
    vertices = np.vstack([bodies[i].vertices for i in flat])
    offsets = np.cumsum([0] + [len(bodies[i].vertices) for i in flat[:-1]])
    faces = np.vstack([bodies[i].faces + o for i, o in zip(flat, offsets)])
    listed = ", ".join(map(str, flat)) if len(flat) <= 4 else f"{flat[0]}, {flat[1]}, ..., {flat[-1]}"
    named = f"body {flat[0]} is" if len(flat) == 1 else f"{len(flat)} bodies ({listed}) are"
    hull = hull_vertices(vertices)
    if hull is None:
        raise InputError(f"{where}: {named} flat (no volume) and in one plane: not an obstacle")
    note = f"{where}: {named} flat (no volume, a triangle soup or sheets): taken together as their convex hull"
    return Obstacle.from_mesh(vertices, faces, [hull], source=f"{where}: flat bodies {listed}"), note


def read_solids(
    path, *, threshold: float = 0.05, cache: bool = True, limits: LimitsSettings = LimitsSettings()
) -> Solids:
    """The solid obstacles of a mesh file (see the module docstring for the policy on open and
    flat bodies). ``threshold`` is CoACD's concavity limit for nonconvex bodies; ``cache`` keeps
    their decompositions on disk (``geometry.decompose3d``)."""
    where = str(path)
    file = Path(path)
    if file.suffix.lower() not in SUFFIXES:
        raise InputError(f"{where}: not a mesh file (expected one of {', '.join(SUFFIXES)})")
    if not 0.0 < threshold <= 1.0:
        raise InputError(f"{where}: the decomposition threshold must be in (0, 1], got {threshold:g}")
    try:
        size = file.stat().st_size
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None
    if not file.is_file():
        raise InputError(f"{where}: not a file")
    check(limits, "file_size", size, where, "bytes")
    if size == 0:
        raise InputError(f"{where}: the file is empty")
    if file.suffix.lower() == ".stl":
        _check_stl_size(file, size, where)
    mesh = _mesh(file, where, limits)
    bodies = list(mesh.split(only_watertight=False, repair=False, engine="scipy"))
    check(limits, "pieces", len(bodies), where, "bodies")
    obstacles, notes, flat = [], [], []
    closed_bodies: dict[int, tuple[Any, bool]] = {}  # the closed bodies and whether they were turned
    start = time.perf_counter()
    for i, body in enumerate(bodies):
        label = f"{where}: body {i}"
        hull = hull_vertices(body.vertices)
        if hull is None:
            flat.append(i)
            continue
        closed = _closed(body)
        if closed is not None:
            body, turned = closed
            closed_bodies[i] = (body, turned)
            pieces = convex_pieces_3d(body.vertices, body.faces, threshold=threshold, cache=cache, where=label)
        else:
            pieces = [hull]
            notes.append(f"{label} is not watertight (open, holed or non-manifold): taken as its convex hull")
        obstacles.append(Obstacle.from_mesh(body.vertices, body.faces, pieces, source=label))
        check(limits, "pieces", sum(len(o.pieces) for o in obstacles), where, "convex pieces")
    notes += _cavity_notes(closed_bodies, where)
    if flat:
        obstacle, note = _flat_obstacle(bodies, flat, where)
        obstacles.append(obstacle)
        notes.append(note)
    return Solids(
        obstacles=tuple(obstacles),
        source=where,
        notes=tuple(notes),
        seconds=time.perf_counter() - start,
        bounds=np.array(mesh.bounds, dtype=float),
    )


def refuse_keep_in(path: Path | str, options: dict) -> None:
    """InputError when a keep-in layer is asked for a mesh (``synth``, ``batch`` and ``inspect``)."""
    if options.get("keep_in_layer"):
        raise InputError(
            f"{path}: a keep-in layer ({options['keep_in_layer']}) needs a DXF drawing: a mesh has no layers, "
            "and a keep-in in space is not supported"
        )


def read_scene(path: Path, options: dict, limits: LimitsSettings) -> Scene:
    """The reader registry's entry (io/readers.py): the solids of a mesh file, its notes to be
    shown, and the units ``--units`` names (a mesh has none of its own). A keep-in layer is refused:
    a mesh has no layers, and a constraint dropped without a word would be worse than none."""
    refuse_keep_in(path, options)
    solids = read_solids(path, limits=limits, **{k: options[k] for k in ("threshold",) if k in options})
    return Scene(solids.obstacles, None, options.get("units") or solids.units, None, solids.notes)
