"""Local polish after the anneal: a deterministic compass search on the free coordinates that only
ever accepts a lower cost, so it can refine the annealed curve but never make it worse."""

from __future__ import annotations

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.state_cost import make_scratch, state_cost
from splinesynth.pipeline.kernels.types import Basis, CostInputs, Moves, Scratch


@njit(cache=True, nogil=True)
def polish(
    P: np.ndarray, moves: Moves, basis: Basis, cost: CostInputs, step: float, min_step: float, max_evaluations: int
):
    """Try +-step on each free coordinate of the state P in turn (along its axis for a point on
    a line, see ``Moves``), keep every improvement, halve the step when a whole sweep improves
    nothing; stop below min_step or after max_evaluations.

    Returns (P, terms (5,), evaluations)."""
    free, axes, anchor, reach = moves
    P = P.copy()
    dim = P.shape[1]
    scratch = make_scratch(basis.first.size, dim)
    terms = scratch.terms
    best_terms = np.empty(5)
    C = state_cost(P, basis, cost, Scratch(scratch.S, scratch.D1, scratch.D2, best_terms))
    evaluations = 1
    h = step
    while h >= min_step and evaluations < max_evaluations:
        improved = False
        for i in range(P.shape[0]):
            if not free[i]:
                continue
            n_dirs = 1 if anchor[i] >= 0 else dim
            for c in range(n_dirs):
                for sign in (1.0, -1.0):
                    old = P[i].copy()
                    if anchor[i] >= 0:
                        a = anchor[i]
                        along = min(max(np.dot(P[i] - P[a], axes[i]) + sign * h, reach[i, 0]), reach[i, 1])
                        P[i] = P[a] + along * axes[i]
                    else:
                        P[i, c] = old[c] + sign * h
                    Cn = state_cost(P, basis, cost, scratch)
                    evaluations += 1
                    if Cn < C:
                        C = Cn
                        best_terms[:] = terms
                        improved = True
                        break
                    P[i] = old
        if not improved:
            h *= 0.5
    return P, best_terms, evaluations
