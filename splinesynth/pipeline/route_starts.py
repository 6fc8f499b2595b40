"""Starts for the restarts from the route classes between the ends (``routes.py`` in the plane,
``routes3d.py`` in space), and the proof that no route exists when the grown free space does not
connect the ends (the widest passage). The drawn path (or the chord) is always the first start,
so the user's route class is always tried. With waypoints (``[curve] through``) the route is a
chain of legs start -> w1 -> ... -> end: each leg's classes are found on their own and the
CANDIDATES shortest concatenations (one class per leg) become the starts, fitted to pass the
waypoints; no proof is claimed then (a leg blocked at the waypoint's own clearance may still be
passable within the through tolerance)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.obstacles import PackedObstacles
from splinesynth.geometry.waypoints import fit_through
from splinesynth.model.problem import Problem, onto_tangents
from splinesynth.model.units import unit_suffix
from splinesynth.pipeline.routes import RouteClass, fit_control_polygon, route_classes, route_signature
from splinesynth.pipeline.routes3d import SolidScene, classes_at_t_3d, end_clearance_3d
from splinesynth.pipeline.routes_scene import KEEP_IN, RouteScene, reachable_scene
from splinesynth.pipeline.routes_widest import Passage, widest_passage

ROUTE_MARGIN = 1.25  # a class's route is laid this x t from the obstacles where the class is open there
CANDIDATES = 6  # route classes enumerated: [anneal] routes get anneals first, the rest on escalation
MAX_PIECES = 20_000  # route classes in space are searched among at most this many convex pieces: the
# roadmap's tests go through a grid of the grown pieces' boxes (routes3d_grid), so its cost grows about
# linearly (measured in find_routes: 3,000 boxes 1.3-2.2 s, 20,000 boxes 7 s and 600 MB, most of it hulls);
# in the plane, sealed holes are filled (routes_scene.reachable_scene) and bigger scenes pair only near
# pieces (routes_graph.LOCAL_SCENE)
SAMPLES_FOR_SIGNATURE = 200  # points of a curve whose polyline is given its class


@dataclass(frozen=True)
class Start:
    """An initial control polygon (n+1, dim), where it came from ("drawn path", "route class 2
    of 6": the classes by length), its route class (None when unknown) and the route's polyline
    it was fitted to (None: the polygon itself), which a start with more control points is refitted
    to (the fitted polygon has lost the route's turns)."""

    control_points: np.ndarray
    label: str
    signature: tuple[int, ...] | None = None
    path: np.ndarray | None = None


@dataclass(frozen=True)
class Routes:
    """The starts (the drawn path first, then the route classes by length), the scene they came
    from (None in 3D or without obstacles), the tolerance the classes were searched at, and, when
    no route exists, the proof: the widest passage and a sentence saying it."""

    starts: tuple[Start, ...]
    scene: RouteScene | None = None
    searched_at: float = 0.0
    passage: Passage | None = None
    proof: str = ""


def _obstacle_name(problem: Problem, index: int) -> str:
    if index == KEEP_IN:
        return "the keep-in outline"
    source = problem.obstacles[index].source if 0 <= index < len(problem.obstacles) else ""
    return f"obstacle {index + 1}" + (f" ({source})" if source else "")


def _point(p: np.ndarray) -> str:
    """A point for a message, rounding noise (below 1e-12 of its size) shown as 0."""
    p = np.asarray(p, dtype=float)
    size = float(np.abs(p).max(initial=0.0))
    return "(" + ", ".join(f"{0.0 if abs(x) <= 1e-12 * size else x:.6g}" for x in p) + ")"


def length_text(problem: Problem, value: float) -> str:
    """A length for a message, with the drawing's unit when it has one: ``2.5 mm``, ``2.5``."""
    return f"{value:.6g}{unit_suffix(problem.units)}"


def proof_sentence(
    problem: Problem, passage: Passage, t: float, frame_scale: float = 1.0, frame_origin: np.ndarray | None = None
) -> str:
    """The proven infeasibility in words, in drawing units (the passage may have been found in the
    canonical frame: x_drawing = origin + scale x)."""
    origin = np.zeros(problem.dim) if frame_origin is None else frame_origin
    allows = passage.tolerance * frame_scale
    where = _point(origin + frame_scale * np.asarray(passage.point))
    keep = f"infeasible: no route keeps {length_text(problem, t * frame_scale)} from the obstacles"
    if passage.kind == "end":
        which = "start" if passage.end == 0 else "end"
        return (
            f"{keep}: the {which} {where} lies {length_text(problem, allows)} from "
            f"{_obstacle_name(problem, passage.obstacles[0])} (a route can keep at most {length_text(problem, allows)});"
            " move it or lower the tolerance"
        )
    if passage.kind == "enclosed":
        return f"{keep}: an end is walled in by obstacles that touch ({_obstacle_name(problem, passage.obstacles[0])})"
    a, b = passage.obstacles
    between = (
        f"inside {_obstacle_name(problem, a)}"
        if a == b
        else f"between {_obstacle_name(problem, a)} and {_obstacle_name(problem, b)}"
    )
    return f"{keep}; the widest passage allows {length_text(problem, allows)}, {between} near {where}"


def _fit(problem: Problem, route: RouteClass, through: np.ndarray | None = None) -> np.ndarray:
    """The start's control polygon fitted to a route (passing its vertices ``through``, the
    waypoints of a chained route)."""
    curve = problem.initial_curve
    if through is None:
        control = fit_control_polygon(route.path, curve.n_control, curve.order, np.asarray(curve.knots))
    else:
        control = fit_through(route.path, through, curve.n_control, curve.order, np.asarray(curve.knots))
    return onto_tangents(control, problem.start_tangent, problem.end_tangent)


def chain_legs(legs: list[list[RouteClass]], count: int) -> list[tuple[RouteClass, np.ndarray]]:
    """The ``count`` shortest routes made of one class per leg (each leg's classes from its
    waypoint to the next), shortest first, as (route, index of each joint in its path). Pruning
    to the ``count`` shortest prefixes after each leg is exact: a prefix outside them has
    ``count`` shorter ones, each completed by the same rest."""
    chains: list[tuple[float, tuple[int, ...]]] = [(0.0, ())]
    for leg in legs:
        grown = [(length + c.length, picks + (i,)) for length, picks in chains for i, c in enumerate(leg)]
        chains = sorted(grown)[:count]
    out = []
    for length, picks in chains:
        parts = [legs[0][picks[0]].path] + [legs[j][i].path[1:] for j, i in enumerate(picks) if j]
        joints = np.cumsum([len(p) for p in parts])[:-1] - 1
        out.append((RouteClass(np.vstack(parts), length, ()), joints.astype(np.int64)))
    return out


def _chained_starts(
    problem: Problem, classes_between: Callable[[np.ndarray, np.ndarray, float], list[RouteClass]], at: float
) -> list[tuple[RouteClass, np.ndarray]]:
    """The chained routes through the waypoints at tolerance ``at`` ([] when a leg has no class)."""
    P = problem.initial_curve.control_points
    stops = [P[0], *np.asarray(problem.through), P[-1]]
    legs = []
    for a, b in zip(stops[:-1], stops[1:]):
        leg = classes_between(np.asarray(a), np.asarray(b), at)
        if not leg:
            return []
        legs.append(leg)
    return chain_legs(legs, CANDIDATES)


def _through_routes(problem: Problem, packed: PackedObstacles, drawn: Start, seed: int) -> Routes:
    """The starts with waypoints: the drawn path (through them already), then the chained routes,
    each leg's classes found at t (:func:`_classes_at_t`, in space ``classes_at_t_3d``); never a proof."""
    t = float(problem.cost.tolerance)
    P = problem.initial_curve.control_points
    stops = np.vstack([P[:1], np.asarray(problem.through), P[-1:]])
    scene = None if problem.dim == 3 else reachable_scene(problem.obstacles, packed, stops)
    solids = SolidScene.from_packed(packed) if scene is None else None

    def between(a: np.ndarray, b: np.ndarray, at: float) -> list[RouteClass]:
        if solids is not None:
            return classes_at_t_3d(solids, a, b, at, ROUTE_MARGIN, seed=seed)
        assert scene is not None
        return _classes_at_t(scene, a, b, at)

    chains = _chained_starts(problem, between, t)
    if not chains:
        return Routes((drawn,), scene, t)
    if scene is not None:
        drawn = Start(drawn.control_points, drawn.label, curve_signature(scene, problem, drawn.control_points, t))
    starts = []
    for i, (route, joints) in enumerate(chains):
        label = f"route class {i + 1} of {len(chains)} through {len(joints)} waypoint{'s' * (len(joints) > 1)}"
        starts.append(Start(_fit(problem, route, joints), label, _signature(scene, route.path, t, i), route.path))
    return Routes((drawn, *starts), scene, t)


def _signature(scene: RouteScene | None, path: np.ndarray, at: float, rank: int) -> tuple[int, ...] | None:
    """A chained route's class: its ray-crossing word in the plane, its rank in space (as routes3d)."""
    if scene is None:
        return (rank,)
    try:
        return route_signature(scene, path, at)
    except ValueError:
        return None


def _classes_2d(problem: Problem, scene: RouteScene, t: float) -> tuple[list[RouteClass], float]:
    """The route classes between the problem's ends (:func:`_classes_at_t`), and t."""
    P = problem.initial_curve.control_points
    return _classes_at_t(scene, P[0], P[-1], t), t


def _classes_at_t(scene: RouteScene, a: np.ndarray, b: np.ndarray, t: float) -> list[RouteClass]:
    """The route classes from a to b that keep t, each class's route taken at ROUTE_MARGIN x t
    where it is open there (room for the anneal), else at t. Classes are found at t: a passage
    between 2 t and 2 ROUTE_MARGIN t wide is closed at the margin, and searching there first hid
    it whenever any route was open at the margin (a detour 28 % longer won). Signatures are at t."""
    classes = route_classes(scene, a, b, t, k=CANDIDATES)
    if not classes:
        return []
    by_signature = {c.signature: c for c in classes}
    for roomy in route_classes(scene, a, b, ROUTE_MARGIN * t, k=CANDIDATES):
        signature = route_signature(scene, roomy.path, t)
        if signature in by_signature:
            by_signature[signature] = RouteClass(roomy.path, roomy.length, signature)
    return sorted(by_signature.values(), key=lambda c: c.length)


def drawn_start(problem: Problem) -> Start:
    """The drawn path (or the chord) as a start, its class not yet known."""
    return Start(np.ascontiguousarray(problem.initial_curve.control_points, dtype=float), "drawn path")


def searches_classes(problem: Problem, packed: PackedObstacles) -> bool:
    """Whether :func:`find_routes` looks for route classes at all: asked to ([anneal] routes > 0),
    with obstacles and a positive tolerance, and in space at most MAX_PIECES grown pieces."""
    big = problem.dim == 3 and len(packed.piece_obstacle) > MAX_PIECES  # (in the plane: the scene's count)
    return problem.anneal.routes > 0 and bool(problem.obstacles) and float(problem.cost.tolerance) > 0.0 and not big


def find_routes(problem: Problem, packed: PackedObstacles, seed: int = 0) -> Routes:
    """The starts of a curve problem: its drawn path, then one fitted control polygon per route
    class (CANDIDATES at most, shortest first); with no route at all, the proof instead."""
    drawn = drawn_start(problem)
    t = float(problem.cost.tolerance)
    if not searches_classes(problem, packed):
        return Routes((drawn,))
    if problem.through is not None:
        return _through_routes(problem, packed, drawn, seed)
    P = problem.initial_curve.control_points
    if problem.dim == 3:
        solids = SolidScene.from_packed(packed)
        classes3 = classes_at_t_3d(solids, P[0], P[-1], t, ROUTE_MARGIN, seed=seed)
        starts = [
            Start(_fit(problem, c), f"route class {i + 1} of {len(classes3)}", c.signature, c.path)
            for i, c in enumerate(classes3)
        ]
        for which, end in enumerate((P[0], P[-1])):
            distance, owner = end_clearance_3d(solids, end)
            if distance < t:
                passage = Passage(max(distance, 0.0), "end", (owner,), np.asarray(end, dtype=float), which)
                return Routes((drawn,), None, t, passage, proof_sentence(problem, passage, t))
        return Routes((drawn, *starts))
    scene = reachable_scene(problem.obstacles, packed, P[[0, -1]])
    classes, at = _classes_2d(problem, scene, t)
    if not classes:
        passage = widest_passage(scene, P[0], P[-1])
        if passage.tolerance < t:  # a fact: no curve keeps t (else only the conservative growth closed it)
            return Routes((drawn,), scene, t, passage, proof_sentence(problem, passage, t))
        return Routes((drawn,), scene, t)
    drawn = Start(drawn.control_points, drawn.label, curve_signature(scene, problem, drawn.control_points, at))
    starts = [
        Start(_fit(problem, c), f"route class {i + 1} of {len(classes)}", c.signature, c.path)
        for i, c in enumerate(classes)
    ]
    return Routes((drawn, *starts), scene, at)


def curve_signature(
    scene: RouteScene | None, problem: Problem, control_points: np.ndarray, at: float
) -> tuple[int, ...] | None:
    """The route class of the curve with these control points (its dense polyline), or None."""
    if scene is None:
        return None
    curve = problem.initial_curve.with_control_points(control_points)
    a, b = curve.domain
    polyline = curve.evaluate(np.linspace(a, b, SAMPLES_FOR_SIGNATURE))
    try:
        return route_signature(scene, polyline, at)
    except ValueError:
        return None
