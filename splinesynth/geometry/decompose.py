"""Nonconvex polygons (with holes) -> convex pieces, for the convex-polygon distance kernel.

Triangulate (mapbox_earcut), then Hertel–Mehlhorn: drop every triangulation diagonal whose two
sides still form a convex polygon together. That is at most four times the optimal number of
pieces (Hertel and Mehlhorn 1983), but it can keep two diagonals at a reflex vertex and so exceed
the ``reflex vertices + 1`` that one cut per reflex vertex achieves. When it does, the polygon is
also cut the naive way (Chazelle 1980: from each reflex vertex along its angle bisector to the
boundary, adding a vertex there) and the smaller decomposition wins.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.polygon import is_convex, signed_area


def _triangles(vertices: np.ndarray, ring_ends: np.ndarray) -> np.ndarray:
    """(T, 3) vertex indices of a triangulation, each triangle counter-clockwise and non-degenerate."""
    import mapbox_earcut

    tris = mapbox_earcut.triangulate_float64(vertices, ring_ends.astype(np.uint32)).reshape(-1, 3).astype(np.int64)
    a, b, c = vertices[tris[:, 0]], vertices[tris[:, 1]], vertices[tris[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tris[cross < 0] = tris[cross < 0][:, ::-1]
    return tris[cross != 0]


def _turns_left(vertices: np.ndarray, prev: int, at: int, nxt: int) -> bool:
    """True when the path prev -> at -> nxt turns left or goes straight at ``at``."""
    p, q, r = vertices[prev], vertices[at], vertices[nxt]
    return (q[0] - p[0]) * (r[1] - q[1]) - (q[1] - p[1]) * (r[0] - q[0]) >= 0.0


def _resolvers(
    vertices: np.ndarray, diagonals: list[tuple[int, int]], prev: np.ndarray, nxt: np.ndarray
) -> set[tuple[int, int]]:
    """For each reflex vertex, the incident diagonal nearest its angle bisector among those that
    split the angle into two convex ones. Keeping these to the last lets Hertel–Mehlhorn resolve
    most reflex vertices with one diagonal instead of two."""
    best: dict[int, tuple[float, tuple[int, int]]] = {}
    for diag in diagonals:
        for v, w in (diag, diag[::-1]):
            to_next = vertices[nxt[v]] - vertices[v]
            base = np.arctan2(to_next[1], to_next[0])
            to_prev = vertices[prev[v]] - vertices[v]
            theta = (np.arctan2(to_prev[1], to_prev[0]) - base) % (2 * np.pi)
            if theta <= np.pi:
                continue
            to_w = vertices[w] - vertices[v]
            phi = (np.arctan2(to_w[1], to_w[0]) - base) % (2 * np.pi)
            if phi <= np.pi and theta - phi <= np.pi:
                score = abs(phi - theta / 2)
                if v not in best or score < best[v][0]:
                    best[v] = (score, diag)
    return {diag for _, diag in best.values()}


def _merge_convex(vertices: np.ndarray, tris: np.ndarray, prev: np.ndarray, nxt: np.ndarray) -> list[list[int]]:
    """Hertel–Mehlhorn over a triangulation: pieces as counter-clockwise vertex-index lists.
    ``prev``/``nxt`` give each vertex's neighbours along its ring (material on the left)."""
    pieces: dict[int, list[int]] = {}
    owner: dict[tuple[int, int], int] = {}
    for k, tri in enumerate(tris.tolist()):
        pieces[k] = tri
        for i in range(3):
            owner[(tri[i], tri[(i + 1) % 3])] = k
    diagonals = [(a, b) for (a, b) in owner if a < b and (b, a) in owner]
    keep_last = _resolvers(vertices, diagonals, prev, nxt)
    length = {d: float(np.hypot(*(vertices[d[0]] - vertices[d[1]]))) for d in diagonals}
    for a, b in sorted(diagonals, key=lambda d: (d in keep_last, -length[d])):
        p_id, q_id = owner.get((a, b)), owner.get((b, a))
        if p_id is None or q_id is None or p_id == q_id:
            continue
        p, q = pieces[p_id], pieces[q_id]
        i = p.index(b)
        p_rot = p[i:] + p[:i]  # b ... a
        i = q.index(a)
        q_rot = q[i:] + q[:i]  # a ... b
        if not (_turns_left(vertices, p_rot[-2], a, q_rot[1]) and _turns_left(vertices, q_rot[-2], b, p_rot[1])):
            continue
        merged = p_rot + q_rot[1:-1]
        del owner[(a, b)], owner[(b, a)]
        for k in range(len(q_rot) - 1):
            edge = (q_rot[k], q_rot[k + 1])
            if edge != (a, b):
                owner[edge] = p_id
        pieces[p_id] = merged
        del pieces[q_id]
    return list(pieces.values())


