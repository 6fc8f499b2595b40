"""The search that curves and surfaces share: the kernels' inputs of one problem (KernelInputs),
the restarts (seeds, threads, the best kept), one anneal, the polish, the clearance guarantee and
the note on a run cut short. ``curve.py`` and ``surface.py`` say what their kernel inputs,
moves, guard samples and clearance are, and build their results."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Protocol, TypeVar

import numpy as np

from splinesynth.geometry.obstacles import PackedObstacles, pack_obstacles
from splinesynth.model.problem import Problem
from splinesynth.model.result import Trace
from splinesynth.model.surface_problem import SurfaceProblem
from splinesynth.pipeline import progress
from splinesynth.pipeline.kernels.anneal import anneal
from splinesynth.pipeline.kernels.params import PARAM_TOL
from splinesynth.pipeline.kernels.polish import polish
from splinesynth.pipeline.kernels.rng import MODULUS, MULTIPLIER, make_state
from splinesynth.pipeline.kernels.schedule import SCHEDULE_GEOMETRIC, SCHEDULE_HYBRID, STOP_REASONS
from splinesynth.pipeline.kernels.state_cost import make_scratch, state_cost
from splinesynth.pipeline.kernels.types import Basis, CostInputs, KnotMoves, Moves, Schedule, State, TraceBuffers

SearchProblem = Problem | SurfaceProblem

MIN_TANGENT_OFFSET = 1e-6  # a point on a line (end tangent, surface edge) stays this share of the chord from its ends
POLISH_MIN_STEP = 1e-9  # smallest polish step, as a share of the chord
POLISH_MAX_EVALUATIONS = 20_000
GUARD_ROUNDS = 12
GUARD_MARGIN = 1e-3  # the guarantee's polish aims at t (1 + margin) so the clearance ends >= t
RESTART_STRIDE = 2**24  # draws between restart streams: far more than one anneal uses
THREADS_ENV = "SPLINESYNTH_THREADS"  # restart threads per run (default: one per core); batch workers set 1


@dataclass(frozen=True)
class KernelInputs:
    """Everything the kernels read for one problem, built once: the state the anneal starts
    from (control_points (n+1, dim) or a surface's net (nu*nv, 3), knots), how it may move
    (moves, knot_moves), the basis at the samples, the cost's scene and params, and the packed
    obstacles they came from (for the clearance). A variant (other knots, guard samples, a raised
    tolerance) is a ``dataclasses.replace`` of it."""

    control_points: np.ndarray
    knots: np.ndarray
    moves: Moves
    knot_moves: KnotMoves
    basis: Basis
    cost: CostInputs
    packed: PackedObstacles

    @property
    def start(self) -> State:
        """The anneal's initial state."""
        return State(self.control_points, self.knots, self.basis)


@dataclass(frozen=True)
class AnnealRun:
    """One anneal's outcome: the best state found (control points, knots, cost terms (5,)), the
    cost evaluations it took, its trace and its seed."""

    control_points: np.ndarray
    knots: np.ndarray
    terms: np.ndarray
    evaluations: int
    trace: Trace
    seed: int

    @property
    def total(self) -> float:
        """The best state's total cost."""
        return float(self.terms[0])


def restart_seeds(seed: int, count: int) -> list[int]:
    """The seed itself, then its Park-Miller stream jumped ahead by RESTART_STRIDE draws per
    restart (x_{n+m} = a^m x_n mod M), so the restarts' random streams never overlap and all are
    determined by the one seed the user gives."""
    make_state(seed)  # validates the seed
    jump = pow(MULTIPLIER, RESTART_STRIDE, MODULUS)
    seeds = [int(seed)]
    while len(seeds) < count:
        seeds.append(seeds[-1] * jump % MODULUS)
    return seeds


def restart_threads() -> int:
    """Threads for the restarts: $SPLINESYNTH_THREADS if set, else the core count. Results do not
    depend on it (each restart has its own seed and buffers); only the wall time does."""
    value = os.environ.get(THREADS_ENV, "")
    return max(1, int(value)) if value.isdigit() else (os.cpu_count() or 1)


def anneal_schedule(problem: SearchProblem) -> Schedule:
    """The ``[anneal]`` settings as the kernel's Schedule."""
    a = problem.anneal
    kind = SCHEDULE_HYBRID if a.schedule == "hybrid" else SCHEDULE_GEOMETRIC
    return Schedule(a.alpha, float(a.eps_max), a.eps_floor, a.outer_max, kind, a.acceptance, a.stop_loops, a.stop_rtol)


def trace_buffers(rows: int, control_points: np.ndarray, knots: np.ndarray) -> TraceBuffers:
    """Empty trace buffers of ``rows`` outer loops for states shaped like these."""
    return TraceBuffers(
        np.zeros(rows),
        np.zeros(rows),
        np.zeros(rows),
        np.zeros(rows, dtype=np.int64),
        np.zeros((rows, 5)),
        np.zeros(rows),
        np.zeros((rows,) + control_points.shape),
        np.zeros((rows,) + control_points.shape),
        np.zeros((rows, len(knots))),
        np.zeros((rows, len(knots))),
    )


def empty_trace(control_points: np.ndarray, knots: np.ndarray) -> Trace:
    """A trace of no outer loops (a result no anneal led to), shaped for these states."""
    rows = trace_buffers(0, control_points, knots)
    return Trace(*rows[:8], float("nan"), float("nan"), 0, "no anneal", knots=rows.knots, best_knots=rows.best_knots)


def anneal_once(problem: SearchProblem, k: KernelInputs, seed: int) -> AnnealRun:
    """One anneal from k's initial state with the generator seeded by ``seed``; the kernel
    releases the GIL, so restarts run in threads."""
    buffers = trace_buffers(problem.anneal.outer_max, k.control_points, k.knots)
    out = anneal(k.start, k.moves, k.knot_moves, k.cost, anneal_schedule(problem), make_state(seed), buffers)
    rows = TraceBuffers(*(array[: out.loops] for array in buffers))
    trace = Trace(
        rows.temperature,
        rows.step,
        rows.acceptance,
        rows.evaluations,
        rows.cost,
        rows.best_cost,
        rows.control_points,
        rows.best_control_points,
        float(out.melt_temperature),
        float(out.melt_acceptance),
        int(out.melt_rounds),
        STOP_REASONS[out.stop],
        knots=rows.knots,
        best_knots=rows.best_knots,
    )
    progress.anneal_done()
    return AnnealRun(out.best_P, out.best_K, out.best_terms, int(out.evaluations), trace, seed)


def anneal_restarts(
    problem: SearchProblem, k: KernelInputs, seeds: list[int], deadline: float, threads: int | None = None
) -> list[AnnealRun]:
    """The restarts in threads (the kernel releases the GIL; ``threads`` default
    ``restart_threads()``); the first always runs, a later one only before the deadline; on
    Ctrl-C / SIGTERM the ones not started never start."""

    return in_threads(lambda i: anneal_once(problem, k, seeds[i]), len(seeds), deadline, threads)


Done = TypeVar("Done")


def may_start(index: int, deadline: float) -> bool:
    """Whether the index-th of a batch of work starts: the first always, a later one only before
    the deadline (perf_counter)."""
    return not index or time.perf_counter() <= deadline


def in_threads(task: Callable[[int], Done], count: int, deadline: float, threads: int | None = None) -> list[Done]:
    """``task(0) .. task(count - 1)`` in threads (default ``restart_threads()``), results in index
    order; the first always runs, a later one only before the deadline; on Ctrl-C / SIGTERM the
    ones not started never start."""

    def one(index: int) -> Done | None:
        return task(index) if may_start(index, deadline) else None

    threads = min(count, restart_threads() if threads is None else threads)
    if threads <= 1:
        return [r for r in map(one, range(count)) if r is not None]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        try:
            done = list(pool.map(one, range(count)))
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [r for r in done if r is not None]


def best_of_restarts(
    problem: SearchProblem, k: KernelInputs, seed: int, deadline: float
) -> tuple[list[AnnealRun], AnnealRun, int]:
    """The ``[anneal] restarts`` anneals from ``seed`` (threads; a later one only before the
    deadline): (the runs done, the best of them (lowest total, first on ties), how many were asked)."""
    seeds = restart_seeds(seed, problem.anneal.restarts)
    progress.planned(len(seeds))
    runs = anneal_restarts(problem, k, seeds, deadline)
    return runs, min(runs, key=lambda r: r.terms[0]), len(seeds)


def polish_state(
    problem: SearchProblem,
    k: KernelInputs,
    P: np.ndarray,
    step: float,
    min_step: float = POLISH_MIN_STEP,
    max_evaluations: int = POLISH_MAX_EVALUATIONS,
) -> tuple[np.ndarray, np.ndarray, int]:
    """The compass search from P down to steps of min_step x the chord (or max_evaluations):
    (the polished state, its cost terms (5,), the evaluations)."""
    P, terms, n = polish(P, k.moves, k.basis, k.cost, step, min_step * problem.chord, max_evaluations)
    return P, terms, int(n)


class HasDistance(Protocol):
    """A certified clearance: curve.Clearance or clearance3d.SurfaceClearance."""

    @property
    def distance(self) -> float: ...


ClearanceT = TypeVar("ClearanceT", bound=HasDistance)
GuardT = TypeVar("GuardT")  # one guard sample: a curve parameter, or a surface's (u, v)


def aimed_cost(problem: SearchProblem, k: KernelInputs, aim: float) -> CostInputs:
    """k's cost with the tolerance band at ``aim`` instead of t: the parameter and the obstacles'
    boxes grown by ``aim`` too (or the cull would hide the margin)."""
    params = k.cost.params.copy()
    params[PARAM_TOL] = aim
    return k.cost._replace(scene=pack_obstacles(problem.obstacles, aim, k.packed.dim).scene, params=params)


def guarantee(
    problem: SearchProblem,
    k: KernelInputs,
    P: np.ndarray,
    clearance_of: Callable[[np.ndarray], ClearanceT],
    guard_basis: Callable[[list[GuardT]], Basis],
    new_guards: Callable[[ClearanceT], list[GuardT]],
    deadline: float = float("inf"),
    min_step: float = POLISH_MIN_STEP,
    max_evaluations: int = POLISH_MAX_EVALUATIONS,
    initial_guards: Sequence[GuardT] = (),
) -> tuple[np.ndarray, ClearanceT, list[GuardT], int]:
    """Keep the tolerance along the whole curve or surface, not only at the samples: while the
    certified clearance (``clearance_of(P)``, with a ``distance``) is below the tolerance, add
    guard samples (counted in C_o only; ``new_guards(clearance)`` places them where it is smallest
    and beside it, ``guard_basis(guards)`` gives the kernel's basis with them) and polish again,
    aiming at t (1 + GUARD_MARGIN). Gives up after GUARD_ROUNDS rounds; the result then says
    infeasible. No new round starts after ``deadline`` (perf_counter). ``initial_guards`` are
    guard samples from the first round on (the rescue's dense ones: with only the problem's
    samples, each round's polish may cut into the band between them somewhere else).

    Returns (the state, its clearance, the guard samples, the evaluations)."""
    tol = float(problem.cost.tolerance)
    clearance = clearance_of(P)
    guards: list[GuardT] = list(initial_guards)
    evaluations = 0
    aimed = None  # the cost aimed past t (made once, when a round is needed)
    for _ in range(GUARD_ROUNDS if problem.anneal.guarantee else 0):
        distance = clearance.distance
        if not distance < tol or time.perf_counter() > deadline:
            break
        guards.extend(new_guards(clearance))
        if aimed is None:  # aim past t, or it is only approached
            aimed = aimed_cost(problem, k, tol * (1.0 + GUARD_MARGIN))
        guarded = replace(k, basis=guard_basis(guards), cost=aimed)
        P, _, n = polish_state(problem, guarded, P, 2.0 * max(tol - distance, 1e-3 * tol), min_step, max_evaluations)
        evaluations += n
        clearance = clearance_of(P)
    return P, clearance, guards, evaluations


def stop_note(problem: SearchProblem, done: int, asked: int, clearance: float, deadline: float) -> str:
    """Why the run stopped early ("" when it did not): the time limit cut the restarts short, or
    the guarantee before the clearance reached the tolerance."""
    guard_cut = (
        problem.anneal.guarantee and clearance < float(problem.cost.tolerance) and time.perf_counter() > deadline
    )
    if done == asked and not guard_cut:
        return ""
    return f"time limit {problem.limits.time:g} s reached: {done} of {asked} anneals run" + (
        ", guarantee cut short" if guard_cut else ""
    )


def final_terms(k: KernelInputs, P: np.ndarray) -> np.ndarray:
    """The cost terms (5,) of the state P at the kernel inputs' own samples (no guard samples)."""
    scratch = make_scratch(k.basis.first.size, P.shape[1])
    state_cost(P, k.basis, k.cost, scratch)
    return scratch.terms
