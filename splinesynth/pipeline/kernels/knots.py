"""Interior knot values as design variables (the paper's suggested next step): the moves that
keep them increasing with a minimum spacing, and the compiled basis recomputation each move needs.

A knot group is a run of equal interior knots (a repeated knot moves as one, keeping its
multiplicity); ``groups`` holds the index of each group's first knot and ``group_len`` its size."""

from __future__ import annotations

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.rng import uniform
from splinesynth.pipeline.kernels.types import Basis, KnotMoves


def knot_groups(knots: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """(first index, length) of each run of equal interior knots."""
    starts, lengths = [], []
    i = order
    while i < len(knots) - order:
        j = i
        while j + 1 < len(knots) - order and knots[j + 1] == knots[i]:
            j += 1
        starts.append(i)
        lengths.append(j - i + 1)
        i = j + 1
    return np.asarray(starts, dtype=np.int64), np.asarray(lengths, dtype=np.int64)


@njit(cache=True)
def propose_knots(
    knots: np.ndarray, moves: KnotMoves, order: int, step: float, state: np.ndarray, out: np.ndarray
) -> None:
    """out = knots with each of the moves' groups moved by U[-step, step], clipped left to right
    into [previous group's new value + spacing, next group's old value - spacing] (the domain
    ends count as groups): the vector stays clamped, non-decreasing, multiplicities unchanged."""
    groups = moves.groups
    group_len = moves.group_len
    min_spacing = moves.spacing
    out[:] = knots
    n_groups = groups.size
    for g in range(n_groups):
        i = groups[g]
        left = out[groups[g - 1]] if g > 0 else knots[order - 1]
        right = knots[groups[g + 1]] if g + 1 < n_groups else knots[knots.size - order]
        value = knots[i] + step * (2.0 * uniform(state) - 1.0)
        lo = left + min_spacing
        hi = right - min_spacing
        if value < lo:
            value = lo
        if value > hi:
            value = hi
        for r in range(group_len[g]):
            out[i + r] = value


@njit(cache=True)
def basis_into(knots: np.ndarray, degree: int, n_control: int, u: np.ndarray, n_deriv: int, out: Basis) -> None:
    """The compact basis of ``curve_cost.compact_basis`` computed in place: out.first[i] and
    out.values[m, i, :] (m <= n_deriv) at every parameter u[i] (The NURBS Book, A2.1 and A2.3)."""
    first, basis = out
    p = degree
    ndu = np.empty((p + 1, p + 1))
    left = np.empty(p + 1)
    right = np.empty(p + 1)
    a = np.empty((2, p + 1))
    for i in range(u.size):
        x = u[i]
        span = p
        while span < n_control - 1 and knots[span + 1] <= x:
            span += 1
        first[i] = span - p
        ndu[0, 0] = 1.0
        for j in range(1, p + 1):
            left[j] = x - knots[span + 1 - j]
            right[j] = knots[span + j] - x
            saved = 0.0
            for r in range(j):
                ndu[j, r] = right[r + 1] + left[j - r]
                temp = ndu[r, j - 1] / ndu[j, r]
                ndu[r, j] = saved + right[r + 1] * temp
                saved = left[j - r] * temp
            ndu[j, j] = saved
        for r in range(p + 1):
            basis[0, i, r] = ndu[r, p]
        top = min(n_deriv, p)
        for r in range(p + 1):
            s1, s2 = 0, 1
            a[0, 0] = 1.0
            for k in range(1, top + 1):
                d = 0.0
                rk, pk = r - k, p - k
                if r >= k:
                    a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                    d = a[s2, 0] * ndu[rk, pk]
                j1 = 1 if rk >= -1 else -rk
                j2 = k - 1 if r - 1 <= pk else p - r
                for j in range(j1, j2 + 1):
                    a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                    d += a[s2, j] * ndu[rk + j, pk]
                if r <= pk:
                    a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                    d += a[s2, k] * ndu[r, pk]
                basis[k, i, r] = d
                s1, s2 = s2, s1
        factor = 1.0
        for k in range(1, n_deriv + 1):
            if k <= p:
                factor *= p - k + 1
                for r in range(p + 1):
                    basis[k, i, r] *= factor
            else:
                for r in range(p + 1):
                    basis[k, i, r] = 0.0
