"""Route classes in space: a topological PRM in the free space of the solids grown by the
tolerance, after Fast-Planner's topo_prm (Zhou, Gao, Shen, "Robust real-time UAV replanning using
guided gradient-based optimization and topological paths", ICRA 2020).

Growth is conservative: a convex piece grown by t is the intersection of the half-spaces
n . x <= h(n) + t (h its support function) over its own face normals and 90 fixed directions
(the 26 of a cube's faces, edges and corners and 64 spread over the sphere by a Fibonacci
lattice). Every such half-space holds the true t-offset, so a point outside the intersection is
farther than t from the piece. Boxes are exact on their faces; the bulge over the true offset is
up to 9 % of t at a box's edges (1 / cos 22.5 deg). So that the bulge never swallows an end that
keeps t, each piece also gets the plane facing each end. Collision of a segment with a grown
piece is Cyrus-Beck clipping against those planes; the pieces a test can meet are found through
a uniform grid of their grown boxes (routes3d_grid), so a test costs the pieces near it, not the
scene's count, with the verdicts of testing every piece (``cull=False``, the reference).

The roadmap (deterministic: numpy Generator with ``seed``): samples in the narrow passages between
pieces first (``_gap_samples``), then uniform ones in the box around the chord
(``margin`` x chord wider on every side, widened out to the grown pieces), are classified against the guards so far (the ends
first): a sample that sees no guard becomes a guard; one that sees two becomes a connector
between them unless an existing connector of that pair gives an equivalent path (then the
shorter of the two stays). Paths from start to end in the guard-connector graph (depth-first,
at most ``max_raw``) are shortened by string pulling on a dense resampling, then deduplicated
by deformation: two paths are one class when the straight segments between corresponding
points (same arc-length fraction) are all collision-free (uniform visibility deformation).
The K shortest distinct classes are returned.

In 3D there is no enclosure test (no ``connected``): no route found is not a proof. An end
within t of a solid is detected exactly (:func:`end_clearance_3d`) and yields no routes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.obstacles import PackedObstacles, hull_triangles
from splinesynth.pipeline.routes import RouteClass
from splinesynth.pipeline.routes3d_grid import Free


def _directions() -> np.ndarray:
    cube = np.array(
        [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)], dtype=float
    )
    n = 64
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    fib = np.column_stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])
    d = np.vstack([cube, fib])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


DIRECTIONS = _directions()  # (90, 3)
SAMPLES = 800  # the roadmap's samples in the chord's box (as densely beyond it), ...
MAX_SAMPLES = 4000  # ... at most this many in all
RETRY_SAMPLES = 4  # classes_at_t_3d samples again this many times as densely when it found no route
GAP_WIDTH = 4.0  # passages narrower than this x t between two pieces' boxes get samples of their own ...
GAP_PAIRS = 500  # ... for this many pairs at most (the nearest the chord's line), ...
GAP_STEPS = 64  # ... this many points tested on the segment between their centres, ...
GAP_REACH = 8  # ... and mouths up to this many t before and after along the chord
GAP_MAX_PIECES = 5000  # (not in scenes of more pieces)
_EPS = 1e-10


@dataclass(frozen=True)
class SolidScene:
    """Convex solid pieces (each (p, 3) vertices) and their owners (P,) int; the hulls' triangles
    packed as PackedObstacles' solid layout for the exact distances."""

    pieces: tuple[np.ndarray, ...]
    owners: np.ndarray
    corners: np.ndarray
    planes: np.ndarray
    piece_start: np.ndarray
    scale: float
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def build(cls, pieces: Sequence[np.ndarray], owners: Sequence[int] | np.ndarray | None = None) -> SolidScene:
        pieces = tuple(np.asarray(p, dtype=float).reshape(-1, 3) for p in pieces)
        owners_arr = np.arange(len(pieces)) if owners is None else np.asarray(owners, dtype=np.int64)
        if owners_arr.shape != (len(pieces),):
            raise InputError(f"owners: expected {len(pieces)} obstacle indices, got shape {owners_arr.shape}")
        corners, planes, start = [], [], [0]
        for p in pieces:
            c, pl = hull_triangles(p)
            corners.append(c)
            planes.append(pl)
            start.append(start[-1] + len(pl))
        pts = np.concatenate(pieces) if pieces else np.zeros((1, 3))
        size = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
        scale = max(size + 1e-4 * float(np.abs(pts).max()), 1e-300)  # as RouteScene.scale
        return cls(
            pieces,
            owners_arr,
            np.concatenate(corners) if corners else np.zeros((0, 3)),
            np.concatenate(planes) if planes else np.zeros((0, 4)),
            np.asarray(start, dtype=np.int64),
            scale,
        )

    @classmethod
    def from_packed(cls, packed: PackedObstacles) -> SolidScene:
        """A solid PackedObstacles: piece j's vertices are the distinct corners of its triangles,
        in lexicographic order (as np.unique(axis=0) gives them; sorted for all pieces at once)."""
        v = packed.vertices.reshape(-1, 3)
        piece = np.repeat(np.arange(packed.piece_start.size - 1), 3 * np.diff(packed.piece_start))
        order = np.lexsort((v[:, 2], v[:, 1], v[:, 0], piece))
        v, piece = v[order], piece[order]
        new = np.r_[True, (piece[1:] != piece[:-1]) | np.any(v[1:] != v[:-1], axis=1)]
        cut = np.searchsorted(piece[new], np.arange(1, packed.piece_start.size - 1))
        return cls.build(np.split(v[new], cut), packed.piece_obstacle)

    @property
    def eps(self) -> float:
        return _EPS * self.scale

    def grown(self, t: float, directions: np.ndarray = DIRECTIONS) -> np.ndarray:
        """Half-spaces (P, F, 4) (n, h: n . x <= h inside; padded with 0 . x <= 1) of the pieces
        grown by t + 2 eps: their face normals and ``directions``. Cached per t; the normals per
        set of face normals (a scene of boxes has one)."""
        key = (float(t), len(directions))
        if key not in self._cache:
            if not t > 0:
                raise InputError(f"tolerance must be > 0, got {t}")
            sets: list[np.ndarray] = []
            normals: dict[bytes, np.ndarray] = {}
            for j, p in enumerate(self.pieces):
                faces = np.round(self.planes[self.piece_start[j] : self.piece_start[j + 1], :3], 12)
                n = normals.get(faces.tobytes())
                if n is None:
                    n = normals[faces.tobytes()] = np.unique(np.vstack([faces, np.round(directions, 12)]), axis=0)
                sets.append(np.column_stack([n, (p @ n.T).max(axis=0) + t + 2 * self.eps]))
            planes = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (len(sets), max((len(x) for x in sets), default=1), 1))
            for j, x in enumerate(sets):
                planes[j, : len(x)] = x
            self._cache[key] = planes
        return self._cache[key]


