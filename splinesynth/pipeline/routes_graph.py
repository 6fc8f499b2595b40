"""The tangent visibility graph of grown convex pieces, the graph :mod:`routes` searches.

A shortest route in any homotopy class bends only at grown vertices and leaves or reaches each
along a line tangent to its piece, so the only edges needed are (1) the common tangents of two
pieces (four for disjoint convex polygons), (2) the tangents from the start and to the end, (3)
the pieces' own edges, and (4) start -> end. Each is kept when it enters no grown piece.

Common tangents without testing vertex pairs: a line of direction phi with the piece on its left
touches the vertex k whose window [theta_{k-1}, theta_k) (the angles of its two edges) holds phi;
with the piece on its right, the window of phi + pi. For a pair of pieces and a choice of sides
the touching vertices are constant between consecutive window ends of the two pieces (merged by
one sort), and a tangent exists where the direction from a's touching vertex to b's falls in that
interval: O(V_a + V_b) per pair instead of O(V_a V_b), vectorized over all pairs and the four
side choices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .routes_scene import KEEP_IN, Convex, RouteScene, box_hits, cross2, point_depths, point_segment, segment_gaps
from .routes_widest import END_SLACK

_TANGENT = 1e-9  # angle (and sine) tolerance of the tangency tests
LOCAL_SCENE = 400  # in scenes of more pieces, only near pairs get common tangents ...
LOCAL_NEIGHBOURS = 12  # ... each piece with its 12 nearest (by box gap), so the search stays linear
# in the pieces, not quadratic (a sheet of 1,007 parts: 19 s -> 2 s). Each route found is still a
# free route of its class, but a class whose shortest route needs a long tangent past many near
# pieces can be missed or found longer (the sheet: the classes found are 1.5-1.7 % above the exact
# search's best two, one of which is the drawn path's class, always annealed anyway)
TWO_PI = 2 * np.pi


@dataclass
class TangentGraph:
    """xy : (N, 2) nodes (grown vertices; N-2 is the start, N-1 the end). Edges i -> j (E,) with
    their lengths, the side of the edge its end pieces lie on (side_i, side_j: +1 left, -1 right,
    0 at the ends) and their ray crossings ``letters``. ``reach``: routes shorter than this are
    exact (the cap's bound)."""

    xy: np.ndarray
    i: np.ndarray
    j: np.ndarray
    length: np.ndarray
    side_i: np.ndarray
    side_j: np.ndarray
    letters: list
    reach: float

    def adjacency(self) -> dict:
        """(node, side) -> [(dst, arrival side, letters, length)]: both directions of each edge,
        none into the start or out of the end; a route arriving at a vertex on side s must leave
        it with its piece on side s too (taut)."""
        start, end = len(self.xy) - 2, len(self.xy) - 1
        adj: dict = {}
        for a, b, ln, sa, sb, lt in zip(
            self.i.tolist(),
            self.j.tolist(),
            self.length.tolist(),
            self.side_i.tolist(),
            self.side_j.tolist(),
            self.letters,
        ):
            if a != end and b != start:
                adj.setdefault((a, sa), []).append((b, 0 if b == end else sb, lt, ln))
            if b != end and a != start:
                adj.setdefault((b, -sb), []).append((a, 0 if a == end else -sa, tuple(-x for x in reversed(lt)), ln))
        return adj


def select_pieces(grown: Convex, s: np.ndarray, e: np.ndarray, bound: float, cap: int) -> tuple[np.ndarray, float]:
    """Pieces whose box meets the ellipse |x - s| + |x - e| <= bound (the nearest ``cap`` of them),
    and the bound below which that choice is exact."""
    measure = ellipse_measure(grown, s, e)
    order = np.argsort(measure, kind="stable")
    n_in = int(np.searchsorted(measure[order], bound, side="right"))
    if n_in <= cap:
        return order[:n_in], bound
    return order[:cap], float(measure[order[cap]])


def ellipse_measure(grown: Convex, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    """(P,) a lower bound on |x - s| + |x - e| over each piece's box: no route shorter than it
    reaches the piece."""
    return _box_dist(grown, s) + _box_dist(grown, e)


def _box_dist(conv: Convex, p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.maximum(np.maximum(conv.lo - p, p - conv.hi), 0.0), axis=1)


def _windows(theta: np.ndarray, cnt: np.ndarray, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """Window ends (S, V) sorted (padding inf) of the touching vertices for directions
    phi = edge angle + shift, and the vertex r (S,) whose window starts below the first end."""
    pad = np.arange(theta.shape[1])[None] >= cnt[:, None]
    a = np.where(pad, np.inf, np.mod(theta + shift, TWO_PI))
    r = np.argmin(a, axis=1)
    idx = (r[:, None] + np.arange(theta.shape[1])[None]) % cnt[:, None]
    return np.where(pad, np.inf, np.take_along_axis(a, idx, axis=1)), r


def _common_tangents(
    verts: np.ndarray, cnt: np.ndarray, win: dict, pa: np.ndarray, pb: np.ndarray, chunk: int = 4096
) -> tuple[np.ndarray, ...]:
    """Common tangents of the local pieces pa[m] and pb[m]: (pair, vertex of a, vertex of b,
    side of a, side of b) for each, the line oriented from a's vertex to b's. The side choices
    (right, right) and (right, left) are (left, left) and (left, right) turned by pi: the same
    intervals and vertex pairs, the direction from b to a in place of a to b."""
    out = []
    rows = np.arange(min(chunk, len(pa)))
    for s in range(0, len(pa), chunk):
        ia, ib = pa[s : s + chunk], pb[s : s + chunk]
        m = rows[: len(ia)]
        n_real = cnt[ia] + cnt[ib]
        for side_b in (1, -1):
            (brk_a, r_a), (brk_b, r_b) = win[1], win[side_b]
            merged = np.concatenate([brk_a[ia], brk_b[ib]], axis=1)
            order = np.argsort(merged, axis=1, kind="stable")
            lo = np.take_along_axis(merged, order, axis=1)
            from_a = order < brk_a.shape[1]
            ka = (r_a[ia, None] + np.cumsum(from_a, axis=1)) % cnt[ia, None]
            kb = (r_b[ib, None] + np.cumsum(~from_a, axis=1)) % cnt[ib, None]
            pos = np.arange(merged.shape[1])[None]
            hi = np.concatenate([lo[:, 1:], lo[:, :1]], axis=1)
            hi = np.where(pos == n_real[:, None] - 1, lo[:, :1] + TWO_PI, hi)
            real = pos < n_real[:, None]
            d = verts[ib[:, None], kb] - verts[ia[:, None], ka]
            psi = np.mod(np.arctan2(d[..., 1], d[..., 0]), TWO_PI)
            for turn, side_a in ((0.0, 1), (np.pi, -1)):
                ang = np.mod(psi + turn, TWO_PI)
                inside = ((lo - _TANGENT <= ang) & (ang <= hi + _TANGENT)) | (
                    (lo - _TANGENT <= ang + TWO_PI) & (ang + TWO_PI <= hi + _TANGENT)
                )
                q, p = np.nonzero(inside & real)
                out.append((s + m[q], ka[q, p], kb[q, p], np.full(len(q), side_a), np.full(len(q), side_b * side_a)))
    if not out:
        return tuple(np.zeros(0, dtype=np.int64) for _ in range(5))
    return tuple(np.concatenate(c) for c in zip(*out))


def _local_pairs(gap: np.ndarray, pa: np.ndarray, pb: np.ndarray, n: int) -> np.ndarray:
    """(pairs,) bool: b is among a's LOCAL_NEIGHBOURS nearest pieces (by box gap) or a among b's."""
    full = np.full((n, n), np.inf)
    full[pa, pb] = full[pb, pa] = gap
    kth = np.partition(full, LOCAL_NEIGHBOURS - 1, axis=1)[:, LOCAL_NEIGHBOURS - 1]
    return (gap <= kth[pa]) | (gap <= kth[pb])


def build_graph(
    scene: RouteScene, grown: Convex, rays: Rays, s: np.ndarray, e: np.ndarray, bound: float, cap: int
) -> TangentGraph:
    """The tangent visibility graph of the pieces that can matter for routes shorter than
    ``bound`` (see :func:`select_pieces`), nodes and edges outside that ellipse left out."""
    sel, reach = select_pieces(grown, s, e, bound, cap)
    eps = scene.eps
    verts, cnt = grown.verts[sel], grown.count[sel]
    n_s, n_v = verts.shape[:2]
    base = np.r_[0, np.cumsum(cnt)[:-1]]
    real = np.arange(n_v)[None] < cnt[:, None]
    owner, k = np.nonzero(real)  # local piece, vertex
    xy = verts[owner, k]
    to_prev = _unit(verts[owner, (k - 1) % cnt[owner]] - xy)
    to_next = _unit(verts[owner, (k + 1) % cnt[owner]] - xy)
    # nodes: inside the ellipse and the keep-in, not inside another grown piece
    ds, de = np.linalg.norm(xy - s, axis=1), np.linalg.norm(xy - e, axis=1)
    valid = (ds + de <= reach) & scene.inside_keep_in(xy)
    a, b = box_hits(xy, xy, grown.lo[sel], grown.hi[sel], eps)
    a, b = a[(owner[a] != b) & valid[a]], b[(owner[a] != b) & valid[a]]
    valid[a[point_depths(xy[a], grown, sel[b]) > eps]] = False
    n = len(xy)
    start, end = n, n + 1
    # (1) common tangents of piece pairs that can hold a short enough route
    edge = np.roll(verts, -1, axis=1) - verts
    theta = np.arctan2(edge[..., 1], edge[..., 0])
    win = {1: _windows(theta, cnt, 0.0), -1: _windows(theta, cnt, -np.pi)}
    lo, hi = grown.lo[sel], grown.hi[sel]
    pa, pb = np.triu_indices(n_s, 1)
    gap = np.linalg.norm(np.maximum(np.maximum(lo[pa] - hi[pb], lo[pb] - hi[pa]), 0.0), axis=1)
    dsb, deb = _box_dist(grown, s)[sel], _box_dist(grown, e)[sel]
    near = np.minimum(dsb[pa] + deb[pb], dsb[pb] + deb[pa]) + gap <= reach
    if scene.n_pieces > LOCAL_SCENE:
        near &= _local_pairs(gap, pa, pb, n_s)
    m, ka, kb, sa, sb = _common_tangents(verts, cnt, win, pa[near], pb[near])
    ei, ej = base[pa[near][m]] + ka, base[pb[near][m]] + kb
    # (2) tangents from the start and to the end, (3) the pieces' own edges, (4) start -> end
    tan_s, side_s = _tangent(xy - s, to_prev, to_next)
    tan_e, side_e = _tangent(e - xy, to_prev, to_next)
    own = np.arange(n)
    nxt = base[owner] + (k + 1) % cnt[owner]
    ids = np.nonzero(tan_s)[0], np.nonzero(tan_e)[0]
    ei = np.concatenate([ei, np.full(len(ids[0]), start), ids[1], own, [start]])
    ej = np.concatenate([ej, ids[0], np.full(len(ids[1]), end), nxt, [end]])
    si = np.concatenate([sa, np.zeros(len(ids[0]), np.int64), side_e[ids[1]], np.ones(n, np.int64), [0]])
    sj = np.concatenate([sb, side_s[ids[0]], np.zeros(len(ids[1]), np.int64), np.ones(n, np.int64), [0]])
    nodes = np.vstack([xy, s, e])
    ok_node = np.r_[valid, True, True]
    length = np.linalg.norm(nodes[ej] - nodes[ei], axis=1)
    dsn, den = np.r_[ds, 0.0, np.linalg.norm(e - s)], np.r_[de, np.linalg.norm(e - s), 0.0]
    keep = ok_node[ei] & ok_node[ej] & (length > 0)
    keep &= np.minimum(dsn[ei] + den[ej], dsn[ej] + den[ei]) + length <= reach
    flip = ei > ej  # one copy per edge and sides
    lo_side, hi_side = np.where(flip, -sj, si), np.where(flip, -si, sj)
    key = (np.minimum(ei, ej) * (n + 2) + np.maximum(ei, ej)) * 9 + (lo_side + 1) * 3 + (hi_side + 1)
    _, first = np.unique(key[keep], return_index=True)
    pick = np.nonzero(keep)[0][first]
    ei, ej, si, sj, length = ei[pick], ej[pick], si[pick], sj[pick], length[pick]
    slack = np.where((ei >= start) | (ej >= start), END_SLACK * eps, eps)  # an end exactly t away
    free = _free(nodes[ei], nodes[ej], grown, sel, slack)
    ei, ej, si, sj, length = ei[free], ej[free], si[free], sj[free], length[free]
    letters = rays.letters(nodes[ei], nodes[ej])
    return TangentGraph(nodes, ei, ej, length, si, sj, letters, reach)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _tangent(w: np.ndarray, to_prev: np.ndarray, to_next: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For lines of direction w (M, 2) through vertices: tangent to the vertex's piece (both
    neighbours on one side), and the side the piece lies on (+1 left, -1 right)."""
    ca, cb = cross2(w, to_prev), cross2(w, to_next)
    tol = _TANGENT * np.linalg.norm(w, axis=1)
    ok = (np.minimum(ca, cb) >= -tol) | (np.maximum(ca, cb) <= tol)
    return ok, np.where(ca + cb > 0, 1, -1).astype(np.int64)


def _free(
    a: np.ndarray, b: np.ndarray, grown: Convex, sel: np.ndarray, eps: np.ndarray, chunk: int = 8192
) -> np.ndarray:
    """(E,) bool: the segments a -> b enter no selected grown piece deeper than eps (E,). Each
    (segment, piece) pair whose boxes meet is first decided by the piece's circles when it can
    be (a segment farther from the centre than the circumradius misses, one nearer than the
    inradius - eps enters), the rest by the exact separating-axis test."""
    blocked = np.zeros(len(a), dtype=bool)
    center = grown.centers[sel]
    outer = np.linalg.norm(grown.verts[sel] - center[:, None], axis=2).max(axis=1)
    inner = point_depths(center, grown, sel)
    for s in range(0, len(a), chunk):
        sa, sb, se = a[s : s + chunk], b[s : s + chunk], eps[s : s + chunk]
        u, v = box_hits(np.minimum(sa, sb), np.maximum(sa, sb), grown.lo[sel], grown.hi[sel])
        d, _ = point_segment(center[v], sa[u], sb[u])
        deep = d < inner[v] - se[u]
        unsure = ~deep & (d < outer[v] + se[u])
        hit = deep
        hit[unsure] = segment_gaps(sa[u[unsure]], sb[u[unsure]], grown, sel[v[unsure]]) < -se[u[unsure]]
        blocked[s + u[hit]] = True
    return ~blocked


RAY_TILT = 0.0123  # the rays leave 90 deg + this from the chord: generic, never an axis


@dataclass(frozen=True)
class Rays:
    """One reference ray per hole of the free space, for the route signatures.

    A hole's ray starts at an interior point (its first piece's vertex mean) and leaves along
    ``ray`` -- the chord's left normal turned by RAY_TILT -- when that point lies on the left of
    the line through the start perpendicular to ``ray``, else along -ray. Rays on one side are
    parallel and stay on their side, so no two rays meet (which the invariance needs), and a
    route near the chord crosses few of them: a word lists the holes a route passes on the far
    side of the chord. Holes joined to the keep-in band are the outer boundary: no ray.

    origin : (C, 2), up : (C,) bool (direction +ray), label : (C,) int -- hole index + 1.
    """

    origin: np.ndarray
    up: np.ndarray
    label: np.ndarray
    ray: np.ndarray

    @classmethod
    def of(cls, scene: RouteScene, comp: np.ndarray, s: np.ndarray, e: np.ndarray) -> Rays:
        chord = (e - s) / max(float(np.linalg.norm(e - s)), 1e-300)
        c, si = np.cos(np.pi / 2 + RAY_TILT), np.sin(np.pi / 2 + RAY_TILT)
        ray = np.array([c * chord[0] - si * chord[1], si * chord[0] + c * chord[1]])
        holes, first = np.unique(comp, return_index=True)
        keep = ~np.isin(holes, comp[scene.owners == KEEP_IN])
        origin = scene.convex.centers[first[keep]]
        return cls(origin, (origin - s) @ ray >= 0, holes[keep] + 1, ray)

    def letters(self, a: np.ndarray, b: np.ndarray) -> list[tuple[int, ...]]:
        """For each segment a -> b (E, 2), its ray crossings in order along it: +label passing
        from the ray's right to its left, -label the other way. Points on a ray's line count as
        left (half-open), the same for every segment, so words add up exactly along a route."""
        out: list[tuple[int, ...]] = [()] * len(a)
        if not len(self.origin) or not len(a):
            return out
        edge_l, c_l, mu_l, sign_l = [], [], [], []
        for group, direction in ((np.nonzero(self.up)[0], self.ray), (np.nonzero(~self.up)[0], -self.ray)):
            # the line of ray c separates a and b iff cross(dir, o_c) lies in (min, max] of theirs
            o = cross2(direction, self.origin[group])
            order = np.argsort(o)
            pa, pb = cross2(direction, a), cross2(direction, b)
            lo = np.searchsorted(o[order], np.minimum(pa, pb), side="right")
            n = np.searchsorted(o[order], np.maximum(pa, pb), side="right") - lo
            edge = np.repeat(np.arange(len(a)), n)
            c = group[order[np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(lo, n)]]
            ca, cb = pa[edge] - o[np.searchsorted(group, c)], pb[edge] - o[np.searchsorted(group, c)]
            mu = ca / (ca - cb)
            point = a[edge] + mu[:, None] * (b[edge] - a[edge])
            ahead = (point - self.origin[c]) @ direction >= 0
            edge_l.append(edge[ahead])
            c_l.append(c[ahead])
            mu_l.append(mu[ahead])
            sign_l.append(np.where(cb[ahead] >= 0, 1, -1))
        edge, c, mu, sign = (np.concatenate(x) for x in (edge_l, c_l, mu_l, sign_l))
        if not len(edge):
            return out
        order = np.lexsort((mu, edge))
        edge, c = edge[order], c[order]
        letter = (sign[order] * self.label[c]).tolist()
        cut = np.flatnonzero(np.diff(edge)) + 1
        for e_, lo_, hi_ in zip(edge[np.r_[0, cut]].tolist(), np.r_[0, cut].tolist(), np.r_[cut, len(edge)].tolist()):
            out[e_] = tuple(letter[lo_:hi_])
        return out
