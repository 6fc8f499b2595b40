"""Closed triangle meshes -> convex polytopes whose union contains the mesh (3D obstacles).

A convex body (its volume equals its hull's to 1e-9 relative) stays one piece: its hull. Any
other goes through CoACD (Wei et al. 2022). CoACD's pieces do not quite cover the mesh: on the
corpus parts their faces sit up to 4e-5 x the mesh's diagonal inside the surface over a third of
it. So the result is made conservative, exactly rather than by sampling points:

1. find what is uncovered: each triangle no single piece holds (a piece's excess is convex, so
   a polygon whose corners are within 1e-9 x the diagonal of a piece lies within that of it) is
   cut by the pieces it meets (convex polygon minus convex polytope); the convex fragments no
   piece covers are what is left. None: done.
2. snap: each piece takes in the part of the surface within a margin of it (the triangles
   clipped to the piece grown by the margin; margins 1e-4, then 1e-3, then 1e-2 x the diagonal
   until nothing is left uncovered). Every piece stays within the margin of CoACD's.
3. cover (if still needed): each leftover fragment's corners join the piece they exceed least,
   whose hull then holds the fragment.

So the union of the pieces contains every point of the surface (to 1e-9 x the diagonal); the
inside is CoACD's (a curve from outside cannot reach it without crossing a piece anyway).

Results are cached on disk (``$SPLINESYNTH_CACHE`` else ``~/.cache/splinesynth``, subfolder
``coacd/``), keyed by a SHA-256 of the mesh arrays, the threshold, these settings and CoACD's
version; each file carries a digest of its arrays, and one that fails it is recomputed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import warnings
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path

import numpy as np

from splinesynth.errors import InputError

# CoACD settings besides the threshold. Its preprocess (a manifold remesh) is off: the meshes
# given here are closed and oriented already, and on the corpus's 780-triangle cylinder it took
# 32 s and its pieces 5.8% more volume than the mesh; off, 3.5 s and 0.01%. Fewer tree-search
# nodes and iterations than CoACD's defaults (20, 150): on the corpus's example012 part 45
# pieces in 4 s instead of 82 in 15 s, with less excess volume (0.79% against 0.91%).
COACD_OPTIONS = {"preprocess_mode": "off", "mcts_nodes": 10, "mcts_iterations": 50, "seed": 0}
COACD_SECONDS = 30.0  # CoACD is stopped after this many seconds plus ... (the corpus's parts: 1-18 s)
COACD_SECONDS_PER_TRIANGLE = 0.02  # ... this many a triangle (40,000 took ~3 min: 20 s + 4.5 ms a triangle)
SNAP_MARGINS = (1e-4, 1e-3, 1e-2)
RELATIVE_TOLERANCE = 1e-9
CACHE_FORMAT = "splinesynth-decompose3d-1"
CHUNK = 4096


def default_cache_dir() -> Path:
    """The cache root: ``$SPLINESYNTH_CACHE`` if set, else ``~/.cache/splinesynth``."""
    root = os.environ.get("SPLINESYNTH_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "splinesynth"


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume of a closed triangle mesh (divergence theorem; > 0 when outward-oriented)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def merge_coincident(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices equal bit for bit made one (in order of first use), the faces renumbered.
    Trimesh's own merge (``process=True``) rounds to 1e-8 in absolute units: on a part drawn in
    metres that moved a corner 0.9e-8 out of the surface, and the certificate came out 9e-9 above
    the true clearance (it is exact for the mesh it is given)."""
    vertices = np.asarray(vertices, dtype=float) + 0.0  # -0.0 and 0.0 are one vertex
    unique, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return unique[order], rank[inverse.reshape(-1)][np.asarray(faces, dtype=np.int64)]


def hull_vertices(points: np.ndarray) -> np.ndarray | None:
    """The vertices (p, 3) of the convex hull of ``points``, or None when the points span no
    volume (flat, collinear or fewer than four)."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.unique(np.asarray(points, dtype=float).reshape(-1, 3), axis=0)
    if len(points) < 4:
        return None
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    return np.ascontiguousarray(points[np.sort(hull.vertices)])


def _planes(piece: np.ndarray, grow: float = 0.0) -> np.ndarray:
    """Outward unit normals and offsets (f, 4) of a piece's hull grown by ``grow``: n.x + d <= 0 inside."""
    from scipy.spatial import ConvexHull

    planes = ConvexHull(piece).equations.copy()
    planes[:, 3] -= grow
    return planes


