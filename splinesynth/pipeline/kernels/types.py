"""The named bundles the numba kernels take instead of long runs of positional arrays. Each is a
NamedTuple of arrays and scalars: numba types it field by field (so the compiled code is the same
as with loose arguments) and its on-disk cache keeps working across processes."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Moves(NamedTuple):
    """How each control point may move: free (n+1,) bool marks the design variables; a point
    with anchor[i] >= 0 moves only along its unit axes[i] (n+1, dim), between reach[i, 0] and
    reach[i, 1] out from the point it hangs from (an end tangent, or a surface edge)."""

    free: np.ndarray
    axes: np.ndarray
    anchor: np.ndarray
    reach: np.ndarray


class KnotMoves(NamedTuple):
    """The interior knots as variables: groups (first knot of each run of equal interior knots)
    and group_len (its size), u the sample parameters the basis is recomputed at, step the
    largest knot step (at the hottest), spacing the smallest gap between groups. No groups:
    fixed knots."""

    groups: np.ndarray
    group_len: np.ndarray
    u: np.ndarray
    step: float
    spacing: float


class Basis(NamedTuple):
    """The compact basis at the samples: sample i depends on control points from first[i] on,
    with weights values[m][i, :] for the m-th derivative (curve_cost / surface_cost say how)."""

    first: np.ndarray
    values: np.ndarray


class Waypoints(NamedTuple):
    """Points a curve must pass in order (``[curve] through``): points (w, dim), the distance from
    the curve within which a waypoint costs nothing, and the parameter step between the samples
    (the curve between two samples is measured as their cubic Hermite). No rows: no waypoints."""

    points: np.ndarray
    tolerance: float
    spacing: float


NO_WAYPOINTS = Waypoints(np.zeros((0, 2)), 0.0, 0.0)


class CostInputs(NamedTuple):
    """What the cost reads besides the state and its basis: scene (PackedObstacles.scene),
    params (layout: params.py) and a curve's waypoints (a surface has none)."""

    scene: tuple
    params: np.ndarray
    through: Waypoints = NO_WAYPOINTS


class Scratch(NamedTuple):
    """The buffers the cost writes into: S, D1, D2 (N, dim) samples and derivatives, terms (5,)."""

    S: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    terms: np.ndarray


class State(NamedTuple):
    """One annealing state: control points P (n+1, dim), knots K and the basis at the samples
    for those knots (it changes only with variable knots)."""

    P: np.ndarray
    K: np.ndarray
    basis: Basis


class Schedule(NamedTuple):
    """The cooling schedule of PAPER section 5: alpha, eps_max, eps_floor, outer_max, kind
    (SCHEDULE_HYBRID or SCHEDULE_GEOMETRIC), the melting acceptance target and the stop rule
    (stop_loops outer loops with the cost unchanged to stop_rtol)."""

    alpha: float
    eps_max: float
    eps_floor: float
    outer_max: int
    kind: int
    acceptance: float
    stop_loops: int
    stop_rtol: float


class TraceBuffers(NamedTuple):
    """One row per outer loop (outer_max rows; the first ``loops`` get filled), named as in
    model.result.Trace: T, eps, acceptance, cumulative evaluations, current cost terms (5,), best
    total, current and best control points, current and best knots."""

    temperature: np.ndarray
    step: np.ndarray
    acceptance: np.ndarray
    evaluations: np.ndarray
    cost: np.ndarray
    best_cost: np.ndarray
    control_points: np.ndarray
    best_control_points: np.ndarray
    knots: np.ndarray
    best_knots: np.ndarray


class AnnealOutcome(NamedTuple):
    """What one anneal returns: the best state (P, K, its terms (5,)), the cost evaluations, the
    outer loops run, the stop code (schedule.STOP_*), and the melting's T0, acceptance, rounds."""

    best_P: np.ndarray
    best_K: np.ndarray
    best_terms: np.ndarray
    evaluations: int
    loops: int
    stop: int
    melt_temperature: float
    melt_acceptance: float
    melt_rounds: int
