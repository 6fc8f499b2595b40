"""One run: Problem -> packed arrays and basis (once) -> the numba anneal -> Result."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.clearance import Clearance, certified_clearance
from splinesynth.geometry.curvature import max_curvature
from splinesynth.geometry.obstacles import pack_obstacles
from splinesynth.model.problem import Problem
from splinesynth.model.result import COST_TERMS, Result, Trace
from splinesynth.pipeline.kernels.anneal import anneal
from splinesynth.pipeline.kernels.curve_cost import compact_basis, curve_cost, scratch
from splinesynth.pipeline.kernels.knots import knot_groups
from splinesynth.pipeline.kernels.params import PARAM_TOL
from splinesynth.pipeline.kernels.polish import polish
from splinesynth.pipeline.kernels.rng import MODULUS, MULTIPLIER, make_state
from splinesynth.pipeline.kernels.schedule import SCHEDULE_GEOMETRIC, SCHEDULE_HYBRID, STOP_REASONS

POLISH_MIN_STEP = 1e-9  # smallest polish step, as a share of the chord
POLISH_MAX_EVALUATIONS = 20_000
GUARD_ROUNDS = 12
GUARD_MARGIN = 1e-3  # the guarantee's polish aims at t (1 + margin) so the clearance ends >= t


def cost_params(problem: Problem) -> np.ndarray:
    """The kernel's params vector: K1..K5, tolerance, depth flag, chord, curvature bound."""
    c = problem.cost
    return np.array(
        [
            c.K1,
            c.K2,
            c.K3,
            c.K4,
            c.K5,
            c.tolerance,
            1.0 if c.inside == "depth" else 0.0,
            problem.chord,
            c.curvature_max if c.curvature == "bound" else 0.0,
            float(c.samples),
        ]
    )


def kernel_inputs(problem: Problem, guards: Sequence[float] = (), curve: BSplineCurve | None = None) -> dict:
    """Everything the cost kernel reads, built once per problem: the compact basis of ``curve``
    (default: the initial one) at the samples and any guard samples (first, basis), the packed
    obstacles (packed, and its arrays as scene), params."""
    curve = problem.initial_curve if curve is None else curve
    u = np.concatenate([curve.sample_parameters(problem.cost.samples), np.asarray(guards, dtype=float)])
    first, basis = compact_basis(curve, u)
    packed = pack_obstacles(problem.obstacles, problem.cost.tolerance, problem.dim)
    return dict(first=first, basis=basis, scene=packed.scene, params=cost_params(problem), packed=packed)


def cost_function(problem: Problem) -> Callable[[np.ndarray], float]:
    """The compiled cost as a Python callable of the control points (n+1, dim): for benchmarks
    against other optimizers and for tests."""
    k = kernel_inputs(problem)
    S, D1, D2, terms = scratch(problem.cost.samples, problem.dim)

    def cost(control_points: np.ndarray) -> float:
        P = np.ascontiguousarray(control_points, dtype=float)
        return curve_cost(P, k["first"], k["basis"], k["scene"], k["params"], S, D1, D2, terms)

    return cost


MIN_TANGENT_OFFSET = 1e-6  # a point on an end tangent stays this share of the chord out along it


def moves(problem: Problem) -> dict:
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
    return dict(free=free, axes=axes, anchor=anchor, reach=reach)


RESTART_STRIDE = 2**24  # draws between restart streams: far more than one anneal uses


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


def knot_moves(problem: Problem) -> tuple:
    """The kernel's knot_moves: with ``[curve] variable_knots`` every run of equal interior knots
    moves (up to a quarter of the mean span per step at the hottest, never closer than
    knot_spacing x the domain to its neighbours); otherwise no groups."""
    curve = problem.initial_curve
    u = curve.sample_parameters(problem.cost.samples)
    groups, lengths = knot_groups(np.asarray(curve.knots), curve.order)
    if not problem.variable_knots or groups.size == 0:
        return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), u, 0.0, 0.0)
    a, b = curve.domain
    step = 0.25 * (b - a) / (groups.size + 1)
    return (groups, lengths, u, step, problem.knot_spacing * (b - a))


