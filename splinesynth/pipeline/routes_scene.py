"""Planar route scenes: the obstacles' convex pieces (and an optional keep-in ring) as padded
arrays, their growth by the tolerance, and the vectorized convex predicates that
:mod:`routes` (route classes) and :mod:`routes_widest` (connectivity, widest passage) share.

Growth is conservative. A piece is Minkowski-summed with the regular ``sides``-gon that
circumscribes the disc of radius t (edge normals at angles 2 pi k / sides, so with sides a multiple
of 4 axis-aligned edges stay axis-aligned): the grown piece contains the piece's true t-offset and
lies inside its t / cos(pi / sides)-offset, so no point outside every grown piece is closer than t
to an obstacle. The extra bulge is at most t (1 / cos(pi / sides) - 1), 2.0 % of t for 16 sides.
The growth radius is t + 2 eps (eps = 1e-10 x the scene's size) because the segment test lets a
route graze a grown piece by up to eps: a route accepted by it still keeps more than t.

A keep-in ring (the curve must stay inside it) enters as its edges, each a 2-vertex "piece" owned
by ``KEEP_IN``; grown, they form a closed band whose inside is the usable region (nodes outside the
ring are dropped by the callers).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InputError
from ..geometry.decompose import convex_pieces
from ..geometry.obstacles import Obstacle, PackedObstacles, clean_ring
from ..geometry.polygon import points_inside

KEEP_IN = -1  # owner index of the keep-in ring's edges
SIDES = 16  # default side count of the circumscribed polygon
_EPS = 1e-10  # grazing allowance, relative to the scene's size


@dataclass(frozen=True)
class Convex:
    """P convex polygons padded to V vertices.

    verts : (P, V, 2) counter-clockwise; slots >= count[p] repeat vertex 0, so edge k runs from
        verts[k] to verts[(k + 1) % V] and padded edges have zero length.
    count : (P,) int.  normals : (P, V, 2) outward unit normal of edge k (padded and zero-length
        edges repeat edge 0's).  offsets : (P, V) normal . vertex on edge k.
    lo, hi : (P, 2) bounding boxes.  centers : (P, 2) vertex means (interior points).
    """

    verts: np.ndarray
    count: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    centers: np.ndarray

    @classmethod
    def of(cls, pieces: Sequence[np.ndarray]) -> Convex:
        count = np.array([len(p) for p in pieces], dtype=np.int64)
        n_v = int(count.max(initial=1))
        verts = np.zeros((len(pieces), n_v, 2))
        for j, p in enumerate(pieces):
            verts[j, : len(p)] = p
            verts[j, len(p) :] = p[0]
        edge = np.roll(verts, -1, axis=1) - verts
        length = np.linalg.norm(edge, axis=2)
        normals = np.stack([edge[..., 1], -edge[..., 0]], axis=2) / np.maximum(length, 1e-300)[..., None]
        bad = length <= 1e-14 * np.maximum(np.abs(verts).max(axis=(1, 2)), 1.0)[:, None]
        normals = np.where(bad[..., None], normals[:, :1], normals)
        offsets = np.einsum("pvk,pvk->pv", normals, verts)
        offsets = np.where(bad, offsets[:, :1], offsets)
        centers = verts.sum(axis=1) - (n_v - count)[:, None] * verts[:, 0]
        return cls(
            verts,
            count,
            normals,
            offsets,
            verts.min(axis=1),
            verts.max(axis=1),
            centers / np.maximum(count, 1)[:, None],
        )

    def narrowed(self, width: int) -> Convex:
        """The same pieces padded to ``width`` >= their counts only (views, no copies)."""
        if width >= self.verts.shape[1]:
            return self
        return replace(
            self, verts=self.verts[:, :width], normals=self.normals[:, :width], offsets=self.offsets[:, :width]
        )

    def __len__(self) -> int:
        return int(self.count.size)

    def polygon(self, j: int) -> np.ndarray:
        """Piece j's vertices (count[j], 2)."""
        return self.verts[j, : self.count[j]]


def grow_pieces(pieces: Sequence[np.ndarray], radius: float, sides: int = SIDES) -> list[np.ndarray]:
    """Each convex piece (p, 2, counter-clockwise; 2-vertex segments allowed) Minkowski-summed with
    the regular ``sides``-gon of inradius ``radius`` whose edge normals point at 2 pi k / sides.

    All pieces at once: the sum's edges are the pieces' and the polygon's edges merged by angle
    (one lexsort), its vertices their running sums from the bottom vertex. Returns the grown
    pieces, each (q, 2) counter-clockwise, collinear vertices dropped."""
    if not len(pieces):
        return []
    m = int(sides)
    if m < 3:
        raise InputError(f"the circumscribed polygon needs at least 3 sides, got {m}")
    count = np.array([len(p) for p in pieces], dtype=np.int64)
    pid = np.repeat(np.arange(len(pieces)), count)
    first = np.r_[0, np.cumsum(count)[:-1]]
    verts = np.concatenate([np.asarray(p, dtype=float) for p in pieces])
    nxt = np.arange(len(verts)) + 1
    nxt[first + count - 1] = first
    edges = verts[nxt] - verts
    ang = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), 2 * np.pi)
    # the vertex that starts each piece's run of smallest-angle edges (a piece of a decomposition
    # can have collinear vertices there: the first of the run, the one farthest back along the
    # edges' direction among the vertices extreme across it), plus the polygon's bottom-left vertex
    low = np.repeat(ang[np.lexsort((ang, pid))[first]], count)
    along = verts[:, 0] * np.cos(low) + verts[:, 1] * np.sin(low)
    across = verts[:, 1] * np.cos(low) - verts[:, 0] * np.sin(low)
    size = np.repeat(np.maximum.reduceat(np.abs(verts).max(axis=1), first), count)
    base = np.repeat(np.minimum.reduceat(across, first), count)
    extreme = across <= base + 1e-12 * np.maximum(size, 1e-300)
    start = verts[np.lexsort((along, ~extreme, pid))[first]]
    big = radius / np.cos(np.pi / m)
    phi = -np.pi / 2 - np.pi / m
    start = start + big * np.array([np.cos(phi), np.sin(phi)])
    q_ang = 2 * np.pi * np.arange(m) / m
    q_edge = 2 * radius * np.tan(np.pi / m) * np.column_stack([np.cos(q_ang), np.sin(q_ang)])
    n_p = len(pieces)
    all_pid = np.r_[pid, np.repeat(np.arange(n_p), m)]
    all_ang = np.r_[ang, np.tile(q_ang, n_p)]
    all_src = np.r_[np.zeros(len(ang)), np.ones(n_p * m)]
    all_edge = np.concatenate([edges, np.tile(q_edge, (n_p, 1))])
    order = np.lexsort((all_src, all_ang, all_pid))
    all_edge, all_ang = all_edge[order], all_ang[order]
    gcount = count + m
    gfirst = np.r_[0, np.cumsum(gcount)[:-1]]
    run = np.cumsum(all_edge, axis=0) - all_edge  # sum of the edges before each one
    run -= np.repeat(run[gfirst], gcount, axis=0)
    grown = np.repeat(start, gcount, axis=0) + run
    # drop a vertex between parallel edges or after a (numerically) zero-length edge
    keep = np.ones(len(grown), dtype=bool)
    prev_ang = np.r_[0.0, all_ang[:-1]]
    prev_len = np.r_[1.0, np.linalg.norm(all_edge[:-1], axis=1)]
    tiny = 1e-13 * max(float(np.abs(verts).max()), radius, 1e-300)
    keep[(all_ang - prev_ang <= 1e-10) | (prev_len <= tiny)] = False
    keep[gfirst] = True
    return [g[k] for g, k in zip(np.split(grown, gfirst[1:]), np.split(keep, gfirst[1:]))]


