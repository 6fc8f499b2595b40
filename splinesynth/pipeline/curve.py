"""One curve run: Problem -> its kernel inputs (packed arrays and basis, once) -> the shared search
(``search.py``: restarts of the numba anneal, polish, guarantee) -> Result. Here: what is a
curve's own, its kernel inputs, moves, knot moves, guard samples and clearance."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import Clearance, certified_clearance
from splinesynth.geometry.corners import curve_corners
from splinesynth.geometry.curvature import max_curvature
from splinesynth.geometry.obstacles import PackedObstacles, pack_obstacles
from splinesynth.geometry.waypoints import WaypointHit, missed, point_text, waypoint_hits
from splinesynth.model.problem import Problem
from splinesynth.model.result import COST_TERMS, Alternative, Result
from splinesynth.pipeline.curve_search import (
    Candidate,
    SearchOutcome,
    best_per_class,
    finish_candidate,
    refine_start,
    rescue_candidate,
    search_starts,
)
from splinesynth.pipeline.frame import Frame
from splinesynth.pipeline.kernels.curve_cost import compact_basis, curve_cost
from splinesynth.pipeline.kernels.knots import knot_groups
from splinesynth.pipeline.kernels.state_cost import make_scratch
from splinesynth.pipeline.kernels.types import NO_WAYPOINTS, Basis, CostInputs, KnotMoves, Moves, Waypoints
from splinesynth.pipeline.route_starts import Start, length_text, proof_sentence
from splinesynth.pipeline.search import (
    MIN_TANGENT_OFFSET,
    AnnealRun,
    KernelInputs,
    empty_trace,
    guarantee,
    stop_note,
)


def curvature_weight(problem: Problem) -> float:
    """K5, or with a curvature bound and K5 = 0 the inside weight K1: a bound given is kept
    whatever K5 says (the term then charges only curvature above the bound)."""
    c = problem.cost
    return c.K1 if c.curvature == "bound" and c.K5 == 0.0 else c.K5


def cost_params(problem: Problem) -> np.ndarray:
    """The kernel's params vector: K1..K5, tolerance, depth flag, chord, curvature bound."""
    c = problem.cost
    return np.array(
        [
            c.K1,
            c.K2,
            c.K3,
            c.K4,
            curvature_weight(problem),
            c.tolerance,
            1.0 if c.inside == "depth" else 0.0,
            problem.chord,
            c.curvature_max if c.curvature == "bound" else 0.0,
            float(c.samples),
        ]
    )


THROUGH_AIM = 0.5  # the search charges a waypoint beyond this share of [curve] through_tolerance: the rest
# is margin for the kernel's estimate (Hermite pieces between its N samples) against the certified distance


def waypoints(problem: Problem) -> Waypoints:
    """The kernel's waypoints of ``problem`` (NO_WAYPOINTS without ``[curve] through``)."""
    if problem.through is None:
        return NO_WAYPOINTS
    a, b = problem.initial_curve.domain
    spacing = (b - a) / (problem.cost.samples - 1)
    return Waypoints(
        np.ascontiguousarray(problem.through, dtype=float), THROUGH_AIM * problem.through_tolerance, spacing
    )


def curve_basis(problem: Problem, curve: BSplineCurve, guards: Sequence[float] = ()) -> Basis:
    """The compact basis of ``curve`` at the problem's samples and then at any guard samples."""
    u = np.concatenate([curve.sample_parameters(problem.cost.samples), np.asarray(guards, dtype=float)])
    return compact_basis(curve, u)


def moves(problem: Problem) -> Moves:
    """How each control point may move: free (every point but the fixed ends), and for the points
    on an end tangent their unit axis, anchor (the end they hang from) and reach (how far out
    along the axis: at least MIN_TANGENT_OFFSET x the chord, no upper end)."""
    n, dim = problem.initial_curve.n_control, problem.dim
    free = np.ones(n, dtype=np.bool_)
    free[0] = free[-1] = False
    axes = np.zeros((n, dim))
    anchor = np.full(n, -1, dtype=np.int64)
    if problem.start_tangent is not None:
        axes[1], anchor[1] = problem.start_tangent, 0
    if problem.end_tangent is not None:
        axes[n - 2], anchor[n - 2] = -problem.end_tangent, n - 1
    reach = np.column_stack([np.full(n, MIN_TANGENT_OFFSET * problem.chord), np.full(n, np.inf)])
    return Moves(free, axes, anchor, reach)


def knot_moves(problem: Problem) -> KnotMoves:
    """The kernel's knot moves: with ``[curve] variable_knots`` every run of equal interior knots
    moves (up to a quarter of the mean span per step at the hottest, never closer than
    knot_spacing x the domain to its neighbours); otherwise no groups."""
    curve = problem.initial_curve
    u = curve.sample_parameters(problem.cost.samples)
    groups, lengths = knot_groups(np.asarray(curve.knots), curve.order)
    if not problem.variable_knots or groups.size == 0:
        return KnotMoves(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), u, 0.0, 0.0)
    a, b = curve.domain
    step = 0.25 * (b - a) / (groups.size + 1)
    return KnotMoves(groups, lengths, u, step, problem.knot_spacing * (b - a))