def _value(points: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """(n,): each point's most violated plane value (its excess; <= 0 inside), in row chunks."""
    out = np.empty(len(points))
    for s in range(0, len(points), CHUNK):
        out[s : s + CHUNK] = (points[s : s + CHUNK] @ planes[:, :3].T + planes[:, 3]).max(axis=1)
    return out


def _excess(points: np.ndarray, planes: Sequence[np.ndarray]) -> np.ndarray:
    """(n, P): each point's excess over each piece."""
    return np.column_stack([_value(points, eq) for eq in planes]) if planes else np.zeros((len(points), 0))


def uncovered_points(points: np.ndarray, pieces: Sequence[np.ndarray], tol: float) -> np.ndarray:
    """(n,) bool: True where a point is farther than ``tol`` outside every piece's convex hull
    (tested against the hull's plane equations), i.e. not inside or on any piece."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pieces):
        return np.ones(len(points), dtype=bool)
    return _excess(points, [_planes(p) for p in pieces]).min(axis=1) > tol


def _clip(poly: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """The part of the convex polygon ``poly`` (m, 3) where n.x + d <= 0 (Sutherland-Hodgman)."""
    value = poly @ plane[:3] + plane[3]
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if value[i] <= 0:
            out.append(poly[i])
        if (value[i] < 0 < value[j]) or (value[j] < 0 < value[i]):
            out.append(poly[i] + value[i] / (value[i] - value[j]) * (poly[j] - poly[i]))
    return np.asarray(out).reshape(-1, 3)


def _clip_to(poly: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """The part of the convex polygon inside the convex polytope with these planes."""
    for k in np.flatnonzero((poly @ planes[:, :3].T + planes[:, 3]).max(axis=0) > 0):
        poly = _clip(poly, planes[k])
        if len(poly) < 3:
            return np.zeros((0, 3))
    return poly


def _subtract(poly: np.ndarray, planes: np.ndarray) -> list[np.ndarray]:
    """The convex polygon minus a convex polytope (its planes), as convex polygons; parts with
    no corner strictly outside the polytope are covered by it and left out."""
    parts, rest = [], poly
    for plane in planes:
        if (rest @ plane[:3] + plane[3]).max() <= 0:
            continue
        outside = _clip(rest, -plane)
        if len(outside) >= 3 and _value(outside, planes).max() > 0:
            parts.append(outside)
        rest = _clip(rest, plane)
        if len(rest) < 3:
            break
    return parts


def _near(faces_lo: np.ndarray, faces_hi: np.ndarray, piece: np.ndarray, grow: float) -> np.ndarray:
    """(f,) bool: the faces whose bounding box meets the piece's, grown by ``grow``."""
    return np.all((faces_lo <= piece.max(axis=0) + grow) & (faces_hi >= piece.min(axis=0) - grow), axis=1)


def snap(pieces: Sequence[np.ndarray], vertices: np.ndarray, faces: np.ndarray, margin: float) -> list[np.ndarray]:
    """Each piece joined by the mesh surface within ``margin`` of it (the triangles clipped to
    the piece grown by ``margin``): closes the thin gaps CoACD leaves between its pieces and the
    surface, and keeps every piece within ``margin`` of what it was."""
    tri = vertices[faces]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    out = []
    for piece in pieces:
        planes = _planes(piece, margin)
        near = _near(lo, hi, piece, margin)
        corner = _value(vertices, planes)[faces]  # (f, 3)
        inside = (corner <= 0).all(axis=1)
        extra = [vertices[np.unique(faces[inside])]]
        extra += [_clip_to(t, planes) for t in tri[near & ~inside]]
        grown = hull_vertices(np.vstack([piece, *extra]))
        out.append(grown if grown is not None else piece)
    return out


def _uncovered_fragments(
    vertices: np.ndarray, faces: np.ndarray, pieces: Sequence[np.ndarray], tol: float
) -> list[np.ndarray]:
    """Convex polygons of the mesh surface farther than ``tol`` outside every piece: each
    triangle no single piece holds is cut by the pieces it meets; what none covers is kept."""
    planes = [_planes(p, tol) for p in pieces]
    held = (_excess(vertices, planes)[faces].max(axis=1) <= 0).any(axis=1)
    tri = vertices[faces[~held]]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    near = np.column_stack([_near(lo, hi, p, tol) for p in pieces])
    fragments = []
    for t, triangle in enumerate(tri):
        pending = [triangle]
        for j in np.flatnonzero(near[t]):
            pending = [part for poly in pending for part in _subtract(poly, planes[j])]
            if not pending:
                break
        fragments.extend(pending)
    return fragments


def cover(
    pieces: Sequence[np.ndarray], vertices: np.ndarray, faces: np.ndarray, tol: float, where: str = "mesh"
) -> list[np.ndarray]:
    """Grow the pieces until their union contains the mesh surface (to ``tol``): each uncovered
    fragment's corners join the piece they exceed least, whose hull then holds the fragment.
    Pieces only grow, so what was covered stays covered. Returns the pieces (hull vertices)."""
    pieces = list(pieces)
    for _ in range(4):
        fragments = _uncovered_fragments(vertices, faces, pieces, tol)
        if not fragments:
            return pieces
        planes = [_planes(p) for p in pieces]
        grow: dict[int, list[np.ndarray]] = {}
        for poly in fragments:
            grow.setdefault(int(_excess(poly, planes).max(axis=0).argmin()), []).append(poly)
        for j, polys in grow.items():
            grown = hull_vertices(np.vstack([pieces[j], *polys]))
            pieces[j] = grown if grown is not None else pieces[j]
    raise InputError(f"{where}: the convex pieces could not be grown to cover the mesh")


def conservative(
    pieces: Sequence[np.ndarray], vertices: np.ndarray, faces: np.ndarray, where: str = "mesh"
) -> list[np.ndarray]:
    """The pieces grown until their union holds the mesh surface: unchanged if it does already;
    else snapped with growing margins (``SNAP_MARGINS`` x the diagonal: each piece stays within
    the margin of what it was), and what is left over covered by ``cover``."""
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    tol = RELATIVE_TOLERANCE * diagonal
    pieces = list(pieces)
    for margin in SNAP_MARGINS:
        if not _uncovered_fragments(vertices, faces, pieces, tol):
            return pieces
        pieces = snap(pieces, vertices, faces, margin * diagonal)
    return cover(pieces, vertices, faces, tol, where)


def _digest(points: np.ndarray, starts: np.ndarray) -> str:
    """SHA-256 of the cached arrays, to tell a damaged cache file."""
    data = np.ascontiguousarray(points, "<f8").tobytes() + np.ascontiguousarray(starts, "<i8").tobytes()
    return hashlib.sha256(data).hexdigest()


def cache_key(vertices: np.ndarray, faces: np.ndarray, threshold: float) -> str:
    """SHA-256 of the mesh arrays, the threshold, this module's settings and CoACD's version."""
    try:
        version = metadata.version("coacd")
    except metadata.PackageNotFoundError:
        version = "unknown"
    digest = hashlib.sha256()
    for array in (np.ascontiguousarray(vertices, dtype="<f8"), np.ascontiguousarray(faces, dtype="<i8")):
        digest.update(repr(array.shape).encode())
        digest.update(array.tobytes())
    settings = [CACHE_FORMAT, float(threshold).hex(), COACD_OPTIONS, SNAP_MARGINS, RELATIVE_TOLERANCE, version]
    digest.update(json.dumps(settings, sort_keys=True).encode())
    return digest.hexdigest()


def _load_cached(path: Path) -> list[np.ndarray] | None:
    """The pieces stored at ``path``, or None if it is missing, unreadable or damaged."""
    try:
        with np.load(path, allow_pickle=False) as data:
            points, starts = np.array(data["points"], dtype=float), np.array(data["starts"], dtype=np.int64)
            stored = str(data["digest"])
        if (
            stored != _digest(points, starts)
            or points.ndim != 2
            or points.shape[1] != 3
            or starts[0] != 0
            or starts[-1] != len(points)
            or np.any(np.diff(starts) < 4)
        ):
            return None
        return [points[s:e] for s, e in zip(starts[:-1], starts[1:])]
    except Exception:
        return None


def _store(path: Path, pieces: Sequence[np.ndarray]) -> None:
    """Write the pieces atomically (a temporary file, then a rename); if the cache cannot be
    written, it is skipped."""
    points = np.concatenate(pieces)
    starts = np.r_[0, np.cumsum([len(p) for p in pieces])].astype(np.int64)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(
            dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp", delete=False
        ) as handle:
            tmp = handle.name
            np.savez(handle, points=points, starts=starts, digest=np.array(_digest(points, starts)))
        os.replace(tmp, path)
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def _coacd_child(send, vertices: np.ndarray, faces: np.ndarray, threshold: float, where: str) -> None:
    """The forked child of :func:`bounded_coacd`: CoACD's pieces, or its InputError, sent back."""
    try:
        send.send(("pieces", run_coacd(vertices, faces, threshold, where)))
    except InputError as exc:
        send.send(("error", str(exc)))
    finally:
        send.close()


def bounded_coacd(
    vertices: np.ndarray, faces: np.ndarray, threshold: float, where: str = "mesh"
) -> list[np.ndarray] | None:
    """:func:`run_coacd` in a forked process, given COACD_SECONDS + COACD_SECONDS_PER_TRIANGLE x
    the triangles; None when it took longer (it was stopped). CoACD never returns on some
    self-intersecting meshes (a 3 x 3 polygon mesh closed both ways, 18 triangles: still running
    after 300 s), and a reader that hangs is worse than a conservative hull."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_coacd_child, args=(send, vertices, faces, threshold, where), daemon=True)
    child.start()
    send.close()
    try:
        limit = COACD_SECONDS + COACD_SECONDS_PER_TRIANGLE * len(faces)
        if not receive.poll(limit):
            return None
        kind, value = receive.recv()
    except EOFError:  # the child died without a word (CoACD crashed)
        raise InputError(f"{where}: the convex decomposition (CoACD) failed: it stopped without a result") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receive.close()
    if kind == "error":
        raise InputError(value)
    return value


def run_coacd(vertices: np.ndarray, faces: np.ndarray, threshold: float, where: str = "mesh") -> list[np.ndarray]:
    """CoACD's pieces as vertex sets (uncached, not made conservative); its errors become InputError."""
    import coacd

    coacd.set_log_level("error")
    try:
        parts = coacd.run_coacd(
            coacd.Mesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)),
            threshold=float(threshold),
            **COACD_OPTIONS,
        )
    except Exception as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{where}: the convex decomposition (CoACD) failed: {reason}") from None
    return [np.asarray(part[0], dtype=float).reshape(-1, 3) for part in parts]