def convex_pieces(outer: np.ndarray, holes: Sequence[np.ndarray] = ()) -> list[np.ndarray]:
    """Split a polygon with holes into convex pieces whose union is the polygon.

    Parameters
    ----------
    outer : (m, 2) float -- the outline, counter-clockwise, without a closing duplicate.
    holes : sequence of (h, 2) float -- the holes, clockwise (either orientation is accepted).

    Returns
    -------
    list of (p, 2) float arrays, each counter-clockwise and convex; a convex outline without holes
    comes back as itself (one piece). The pieces do not overlap.
    """
    outer = np.asarray(outer, dtype=float)
    if signed_area(outer) < 0:
        outer = outer[::-1]
    if not len(holes) and is_convex(outer):
        return [outer]
    rings = [outer] + [
        np.asarray(h, dtype=float)[::-1] if signed_area(np.asarray(h, dtype=float)) > 0 else np.asarray(h, dtype=float)
        for h in holes
    ]
    vertices = np.ascontiguousarray(np.concatenate(rings))
    ring_ends = np.cumsum([len(r) for r in rings])
    tris = _triangles(vertices, ring_ends)
    if not len(tris):
        raise InputError("polygon could not be triangulated (zero area or self-intersecting)")
    index = np.arange(len(vertices))
    starts = np.repeat(np.concatenate([[0], ring_ends[:-1]]), [len(r) for r in rings])
    sizes = np.repeat([len(r) for r in rings], [len(r) for r in rings])
    prev = starts + (index - starts - 1) % sizes
    nxt = starts + (index - starts + 1) % sizes
    pieces = [vertices[piece] for piece in _merge_convex(vertices, tris, prev, nxt)]
    reflex = int(np.count_nonzero(_cross(vertices[prev], vertices, vertices[nxt]) < 0))
    for turn in CUT_TURNS if len(pieces) > reflex + 1 else ():
        cut = _bisector_cuts(
            vertices, [list(range(a, b)) for a, b in zip(ring_ends - [len(r) for r in rings], ring_ends)], turn
        )
        if cut is not None and len(cut) < len(pieces):
            pieces = cut
        if len(pieces) <= reflex + 1:
            break
    return pieces