def _anneal(problem: Problem, k: dict, seed: int) -> dict:
    """One anneal from the initial state k["P0"] (control points) and k["K0"] (knots); the kernel
    releases the GIL, so restarts run in threads."""
    a = problem.anneal
    P0, K0 = k["P0"], k["K0"]
    rows = a.outer_max
    arrays = (
        np.zeros(rows),
        np.zeros(rows),
        np.zeros(rows),
        np.zeros(rows, dtype=np.int64),
        np.zeros((rows, 5)),
        np.zeros(rows),
        np.zeros((rows,) + P0.shape),
        np.zeros((rows,) + P0.shape),
        np.zeros((rows, len(K0))),
        np.zeros((rows, len(K0))),
    )
    schedule = SCHEDULE_HYBRID if a.schedule == "hybrid" else SCHEDULE_GEOMETRIC
    best_P, best_K, best_terms, evaluations, loops, stop, T0, melt_acc, melt_rounds = anneal(
        P0,
        k["free"],
        k["axes"],
        k["anchor"],
        k["reach"],
        K0,
        k["knot_moves"],
        k["first"],
        k["basis"],
        k["scene"],
        k["params"],
        make_state(seed),
        a.alpha,
        float(a.eps_max),
        a.eps_floor,
        a.outer_max,
        schedule,
        a.acceptance,
        a.stop_loops,
        a.stop_rtol,
        *arrays,
    )
    rows_used = [arr[:loops] for arr in arrays]
    trace = Trace(
        *rows_used[:8],
        float(T0),
        float(melt_acc),
        int(melt_rounds),
        STOP_REASONS[stop],
        knots=rows_used[8],
        best_knots=rows_used[9],
    )
    return dict(P=best_P, K=best_K, terms=best_terms, evaluations=int(evaluations), trace=trace, seed=seed)


def _polish(
    problem: Problem,
    k: dict,
    P: np.ndarray,
    step: float,
    min_step: float = POLISH_MIN_STEP,
    max_evaluations: int = POLISH_MAX_EVALUATIONS,
) -> tuple[np.ndarray, np.ndarray, int]:
    """The compass search from P down to steps of min_step x the chord (or max_evaluations)."""
    P, terms, n = polish(
        P,
        k["free"],
        k["axes"],
        k["anchor"],
        k["reach"],
        k["first"],
        k["basis"],
        k["scene"],
        k["params"],
        step,
        min_step * problem.chord,
        max_evaluations,
    )
    return P, terms, int(n)


def curve_clearance(curve: BSplineCurve, packed) -> Clearance:
    """Certified clearance of the continuous curve: planar scenes (geometry/clearance.py) or
    solid ones (geometry/clearance3d.py)."""
    if packed.dim == 3:
        from splinesynth.geometry.clearance3d import certified_clearance_3d

        return certified_clearance_3d(curve, packed)
    return certified_clearance(curve, packed)


def guarantee(
    problem,
    k: dict,
    P: np.ndarray,
    clearance_of: Callable,
    guard_inputs: Callable,
    new_guards: Callable,
    deadline: float = float("inf"),
    min_step: float = POLISH_MIN_STEP,
    max_evaluations: int = POLISH_MAX_EVALUATIONS,
) -> tuple[np.ndarray, Clearance, list, int]:
    """Keep the tolerance along the whole curve or surface, not only at the samples: while the
    certified clearance (``clearance_of(P)``) is below the tolerance, add guard samples (counted in
    C_o only; ``new_guards(clearance)`` places them where it is smallest and beside it,
    ``guard_inputs(guards)`` gives the kernel's first/basis with them) and polish again, aiming at
    t (1 + GUARD_MARGIN). Gives up after GUARD_ROUNDS rounds; the result then says infeasible. No
    new round starts after ``deadline`` (perf_counter)."""
    tol = problem.cost.tolerance
    clearance = clearance_of(P)
    guards: list = []
    evaluations = 0
    scene = None  # the boxes grown by the raised tolerance too, or the cull would hide the margin
    for _ in range(GUARD_ROUNDS if problem.anneal.guarantee else 0):
        if not clearance.distance < tol or time.perf_counter() > deadline:
            break
        guards.extend(new_guards(clearance))
        if scene is None:
            scene = pack_obstacles(problem.obstacles, tol * (1.0 + GUARD_MARGIN), k["packed"].dim).scene
        guarded = dict(k, scene=scene, **guard_inputs(guards))
        guarded["params"] = k["params"].copy()
        guarded["params"][PARAM_TOL] = tol * (1.0 + GUARD_MARGIN)  # aim past t, or it is only approached
        P, _, n = _polish(
            problem, guarded, P, 2.0 * max(tol - clearance.distance, 1e-3 * tol), min_step, max_evaluations
        )
        evaluations += n
        clearance = clearance_of(P)
    return P, clearance, guards, evaluations


def _guarantee(
    problem: Problem, k: dict, P: np.ndarray, deadline: float = float("inf")
) -> tuple[np.ndarray, Clearance, list[float], int]:
    """The guarantee for a curve: guard parameters at the clearance's u and a quarter sample
    spacing to either side."""
    curve, packed = k["curve"], k["packed"]
    a, b = curve.domain
    spacing = (b - a) / (problem.cost.samples - 1)

    def inputs(guards: list[float]) -> dict:
        k_guarded = kernel_inputs(problem, guards, curve)
        return dict(first=k_guarded["first"], basis=k_guarded["basis"])

    return guarantee(
        problem,
        k,
        P,
        lambda Q: curve_clearance(curve.with_control_points(Q), packed),
        inputs,
        lambda c: [float(np.clip(c.parameter + d * spacing, a, b)) for d in (0.0, -0.25, 0.25)],
        deadline,
    )