@dataclass(frozen=True)
class RouteScene:
    """The obstacles of one planar problem as route planning sees them.

    pieces : the convex pieces (each (p, 2) counter-clockwise), then the keep-in ring's edges.
    owners : (P,) int -- the obstacle index of each piece; ``KEEP_IN`` (-1) for the keep-in's edges.
    keep_in : (m, 2) counter-clockwise ring or None.  scale : the scene's size (bounding diagonal,
        plus 1e-4 x its largest coordinate); eps = 1e-10 x scale.
    """

    pieces: tuple[np.ndarray, ...]
    owners: np.ndarray
    keep_in: np.ndarray | None
    scale: float
    convex: Convex
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def build(
        cls,
        pieces: Sequence[np.ndarray],
        owners: Sequence[int] | np.ndarray | None = None,
        keep_in: np.ndarray | Sequence | None = None,
    ) -> RouteScene:
        """Validate once: pieces (p, 2) (oriented counter-clockwise here), owners default 0..P-1."""
        pieces = [np.asarray(p, dtype=float).reshape(-1, 2) for p in pieces]
        for j, p in enumerate(pieces):
            if len(p) >= 3 and (np.roll(p[:, 0], -1) * p[:, 1] - p[:, 0] * np.roll(p[:, 1], -1)).sum() > 0:
                pieces[j] = p[::-1].copy()  # clockwise -> counter-clockwise
        owners_arr = np.arange(len(pieces)) if owners is None else np.asarray(owners, dtype=np.int64)
        if owners_arr.shape != (len(pieces),):
            raise InputError(f"owners: expected {len(pieces)} obstacle indices, got shape {owners_arr.shape}")
        ring = None
        if keep_in is not None:
            ring = clean_ring(keep_in, ccw=True, what="keep-in")
            pieces += [np.array([a, b]) for a, b in zip(ring, np.roll(ring, -1, axis=0))]
            owners_arr = np.r_[owners_arr, np.full(len(ring), KEEP_IN)]
        pts = np.concatenate(pieces) if pieces else np.zeros((1, 2))
        size = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
        scale = max(size + 1e-4 * float(np.abs(pts).max()), 1e-300)  # the far-off-origin rounding too
        return cls(tuple(pieces), owners_arr, ring, scale, Convex.of(pieces or [np.zeros((1, 2))]))

    @classmethod
    def from_packed(cls, packed: PackedObstacles, keep_in: np.ndarray | None = None) -> RouteScene:
        """A planar PackedObstacles: piece j is vertices[piece_start[j]:piece_start[j+1]], owned
        by obstacle piece_obstacle[j]."""
        if packed.dim != 2:
            raise InputError("RouteScene needs planar obstacles; use routes3d for solids")
        s = packed.piece_start
        return cls.build([packed.vertices[s[j] : s[j + 1]] for j in range(s.size - 1)], packed.piece_obstacle, keep_in)

    @property
    def n_pieces(self) -> int:
        return len(self.pieces)

    @property
    def eps(self) -> float:
        return _EPS * self.scale

    def grown(self, t: float, sides: int = SIDES) -> Convex:
        """The pieces grown by t (+ 2 eps) with the circumscribed ``sides``-gon (cached)."""
        key = ("grown", float(t), int(sides))
        if key not in self._cache:
            if not t > 0:
                raise InputError(f"tolerance must be > 0, got {t}")
            self._cache[key] = Convex.of(grow_pieces(self.pieces, t + 2 * self.eps, sides))
        return self._cache[key]

    def inside_keep_in(self, points: np.ndarray) -> np.ndarray:
        """(M,) bool: inside the keep-in ring (all True without one); even-odd, vectorized."""
        points = np.atleast_2d(points)
        if self.keep_in is None:
            return np.ones(len(points), dtype=bool)
        a, b = self.keep_in, np.roll(self.keep_in, -1, axis=0)
        x, y = points[:, :1], points[:, 1:2]
        straddle = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            cross_x = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        return (np.sum(straddle & (x < cross_x), axis=1) % 2) == 1