def _nearest(scene: SolidScene, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact signed distance (P,) from a point (3,) to each piece (negative inside: the largest
    plane gap) and the nearest point (P, 3) of each (outside: on the nearest hull triangle, by
    projection or on its edges)."""
    tri = scene.corners.reshape(-1, 3, 3)
    n, gap = scene.planes[:, :3], scene.planes[:, :3] @ point - scene.planes[:, 3]
    foot = point - gap[:, None] * n
    edge = np.roll(tri, -1, axis=1) - tri  # (T, 3, 3)
    inside = np.all(np.einsum("tik,tk->ti", np.cross(edge, foot[:, None] - tri), n) >= 0, axis=1)
    rel = point - tri
    lam = np.clip(np.einsum("tik,tik->ti", rel, edge) / np.maximum(np.einsum("tik,tik->ti", edge, edge), 1e-300), 0, 1)
    on_edge = tri + lam[..., None] * edge
    k = np.linalg.norm(point - on_edge, axis=2).argmin(axis=1)
    near = np.where(inside[:, None], foot, on_edge[np.arange(len(tri)), k])
    dist = np.linalg.norm(point - near, axis=1)
    first = scene.piece_start[:-1]
    least = np.minimum.reduceat(dist, first)
    at = np.flatnonzero(dist == np.repeat(least, np.diff(scene.piece_start)))
    best = at[np.searchsorted(at, first)]  # each piece's first triangle at its least distance
    worst = np.maximum.reduceat(gap, first)
    inside = worst <= 0
    return np.where(inside, worst, dist[best]), np.where(inside[:, None], point, near[best])


def end_clearance_3d(scene: SolidScene, point) -> tuple[float, int]:
    """Exact signed distance from a point (3,) to the nearest solid piece (negative inside) and
    that piece's owner; (inf, -1) without pieces."""
    if not scene.pieces:
        return float("inf"), -1
    signed, _ = _nearest(scene, np.asarray(point, dtype=float).reshape(3))
    j = int(np.argmin(signed))
    return float(signed[j]), int(scene.owners[j])


def _free_space(scene: SolidScene, t: float, ends: tuple[np.ndarray, ...], cull: bool = True) -> Free:
    """The collision tests against the pieces grown by t (routes3d_grid.Free): their boxes, the
    coarse planes (face normals and the 26 cube directions: a superset, so missing it settles the
    case), the fine planes (all directions), and per piece the plane facing each end (normal from
    its nearest point to the end, offset t past it, or the end's own distance if less -- never
    less than t), so an end that keeps t from every piece is outside every grown piece, whatever
    the bulge of the other planes."""
    facing = []
    for end in ends:
        dist, near = _nearest(scene, end)
        n = (end - near) / np.maximum(dist, 1e-300)[:, None]
        facing.append(np.column_stack([n, np.einsum("pk,pk->p", n, near) + np.minimum(t + 2 * scene.eps, dist)]))
    extra = np.stack(facing, axis=1)  # (P, len(ends), 4)
    fine = np.concatenate([scene.grown(t), extra], axis=1)
    coarse = np.concatenate([scene.grown(t, DIRECTIONS[:26]), extra], axis=1)
    grow = t + 2 * scene.eps
    lo = np.array([p.min(axis=0) - grow for p in scene.pieces]).reshape(-1, 3)
    hi = np.array([p.max(axis=0) + grow for p in scene.pieces]).reshape(-1, 3)
    return Free(lo, hi, coarse, fine, scene.eps, cull)


def _length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _densify(path: np.ndarray, step: float) -> np.ndarray:
    """The polyline with each segment split into ceil(length / step) equal parts."""
    d = np.diff(path, axis=0)
    n = np.maximum(np.ceil(np.linalg.norm(d, axis=1) / step).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(n)), n)
    k = np.arange(1, len(seg) + 1) - np.repeat(np.cumsum(n) - n, n)
    return np.vstack([path[:1], path[:-1][seg] + (k / n[seg])[:, None] * d[seg]])


