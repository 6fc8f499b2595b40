"""The canonical frame of a curve problem (``[cost] scale = "chord"``): the start at the origin and
the chord as the unit of length. Annealed there, every cost term is free of units (C_o and C_l are
lengths over the chord, C_p their squares, C_k curvature times the chord), so a drawing in mm and
its copy in inch give the same curve scaled, and the weights K1..K5 mean the same in any drawing.
``scale = "paper"`` keeps the drawing's own frame: the paper's raw terms."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from splinesynth.geometry.obstacles import Obstacle
from splinesynth.model.problem import Problem
from splinesynth.model.result import Trace

SNAP_DIGITS = 12  # the frame keeps this many decimals of the chord (a scale-free 1e-12 grid)


@dataclass(frozen=True)
class Frame:
    """x_drawing = origin + scale * x_canonical; the identity when scale is 1 and origin 0."""

    origin: np.ndarray
    scale: float

    @classmethod
    def of(cls, problem: Problem) -> Frame:
        """The problem's canonical frame, or the identity for ``scale = "paper"`` (or a zero chord)."""
        dim = problem.dim
        if problem.cost.scale != "chord" or problem.chord == 0.0:
            return cls(np.zeros(dim), 1.0)
        return cls(np.array(problem.initial_curve.control_points[0], dtype=float), problem.chord)

    @property
    def identity(self) -> bool:
        return self.scale == 1.0 and not np.any(self.origin)

    def inward(self, points: np.ndarray) -> np.ndarray:
        """Drawing coordinates (..., dim) into the frame."""
        return (np.asarray(points, dtype=float) - self.origin) / self.scale

    def outward(self, points: np.ndarray) -> np.ndarray:
        """Frame coordinates (..., dim) back into the drawing."""
        return self.origin + self.scale * np.asarray(points, dtype=float)

    def control_points(self, points: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """A curve's control points (n+1, dim) back in the drawing, its fixed ends set to the
        drawn ends bit for bit (the round trip through the frame may move them by an ulp)."""
        out = self.outward(points)
        out[[0, -1]] = ends[[0, -1]]
        return out

    def snapped(self, points: np.ndarray) -> np.ndarray:
        """Drawing coordinates into the frame, rounded to SNAP_DIGITS decimals of the chord: copies
        of a drawing at other scales land on the same numbers (not merely within an ulp), so the
        search, whose simplex amplifies an ulp into another end point on a flat valley, runs the
        same."""
        return np.round(self.inward(points), SNAP_DIGITS)

    def obstacle(self, o: Obstacle) -> Obstacle:
        """An obstacle in the frame (planar: outline, holes, pieces; solid: vertices, pieces)."""
        return replace(
            o,
            outline=self.snapped(o.outline),
            holes=tuple(self.snapped(h) for h in o.holes),
            pieces=tuple(self.snapped(p) for p in o.pieces),
        )

    def problem(self, problem: Problem) -> Problem:
        """The problem in the frame: obstacles, the initial curve, the waypoints and every length
        setting (tolerance, eps_max, through_tolerance) divided by the scale, a curvature bound multiplied by it."""
        if self.identity:
            return problem
        s = self.scale
        cost = replace(
            problem.cost,
            tolerance=_snap(float(problem.cost.tolerance) / s),
            curvature_max=None if problem.cost.curvature_max is None else _snap(problem.cost.curvature_max * s),
            min_bend_radius=None,
        )
        anneal = replace(problem.anneal, eps_max=_snap(float(problem.anneal.eps_max) / s))
        curve = problem.initial_curve.with_control_points(self.snapped(problem.initial_curve.control_points))
        return replace(
            problem,
            obstacles=tuple(self.obstacle(o) for o in problem.obstacles),
            initial_curve=curve,
            cost=cost,
            anneal=anneal,
            through=None if problem.through is None else self.snapped(problem.through),
            through_tolerance=_snap(problem.through_tolerance / s),
        )

    def trace(self, trace: Trace) -> Trace:
        """A trace recorded in the frame, in drawing coordinates (states and step sizes; the cost
        terms stay as the frame measured them)."""
        if self.identity:
            return trace
        return replace(
            trace,
            step=trace.step * self.scale,
            control_points=self.outward(trace.control_points),
            best_control_points=self.outward(trace.best_control_points),
        )


def _snap(value: float) -> float:
    """A length or bound in the frame to SNAP_DIGITS significant digits (see Frame.snapped)."""
    return float(f"{value:.{SNAP_DIGITS}g}")