def reachable_scene(obstacles: Sequence[Obstacle], packed: PackedObstacles, ends: np.ndarray) -> RouteScene:
    """The route scene of planar obstacles with every hole that holds neither end filled, and the
    obstacles inside such holes left out: a route between the ends never enters a hole whose rim is
    an obstacle's material, so the route classes and the widest passage are the same, while a plate
    with 120 holes becomes one piece instead of 1,088. Without such holes: ``from_packed(packed)``."""
    ends = np.asarray(ends, dtype=float)[:, :2]
    holds = [[bool(points_inside(ends, [h]).any()) for h in o.holes] for o in obstacles]  # an end, per hole
    closed = [h for o, held in zip(obstacles, holds) for h, has_end in zip(o.holes, held) if not has_end]
    if not closed:
        return RouteScene.from_packed(packed)
    pieces: list[np.ndarray] = []
    owners: list[int] = []
    for index, (obstacle, held) in enumerate(zip(obstacles, holds)):
        if any(points_inside(obstacle.outline, [h]).all() for h in closed):
            continue  # within a sealed hole of another obstacle: out of reach
        if all(held):
            own = list(obstacle.pieces)
        else:
            own = convex_pieces(obstacle.outline, [h for h, has_end in zip(obstacle.holes, held) if has_end])
        pieces += own
        owners += [index] * len(own)
    return RouteScene.build(pieces, owners)


# ----------------------------------------------------------------------------- predicates