def kernel_inputs(problem: Problem) -> KernelInputs:
    """Everything the kernels read for a curve, built once per problem: the initial curve's
    control points and knots, its moves and knot moves, its compact basis at the samples, the
    packed obstacles (their arrays as the cost's scene) and params."""
    curve = problem.initial_curve
    packed = pack_obstacles(problem.obstacles, float(problem.cost.tolerance), problem.dim)
    return KernelInputs(
        control_points=np.ascontiguousarray(curve.control_points, dtype=float),
        knots=np.array(curve.knots, dtype=float),
        moves=moves(problem),
        knot_moves=knot_moves(problem),
        basis=curve_basis(problem, curve),
        cost=CostInputs(packed.scene, cost_params(problem), waypoints(problem)),
        packed=packed,
    )


def cost_function(problem: Problem) -> Callable[[np.ndarray], float]:
    """The compiled cost as a Python callable of the control points (n+1, dim): for benchmarks
    against other optimizers and for tests."""
    k = kernel_inputs(problem)
    scratch = make_scratch(problem.cost.samples, problem.dim)

    def cost(control_points: np.ndarray) -> float:
        P = np.ascontiguousarray(control_points, dtype=float)
        return curve_cost(P, k.basis, k.cost, scratch)

    return cost


def curve_clearance(curve: BSplineCurve, packed: PackedObstacles) -> Clearance:
    """Certified clearance of the continuous curve: planar scenes (geometry/clearance.py) or
    solid ones (geometry/clearance3d.py)."""
    if packed.dim == 3:
        from splinesynth.geometry.clearance3d import certified_clearance_3d

        return certified_clearance_3d(curve, packed)
    return certified_clearance(curve, packed)


def curve_guarantee(
    problem: Problem,
    k: KernelInputs,
    curve: BSplineCurve,
    P: np.ndarray,
    deadline: float = float("inf"),
    guards: Sequence[float] = (),
) -> tuple[np.ndarray, Clearance, list[float], int]:
    """The guarantee (search.guarantee) for ``curve`` (the knots found) with control points P:
    guard parameters at the clearance's u and a quarter sample spacing to either side (after
    ``guards``, charged from the first round on)."""
    a, b = curve.domain
    spacing = (b - a) / (problem.cost.samples - 1)
    return guarantee(
        problem,
        k,
        P,
        lambda Q: curve_clearance(curve.with_control_points(Q), k.packed),
        lambda more: curve_basis(problem, curve, more),
        lambda c: [float(np.clip(c.parameter + d * spacing, a, b)) for d in (0.0, -0.25, 0.25)],
        deadline,
        initial_guards=guards,
    )


def _clearance_for(curve: BSplineCurve, k: KernelInputs) -> Clearance:
    return curve_clearance(curve, k.packed)


def _refine(
    problem: Problem, k: KernelInputs, start: Start, seeds: list[int], deadline: float, ran: Sequence[AnnealRun]
) -> Candidate:
    return refine_start(problem, k, start, seeds, deadline, ran, curve_basis, curve_guarantee, _clearance_for)


def _finish(c: Candidate, k: KernelInputs, deadline: float) -> Candidate:
    return finish_candidate(c, k, deadline, curve_basis, _clearance_for)


def _rescue(c: Candidate, k: KernelInputs, deadline: float) -> Candidate:
    return rescue_candidate(c, k, deadline, curve_basis, curve_guarantee, _clearance_for)


def _shown_anneal(outcome: SearchOutcome) -> tuple[AnnealRun | None, str]:
    """The anneal the result shows (its trace, its cost before the polish): the winner's own, or
    when the winner is a route class's simplex that needed none, the run's best anneal at the
    same control points (the drawn path's, in round 1); None when there is none. And the start
    that anneal ran from when it is another start than the winner's ("" when it is the same)."""
    if outcome.best.best is not None:
        return outcome.best.best, ""
    n = outcome.best.curve.n_control
    runs = [(r, c.start.label) for c in outcome.candidates if c.curve.n_control == n for r in c.runs]
    if not runs:
        return None, ""
    run, label = min(runs, key=lambda shown: shown[0].total)
    return run, "" if label == outcome.best.start.label else label


def through_hits(problem: Problem, curve: BSplineCurve) -> tuple[WaypointHit, ...]:
    """How the continuous curve passes the problem's waypoints (certified; () without any)."""
    return () if problem.through is None else waypoint_hits(curve, problem.through)


