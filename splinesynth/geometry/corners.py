"""Corners of a B-spline curve: where a knot of multiplicity >= order - 1 (the degree) leaves the curve
only C0, its tangent may jump, and the curvature is unbounded there however finite the maximum over
each span is. A corner is reported with its parameter and its turning angle."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve

PARALLEL_DEGREES = 1e-7  # a turning angle below this is rounding: the tangents are parallel (G1)


@dataclass(frozen=True)
class Corner:
    """A C0 joint of the curve: the parameter u of the repeated knot and the turning angle in
    degrees between the left and the right tangent there (0: they are parallel, the curve is G1
    there though only C0 in its parametrization; 180: it turns back, a cusp)."""

    u: float
    angle_deg: float

    @property
    def smooth(self) -> bool:
        """True when the tangent directions agree (G1): no corner in the curve's shape."""
        return self.angle_deg == 0.0


def _end_direction(points: np.ndarray) -> np.ndarray | None:
    """Unit tangent direction at the first of ``points`` (a Bezier segment's control points,
    listed from the joint outwards): the first nonzero difference from it, or None (a point)."""
    for q in points[1:]:
        d = q - points[0]
        norm = float(np.linalg.norm(d))
        if norm > 0.0:
            return d / norm
    return None


def turning_angle(left: np.ndarray, right: np.ndarray) -> float:
    """Angle in degrees between the incoming direction ``left`` and the outgoing ``right``, 0 when
    they are parallel within PARALLEL_DEGREES."""
    if left.size == 3:
        cross = float(np.linalg.norm(np.cross(left, right)))
    else:
        cross = abs(float(left[0] * right[1] - left[1] * right[0]))
    angle = math.degrees(math.atan2(cross, float(left @ right)))
    return 0.0 if angle < PARALLEL_DEGREES else angle


def curve_corners(curve: BSplineCurve) -> tuple[Corner, ...]:
    """Every interior knot of multiplicity >= the degree (all of them for order 2, a polyline),
    with the angle between the tangent limits from the left and from the right (read from the
    Bezier segments on either side, so a vanishing first difference falls back to the next one, as
    the limit of the derivative's direction does). The knots are the curve's own, as found: with
    ``[curve] variable_knots`` the repeated knots sit wherever the search moved them."""
    values, counts = curve.knot_multiplicities()
    joints = {float(v) for v, m in zip(values[1:-1], counts[1:-1]) if m >= curve.degree}
    if not joints:
        return ()
    from splinesynth.geometry.clearance import bezier_segments  # imports numba: only for a curve with joints

    segments, lo, hi = bezier_segments(curve)
    corners = []
    for j in range(len(segments) - 1):
        u = float(hi[j])
        if u not in joints:
            continue
        incoming = _end_direction(segments[j][::-1])
        outgoing = _end_direction(segments[j + 1])
        if incoming is None or outgoing is None:
            continue  # a segment shrunk to a point: the joint is the next one
        corners.append(Corner(u, turning_angle(-incoming, outgoing)))
    return tuple(corners)
