"""The cost of an annealing state, curve or surface: the one cost the Metropolis loop and the
polish call, so one compiled loop serves both. params say which: a control net along v
(params[PARAM_NET_V] > 0) makes the state a surface's."""

from __future__ import annotations

import numpy as np
from numba import njit

from splinesynth.pipeline.kernels.curve_cost import curve_cost
from splinesynth.pipeline.kernels.params import PARAM_NET_V
from splinesynth.pipeline.kernels.surface_cost import surface_cost
from splinesynth.pipeline.kernels.types import Basis, CostInputs, Scratch


@njit(cache=True)
def make_scratch(n_samples: int, dim: int) -> Scratch:
    """The buffers the cost writes into: S, D1, D2 (n_samples, dim) and terms (5,)."""
    return Scratch(np.empty((n_samples, dim)), np.empty((n_samples, dim)), np.empty((n_samples, dim)), np.empty(5))


@njit(cache=True, inline="always")  # inlined into the anneal and the polish (see anneal.py)
def state_cost(P: np.ndarray, basis: Basis, cost: CostInputs, scratch: Scratch) -> float:
    """Total cost of the state P (a curve's control points (n+1, dim), or a surface's net
    (nu*nv, 3) u-major); fills scratch.terms (5,) in COST_TERMS order."""
    params = cost.params
    if params.size > PARAM_NET_V and params[PARAM_NET_V] > 0.0:
        return surface_cost(P, basis, cost, scratch)
    return curve_cost(P, basis, cost, scratch)
