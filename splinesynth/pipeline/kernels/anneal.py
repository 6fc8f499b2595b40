"""The Metropolis loop of PAPER section 5, compiled whole with numba.

Every free control point moves at every step (each coordinate by U[-eps, eps]); a worse state is
accepted with probability exp(-dC/T). The hybrid schedule lets T follow the cost inside the inner
loop (Elperin: on each acceptance T <- T * C_new / C_last_accepted) and cools by alpha between
outer loops; ``geometric`` keeps T fixed inside the inner loop. T0 comes from melting the initial
state to the target acceptance. Each outer loop writes one row of the trace arrays."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.curve_cost import curve_cost, scratch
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

MELT_MAX_ROUNDS = 40
MELT_HIGH = 0.95  # above this acceptance the system is over-melted: scale T0 down


@njit(cache=True)
def propose(
    P: np.ndarray,
    free: np.ndarray,
    axes: np.ndarray,
    anchor: np.ndarray,
    reach: np.ndarray,
    eps: float,
    state: np.ndarray,
    out: np.ndarray,
) -> None:
    """out = P with every free point moved by U[-eps, eps] per coordinate; a point with an anchor
    moves along its unit axis only, between reach[i, 0] and reach[i, 1] out along it from the
    anchor: on an end tangent (so the tangent direction never changes; no upper end), or on a
    surface edge between its two corners."""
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
def degrees_of_freedom(free: np.ndarray, anchor: np.ndarray, dim: int) -> int:
    """Two signs per axis per free point, as the paper counts them (an anchored point: one axis)."""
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


@njit(cache=True)
def trial_cost(
    P,
    trial,
    K,
    trial_K,
    knot_moves,
    eps,
    eps_max,
    free,
    axes,
    anchor,
    reach,
    state,
    first,
    basis,
    trial_first,
    trial_basis,
    scene,
    params,
    S,
    D1,
    D2,
    terms,
):
    """Propose a move (control points, and the interior knots when they are variables) and
    return its cost. With variable knots the basis at the samples is recomputed for trial_K."""
    propose(P, free, axes, anchor, reach, eps, state, trial)
    groups, group_len, u, knot_step_max, min_spacing = knot_moves
    if groups.size == 0:
        return curve_cost(trial, first, basis, scene, params, S, D1, D2, terms)
    order = K.size - P.shape[0]
    propose_knots(K, groups, group_len, order, knot_step_max * eps / eps_max, min_spacing, state, trial_K)
    basis_into(trial_K, order - 1, P.shape[0], u, trial_basis.shape[0] - 1, trial_first, trial_basis)
    return curve_cost(trial, trial_first, trial_basis, scene, params, S, D1, D2, terms)


@njit(cache=True)
def take_trial(P, trial, K, trial_K, knot_moves, first, basis, trial_first, trial_basis) -> None:
    """The accepted trial becomes the current state."""
    P[:, :] = trial
    if knot_moves[0].size > 0:
        K[:] = trial_K
        first[:] = trial_first
        basis[:, :, :] = trial_basis


@njit(cache=True)
def restore(P, P0, K, K0, first, first0, basis, basis0) -> None:
    """Back to the initial state (control points, knots and their basis)."""
    P[:, :] = P0
    K[:] = K0
    first[:] = first0
    basis[:, :, :] = basis0


@njit(cache=True, nogil=True)
def anneal(
    P0,
    free,
    axes,
    anchor,
    reach,
    K0,
    knot_moves,
    first,
    basis,
    scene,
    params,
    seed_state,
    alpha,
    eps_max,
    eps_floor,
    outer_max,
    schedule,
    target_acceptance,
    stop_loops,
    stop_rtol,
    trace_T,
    trace_eps,
    trace_acc,
    trace_evals,
    trace_cost,
    trace_best,
    trace_P,
    trace_best_P,
    trace_K,
    trace_best_K,
):
    """Run the anneal from control points P0 (n+1, dim) and knots K0; free (n+1,) bool marks
    design variables, axes (n+1, dim) and anchor (n+1,) the points held on an end tangent (see
    ``propose``; reach (n+1, 2) their range along it); knot_moves = (groups, group_len, sample parameters, largest knot step, minimum
    knot spacing) makes the interior knots variables too (no groups: fixed knots).

    Returns (best_P, best_K, best_terms (5,), evaluations, loops, stop_code, T0,
    melt_acceptance, melt_rounds). Trace arrays have outer_max rows; the first ``loops`` are filled.
    """
    dim = P0.shape[1]
    S, D1, D2, terms = scratch(first.size, dim)
    n_dof = degrees_of_freedom(free, anchor, dim)

    P = P0.copy()
    trial = P0.copy()
    K, trial_K, best_K = K0.copy(), K0.copy(), K0.copy()
    first, basis = first.copy(), basis.copy()  # the current basis (changes with variable knots)
    first0, basis0 = first.copy(), basis.copy()
    trial_first, trial_basis = first.copy(), basis.copy()
    C = curve_cost(P, first, basis, scene, params, S, D1, D2, terms)
    cur_terms = terms.copy()
    best_P = P.copy()
    best_terms = terms.copy()
    evaluations = 1
    n_melt = max(50, 4 * n_dof)

    # Melting: a guess from the mean uphill step, then scale until about the target acceptance.
    uphill = 0.0
    n_up = 0
    for _ in range(n_melt):
        dC = (
            trial_cost(
                P0,
                trial,
                K0,
                trial_K,
                knot_moves,
                eps_max,
                eps_max,
                free,
                axes,
                anchor,
                reach,
                seed_state,
                first,
                basis,
                trial_first,
                trial_basis,
                scene,
                params,
                S,
                D1,
                D2,
                terms,
            )
            - C
        )
        evaluations += 1
        if dC > 0.0:
            uphill += dC
            n_up += 1
    T = uphill / n_up / -math.log(target_acceptance) if n_up > 0 else abs(C) * 1e-3 + 1e-300
    acc_ratio = 0.0
    rounds = 0
    while rounds < MELT_MAX_ROUNDS:
        rounds += 1
        restore(P, P0, K, K0, first, first0, basis, basis0)
        Cm = C
        accepted = 0
        for _ in range(n_melt):
            Cn = trial_cost(
                P,
                trial,
                K,
                trial_K,
                knot_moves,
                eps_max,
                eps_max,
                free,
                axes,
                anchor,
                reach,
                seed_state,
                first,
                basis,
                trial_first,
                trial_basis,
                scene,
                params,
                S,
                D1,
                D2,
                terms,
            )
            evaluations += 1
            if metropolis(Cn - Cm, T, seed_state):
                take_trial(P, trial, K, trial_K, knot_moves, first, basis, trial_first, trial_basis)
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

    restore(P, P0, K, K0, first, first0, basis, basis0)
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
            Cn = trial_cost(
                P,
                trial,
                K,
                trial_K,
                knot_moves,
                eps,
                eps_max,
                free,
                axes,
                anchor,
                reach,
                seed_state,
                first,
                basis,
                trial_first,
                trial_basis,
                scene,
                params,
                S,
                D1,
                D2,
                terms,
            )
            evaluations += 1
            if metropolis(Cn - C, T, seed_state):
                if schedule == SCHEDULE_HYBRID and C > 0.0 and Cn > 0.0:
                    T = T * Cn / C
                take_trial(P, trial, K, trial_K, knot_moves, first, basis, trial_first, trial_basis)
                C = Cn
                cur_terms[:] = terms
                accepted += 1
                if C < best_terms[0]:
                    best_P[:, :] = P
                    best_K[:] = K
                    best_terms[:] = terms
        trace_T[loop] = T
        trace_eps[loop] = eps
        trace_acc[loop] = accepted / n_inner if n_inner > 0 else 0.0
        trace_evals[loop] = evaluations
        trace_cost[loop, :] = cur_terms
        trace_best[loop] = best_terms[0]
        trace_P[loop, :, :] = P
        trace_best_P[loop, :, :] = best_P
        trace_K[loop, :] = K
        trace_best_K[loop, :] = best_K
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
    return best_P, best_K, best_terms, evaluations, loops, stop_code, T0, acc_ratio, rounds