def convex_pieces_3d(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    threshold: float = 0.05,
    cache_dir: Path | None = None,
    cache: bool = True,
    where: str = "mesh",
) -> list[np.ndarray]:
    """Convex pieces (each the (p, 3) vertex set of a convex polytope with volume) whose union
    contains the closed, oriented mesh ``vertices`` (m, 3), ``faces`` (f, 3). ``threshold`` is
    CoACD's concavity limit (smaller: more, tighter pieces); ``cache_dir`` the cache root
    (default: ``default_cache_dir()``), ``cache=False`` for none; ``where`` names the mesh in errors."""
    from scipy.spatial import ConvexHull

    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not 0.0 < threshold <= 1.0:
        raise InputError(f"{where}: the decomposition threshold must be in (0, 1], got {threshold:g}")
    hull = hull_vertices(vertices)
    if hull is None:
        raise InputError(f"{where}: the mesh is flat (no volume)")
    if abs(mesh_volume(vertices, faces)) >= ConvexHull(hull).volume * (1 - RELATIVE_TOLERANCE):
        return [hull]
    path = (
        (Path(cache_dir) if cache_dir is not None else default_cache_dir())
        / "coacd"
        / f"{cache_key(vertices, faces, threshold)}.npz"
    )
    cached = _load_cached(path) if cache else None
    if cached is not None:
        return cached
    logging.getLogger(__name__).info(f"decomposing {where} ({len(faces):,} triangles) with CoACD ...")
    parts = bounded_coacd(vertices, faces, threshold, where)
    if parts is None:
        limit = COACD_SECONDS + COACD_SECONDS_PER_TRIANGLE * len(faces)
        warnings.warn(
            f"{where}: the convex decomposition (CoACD) did not finish in {limit:.0f} s (a self-intersecting "
            "mesh?): taken as its convex hull",
            UserWarning,
            stacklevel=2,
        )
        return [hull]
    pieces = [p for p in (hull_vertices(r) for r in parts) if p is not None]
    pieces = conservative(pieces or [hull], vertices, faces, where)
    if cache:
        _store(path, pieces)
    return pieces
