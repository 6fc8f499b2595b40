"""Is there a route at all, and for which tolerances: ``connected`` and ``widest_passage``.

Both rest on one planar fact. Let U be a union of closed convex sets C_i and s, e two points
outside it. Draw for every pair of sets that meet a polyline r_i -> x_ij -> r_j (r_i a point of
C_i, x_ij a common point): a graph G inside U. By the nerve theorem every cycle of U is homologous
in U to a cycle of G, and the signed number of times a cycle crosses the segment sigma = s -> e is
its winding number about s minus that about e. So s and e lie in different components of the
plane minus U exactly when some cycle of G crosses sigma a nonzero net number of times, and it is
enough to look at the fundamental cycles: a union-find whose nodes carry the crossing count of
their tree path to the root (a "potential") tells, as each pair is added, whether the cycle it
closes crosses sigma. No triangulation, no polygon union, no floating-point arrangement.

``connected(scene, start, end, t)``: the sets are the grown pieces (the circumscribed polygons of
:mod:`routes_scene`), pairs that overlap or touch (within eps), so it is exactly the model the
route classes search (True iff :func:`routes.route_classes` can find a route, up to eps).

``widest_passage(scene, start, end)``: the sets are the true t-offsets of the pieces; as t grows,
pieces i and j start to meet at t = d_ij / 2 (half their Euclidean distance), so a Kruskal sweep
over the pair distances finds the first pair that closes a separating cycle (the narrowest
passage of the widest route, t* = d_ij / 2, its place the midpoint of the two closest points) --
unless an end's own clearance d(end, obstacles) is smaller (then t* is that). Exact: no bisection.

How they relate: each grown piece lies between the true t-offset and the t / cos(pi / sides)-
offset, so ``connected(t)`` is False for t > t* and True for t < t* cos(pi / sides) (16 sides:
0.981 t*); in between the conservative polygons may close a passage the true discs leave open.
Pieces of one obstacle that touch meet at t = 0: a start inside a closed ring (a plate's hole
without a slot) gives t* = 0, kind "enclosed".
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.arrangement.graph import component_labels

from .routes_scene import (
    KEEP_IN,
    SIDES,
    Convex,
    RouteScene,
    box_pairs,
    cross2,
    crossings,
    pair_dots,
    point_depths,
    point_segment,
    signed_distances,
)

END_SLACK = 3.0  # an end may sit this many eps inside a grown piece (the growth's own 2 eps)


@dataclass(frozen=True)
class Passage:
    """The widest route's bottleneck.

    tolerance : t*, the largest tolerance for which a route exists (true Euclidean distances).
    kind : "gap" (two obstacles close the narrowest passage: t* = half their distance),
        "enclosed" (an end is walled in by touching pieces: t* = 0), "end" (an end's own
        clearance limits: t* = its distance to the nearest obstacle, 0 if inside one or outside
        the keep-in), "free" (no obstacle: t* = inf).
    obstacles : (a, b) owner indices for "gap"/"enclosed" (a <= b; a == b when one nonconvex
        obstacle closes it, KEEP_IN = -1 for the keep-in ring), (j,) for "end", () for "free".
    point : (2,) the midpoint of the two closest points ("gap"), or the end ("end").
    end : 0 (start) or 1 (end) for kind "end", else None.
    """

    tolerance: float
    kind: str
    obstacles: tuple[int, ...]
    point: np.ndarray
    end: int | None = None


def convex_contacts(
    conv: Convex, i: np.ndarray, j: np.ndarray, chunk: int = 4096
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance between convex pieces i and j (M,) of ``conv`` and a closest pair of points
    (M, 2) each. Overlapping or touching pieces get distance 0 and one common point twice (a
    vertex of one inside the other, else a crossing of two edges). Otherwise the distance is the
    smallest vertex-to-edge distance either way (exact for disjoint convex polygons)."""
    dist, pa, pb = np.empty(len(i)), np.empty((len(i), 2)), np.empty((len(i), 2))
    for sl, narrow in _like_chunks(conv, i, j, chunk):
        dist[sl], pa[sl], pb[sl] = _contacts(narrow, i[sl], j[sl])
    return dist, pa, pb


def _like_chunks(conv: Convex, i: np.ndarray, j: np.ndarray, chunk: int) -> Iterator[tuple[np.ndarray, Convex]]:
    """The pairs (i, j) in chunks of like vertex counts, each with ``conv`` padded only to its
    widest piece: the padding to the scene's largest piece (a curved keep-in's, say) is cut."""
    width = np.maximum(conv.count[i], conv.count[j])
    order = np.argsort(width, kind="stable")
    for s in range(0, len(i), chunk):
        sl = order[s : s + chunk]
        yield sl, conv.narrowed(int(width[sl].max()))