def _shortcut(path: np.ndarray, free: Free, step: float, passes: int = 3) -> np.ndarray:
    """String pulling: from each kept point, jump to the last point of the dense resampling
    before the first one it cannot see; repeated on the result."""
    for _ in range(passes):
        new = free.pull(_densify(path, step))
        if _length(new) >= _length(path) - 1e-12 * max(_length(path), 1.0):
            break
        path = new
    return path


def _relax(path: np.ndarray, free: Free, step: float, sweeps: int = 20) -> np.ndarray:
    """Tighten a route: subdivide it, then move the interior points (odd ones, then even ones,
    all at once) toward their neighbours' midpoint by the largest of 1, 1/2, 1/4, 1/8 of the way
    that keeps both adjacent segments free; string-pull the result. Kept only when shorter and
    still of the same class."""
    pts = _densify(path, max(step * 2, _length(path) / 48))
    for _ in range(sweeps):
        moved = False
        for first in (1, 2):
            idx = np.arange(first, len(pts) - 1, 2)
            if not len(idx):
                continue
            target = 0.5 * (pts[idx - 1] + pts[idx + 1]) - pts[idx]
            fracs = np.array([1.0, 0.5, 0.25, 0.125])
            q = pts[idx][None] + fracs[:, None, None] * target[None]  # (4, n, 3)
            before = np.broadcast_to(pts[idx - 1], q.shape).reshape(-1, 3)
            after = np.broadcast_to(pts[idx + 1], q.shape).reshape(-1, 3)
            flat = q.reshape(-1, 3)
            ok = (free.segments(before, flat) & free.segments(flat, after)).reshape(q.shape[:2])
            best = np.argmax(ok, axis=0)  # the largest step that is free
            go = ok.any(axis=0) & (np.abs(target).max(axis=1) > 1e-9 * step)
            pts[idx[go]] = q[best[go], np.nonzero(go)[0]]
            moved |= bool(go.any())
        if not moved:
            break
    out = _shortcut(pts, free, step, passes=1)
    if _length(out) < _length(path) and _same_class(out, path, free, step):
        return out
    return path


