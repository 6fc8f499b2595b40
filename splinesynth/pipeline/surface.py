"""One surface run: SurfaceProblem -> tensor basis and packed solids (once) -> the search curves
use too (``search.py``; ``state_cost`` hands a surface's state to ``surface_cost``) -> certified
clearance -> SurfaceResult. Restarts, seeds, threads and the time limit as for curves."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from splinesynth.geometry.clearance3d import SurfaceClearance, certified_surface_clearance
from splinesynth.geometry.obstacles import pack_obstacles
from splinesynth.model.result import SURFACE_COST_TERMS, SurfaceResult
from splinesynth.model.surface_problem import SurfaceProblem, bilinear_net
from splinesynth.pipeline.kernels.params import PARAM_NET_V, PARAM_ORDER_V, PARAM_SAMPLES_V
from splinesynth.pipeline.kernels.surface_cost import grid_area_and_spread, guard_basis, tensor_basis
from splinesynth.pipeline.kernels.types import Basis, CostInputs, KnotMoves, Moves
from splinesynth.pipeline.search import (
    MIN_TANGENT_OFFSET,
    KernelInputs,
    best_of_restarts,
    final_terms,
    guarantee,
    polish_state,
    stop_note,
)

SURFACE_GUARD_MIN_STEP = 1e-6  # the guard rounds' polish stops at steps of 1e-6 x the chord: it only
# has to lift the patch past t (1 + GUARD_MARGIN); finer steps cost time and change ~nothing
SURFACE_POLISH_EVALUATIONS = 5000  # per polish: on fig15 (7 seeds) the curves' 20,000 gave the same
# median cost (13.316 vs 13.311) 0.09 s slower; 2,000 cost 0.4% more


def reference_area(problem: SurfaceProblem) -> float:
    """Area of the bilinear patch of the corners, measured like the cost measures the surface
    (the triangles of the samples_u x samples_v grid): the zero of the area term."""
    grid = bilinear_net(problem.corners, problem.samples_u, problem.samples_v)
    return float(
        grid_area_and_spread(np.ascontiguousarray(grid.reshape(-1, 3)), problem.samples_u, problem.samples_v)[0]
    )


def surface_params(problem: SurfaceProblem) -> np.ndarray:
    """The kernel's params vector for a surface (layout: pipeline/params.py)."""
    c, s = problem.cost, problem.initial_surface
    params = np.zeros(PARAM_ORDER_V + 1)
    params[:PARAM_NET_V] = [
        c.K1,
        c.K2,
        c.K3,
        c.K4,
        c.K1 if c.curvature == "bound" and c.K5 == 0.0 else c.K5,  # a bound holds whatever K5 is
        c.tolerance,
        1.0 if c.inside == "depth" else 0.0,
        reference_area(problem),
        c.curvature_max if c.curvature == "bound" else 0.0,
        float(problem.samples_u * problem.samples_v),
    ]
    params[PARAM_NET_V] = s.n_control_v
    params[PARAM_SAMPLES_V] = problem.samples_v
    params[PARAM_ORDER_V] = s.order_v
    return params


def surface_kernel_inputs(problem: SurfaceProblem) -> KernelInputs:
    """What the kernels read: the initial net (u-major rows), its moves (no knot moves: the
    knots stay), the tensor basis at the sample grid, the packed solids (the cost's scene) and
    params."""
    s = problem.initial_surface
    u, v = s.sample_parameters(problem.samples_u, problem.samples_v)
    packed = pack_obstacles(problem.obstacles, float(problem.cost.tolerance), 3)
    no_knot_moves = KnotMoves(
        np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.asarray(u, dtype=float), 0.0, 0.0
    )
    return KernelInputs(
        control_points=np.ascontiguousarray(s.control_points.reshape(-1, 3)),
        knots=np.zeros(1),
        moves=surface_moves(problem),
        knot_moves=no_knot_moves,
        basis=tensor_basis(s.knots_u, s.knots_v, s.order_u, s.order_v, s.n_control_u, s.n_control_v, u, v),
        cost=CostInputs(packed.scene, surface_params(problem)),
        packed=packed,
    )


