"""Clearance of a curve: the minimum signed distance from the curve to every obstacle, where it
occurs and to which obstacle. This version measures a dense sampling of the curve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bspline import BSplineCurve
from .distance import signed_distances
from .obstacles import PackedObstacles

DENSE_SAMPLES = 4001


@dataclass(frozen=True)
class Clearance:
    """distance (negative: inside), the curve parameter and the obstacle index (-1: none)."""

    distance: float
    parameter: float
    obstacle: int


def sampled_clearance(curve: BSplineCurve, packed: PackedObstacles,
                      samples: int = DENSE_SAMPLES) -> Clearance:
    """Minimum signed distance over ``samples`` parameters spread evenly over the curve's domain."""
    if packed.n_obstacles == 0:
        return Clearance(float("inf"), float("nan"), -1)
    u = curve.sample_parameters(samples)
    points = np.ascontiguousarray(curve.evaluate(u)[:, :2])
    per_piece = signed_distances(points, packed.vertices, packed.normals, packed.piece_start)
    piece_owner = np.repeat(np.arange(packed.n_obstacles), np.diff(packed.obstacle_start))
    k, j = np.unravel_index(int(np.argmin(per_piece)), per_piece.shape)
    return Clearance(float(per_piece[k, j]), float(u[k]), int(piece_owner[j]))