def _same_class(p: np.ndarray, q: np.ndarray, free: Free, step: float) -> bool:
    """Uniform visibility deformation: the segments between points at equal arc-length
    fractions of p and q are all collision-free."""
    return free.deformable(p, q, max(10, int(np.ceil(max(_length(p), _length(q)) / step))))


def _raw_paths(adj: list[list[int]], start: int, end: int, max_raw: int, max_depth: int) -> list[list[int]]:
    out: list[list[int]] = []
    stack = [(start, [start])]
    while stack and len(out) < max_raw:
        node, path = stack.pop()
        if node == end:
            out.append(path)
            continue
        if len(path) > max_depth:
            continue
        for nxt in reversed(adj[node]):
            if nxt not in path:
                stack.append((nxt, path + [nxt]))
    return out


def _sampling_box(
    scene: SolidScene, s: np.ndarray, frame: np.ndarray, chord: float, t: float, margin: float, reach: float
):
    """(lo, hi) of the roadmap's samples in the chord's frame (rows u, v, w; origin s): the box
    ``margin`` x chord around the chord, widened to the grown pieces' extent (plus t, room to pass
    round them) but never past ``reach`` x chord. A window off to the side, or the way out of a
    box whose opening faces away from the end, lies outside the chord's box: sampled only there,
    it was never found."""
    lo, hi = np.array([-margin, -margin, -margin]) * chord, np.array([1 + margin, margin, margin]) * chord
    if reach > margin and scene.pieces:
        local = (np.concatenate(scene.pieces) - s) @ frame.T
        far_lo, far_hi = np.array([-reach, -reach, -reach]) * chord, np.array([1 + reach, reach, reach]) * chord
        lo = np.minimum(lo, np.maximum(local.min(axis=0) - 3 * t, far_lo))
        hi = np.maximum(hi, np.minimum(local.max(axis=0) + 3 * t, far_hi))
    return lo, hi