def _cross(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Turn of p -> q -> r (row-wise for (n, 2) arrays): > 0 left, < 0 right."""
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - q[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - q[..., 0])


def _inside(point: np.ndarray, ring: np.ndarray) -> bool:
    """Even-odd point-in-ring test."""
    a, b = ring, np.roll(ring, -1, axis=0)
    straddle = (a[:, 1] > point[1]) != (b[:, 1] > point[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[:, 0] + (point[1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(straddle & (x > point[0])) % 2)


def _first_reflex(vertices: list, ring: list[int]) -> int | None:
    """Position in ``ring`` of a vertex turning right by more than a rounding error, or None."""
    pts = np.asarray([vertices[k] for k in ring])
    prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
    size = np.linalg.norm(pts - prev, axis=1) * np.linalg.norm(nxt - pts, axis=1)
    hits = np.nonzero(_cross(prev, pts, nxt) < -1e-9 * size)[0]
    return int(hits[0]) if len(hits) else None


def _ray_hit(
    vertices: list,
    poly: list[list[int]],
    ring_no: int,
    pos: int,
    origin: np.ndarray,
    direction: np.ndarray,
    scale: float,
) -> tuple[int, int, float, float] | None:
    """Nearest edge the ray leaves the polygon through: (ring, edge position, ray t, edge s)."""
    best = None
    for r, ring in enumerate(poly):
        p = np.asarray([vertices[k] for k in ring])
        e = np.roll(p, -1, axis=0) - p
        w = p - origin
        den = direction[0] * e[:, 1] - direction[1] * e[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
            s = (w[:, 0] * direction[1] - w[:, 1] * direction[0]) / den
        ok = (den > 0) & (t > 1e-12 * scale) & (s >= -1e-12) & (s <= 1 + 1e-12)
        if r == ring_no:
            ok[pos] = ok[pos - 1] = False
        if ok.any():
            k = int(np.argmin(np.where(ok, t, np.inf)))
            if best is None or t[k] < best[2]:
                best = (r, k, float(t[k]), float(np.clip(s[k], 0.0, 1.0)))
    return best


def _drop_straight(piece: np.ndarray) -> np.ndarray:
    """A convex piece without the vertices where it goes straight on (to rounding)."""
    prev, nxt = np.roll(piece, 1, axis=0), np.roll(piece, -1, axis=0)
    size = np.linalg.norm(piece - prev, axis=1) * np.linalg.norm(nxt - piece, axis=1)
    return piece[_cross(prev, piece, nxt) > 1e-9 * size]


# Cuts run along the bisector turned by these angles (radians), tried in turn until one gives at most
# reflex + 1 pieces: any direction inside a reflex angle resolves it, and a small turn takes a cut
# off a degenerate alignment (a square hole's opposite corners cut along one diagonal line, whose
# ray then runs exactly through the other cut's end).
CUT_TURNS = (0.0, 1e-6, -1e-6, 1e-3)


def _bisector_cuts(vertices: np.ndarray, rings: list[list[int]], turn: float = 0.0) -> list[np.ndarray] | None:
    """Convex pieces by cutting from every reflex vertex along its angle bisector (turned by
    ``turn`` radians) to the nearest boundary point (at most reflex + 1 pieces). Rings hold vertex
    indices, material on the left; a cut to another ring joins the two rings, a cut to its own
    ring splits the polygon."""
    pts: list = [tuple(p) for p in vertices]
    scale = float(np.abs(vertices).max())
    queue = [rings]
    done: list[list[int]] = []
    for _ in range(4 * len(pts) + 16):
        if not queue:
            return [_drop_straight(np.asarray([pts[k] for k in ring])) for ring in done]
        poly = queue.pop()
        found = next(((r, i) for r, ring in enumerate(poly) if (i := _first_reflex(pts, ring)) is not None), None)
        if found is None:
            if len(poly) != 1:
                return None
            done.append(poly[0])
            continue
        r, i = found
        ring = poly[r]
        v = np.asarray(pts[ring[i]])
        to_next = np.asarray(pts[ring[(i + 1) % len(ring)]]) - v
        to_prev = np.asarray(pts[ring[i - 1]]) - v
        bisector = -(to_next / np.hypot(*to_next) + to_prev / np.hypot(*to_prev))
        if np.hypot(*bisector) < 1e-12:
            bisector = np.array([-to_next[1], to_next[0]])
        if turn:
            c, s_ = np.cos(turn), np.sin(turn)
            bisector = np.array([c * bisector[0] - s_ * bisector[1], s_ * bisector[0] + c * bisector[1]])
        hit = _ray_hit(pts, poly, r, i, v, bisector / np.hypot(*bisector), scale)
        if hit is None:
            return None
        h_ring_no, k, t, s = hit
        h_ring = poly[h_ring_no]
        if s < 1e-9:
            j = k
        elif s > 1 - 1e-9:
            j = (k + 1) % len(h_ring)
        else:
            pts.append(tuple(v + t * bisector / np.hypot(*bisector)))
            h_ring.insert(k + 1, len(pts) - 1)
            j = k + 1
            if h_ring_no == r and j <= i:
                i += 1
        rest = [g for n, g in enumerate(poly) if n not in (r, h_ring_no)]
        if h_ring_no != r:
            a = ring[i:] + ring[:i]  # starts at the reflex vertex
            b = h_ring[j:] + h_ring[:j]  # starts at the hit point
            queue.append([a[1:] + [a[0]] + b + [b[0], a[0]]] + rest)
            continue
        lo, hi = min(i, j), max(i, j)
        parts = [ring[lo : hi + 1], ring[hi:] + ring[: lo + 1]]
        areas = [signed_area(np.asarray([pts[k] for k in part])) for part in parts]
        outers = [part for part, area in zip(parts, areas) if area > 0]
        holes = [part for part, area in zip(parts, areas) if area <= 0] + rest
        if len(outers) == 1:
            queue.append(outers + holes)
            continue
        groups = [[part] for part in outers]
        outer_pts = [np.asarray([pts[k] for k in part]) for part in outers]
        for hole in holes:
            first = np.asarray(pts[hole[0]])
            groups[0 if _inside(first, outer_pts[0]) else 1].append(hole)
        queue.extend(groups)
    return None
