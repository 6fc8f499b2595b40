"""Park-Miller "minimal standard" Lehmer generator, x <- 16807 x mod (2^31 - 1), as the paper
used it: a run is fully determined by its seed. The state is a one-element int64 array so the
numba kernels can advance it in place."""

from __future__ import annotations

import numpy as np
from numba import njit

MODULUS = 2147483647  # 2^31 - 1
MULTIPLIER = 16807


def make_state(seed: int) -> np.ndarray:
    """Generator state for a seed in 1 .. 2^31 - 2."""
    seed = int(seed)
    if not 0 < seed < MODULUS:
        raise ValueError(f"seed must be in 1..{MODULUS - 1}, got {seed}")
    return np.array([seed], dtype=np.int64)


@njit(cache=True)
def next_int(state: np.ndarray) -> int:
    """Advance the state and return the new integer in 1 .. 2^31 - 2."""
    state[0] = (state[0] * MULTIPLIER) % MODULUS
    return state[0]


@njit(cache=True)
def uniform(state: np.ndarray) -> float:
    """A uniform number in (0, 1)."""
    return next_int(state) / MODULUS
