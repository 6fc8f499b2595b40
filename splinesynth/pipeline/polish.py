"""Local polish after the anneal: a deterministic compass search on the free coordinates that only
ever accepts a lower cost, so it can refine the annealed curve but never make it worse."""

from __future__ import annotations

import numpy as np
from numba import njit

from .cost import curve_cost


@njit(cache=True, nogil=True)
def polish(P, free, first, basis, scene, params,
           step, min_step, max_evaluations):
    """Try +-step on each free coordinate in turn, keep every improvement, halve the step when a
    whole sweep improves nothing; stop below min_step or after max_evaluations.

    Returns (P, terms (5,), evaluations)."""
    P = P.copy()
    n_samples = first.size
    dim = P.shape[1]
    S = np.empty((n_samples, dim))
    D1 = np.empty((n_samples, dim))
    D2 = np.empty((n_samples, dim))
    terms = np.empty(5)
    best_terms = np.empty(5)
    C = curve_cost(P, first, basis, scene, params,
                   S, D1, D2, best_terms)
    evaluations = 1
    h = step
    while h >= min_step and evaluations < max_evaluations:
        improved = False
        for i in range(P.shape[0]):
            if not free[i]:
                continue
            for c in range(dim):
                for sign in (1.0, -1.0):
                    old = P[i, c]
                    P[i, c] = old + sign * h
                    Cn = curve_cost(P, first, basis, scene, params, S, D1, D2, terms)
                    evaluations += 1
                    if Cn < C:
                        C = Cn
                        best_terms[:] = terms
                        improved = True
                        break
                    P[i, c] = old
        if not improved:
            h *= 0.5
    return P, best_terms, evaluations
