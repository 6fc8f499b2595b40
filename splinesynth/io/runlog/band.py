"""The outer edge of a planar obstacle's tolerance band (``world/obstacles/band`` in the run log) and
the rounded offsets of rings that it and the PNG preview's band are made of; and every planar
obstacle's strips as the run log draws them (:func:`obstacle_strips`).

Plain numpy geometry (no rerun), vectorized over every ring of a drawing at once so that a sheet of a
thousand pieces costs milliseconds. The band's edge is the set of points at distance t from the
obstacle: each ring of the obstacle (outline and holes) shifted out by t, with round arcs at its
convex corners, minus the parts that come closer than t to another edge of the same obstacle (found
through a grid of cells about 3t wide, so each point meets only the few edges near it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from splinesynth.geometry.obstacles import Obstacle

BAND_ARC_STEP = np.pi / 16  # the run log's corner arcs (the preview draws finer ones)
MAX_EDGE_POINTS = 100_000  # points along the shifted edges of a drawing (more when t is tiny: coarser)
CUT = 1 - 1e-6  # a point closer than CUT * t to another edge is inside the band


class Strips(NamedTuple):
    """Line strips end to end: their points (M, d) and each strip's length (S,), the form a run log
    takes them in (one arrow array); :meth:`as_list` splits them."""

    points: np.ndarray
    lengths: np.ndarray

    def as_list(self) -> list[np.ndarray]:
        return np.split(self.points, np.cumsum(self.lengths)[:-1]) if len(self.lengths) else []


def closed_rings(rings: Sequence[np.ndarray]) -> Strips:
    """Each ring (m, d) with its first point repeated at the end, all in one gather (a thousand
    rings cost a millisecond, not one ``vstack`` each)."""
    if not len(rings):
        return Strips(np.empty((0, 2)), np.zeros(0, dtype=np.int64))
    counts = np.array([len(r) for r in rings], dtype=np.int64)
    starts = np.cumsum(counts) - counts
    return Strips(np.concatenate(rings)[_closing(starts, counts)], counts + 1)


def _closing(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The indexes of rings (first index and count each) with each ring's first index repeated at its end."""
    local = _expand(np.zeros(len(counts), dtype=np.int64), counts + 1)
    ring = np.repeat(np.arange(len(counts)), counts + 1)
    return starts[ring] + local % counts[ring]


class Rings(NamedTuple):
    """Rings packed end to end, each with the material on its left (outlines counter-clockwise,
    holes clockwise): vertices (N, 2), each ring's first vertex index and count (R,), and the next
    vertex of every vertex within its ring (N,)."""

    vertices: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    following: np.ndarray


def pack_rings(rings: Sequence[np.ndarray], counter_clockwise: Sequence[bool]) -> tuple[Rings, np.ndarray]:
    """Pack rings (each (m, 2+)), each turned to run counter-clockwise or clockwise as asked,
    without repeated consecutive vertices; rings of fewer than two distinct vertices are left out.
    Returns the rings and the indexes (R,) of those kept."""
    counts = np.array([len(r) for r in rings], dtype=np.int64)
    index = np.flatnonzero(counts > 0)
    vertices = (
        np.concatenate([np.asarray(rings[i], dtype=float)[:, :2] for i in index.tolist()])
        if len(index)
        else np.empty((0, 2))
    )
    counts = counts[index]
    starts, following, owner, local = _links(counts)
    repeated = np.all(vertices == vertices[following], axis=1) & (counts[owner] > 1)
    if repeated.any() or (len(counts) and counts.min() < 2):
        vertices, counts = vertices[~repeated], np.bincount(owner[~repeated], minlength=len(counts))
        keep = counts >= 2
        vertices, index, counts = vertices[np.repeat(keep, counts)], index[keep], counts[keep]
        starts, following, owner, local = _links(counts)
    cross = vertices[:, 0] * vertices[following, 1] - vertices[following, 0] * vertices[:, 1]
    wanted = np.asarray(counter_clockwise, dtype=bool)[index]
    flip = (np.add.reduceat(cross, starts) > 0) != wanted if len(counts) else np.zeros(0, dtype=bool)
    if flip.any():
        reverse = flip[owner]
        vertices = vertices[np.where(reverse, starts[owner] + counts[owner] - 1 - local, np.arange(len(vertices)))]
    return Rings(vertices, starts, counts, following), index


