"""Noding: everything drawn on the obstacle layers becomes one planar straight-line graph, in which
edges meet only at shared vertices.

Curved pieces are flattened into chords first (``Segment.flatten``), each chord carrying the
largest distance of its true curve on its left and right (the sagitta bound). Then, in rounds until
nothing changes:

1. **snap**: vertices closer than the tolerance merge (greedily, earlier vertices win, so no vertex
   moves by more than the tolerance and a chain of close vertices never collapses into one);
2. **touch**: a vertex within the tolerance of another edge's interior splits that edge there
   (T-junctions, collinear overlaps, near misses). A *free end* (a vertex on one edge only) also
   splits a curved chord when it lies within the chord's sagitta band: a line drawn to end on an
   arc ends on the true curve, which the chord misses by up to the sagitta;
3. **cross**: edges that cross properly are split at their crossing point.

Every move is accounted for: an edge row carries ``slack``, a bound on how far the drawn geometry
strays from the row beyond its sagitta bound (a snapped end moved by d adds d; an edge split at a
vertex off its line adds that offset), so pushing the final boundary outward by sagitta + slack
keeps the material conservative. Rows of a drawing whose vertices coincide exactly never move.

Candidate pairs come from a uniform grid (each edge is rasterized column by column into the cells
it passes, padded by its tolerance), so a round costs about O(n log n) in numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.arrangement.graph import close_pairs, ramp
from splinesynth.geometry.arrangement.segments import Line, Segment

MAX_ROUNDS = 16
_BUDGET = 32  # grid cells per edge on average at most (sets the smallest cell size)


@dataclass
class Rows:
    """Edge rows (n of them) over a vertex table: ends ``u``, ``v`` (n,) int, the sagitta bounds
    ``left``, ``right`` (n,) on either side of u -> v (zero for straight pieces), ``slack`` (n,)
    added on both sides, the input ``item`` (n,) int each row was drawn by, and the flattened
    ``chord`` (n,) int it is a piece of (its row before any snap or split)."""

    u: np.ndarray
    v: np.ndarray
    left: np.ndarray
    right: np.ndarray
    slack: np.ndarray
    item: np.ndarray
    chord: np.ndarray

    FIELDS = ("u", "v", "left", "right", "slack", "item", "chord")

    def take(self, keep: np.ndarray) -> Rows:
        return Rows(*(getattr(self, f)[keep] for f in self.FIELDS))


@dataclass(frozen=True)
class Chords:
    """The flattened pieces before noding: chord ends ``a``, ``b`` (n, 2) and the sagitta bounds
    ``left``, ``right`` (n,): the true curve of chord i lies in the rectangle over a[i] -> b[i]
    reaching left[i] to its left and right[i] to its right."""

    a: np.ndarray
    b: np.ndarray
    left: np.ndarray
    right: np.ndarray


@dataclass(frozen=True)
class Noded:
    """The noded graph of one group.

    points : (V, 2) vertices;  edges : (E, 2) int, unique undirected edges stored with u < v;
    push_left, push_right : (E,) how far the drawn geometry may lie on the left / right of u -> v
        (sagitta + slack, the largest over the rows merged into the edge);
    origin_edge, origin_item, origin_chord : (K,) int, per final row: its edge, item and chord;
    origin_slack : (K,) the row's slack;  chords : the flattened pieces before noding;
    crossings : (item, point (2,)) for every place where an item's own edges cross.
    """

    points: np.ndarray
    edges: np.ndarray
    push_left: np.ndarray
    push_right: np.ndarray
    origin_edge: np.ndarray
    origin_item: np.ndarray
    origin_chord: np.ndarray
    origin_slack: np.ndarray
    chords: Chords
    crossings: list[tuple[int, np.ndarray]]


def flatten_items(pieces: Sequence[Sequence[Segment]], chord: float) -> tuple[np.ndarray, Rows, list[int]]:
    """Chords of every item's pieces: (points (V, 2) in order of first appearance, rows over them
    (one per chord, ``chord`` numbering them), and the items that failed to flatten (zero size)).
    Exactly equal points share a vertex."""
    a: list[np.ndarray] = []
    b: list[np.ndarray] = []
    left: list[np.ndarray] = []
    right: list[np.ndarray] = []
    item: list[np.ndarray] = []
    seq: list[np.ndarray] = []  # the drawing order of each piece
    failed: list[int] = []
    line_a: list[np.ndarray] = []  # straight pieces need no flattening
    line_b: list[np.ndarray] = []
    line_item: list[int] = []
    line_seq: list[int] = []
    for k, segs in enumerate(pieces):
        try:
            flat = [None if isinstance(seg, Line) else seg.flatten(chord) for seg in segs]
        except ValueError:
            failed.append(k)
            continue
        for seg, got in zip(segs, flat):
            if isinstance(seg, Line):
                line_a.append(seg.a)
                line_b.append(seg.b)
                line_item.append(k)
                line_seq.append(len(line_seq) + len(seq))
                continue
            assert got is not None
            pts, lft, rgt = got
            a.append(pts[:-1])
            b.append(pts[1:])
            left.append(lft)
            right.append(rgt)
            item.append(np.full(len(lft), k))
            seq.append(np.full(len(lft), len(line_seq) + len(seq)))
    if line_a:
        a.append(np.asarray(line_a, dtype=float).reshape(-1, 2))
        b.append(np.asarray(line_b, dtype=float).reshape(-1, 2))
        left.append(np.zeros(len(line_a)))
        right.append(np.zeros(len(line_a)))
        item.append(np.asarray(line_item))
        seq.append(np.asarray(line_seq))
    if not a:
        empty, none = np.zeros(0), np.zeros(0, dtype=np.int64)
        return np.zeros((0, 2)), Rows(none, none, empty, empty, empty, none, none), failed
    drawn = np.argsort(np.concatenate(seq), kind="stable")  # the rows in the order they were drawn
    A, B = np.concatenate(a).astype(float)[drawn], np.concatenate(b).astype(float)[drawn]
    n = len(A)
    both = np.empty((2 * n, 2))
    both[0::2], both[1::2] = A, B  # interleaved: a polyline's vertices in order
    uniq, first, inverse = np.unique(both, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # renumber by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    ids = rank[inverse.ravel()]
    rows = Rows(
        ids[0::2],
        ids[1::2],
        np.concatenate(left)[drawn],
        np.concatenate(right)[drawn],
        np.zeros(n),
        np.concatenate(item)[drawn],
        np.arange(n),
    )
    rows = rows.take(rows.u != rows.v)
    rows.chord = np.arange(len(rows.u))  # chord i is row i until the noding splits rows
    return uniq[order], rows, failed


# --- the grid ----------------------------------------------------------------------------------


class Grid:
    """A uniform grid over a set of segments (a, b (n, 2)), each padded by ``pad`` (n,)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, pad: np.ndarray):
        lengths = np.hypot(*(b - a).T)
        lo = np.minimum(a, b).min(axis=0) - pad.max()
        hi = np.maximum(a, b).max(axis=0) + pad.max()
        span = float(max(np.max(hi - lo), 1e-300))
        crowd = float(np.sqrt(np.prod(np.maximum(hi - lo, 1e-300)) / len(a)))  # ~ one edge per cell
        self.cell = max(
            min(float(np.median(lengths)), crowd),
            lengths.sum() / (_BUDGET * len(a)),
            span / 2.0**28,
            2.0 * float(pad.max()),
        )
        self.origin = lo
        self.rows = int(np.ceil(span / self.cell)) + 2
        self.index, self.key = self._rasterize(a, b, pad)
        order = np.argsort(self.key, kind="stable")
        self.index, self.key = self.index[order], self.key[order]

    def _rasterize(self, a, b, pad):
        """(segment index, cell key) for every cell a padded segment passes, column by column."""
        c, o = self.cell, self.origin
        xmin, xmax = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
        i0 = np.floor((xmin - pad - o[0]) / c).astype(np.int64)
        i1 = np.floor((xmax + pad - o[0]) / c).astype(np.int64)
        seg = np.repeat(np.arange(len(a)), i1 - i0 + 1)
        col = i0[seg] + ramp(i1 - i0 + 1)
        xa = np.clip(o[0] + col * c - pad[seg], xmin[seg], xmax[seg])
        xb = np.clip(o[0] + (col + 1) * c + pad[seg], xmin[seg], xmax[seg])
        dx, dy = (b - a)[seg].T
        steep = np.abs(dx) <= 1e-12 * np.abs(dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(steep, 0.0, dy / np.where(steep, 1.0, dx))
        ya = np.where(steep, np.minimum(a[seg, 1], b[seg, 1]), a[seg, 1] + (xa - a[seg, 0]) * slope)
        yb = np.where(steep, np.maximum(a[seg, 1], b[seg, 1]), a[seg, 1] + (xb - a[seg, 0]) * slope)
        j0 = np.floor((np.minimum(ya, yb) - pad[seg] - o[1]) / c).astype(np.int64)
        j1 = np.floor((np.maximum(ya, yb) + pad[seg] - o[1]) / c).astype(np.int64)
        pick = np.repeat(np.arange(len(seg)), j1 - j0 + 1)
        row = j0[pick] + ramp(j1 - j0 + 1)
        return seg[pick], col[pick] * self.rows + row

    def segment_pairs(self) -> np.ndarray:
        """(k, 2) unique index pairs i < j of segments sharing a cell."""
        key, idx = self.key, self.index
        start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        size = np.diff(np.r_[start, len(key)])
        end = np.repeat(start + size, size)
        count = end - np.arange(len(key)) - 1
        first = np.repeat(np.arange(len(key)), count)
        second = first + 1 + ramp(count)
        return _unique_pairs(idx[first], idx[second])

    def point_pairs(self, points: np.ndarray) -> np.ndarray:
        """(k, 2) unique pairs (point index, segment index) of points in a cell a segment passes."""
        col = np.floor((points[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        row = np.floor((points[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        inside = (row >= 0) & (row < self.rows)
        key = np.where(inside, col * self.rows + row, -1)
        lo = np.searchsorted(self.key, key, side="left")
        hi = np.searchsorted(self.key, key, side="right")
        count = np.where(inside, hi - lo, 0)
        point = np.repeat(np.arange(len(points)), count)
        seg = self.index[np.repeat(lo, count) + ramp(count)]
        return np.column_stack([point, seg])


def _unique_pairs(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    keep = lo != hi
    n = int(hi.max(initial=0)) + 1
    key = np.unique(lo[keep].astype(np.int64) * n + hi[keep])
    return np.column_stack([key // n, key % n])


# --- the three steps ---------------------------------------------------------------------------


def snap_representatives(points: np.ndarray, tol: float) -> np.ndarray:
    """Representative (V,) of each point: points within ``tol`` of an earlier representative merge
    into it (greedy in index order), so representatives stay more than ``tol`` apart and no point
    moves by more than ``tol``."""
    rep = np.arange(len(points))
    if len(points) < 2 or not tol > 0:
        return rep
    pairs = close_pairs(points, tol)
    if not len(pairs):
        return rep
    both = np.concatenate([pairs, pairs[:, ::-1]])
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    starts = np.searchsorted(both[:, 0], np.arange(len(points) + 1))
    for i in np.unique(pairs):
        if rep[i] != i:
            continue
        near = both[starts[i] : starts[i + 1], 1]
        near = near[(near > i) & (rep[near] == near)]
        rep[near] = i
    return rep


def _snap(points: np.ndarray, rows: Rows, tol: float) -> Rows:
    """Rows over the snapped vertices; a row whose end moved by d gets d more slack."""
    rep = snap_representatives(points, tol)
    if np.all(rep == np.arange(len(points))):
        return rows
    moved = np.hypot(*(points - points[rep]).T)
    rows.slack = rows.slack + np.maximum(moved[rows.u], moved[rows.v])
    rows.u, rows.v = rep[rows.u], rep[rows.v]
    return rows.take(rows.u != rows.v)


def _touches(points: np.ndarray, rows: Rows, tol: float) -> tuple[np.ndarray, ...]:
    """Vertices on the interior of other rows: (row, t, vertex, offset from the row's line)."""
    a, b = points[rows.u], points[rows.v]
    curved = (rows.left > 0) | (rows.right > 0)
    band = np.where(curved, np.maximum(rows.left, rows.right) + rows.slack, 0.0)
    grid = Grid(a, b, tol + band)
    alive = np.zeros(len(points), dtype=bool)
    alive[rows.u] = alive[rows.v] = True
    degree = _degree(rows, len(points))
    cand = grid.point_pairs(points)
    cand = cand[alive[cand[:, 0]]]
    p, r = cand[:, 0], cand[:, 1]
    cand = cand[(p != rows.u[r]) & (p != rows.v[r])]
    p, r = cand[:, 0], cand[:, 1]
    d = b[r] - a[r]
    rel = points[p] - a[r]
    length2 = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", rel, d) / length2
    off = np.abs(d[:, 0] * rel[:, 1] - d[:, 1] * rel[:, 0]) / np.sqrt(length2)
    inner = (t > 0) & (t < 1)
    plain = inner & (off <= tol)
    rescue = inner & ~plain & (degree[p] == 1) & (off <= tol + band[r])
    if rescue.any():  # a free end joins its nearest curve only
        idx = np.flatnonzero(rescue)
        idx = idx[np.lexsort((off[idx], p[idx]))]
        first = idx[np.r_[True, p[idx][1:] != p[idx][:-1]]]
        rescue[:] = False
        rescue[first] = True
        rescue &= ~np.isin(p, p[plain])
    hit = plain | rescue
    return r[hit], t[hit], p[hit], off[hit]


def _degree(rows: Rows, n: int) -> np.ndarray:
    """Number of distinct edges at each vertex (a row drawn twice counts once)."""
    lo, hi = np.minimum(rows.u, rows.v), np.maximum(rows.u, rows.v)
    key = np.unique(lo.astype(np.int64) * n + hi)
    return np.bincount(key // n, minlength=n) + np.bincount(key % n, minlength=n)


def _crossings(points: np.ndarray, rows: Rows, tol: float) -> tuple[np.ndarray, ...]:
    """Proper crossings: (row i, t on i, row j, s on j, point (k, 2))."""
    a, b = points[rows.u], points[rows.v]
    pairs = Grid(a, b, np.full(len(a), tol)).segment_pairs()
    i, j = pairs[:, 0], pairs[:, 1]
    share = (rows.u[i] == rows.u[j]) | (rows.u[i] == rows.v[j]) | (rows.v[i] == rows.u[j]) | (rows.v[i] == rows.v[j])
    i, j = i[~share], j[~share]
    p, q, r, s = a[i], b[i], a[j], b[j]
    d1 = _cross(q - p, r - p)
    d2 = _cross(q - p, s - p)
    d3 = _cross(s - r, p - r)
    d4 = _cross(s - r, q - r)
    proper = (np.sign(d1) * np.sign(d2) < 0) & (np.sign(d3) * np.sign(d4) < 0)
    i, j, d1, d2, d3, d4 = i[proper], j[proper], d1[proper], d2[proper], d3[proper], d4[proper]
    t = d3 / (d3 - d4)
    u = d1 / (d1 - d2)
    at = a[i] + t[:, None] * (b[i] - a[i])
    return i, t, j, u, at


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]


def _split(rows: Rows, row: np.ndarray, t: np.ndarray, vertex: np.ndarray, off: np.ndarray) -> Rows:
    """Split rows at vertices: row r becomes u -> p1 -> ... -> v (sorted by t). A child's slack
    grows by the larger offset of its ends from the parent's line."""
    n = len(rows.u)
    all_row = np.concatenate([np.arange(n), np.arange(n), row])
    all_t = np.concatenate([np.zeros(n), np.ones(n), t])
    all_v = np.concatenate([rows.u, rows.v, vertex])
    all_off = np.concatenate([np.zeros(2 * n), off])
    order = np.lexsort((all_t, all_row))
    all_row, all_v, all_off = all_row[order], all_v[order], all_off[order]
    same = all_row[1:] == all_row[:-1]
    parent = all_row[:-1][same]
    u, v = all_v[:-1][same], all_v[1:][same]
    grow = np.maximum(all_off[:-1], all_off[1:])[same]
    out = Rows(
        u, v, rows.left[parent], rows.right[parent], rows.slack[parent] + grow, rows.item[parent], rows.chord[parent]
    )
    return out.take(out.u != out.v)


def node(points: np.ndarray, rows: Rows, tol: float) -> Noded:
    """Node the rows over ``points`` (see the module docstring); ``tol`` > 0 is the snapping
    distance (the gap tolerance, floored at a tiny share of the drawing's size by the caller)."""
    chords = Chords(points[rows.u], points[rows.v], rows.left.copy(), rows.right.copy())
    crossings: list[tuple[int, np.ndarray]] = []
    for _ in range(MAX_ROUNDS):
        rows = _snap(points, rows, tol)
        if not len(rows.u):
            break
        row, t, vertex, off = _touches(points, rows, tol)
        if len(row):
            rows = _split(rows, row, t, vertex, off)
            continue
        i, ti, j, tj, at = _crossings(points, rows, tol)
        if not len(i):
            break
        for k in np.flatnonzero(rows.item[i] == rows.item[j]):
            crossings.append((int(rows.item[i[k]]), at[k].copy()))
        new = len(points) + np.arange(len(i))
        points = np.concatenate([points, at])
        rows = _split(
            rows, np.concatenate([i, j]), np.concatenate([ti, tj]), np.concatenate([new, new]), np.zeros(2 * len(i))
        )
    else:  # every round split something: edges may still cross, and faces would be wrong
        raise ValueError(f"the drawing could not be noded in {MAX_ROUNDS} rounds (snapping distance {tol:.3g})")
    return _merge(points, rows, chords, crossings)


def _merge(points: np.ndarray, rows: Rows, chords: Chords, crossings) -> Noded:
    """Rows drawn more than once become one edge; unused vertices are dropped (order kept)."""
    used = np.zeros(len(points), dtype=bool)
    used[rows.u] = used[rows.v] = True
    new_id = np.cumsum(used) - 1
    u, v = new_id[rows.u], new_id[rows.v]
    lo, hi = np.minimum(u, v).astype(np.int64), np.maximum(u, v).astype(np.int64)
    n = int(used.sum())
    key, origin = np.unique(lo * n + hi, return_inverse=True)
    edges = np.column_stack([key // n, key % n])
    origin = origin.ravel()
    forward = u < v
    on_left = np.where(forward, rows.left, rows.right) + rows.slack
    on_right = np.where(forward, rows.right, rows.left) + rows.slack
    push_left = np.zeros(len(edges))
    push_right = np.zeros(len(edges))
    np.maximum.at(push_left, origin, on_left)
    np.maximum.at(push_right, origin, on_right)
    return Noded(
        points[used],
        edges.reshape(-1, 2),
        push_left,
        push_right,
        origin,
        rows.item.copy(),
        rows.chord.copy(),
        rows.slack.copy(),
        chords,
        crossings,
    )