THREADS_ENV = "SPLINESYNTH_THREADS"  # restart threads per run (default: one per core); batch workers set 1


def restart_threads() -> int:
    """Threads for the restarts: $SPLINESYNTH_THREADS if set, else the core count. Results do not
    depend on it (each restart has its own seed and buffers); only the wall time does."""
    value = os.environ.get(THREADS_ENV, "")
    return max(1, int(value)) if value.isdigit() else (os.cpu_count() or 1)


def _anneals(problem: Problem, k: dict, seeds: list[int], deadline: float) -> list[dict]:
    """The restarts in threads (the kernel releases the GIL); the first always runs, a later one
    only before the deadline; on Ctrl-C / SIGTERM the ones not started never start."""

    def one(index: int) -> dict | None:
        return None if index and time.perf_counter() > deadline else _anneal(problem, k, seeds[index])

    threads = min(len(seeds), restart_threads())
    if threads == 1:
        return [r for r in map(one, range(len(seeds))) if r is not None]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        try:
            runs = list(pool.map(one, range(len(seeds))))
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [r for r in runs if r is not None]


def best_of_restarts(problem, k: dict, seed: int, deadline: float) -> tuple[list[dict], dict, int]:
    """The ``[anneal] restarts`` anneals from ``seed`` (threads; a later one only before the
    deadline): (the runs done, the best of them (lowest total, first on ties), how many were asked)."""
    seeds = restart_seeds(seed, problem.anneal.restarts)
    runs = _anneals(problem, k, seeds, deadline)
    return runs, min(runs, key=lambda r: r["terms"][0]), len(seeds)


def stop_note(problem, done: int, asked: int, clearance: float, deadline: float) -> str:
    """Why the run stopped early ("" when it did not): the time limit cut the restarts short, or
    the guarantee before the clearance reached the tolerance."""
    guard_cut = problem.anneal.guarantee and clearance < problem.cost.tolerance and time.perf_counter() > deadline
    if done == asked and not guard_cut:
        return ""
    return f"time limit {problem.limits.time:g} s reached: {done} of {asked} anneals run" + (
        ", guarantee cut short" if guard_cut else ""
    )


def final_terms(k: dict, P: np.ndarray) -> np.ndarray:
    """The cost terms (5,) of the state P at the kernel inputs' own samples (no guard samples)."""
    buffers = scratch(k["first"].size, P.shape[1])
    curve_cost(P, k["first"], k["basis"], k["scene"], k["params"], *buffers)
    return buffers[3]


def run(problem: Problem, seed: int | None = None) -> Result:
    """Synthesize the curve of ``problem``: ``restarts`` anneals (in parallel threads), the best
    one kept, the local polish, then the clearance guarantee. Bit-identical for the same problem
    and seed (unless ``[limits] time`` cuts the run short, which the result then says)."""
    a = problem.anneal
    seed = a.seed if seed is None else int(seed)
    k = kernel_inputs(problem)
    k.update(
        moves(problem),
        knot_moves=knot_moves(problem),
        P0=np.ascontiguousarray(problem.initial_curve.control_points, dtype=float),
        K0=np.array(problem.initial_curve.knots, dtype=float),
    )
    start = time.perf_counter()
    deadline = start + problem.limits.time  # [limits] time: checked between anneals and guard rounds
    runs, best, asked = best_of_restarts(problem, k, seed, deadline)
    trace, P = best["trace"], best["P"]
    evaluations = sum(r["evaluations"] for r in runs)
    k["curve"] = problem.initial_curve.with_knots(best["K"])
    if k["knot_moves"][0].size:  # the polish and the guarantee work on the knots found
        k.update(
            {key: value for key, value in kernel_inputs(problem, curve=k["curve"]).items() if key in ("first", "basis")}
        )
    if a.polish:
        P, _, n = _polish(problem, k, P, float(trace.step[-1]) if len(trace) else float(a.eps_max))
        evaluations += n
    P, clearance, guards, n = _guarantee(problem, k, P, deadline)
    evaluations += n
    stopped = stop_note(problem, len(runs), asked, clearance.distance, deadline)
    terms = final_terms(k, P)
    seconds = time.perf_counter() - start
    curve = k["curve"].with_control_points(P)
    kappa, kappa_at = max_curvature(curve)
    return Result(
        curve=curve,
        cost=dict(zip(COST_TERMS, map(float, terms))),
        clearance=clearance.distance,
        clearance_parameter=clearance.parameter,
        clearance_obstacle=clearance.obstacle,
        evaluations=evaluations,
        seconds=seconds,
        seed=seed,
        trace=trace,
        problem=problem,
        anneal_cost=float(best["terms"][0]),
        restarts=tuple((r["seed"], float(r["terms"][0])) for r in runs),
        guard_samples=tuple(guards),
        max_curvature=float(kappa),
        max_curvature_parameter=float(kappa_at),
        stopped=stopped,
    )