def _gap_samples(scene: SolidScene, free: Free, s: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
    """Samples in the narrow passages between pieces, first in the roadmap's order: for each pair
    of pieces whose boxes lie less than GAP_WIDTH x t apart (the GAP_PAIRS nearest the chord's
    start-end line), the middle of each free run of GAP_STEPS points on the segment between their
    centres (the passage's middle), then beyond it on both sides along the chord's direction (its
    mouths: the farthest of t, 2t, ... GAP_REACH t that sees it). A window 2.2 t wide leaves a free
    tunnel 0.2 t across, which uniform samples almost never hit, let alone three in line."""
    if len(scene.pieces) < 2 or len(scene.pieces) > GAP_MAX_PIECES:
        return np.zeros((0, 3))
    lo = np.array([p.min(axis=0) for p in scene.pieces])
    hi = np.array([p.max(axis=0) for p in scene.pieces])
    centre = 0.5 * (lo + hi)
    from scipy.spatial import cKDTree

    reach = float(np.linalg.norm(hi - lo, axis=1).max()) + GAP_WIDTH * t
    pairs = np.array(sorted(cKDTree(centre).query_pairs(reach)), dtype=np.int64).reshape(-1, 2)
    gap = np.maximum(np.maximum(lo[pairs[:, 1]] - hi[pairs[:, 0]], lo[pairs[:, 0]] - hi[pairs[:, 1]]), 0.0)
    pairs = pairs[np.linalg.norm(gap, axis=1) < GAP_WIDTH * t]
    mid = 0.5 * (centre[pairs[:, 0]] + centre[pairs[:, 1]])
    off = (mid - s) - np.outer((mid - s) @ u, u)  # distance from the chord's line
    pairs = pairs[np.argsort(np.linalg.norm(off, axis=1), kind="stable")[:GAP_PAIRS]]
    if not len(pairs):
        return np.zeros((0, 3))
    a, b = centre[pairs[:, 0]], centre[pairs[:, 1]]
    f = np.linspace(0.0, 1.0, GAP_STEPS)
    line = a[:, None, :] + f[None, :, None] * (b - a)[:, None, :]  # (n, GAP_STEPS, 3)
    ok = free.points(line.reshape(-1, 3)).reshape(len(pairs), GAP_STEPS)
    middles = []
    for row, pts in zip(ok, line):
        edges = np.flatnonzero(np.diff(np.r_[0, row.astype(np.int8), 0]))
        for first, last in zip(edges[::2], edges[1::2]):
            if first > 0 and last < GAP_STEPS:  # a free run between the two pieces, not beyond them
                middles.append(pts[(first + last - 1) // 2])
    if not middles:
        return np.zeros((0, 3))
    m = np.array(middles)
    out = [m]
    for sign in (1.0, -1.0):
        best = m.copy()
        for k in range(1, GAP_REACH + 1):
            x = m + sign * k * t * u
            seen = free.points(x) & free.segments(m, x)
            best[seen] = x[seen]
        out.append(best[np.any(best != m, axis=1)])
    return np.vstack(out)


def route_classes_3d(
    scene: SolidScene,
    start,
    end,
    t: float,
    *,
    k: int = 4,
    samples: int = SAMPLES,
    seed: int = 0,
    margin: float = 0.5,
    reach: float = 2.0,
    max_samples: int = MAX_SAMPLES,
    max_raw: int = 300,
    patience: int = 250,
    resolution: float | None = None,
    cull: bool = True,
    gaps: bool = True,
) -> list[RouteClass]:
    """Up to k shortest pairwise non-deformable routes (RouteClass with path (m, 3) and
    signature (i,), i the rank) from start to end in the free space of the pieces grown by t;
    [] when an end is within t of a solid (see :func:`end_clearance_3d`) or none is found.

    samples : roadmap samples drawn in the box ``margin`` x chord around the chord, and as
        densely in the rest of the sampling box (:func:`_sampling_box`: out to the pieces, at most
        ``reach`` x chord), at most ``max_samples`` in all; seed : the Generator's seed (same
        inputs, same routes); patience : sampling
        stops after this many samples in a row added no guard or connector; max_raw : paths
        enumerated in the roadmap; resolution : the step of resampling and deformation checks
        (default chord / 60); cull : find the pieces a test can meet through a grid of their
        boxes (the same routes as testing every piece, ``cull=False``, at a cost bounded for big
        scenes)."""
    s, e = (np.asarray(p, dtype=float).reshape(3) for p in (start, end))
    for p in (s, e):
        if end_clearance_3d(scene, p)[0] < t:
            return []
    chord = float(np.linalg.norm(e - s))
    if chord == 0.0:
        return [RouteClass(np.array([s, e]), 0.0, (0,))]
    if not scene.pieces:
        return [RouteClass(np.array([s, e]), chord, (0,))]
    free = _free_space(scene, t, (s, e), cull)
    step = resolution or chord / 60
    u = (e - s) / chord
    v = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    v /= np.linalg.norm(v)
    w = np.cross(u, v)
    rng = np.random.default_rng(seed)
    lo, hi = _sampling_box(scene, s, np.stack([u, v, w]), chord, t, margin, reach)
    share = float(np.prod(hi - lo) / ((1 + 2 * margin) * (2 * margin) ** 2 * chord**3))
    count = max(int(samples), min(int(max_samples), int(samples * share)))
    patience = int(patience * count / max(int(samples), 1))  # as patient per volume
    local = rng.uniform(lo, hi, size=(count, 3))
    pts = s + local[:, :1] * u + local[:, 1:2] * v + local[:, 2:] * w
    pts = pts[free.points(pts)]
    if gaps:
        pts = np.vstack([_gap_samples(scene, free, s, u, t), pts])
    nodes, guards = [s, e], [0, 1]
    adj: list[list[int]] = [[], []]
    connectors: dict[tuple[int, int], list[int]] = {}
    sees = [free.segments(pts, np.repeat(g[None], len(pts), axis=0)) for g in (s, e)]  # per guard
    coarse = max(step, chord / 25)
    quiet = 0
    for i, x in enumerate(pts):
        quiet += 1
        if quiet > patience:
            break
        seen = [g for g, row in zip(guards, sees) if row[i]][:2]
        if not seen:
            quiet = 0
            guards.append(len(nodes))
            nodes.append(x)
            adj.append([])
            row = np.zeros(len(pts), dtype=bool)
            row[i + 1 :] = free.segments(pts[i + 1 :], np.repeat(x[None], len(pts) - i - 1, axis=0))
            sees.append(row)
            continue
        if len(seen) < 2:
            continue
        g1, g2 = seen
        pair = connectors.setdefault((g1, g2), [])
        new = np.array([nodes[g1], x, nodes[g2]])
        via = [np.array([nodes[g1], nodes[c], nodes[g2]]) for c in pair]
        near = sorted(range(len(pair)), key=lambda m: float(np.linalg.norm(via[m][1] - x)))  # nearest first
        match = next((m for m in near if _same_class(new, via[m], free, coarse)), None)
        if match is not None:  # one class with an existing connector: keep the shorter
            if _length(new) < _length(via[match]):
                nodes[pair[match]] = x
            continue
        quiet = 0
        pair.append(len(nodes))
        adj.append([g1, g2])
        adj[g1].append(len(nodes))
        adj[g2].append(len(nodes))
        nodes.append(x)
    raw = [np.array([nodes[i] for i in p]) for p in _raw_paths(adj, 0, 1, max_raw, 2 * len(guards) + 1)]
    if free.segments(s[None], e[None])[0]:
        raw.append(np.array([s, e]))
    short = sorted((_shortcut(p, free, step) for p in raw), key=_length)
    kept: list[np.ndarray] = []
    for p in short:
        if not any(_same_class(p, q, free, step) for q in kept):
            kept.append(p)
            if len(kept) == k:
                break
    kept = sorted((_relax(p, free, step) for p in kept), key=_length)
    return [RouteClass(p, _length(p), (i,)) for i, p in enumerate(kept)]


def classes_at_t_3d(scene: SolidScene, start, end, t: float, roomy: float, *, seed: int = 0) -> list[RouteClass]:
    """The route classes from start to end that keep t, each class's route taken at ``roomy`` x t
    where a route found there deforms into it at t (room for the anneal), else at t; the shortest
    first. Classes are found at t: a passage between 2 t and 2 ``roomy`` t wide is closed at the
    margin, and searching there first hid it whenever any route was open there (a slot 2.4 t
    wide: a detour 30 % longer won)."""
    classes = route_classes_3d(scene, start, end, t, seed=seed)
    s, e = (np.asarray(p, dtype=float).reshape(3) for p in (start, end))
    if np.array_equal(s, e):  # a leg of no length (a waypoint on an end): its one route
        return classes
    if not classes:  # once more with RETRY_SAMPLES x the samples: a way out of a box through a window
        classes = route_classes_3d(
            scene, start, end, t, seed=seed, samples=SAMPLES * RETRY_SAMPLES, max_samples=MAX_SAMPLES * RETRY_SAMPLES
        )
    if not classes:
        return []
    free = _free_space(scene, t, (s, e))
    step = float(np.linalg.norm(e - s)) / 60
    out = list(classes)
    for wide in route_classes_3d(scene, s, e, roomy * t, seed=seed):
        match = next(
            (i for i, c in enumerate(out) if c is classes[i] and _same_class(wide.path, c.path, free, step)), None
        )
        if match is not None:
            out[match] = RouteClass(wide.path, wide.length, classes[match].signature)
    return sorted(out, key=lambda c: c.length)
