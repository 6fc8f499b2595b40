"""The simplex (kernels/simplex.py) on a curve's cost with the tolerance band also charged at
DENSE_GUARDS more samples, evenly spaced in u, so it cannot cut a corner between the problem's
samples: the refinement of a route class's fitted start and of the best candidates (measured on
the slalom of benchmarks/route_scenes.py: from class 1's fitted polygon it reaches 0.276 in 6000
evaluations, 0.04-0.1 s, where 20 seeds of anneals reached 0.285 at best)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.model.problem import Problem
from splinesynth.pipeline.kernels.simplex import simplex_polish
from splinesynth.pipeline.kernels.types import Basis
from splinesynth.pipeline.search import KernelInputs, aimed_cost

DENSE_GUARDS = 256  # the band is charged at this many more samples, evenly spaced in u
SIMPLEX_STEP = 0.01  # the first simplex's edge, a share of the chord
SIMPLEX_SIZE = 1e-7  # it stops when the simplex is smaller than this share of the chord (twice), or at its budget


def dense_simplex(
    problem: Problem,
    k: KernelInputs,
    curve: BSplineCurve,
    guards: tuple[float, ...],
    basis_for: Callable[..., Basis],
    aim: float,
    evaluations: int,
    rounds: int = 1,
    min_gain: float = 0.0,
) -> tuple[np.ndarray, int]:
    """The simplex from ``curve``'s control points (its knots kept) on the cost whose band is ``aim``
    (a little above t, so the certified clearance ends at t or above) at the samples, at
    DENSE_GUARDS more and at ``guards``, for about ``evaluations`` in all: in ``rounds`` runs of an
    equal share, each from the last one's best with a fresh simplex of half the edge (a
    Nelder-Mead simplex stalls in the route's curved valleys; measured on the finish, 3 runs of
    1000 reach what one run reached in 6000: fig09 23.39 against 23.38), no further once a run
    took less than ``min_gain`` of the cost off (fig05: the second took 2e-5). Returns (the
    control points, the evaluations)."""
    a, b = curve.domain
    basis = basis_for(problem, curve, [*np.linspace(a, b, DENSE_GUARDS).tolist(), *guards])
    cost = aimed_cost(problem, k, aim)
    P = np.array(curve.control_points, dtype=float)  # writable always: a read-only one loads a second kernel signature
    step, used, before = SIMPLEX_STEP * problem.chord, 0, math.inf
    for _ in range(rounds):
        P, terms, n = simplex_polish(P, k.moves, basis, cost, step, SIMPLEX_SIZE * problem.chord, evaluations // rounds)
        step, used = 0.5 * step, used + int(n)
        if before - float(terms[0]) < min_gain * abs(before):
            break
        before = float(terms[0])
    return P, used
