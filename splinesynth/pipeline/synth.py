"""One run: Problem -> packed arrays and basis (once) -> the numba anneal -> Result."""

from __future__ import annotations

import time

import numpy as np

from ..geometry.clearance import sampled_clearance
from ..geometry.obstacles import pack_obstacles
from ..problem import Problem
from ..result import COST_TERMS, Result, Trace
from .anneal import anneal
from .cost import compact_basis
from .rng import make_state
from .schedule import SCHEDULE_GEOMETRIC, SCHEDULE_HYBRID, STOP_REASONS


def cost_params(problem: Problem) -> np.ndarray:
    """The kernel's params vector: K1..K5, tolerance, depth flag, chord."""
    c = problem.cost
    return np.array([c.K1, c.K2, c.K3, c.K4, c.K5, c.tolerance,
                     1.0 if c.inside == "depth" else 0.0, problem.chord])


def kernel_inputs(problem: Problem) -> dict:
    """Everything the cost kernel reads, built once per problem."""
    curve = problem.initial_curve
    first, basis = compact_basis(curve, curve.sample_parameters(problem.cost.samples))
    packed = pack_obstacles(problem.obstacles, problem.cost.tolerance)
    return dict(first=first, basis=basis, vertices=packed.vertices, normals=packed.normals,
                piece_start=packed.piece_start, obstacle_start=packed.obstacle_start,
                boxes=packed.boxes, params=cost_params(problem), packed=packed)


def free_mask(n_control: int) -> np.ndarray:
    """The design variables: every control point but the two fixed ends."""
    free = np.ones(n_control, dtype=np.bool_)
    free[0] = free[-1] = False
    return free


def run(problem: Problem, seed: int | None = None) -> Result:
    """Synthesize the curve of ``problem``; bit-identical for the same problem and seed."""
    a = problem.anneal
    seed = a.seed if seed is None else int(seed)
    curve0 = problem.initial_curve
    k = kernel_inputs(problem)
    rows, shape = a.outer_max, curve0.control_points.shape
    trace_arrays = (np.zeros(rows), np.zeros(rows), np.zeros(rows), np.zeros(rows, dtype=np.int64),
                    np.zeros((rows, 5)), np.zeros(rows), np.zeros((rows,) + shape), np.zeros((rows,) + shape))
    schedule = SCHEDULE_HYBRID if a.schedule == "hybrid" else SCHEDULE_GEOMETRIC
    start = time.perf_counter()
    best_P, best_terms, evaluations, loops, stop, T0, melt_acc, melt_rounds = anneal(
        np.ascontiguousarray(curve0.control_points, dtype=float), free_mask(curve0.n_control),
        k["first"], k["basis"], k["vertices"], k["normals"], k["piece_start"], k["obstacle_start"],
        k["boxes"], k["params"], make_state(seed), a.alpha, float(a.eps_max), a.eps_floor,
        a.outer_max, schedule, a.acceptance, a.stop_loops, a.stop_rtol, *trace_arrays)
    seconds = time.perf_counter() - start
    T, eps, acc, evals, cost, best, P, best_Ps = (arr[:loops] for arr in trace_arrays)
    trace = Trace(T, eps, acc, evals, cost, best, P, best_Ps, float(T0), float(melt_acc),
                  int(melt_rounds), STOP_REASONS[stop])
    curve = curve0.with_control_points(best_P)
    clearance = sampled_clearance(curve, k["packed"])
    return Result(curve=curve, cost=dict(zip(COST_TERMS, map(float, best_terms))),
                  clearance=clearance.distance, clearance_parameter=clearance.parameter,
                  clearance_obstacle=clearance.obstacle, evaluations=int(evaluations),
                  seconds=seconds, seed=seed, trace=trace, problem=problem)
