"""Route classes in the plane: the shortest route of each of the K cheapest homotopy classes
between the ends, in the free space of the obstacles grown by the tolerance, and the least-squares
control polygon that starts the anneal in a class.

Method. The grown pieces (:mod:`routes_scene`: circumscribed polygons, conservative) are the
obstacles; pieces that overlap after growing form one "hole" of the free space (a component,
:func:`routes_widest.components`). The shortest route in any homotopy class is a taut polyline
bending only at grown vertices, so the search runs on the tangent visibility graph
(:mod:`routes_graph`: common tangents of piece pairs, tangents from the ends, the pieces' edges;
each kept when it enters no grown piece). Each directed edge records on which side of it the
piece of its end vertex lies; a taut route keeps that side when it leaves the vertex.

Classes are told apart by the **reduced word of crossings of one reference ray per hole**
(:class:`routes_graph.Rays`): crossing hole c's ray appends +(c+1) or -(c+1) by direction, and a
letter next to its inverse cancels. The word is a homotopy invariant (deforming a route across a
ray adds or removes a cancelling pair; no route crosses a ray where it runs inside a hole; the
rays never meet), and reduced words are the elements of the free group of the punctured plane,
so it separates routes that wind differently around several holes, which the H-signature (a
homology invariant: winding numbers only) cannot. It is also cheap: an edge's crossings are
computed once, and a route near the chord has a short word (() is the chord's own class).
Signatures depend on (scene, t, start, end): compare them within one call, or through
:func:`route_signature`.

Enumeration is A* over the covering graph: states (vertex, side, word), heuristic the distance to
the end (consistent), so goal states pop in order of length and the first K words reaching the
end are the K cheapest classes. Routes that cross themselves (loops around a hole) are skipped
(``simple``); classes longer than ``ratio`` x the shortest are not searched.

The cap (so a 1000-piece drawing stays cheap): a route of length L lies in the ellipse
|x - start| + |x - end| <= L, so for a bound L only pieces whose box meets that ellipse matter;
at most ``max_pieces`` of them are kept (the nearest by that measure), which lowers the bound to
the measure of the first one left out (routes shorter than that cannot touch it: still exact).
The bound starts at (1 + FIRST_EXCESS) x the chord and its excess over the chord doubles (up to
ratio x the shortest route) until K classes are found or every class within ratio x the shortest
is -- thin ellipses first, since in clutter the cheapest classes are all near the chord; scenes
with at most SMALL_SCENE pieces within the final bound are built at once. The cap doubles, up to
4 x ``max_pieces``, when it holds the bound down (beyond that only while no class is found, so a
connected scene never returns none; the classes returned are then the cheapest, but fewer than K). Nodes and edges outside the ellipse are dropped
before any test.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from ..geometry.bspline import BSplineCurve, make_knots
from .routes_graph import Rays, TangentGraph, build_graph, ellipse_measure
from .routes_scene import SIDES, RouteScene, cross2
from .routes_widest import _ends, components, connected

FIRST_EXCESS = 0.005  # the first graph holds routes up to (1 + this) x the chord; the excess doubles
SMALL_SCENE = 40  # ... unless this few pieces lie within the final bound: then all at once
FINE_SIDES = 64  # growth used when the default one closes a passage (bulge 0.12 % of t)


@dataclass(frozen=True)
class RouteClass:
    """One homotopy class: its shortest route ``path`` (m, 2) from start to end (bending at grown
    vertices; dim 3 in routes3d), its ``length``, and its ``signature`` (the reduced ray-crossing
    word: letter +-(c+1) for hole c; in 3D the class's index)."""

    path: np.ndarray
    length: float
    signature: tuple[int, ...]


def _reduce(word: tuple[int, ...], letters: tuple[int, ...]) -> tuple[int, ...]:
    out = list(word)
    for x in letters:
        if out and out[-1] == -x:
            out.pop()
        else:
            out.append(x)
    return tuple(out)


def is_simple(path: np.ndarray) -> bool:
    """True when the polyline (m, 2) visits no vertex twice and no two of its segments cross."""
    if len(np.unique(np.round(path, 12), axis=0)) < len(path):
        return False
    a, b = path[:-1], path[1:]
    d = b - a
    o1 = cross2(d[:, None], a[None] - a[:, None])
    o2 = cross2(d[:, None], b[None] - a[:, None])
    cross = (o1 * o2 < 0) & ((o1 * o2).T < 0)
    idx = np.arange(len(a))
    return not np.any(cross & (np.abs(idx[:, None] - idx[None]) >= 2))


def _search(graph: TangentGraph, k: int, ratio: float, simple: bool, max_states: int) -> list[RouteClass]:
    xy, adj = graph.xy, graph.adjacency()
    start, end = len(xy) - 2, len(xy) - 1
    h = np.linalg.norm(xy - xy[end], axis=1).tolist()
    limit = graph.reach * (1 + 1e-12)
    State = tuple[int, int, tuple[int, ...]]  # (vertex, side, word)
    first: State = (start, 0, ())
    best: dict[State, float] = {first: 0.0}
    parent: dict[State, State | None] = {first: None}
    heap: list[tuple[float, float, int, State]] = [(h[start], 0.0, 0, first)]
    classes: list[RouteClass] = []
    pushed = pops = 0
    while heap and pops < max_states:
        f, g, _, key = heapq.heappop(heap)
        if f > limit:
            break
        if g > best[key]:
            continue
        pops += 1
        node, side, word = key
        if node == end:
            nodes: list[int] = []
            at: State | None = key
            while at is not None:
                nodes.append(at[0])
                at = parent[at]
            path = xy[nodes[::-1]]
            if simple and not is_simple(path):
                continue
            classes.append(RouteClass(path, g, word))
            limit = min(limit, ratio * classes[0].length * (1 + 1e-12))
            if len(classes) >= k:
                break
            continue
        for dst, dside, letters, length in adj.get((node, side), ()):
            ng = g + length
            nf = ng + h[dst]
            if nf > limit:
                continue
            nkey = (dst, dside, _reduce(word, letters) if letters else word)
            if ng < best.get(nkey, np.inf):
                best[nkey], parent[nkey] = ng, key
                pushed += 1
                heapq.heappush(heap, (nf, ng, pushed, nkey))
    return classes


def route_classes(
    scene: RouteScene,
    start,
    end,
    t: float,
    *,
    k: int = 6,
    ratio: float = 2.5,
    sides: int = SIDES,
    max_pieces: int = 150,
    simple: bool = True,
    max_states: int = 200_000,
) -> list[RouteClass]:
    """The shortest routes of the (up to) k cheapest homotopy classes from start to end that keep
    the tolerance t (with the conservative circumscribed growth), sorted by length; classes longer
    than ``ratio`` x the shortest are not searched (the search goes as far as the shortest takes,
    ratio x the chord first, then twice as far each time). [] when no route exists in the grown free
    space (see :func:`routes_widest.widest_passage` for why); when only the bulge of the
    ``sides``-gon closes the passage (t within 2 % below t*), the search reruns with FINE_SIDES.
    ``max_pieces``: the cap (module docstring); ``max_states``: popped search states at most (a
    guard, not hit on the test scenes)."""
    s, e = _ends(start, end)
    if not connected(scene, s, e, t, sides):
        if sides >= FINE_SIDES or not connected(scene, s, e, t, FINE_SIDES):
            return []
        sides = FINE_SIDES  # a passage only the polygons' bulge closes: grow finer
    chord = float(np.linalg.norm(e - s))
    if chord == 0.0:
        return [RouteClass(np.array([s, e]), 0.0, ())]
    grown, rays = scene.grown(t, sides), Rays.of(scene, components(scene, t, sides), s, e)
    measure = np.sort(ellipse_measure(grown, s, e))
    excess, cap, target = FIRST_EXCESS, int(max_pieces), ratio * chord
    # the shortest route is no longer than the chord plus the boundaries it detours along: the
    # pieces' boxes' perimeters and the keep-in's (twice that, to be safe)
    frame = (
        0.0
        if scene.keep_in is None
        else float(np.linalg.norm(np.diff(scene.keep_in, axis=0, append=scene.keep_in[:1]), axis=1).sum())
    )
    longest = 2.0 * (chord + 2.0 * float(np.sum(grown.hi - grown.lo)) + frame)
    classes: list[RouteClass] = []
    for _ in range(40):
        bound = min(chord * (1 + excess), target)
        if np.searchsorted(measure, target, side="right") <= SMALL_SCENE:
            bound = target  # few pieces up to the target: all at once
        graph = build_graph(scene, grown, rays, s, e, bound, cap)
        classes = _search(graph, k, ratio, simple, max_states)
        if classes:
            target = ratio * classes[0].length
        if len(classes) >= k or (classes and graph.reach >= target * (1 - 1e-12)):
            return classes
        if not classes and graph.reach >= target * (1 - 1e-12):
            if target >= longest:
                return classes  # no shortest route is that long: the search ran out of states
            target *= 2  # the ends are connected: the shortest route is longer than ratio x the chord
        if graph.reach < bound:  # the cap holds the bound down
            if classes and cap >= 4 * max_pieces:
                return classes
            cap *= 2  # (without a class, until one is found)
        else:
            excess *= 2
    return classes


def route_signature(scene: RouteScene, path: np.ndarray, t: float, sides: int = SIDES) -> tuple[int, ...]:
    """The signature :func:`route_classes` gives the class of any polyline ``path`` (m, 2) from
    start to end (e.g. a user's drawn path, to tell whether its class is among the routes found);
    meaningful when the path keeps out of the grown pieces."""
    path = np.asarray(path, dtype=float)
    rays = Rays.of(scene, components(scene, t, sides), path[0], path[-1])
    word: tuple[int, ...] = ()
    for letters in rays.letters(path[:-1], path[1:]):
        word = _reduce(word, letters)
    return word


def fit_control_polygon(
    path: np.ndarray, n_control: int, order: int, knots: str | np.ndarray = "clamped", samples: int | None = None
) -> np.ndarray:
    """Control points (n_control, dim) of the B-spline (given order and knots, as
    :class:`BSplineCurve` takes them) nearest a route polyline ``path`` (m, dim) in least squares,
    the first and last control points fixed at the path's ends (so the curve interpolates them).

    The polyline is sampled densely (``samples``, default max(200, 20 n_control), plus its
    vertices) and each sample's parameter is its arc-length fraction mapped onto the knot domain,
    which for uniform knots spreads the control points along the route like the anneal's evenness
    term wants. The interior control points solve the least-squares problem with the ends'
    contributions moved to the right-hand side (exact constrained solution)."""
    system = fit_system(path, n_control, order, knots, samples)
    if isinstance(system, np.ndarray):
        return system
    points, basis, ends = system
    return solve_fit(basis, points, ends)


def fit_system(
    path: np.ndarray, n_control: int, order: int, knots: str | np.ndarray = "clamped", samples: int | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fit_control_polygon`'s least-squares system: the path's samples (s, dim), the basis
    at their parameters (s, n_control) and the two ends (2, dim); or, when there is nothing to fit
    (2 control points, a one-point path), the straight control polygon itself."""
    path = np.asarray(path, dtype=float)
    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    path = np.vstack([path[:1], path[1:][step > 0]]) if len(path) > 1 else path
    knots = make_knots(knots, n_control, order)
    ends = np.array([path[0], path[-1]])
    if n_control == 2 or len(path) < 2:
        return np.linspace(ends[0], ends[1], n_control)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    frac = np.unique(np.r_[np.linspace(0.0, 1.0, samples or max(200, 20 * n_control)), arc / arc[-1]])
    points = np.column_stack([np.interp(frac * arc[-1], arc, path[:, d]) for d in range(path.shape[1])])
    lo, hi = float(knots[0]), float(knots[-1])
    basis = BSplineCurve(np.zeros((n_control, path.shape[1])), order, knots).basis_matrix(
        np.clip(lo + frac * (hi - lo), lo, hi)
    )
    return points, basis, ends


def solve_fit(basis: np.ndarray, targets: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The control points, ends fixed, whose curve at the basis's parameters is nearest ``targets``
    in least squares (the ends' contributions moved to the right-hand side)."""
    rhs = targets - basis[:, :1] @ ends[:1] - basis[:, -1:] @ ends[1:]
    inner = np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)[0]
    return np.vstack([ends[:1], inner, ends[1:]])
