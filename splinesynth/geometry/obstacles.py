"""Obstacles: outlines with holes, their convex pieces, and the packed arrays the kernels read."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.polygon import clean_ring, is_convex, signed_area, turns  # noqa: F401  (re-exported)


@dataclass(frozen=True)
class Obstacle:
    """One obstacle. Planar: outline (m, 2) counter-clockwise, holes (each (h, 2) clockwise), and
    convex pieces (each (p, 2) counter-clockwise) whose union is the obstacle. Solid (3D): outline
    holds the mesh vertices (m, 3), faces its triangles (f, 3) int, and pieces the vertices
    (p, 3) of convex polytopes whose union contains the solid. ``source`` says where it came from
    (entity type and handle, or file and body), ``layer`` its DXF layer."""

    outline: np.ndarray
    holes: tuple[np.ndarray, ...] = ()
    pieces: tuple[np.ndarray, ...] = ()
    source: str = ""
    layer: str = ""
    faces: np.ndarray | None = None

    @classmethod
    def from_mesh(
        cls, vertices: np.ndarray, faces: np.ndarray, pieces: Sequence[np.ndarray], *, source: str = "", layer: str = ""
    ) -> Obstacle:
        """A solid obstacle from its triangle mesh and its convex pieces (vertex sets)."""
        return cls(
            np.asarray(vertices, dtype=float),
            (),
            tuple(np.asarray(p, dtype=float) for p in pieces),
            source,
            layer,
            np.asarray(faces, dtype=np.int64),
        )

    @property
    def dim(self) -> int:
        return int(self.outline.shape[1])

    @classmethod
    def from_polygon(
        cls, outline: np.ndarray | Sequence, holes: Sequence = (), *, source: str = "", layer: str = ""
    ) -> Obstacle:
        """Normalize the rings' orientation and split the polygon into convex pieces."""
        where = source or "obstacle"
        outer = clean_ring(outline, ccw=True, what=where)
        inner = tuple(clean_ring(h, ccw=False, what=f"{where} (hole)") for h in holes)
        for ring, what in [(outer, "outline"), *((h, "hole") for h in inner)]:
            if abs(abs(turns(ring)) - 1.0) > 1e-9:  # a simple ring turns once; this test misses some crossings
                raise InputError(f"{where}: its {what} crosses itself (it turns {turns(ring):.3g} times around)")
        if not inner and is_convex(outer):
            pieces: tuple[np.ndarray, ...] = (outer,)
        else:
            from splinesynth.geometry.decompose import convex_pieces

            pieces = tuple(convex_pieces(outer, inner))
        return cls(outer, inner, pieces, source, layer)

    @property
    def area(self) -> float:
        """Area of a planar obstacle (holes subtracted)."""
        return signed_area(self.outline) + sum(signed_area(h) for h in self.holes)

    @property
    def bounds(self) -> np.ndarray:
        """(2, dim): [[xmin, ymin(, zmin)], [xmax, ymax(, zmax)]]."""
        return np.array([self.outline.min(axis=0), self.outline.max(axis=0)])


