"""The Metropolis loop of PAPER section 5, compiled whole with numba.

Every free control point moves at every step (each coordinate by U[-eps, eps]); a worse state is
accepted with probability exp(-dC/T). The hybrid schedule lets T follow the cost inside the inner
loop (Elperin: on each acceptance T <- T * C_new / C_last_accepted) and cools by alpha between
outer loops; ``geometric`` keeps T fixed inside the inner loop. T0 comes from melting the initial
state to the target acceptance. Each outer loop writes one row of the trace arrays.

The kernels take named bundles (``types.py``). The helpers on the path of every evaluation
(``propose``, ``trial_cost``, ``take_trial``, ``state_cost``) are inlined into the loop at numba's
level: as calls, passing and unpacking the bundles made the anneal ~15% slower (fig09)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.knots import basis_into, propose_knots
from splinesynth.pipeline.kernels.rng import uniform
from splinesynth.pipeline.kernels.schedule import (
    SCHEDULE_HYBRID,
    STOP_FINAL_TEMPERATURE,
    STOP_OUTER_MAX,
    STOP_UNCHANGED,
    inner_length,
    rho,
    step_limit,
    unchanged,
)
from splinesynth.pipeline.kernels.state_cost import make_scratch, state_cost
from splinesynth.pipeline.kernels.types import (
    AnnealOutcome,
    Basis,
    CostInputs,
    KnotMoves,
    Moves,
    Schedule,
    Scratch,
    State,
    TraceBuffers,
)

MELT_MAX_ROUNDS = 40
MELT_HIGH = 0.95  # above this acceptance the system is over-melted: scale T0 down


@njit(cache=True, inline="always")
def propose(P: np.ndarray, moves: Moves, eps: float, state: np.ndarray, out: np.ndarray) -> None:
    """out = P with every free point moved by U[-eps, eps] per coordinate; a point with an anchor
    moves along its unit axis only, between reach[i, 0] and reach[i, 1] out along it from the
    anchor: on an end tangent (so the tangent direction never changes; no upper end), or on a
    surface edge between its two corners."""
    free, axes, anchor, reach = moves
    for i in range(P.shape[0]):
        if not free[i]:
            for c in range(P.shape[1]):
                out[i, c] = P[i, c]
        elif anchor[i] < 0:
            for c in range(P.shape[1]):
                out[i, c] = P[i, c] + eps * (2.0 * uniform(state) - 1.0)
        else:
            a = anchor[i]
            along = 0.0
            for c in range(P.shape[1]):
                along += (P[i, c] - P[a, c]) * axes[i, c]
            along += eps * (2.0 * uniform(state) - 1.0)
            if along < reach[i, 0]:
                along = reach[i, 0]
            elif along > reach[i, 1]:
                along = reach[i, 1]
            for c in range(P.shape[1]):
                out[i, c] = P[a, c] + along * axes[i, c]


@njit(cache=True)
def degrees_of_freedom(moves: Moves, dim: int) -> int:
    """Two signs per axis per free point, as the paper counts them (an anchored point: one axis)."""
    free = moves.free
    anchor = moves.anchor
    n = 0
    for i in range(free.size):
        if free[i]:
            n += 2 if anchor[i] >= 0 else 2 * dim
    return n


@njit(cache=True)
def metropolis(delta: float, T: float, state: np.ndarray) -> bool:
    """Accept a downhill move always, an uphill one with probability exp(-delta / T)."""
    if delta < 0.0:
        return True
    if T <= 0.0:
        return False
    return uniform(state) < math.exp(-delta / T)


@njit(cache=True, inline="always")
def trial_cost(
    current: State,
    trial: State,
    moves: Moves,
    knot_moves: KnotMoves,
    eps: float,
    eps_max: float,
    rng: np.ndarray,
    cost: CostInputs,
    scratch: Scratch,
) -> float:
    """Propose a move from ``current`` into ``trial`` (control points, and the interior knots
    when they are variables) and return its cost. With variable knots the basis at the samples
    is recomputed for the trial knots; otherwise the trial is costed on the current basis."""
    propose(current.P, moves, eps, rng, trial.P)
    if knot_moves.groups.size == 0:
        return state_cost(trial.P, current.basis, cost, scratch)
    order = current.K.size - current.P.shape[0]
    propose_knots(current.K, knot_moves, order, knot_moves.step * eps / eps_max, rng, trial.K)
    basis_into(trial.K, order - 1, current.P.shape[0], knot_moves.u, trial.basis.values.shape[0] - 1, trial.basis)
    return state_cost(trial.P, trial.basis, cost, scratch)


@njit(cache=True, inline="always")
def take_trial(current: State, trial: State, knot_moves: KnotMoves) -> None:
    """The accepted trial becomes the current state."""
    current.P[:, :] = trial.P
    if knot_moves.groups.size > 0:
        current.K[:] = trial.K
        current.basis.first[:] = trial.basis.first
        current.basis.values[:, :, :] = trial.basis.values


@njit(cache=True)
def restore(current: State, initial: State) -> None:
    """Back to the initial state (control points, knots and their basis)."""
    current.P[:, :] = initial.P
    current.K[:] = initial.K
    current.basis.first[:] = initial.basis.first
    current.basis.values[:, :, :] = initial.basis.values


@njit(cache=True, nogil=True)
def anneal(
    start: State,
    moves: Moves,
    knot_moves: KnotMoves,
    cost: CostInputs,
    schedule: Schedule,
    rng: np.ndarray,
    trace: TraceBuffers,
) -> AnnealOutcome:
    """Run the anneal from the state ``start`` (control points (n+1, dim), knots, their basis at
    the samples); ``moves`` says which points move and how (see ``propose``), ``knot_moves``
    makes the interior knots variables too (no groups: fixed knots); ``rng`` is the generator
    state (rng.make_state), advanced in place. ``start`` is only read.

    Fills the first ``loops`` rows of the trace buffers (outer_max rows each) and returns the
    best state, the counts and the melting result (``AnnealOutcome``)."""
    P0, K0 = start.P, start.K
    alpha, eps_max, eps_floor, outer_max, kind, target_acceptance, stop_loops, stop_rtol = schedule
    dim = P0.shape[1]
    scratch = make_scratch(start.basis.first.size, dim)
    terms = scratch.terms
    n_dof = degrees_of_freedom(moves, dim)

    # the current basis changes with variable knots; the trial's is recomputed per proposal
    current = State(P0.copy(), K0.copy(), Basis(start.basis.first.copy(), start.basis.values.copy()))
    trial = State(P0.copy(), K0.copy(), Basis(start.basis.first.copy(), start.basis.values.copy()))
    P, K = current.P, current.K
    best_K = K0.copy()
    C = state_cost(P, current.basis, cost, scratch)
    cur_terms = terms.copy()
    best_P = P.copy()
    best_terms = terms.copy()
    evaluations = 1
    n_melt = max(50, 4 * n_dof)

    # Melting: a guess from the mean uphill step, then scale until about the target acceptance.
    uphill = 0.0
    n_up = 0
    for _ in range(n_melt):
        dC = trial_cost(start, trial, moves, knot_moves, eps_max, eps_max, rng, cost, scratch) - C
        evaluations += 1
        if dC > 0.0:
            uphill += dC
            n_up += 1
    T = uphill / n_up / -math.log(target_acceptance) if n_up > 0 else abs(C) * 1e-3 + 1e-300
    acc_ratio = 0.0
    rounds = 0
    while rounds < MELT_MAX_ROUNDS:
        rounds += 1
        restore(current, start)
        Cm = C
        accepted = 0
        for _ in range(n_melt):
            Cn = trial_cost(current, trial, moves, knot_moves, eps_max, eps_max, rng, cost, scratch)
            evaluations += 1
            if metropolis(Cn - Cm, T, rng):
                take_trial(current, trial, knot_moves)
                Cm = Cn
                accepted += 1
        acc_ratio = accepted / n_melt
        if acc_ratio < target_acceptance:
            T *= 1.5
        elif acc_ratio > MELT_HIGH:
            T /= 1.5
        else:
            break
    T0 = T
    Tf = T0 * alpha**outer_max

    restore(current, start)
    previous = C
    n_same = 0
    loops = 0
    stop_code = STOP_OUTER_MAX
    for loop in range(outer_max):
        r = rho(T, T0, Tf)
        eps = step_limit(r, eps_max, eps_floor)
        n_inner = inner_length(r, n_dof)
        accepted = 0
        for _ in range(n_inner):
            Cn = trial_cost(current, trial, moves, knot_moves, eps, eps_max, rng, cost, scratch)
            evaluations += 1
            if metropolis(Cn - C, T, rng):
                if kind == SCHEDULE_HYBRID and C > 0.0 and Cn > 0.0:
                    T = T * Cn / C
                take_trial(current, trial, knot_moves)
                C = Cn
                cur_terms[:] = terms
                accepted += 1
                if C < best_terms[0]:
                    best_P[:, :] = P
                    best_K[:] = K
                    best_terms[:] = terms
        trace.temperature[loop] = T
        trace.step[loop] = eps
        trace.acceptance[loop] = accepted / n_inner if n_inner > 0 else 0.0
        trace.evaluations[loop] = evaluations
        trace.cost[loop, :] = cur_terms
        trace.best_cost[loop] = best_terms[0]
        trace.control_points[loop, :, :] = P
        trace.best_control_points[loop, :, :] = best_P
        trace.knots[loop, :] = K
        trace.best_knots[loop, :] = best_K
        loops = loop + 1
        if unchanged(C, previous, stop_rtol):
            n_same += 1
            if n_same >= stop_loops:
                stop_code = STOP_UNCHANGED
                break
        else:
            n_same = 0
        previous = C
        if T <= Tf:  # the final temperature T_f = alpha^outer_max T0 (PAPER section 5)
            stop_code = STOP_FINAL_TEMPERATURE
            break
        T *= alpha
    return AnnealOutcome(best_P, best_K, best_terms, evaluations, loops, stop_code, T0, acc_ratio, rounds)
