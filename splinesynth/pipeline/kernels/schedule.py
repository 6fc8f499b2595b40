"""The cooling schedule of PAPER section 5, as small numba functions the Metropolis loop calls:
the Devadas-Newton step limit rho(T) and inner-loop length, and the stop rule."""

from __future__ import annotations

import math

from numba import njit

SCHEDULE_HYBRID, SCHEDULE_GEOMETRIC = 0, 1
STOP_UNCHANGED, STOP_OUTER_MAX, STOP_FINAL_TEMPERATURE = 0, 1, 2
STOP_REASONS = ("unchanged", "outer_max", "final_temperature")


@njit(cache=True)
def rho(T: float, T0: float, Tf: float) -> float:
    """log(T/Tf) / log(T0/Tf) clipped to [0, 1]: 1 at the melting temperature, 0 at the final one."""
    if T <= Tf:
        return 0.0
    r = math.log(T / Tf) / math.log(T0 / Tf)
    return 1.0 if r > 1.0 else r


@njit(cache=True)
def step_limit(r: float, eps_max: float, eps_floor: float) -> float:
    """eps = eps_max * rho(T), never below eps_floor * eps_max so late moves are not zero."""
    return eps_max * (r if r > eps_floor else eps_floor)


@njit(cache=True)
def inner_length(r: float, n_dof: int) -> int:
    """N_inner = N_dof * (2 + 8 (1 - rho)): about 2 states per degree of freedom hot, 10 cold.
    Rounded to the nearest integer, so a last-bit difference in rho cannot drop a whole state."""
    return int(n_dof * (2.0 + 8.0 * (1.0 - r)) + 0.5)


@njit(cache=True)
def unchanged(cost: float, previous: float, rtol: float) -> bool:
    """The stop rule's test: the cost moved by at most rtol (relative) since the last outer loop."""
    return abs(cost - previous) <= rtol * max(abs(cost), abs(previous), 1e-300)