@dataclass(frozen=True)
class PackedObstacles:
    """Convex pieces as flat arrays for the numba kernels (built once per problem).

    Planar scenes:
    vertices : (V, 2) -- piece vertices (counter-clockwise).
    normals : (V, 3) -- outward unit normal (nx, ny) and length of the edge from each vertex to
        the next one of its piece.
    piece_start : (P+1,) int -- piece j owns vertices piece_start[j]:piece_start[j+1].

    Solid scenes (3D), the same arrays read as triangles of the pieces' convex hulls:
    vertices : (3T, 3) -- the corners of triangle t in rows 3t, 3t+1, 3t+2, counter-clockwise
        seen from outside.
    normals : (T, 4) -- outward unit normal (nx, ny, nz) and offset h of triangle t's plane
        (n.x = h on it, n.x < h inside the piece).
    piece_start : (P+1,) int -- piece j owns triangles piece_start[j]:piece_start[j+1].

    Both:
    obstacle_start : (O+1,) int -- obstacle i owns pieces obstacle_start[i]:obstacle_start[i+1].
    boxes : (P, 2 dim) -- lower corner then upper corner of each piece grown by the tolerance
        (the cull).
    piece_obstacle : (P,) int -- the obstacle each piece belongs to (non-decreasing).
    grid : (3 dim,) -- a uniform grid over the boxes: lower corner, 1/cell size per axis, cell
        count per axis (2D: x0, y0, 1/w, 1/h, nx, ny).
    cell_start, cell_pieces : (cells+1,), (K,) int -- cell c (x fastest, then y, then z) lists the
        pieces (ascending) whose box overlaps it, so a sample looks only at the pieces of its own
        cell: the spatial index that keeps 1000 scattered pieces about as cheap per sample as 10.
    The tuple types are the same in 2D and 3D, so one compiled kernel serves both.
    """

    vertices: np.ndarray
    normals: np.ndarray
    piece_start: np.ndarray
    obstacle_start: np.ndarray
    boxes: np.ndarray
    piece_obstacle: np.ndarray
    grid: np.ndarray
    cell_start: np.ndarray
    cell_pieces: np.ndarray
    tolerance: float = field(default=0.0)

    @property
    def scene(self) -> tuple:
        """The arrays the cost kernel reads, as one tuple argument."""
        return (
            self.vertices,
            self.normals,
            self.piece_start,
            self.piece_obstacle,
            self.boxes,
            self.grid,
            self.cell_start,
            self.cell_pieces,
        )

    @property
    def n_obstacles(self) -> int:
        return int(self.obstacle_start.size - 1)

    @property
    def dim(self) -> int:
        return int(self.boxes.shape[1] // 2) if self.boxes.shape[0] else int(self.vertices.shape[1])


MAX_CELLS = 1 << 16
CELLS_PER_PIECE = 4


def build_grid(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform grid over the union of the boxes (P, 2 dim) with about CELLS_PER_PIECE cells per
    piece, cells shaped like the boxes' union; each cell lists the pieces whose box overlaps it
    (CSR: cell_start, cell_pieces)."""
    dim = boxes.shape[1] // 2
    if len(boxes) == 0:
        return (np.r_[np.zeros(dim), np.ones(2 * dim)], np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64))
    lo = boxes[:, :dim].min(axis=0)
    hi = boxes[:, dim:].max(axis=0)
    size = np.maximum(hi - lo, 1e-12 * max(1.0, float(np.abs(np.r_[lo, hi]).max())))
    cells = min(MAX_CELLS, CELLS_PER_PIECE * len(boxes))
    side = (np.prod(size) / cells) ** (1.0 / dim)  # a cube cell of the right volume
    counts = np.clip(np.round(size / side), 1, cells).astype(np.int64)
    while np.prod(counts) > MAX_CELLS:  # rounding up a flat layout's axes can overshoot the cap
        side *= 1.1
        counts = np.clip(np.round(size / side), 1, cells).astype(np.int64)
    inv = counts / size
    first = np.clip(np.floor((boxes[:, :dim] - lo) * inv).astype(np.int64), 0, counts - 1)
    last = np.clip(np.floor((boxes[:, dim:] - lo) * inv).astype(np.int64), 0, counts - 1)
    strides = np.cumprod(np.r_[1, counts[:-1]])
    members: list[list[int]] = [[] for _ in range(int(np.prod(counts)))]
    for j in range(len(boxes)):
        ranges = np.meshgrid(*[np.arange(first[j, d], last[j, d] + 1) for d in range(dim)], indexing="ij")
        for cell in np.sort(sum(r.ravel() * strides[d] for d, r in enumerate(ranges))):
            members[int(cell)].append(j)
    cell_start = np.zeros(len(members) + 1, dtype=np.int64)
    cell_start[1:] = np.cumsum([len(m) for m in members])
    cell_pieces = np.asarray([j for m in members for j in m], dtype=np.int64)
    return np.r_[lo, inv, counts.astype(float)], cell_start, cell_pieces


def hull_triangles(points: np.ndarray, where: str = "piece") -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of points (p, 3) as triangles: corners (3T, 3), counter-clockwise seen from
    outside, and planes (T, 4) = outward unit normal, offset. InputError for a flat point set."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(np.asarray(points, dtype=float))
    except (QhullError, ValueError) as exc:
        raise InputError(
            f"{where}: a convex piece has no volume (flat or too few points): "
            f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        ) from None
    tri = hull.points[hull.simplices]  # (T, 3, 3)
    normal = hull.equations[:, :3]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", cross, normal) < 0
    tri[flip] = tri[flip][:, ::-1]
    planes = np.column_stack([normal, -hull.equations[:, 3]])
    return np.ascontiguousarray(tri.reshape(-1, 3)), np.ascontiguousarray(planes)


def _check_convex(obstacles: Sequence[Obstacle], vertices: np.ndarray, piece_start: np.ndarray) -> None:
    """InputError unless every planar piece is a convex counter-clockwise polygon of 3 or more
    finite vertices, turning once around: the kernels' bounds and distances hold only for those
    (a piece given clockwise, self-crossing or with a NaN would be passed over or never bounded)."""
    sizes = np.diff(piece_start)  # >= 3 each (pack_obstacles refused smaller pieces)
    first = np.repeat(piece_start[:-1], sizes)
    at = np.arange(len(vertices))
    nxt = np.where(at + 1 == np.repeat(piece_start[1:], sizes), first, at + 1)
    prv = np.where(at == first, np.repeat(piece_start[1:] - 1, sizes), at - 1)
    a, b = vertices - vertices[prv], vertices[nxt] - vertices
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    turning = np.add.reduceat(np.arctan2(cross, np.einsum("ij,ij->i", a, b)), piece_start[:-1])  # pieces: >= 1
    scale = np.hypot(*a.T) * np.hypot(*b.T)
    left = np.logical_and.reduceat(cross >= -1e-6 * scale, piece_start[:-1])  # a straight vertex, rounded
    bad = ~left | ~(np.abs(turning - 2 * np.pi) < 1e-6)
    bad |= ~np.logical_and.reduceat(np.isfinite(vertices).all(axis=1), piece_start[:-1])
    if bad.any():
        _refuse_piece(obstacles, int(np.flatnonzero(bad)[0]), sizes)


def _refuse_piece(obstacles: Sequence[Obstacle], k: int, sizes: np.ndarray) -> None:
    counts = np.cumsum([len(o.pieces) for o in obstacles])
    owner = int(np.searchsorted(counts, k, side="right"))
    index = k - (int(counts[owner - 1]) if owner else 0)
    where = obstacles[owner].source or f"obstacle {owner + 1}"
    raise InputError(
        f"{where}: convex piece {index + 1} is not a convex counter-clockwise polygon of 3 or more finite "
        f"vertices turning once around ({int(sizes[k])} vertices); Obstacle.from_polygon makes valid pieces"
    )


def pack_obstacles(obstacles: Sequence[Obstacle], tolerance: float, dim: int | None = None) -> PackedObstacles:
    """Flatten the convex pieces of every obstacle; boxes grown by ``tolerance``; the grid.
    Solid obstacles (3D pieces) are packed as their hulls' triangles (see PackedObstacles);
    ``dim`` says which layout an obstacle-free scene gets (default: planar)."""
    solid = any(o.dim == 3 for o in obstacles) or (not obstacles and dim == 3)
    if solid and not all(o.dim == 3 for o in obstacles):
        raise InputError("obstacles: planar and solid obstacles cannot be mixed in one problem")
    verts, normals, piece_start, obstacle_start, boxes = [], [], [0], [0], []
    for obstacle in obstacles:
        for piece in obstacle.pieces:
            if solid:
                corners, planes = hull_triangles(piece, obstacle.source or "obstacle")
                verts.append(corners)
                normals.append(planes)
                piece_start.append(piece_start[-1] + len(planes))
            else:
                edge = np.roll(piece, -1, axis=0) - piece
                length = np.linalg.norm(edge, axis=1)
                if not np.all(length > 0):  # a repeated vertex (a ring given with its closing copy)
                    piece = piece[length > 0]
                    edge = np.roll(piece, -1, axis=0) - piece
                    length = np.linalg.norm(edge, axis=1)
                if len(piece) < 3:
                    _refuse_piece(obstacles, len(piece_start) - 1, np.append(np.diff(piece_start), len(piece)))
                verts.append(piece)
                with np.errstate(invalid="ignore", divide="ignore"):  # a bad piece is refused below
                    normals.append(np.column_stack([edge[:, 1] / length, -edge[:, 0] / length, length]))
                piece_start.append(piece_start[-1] + len(piece))
            boxes.append(np.r_[piece.min(axis=0) - tolerance, piece.max(axis=0) + tolerance])
        obstacle_start.append(obstacle_start[-1] + len(obstacle.pieces))
    dim = 3 if solid else 2
    if not solid and verts:
        _check_convex(obstacles, np.concatenate(verts), np.asarray(piece_start, dtype=np.int64))
    boxes_array = np.asarray(boxes, dtype=float).reshape(-1, 2 * dim)
    grid, cell_start, cell_pieces = build_grid(boxes_array)
    return PackedObstacles(
        vertices=np.ascontiguousarray(np.concatenate(verts) if verts else np.zeros((0, dim))),
        normals=np.ascontiguousarray(np.concatenate(normals) if normals else np.zeros((0, dim + 1))),
        piece_start=np.asarray(piece_start, dtype=np.int64),
        obstacle_start=np.asarray(obstacle_start, dtype=np.int64),
        boxes=boxes_array,
        piece_obstacle=np.repeat(np.arange(len(obstacles), dtype=np.int64), np.diff(obstacle_start)),
        grid=grid,
        cell_start=cell_start,
        cell_pieces=cell_pieces,
        tolerance=float(tolerance),
    )
