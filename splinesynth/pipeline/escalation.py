"""The problems and starts of the escalation rounds with more control points (``curve_search.py``):
the problem with 1.5x or 2x the control points (uniform knots only), each start refitted to its
route's polyline with that many, and more samples where thin pieces would slip between two.

The refit is a least-squares fit whose targets are pushed out where the fitted curve comes near an
obstacle: a plain fit of a weaving route cuts each turn (the curve swings less far than the route),
so on thin walls it crosses them, and neither the anneal nor the simplex brings a crossing curve
back round a wall's end (inside a wall the obstacle term pushes it through, to the nearer face).
Measured on alternating walls 0.4 wide at t = 0.3 (``tests/integration/test_route_search.py``):
6 walls at 8 control points, the plain fit crossed all 6 and the round failed although an 8-point
curve keeping 0.306 exists (scipy); pushed, the fit keeps 0.075 and the round's simplex keeps t.
8 walls at 10 (2 x 5): "infeasible" before, now valid in every seed tried."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve, clamped_uniform_knots
from splinesynth.geometry.distance import signed_distances, signed_distances_3d
from splinesynth.geometry.obstacles import PackedObstacles
from splinesynth.model.problem import Problem, onto_tangents
from splinesynth.pipeline.route_starts import Start
from splinesynth.pipeline.routes import fit_control_polygon, fit_system, solve_fit

MORE_CONTROL_POINTS = (1.5, 2.0, 3.0)  # escalation: the control-point count times these (uniform knots only;
# 3 x: 7 and 9 alternating walls from 5 control points need 15, 10 cannot make the turns)
MAX_CONTROL_POINTS = 40  # ... never beyond this many
MAX_SAMPLES = 401  # escalation raises the samples until no thin piece fits between two, up to this many:
SAMPLES_PER_BAND = 4.0  # samples per (the thinnest piece's width + 2 t) along the route
PUSH_ROUNDS = 8  # a refit's targets are pushed out at most this many times, ...
PUSH_CLEARANCE = 0.5  # ... while the fit comes closer than this share of t to an obstacle (measured: pushed to
# the whole of t, the rounds' curves cost 0.5-10 % more on the walls; to 0.25 t, they cross more often)


def more_control_points(problem: Problem, factor: float) -> Problem | None:
    """The problem with ``factor`` x the control points (the default uniform clamped knots only, a
    Bézier's of order control points too; None when the knots were named or listed, or the count
    would not grow or pass MAX_CONTROL_POINTS)."""
    curve = problem.initial_curve
    n, order = curve.n_control, curve.order
    if problem.knots_given or not np.array_equal(curve.knots, clamped_uniform_knots(n, order)):
        return None
    count = min(MAX_CONTROL_POINTS, int(round(n * factor)))
    if count <= n:
        return None
    a, b = curve.domain
    polyline = curve.evaluate(np.linspace(a, b, 400))
    control = onto_tangents(
        fit_control_polygon(polyline, count, order, "clamped"), problem.start_tangent, problem.end_tangent
    )
    return replace(problem, initial_curve=BSplineCurve(control, order, clamped_uniform_knots(count, order)))


def thin_piece_samples(problem: Problem, packed: PackedObstacles, starts: list[Start]) -> Problem:
    """The problem with enough samples (MAX_SAMPLES at most) that two consecutive ones, along a
    curve as long as the longest start, are closer than a quarter of the thinnest piece's width plus 2 t:
    with fewer, the samples step over a thin wall and the anneal sees nothing of it (escalation
    only; round 1 keeps ``[cost] samples``)."""
    if packed.dim != 2 or not len(packed.piece_obstacle):
        return problem
    width = float(piece_widths(packed).min())
    length = max(float(np.linalg.norm(np.diff(route_of(s), axis=0), axis=1).sum()) for s in starts)
    need = min(MAX_SAMPLES, int(np.ceil(SAMPLES_PER_BAND * length / (width + 2.0 * float(problem.cost.tolerance)))) + 1)
    if need <= problem.cost.samples:
        return problem
    return replace(problem, cost=replace(problem.cost, samples=need))


def piece_widths(packed: PackedObstacles) -> np.ndarray:
    """(pieces,) the width of each planar convex piece: its least extent across an edge's normal."""
    s, v = packed.piece_start, packed.vertices
    widths = np.empty(len(s) - 1)
    for j in range(len(s) - 1):
        piece = v[s[j] : s[j + 1]]
        edge = np.roll(piece, -1, axis=0) - piece
        normal = np.column_stack([-edge[:, 1], edge[:, 0]]) / np.maximum(np.linalg.norm(edge, axis=1), 1e-300)[:, None]
        extent = np.abs(np.einsum("ek,vk->ev", normal, piece) - np.einsum("ek,ek->e", normal, piece)[:, None])
        widths[j] = extent.max(axis=1).min()
    return widths


def route_of(start: Start) -> np.ndarray:
    """(m, dim) the polyline a start was fitted to (its own polygon for the drawn path)."""
    return start.control_points if start.path is None else start.path


def refitted(problem: Problem, start: Start, packed: PackedObstacles) -> Start:
    """A start of another problem refitted to this problem's control-point count: the pushed fit
    of its route (``pushed_fit``), its end tangents kept."""
    if len(start.control_points) == problem.initial_curve.n_control:
        return start
    curve = problem.initial_curve
    control = pushed_fit(route_of(start), curve, packed, float(problem.cost.tolerance))
    return replace(start, control_points=onto_tangents(control, problem.start_tangent, problem.end_tangent))


def pushed_fit(route: np.ndarray, curve: BSplineCurve, packed: PackedObstacles, tolerance: float) -> np.ndarray:
    """Control points (n+1, dim) of ``curve``'s order and knots fitted to the polyline ``route``
    (m, dim) in least squares (round 0 is ``routes.fit_control_polygon``'s fit, on its system
    ``routes.fit_system``: arc-length parameters, ends fixed), then, while the fitted curve comes
    closer than PUSH_CLEARANCE x ``tolerance`` to an obstacle at some samples (PUSH_ROUNDS at
    most), those samples' targets moved on by the route's point minus the curve's and the fit
    solved again: the curve swings out as far as the route does. The round whose curve keeps the most clearance at the samples
    (the first on ties) is returned."""
    system = fit_system(route, curve.n_control, curve.order, np.asarray(curve.knots))
    if isinstance(system, np.ndarray):  # nothing to fit: the straight polygon
        return system
    points, basis, ends = system
    targets = points.copy()
    best, best_clearance = None, -np.inf
    for _ in range(PUSH_ROUNDS + 1):
        control = solve_fit(basis, targets, ends)
        fitted = basis @ control
        distance = _distances(fitted, packed)
        if best is None or distance.min() > best_clearance:
            best, best_clearance = control, float(distance.min())
        near = distance < PUSH_CLEARANCE * tolerance
        if not near.any():
            break
        targets[near] += (points - fitted)[near]
    assert best is not None
    return best


def _distances(points: np.ndarray, packed: PackedObstacles) -> np.ndarray:
    """(m,) each point's signed distance to the nearest piece (inf without any)."""
    if packed.piece_start.size < 2:
        return np.full(len(points), np.inf)
    measure = signed_distances_3d if packed.dim == 3 else signed_distances
    return measure(np.ascontiguousarray(points), packed.vertices, packed.normals, packed.piece_start).min(axis=1)
