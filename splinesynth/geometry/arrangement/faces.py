"""Faces of a noded planar graph, by half-edges.

Edge k (u < v) gives half-edge 2k (u -> v) and 2k+1 (v -> u). Around every vertex the outgoing
half-edges are sorted by angle; the half-edge after h = (a -> b) on the face to h's left is the
one leaving b next clockwise from b -> a. Following these ``next`` links gives closed cycles:
bounded faces run counter-clockwise (positive area); each connected component also has one
clockwise cycle, its outer walk (the most negative area of the component).

An edge whose two half-edges lie on the same cycle bounds no face (a dangling line, or a bridge
between two loops): it is removed before the faces are taken, so components are what encloses
something. Components never touch one another (they would have been noded together), so their
nesting is decided exactly by a ray cast from one vertex: a component lies inside every other
component whose outer walk holds that vertex, and in the smallest bounded face that does.

Over the faces: ``face_parity`` walks the faces breadth-first from the unbounded one to tell which
closed paths (fill boundaries) surround each face, and ``boundary_cycles`` traces the boundary of
a set of faces into rings. Small ring helpers (area, even-odd test, an interior point, cutting a
ring that passes a vertex twice) close the module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.arrangement.graph import component_labels, ramp


@dataclass(frozen=True)
class Faces:
    """Half-edge structure of the non-dangling edges of a noded graph.

    points : (V, 2) the vertices;  kept : (E,) indices of the edges used (into the noded graph's
    edges); dangling : the others.
    origin, dest, next, cycle : (2E,) per half-edge (2k: kept edge k forward, 2k+1 backward).
    area : (C,) signed area per cycle;  component : (C,) component of each cycle;
    outer : (C,) bool, the cycle is its component's outer walk;
    depth : (n,) per component, how many other components enclose it;
    parent : (n,) per component, the bounded cycle holding it, or C (the unbounded face);
    face : (2E,) the face to the left of each half-edge: its cycle when bounded, else the parent
        face of its component. Faces are cycle ids; C stands for the unbounded face.
    """

    points: np.ndarray
    kept: np.ndarray
    dangling: np.ndarray
    origin: np.ndarray
    dest: np.ndarray
    next: np.ndarray
    cycle: np.ndarray
    area: np.ndarray
    component: np.ndarray
    outer: np.ndarray
    depth: np.ndarray
    parent: np.ndarray
    face: np.ndarray

    @property
    def unbounded(self) -> int:
        return len(self.area)


def half_edges(points: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin, dest, next) per half-edge (2E,) of the edges (E, 2) over points (V, 2)."""
    origin = edges.ravel()
    dest = edges[:, ::-1].ravel()
    d = points[dest] - points[origin]
    angle = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((angle, origin))
    pos = np.empty_like(order)
    pos[order] = np.arange(len(order))
    sorted_origin = origin[order]
    start = np.searchsorted(sorted_origin, origin, side="left")
    end = np.searchsorted(sorted_origin, origin, side="right")
    twin = np.arange(len(origin)) ^ 1
    p = pos[twin]
    before = np.where(p > start[twin], p - 1, end[twin] - 1)  # clockwise neighbour of the twin
    return origin, dest, order[before]


