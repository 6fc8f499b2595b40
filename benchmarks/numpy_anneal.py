"""The paper's annealing loop in plain Python and numpy: the readable reference for the benchmarks.

A line-by-line port of ``splinesynth/pipeline/anneal.py`` (PAPER section 5) and of the schedule
functions it calls (``splinesynth/pipeline/schedule.py``):

* melting: a first T from the mean uphill step of ``max(50, 4 N_dof)`` moves from the start, then
  scaled by 1.5 until the acceptance of a melting chain is between the target and 0.95;
* moves: every free control point moves at every step, each coordinate by U[-eps, eps] (a point
  held on an end tangent only along the tangent);
* Metropolis acceptance; the hybrid schedule (on each acceptance T <- T * C_new / C_last) or the
  geometric one (T fixed inside the inner loop), T <- alpha T between outer loops;
* the Devadas-Newton step limit eps = eps_max max(rho(T), eps_floor) and inner-loop length
  N_dof (2 + 8 (1 - rho(T))), rho(T) = log(T / T_f) / log(T_0 / T_f);
* stop after ``stop_loops`` outer loops with an unchanged cost, at the final temperature
  T_f = alpha^outer_max T_0, or after ``outer_max`` loops;
* the Park-Miller minimal standard generator, drawn in the same order as the kernel's.

Only the cost is compiled: it is whatever callable of the control points the caller passes (the
benchmarks pass our numba cost kernel), so the difference in wall time to ``anneal.py`` is the
overhead of running the loop itself in Python. With the same seed and cost the port follows the
compiled loop draw for draw; ``benchmarks/peers.py`` checks that it ends on the same cost.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MODULUS = 2147483647  # 2^31 - 1
MULTIPLIER = 16807
MELT_MAX_ROUNDS = 40  # as in splinesynth/pipeline/anneal.py
MELT_HIGH = 0.95  # above this melting acceptance T0 is scaled down


class ParkMiller:
    """The minimal standard Lehmer generator x <- 16807 x mod (2^31 - 1) on Python integers."""

    def __init__(self, seed: int) -> None:
        if not 0 < int(seed) < MODULUS:
            raise ValueError(f"seed must be in 1..{MODULUS - 1}, got {seed}")
        self.state = int(seed)

    def uniform(self) -> float:
        """The next number in (0, 1)."""
        self.state = self.state * MULTIPLIER % MODULUS
        return self.state / MODULUS

    def uniforms(self, count: int) -> np.ndarray:
        """The next ``count`` numbers, in the order they are drawn."""
        return np.array([self.uniform() for _ in range(count)])


def rho(T: float, T0: float, Tf: float) -> float:
    """log(T / Tf) / log(T0 / Tf) clipped to [0, 1]."""
    if T <= Tf:
        return 0.0
    return min(math.log(T / Tf) / math.log(T0 / Tf), 1.0)


def step_limit(r: float, eps_max: float, eps_floor: float) -> float:
    """eps = eps_max * rho, never below eps_floor * eps_max."""
    return eps_max * (r if r > eps_floor else eps_floor)


def inner_length(r: float, n_dof: int) -> int:
    """N_dof (2 + 8 (1 - rho)), rounded to the nearest integer."""
    return int(n_dof * (2.0 + 8.0 * (1.0 - r)) + 0.5)


def unchanged(cost: float, previous: float, rtol: float) -> bool:
    """The cost moved by at most rtol (relative) since the previous outer loop."""
    return abs(cost - previous) <= rtol * max(abs(cost), abs(previous), 1e-300)


@dataclass(frozen=True)
class Moves:
    """How the control points may move (``splinesynth.pipeline.curve.moves``).

    free : (n+1,) bool -- the design variables (every point but the fixed ends);
    axes : (n+1, dim) float and anchor : (n+1,) int -- for a point held on a line (an end tangent,
    a surface edge), its unit axis and the index of the point it hangs from (anchor -1: a point
    that moves in every axis); reach : (n+1, 2) -- its range out along the axis.
    """

    free: np.ndarray
    axes: np.ndarray
    anchor: np.ndarray
    reach: np.ndarray

    @property
    def degrees_of_freedom(self) -> int:
        """Two signs per axis per free point, as the paper counts them (on a tangent: one axis)."""
        dim = self.axes.shape[1]
        return sum(2 if self.anchor[i] >= 0 else 2 * dim for i in np.flatnonzero(self.free))


def propose(P: np.ndarray, moves: Moves, eps: float, rng: ParkMiller) -> np.ndarray:
    """A copy of P with every free point moved by U[-eps, eps] per coordinate, drawn point by
    point in order; a point on a line moves along its axis only (one draw) and stays within
    ``reach`` out from its anchor (on an end tangent: the tangent direction never changes)."""
    trial = P.copy()
    dim = P.shape[1]
    for i in np.flatnonzero(moves.free):
        a = moves.anchor[i]
        if a < 0:
            trial[i] = P[i] + eps * (2.0 * rng.uniforms(dim) - 1.0)
        else:
            along = sum((P[i, c] - P[a, c]) * moves.axes[i, c] for c in range(dim))
            along = min(max(along + eps * (2.0 * rng.uniform() - 1.0), moves.reach[i, 0]), moves.reach[i, 1])
            trial[i] = P[a] + along * moves.axes[i]
    return trial


def metropolis(delta: float, T: float, rng: ParkMiller) -> bool:
    """Accept downhill always, uphill with probability exp(-delta / T) (one draw, only uphill)."""
    if delta < 0.0:
        return True
    if T <= 0.0:
        return False
    return rng.uniform() < math.exp(-delta / T)


@dataclass(frozen=True)
class AnnealRun:
    """What one anneal returns.

    best_points : (n+1, dim) float -- the best state seen; best_cost : its cost.
    evaluations : cost evaluations, melting included.
    trace_evaluations, trace_best : (L,) -- cumulative evaluations and best cost after each outer loop.
    T0 : the melting temperature; stop_reason : "unchanged", "final_temperature" or "outer_max".
    """

    best_points: np.ndarray
    best_cost: float
    evaluations: int
    trace_evaluations: np.ndarray
    trace_best: np.ndarray
    T0: float
    stop_reason: str


def melt(
    cost: Callable[[np.ndarray], float],
    P0: np.ndarray,
    C0: float,
    moves: Moves,
    eps_max: float,
    n_dof: int,
    target: float,
    rng: ParkMiller,
) -> tuple[float, int]:
    """The initial temperature T0 and the evaluations spent finding it."""
    n_melt = max(50, 4 * n_dof)
    evaluations = 0
    uphill, n_up = 0.0, 0
    for _ in range(n_melt):  # a first guess from the mean uphill step of moves from the start
        dC = cost(propose(P0, moves, eps_max, rng)) - C0
        evaluations += 1
        if dC > 0.0:
            uphill += dC
            n_up += 1
    T = uphill / n_up / -math.log(target) if n_up > 0 else abs(C0) * 1e-3 + 1e-300
    for _ in range(MELT_MAX_ROUNDS):  # then a Metropolis chain per round until ~target acceptance
        P, C = P0, C0
        accepted = 0
        for _ in range(n_melt):
            trial = propose(P, moves, eps_max, rng)
            Cn = cost(trial)
            evaluations += 1
            if metropolis(Cn - C, T, rng):
                P, C = trial, Cn
                accepted += 1
        ratio = accepted / n_melt
        if ratio < target:
            T *= 1.5
        elif ratio > MELT_HIGH:
            T /= 1.5
        else:
            break
    return T, evaluations


def anneal(
    cost: Callable[[np.ndarray], float],
    P0: np.ndarray,
    moves: Moves,
    seed: int,
    *,
    alpha: float = 0.9,
    eps_max: float = 1.0,
    eps_floor: float = 1e-3,
    outer_max: int = 100,
    hybrid: bool = True,
    acceptance: float = 0.8,
    stop_loops: int = 3,
    stop_rtol: float = 1e-6,
) -> AnnealRun:
    """Anneal the control points P0 (n+1, dim), moved as ``moves`` allows.

    ``cost`` maps control points (n+1, dim) to the total cost; the other arguments are the
    ``[anneal]`` settings of ``splinesynth.model.problem.AnnealSettings``.
    """
    rng = ParkMiller(seed)
    P0 = np.array(P0, dtype=float)
    n_dof = moves.degrees_of_freedom
    C0 = cost(P0)
    T, melt_evaluations = melt(cost, P0, C0, moves, eps_max, n_dof, acceptance, rng)
    evaluations = 1 + melt_evaluations
    T0 = T
    Tf = T0 * alpha**outer_max

    P, C = P0, C0
    best_P, best_C = P0, C0
    previous, n_same = C0, 0
    trace_evaluations, trace_best = [], []
    stop_reason = "outer_max"
    for _ in range(outer_max):
        r = rho(T, T0, Tf)
        eps = step_limit(r, eps_max, eps_floor)
        for _ in range(inner_length(r, n_dof)):
            trial = propose(P, moves, eps, rng)
            Cn = cost(trial)
            evaluations += 1
            if metropolis(Cn - C, T, rng):
                if hybrid and C > 0.0 and Cn > 0.0:
                    T = T * Cn / C  # Elperin: the temperature follows the cost
                P, C = trial, Cn
                if C < best_C:
                    best_P, best_C = P, C
        trace_evaluations.append(evaluations)
        trace_best.append(best_C)
        if unchanged(C, previous, stop_rtol):
            n_same += 1
            if n_same >= stop_loops:
                stop_reason = "unchanged"
                break
        else:
            n_same = 0
        previous = C
        if T <= Tf:
            stop_reason = "final_temperature"
            break
        T *= alpha
    return AnnealRun(
        best_P.copy(), float(best_C), evaluations, np.array(trace_evaluations), np.array(trace_best), T0, stop_reason
    )


def anneal_problem(problem, seed: int, cost: Callable[[np.ndarray], float]) -> AnnealRun:
    """One anneal of a ``splinesynth.Problem`` from its initial curve with its ``[anneal]``
    settings (restarts and polish are not part of the paper's loop and are not ported)."""
    from splinesynth.pipeline.curve import moves as problem_moves

    a = problem.anneal
    m = problem_moves(problem)
    moves = Moves(m.free, m.axes, m.anchor, m.reach)
    return anneal(
        cost,
        problem.initial_curve.control_points,
        moves,
        seed,
        alpha=a.alpha,
        eps_max=float(a.eps_max),
        eps_floor=a.eps_floor,
        outer_max=a.outer_max,
        hybrid=a.schedule == "hybrid",
        acceptance=a.acceptance,
        stop_loops=a.stop_loops,
        stop_rtol=a.stop_rtol,
    )
