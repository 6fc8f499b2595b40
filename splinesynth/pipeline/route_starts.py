"""Starts for the restarts from the route classes between the ends (``routes.py`` in the plane,
``routes3d.py`` in space), and the proof that no route exists when the grown free space does not
connect the ends (the widest passage). The drawn path (or the chord) is always the first start,
so the user's route class is always tried."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.obstacles import PackedObstacles
from splinesynth.model.problem import Problem, onto_tangents
from splinesynth.pipeline.routes import RouteClass, fit_control_polygon, route_classes, route_signature
from splinesynth.pipeline.routes3d import SolidScene, end_clearance_3d, route_classes_3d
from splinesynth.pipeline.routes_scene import KEEP_IN, RouteScene
from splinesynth.pipeline.routes_widest import Passage, widest_passage

ROUTE_MARGIN = 1.25  # routes are searched this x t from the obstacles when the free space allows it
CANDIDATES = 6  # route classes enumerated: [anneal] routes get anneals first, the rest on escalation
MAX_PIECES = 400  # route classes are searched in scenes of at most this many convex pieces: the
# search is not bounded yet on big drawings (a 1,088-piece plate with 120 holes took 120 s)
SAMPLES_FOR_SIGNATURE = 200  # points of a curve whose polyline is given its class


@dataclass(frozen=True)
class Start:
    """An initial control polygon (n+1, dim), where it came from ("drawn path", "route class 2
    of 6": the classes by length) and its route class (None when unknown)."""

    control_points: np.ndarray
    label: str
    signature: tuple[int, ...] | None = None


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


def proof_sentence(
    problem: Problem, passage: Passage, t: float, frame_scale: float = 1.0, frame_origin: np.ndarray | None = None
) -> str:
    """The proven infeasibility in words, in drawing units (the passage may have been found in the
    canonical frame: x_drawing = origin + scale x)."""
    origin = np.zeros(problem.dim) if frame_origin is None else frame_origin
    allows = passage.tolerance * frame_scale
    where = _point(origin + frame_scale * np.asarray(passage.point))
    keep = f"infeasible: no route keeps {t * frame_scale:.6g} from the obstacles"
    if passage.kind == "end":
        which = "start" if passage.end == 0 else "end"
        return (
            f"{keep}: the {which} {where} lies {allows:.6g} from {_obstacle_name(problem, passage.obstacles[0])}"
            f" (a route can keep at most {allows:.6g}); move it or lower the tolerance"
        )
    if passage.kind == "enclosed":
        return f"{keep}: an end is walled in by obstacles that touch ({_obstacle_name(problem, passage.obstacles[0])})"
    a, b = passage.obstacles
    between = (
        f"inside {_obstacle_name(problem, a)}"
        if a == b
        else f"between {_obstacle_name(problem, a)} and {_obstacle_name(problem, b)}"
    )
    return f"{keep}; the widest passage allows {allows:.6g}, {between} near {where}"


def _fit(problem: Problem, route: RouteClass) -> np.ndarray:
    curve = problem.initial_curve
    control = fit_control_polygon(route.path, curve.n_control, curve.order, np.asarray(curve.knots))
    return onto_tangents(control, problem.start_tangent, problem.end_tangent)


def _classes_2d(problem: Problem, scene: RouteScene, t: float) -> tuple[list[RouteClass], float]:
    """The route classes at ROUTE_MARGIN x t if the free space is open there, else at t."""
    P = problem.initial_curve.control_points
    for at in (ROUTE_MARGIN * t, t):
        classes = route_classes(scene, P[0], P[-1], at, k=CANDIDATES)
        if classes:
            return classes, at
    return [], t


def find_routes(problem: Problem, packed: PackedObstacles, seed: int = 0) -> Routes:
    """The starts of a curve problem: its drawn path, then one fitted control polygon per route
    class (CANDIDATES at most, shortest first); with no route at all, the proof instead."""
    drawn = Start(np.ascontiguousarray(problem.initial_curve.control_points, dtype=float), "drawn path")
    t = float(problem.cost.tolerance)
    if problem.anneal.routes == 0 or not problem.obstacles or t <= 0.0 or len(packed.piece_obstacle) > MAX_PIECES:
        return Routes((drawn,))
    P = problem.initial_curve.control_points
    if problem.dim == 3:
        solids = SolidScene.from_packed(packed)
        classes3 = route_classes_3d(solids, P[0], P[-1], ROUTE_MARGIN * t, seed=seed) or route_classes_3d(
            solids, P[0], P[-1], t, seed=seed
        )
        starts = [
            Start(_fit(problem, c), f"route class {i + 1} of {len(classes3)}", c.signature)
            for i, c in enumerate(classes3)
        ]
        for which, end in enumerate((P[0], P[-1])):
            distance, owner = end_clearance_3d(solids, end)
            if distance < t:
                passage = Passage(max(distance, 0.0), "end", (owner,), np.asarray(end, dtype=float), which)
                return Routes((drawn,), None, t, passage, proof_sentence(problem, passage, t))
        return Routes((drawn, *starts))
    scene = RouteScene.from_packed(packed)
    classes, at = _classes_2d(problem, scene, t)
    if not classes:
        passage = widest_passage(scene, P[0], P[-1])
        if passage.tolerance < t:  # a fact: no curve keeps t (else only the conservative growth closed it)
            return Routes((drawn,), scene, t, passage, proof_sentence(problem, passage, t))
        return Routes((drawn,), scene, t)
    drawn = Start(drawn.control_points, drawn.label, curve_signature(scene, problem, drawn.control_points, at))
    starts = [
        Start(_fit(problem, c), f"route class {i + 1} of {len(classes)}", c.signature) for i, c in enumerate(classes)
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