def cycles_of(nxt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cycles of a permutation ``nxt`` (m,): label (m,) per element and rank (m,), its position
    along its cycle from the cycle's smallest element (pointer doubling, O(m log m))."""
    m = len(nxt)
    if m == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    label = component_labels(m, np.arange(m), nxt)
    first = np.full(label.max() + 1, m)
    np.minimum.at(first, label, np.arange(m))
    succ = nxt.copy()
    last = nxt[...] == first[label]  # the element before its cycle's start
    succ[last] = np.flatnonzero(last)
    dist = np.where(last, 0, 1)
    for _ in range(int(np.ceil(np.log2(max(m, 2)))) + 1):
        dist = dist + dist[succ]
        succ = succ[succ]
    size = np.bincount(label)
    return label, size[label] - 1 - dist


def build_faces(points: np.ndarray, edges: np.ndarray) -> Faces:
    """Faces, components and their nesting for a noded graph (points (V, 2), edges (E, 2))."""
    center = 0.5 * (points.min(axis=0) + points.max(axis=0)) if len(points) else np.zeros(2)
    local = points - center
    kept = np.arange(len(edges))
    while True:
        origin, dest, nxt = half_edges(local, edges[kept])
        cycle, _ = cycles_of(nxt)
        bridge = cycle[0::2] == cycle[1::2]
        if not bridge.any():
            break
        kept = kept[~bridge]
    dangling = np.setdiff1d(np.arange(len(edges)), kept)
    twice = local[origin, 0] * local[dest, 1] - local[origin, 1] * local[dest, 0]
    n_cycles = int(cycle.max()) + 1 if len(cycle) else 0
    area = 0.5 * np.bincount(cycle, twice, minlength=n_cycles)
    n = len(points)
    vertex_comp = component_labels(n, edges[kept, 0], edges[kept, 1])
    component_of_cycle = np.zeros(n_cycles, dtype=np.int64)
    component_of_cycle[cycle] = vertex_comp[origin]
    comps, component_of_cycle = np.unique(component_of_cycle, return_inverse=True)
    n_comp = len(comps)
    by_area = np.lexsort((area, component_of_cycle))  # smallest (most negative) area first
    first = np.flatnonzero(np.diff(component_of_cycle[by_area], prepend=-1))
    outer = np.zeros(n_cycles, dtype=bool)
    outer[by_area[first]] = True
    depth, parent = _nesting(local, origin, dest, cycle, area, component_of_cycle, outer, n_comp)
    own = cycle
    face = np.where(outer[own], parent[component_of_cycle[own]], own)
    return Faces(points, kept, dangling, origin, dest, nxt, cycle, area, component_of_cycle, outer, depth, parent, face)


def _nesting(points, origin, dest, cycle, area, comp, outer, n_comp) -> tuple[np.ndarray, np.ndarray]:
    """Depth and parent face of each component. Component C can lie inside D only when D's box
    holds C's box; for those pairs a ray is cast to +x from one vertex of C against every
    half-edge of D (an edge counts once for each of the two cycles it lies on)."""
    n_cycles = len(area)
    depth = np.zeros(n_comp, dtype=np.int64)
    parent = np.full(n_comp, n_cycles, dtype=np.int64)
    if n_comp < 2:
        return depth, parent
    half_comp = comp[cycle]
    by_comp = np.argsort(half_comp, kind="stable")
    cuts = np.searchsorted(half_comp[by_comp], np.arange(n_comp + 1))
    probe = points[origin[by_comp[cuts[:-1]]]]  # (n_comp, 2): a vertex of each
    xy = points[origin[by_comp]]
    lo = np.minimum.reduceat(xy, cuts[:-1], axis=0)
    hi = np.maximum.reduceat(xy, cuts[:-1], axis=0)
    found = []
    for block in range(0, n_comp, 512):  # box containment, 512 rows at a time
        c = np.arange(block, min(block + 512, n_comp))
        holds = (
            (lo[None, :, 0] <= lo[c, None, 0])
            & (lo[None, :, 1] <= lo[c, None, 1])
            & (hi[None, :, 0] >= hi[c, None, 0])
            & (hi[None, :, 1] >= hi[c, None, 1])
        )
        holds[np.arange(len(c)), c] = False
        inner, outer_comp = np.nonzero(holds)
        found.append(np.column_stack([c[inner], outer_comp]))
    pairs = np.concatenate(found)
    hits = []
    for d in np.unique(pairs[:, 1]):
        who = pairs[pairs[:, 1] == d, 0]
        halves = by_comp[cuts[d] : cuts[d + 1]]
        hits.append(_ray_hits(points, origin[halves], dest[halves], cycle[halves], probe[who], who))
    holder, cyc = np.concatenate(hits, axis=1) if hits else np.zeros((2, 0), dtype=np.int64)
    is_outer = outer[cyc]
    np.add.at(depth, holder[is_outer], 1)
    holder, cyc = holder[~is_outer], cyc[~is_outer]
    order = np.lexsort((area[cyc], holder))  # smallest holding face first
    holder, cyc = holder[order], cyc[order]
    first = np.flatnonzero(np.diff(holder, prepend=-1))
    parent[holder[first]] = cyc[first]
    return depth, parent


def _ray_hits(points, origin, dest, cycle, probe, who) -> np.ndarray:
    """(2, k): (who, cycle) for every cycle holding a probe point (odd crossings of its +x ray);
    only half-edges whose y-span holds the probe's y are visited (probes sorted by y)."""
    by_y = np.argsort(probe[:, 1], kind="stable")
    py = probe[by_y, 1]
    ya, yb = points[origin, 1], points[dest, 1]
    lo = np.searchsorted(py, np.minimum(ya, yb), side="left")
    hi = np.searchsorted(py, np.maximum(ya, yb), side="left")
    count = hi - lo
    half = np.repeat(np.arange(len(origin)), count)
    k = by_y[np.repeat(lo, count) + ramp(count)]
    a, b, p = points[origin[half]], points[dest[half]], probe[k]
    x = a[:, 0] + (p[:, 1] - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    hit = x > p[:, 0]
    key, counts = np.unique(np.column_stack([who[k[hit]], cycle[half[hit]]]).reshape(-1, 2), axis=0, return_counts=True)
    return key[counts % 2 == 1].T


def faces_holding(faces: Faces, point: np.ndarray) -> np.ndarray:
    """The bounded faces (cycle ids) whose cycles hold ``point`` (2,), by one ray cast."""
    hits = _ray_hits(faces.points, faces.origin, faces.dest, faces.cycle, point[None, :], np.zeros(1, dtype=int))[1]
    return hits[~faces.outer[hits]]


def face_parity(faces: Faces, toggle: np.ndarray) -> np.ndarray:
    """(C + 1, F) bool: for every face and each of F closed paths, whether the path surrounds the
    face, i.e. is crossed an odd number of times on the way in from the unbounded face.
    ``toggle`` (E, F) bool says which paths run along each kept edge an odd number of times.
    A breadth-first walk over the faces, level by level."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, shortest_path

    n_faces = faces.unbounded + 1
    left, right = faces.face[0::2], faces.face[1::2]
    dual = coo_matrix((np.ones(len(left)), (left, right)), shape=(n_faces, n_faces)).tocsr()
    start = n_faces - 1
    order, pred = breadth_first_order(dual, start, directed=False, return_predecessors=True)
    level = shortest_path(dual, unweighted=True, directed=False, indices=start)
    pair = np.minimum(left, right) * n_faces + np.maximum(left, right)
    by_pair = np.argsort(pair, kind="stable")
    reached = order[1:]
    want = np.minimum(reached, pred[reached]) * n_faces + np.maximum(reached, pred[reached])
    via = np.full(n_faces, -1)
    via[reached] = by_pair[np.searchsorted(pair[by_pair], want)]  # an edge to the predecessor
    parity = np.zeros((n_faces, toggle.shape[1]), dtype=bool)
    for depth in np.unique(level[reached]):
        now = reached[level[reached] == depth]
        parity[now] = parity[pred[now]] ^ toggle[via[now]]
    return parity


def boundary_cycles(faces: Faces, material: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The boundary of the material faces (``material`` (C + 1,) bool) as cycles with material
    on their left (outlines counter-clockwise, holes clockwise): (half-edges (m,) cycle after
    cycle, each beginning at its lowest vertex, cycle sizes (c,), their signed areas (c,), and
    region (C + 1,): the material faces joined across edges with material on both sides share a
    label).

    At a vertex where several boundary edges meet, the cycle turns through the material faces
    to the next boundary edge clockwise, so two parts touching at a point stay two cycles."""
    face = faces.face
    mat = material[face]
    boundary = mat & ~mat[np.arange(len(face)) ^ 1]
    inner = mat[0::2] & mat[1::2]
    n_faces = len(material)
    region = component_labels(n_faces, face[0::2][inner], face[1::2][inner])
    hb = np.flatnonzero(boundary)
    nxt = faces.next[hb]
    todo = ~boundary[nxt]
    while todo.any():
        nxt[todo] = faces.next[nxt[todo] ^ 1]
        todo = ~boundary[nxt]
    local = np.full(len(face), -1)
    local[hb] = np.arange(len(hb))
    label, rank = cycles_of(local[nxt])
    order = np.lexsort((rank, label))
    lab, vertex = label[order], faces.origin[hb[order]]
    size = np.bincount(lab) if len(lab) else np.zeros(0, dtype=np.int64)
    offset = (np.cumsum(size) - size)[lab]
    lowest = np.full(len(size), np.iinfo(np.int64).max)
    np.minimum.at(lowest, lab, vertex)
    begin = np.full(len(size), len(hb))
    np.minimum.at(begin, lab, np.where(vertex == lowest[lab], np.arange(len(hb)), len(hb)))
    turn = offset + (np.arange(len(hb)) - offset + begin[lab] - offset) % size[lab]
    half = hb[order][turn]
    area = 0.5 * np.bincount(lab, _cross_sum(faces.points[faces.origin[half]], size), minlength=len(size))
    return half, size, area, region


def _cross_sum(pts: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Per vertex of rings stored one after another ((m, 2), ring sizes (c,)), the shoelace term
    x_i y_next - x_next y_i (summed per ring: twice the signed area)."""
    if not len(pts):
        return np.zeros(0)
    nxt = np.arange(len(pts)) + 1
    last = np.cumsum(size) - 1
    nxt[last] = last - size + 1
    c = pts - pts.mean(axis=0)
    return c[:, 0] * c[nxt, 1] - c[nxt, 0] * c[:, 1]


def split_pinches(ring: np.ndarray, push: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """A ring (m, 2) that passes a vertex twice, cut there into rings that do not (with the
    pushes (m,) of their edges): two parts touching at a point, or a hole touching its outline."""
    seen: dict[tuple[float, float], int] = {}
    path: list[int] = []
    out = []
    for k, (x, y) in enumerate(ring.tolist()):
        at = seen.get((x, y))
        if at is not None:  # a loop closes at this vertex
            loop = path[at:]
            for j in loop:
                seen.pop(tuple(ring[j].tolist()), None)
            out.append((ring[loop], push[loop]))
            path = path[:at]
        seen[(x, y)] = len(path)
        path.append(k)
    out.append((ring[path], push[path]))
    return [(r, p) for r, p in out if len(r) >= 3]


def interior_point(rings: list[np.ndarray]) -> np.ndarray:
    """A point (1, 2) inside a region (outline and holes): the centroid of its largest ear-cut
    triangle."""
    import mapbox_earcut

    verts = np.concatenate(rings)
    ends = np.cumsum([len(r) for r in rings]).astype(np.uint32)
    tri = mapbox_earcut.triangulate_float64(verts, ends).reshape(-1, 3)
    if not len(tri):
        return verts[:1]
    corners = verts[tri]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    return corners[np.argmax(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]))].mean(axis=0)[None]


def ring_area(ring: np.ndarray) -> float:
    """Shoelace area of a closed ring (m, 2): > 0 counter-clockwise."""
    x, y = ring[:, 0] - ring[0, 0], ring[:, 1] - ring[0, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))