def _links(counts: np.ndarray):
    """For rings of ``counts`` vertices end to end: their starts, each vertex's next vertex within
    its ring, its ring and its place in the ring."""
    starts = np.cumsum(counts) - counts
    owner = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(int(counts.sum())) - starts[owner]
    return starts, starts[owner] + (local + 1) % counts[owner], owner, local


class Offsets(NamedTuple):
    """Points (M, 2) of shifted rings in order and each ring's first point index and count (R,).
    For every point: the edges whose distance to it is at least the offset by construction (M, 3:
    its own edge, and the neighbours across convex corners; -1 for none), the vertex it was made
    from (M,) and its angle around that vertex (M,; nan for the points along edges)."""

    points: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    own_edges: np.ndarray
    vertex: np.ndarray
    angle: np.ndarray


def offsets(rings: Rings, distance: float, arc_step: float, spacing: np.ndarray | None = None) -> Offsets:
    """Every ring shifted out (to its right) by ``distance``.

    Per vertex an arc of radius ``distance`` around it from the incoming edge's normal to the
    outgoing one, turning the short way (outward at convex corners; at reflex corners inward, where
    the band cut drops it), chords at most ``arc_step`` radians; then, with ``spacing`` (R,),
    points along the shifted outgoing edge at most that far apart, at least its midpoint (an
    edge's ends may both be cut at reflex corners; inf: none)."""
    v, following = rings.vertices, rings.following
    edges = v[following] - v
    lengths = np.linalg.norm(edges, axis=1)
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / lengths[:, None]
    preceding = np.empty_like(following)
    preceding[following] = np.arange(len(v))
    angle_out = np.arctan2(normals[:, 1], normals[:, 0])
    angle_in = angle_out[preceding]
    sweep = (angle_out - angle_in + np.pi) % (2 * np.pi) - np.pi  # in [-pi, pi)
    sweep[sweep <= -np.pi + 1e-12] = np.pi  # a reversal (the end of a two-vertex ring) turns outward
    arcs = np.ceil(np.abs(sweep) / arc_step).astype(np.int64) + 1
    if spacing is None:
        along = np.zeros(len(v), dtype=np.int64)
    else:
        owner = np.repeat(np.arange(len(rings.counts)), rings.counts)
        along = np.maximum(np.ceil(lengths / spacing[owner]).astype(np.int64) - 1, np.isfinite(spacing[owner]))
    sizes = arcs + along
    vertex = np.repeat(np.arange(len(v)), sizes)
    position = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    arc = arcs[vertex]
    theta = angle_in[vertex] + sweep[vertex] * np.where(arc > 1, position / np.maximum(arc - 1, 1), 0.0)
    on_arc = v[vertex] + distance * np.column_stack([np.cos(theta), np.sin(theta)])
    step = (position - arc + 1) / (along[vertex] + 1)
    on_edge = v[vertex] + distance * normals[vertex] + step[:, None] * edges[vertex]
    arc_point = position < arc
    points = np.where(arc_point[:, None], on_arc, on_edge)
    counts = np.add.reduceat(sizes, rings.starts)
    convex = sweep >= 0
    none = np.full(len(vertex), -1, dtype=np.int64)
    before = np.where(convex[vertex], preceding[vertex], -1)
    after = np.where(~arc_point & convex[following[vertex]], following[vertex], -1)
    own = np.column_stack([np.where(arc_point & ~convex[vertex], none, vertex), before, after])
    angle = np.where(arc_point, theta, np.nan)
    return Offsets(points, np.cumsum(counts) - counts, counts, own, vertex, angle)


def offset_rings(pieces: Sequence[np.ndarray], distance: float, arc_step: float) -> list[np.ndarray]:
    """The boundary of ``piece ⊕ disk(distance)`` of each convex piece (m, 2), counter-clockwise:
    edges pushed out along their normals, joined by arcs around the vertices (chords at most
    ``arc_step`` radians). A piece of one distinct point gives a circle; an empty one is left out."""
    packed, index = pack_rings(pieces, [True] * len(pieces))
    out: dict[int, np.ndarray] = {}
    if len(index):
        points, starts, counts = offsets(packed, distance, arc_step)[:3]
        out = {int(i): points[s : s + c] for i, s, c in zip(index, starts, counts)}
    theta = np.arange(0.0, 2 * np.pi, arc_step)
    for i, piece in enumerate(pieces):
        if i not in out and len(piece):
            out[i] = np.asarray(piece, dtype=float)[0, :2] + distance * np.column_stack([np.cos(theta), np.sin(theta)])
    return [out[i] for i in sorted(out)]


