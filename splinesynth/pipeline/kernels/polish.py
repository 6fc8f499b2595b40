"""Local polish after the anneal: a deterministic compass search on the free coordinates that only
ever accepts a lower cost, so it can refine the annealed curve but never make it worse."""

from __future__ import annotations

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.curve_cost import curve_cost, scratch


@njit(cache=True, nogil=True)
def polish(P, free, axes, anchor, reach, first, basis, scene, params, step, min_step, max_evaluations):
    """Try +-step on each free coordinate in turn (along its axis for a point on an end
    tangent), keep every improvement, halve the step when a whole sweep improves nothing; stop
    below min_step or after max_evaluations.

    Returns (P, terms (5,), evaluations)."""
    P = P.copy()
    dim = P.shape[1]
    S, D1, D2, terms = scratch(first.size, dim)
    best_terms = np.empty(5)
    C = curve_cost(P, first, basis, scene, params, S, D1, D2, best_terms)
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
                    Cn = curve_cost(P, first, basis, scene, params, S, D1, D2, terms)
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