def _dot(n: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(M, V): n (M, V, 2) dotted with p (M, 2)."""
    return n[..., 0] * p[:, None, 0] + n[..., 1] * p[:, None, 1]


def pair_dots(n: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(M, A, B): every n[:, a] (M, A, 2) dotted with every v[:, b] (M, B, 2)."""
    return n[:, :, None, 0] * v[:, None, :, 0] + n[:, :, None, 1] * v[:, None, :, 1]


def cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """z of the cross product of 2D vectors (..., 2), broadcasting."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def box_pairs(lo: np.ndarray, hi: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs i < j of boxes (P, 2) whose gap is <= ``gap`` (sort and sweep along x)."""
    order = np.argsort(lo[:, 0], kind="stable")
    lo_s, hi_s = lo[order], hi[order]
    stop = np.searchsorted(lo_s[:, 0], hi_s[:, 0] + gap, side="right")
    n = np.maximum(stop - np.arange(len(order)) - 1, 0)
    a = np.repeat(np.arange(len(order)), n)
    b = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + a + 1
    ygap = np.maximum(lo_s[b, 1] - hi_s[a, 1], lo_s[a, 1] - hi_s[b, 1])
    ok = ygap <= gap
    i, j = order[a[ok]], order[b[ok]]
    return np.minimum(i, j), np.maximum(i, j)


def box_hits(
    lo1: np.ndarray, hi1: np.ndarray, lo2: np.ndarray, hi2: np.ndarray, gap: float = 0.0, chunk: int = 1 << 22
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (a, b) of boxes lo1/hi1 (A, 2) and lo2/hi2 (B, 2) within ``gap`` of each other."""
    out_a, out_b = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
    step = max(1, chunk // max(len(lo2), 1))
    for s in range(0, len(lo1), step):
        l1, h1 = lo1[s : s + step], hi1[s : s + step]
        hit = l1[:, None, 0] <= hi2[None, :, 0] + gap
        hit &= lo2[None, :, 0] <= h1[:, None, 0] + gap
        hit &= l1[:, None, 1] <= hi2[None, :, 1] + gap
        hit &= lo2[None, :, 1] <= h1[:, None, 1] + gap
        a, b = np.nonzero(hit)
        out_a.append(a + s)
        out_b.append(b)
    return np.concatenate(out_a), np.concatenate(out_b)


def point_depths(points: np.ndarray, conv: Convex, pidx: np.ndarray) -> np.ndarray:
    """(M,) depth of points (M, 2) in pieces pidx (M,): min over edges of offset - n . x
    (> 0 inside, the distance to the boundary there; <= 0 outside)."""
    return np.min(conv.offsets[pidx] - _dot(conv.normals[pidx], points), axis=1)


def point_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points (..., 2) to segments a -> b (..., 2) and the nearest points."""
    d = b - a
    den = np.maximum(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1], 1e-300)
    rel = points - a
    u = np.clip((rel[..., 0] * d[..., 0] + rel[..., 1] * d[..., 1]) / den, 0.0, 1.0)
    near = a + u[..., None] * d
    off = points - near
    return np.sqrt(off[..., 0] ** 2 + off[..., 1] ** 2), near


def signed_distances(points: np.ndarray, conv: Convex, pidx: np.ndarray) -> np.ndarray:
    """(M,) exact signed distance of points (M, 2) to pieces pidx (M,), negative inside."""
    depth = point_depths(points, conv, pidx)
    v = conv.verts[pidx]
    dist, _ = point_segment(points[:, None], v, np.roll(v, -1, axis=1))
    return np.where(depth > 0, -depth, dist.min(axis=1))


def segment_gaps(a: np.ndarray, b: np.ndarray, conv: Convex, pidx: np.ndarray) -> np.ndarray:
    """(M,) separating-axis gap of segments a -> b (M, 2) from pieces pidx (M,): the largest
    separation over the pieces' edge normals and the segment's normal; negative means the segment
    enters the piece's interior that deep (exact in 2D: the axes are complete)."""
    n, h = conv.normals[pidx], conv.offsets[pidx]
    gap_piece = np.max(np.minimum(_dot(n, a), _dot(n, b)) - h, axis=1)
    d = b - a
    ns = np.column_stack([d[:, 1], -d[:, 0]]) / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    s = _dot(conv.verts[pidx], ns) - np.sum(a * ns, axis=1)[:, None]
    return np.maximum(gap_piece, np.maximum(s.min(axis=1), -s.max(axis=1)))


def crossings(a: np.ndarray, b: np.ndarray, origin: np.ndarray, direction: np.ndarray, upto: float) -> np.ndarray:
    """Signed crossings of segments a -> b (..., 2) with the segment origin + lam direction,
    0 <= lam <= upto (upto = inf: a ray): +1 when a segment passes from the right of the line to
    its left, -1 the other way, 0 when it misses. Points on the line count as left (half-open), so
    the crossings of a closed polyline sum to its winding difference exactly, degenerate or not."""
    ca = cross2(direction, a - origin)
    cb = cross2(direction, b - origin)
    left_a, left_b = ca >= 0, cb >= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = np.where(left_a != left_b, ca / (ca - cb), 0.0)
    point = a + mu[..., None] * (b - a)
    lam = np.sum((point - origin) * direction, axis=-1) / np.maximum(np.sum(direction * direction, axis=-1), 1e-300)
    hit = (left_a != left_b) & (lam >= 0) & (lam <= upto)
    return np.where(hit, np.where(left_b, 1, -1), 0)