def band_strips(obstacle: Obstacle, tolerance: float) -> list[np.ndarray]:
    """The outer edge of the tolerance band of one planar obstacle: the points at distance
    ``tolerance`` from it, as open or closed strips (m, 2)."""
    return obstacle_band_strips([obstacle], tolerance)[0].as_list()


def obstacle_band_strips(obstacles: Sequence[Obstacle], tolerance: float) -> tuple[Strips, np.ndarray]:
    """The band edges of many planar obstacles at once: the strips (ring by ring, in obstacle
    order) and the obstacle index of each (S,). A ring is cut only by edges of its own obstacle,
    so the bands of two obstacles may cross."""
    rings = [ring for obstacle in obstacles for ring in (obstacle.outline, *obstacle.holes)]
    ccw = [j == 0 for obstacle in obstacles for j in range(1 + len(obstacle.holes))]
    of = np.repeat(np.arange(len(obstacles)), [1 + len(o.holes) for o in obstacles])
    packed, index = pack_rings(rings, ccw) if rings else (None, np.zeros(0, dtype=np.int64))
    if packed is None or not len(index) or tolerance <= 0:
        return Strips(np.empty((0, 2)), np.zeros(0, dtype=np.int64)), np.zeros(0, dtype=np.int64)
    group = of[index]
    edges = packed.vertices[packed.following] - packed.vertices
    spacing = max(tolerance / 2, float(np.linalg.norm(edges, axis=1).sum()) / MAX_EDGE_POINTS)
    # a lone convex ring (a convex obstacle without holes) cannot be cut: no points along its edges
    # and no distances; the others get points along their edges, where cuts can fall
    turns = edges[packed.following]  # the edge after each edge
    left = edges[:, 0] * turns[:, 1] - edges[:, 1] * turns[:, 0] >= 0
    lone = np.bincount(group, minlength=len(obstacles))[group] == 1
    convex = np.logical_and.reduceat(left, packed.starts) & lone
    shifted = offsets(packed, tolerance, BAND_ARC_STEP, np.where(convex, np.inf, spacing))
    points, starts, counts = shifted.points, shifted.starts, shifted.counts
    owner = np.repeat(group, counts)

    ask = np.flatnonzero(np.repeat(~convex, counts))
    if not len(ask):  # every ring whole
        return Strips(points[_closing(starts, counts)], counts + 1), group
    reach = tolerance + spacing  # a point next to a cut one is within this of the edge that cuts
    grid = EdgeGrid(packed.vertices, edges, np.repeat(group, packed.counts), reach, points)

    def distance(at: np.ndarray, rows: np.ndarray, own: np.ndarray) -> np.ndarray:
        return grid.distance(at, owner[rows], own)

    dist = np.full(len(points), np.inf)
    dist[ask] = distance(points[ask], ask, shifted.own_edges[ask])
    keep = dist >= tolerance * CUT
    ring = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(len(points)) - starts[ring]
    after = starts[ring] + (local + 1) % counts[ring]
    before = starts[ring] + (local - 1) % counts[ring]
    first, last = np.flatnonzero(keep & ~keep[before]), np.flatnonzero(keep & ~keep[after])
    ends = _crossings(shifted, packed, np.r_[first, last], np.r_[before[first], after[last]], dist, distance, tolerance)
    return _assemble(points, starts, counts, keep, first, last, ends, group)


def obstacle_strips(problem: Any) -> dict[str, tuple[Strips, list[str]]]:
    """Every planar obstacle of ``problem`` as the run log draws it: its outline and holes
    (closed), its convex pieces and its band's edge (at ``[cost] tolerance``), each kind as one
    :class:`Strips` with a label per strip (``index: source``, the obstacle it belongs to)."""
    planar = [(i, o) for i, o in enumerate(problem.obstacles) if o.dim == 2]
    names = [f"{i}: {o.source}" if o.source else str(i) for i, o in planar]
    rings = [(name, r) for name, (_, o) in zip(names, planar) for r in (o.outline, *o.holes)]
    pieces = [(name, p) for name, (_, o) in zip(names, planar) for p in o.pieces if np.ndim(p) == 2 and len(p) >= 3]
    out = {
        key: (closed_rings([r for _, r in items]), [name for name, _ in items])
        for key, items in (("outlines", rings), ("pieces", pieces))
    }
    band, owners = obstacle_band_strips([o for _, o in planar], float(problem.cost.tolerance))
    out["band"] = (band, [names[k] for k in owners.tolist()])
    return out