def _contacts(conv: Convex, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    va, vb = conv.verts[i], conv.verts[j]  # (M, V, 2)
    ea, eb = np.roll(va, -1, axis=1), np.roll(vb, -1, axis=1)
    m = np.arange(len(i))
    # vertices of b against edges of a, and the other way round
    d_ba, n_ba = point_segment(vb[:, :, None], va[:, None], ea[:, None])  # (M, Vb, Va)
    d_ab, n_ab = point_segment(va[:, :, None], vb[:, None], eb[:, None])  # (M, Va, Vb)
    k_ba = d_ba.reshape(len(i), -1).argmin(axis=1)
    k_ab = d_ab.reshape(len(i), -1).argmin(axis=1)
    best_ba, best_ab = d_ba.reshape(len(i), -1)[m, k_ba], d_ab.reshape(len(i), -1)[m, k_ab]
    nb = va.shape[1]
    use_ba = best_ba <= best_ab
    pa = np.where(use_ba[:, None], n_ba.reshape(len(i), -1, 2)[m, k_ba], va[m, k_ab // vb.shape[1]])
    pb = np.where(use_ba[:, None], vb[m, k_ba // nb], n_ab.reshape(len(i), -1, 2)[m, k_ab])
    dist = np.minimum(best_ba, best_ab)
    over = _gaps(conv, i, j) < 0  # separating axes: overlap when no edge normal of either separates them
    if over.any():
        common = _common_points(conv, i[over], j[over])
        pa[over] = pb[over] = common
        dist[over] = 0.0
    return dist, pa, pb


def separation(conv: Convex, i: np.ndarray, j: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """(M,) the largest gap between pieces i and j along an edge normal of either: a lower bound on
    their distance (<= 0 when no edge line separates them: they overlap or touch)."""
    out = np.empty(len(i))
    for sl, narrow in _like_chunks(conv, i, j, chunk):
        out[sl] = _gaps(narrow, i[sl], j[sl])
    return out


def _gaps(conv: Convex, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(M,) the largest gap between pieces i and j along an edge normal of either (one chunk)."""
    sep_a = np.max(np.min(pair_dots(conv.normals[i], conv.verts[j]), axis=2) - conv.offsets[i], axis=1)
    sep_b = np.max(np.min(pair_dots(conv.normals[j], conv.verts[i]), axis=2) - conv.offsets[j], axis=1)
    return np.maximum(sep_a, sep_b)


def _common_points(conv: Convex, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """A point in both of two overlapping convex pieces (M, 2)."""
    va, vb = conv.verts[i], conv.verts[j]
    m = np.arange(len(i))
    in_b = np.min(conv.offsets[j][:, :, None] - pair_dots(conv.normals[j], va), axis=1)
    in_a = np.min(conv.offsets[i][:, :, None] - pair_dots(conv.normals[i], vb), axis=1)
    out = va[m, in_b.argmax(axis=1)]
    use_b = in_b.max(axis=1) < 0
    out[use_b] = vb[m, in_a.argmax(axis=1)][use_b]
    rest = use_b & (in_a.max(axis=1) < 0)
    if rest.any():  # boundaries cross: an edge-edge crossing
        a0, b0 = va[rest][:, :, None], vb[rest][:, None]
        da, db = np.roll(va[rest], -1, axis=1)[:, :, None] - a0, np.roll(vb[rest], -1, axis=1)[:, None] - b0
        den = cross2(da, db)
        with np.errstate(divide="ignore", invalid="ignore"):
            ua, ub = cross2(b0 - a0, db) / den, cross2(b0 - a0, da) / den
        ok = (np.abs(den) > 0) & (ua >= 0) & (ua <= 1) & (ub >= 0) & (ub <= 1)
        flat = ok.reshape(len(ok), -1).argmax(axis=1)
        pts = (a0 + np.where(ok, ua, 0.0)[..., None] * da).reshape(len(ok), -1, 2)
        out[rest] = pts[np.arange(len(ok)), flat]
    return out


def overlap_pairs(scene: RouteScene, t: float, sides: int = SIDES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (i, j) of grown pieces that overlap or touch (gap <= eps) and a common point (M, 2)
    of each (cached per t)."""
    key = ("pairs", float(t), int(sides))
    if key not in scene._cache:
        grown = scene.grown(t, sides)
        i, j = box_pairs(grown.lo, grown.hi, scene.eps)
        gap = separation(grown, i, j)  # an edge line farther apart than eps: no contact
        over, near = gap < 0, (gap >= 0) & (gap <= scene.eps)  # overlapping; touching, perhaps
        dist, pa, pb = convex_contacts(grown, i[near], j[near])
        ok = dist <= scene.eps
        common = _common_points(grown, i[over], j[over]) if over.any() else np.zeros((0, 2))
        scene._cache[key] = (
            np.r_[i[over], i[near][ok]],
            np.r_[j[over], j[near][ok]],
            np.concatenate([common, 0.5 * (pa[ok] + pb[ok])]),
        )
    return scene._cache[key]


def components(scene: RouteScene, t: float, sides: int = SIDES) -> np.ndarray:
    """(P,) int: which connected part of the grown obstacles ("hole" of the free space) each
    piece belongs to, numbered by their lowest piece index."""
    i, j, _ = overlap_pairs(scene, t, sides)
    return component_labels(scene.n_pieces, i, j)


def _first_separating(i: np.ndarray, j: np.ndarray, weight: np.ndarray, n: int) -> int:
    """Add pairs in order to a union-find with crossing potentials; index of the first pair that
    closes a cycle crossing sigma a nonzero net number of times, or -1."""
    parent = list(range(n))
    pot = [0] * n  # crossings from a node to its parent

    def find(a: int) -> tuple[int, int]:
        path = []
        while parent[a] != a:
            path.append(a)
            a = parent[a]
        total = 0
        for node in reversed(path):  # compress: point every node at the root
            total += pot[node]
            pot[node], parent[node] = total, a
        return a, (pot[path[0]] if path else 0)

    for k, (a, b, w) in enumerate(zip(i.tolist(), j.tolist(), weight.tolist())):
        ra, pa = find(a)
        rb, pb = find(b)
        if ra == rb:
            if w + pb - pa != 0:
                return k
        else:
            parent[ra], pot[ra] = rb, w + pb - pa
    return -1


def _path_crossings(points: list[np.ndarray], s: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Net crossings of sigma by the polylines points[0] -> points[1] -> ... (each (M, 2))."""
    total = np.zeros(len(points[0]), dtype=np.int64)
    for a, b in zip(points[:-1], points[1:]):
        total += crossings(a, b, s, e - s, 1.0)
    return total


def _ends(start, end) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(start, dtype=float).reshape(2), np.asarray(end, dtype=float).reshape(2)


def connected(scene: RouteScene, start, end, t: float, sides: int = SIDES) -> bool:
    """Whether the grown free space (outside every piece grown by t with the circumscribed
    ``sides``-gon, inside the keep-in) joins start and end: False when an end lies inside a grown
    piece or outside the keep-in, or a ring of grown pieces separates them."""
    s, e = _ends(start, end)
    if not scene.inside_keep_in(np.array([s, e])).all():
        return False
    if not scene.pieces:
        return True
    grown = scene.grown(t, sides)
    ends = np.array([s, e])
    near = np.nonzero(np.all((grown.lo[None] <= ends[:, None]) & (ends[:, None] <= grown.hi[None]), axis=2))
    if len(near[0]) and (point_depths(ends[near[0]], grown, near[1]) > END_SLACK * scene.eps).any():
        return False
    i, j, x = overlap_pairs(scene, t, sides)
    c = scene.convex.centers
    weight = _path_crossings([c[i], x, c[j]], s, e)
    return _first_separating(i, j, weight, scene.n_pieces) < 0


def widest_passage(scene: RouteScene, start, end) -> Passage:
    """The largest tolerance t* for which a route from start to end exists (its free space
    measured with true Euclidean distances), and what limits it (see :class:`Passage`)."""
    s, e = _ends(start, end)
    inside = scene.inside_keep_in(np.array([s, e]))
    if not inside.all():
        which = int(np.argmin(inside))
        return Passage(0.0, "end", (KEEP_IN,), (s, e)[which].copy(), which)
    if not scene.pieces:
        return Passage(float("inf"), "free", (), 0.5 * (s + e))
    conv, n = scene.convex, scene.n_pieces
    idx = np.arange(n)
    clear = np.stack([signed_distances(np.repeat(p[None], n, axis=0), conv, idx) for p in (s, e)])
    which, piece = (int(v) for v in np.unravel_index(int(np.argmin(clear)), clear.shape))
    t_end = max(float(clear[which, piece]), 0.0)
    i, j = box_pairs(conv.lo, conv.hi, 2 * t_end)
    dist, pa, pb = convex_contacts(conv, i, j)
    keep = dist < 2 * t_end
    order = np.argsort(dist[keep], kind="stable")
    i, j, dist, pa, pb = i[keep][order], j[keep][order], dist[keep][order], pa[keep][order], pb[keep][order]
    weight = _path_crossings([conv.centers[i], pa, pb, conv.centers[j]], s, e)
    k = _first_separating(i, j, weight, n)
    if k < 0:
        return Passage(t_end, "end", (int(scene.owners[piece]),), (s, e)[which].copy(), which)
    owners = tuple(sorted((int(scene.owners[i[k]]), int(scene.owners[j[k]]))))
    kind = "enclosed" if dist[k] <= scene.eps else "gap"
    return Passage(0.0 if kind == "enclosed" else 0.5 * float(dist[k]), kind, owners, 0.5 * (pa[k] + pb[k]))