def misses_text(problem: Problem, hits: Sequence[WaypointHit]) -> str:
    """The waypoints the curve misses, in words ("" when it passes every one)."""
    r = float(problem.through_tolerance)
    return "; ".join(
        f"infeasible: the curve misses waypoint {j} {point_text(h.point)} by {length_text(problem, h.distance - r)} "
        f"(it passes {length_text(problem, h.distance)} from it at u = {h.parameter:.6g}; [curve] through_tolerance "
        f"{length_text(problem, r)})"
        for j, h in missed(hits, r)
    )


def _alternative(
    problem: Problem, frame: Frame, c: Candidate, packed: PackedObstacles, tolerance: float, ends: np.ndarray
) -> Alternative:
    """A candidate in drawing coordinates, its clearance (and waypoints) certified there."""
    curve = c.curve.with_control_points(frame.control_points(c.curve.control_points, ends))
    clearance = curve_clearance(curve, packed).distance
    return Alternative(
        curve,
        dict(zip(COST_TERMS, map(float, c.terms))),
        clearance,
        bool(clearance >= tolerance) and not misses_text(problem, through_hits(problem, curve)),
        c.start.label,
        c.signature,
    )


def _infeasibility(problem: Problem, outcome: SearchOutcome, frame: Frame, clearance: float, stopped: str) -> str:
    """Why no curve keeps the tolerance: the proof, else every escalation step tried."""
    routes = outcome.routes
    if routes.proof:
        passage = routes.passage
        if passage is None:
            return routes.proof
        return proof_sentence(problem, passage, float(problem.cost.tolerance) / frame.scale, frame.scale, frame.origin)
    steps = "; ".join(outcome.log)
    if stopped:
        return (
            f"infeasible so far: the {stopped.split(':')[0]} cut the search short (the best keeps "
            f"{length_text(problem, clearance)} of {length_text(problem, float(problem.cost.tolerance))}): {steps}"
        )
    return (
        f"infeasible: no curve found keeps {length_text(problem, float(problem.cost.tolerance))} (the best keeps "
        f"{length_text(problem, clearance)}) "
        f"after every escalation step: {steps}"
    )


def run(problem: Problem, seed: int | None = None) -> Result:
    """Synthesize the curve of ``problem``: anneals from the drawn path and from each of the
    cheapest route classes (``curve_search.py``; threads), each start's best polished and
    guaranteed, escalation while none keeps the tolerance, the best valid candidate kept. With
    ``[cost] scale = "chord"`` the search runs in the canonical frame (``frame.py``). Bit-identical
    for the same problem and seed (unless ``[limits] time`` cuts the run short, which the result
    then says)."""
    seed = problem.anneal.seed if seed is None else int(seed)
    frame = Frame.of(problem)
    inner = frame.problem(problem)
    start = time.perf_counter()
    deadline = start + problem.limits.time  # [limits] time: checked between anneals and guard rounds
    outcome = search_starts(inner, kernel_inputs, _refine, seed, deadline, _finish, _rescue)
    best = outcome.best
    runs = [r for c in outcome.candidates for r in c.runs]
    shown, shown_from = _shown_anneal(outcome)
    tolerance = float(problem.cost.tolerance)
    packed = pack_obstacles(problem.obstacles, tolerance, problem.dim)  # in drawing coordinates
    ends = problem.initial_curve.control_points
    curve = best.curve.with_control_points(frame.control_points(best.curve.control_points, ends))
    clearance = best.clearance if frame.identity else curve_clearance(curve, packed)
    stopped = stop_note(inner, len(runs), outcome.asked, best.clearance.distance, deadline)
    seconds = time.perf_counter() - start
    kappa, kappa_at = max_curvature(curve)
    top = best_per_class(outcome.candidates, problem.anneal.routes, outcome.routes) if problem.anneal.routes else []
    alternatives = tuple(_alternative(problem, frame, c, packed, tolerance, ends) for c in top)
    hits = through_hits(problem, curve)  # certified on the continuous curve, in drawing coordinates
    misses = misses_text(problem, hits)
    why = (
        "" if clearance.distance >= tolerance else _infeasibility(problem, outcome, frame, clearance.distance, stopped)
    )
    return Result(
        curve=curve,
        cost=dict(zip(COST_TERMS, map(float, best.terms))),
        clearance=clearance.distance,
        clearance_parameter=clearance.parameter,
        clearance_obstacle=clearance.obstacle,
        evaluations=sum(c.evaluations for c in outcome.candidates),
        seconds=seconds,
        seed=seed,
        trace=frame.trace(shown.trace if shown else empty_trace(best.curve.control_points, best.curve.knots)),
        problem=problem,
        anneal_cost=shown.total if shown else float("nan"),
        restarts=tuple((r.seed, r.total) for r in runs),
        guard_samples=best.guards,
        max_curvature=float(kappa),
        max_curvature_parameter=float(kappa_at),
        stopped=stopped,
        alternatives=alternatives,
        route=best.start.label,
        trace_route=shown_from,
        infeasibility="; ".join(text for text in (why, misses) if text),
        search_log=outcome.log,
        through=hits,
        corners=curve_corners(curve),
    )