def _assemble(points, starts, counts, keep, first, last, ends, group) -> tuple[Strips, np.ndarray]:
    """The strips of every ring in ring order: a ring kept whole, closed; else each run of kept
    points from one of ``first`` to its end among ``last`` (wrapping round the ring's end), between
    its entry and exit crossings (``ends``: the entries of ``first``, then the exits of ``last``);
    and the obstacle of each strip."""
    ring = np.repeat(np.arange(len(counts)), counts)
    whole = np.flatnonzero(np.logical_and.reduceat(keep, starts))
    run_ring = ring[first]
    end = first
    if len(first):  # each run ends at the next end in its ring, or wraps round to the ring's first end
        later = np.searchsorted(last, first)
        near = last[np.minimum(later, len(last) - 1)]
        same = (later < len(last)) & (ring[near] == run_ring)
        end = np.where(same, near, last[np.searchsorted(last, starts[run_ring])])
    body = (end - first) % counts[run_ring] + 1
    pool = np.vstack([points, ends])  # crossings after the points: entry k at M + k, exit j at M + K + j
    step = _expand(np.zeros(len(first), dtype=np.int64), body)
    inside = np.repeat(starts[run_ring], body) + (np.repeat(first - starts[run_ring], body) + step) % np.repeat(
        counts[run_ring], body
    )
    runs = np.empty(int(body.sum()) + 2 * len(first), dtype=np.int64)  # per run: entry, body, exit
    run_start = np.cumsum(body + 2) - (body + 2)
    runs[run_start] = len(points) + np.arange(len(first))
    runs[run_start + body + 1] = len(points) + len(first) + np.searchsorted(last, end)
    runs[np.repeat(run_start + 1, body) + step] = inside
    index = np.concatenate([runs, _closing(starts[whole], counts[whole])])
    lengths = np.concatenate([body + 2, counts[whole] + 1])
    order = np.argsort(np.concatenate([first, starts[whole]]), kind="stable")  # ring order, runs in order
    gather = index[_expand((np.cumsum(lengths) - lengths)[order], lengths[order])]
    return Strips(pool[gather], lengths[order]), group[np.concatenate([run_ring, whole])[order]]