def surface_moves(problem: SurfaceProblem) -> Moves:
    """Corners fixed; other boundary points fixed, or sliding on the segment between their edge's
    corners (axis and anchor, one degree of freedom; reach keeps them MIN_TANGENT_OFFSET x the
    chord inside it); interior points free."""
    s = problem.initial_surface
    nu, nv = s.n_control_u, s.n_control_v
    index = np.arange(nu * nv).reshape(nu, nv)
    free = np.zeros((nu, nv), dtype=np.bool_)
    free[1:-1, 1:-1] = True
    axes = np.zeros((nu * nv, 3))
    anchor = np.full(nu * nv, -1, dtype=np.int64)
    margin = MIN_TANGENT_OFFSET * problem.chord
    reach = np.column_stack([np.full(nu * nv, margin), np.full(nu * nv, np.inf)])
    if problem.edges == "sliding":
        net = s.control_points
        for edge in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
            ids, points = index[edge], net[edge]
            length = float(np.linalg.norm(points[-1] - points[0]))
            free[edge][1:-1] = True
            anchor[ids[1:-1]] = ids[0]
            axes[ids[1:-1]] = (points[-1] - points[0]) / length
            reach[ids[1:-1], 1] = max(length - margin, margin)  # an edge shorter than 2 margins: pinned
        free[0, 0] = free[-1, 0] = free[0, -1] = free[-1, -1] = False
    return Moves(free.ravel(), axes, anchor, reach)


def surface_guarantee(
    problem: SurfaceProblem, k: KernelInputs, P: np.ndarray, deadline: float
) -> tuple[np.ndarray, SurfaceClearance, list[tuple[float, float]], int]:
    """The clearance guarantee (search.guarantee) for a surface: guard samples at the
    clearance's (u, v) and a quarter grid spacing to each side along u and v."""
    s, packed = problem.initial_surface, k.packed
    (u0, u1), (v0, v1) = s.domain_u, s.domain_v
    du, dv = (u1 - u0) / (problem.samples_u - 1), (v1 - v0) / (problem.samples_v - 1)

    def with_guards(guards: list[tuple[float, float]]) -> Basis:
        first, values = guard_basis(
            s.knots_u, s.knots_v, s.order_u, s.order_v, s.n_control_u, s.n_control_v, np.array(guards).reshape(-1, 2)
        )
        return Basis(np.concatenate([k.basis.first, first]), np.concatenate([k.basis.values, values], axis=1))

    def new_guards(c: SurfaceClearance) -> list[tuple[float, float]]:
        return [
            (float(np.clip(c.u + a * du, u0, u1)), float(np.clip(c.v + b * dv, v0, v1)))
            for a, b in ((0, 0), (-0.25, 0), (0.25, 0), (0, -0.25), (0, 0.25))
        ]

    return guarantee(
        problem,
        k,
        P,
        lambda Q: certified_surface_clearance(s.with_control_points(Q), packed),
        with_guards,
        new_guards,
        deadline,
        SURFACE_GUARD_MIN_STEP,
        SURFACE_POLISH_EVALUATIONS,
    )


def run_surface(problem: SurfaceProblem, seed: int | None = None) -> SurfaceResult:
    """Synthesize the patch of ``problem``: ``restarts`` anneals (threads), the best kept, the
    polish; the certified clearance says whether it keeps the tolerance. Bit-identical for the
    same problem and seed."""
    a = problem.anneal
    seed = a.seed if seed is None else int(seed)
    k = surface_kernel_inputs(problem)
    start = time.perf_counter()
    deadline = start + problem.limits.time
    runs, best, asked = best_of_restarts(problem, k, seed, deadline)
    trace = dataclasses.replace(best.trace, knots=None, best_knots=None)
    P = best.control_points
    evaluations = sum(r.evaluations for r in runs)
    if a.polish:
        P, _, n = polish_state(
            problem,
            k,
            P,
            float(trace.step[-1]) if len(trace) else float(a.eps_max),
            max_evaluations=SURFACE_POLISH_EVALUATIONS,
        )
        evaluations += n
    P, clearance, guards, n = surface_guarantee(problem, k, P, deadline)
    evaluations += n
    surface = problem.initial_surface.with_control_points(P)
    return SurfaceResult(
        surface=surface,
        cost=dict(zip(SURFACE_COST_TERMS, map(float, final_terms(k, P)))),
        clearance=float(clearance.distance),
        clearance_point=(float(clearance.u), float(clearance.v)),
        clearance_obstacle=int(clearance.obstacle),
        evaluations=evaluations,
        seconds=time.perf_counter() - start,
        seed=seed,
        trace=trace,
        problem=problem,
        anneal_cost=best.total,
        restarts=tuple((r.seed, r.total) for r in runs),
        stopped=stop_note(problem, len(runs), asked, clearance.distance, deadline),
    )
