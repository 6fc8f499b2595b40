"""A Nelder-Mead simplex search on the free coordinates of a state, for the final refinement of
the best curve: unlike the compass search (``polish.py``), which moves one coordinate at a time
and stalls in the curved, coupled valleys a route's cost has, the simplex moves all of them at
once. It only keeps a lower cost. The coefficients adapt to the dimension (Gao and Han 2012,
"Implementing the Nelder-Mead simplex algorithm with adaptive parameters"); after it converges
it restarts once from its best vertex with a fresh simplex (a collapsed simplex is the method's
known failure)."""

from __future__ import annotations

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.state_cost import make_scratch, state_cost
from splinesynth.pipeline.kernels.types import Basis, CostInputs, Moves, Scratch


@njit(cache=True, nogil=True)
def _place(P: np.ndarray, x: np.ndarray, moves: Moves) -> None:
    """Write the free coordinates x into P: a point hanging from an anchor moves along its axis,
    within its reach; any other free point takes its dim coordinates."""
    free, axes, anchor, reach = moves
    dim = P.shape[1]
    j = 0
    for i in range(P.shape[0]):
        if not free[i]:
            continue
        if anchor[i] >= 0:
            along = min(max(x[j], reach[i, 0]), reach[i, 1])
            P[i] = P[anchor[i]] + along * axes[i]
            j += 1
        else:
            for c in range(dim):
                P[i, c] = x[j]
                j += 1


@njit(cache=True, nogil=True)
def _coordinates(P: np.ndarray, moves: Moves) -> np.ndarray:
    """The free coordinates of P (the inverse of ``_place``)."""
    free, axes, anchor, _ = moves
    dim = P.shape[1]
    count = 0
    for i in range(P.shape[0]):
        if free[i]:
            count += 1 if anchor[i] >= 0 else dim
    x = np.empty(count)
    j = 0
    for i in range(P.shape[0]):
        if not free[i]:
            continue
        if anchor[i] >= 0:
            x[j] = np.dot(P[i] - P[anchor[i]], axes[i])
            j += 1
        else:
            for c in range(dim):
                x[j] = P[i, c]
                j += 1
    return x


@njit(cache=True, nogil=True)
def simplex_polish(
    P: np.ndarray, moves: Moves, basis: Basis, cost: CostInputs, step: float, size_tol: float, max_evaluations: int
):
    """Nelder-Mead from P with an initial simplex of edge ``step``, until the simplex is smaller
    than ``size_tol`` (twice: once more from the best vertex) or after max_evaluations.

    Returns (P, terms (5,), evaluations)."""
    P = P.copy()
    dim = P.shape[1]
    scratch = make_scratch(basis.first.size, dim)
    best_terms = np.empty(5)
    x0 = _coordinates(P, moves)
    n = x0.size
    evaluations = 0
    if n == 0:
        state_cost(P, basis, cost, Scratch(scratch.S, scratch.D1, scratch.D2, best_terms))
        return P, best_terms, 1
    alpha, beta = 1.0, 1.0 + 2.0 / n
    gamma, delta = 0.75 - 0.5 / n, 1.0 - 1.0 / n
    X = np.empty((n + 1, n))
    F = np.empty(n + 1)
    T = np.empty((n + 1, 5))
    trial = P.copy()

    def value(x, row):  # the cost of the state with free coordinates x; terms into T[row]
        _place(trial, x, moves)
        c = state_cost(trial, basis, cost, scratch)
        T[row] = scratch.terms
        return c

    for _attempt in range(2):
        X[0] = x0
        F[0] = value(x0, 0)
        evaluations += 1
        for i in range(n):
            X[i + 1] = x0
            X[i + 1, i] += step
            F[i + 1] = value(X[i + 1], i + 1)
            evaluations += 1
        while evaluations < max_evaluations:
            order = np.argsort(F)
            X[:] = X[order]
            F[:] = F[order]
            T[:] = T[order]
            size = 0.0
            for i in range(1, n + 1):
                size = max(size, np.max(np.abs(X[i] - X[0])))
            if size < size_tol:
                break
            centroid = X[:n].sum(axis=0) / n
            xr = centroid + alpha * (centroid - X[n])
            fr = value(xr, n)
            tr = T[n].copy()
            evaluations += 1
            if fr < F[0]:
                xe = centroid + beta * (xr - centroid)
                fe = value(xe, n)
                evaluations += 1
                if fe < fr:
                    X[n], F[n] = xe, fe
                else:
                    X[n], F[n], T[n] = xr, fr, tr
            elif fr < F[n - 1]:
                X[n], F[n], T[n] = xr, fr, tr
            else:
                outside = fr < F[n]
                xc = centroid + gamma * ((xr if outside else X[n]) - centroid)
                fc = value(xc, n)
                tc = T[n].copy()
                evaluations += 1
                if fc < (fr if outside else F[n]):
                    X[n], F[n], T[n] = xc, fc, tc
                else:
                    for i in range(1, n + 1):  # shrink toward the best vertex
                        X[i] = X[0] + delta * (X[i] - X[0])
                        F[i] = value(X[i], i)
                        evaluations += 1
        best = np.argmin(F)
        x0 = X[best].copy()
        best_terms[:] = T[best]
        step = max(10.0 * size_tol, 0.1 * step)
    _place(P, x0, moves)
    return P, best_terms, evaluations