def _crossings(shifted: Offsets, packed: Rings, kept, cut, dist, distance, tolerance: float, rounds: int = 8):
    """Where the band edge crosses from each kept point to its cut neighbour (K, 2): the point
    between them (on the arc when both lie on one corner's arc, else on the segment) whose
    distance to the cutting edges is the tolerance, by regula falsi (Illinois) from the straight
    interpolation of the two distances."""
    if not len(kept):
        return np.empty((0, 2))
    p, q = shifted.points[kept], shifted.points[cut]
    arc = (shifted.vertex[kept] == shifted.vertex[cut]) & np.isfinite(shifted.angle[kept] + shifted.angle[cut])
    centre = packed.vertices[shifted.vertex[kept]]
    a0, a1 = shifted.angle[kept], shifted.angle[cut]
    own = np.column_stack([shifted.own_edges[kept], shifted.own_edges[cut]])

    def at(f: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The points at fractions ``f`` of the way from the kept points ``rows`` to their neighbours."""
        theta = a0[rows] + f * (a1[rows] - a0[rows])
        on_arc = centre[rows] + tolerance * np.column_stack([np.cos(theta), np.sin(theta)])
        return np.where(arc[rows, None], on_arc, p[rows] + f[:, None] * (q[rows] - p[rows]))

    lo, hi = np.zeros(len(kept)), np.ones(len(kept))
    g_lo, g_hi = dist[kept] - tolerance, dist[cut] - tolerance
    g_lo = np.where(np.isfinite(g_lo), g_lo, tolerance)
    side = np.zeros(len(kept), dtype=np.int8)
    active = np.arange(len(kept))
    for _ in range(rounds):  # only the crossings not yet within 1e-9 t of the band edge
        a = active
        f = lo[a] + (hi[a] - lo[a]) * np.where(g_lo[a] > g_hi[a], g_lo[a] / np.maximum(g_lo[a] - g_hi[a], 1e-300), 0.5)
        g = np.minimum(distance(at(f, a), kept[a], own[a]) - tolerance, tolerance)
        outside = g >= 0
        g_lo[a] = np.where(outside, g, np.where(side[a] == -1, g_lo[a] / 2, g_lo[a]))
        g_hi[a] = np.where(outside, np.where(side[a] == 1, g_hi[a] / 2, g_hi[a]), g)
        lo[a], hi[a] = np.where(outside, f, lo[a]), np.where(outside, hi[a], f)
        side[a] = np.where(outside, 1, -1)
        done = np.abs(g) <= 1e-9 * tolerance
        lo[a[done]] = f[done]  # on the band edge (either side of it): the crossing
        active = a[~done]
        if not len(active):
            break
    return at(lo)


class EdgeGrid:
    """Segments ``starts + [0, 1] * edges`` (E, 2), each with an owner (E,), filed in a grid so that
    the distance from a point to the segments of its owner within ``reach`` costs a few segments.

    The segments are split into parts no longer than a cell (2 * reach wide), each part filed under
    the cells its box grown by ``reach`` meets (at most 3 x 3); a point meets the parts filed under
    its own cell. ``around`` (M, 2) are points the grid must cover besides the segments."""

    def __init__(self, starts, edges, owner, reach: float, around: np.ndarray) -> None:
        self.cell = cell = 2.0 * reach
        parts = np.maximum(np.ceil(np.linalg.norm(edges, axis=1) / cell).astype(np.int64), 1)
        self.edge = edge = np.repeat(np.arange(len(edges)), parts)
        k = _expand(np.zeros(len(parts), dtype=np.int64), parts)
        self.a = starts[edge] + (k / parts[edge])[:, None] * edges[edge]
        self.b = starts[edge] + ((k + 1) / parts[edge])[:, None] * edges[edge]
        low, high = np.minimum(self.a, self.b), np.maximum(self.a, self.b)
        self.origin = np.minimum(around.min(axis=0), low.min(axis=0)) - 2 * cell
        lo = np.floor((low - reach - self.origin) / cell).astype(np.int64)
        hi = np.floor((high + reach - self.origin) / cell).astype(np.int64)
        top = np.floor((np.maximum(around.max(axis=0), high.max(axis=0)) + reach - self.origin) / cell)
        self.width, self.height = int(top[0]) + 2, int(top[1]) + 2
        filed_part, filed_key = [], []
        for dx in range(3):
            for dy in range(3):
                cx, cy = lo[:, 0] + dx, lo[:, 1] + dy
                inside = (cx <= hi[:, 0]) & (cy <= hi[:, 1])
                filed_part.append(np.flatnonzero(inside))
                filed_key.append(self._key(owner[edge[inside]], cx[inside], cy[inside]))
        part, key = np.concatenate(filed_part), np.concatenate(filed_key)
        order = np.argsort(key, kind="stable")
        self.part, self.key = part[order], key[order]

    def _key(self, owner: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        cx, cy = np.clip(cx, 0, self.width - 1), np.clip(cy, 0, self.height - 1)
        return (owner.astype(np.int64) * self.width + cx) * self.height + cy

    def distance(self, points: np.ndarray, owner: np.ndarray, own: np.ndarray) -> np.ndarray:
        """Distance from each point (M, 2) to the nearest segment of its owner (M,) within reach
        that is none of its ``own`` edges (M, k; -1 for none); inf where there is none. (The own
        edges are as far as the offset by construction: leaving them out makes the distance the
        one that decides a cut, so that the crossings can interpolate it.)"""
        cell_xy = np.floor((points - self.origin) / self.cell).astype(np.int64)
        keys = self._key(owner, cell_xy[:, 0], cell_xy[:, 1])
        first = np.searchsorted(self.key, keys, "left")
        sizes = np.searchsorted(self.key, keys, "right") - first
        point = np.repeat(np.arange(len(points)), sizes)
        part = self.part[_expand(first, sizes)]
        other = np.all(self.edge[part][:, None] != own[point], axis=1)
        point, part = point[other], part[other]
        seg, rel = self.b[part] - self.a[part], points[point] - self.a[part]
        t = np.clip(np.einsum("kd,kd->k", rel, seg) / np.maximum(np.einsum("kd,kd->k", seg, seg), 1e-300), 0.0, 1.0)
        dist = np.full(len(points), np.inf)
        np.minimum.at(dist, point, np.linalg.norm(rel - t[:, None] * seg, axis=1))
        return dist


def _expand(first: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """``first[k], first[k] + 1, ..., first[k] + sizes[k] - 1`` for every k, end to end."""
    return np.repeat(first, sizes) + np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
